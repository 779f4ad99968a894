"""``envlights bench video``'s lasting-change part: the five sequences of issue 15 and their floors.

Each sequence is a :class:`envlights.video.ChangeSource` made from a real lat-long map (by default the maps of
../shared/data/hdri, where present, else the shipped ones), seen as a lat-long 256 x 128 and as a 180-degree
fish-eye 320 x 240, with 1 % camera noise; each frame's exact lighting is its own pixels
(:func:`envlights.metrics.lasting_truth`). Rows: the default stream, stable lights (the first frame's set, fixed)
and warm-started ``accurate``; columns: :func:`envlights.metrics.lasting_scores`. Floors, for the default stream
on every sequence: error <= 1.5 x accurate's; excess flicker <= 1.2 x accurate's; on ``person`` and
``lamp-switch`` (sources that do not move) excess flicker <= 1.5 x the lower of stable's and accurate's; no jump
(a light carrying >= 2 % of the energy moving more than 3 degrees in a frame where the brightest region did not
move as far). Speed on one core (threadpoolctl), 320 x 240 fish-eye, 64 lights: >= 100 frames/s on a still
scene with noise, >= 50 frames/s on the slowest of the five sequences.
"""
from __future__ import annotations

import time
from pathlib import Path

from ..metrics import lasting_scores, lasting_truth
from ..temporal import DEFAULT_METHOD, LightStream

#: The scene -> the map it is made from (a name in the map folder) and the shipped map used where it is missing.
SCENE_MAPS = {"sun-crossing": ("courtyard", "forest"), "hand-held": ("interior", "city"),
              "person": ("interior", "studio"), "lamp-switch": ("night", "city"), "pan": ("sunset", "studio")}
#: The projections: name -> ChangeSource options.
PROJECTIONS = {"latlong": dict(projection="latlong", width=256),
               "fisheye": dict(projection="fisheye", width=320, height=240)}
#: Rows: label -> (method, filter).
ROWS = {f"{DEFAULT_METHOD} (default)": (DEFAULT_METHOD, "none"), "stable": ("stable", "none"),
        "accurate, warm-started": ("accurate", "none")}
STILL_SOURCES = ("person", "lamp-switch")


def _map(scene: str, hdri):
    from ..maps import shipped_maps

    name, fallback = SCENE_MAPS[scene]
    if hdri is not None and (Path(hdri) / f"{name}.exr").is_file():
        return Path(hdri) / f"{name}.exr"
    return next(p for p in shipped_maps() if p.stem == fallback)


def lasting_table(n: int = 64, hdri=None, scenes=None, projections=None, frames=None, progress=True) -> dict:
    """``{sequence: {"map": name, "rows": {row: scores + cpu_ms}}}`` over the lasting-change sequences."""
    import warnings

    from tqdm import tqdm

    from ..errors import EnvlightsWarning
    from ..video import ChangeSource

    scenes = list(scenes or SCENE_MAPS)
    projections = list(projections or PROJECTIONS)
    out = {}
    bar = tqdm(total=len(scenes) * len(projections) * (len(ROWS) + 1), disable=not progress, desc="lasting changes",
               leave=False)
    for scene in scenes:
        path = _map(scene, hdri)
        for proj in projections:
            bar.set_postfix_str(f"{scene} {proj}: frames and exact integrals")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", EnvlightsWarning)            # the maps' few negative pixels
                video = list(ChangeSource(scene, map=path, frames=frames, **PROJECTIONS[proj]))
            truth = lasting_truth(video)
            bar.update()
            rows = {}
            for label, (method, filt) in ROWS.items():
                bar.set_postfix_str(f"{scene} {proj}: {label}")
                stream = LightStream(n, method, filt)
                t = time.process_time()
                sets = []
                for f in video:
                    sets += stream.push(f)
                sets += stream.flush()
                r = lasting_scores(sets, truth)
                r["cpu_ms"] = (time.process_time() - t) / len(video) * 1e3
                rows[label] = r
                bar.update()
            out[f"{scene}, {proj}"] = {"map": path.stem, "scene": scene, "rows": rows}
            del video, truth
    bar.close()
    return out


def lasting_floors(table) -> list[dict]:
    """Issue 15's floors for the default stream on every sequence, each with the value and PASS / FAIL."""
    d, acc, stable = list(ROWS)[0], "accurate, warm-started", "stable"
    rows = []
    for seq, res in table.items():
        r = res["rows"]
        got, a, s = r[d], r[acc], r[stable]
        ratio = got["error"] / a["error"] if a["error"] > 0 else float("inf")
        rows.append(dict(floor=f"{seq}: error <= 1.5 x accurate's", value=f"{ratio:.2f} x ({got['error']:.4f} / "
                         f"{a['error']:.4f})", ok=ratio <= 1.5))
        rows.append(_flicker_floor(seq, "accurate's", got, a["excess_flicker"], 1.2))
        if res["scene"] in STILL_SOURCES:
            rows.append(_flicker_floor(seq, "the lower of stable's and accurate's", got,
                                       min(a["excess_flicker"], s["excess_flicker"]), 1.5))
        rows.append(dict(floor=f"{seq}: no light carrying >= 2 % moves > 3 degrees (brightest region aside)",
                         value=f"{got['jumps']} jumps, largest energetic move {got['move_max']:.2f} deg",
                         ok=got["jumps"] == 0))
    return rows


def _flicker_floor(seq, what, got, ref, factor) -> dict:
    e = got["excess_flicker"]
    ok = e <= factor * ref
    ratio = f"{e / ref:.2f} x" if ref > 0 else ("0 = 0" if e == 0 else "inf x")
    return dict(floor=f"{seq}: excess flicker <= {factor} x {what}", value=f"{ratio} ({e:.3g} / {ref:.3g})", ok=ok)


def lasting_speed(n: int = 64, hdri=None, frames: int = 200, repeat: int = 3) -> list[dict]:
    """Frames a second on one core of the default stream on 320 x 240 fish-eye frames: a still scene with 1 %
    noise (floor 100) and each lasting-change sequence (the slowest: floor 50); best of ``repeat`` runs of
    ``frames`` frames after a warm-up (the first frame, which sets the stream up, is not timed)."""
    import warnings

    from threadpoolctl import threadpool_limits

    from ..errors import EnvlightsWarning
    from ..video import ChangeSource

    cases = {"still, 1 % noise": ("person", dict(start=10 ** 9))}
    cases.update({scene: (scene, {}) for scene in SCENE_MAPS})
    rows = []
    with threadpool_limits(limits=1):
        for label, (scene, extra) in cases.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", EnvlightsWarning)
                src = ChangeSource(scene, map=_map(scene, hdri), **PROJECTIONS["fisheye"], **extra)
                video = [f for f, _ in zip(src, range(frames + 1))]
            best = float("inf")
            for _ in range(repeat):
                stream = LightStream(n)
                stream.push(video[0])
                t = time.perf_counter()
                for f in video[1:]:
                    stream.push(f)
                best = min(best, time.perf_counter() - t)
            rows.append(dict(what=label, fps=(len(video) - 1) / best))
    still, moving = rows[0], rows[1:]
    worst = min(moving, key=lambda r: r["fps"])
    still.update(floor=100.0, ok=still["fps"] >= 100.0)
    for r in moving:
        r.update(floor=50.0 if r is worst else None, ok=r["fps"] >= 50.0 if r is worst else None)
    return rows


def format_lasting(table, floors=None, speed=None) -> str:
    lines = ["| sequence (map) | lights | error | excess flicker | largest energetic move (deg) | jumps | cpu ms/frame |",
             "|---|---|---|---|---|---|---|"]
    for seq, res in table.items():
        for label, r in res["rows"].items():
            lines.append(f"| {seq} ({res['map']}) | {label} | {r['error']:.4f} | {r['excess_flicker']:.3g} | "
                         f"{r['move_max']:.2f} | {r['jumps']} | {r['cpu_ms']:.1f} |")
    if floors:
        lines += ["", "| floor (default stream) | measured | |", "|---|---|---|"]
        lines += [f"| {r['floor']} | {r['value']} | {'PASS' if r['ok'] else 'FAIL'} |" for r in floors]
    if speed:
        lines += ["", "| one core, 320x240 fish-eye, 64 lights, default stream | frames/s | floor | |", "|---|---|---|---|"]
        for r in speed:
            floor = "" if r["floor"] is None else f">= {r['floor']:.0f}"
            verdict = "" if r["ok"] is None else ("PASS" if r["ok"] else "FAIL")
            lines.append(f"| {r['what']} | {r['fps']:.0f} | {floor} | {verdict} |")
    return "\n".join(lines)


def lasting_bench(n: int = 64, hdri=None, progress=True) -> dict:
    """The lasting-change table, its floors and the speed rows, with the machine."""
    from ._common import machine

    table = lasting_table(n, hdri, progress=progress)
    return {"machine": machine(), "n": n, "table": table, "floors": lasting_floors(table),
            "speed": lasting_speed(n, hdri)}
