"""The floors of ``envlights bench video`` on sequences made from maps the benchmark does not use (hold-out).

The bench's synthetic sequences (:data:`envlights.bench._video.SEQUENCES`: static with camera noise, turn (lat-long),
moving light, lamp, cross-fade -- to the shipped forest, or to the shipped city from forest) made from each map of ``../shared/data/hdri`` instead of the shipped city map; for each, the default stream
(``envlights video``'s) against unfiltered progressive sampling (CDF warp, frame by frame) and per-frame median cut,
with the same metrics (:func:`envlights.metrics.video_scores`), n = 64, 240 frames. Prints a Markdown table.

    PYTHONPATH=src python scripts/video_holdout.py [--maps sunset,forest,...] [--sequences static,lamp,...]
"""
from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from envlights.bench._video import SEQUENCES
from envlights.metrics import video_scores, video_truth
from envlights.temporal import DEFAULT_METHOD, LightStream
from envlights.video import SyntheticSource
from envlights.video._synthetic import _shipped

HDRI = Path(__file__).resolve().parents[2] / "shared" / "data" / "hdri"


def _scores(video, truth, n, method, filt, **options):
    stream = LightStream(n, method, filt, **options)
    sets = [s for f in video for s in stream.push(f)] + stream.flush()
    return video_scores(sets, truth)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", default="sunset,forest,interior,studio,night")
    ap.add_argument("--sequences", default="static,turn,moving-light,lamp,cross-fade")
    ap.add_argument("-n", type=int, default=64)
    ap.add_argument("--frames", type=int, default=240)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    print(f"hold-out: bench video's sequences made from {HDRI}, n = {args.n}, {args.frames} frames; the default "
          f"stream ({DEFAULT_METHOD}) against unfiltered progressive (cdf warp, frame by frame) and per-frame "
          f"median cut (matched)\n")
    print("| sequence | map | default flicker | unfiltered | median cut | flicker ratios (unfiltered, median cut) "
          "| error / unfiltered |")
    print("|---|---|---|---|---|---|---|")
    for seq in args.sequences.split(","):
        opts = dict(SEQUENCES[seq])
        scene = opts.pop("scene")
        for name in args.maps.split(","):
            extra = {"map2": str(_shipped("city.exr"))} if scene == "crossfade" and name == "forest" else {}
            video = list(SyntheticSource(scene, frames=args.frames, map=str(HDRI / f"{name}.exr"), **opts, **extra))
            truth = video_truth(video)
            u = _scores(video, truth, args.n, "progressive", "none", warp="cdf")
            m = _scores(video, truth, args.n, "median-cut", "none")
            d = _scores(video, truth, args.n, DEFAULT_METHOD, "default")
            k = 3.0 if seq == "static" else 1.0           # static: at most a third of each
            ratios = [k * d["flicker"] / u["flicker"], k * d["flicker"] / m["flicker"]]
            err = d["mean_error"] / u["mean_error"]
            verdict = lambda x, lim: f"{x:.2f} {'PASS' if x <= lim else 'FAIL'}"     # noqa: E731
            note = " (x 3: floor a third)" if k == 3.0 else ""
            print(f"| {seq} | {name} | {d['flicker']:.5f} | {u['flicker']:.5f} | {m['flicker']:.5f} | "
                  f"{verdict(ratios[0], 1)}, {verdict(ratios[1], 1)}{note} | {verdict(err, 1.3)} |", flush=True)


if __name__ == "__main__":
    main()
