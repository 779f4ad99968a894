"""``envlights bench render --renderer gl``: the real-time renderer's speed and its accuracy against Mitsuba 3.

Speed (:func:`gl_speed`): milliseconds a frame, split into the shadow pass, the weak-light tables and the shading
passes (each ended with ``glFinish``), median over frames, for each image size and light count (strong only:
progressive lights; strong + weak: :func:`envlights.lights.strong_weak`, accurate strong lights for the map's
concentrated light and progressive weak ones for the rest), in two cases:

- **static scene, changing map**: the geometry and the light directions stay, every frame brings new light colours
  (as re-integrating a new video frame into fixed directions does): no shadow map is redrawn, the weak-light
  tables are rebuilt (their rgb changed), the shading runs;
- **lights moved**: every shadow map is redrawn every frame as well (lights re-made from each frame move).

:func:`gl_cuts_speed` times the angular cuts' pass (:mod:`envlights.render.gl._cutpass`) the same way: the cut
lights' colours change every frame (uploaded, with each light's nearest strong light: the "weak tables" column),
alone (unshadowed) or beside strong lights (cuts made from what :func:`envlights.lights.split_map` leaves them;
each cut light shares its nearest strong light's shadow). ``upper=True`` makes the lights from the map's upper
hemisphere only, so that every one of them gets a shadow map (lights below the horizon are dropped under the
floor): the configuration of the issue's GPU floor (1000 shadowed lights at 1920 x 1080).

Times are wall clock (what a viewer sees, sensitive to other load); ``cpu_ms`` is the CPU time of the process over
the frame, all threads (llvmpipe's included): on an otherwise idle machine with c cores the wall time of a
CPU-bound frame approaches ``cpu_ms / c``.

Accuracy (:func:`gl_accuracy`): the 'spheres' scene of ``bench render`` as meshes, lit by n lights (all strong),
against Mitsuba's path-traced render under the map itself: relative RMS error over the geometry pixels, and the
background pixels against the map's bilinear lookup in their directions.

Weak lights' shadows (:func:`gl_weak_shadows`): 216 shadowed lights and 72 strong + 5000 weak lights with
``weak_shadows`` 'nearest' and 'soft' against Mitsuba's render of the map: the error, and the count of ground
pixels with an edge Mitsuba's render lacks (:func:`ground_edges`).
"""
from __future__ import annotations

import os
import time

import numpy as np

from ..lights import LightSet, generate_lights
from ..metrics import image_error
from ..render import Camera, geometry_mask, render_envmap, render_lights

#: Sizes and (strong, weak) light counts of the speed table.
SPEED_SIZES = ((320, 240), (1280, 720))
SPEED_COUNTS = ((72, 0), (216, 0), (72, 5000), (216, 5000))
#: Light counts of the accuracy table.
ACCURACY_COUNTS = (16, 72, 216)


def load_average() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "n/a"


def upper_hemisphere(envmap):
    """The map with its lower hemisphere (``y <= 0``) black: lights made from it are all above the horizon."""
    return envmap.with_rgb(envmap.rgb * (envmap.directions[..., 1:2] > 0).astype(np.float32))


def gl_speed(envmap, sizes=SPEED_SIZES, counts=SPEED_COUNTS, frames: int = 8, method: str = "progressive",
             shadow_size: int = 128, progress=None, upper: bool = False) -> list[dict]:
    """Time the renderer on the 'spheres' scene; one row per (size, strong, weak, case)."""
    from ..render.gl import Renderer, builtin_scene

    light_map = upper_hemisphere(envmap) if upper else envmap
    rows = []
    rng = np.random.default_rng(0)
    cache = {}
    for width, height in sizes:
        renderer = Renderer(builtin_scene("spheres"), Camera(width=width, height=height), shadow_size=shadow_size)
        renderer.set_envmap(envmap)
        timed = frames if width * height <= 320 * 240 else max(2, frames // 3)
        for strong, weak in counts:
            n = strong + weak
            key = (strong, weak)
            if key not in cache:       # strong + weak: the split of envlights.lights.strong_weak
                cache[key] = (generate_lights(light_map, n, method=method) if weak == 0
                              else _strong_weak(light_map, strong, weak))
            lights = cache[key]
            renderer.set_lights(lights, strong=strong)
            renderer.render(read=False, force_shadows=True)          # compile, first maps
            for case in ("static scene, changing map", "lights moved"):
                samples = []
                for _ in range(timed):
                    scale = rng.uniform(0.8, 1.25, (n, 1))
                    c0 = time.process_time()
                    renderer.set_lights(LightSet(lights.directions, lights.rgb * scale), strong=strong)
                    renderer.render(read=False, force_shadows=case == "lights moved")
                    cpu = (time.process_time() - c0) * 1e3
                    t = renderer.times
                    samples.append((t.shadow, t.weak, t.shading, t.frame, t.shadow_maps_drawn, cpu))
                med = np.median(np.array(samples, float), axis=0)
                rows.append({"width": width, "height": height, "strong": strong, "weak": weak, "case": case,
                             "shadow_ms": med[0], "weak_ms": med[1], "shading_ms": med[2], "frame_ms": med[3],
                             "fps": 1000.0 / med[3], "maps_redrawn": int(med[4]), "cpu_ms": med[5],
                             "occluder_triangles": renderer.shadows.triangles,
                             "shadowed": len(renderer._strong_dirs)})
                if progress:
                    progress(rows[-1])
        renderer.release()
    return rows


def gl_cuts_speed(envmap, sizes=((320, 240),), strong_counts=(0, 72), frames: int = 8, shadow_size: int = 128,
                  progress=None, **cut_options) -> list[dict]:
    """Time the cuts pass (module doc) on the 'spheres' scene: one row per (size, strong count), static scene
    under a changing map (new cut-light colours each frame, uploaded; shadow maps kept)."""
    from ..lights import accurate, angular_cuts, split_map, split_threshold
    from ..render.gl import Renderer, builtin_scene

    rows = []
    rng = np.random.default_rng(2)
    made = {}
    for strong in strong_counts:
        if strong:
            strong_map, weak_map = split_map(envmap, split_threshold(envmap, strong))
            made[strong] = (accurate(strong_map, strong), angular_cuts(weak_map, **cut_options))
        else:
            made[strong] = (LightSet(np.zeros((0, 3)), np.zeros((0, 3))), angular_cuts(envmap, **cut_options))
    for width, height in sizes:
        renderer = Renderer(builtin_scene("spheres"), Camera(width=width, height=height), shadow_size=shadow_size)
        renderer.set_envmap(envmap)
        timed = frames if width * height <= 320 * 240 else max(2, frames // 3)
        for strong in strong_counts:
            lights, cuts = made[strong]
            renderer.set_lights(lights)
            renderer.set_cuts(cuts)
            renderer.render(read=False, force_shadows=True)
            base_rgb = cuts.rgb
            samples = []
            for _ in range(timed):
                c0 = time.process_time()
                cuts.rgb = base_rgb * rng.uniform(0.8, 1.25, (len(base_rgb), 1))
                renderer.set_cuts(cuts)
                renderer.set_lights(LightSet(lights.directions, lights.rgb * rng.uniform(0.8, 1.25, (len(lights), 1))))
                renderer.render(read=False)
                cpu = (time.process_time() - c0) * 1e3
                t = renderer.times
                samples.append((t.shadow, t.weak, t.shading, t.frame, t.shadow_maps_drawn, cpu,
                                t.extra.get("cuts_ms", 0.0)))
            cuts.rgb = base_rgb
            med = np.median(np.array(samples, float), axis=0)
            rows.append({"width": width, "height": height, "strong": strong,
                         "weak": f"cuts {len(cuts)} x {int(cuts.counts.max())} ({len(cuts.directions)} lights)",
                         "case": "static scene, changing map", "shadow_ms": med[0], "weak_ms": med[1],
                         "shading_ms": med[2], "frame_ms": med[3], "fps": 1000.0 / med[3],
                         "maps_redrawn": int(med[4]), "cpu_ms": med[5], "cuts_pass_ms": med[6],
                         "occluder_triangles": renderer.shadows.triangles, "shadowed": len(renderer._strong_dirs)})
            if progress:
                progress(rows[-1])
        renderer.release()
    return rows


def gl_baseline(envmap, size=(320, 240), strong: int = 216, frames: int = 4, method: str = "progressive") -> dict:
    """The same frame (static scene, new colours) shaded one pass per light -- the brute-force loop of the issue
    -- and in the renderer's passes, timed alternately on the same machine: the speed-up is measured under the
    same load."""
    from ..render.gl import Renderer, builtin_scene

    lights = generate_lights(envmap, strong, method=method)
    cam = Camera(width=size[0], height=size[1])
    out = {}
    renderers = {"one pass per light": Renderer(builtin_scene("spheres"), cam, chunk=1),
                 "envlights": Renderer(builtin_scene("spheres"), cam)}
    for r in renderers.values():
        r.set_envmap(envmap)
        r.set_lights(lights)
        r.render(read=False)
    times = {k: [] for k in renderers}
    rng = np.random.default_rng(1)
    for _ in range(frames):
        for key, r in renderers.items():
            r.set_lights(LightSet(lights.directions, lights.rgb * rng.uniform(0.8, 1.25, (strong, 1))))
            c0 = time.process_time()
            r.render(read=False)
            times[key].append((r.times.frame, (time.process_time() - c0) * 1e3))
    for key, r in renderers.items():
        med = np.median(np.array(times[key]), axis=0)
        out[key] = {"frame_ms": float(med[0]), "cpu_ms": float(med[1])}
        r.release()
    out["speedup"] = out["one pass per light"]["frame_ms"] / out["envlights"]["frame_ms"]
    out["speedup_cpu"] = out["one pass per light"]["cpu_ms"] / out["envlights"]["cpu_ms"]
    return out


def _strong_weak(envmap, strong, weak):
    try:
        from ..lights import strong_weak
    except ImportError:          # an envlights without the split: the first lights of a progressive set
        return generate_lights(envmap, strong + weak, method="progressive")
    return strong_weak(envmap, strong, weak)


def format_gl_speed(rows) -> str:
    out = ["| size | strong (with maps) | weak | case | shadow ms | weak tables ms | shading ms | frame ms | frames/s "
           "| CPU ms |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['width']}x{r['height']} | {r['strong']} ({r.get('shadowed', r['strong'])}) | {r['weak']} "
                   f"| {r['case']} | "
                   f"{r['shadow_ms']:.1f} | {r['weak_ms']:.1f} | {r['shading_ms']:.1f} | {r['frame_ms']:.1f} | "
                   f"{r['fps']:.1f} | {r['cpu_ms']:.0f} |")
    return "\n".join(out)


def gl_floors(rows, software: bool = True) -> list[str]:
    """The issue's floors, PASS/FAIL: llvmpipe's from the rows measured at 320 x 240; the GPU's (1000 shadowed
    lights at 1920 x 1080) where such a row was measured on a GPU (``software=False``)."""
    def find(strong, weak, case):
        for r in rows:
            if (r["width"], r["height"], r["strong"], r["weak"], r["case"]) == (320, 240, strong, weak, case):
                return r
        return None

    out = []
    for strong, weak, floor in ((216, 0, 5.0), (72, 5000, 8.0)):
        r = find(strong, weak, "static scene, changing map")
        if r is not None:
            out.append(f"{strong} strong + {weak} weak at 320x240, static scene under a changing map: "
                       f"{r['fps']:.1f} frames/s (floor {floor:g}): {'PASS' if r['fps'] >= floor else 'FAIL'}")
    for r in rows:                  # the GPU floor (measured only where the rows are of that configuration)
        if (r["width"], r["height"], r["weak"], r["case"]) == (1920, 1080, 0, "static scene, changing map") \
                and r.get("shadowed", 0) >= 1000:
            verdict = ("not judged: a software renderer, not a GPU" if software
                       else "PASS" if r["fps"] >= 60 else "FAIL")
            out.append(f"{r['shadowed']} shadowed lights at 1920x1080, static scene under a changing map: "
                       f"{r['fps']:.1f} frames/s (GPU floor 60): {verdict}")
    return out


def gl_accuracy(envmap, methods=("progressive",), counts=ACCURACY_COUNTS, camera: Camera | None = None,
                spp: int | None = None, supersample: int = 4, shadow_size: int = 256,
                same_lights: int | None = 216) -> dict:
    """Errors of GL renders with n lights against Mitsuba's render of the map ('spheres' scene).

    ``same_lights = n`` also renders each method's n-light set with Mitsuba (one directional emitter per light):
    the GL render's error against that isolates the renderer's own error from the light set's.

    Returns ``{"errors": {method: {n: relative RMS}}, "renderer_errors": {method: relative RMS against Mitsuba
    rendering the same lights}, "background": {pixels, checked, equal} (background pixels,
    those under magnification, those within 1e-4 of a texel step of the bilinear lookup of
    :mod:`envlights.render.gl._background`), "reference_seconds": float,
    "images": {...}}``.
    """
    from ..render.gl import Renderer, builtin_scene

    cam = Camera() if camera is None else camera
    t = time.perf_counter()
    ref = render_envmap(envmap, cam, **({} if spp is None else {"spp": spp}))
    ref_seconds = time.perf_counter() - t
    mask = geometry_mask(cam)
    renderer = Renderer(builtin_scene("spheres"), cam, supersample=supersample, shadow_size=shadow_size)
    renderer.set_envmap(envmap)
    errors, images, renderer_errors = {}, {"reference": ref}, {}
    for method in methods:
        errors[method] = {}
        for n in counts:
            lights = generate_lights(envmap, n, method=method)
            renderer.set_lights(lights)
            img = renderer.render()
            errors[method][n] = image_error(img, ref, mask)
            images[f"{method} {n}"] = img
            if n == same_lights:
                renderer_errors[method] = image_error(img, render_lights(lights, cam), mask)
    renderer.release()
    # background: one sample a pixel, at its centre, must be the map's bilinear lookup in that direction
    from ..render.gl import lookup_bilinear

    flat = Renderer(builtin_scene("spheres"), cam)
    flat.set_envmap(envmap)
    flat.set_lights(generate_lights(envmap, counts[0], method=methods[0]))
    img = flat.render()
    bg = flat.ids == 0
    flat.release()
    right, up, forward = cam.basis()
    tan_x = np.tan(np.radians(cam.fov) / 2)
    x = (2 * (np.arange(cam.width) + 0.5) / cam.width - 1) * tan_x
    y = (1 - 2 * (np.arange(cam.height) + 0.5) / cam.height) * tan_x * cam.height / cam.width
    d = forward + x[None, :, None] * right + y[:, None, None] * up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    ll = envmap.to_latlong()
    # pixels finer than the map's texels (level 0 of the pyramid: lod <= 0) are checked against the numpy
    # lookup, to 1e-4 of the map's largest texel step (float32 directions and atan on the GPU)
    pixel = 2 * tan_x / cam.width * (d @ forward)
    clear = bg & (pixel <= np.pi / ll.shape[0])
    expected = lookup_bilinear(ll.rgb, d[clear])
    step = float(np.abs(np.diff(ll.rgb, axis=1)).max()) if ll.shape[1] > 1 else 1.0
    equal = np.all(np.abs(img[clear] - expected) <= 1e-4 * step + 1e-6 * np.abs(expected), axis=-1)
    background = {"pixels": int(bg.sum()), "checked": int(clear.sum()), "equal": int(equal.sum())}
    return {"errors": errors, "renderer_errors": renderer_errors, "background": background, "reference_seconds": ref_seconds,
            "images": images, "mask_pixels": int(mask.sum())}


def format_gl_accuracy(result) -> str:
    counts = sorted({n for e in result["errors"].values() for n in e})
    out = ["| method | " + " | ".join(f"n = {n}" for n in counts) + " |", "|---" * (len(counts) + 1) + "|"]
    for method, e in result["errors"].items():
        out.append(f"| {method} | " + " | ".join(f"{e[n]:.4f}" for n in counts) + " |")
    return "\n".join(out)


#: Smallest step the ground-edge count takes for an edge: 2 % of the ground's median luminance per pixel (about the
#: smallest brightness step an eye sees on a smooth surface, Weber's fraction).
EDGE_STEP = 0.02


def ground_edges(image, reference, ground, step: float = EDGE_STEP) -> int:
    """Ground pixels with an edge the reference lacks: the gradient magnitude of the image's luminance (Gaussian
    sigma 1 px first, central differences) above the largest of the reference's in the 3 x 3 around the pixel by
    more than ``step`` times the reference's median ground luminance. ``ground``: boolean mask of floor pixels
    (silhouettes excluded)."""
    import cv2

    from ..colour import luminance

    def grad(img):
        y = cv2.GaussianBlur(luminance(img).astype(np.float32), (0, 0), 1.0)
        gy, gx = np.gradient(y)
        return np.hypot(gx, gy)

    g, r = grad(image), grad(reference)
    r_max = cv2.dilate(r, np.ones((3, 3), np.uint8))
    scale = float(np.median(luminance(reference)[ground])) if ground.any() else 1.0
    return int(np.count_nonzero(ground & (g > r_max + step * scale)))


def ground_mask(floor) -> np.ndarray:
    """The floor pixels :func:`ground_edges` judges: those whose 5 x 5 neighbourhood is floor and inside the frame
    (two pixels from any object and from the frame's edge: the 1 px Gaussian and the central differences read
    the pixels around, which at a silhouette belong to the object and at the frame's edge are not there -- the
    blur mirrors them, the differences turn one-sided and the reference's 3 x 3 maximum has fewer pixels)."""
    import cv2

    return cv2.erode(np.asarray(floor, np.uint8), np.ones((5, 5), np.uint8), borderType=cv2.BORDER_CONSTANT,
                     borderValue=0).astype(bool)


def gl_weak_shadows(envmap, camera: Camera | None = None, strong: int = 72, weak: int = 5000, shadowed: int = 216,
                    spp: int = 256, supersample: int = 2, shadow_size: int = 256, reference=None,
                    soft_groups: int = 128) -> dict:
    """The weak lights' shadows on the ground against Mitsuba's render of the map ('spheres' scene): ``shadowed``
    lights all with shadow maps, and ``strong`` + ``weak`` lights (:func:`envlights.lights.strong_weak`) with
    ``weak_shadows`` 'nearest' and 'soft'. Per render: the relative RMS error over the geometry pixels and the
    count of :func:`ground_edges` (floor pixels of :func:`ground_mask`). Returns ``{"rows": [...],
    "reference": image, "images": {label: image}}``."""
    import cv2

    from ..render.gl import Renderer, builtin_scene

    cam = Camera(width=640, height=360) if camera is None else camera
    ref = render_envmap(envmap, cam, spp=spp) if reference is None else reference
    mask = geometry_mask(cam)
    cases = [(f"{shadowed} shadowed", generate_lights(envmap, shadowed), "nearest")]
    split = _strong_weak(envmap, strong, weak)
    cases += [(f"{strong} + {weak} {mode}", split, mode) for mode in ("nearest", "soft")]
    rows, images, ground = [], {}, None
    for label, lights, mode in cases:
        r = Renderer(builtin_scene("spheres"), cam, supersample=supersample, shadow_size=shadow_size,
                     weak_shadows=mode, soft_groups=soft_groups)
        r.set_envmap(envmap)
        r.set_lights(lights)
        t = time.perf_counter()
        img = r.render()
        seconds = time.perf_counter() - t
        if ground is None:
            ground = ground_mask(r.coverage([0]) == 1.0)
        rows.append({"case": label, "shadow_maps": len(r._strong_dirs), "error": image_error(img, ref, mask),
                     "ground_edges": ground_edges(img, ref, ground), "seconds": seconds})
        images[label] = img
        r.release()
    return {"rows": rows, "reference": ref, "images": images, "ground_pixels": int(ground.sum())}


def format_gl_weak_shadows(result) -> str:
    out = ["| lights | shadow maps | error vs Mitsuba | ground edges Mitsuba lacks | frame s |", "|---|---|---|---|---|"]
    for r in result["rows"]:
        out.append(f"| {r['case']} | {r['shadow_maps']} | {r['error']:.4f} | {r['ground_edges']} | "
                   f"{r['seconds']:.1f} |")
    return "\n".join(out)
