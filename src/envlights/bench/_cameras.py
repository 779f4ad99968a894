"""``envlights bench cameras``: 360 dual fish-eye frames and single fish-eyes against the lat-long they show.

Every figure of issue 19's "Measure it", on synthetic frames (:class:`envlights.video.SyntheticSource`) made from
maps of ``../shared/data/hdri`` -- the shipped ``city`` (the project's defaults were chosen on the shipped maps)
and maps never tuned on (``courtyard``, ``sunrise``, ...):

* **irradiance** -- lights from a 1920 x 960 dual fish-eye frame (two 190-degree equidistant circles, 1 % noise)
  and from the lat-long it was made from, each against the lat-long's exact irradiance on 500 normals (relative
  RMS of the luminance): the ratio, floor 1.1, for 64 and 256 lights (``accurate``); the same for a 960 x 960
  180-degree fish-eye against the upper half of the lat-long;
* **seam** -- a uniform sky with the back lens 0.5 EV brighter: the merged map after exposure matching within 1 %
  of uniform everywhere (the overlap ring included), the gain measured within 0.02 EV (1 % noise);
* **rotation** -- the back lens turned about 3 degrees from back-to-back: ``calibrate_dual`` finds the turn within
  0.1 degrees;
* **sun behind the seam** -- a small sun (1.5 degrees, 5 x the map's luminance) in the middle of the overlap
  ring: the lights near it form one cluster (2.5-degree single linkage), not one per lens;
* **rig** -- two back-to-back 185-degree fish-eyes, one started 7 frames late: the offset found from the
  content, the merged sphere's lights within 1.2 x the error of one camera seeing the whole sphere;
* **speed** -- a 1920 x 960 dual fish-eye frame to the default stream's 72 lights and 5000 progressive weak lights
  on one core (threadpoolctl), lens matching included: frames/s, floor 20.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..colour import luminance
from ..lights import generate_lights
from ..maps import EnvMap, LatLongMerge, LensBalance
from ..metrics import exact_irradiance, relative_rms
from ..sphere import fibonacci_sphere, normalize
from ._common import machine

#: Maps the defaults were tuned on (shipped), and maps of ../shared/data/hdri that were not.
TUNED = ("city.exr",)
HOLDOUT = ("courtyard.exr", "sunrise.exr")

#: The issue's floors.
RATIO_FLOOR, SEAM_FLOOR, GAIN_FLOOR, ROTATION_FLOOR, FPS_FLOOR = 1.1, 0.01, 0.02, 0.1, 20.0


def bench_maps(folder=None) -> list[Path]:
    """The bench's maps: :data:`TUNED` and :data:`HOLDOUT` from ``folder`` (default ``../shared/data/hdri``), or
    the shipped ``city.exr`` alone where the folder is missing."""
    from ..maps import shipped_maps

    folder = Path(folder) if folder is not None else Path("../shared/data/hdri")
    found = [folder / n for n in TUNED + HOLDOUT if (folder / n).is_file()]
    return found or [p for p in shipped_maps() if p.name == "city.exr"]


def _source(path, projection, width, height=None, noise=0.01, supersample=1, **options):
    import warnings

    from ..errors import EnvlightsWarning
    from ..video import SyntheticSource

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EnvlightsWarning)
        return SyntheticSource("static", projection=projection, map=str(path), width=width, height=height,
                               noise=noise, jitter=0.0, frames=1, supersample=supersample, **options)


def _error(lights, normals, truth):
    return relative_rms(luminance(lights.irradiance(normals)), luminance(truth))


def irradiance_rows(paths, counts=(64, 256), normals=500, draws=3, progress=print) -> list[dict]:
    """Dual fish-eye vs lat-long and single fish-eye vs upper half, per map and light count.

    Errors are relative RMS of the irradiance luminance on ``normals`` Fibonacci normals. ``camera``: the camera's
    lights against the exact irradiance of the (noise-free) lat-long the frame was made from; ``latlong``: the
    lat-long's own lights against it; ``ratio`` the issue's floor as written. A camera's error has two parts:
    what the frame itself holds (``frame``: the frame's exact irradiance, no lights, against the truth -- its 1 %
    noise a pixel, which on a small sun's few pixels moves its energy by about as much as 256 lights' own error;
    ``frame_clean`` the same without noise: the frame's making, a sun's peak splatted exactly), and what the
    camera path adds (``own``: the lights against the frame's exact irradiance; ``path_ratio`` = own / latlong).
    With noise every figure is the RMS over ``draws`` noise draws (one draw's sun energy is chance: city's dual
    frame of draw 1 is 2.4 x the RMS of others); ``noisy``: the lat-long's lights when its pixels get the same
    1 % noise (RMS over the same number of draws); ``clean``: the noise-free frame's lights against the truth
    (``clean_ratio`` the floor without noise).
    """
    from ..video import camera_noise

    nrm = fibonacci_sphere(normals)
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    rows, geometry = [], {}

    def frame_of(src, rgb, cam):
        env = geometry[cam].with_rgb(rgb) if cam in geometry else EnvMap(rgb, src.projection)
        geometry.setdefault(cam, env)
        return env.with_rgb(LensBalance(src.projection, *rgb.shape[:2])(rgb)) if cam == "dual" else env

    for path in paths:
        srcs = {"dual": _source(path, "dual-fisheye", 1920), "fish": _source(path, "fisheye", 960, 960)}
        ll = srcs["dual"].source_map()
        up = srcs["fish"].source_map()
        upper = up.rgb.copy()
        upper[up.shape[0] // 2:] = 0.0
        bases = {"dual": ll, "fish": EnvMap(upper, name="upper")}
        truth = {k: exact_irradiance(m, nrm) for k, m in bases.items()}
        clean = {k: frame_of(srcs[k], srcs[k].render(0, None), k) for k in srcs}
        noisy = {k: [frame_of(srcs[k], srcs[k].render(0, np.random.default_rng(1 + 2 * i + (k == "fish"))), k)
                     for i in range(draws)] for k in srcs}
        base_noisy = {k: [m.with_rgb(camera_noise(m.rgb, np.random.default_rng(7 + 2 * i + (k == "fish")), 0.01))
                          for i in range(draws)] for k, m in bases.items()}
        own_e = {k: [exact_irradiance(f, nrm) for f in v] for k, v in noisy.items()}
        frame_e = {k: rms([_rel(e, truth[k]) for e in own_e[k]]) for k in srcs}
        clean_e = {k: exact_irradiance(f, nrm) for k, f in clean.items()}
        for n in counts:
            for cam, what in (("dual", "dual fish-eye 1920x960 vs lat-long"),
                              ("fish", "fish-eye 960x960 vs upper half")):
                base = _error(generate_lights(bases[cam], n), nrm, truth[cam])
                lights = [generate_lights(f, n) for f in noisy[cam]]
                a = rms([_error(li, nrm, truth[cam]) for li in lights])
                own = rms([_error(li, nrm, e) for li, e in zip(lights, own_e[cam])])
                c_lights = generate_lights(clean[cam], n)
                c = _error(c_lights, nrm, truth[cam])
                c_own = _error(c_lights, nrm, clean_e[cam])
                nz = rms([_error(generate_lights(m, n), nrm, truth[cam]) for m in base_noisy[cam]])
                rows.append(dict(map=Path(path).stem, tuned=Path(path).name in TUNED, what=what, n=n, camera=a,
                                 latlong=base, ratio=a / base, ok=a / base <= RATIO_FLOOR, own=own,
                                 path_ratio=own / base, path_ok=own / base <= RATIO_FLOOR, frame=frame_e[cam],
                                 frame_clean=_rel(clean_e[cam], truth[cam]), clean=c, clean_ratio=c / base,
                                 clean_path_ratio=c_own / base, noisy=nz, draws=draws))
                r = rows[-1]
                progress(f"  {r['map']} {cam} n={n}: camera {a:.5f} lat-long {base:.5f} own {own:.5f} frame "
                         f"{r['frame']:.5f} clean {c:.5f} (own {c_own:.5f}) frame clean {r['frame_clean']:.6f} "
                         f"noisy lat-long {nz:.5f}")
    return rows


def _rel(irradiance, truth) -> float:
    """Relative RMS of the luminance of one irradiance against another."""
    return relative_rms(luminance(irradiance), luminance(truth))


def seam_row() -> dict:
    """Uniform sky, back lens +0.5 EV: merged map's largest deviation from uniform, and the gain measured."""
    from ..maps import DualFisheye

    proj = DualFisheye()
    rgb = np.ones((960, 1920, 3), np.float32)
    rgb[:, 960:] *= np.float32(2 ** 0.5)
    balance = LensBalance(proj, 960, 1920)
    fixed = EnvMap(balance(rgb), proj)
    merged = LatLongMerge(fixed, 1024)(fixed)
    deviation = float(np.abs(merged.rgb - 1.0).max())
    noisy = rgb * (1 + 0.01 * np.random.default_rng(3).standard_normal(rgb.shape)).astype(np.float32)
    measured = LensBalance(proj, 960, 1920).measure(noisy)
    gain_error = abs(measured + 0.5)
    return dict(deviation=deviation, gain_ev=measured, gain_error=gain_error,
                ok=deviation <= SEAM_FLOOR and gain_error <= GAIN_FLOOR)


def rotation_rows(paths, turns=((2.0, -2.0, 1.0), (-1.5, 1.0, -2.4))) -> list[dict]:
    """The back lens turned by ``turns`` (yaw, pitch, roll degrees, about 3 degrees each): the error left."""
    from ..video import calibrate_dual

    rows = []
    for path in paths:
        for turn in turns:
            src = _source(path, "dual-fisheye", 1920, back_rotate=",".join(str(a) for a in turn), gain=0.5)
            truth = src.projection.lenses(960, 1920)[1].matrix
            found = calibrate_dual(src.render(0, np.random.default_rng(4)))
            got = found.calibration.lenses[1].matrix
            err = float(np.degrees(np.arccos(np.clip((np.trace(got.T @ truth) - 1) / 2, -1, 1))))
            size = float(np.degrees(np.arccos(np.clip((np.trace(truth) - 1) / 2, -1, 1))))
            rows.append(dict(map=Path(path).stem, turn=size, error=err, gain_ev=found.gain_ev,
                             ok=err <= ROTATION_FLOOR))
    return rows


def _clusters(directions, link_deg) -> np.ndarray:
    """Single-linkage cluster label of each direction (angles under ``link_deg`` joined)."""
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    chord = 2 * np.sin(np.radians(link_deg) / 2)
    pairs = cKDTree(directions).query_pairs(chord, output_type="ndarray")
    import scipy.sparse as sp

    n = len(directions)
    graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else \
        sp.coo_matrix((n, n))
    return connected_components(graph, directed=False)[1]


def seam_sun_row(path, n=64) -> dict:
    """A sun in the middle of the overlap ring: clusters of the lights within 10 degrees of it."""
    src = _source(path, "dual-fisheye", 1920)
    rgb = src.render(0, np.random.default_rng(5))
    env = EnvMap(rgb, src.projection)
    sun = normalize(np.array([1.0, 0.05, 0.02]))
    sigma = np.radians(1.5)
    lobe = np.exp((env.directions @ sun - 1.0) / sigma ** 2)
    peak = 5.0 * env.total_luminance / (2 * np.pi * sigma ** 2)
    env = env.with_rgb(rgb + (lobe * peak).astype(np.float32)[..., None])
    lights = generate_lights(env, n)
    near = np.flatnonzero(lights.directions @ sun >= np.cos(np.radians(10.0)))
    labels = _clusters(lights.directions[near], 2.5)
    power = luminance(lights.rgb[near])
    share = np.bincount(labels, weights=power) / max(power.sum(), 1e-30)
    count = int(np.count_nonzero(share >= 0.1))
    return dict(map=Path(path).stem, lights_near=len(near), clusters=count, ok=count == 1)


def speed_row(path, frames=20) -> dict:
    """Frames a second on one core: lens matching, map, default stream (72), 5000 progressive weak lights."""
    from threadpoolctl import threadpool_limits

    from ..sampling import Sampler
    from ..temporal import LightStream
    from ..video import Frame, FrameMaker

    src = _source(path, "dual-fisheye", 1920)
    rng = np.random.default_rng(6)
    pictures = [src.render(0, rng) for _ in range(frames + 1)]
    maker = FrameMaker("bench", projection="dual-fisheye")
    stream = LightStream(72)
    with threadpool_limits(limits=1):
        first = maker.make(pictures[0], "bench#0")
        sampler = Sampler(first)
        stream.push(Frame(0, 0.0, first, "bench#0"))
        generate_lights(first, 5000, method="progressive", sampler=sampler)
        t, c = time.perf_counter(), time.process_time()
        for i, rgb in enumerate(pictures[1:], start=1):
            env = maker.make(rgb, f"bench#{i}")
            stream.push(Frame(i, i / 22.0, env, f"bench#{i}"))
            sampler.update(env)
            generate_lights(env, 5000, method="progressive", sampler=sampler)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
    return dict(frames=frames, fps=frames / wall, fps_cpu=frames / cpu, ok=frames / wall >= FPS_FLOOR)


def rig_row(path, n=64, offset=7, width=480, normals=500, seeds=(0, 1, 2, 3)) -> dict:
    """Two back-to-back 185-degree fish-eyes, the second started ``offset`` frames late (a cross-fade to sync on):
    the offset found from the content, and the lights of the merged sphere against those of one camera seeing the
    whole sphere (a lat-long of the same scene frame), both against the lat-long's exact irradiance.

    Both errors are the RMS over the noise draws ``seeds`` (each camera its own draw): with 1 % noise a pixel a
    small sun's energy moves by 0.1 to 0.3 % from one draw to the next (sunrise: one full-sphere camera's 64-light
    error 0.0014 to 0.0031 over four draws), so one draw of each compared a coin flip, not the rig."""
    import json
    import tempfile
    import warnings

    from ..errors import EnvlightsWarning
    from ..video import RigSource, SyntheticSource

    nrm = fibonacci_sphere(normals)
    e_rig, e_one, offsets, truth = [], [], [], None
    for seed in seeds:
        spec = (f"synthetic:crossfade?hold=10&fade=12&projection=fisheye&fov=185&width={width}&frames=40"
                f"&noise=0.01&map={path}")
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore", EnvlightsWarning)
            rig = Path(tmp) / "rig.json"
            rig.write_text(json.dumps({"cameras": [{"name": "up", "source": spec + f"&seed={2 * seed}"}, {
                "name": "down", "source": spec + f"&camera_rotate=0,180,0&start={offset}&seed={2 * seed + 1}"}]}))
            src = RigSource(rig, width=1024)
            merged = next(iter(src)).envmap                      # the rig's frame 0 = scene frame `offset`
            single = SyntheticSource("crossfade", hold=10, fade=12, map=str(path), width=1024, frames=offset + 1,
                                     noise=0.01, seed=100 + seed)
            full = list(single)[offset].envmap
        if truth is None:
            truth = exact_irradiance(single.source_map(), nrm)
        offsets.append(src.offsets[1])
        e_rig.append(_error(generate_lights(merged, n), nrm, truth))
        e_one.append(_error(generate_lights(full, n), nrm, truth))
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    ratio = rms(e_rig) / rms(e_one)
    return dict(map=Path(path).stem, offset=offsets[0], offsets=offsets, expected=offset, rig=rms(e_rig),
                single=rms(e_one), draws=len(seeds), ratio=ratio,
                ok=all(o == offset for o in offsets) and ratio <= 1.2)


#: The parts of the bench, in order.
PARTS = ("irradiance", "seam", "rotation", "sun", "rig", "speed")


def cameras_bench(folder=None, quick: bool = False, progress=print, parts=PARTS, maps: int | None = None) -> dict:
    """Everything ``envlights bench cameras`` prints, as a dict (``parts``: a subset of :data:`PARTS`; ``maps``:
    the first that many of :func:`bench_maps`)."""
    import os

    paths = bench_maps(folder)
    if quick:
        paths = paths[:1]
    if maps is not None:
        paths = paths[:maps]
    res = {"machine": machine(), "load": os.getloadavg(), "maps": [p.name for p in paths]}
    runs = {"irradiance": lambda: irradiance_rows(paths, progress=progress), "seam": seam_row,
            "rotation": lambda: rotation_rows(paths[:2]), "sun": lambda: [seam_sun_row(p) for p in paths[:2]],
            "rig": lambda: [rig_row(p) for p in paths[:2]], "speed": lambda: speed_row(paths[0])}
    for part in PARTS:
        if part in parts:
            progress(f"{part} ...")
            res[part] = runs[part]()
    res["load_after"] = os.getloadavg()
    return res


def format_cameras(res) -> str:
    ok = lambda v: "PASS" if v else "FAIL"  # noqa: E731
    lines = ["| map | tuned on | comparison | n | camera E | lat-long E | ratio (<= 1.1) | | camera vs its own "
             "frame | path ratio (<= 1.1) | | frame's own E (no lights) | noise-free frame: own E | noise-free: "
             "camera E (ratio) | noise-free: path ratio | lat-long E, same noise |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res.get("irradiance", []):
        lines.append(f"| {r['map']} | {'yes' if r['tuned'] else 'no'} | {r['what']} | {r['n']} | {r['camera']:.5f} | "
                     f"{r['latlong']:.5f} | {r['ratio']:.3f} | {ok(r['ok'])} | {r['own']:.5f} | "
                     f"{r['path_ratio']:.3f} | {ok(r['path_ok'])} | {r['frame']:.5f} | {r['frame_clean']:.6f} | "
                     f"{r['clean']:.5f} ({r['clean_ratio']:.3f}) | {r['clean_path_ratio']:.3f} | {r['noisy']:.5f} |")
    lines += ["", "| floor | measured | |", "|---|---|---|"]
    s = res.get("seam")
    if s:
        lines += [f"| seam: uniform sky, back lens +0.5 EV: merged within 1 % of uniform | largest deviation "
                  f"{s['deviation']:.2e} | {ok(s['deviation'] <= SEAM_FLOOR)} |",
                  f"| seam: gain within 0.02 EV (1 % noise) | {s['gain_ev']:+.4f} EV (error {s['gain_error']:.4f}) | "
                  f"{ok(s['gain_error'] <= GAIN_FLOOR)} |"]
    for r in res.get("rotation", []):
        lines.append(f"| rotation: back lens turned {r['turn']:.2f} deg ({r['map']}) found within 0.1 deg | "
                     f"error {r['error']:.3f} deg | {ok(r['ok'])} |")
    for r in res.get("sun", []):
        lines.append(f"| sun behind the seam ({r['map']}): one cluster | {r['clusters']} cluster(s) of the "
                     f"{r['lights_near']} lights within 10 deg | {ok(r['ok'])} |")
    for r in res.get("rig", []):
        lines.append(f"| two-camera rig ({r['map']}), {r['expected']}-frame offset found exactly; lights within 1.2x "
                     f"a single full-sphere camera's error (RMS over {r.get('draws', 1)} noise draws) | offsets "
                     f"{r.get('offsets', [r['offset']])}; E {r['rig']:.5f} vs {r['single']:.5f} ({r['ratio']:.2f}x) | "
                     f"{ok(r['ok'])} |")
    sp = res.get("speed")
    if sp:
        lines.append(f"| speed: 1920x960 dual fish-eye -> 72 (default stream) + 5000 lights, one core, >= 20 "
                     f"frames/s | {sp['fps']:.1f} frames/s wall ({sp['fps_cpu']:.1f} CPU) | {ok(sp['ok'])} |")
    return "\n".join(lines)
