"""``envlights bench render --renderer gl --gl-parts exposure``: what the default exposure clips on a map.

The demo scene (the built-in spheres on the floor, the default camera) under 72 + 5000 lights of the map
(:func:`envlights.lights.strong_weak`, soft weak shadows, 2 x 2 samples a pixel), tone-mapped at the map's
exposure before the white limit (:func:`envlights.colour.median_exposure`, ``log2(0.18 / Y_med)``) and after it
(:func:`envlights.colour.default_exposure`): the share of the objects' and of the floor's pixels that are
white-clipped (a channel at 255 in the 8-bit picture), and the share of the map itself, the plate a 360 camera
would show, weighted by solid angle.

``--gl-parts specks`` (:func:`speck_counts`): the issue's speck count, :func:`silhouette_specks`, on the demo
scene (spheres, the shipped city map, 160 x 120, one sample a pixel) for 216 shadowed lights, 72 + 5000 lights with
soft weak shadows, and 216 lights with no shadow bias (the acne the count must see).
"""
from __future__ import annotations

import numpy as np

from ..render import Camera


def exposure_clipping(envmap, camera: Camera | None = None) -> dict:
    """Clipped shares at the median EV and at the default EV (module doc). Returns ``{"median_ev", "white_ev",
    "ev", "rows": [{"exposure", "ev", "objects", "floor", "map"}]}``."""
    from ..colour import default_exposure, median_exposure, tonemap, to_uint8, white_exposure
    from ..lights import strong_weak
    from ..render.gl import Renderer, builtin_scene

    cam = Camera(width=320, height=180) if camera is None else camera
    r = Renderer(builtin_scene("spheres"), cam, supersample=2, weak_shadows="soft")
    r.set_envmap(envmap)
    r.set_lights(strong_weak(envmap, 72, 5000))
    img = r.render()
    floor, objects = r.coverage([0]) == 1.0, r.coverage([1, 2, 3]) == 1.0
    r.release()
    sa = np.asarray(envmap.solid_angles, np.float64)
    rows = []
    for label, ev in (("median", median_exposure(envmap)), ("default", default_exposure(envmap))):
        clipped = (to_uint8(tonemap(img, 2.0 ** ev, curve="aces")) == 255).any(-1)
        plate = (to_uint8(tonemap(envmap.rgb, 2.0 ** ev, curve="aces")) == 255).any(-1)
        rows.append({"exposure": label, "ev": ev, "objects": float(clipped[objects].mean()),
                     "floor": float(clipped[floor].mean()), "map": float((sa * plate).sum() / sa.sum())})
    return {"median_ev": rows[0]["ev"], "white_ev": white_exposure(envmap), "ev": rows[1]["ev"], "rows": rows}


def format_exposure_clipping(result, name: str = "map") -> str:
    out = ["| map | EV log2(0.18 / Y_med) | white limit | default EV | clipped objects | clipped floor | "
           "clipped map (plate) |", "|---|---|---|---|---|---|---|"]
    before, after = result["rows"]
    out.append(f"| {name} | {result['median_ev']:+.2f} | {result['white_ev']:+.2f} | {result['ev']:+.2f} | "
               f"{100 * before['objects']:.1f} % -> {100 * after['objects']:.1f} % | "
               f"{100 * before['floor']:.1f} % -> {100 * after['floor']:.1f} % | "
               f"{100 * before['map']:.2f} % -> {100 * after['map']:.2f} % |")
    return "\n".join(out)


#: How far along the silhouette (pixels, each way) :func:`silhouette_specks` looks for a pixel's neighbour.
SPECK_REACH = 4


def silhouette_specks(y, labels, grazing, reach: int = SPECK_REACH) -> int:
    """Pixels darker than both neighbours along the silhouette (the issue's speck count).

    Each object's outline (label > 1; ``cv2.findContours``: its boundary pixels in order along the curve, not
    across it); a pixel's neighbour on each side is the nearest outline pixel, at most ``reach`` steps away, whose
    sample is at least as grazing (``grazing``: the cosine between the sample's normal and the direction to the
    eye, 0 at the silhouette). On a digital outline the staircase puts the next pixel's sample deeper inside or
    nearer the rim than this one's; the shading of a sphere's rim changes fast with that inset (the rim against
    the floor is nearly black at the silhouette), so the plain next pixel can be legitimately brighter. A neighbour
    sampled at least as near the rim is as dark where the rim is dark: a pixel darker than both is a speck.
    ``y``: luminance, ``labels``: object index + 1 per pixel (0 background, 1 the floor), both ``(h, w)``."""
    import cv2

    count = 0
    for k in np.unique(labels[labels > 1]):
        outlines, _ = cv2.findContours((labels == k).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        for c in outlines:
            p = c[:, 0, :]
            n = len(p)
            if n < 3:
                continue
            v, g = y[p[:, 1], p[:, 0]], grazing[p[:, 1], p[:, 0]]
            for i in range(n):
                nb = [next((v[(i + side * s) % n] for s in range(1, reach + 1)
                            if g[(i + side * s) % n] <= g[i]), None) for side in (-1, 1)]
                if None not in nb and v[i] < min(nb):
                    count += 1
    return count


def demo_specks(envmap, lights, camera: Camera, **options) -> int:
    """:func:`silhouette_specks` of the built-in spheres under ``lights`` (one sample a pixel; ``options`` go to
    the :class:`~envlights.render.gl.Renderer`), grazing cosines from its G-buffer."""
    from ..colour import luminance
    from ..render.gl import Renderer, builtin_scene

    r = Renderer(builtin_scene("spheres"), camera, **options)
    try:
        r.set_envmap(envmap)
        r.set_lights(lights)
        y = luminance(r.render())
        labels = r.ids.copy()
        w, h = r.colour.size
        pos, nrm = (np.frombuffer(t.read(), np.float32).reshape(h, w, 4)[::-1].astype(np.float64)
                    for t in r.gtex[:2])
    finally:
        r.release()
    eye = np.asarray(camera.origin, np.float64) - pos[..., :3]
    eye /= np.maximum(np.linalg.norm(eye, axis=-1, keepdims=True), 1e-12)
    return silhouette_specks(y, labels, np.einsum("ijk,ijk->ij", nrm[..., :3], eye))


def speck_counts(envmap) -> list:
    """The speck counts of the demo scene (module doc): ``[{"case", "specks"}]``."""
    from ..lights import generate_lights, strong_weak

    cam = Camera(width=160, height=120)
    shadowed = generate_lights(envmap, 216)
    return [{"case": "216 shadowed", "specks": demo_specks(envmap, shadowed, cam)},
            {"case": "72 + 5000 soft", "specks": demo_specks(envmap, strong_weak(envmap, 72, 5000), cam,
                                                             weak_shadows="soft")},
            {"case": "216 shadowed, no shadow bias", "specks": demo_specks(envmap, shadowed, cam, bias=(0.0, 0.0))}]
