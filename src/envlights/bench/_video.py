"""``envlights bench video``: flicker, mean error, delay and light motion on synthetic video; speed; memory.

Every figure of issue 8's "What it must show" is measured here, on the synthetic sequences of
:class:`envlights.video.SyntheticSource` made from the shipped ``city.exr``:

* ``static`` -- the map still, camera noise 2 % and exposure jitter 1 % (lat-long 256 x 128);
* ``turn`` -- the map turning 0.5 degrees a frame about +y, 240 frames, lat-long 256 x 128 and fish-eye 320 x 240;
* ``moving-light`` -- a bright small light (as bright as the map) crossing the sky 0.5 degrees a frame;
* ``lamp`` -- a lamp switching on and off every 24 frames;
* ``cross-fade`` -- city to forest and back.

Rows: the default stream (what ``envlights video`` writes by default: the stable lights of
:class:`envlights.temporal.StableLights`), each filter of :data:`envlights.temporal.FILTERS` on ``progressive``
(flow warp), and the baselines (the core's progressive frame by frame = "unfiltered sampling", per-frame median
cut, warm-started accurate, stable lights with 8 key lights). Columns: flicker (:func:`envlights.metrics.flicker`,
128 shadow probes), mean error of the irradiance (256 normals), delay (frames the output lags the input) and the
99th percentile and maximum angle a light moves a step. Then the floors of the issue for the default stream, PASS
or FAIL, the light-motion floors for the smooth progressive stream too, the speed on one core (threadpoolctl
limit 1) and the memory over a 10 000-frame stream.
"""
from __future__ import annotations

import time

from ..metrics import video_scores, video_truth
from ..temporal import DEFAULT_FILTER, DEFAULT_METHOD, FILTERS, LightStream, default_filter
from ._common import machine

#: The sequences: name -> SyntheticSource options.
SEQUENCES = {
    "static": dict(scene="static", width=256),
    "turn": dict(scene="turn", width=256),
    "turn-fisheye": dict(scene="turn", projection="fisheye", width=320, height=240),
    "moving-light": dict(scene="moving-light", width=256),
    "lamp": dict(scene="lamp", width=256),
    "cross-fade": dict(scene="crossfade", width=256),
}

#: Sequences that move (the floors: no more flicker than unfiltered sampling or per-frame median cut).
MOVING = ("turn", "turn-fisheye", "moving-light", "lamp", "cross-fade")

#: The turning sequences (the floors on light motion).
TURNS = ("turn", "turn-fisheye")

#: Rows of the table: label -> (method, filter, stream options).
BASELINES = {
    "progressive, frame by frame (cdf warp) = unfiltered": ("progressive", "none", {"warp": "cdf"}),
    "progressive, frame by frame (flow warp)": ("progressive", "none", {"warp": "flow"}),
    "median-cut, frame by frame (matched)": ("median-cut", "none", {}),
    "accurate, warm-started, frame by frame": ("accurate", "none", {}),
    "stable lights + 8 key lights": ("stable", "none", {"keys": 8}),
}
UNFILTERED = "progressive, frame by frame (cdf warp) = unfiltered"
MEDIAN_CUT = "median-cut, frame by frame (matched)"


#: The smooth progressive stream (flow warp, one-euro): the floors on light motion are reported for it too.
SMOOTH_PROGRESSIVE = f"progressive + {DEFAULT_FILTER}"


def _configs(n, method):
    rows = {default_label(): (DEFAULT_METHOD, "default", {})}
    rows.update({f"{method} + {f}": (method, f, {}) for f in FILTERS})
    rows.update(BASELINES)
    return rows


def _run(frames, n, method, filt, options):
    stream = LightStream(n, method, filt, **options)
    out = []
    t = time.process_time()
    for f in frames:
        out += stream.push(f)
    out += stream.flush()
    return out, (time.process_time() - t) / len(frames), stream.delay


def quality_table(n: int = 64, frames: int = 240, method: str = "progressive", sequences=None, progress=True):
    """Scores of every row on every sequence: ``{sequence: {row: {flicker, mean_error, move_p99, move_max,
    delay, cpu_ms}}}``."""
    from tqdm import tqdm

    from ..video import SyntheticSource

    seqs = {k: v for k, v in SEQUENCES.items() if sequences is None or k in sequences}
    rows = _configs(n, method)
    out = {}
    bar = tqdm(total=len(seqs) * (len(rows) + 1), disable=not progress, desc="bench video", leave=False)
    for name, opts in seqs.items():
        bar.set_postfix_str(f"{name}: frames and exact integrals")
        src = SyntheticSource(opts["scene"], frames=frames, **{k: v for k, v in opts.items() if k != "scene"})
        video = list(src)
        truth = video_truth(video)
        bar.update()
        res = {}
        for label, (m, f, o) in rows.items():
            bar.set_postfix_str(f"{name}: {label}")
            sets, cpu, delay = _run(video, n, m, f, o)
            r = video_scores(sets, truth)
            r.update(delay=delay, cpu_ms=cpu * 1e3)
            res[label] = r
            bar.update()
        out[name] = res
        del video, truth
    bar.close()
    return out


def default_label():
    """The row of what ``envlights video`` writes by default."""
    return f"{DEFAULT_METHOD} + {default_filter(DEFAULT_METHOD)} (default)"


def floors(table) -> list[dict]:
    """The issue's floors for the default stream, each with the measured value and PASS / FAIL; then the light
    motion floors for the smooth progressive stream (flow warp, one-euro), which the issue asks to report too."""
    d = default_label()
    rows = []
    for seq, res in table.items():
        got = res[d]
        unf, mc = res[UNFILTERED], res[MEDIAN_CUT]
        if seq == "static":
            for ref, lab in ((unf, "unfiltered"), (mc, "median cut")):
                ratio = got["flicker"] / ref["flicker"]
                rows.append(dict(floor=f"{seq}: flicker <= 1/3 of {lab}", value=f"{ratio:.2f} x "
                                 f"({got['flicker']:.5f} / {ref['flicker']:.5f})", ok=ratio <= 1 / 3))
        else:
            for ref, lab in ((unf, "unfiltered"), (mc, "median cut")):
                ratio = got["flicker"] / ref["flicker"]
                rows.append(dict(floor=f"{seq}: flicker <= {lab}", value=f"{ratio:.2f} x "
                                 f"({got['flicker']:.5f} / {ref['flicker']:.5f})", ok=ratio <= 1.0))
        ratio = got["mean_error"] / unf["mean_error"]
        rows.append(dict(floor=f"{seq}: mean error <= 1.3 x unfiltered", value=f"{ratio:.2f} x "
                         f"({got['mean_error']:.4f} / {unf['mean_error']:.4f})", ok=ratio <= 1.3))
        if seq in TURNS:
            rows.append(dict(floor=f"{seq}: 99 % of light moves <= 1 degree", value=f"p99 {got['move_p99']:.2f} deg",
                             ok=got["move_p99"] <= 1.0))
            rows.append(dict(floor=f"{seq}: no light move > 3 degrees", value=f"max {got['move_max']:.2f} deg",
                             ok=got["move_max"] <= 3.0))
    for seq in TURNS:
        got = table.get(seq, {}).get(SMOOTH_PROGRESSIVE)
        if got is None:
            continue
        rows.append(dict(floor=f"{seq}, {SMOOTH_PROGRESSIVE} (flow warp): 99 % of light moves <= 1 degree",
                         value=f"p99 {got['move_p99']:.2f} deg", ok=got["move_p99"] <= 1.0))
        rows.append(dict(floor=f"{seq}, {SMOOTH_PROGRESSIVE} (flow warp): no light move > 3 degrees",
                         value=f"max {got['move_max']:.2f} deg", ok=got["move_max"] <= 3.0))
    return rows


# --------------------------------------------------------------------------------------------- speed and memory
def speed(frames: int = 200, repeat: int = 3) -> list[dict]:
    """Frames a second on one core (threadpoolctl limit 1) of a 320 x 240 fish-eye stream: 72 progressive lights
    (flow warp, one-euro: the issue's floor), 72 lights of the default stream (stable lights), and 64 ``accurate``
    lights (warm-started, one-euro). The frames are made beforehand; the best of ``repeat`` runs of wall time (and
    the process's CPU time) after a warm-up run (the first frame, which sets the stream up, is not timed)."""
    from threadpoolctl import threadpool_limits

    from ..video import SyntheticSource

    video = list(SyntheticSource("turn", frames=frames, projection="fisheye", width=320, height=240))
    rows = []
    with threadpool_limits(limits=1):
        for what, n, method, floor in (("progressive", 72, "progressive", 200.0),
                                       (f"{DEFAULT_METHOD} (default)", 72, DEFAULT_METHOD, 200.0),
                                       ("accurate", 64, "accurate", 50.0)):
            walls, cpus = [], []
            for k in range(repeat + 1):
                stream = LightStream(n, method)
                stream.push(video[0])                      # set-up (resampling geometry, cold start) not timed
                t, c = time.perf_counter(), time.process_time()
                for f in video[1:]:
                    stream.push(f)
                stream.flush()
                if k:
                    walls.append(time.perf_counter() - t)
                    cpus.append(time.process_time() - c)
            fps_wall = (len(video) - 1) / min(walls)
            fps_cpu = (len(video) - 1) / min(cpus)
            rows.append(dict(what=f"320x240 fish-eye -> {n} {what} lights, {stream.filter.name}", fps=fps_wall,
                             fps_cpu=fps_cpu, floor=floor, ok=fps_wall >= floor))
    return rows


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def memory(frames: int = 10_000, checkpoint: int = 1000) -> dict:
    """RSS growth over a ``frames``-frame synthetic stream (default method and filter, 72 lights, a small
    fish-eye turning map): the RSS after ``checkpoint`` frames and at the end, and their difference."""
    from ..video import SyntheticSource

    src = SyntheticSource("turn", frames=frames, projection="fisheye", width=96, height=96, noise=0.02)
    stream = LightStream(72)
    rss = {}
    count = 0
    for f in src:
        count += len(stream.push(f))
        if f.index + 1 == checkpoint:
            rss["start"] = _rss()
    count += len(stream.flush())
    rss["end"] = _rss()
    growth = rss["end"] - rss["start"]
    return dict(frames=frames, outputs=count, rss_start_mb=rss["start"] / 2 ** 20, rss_end_mb=rss["end"] / 2 ** 20,
                growth_mb=growth / 2 ** 20, ok=growth <= 2 * 2 ** 20 and count == frames)


# --------------------------------------------------------------------------------------------- tables
def format_table(table) -> str:
    lines = []
    for seq, res in table.items():
        lines.append(f"\n{seq}")
        lines.append("| lights | flicker | mean error | delay (frames) | light move p99 (deg) | max (deg) | cpu ms/frame |")
        lines.append("|---|---|---|---|---|---|---|")
        for label, r in res.items():
            lines.append(f"| {label} | {r['flicker']:.5f} | {r['mean_error']:.4f} | {r['delay']} | "
                         f"{r['move_p99']:.2f} | {r['move_max']:.2f} | {r['cpu_ms']:.1f} |")
    return "\n".join(lines)


def format_floors(rows) -> str:
    lines = ["| floor (default stream) | measured | |", "|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['floor']} | {r['value']} | {'PASS' if r['ok'] else 'FAIL'} |")
    return "\n".join(lines)


def format_speed(rows, mem=None) -> str:
    lines = ["| one core | frames/s (wall, best) | frames/s (CPU time) | floor | |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['what']} | {r['fps']:.0f} | {r['fps_cpu']:.0f} | >= {r['floor']:.0f} | "
                     f"{'PASS' if r['ok'] else 'FAIL'} |")
    if mem:
        lines.append(f"| memory over {mem['frames']} frames: RSS {mem['rss_start_mb']:.1f} MB after 1000, "
                     f"{mem['rss_end_mb']:.1f} MB at the end | growth {mem['growth_mb']:+.2f} MB | | <= 2 MB | "
                     f"{'PASS' if mem['ok'] else 'FAIL'} |")
    return "\n".join(lines)


def video_bench(n: int = 64, frames: int = 240, sequences=None, memory_frames: int = 10_000, progress=True) -> dict:
    """Everything ``envlights bench video`` prints, as a dict (tables, floors, speed, memory, machine)."""
    table = quality_table(n, frames, sequences=sequences, progress=progress)
    result = {"machine": machine(), "n": n, "frames": frames, "default_method": DEFAULT_METHOD,
              "default_filter": default_filter(DEFAULT_METHOD), "table": table,
              "floors": floors(table), "speed": speed()}
    result["memory"] = memory(memory_frames) if memory_frames else None
    return result
