"""``envlights bench [speed|quality|motion|render]``: the benchmarks that measure every figure the README states."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..bench import (MOTION_METHODS, QUALITY_METHODS, default_maps, format_motion, format_quality, format_ratios,
                     format_speed, format_targets, machine, motion, plot_quality, quality, speed)
from ..bench import (accurate_steps, format_accurate_steps, format_accurate_vs_variance_min, format_lights,
                     lights_quality, lights_speed)
from ..bench import format_gl_accuracy, format_gl_speed, gl_accuracy, gl_baseline, gl_floors, gl_speed, load_average
from ..bench import SPEED_COUNTS, SPEED_SIZES, gl_cuts_speed
from ..errors import EnvlightsError
from ..io import OutputPlan, write_json
from ..lights import METHODS, generate_lights
from ..render import PLOT_SUFFIXES, SHEET_SUFFIXES, bench_render
from ._checks import bounded_int, check_light_count, check_map_options, method_list
from ._common import (_ints, _positive_float, _positive_int, _size, add_map_arguments, check_writable, load_map,
                      require_matplotlib)

#: The most timed runs --repeat takes (bench speed keeps a 256 x 128 frame, 0.4 MB, for each).
MAX_REPEAT = 10_000
#: The most samples per pixel --spp takes (Mitsuba counts them in 32 bits; a 2^20-sample reference is hours).
MAX_SPP = 2 ** 20


def add_parser(sub) -> None:
    """Register ``bench`` and its benchmarks on the sub-command parsers ``sub``."""
    b = sub.add_parser("bench", help="benchmarks: speed (default), quality, motion, render",
                       description="Benchmarks. 'envlights bench' alone runs 'bench speed'.")
    b.set_defaults(func=cmd_bench_speed, map=None, repeat=50, json=None, big=True, big_dir=None)
    bsub = b.add_subparsers(dest="bench", metavar="BENCH")
    sp = bsub.add_parser("speed", help="time the sampling on one core and print a table")
    sp.add_argument("--map", help="map to time with (default: the first map the repository ships)")
    sp.add_argument("--repeat", type=bounded_int(1, MAX_REPEAT, "a whole number of runs"), default=50,
                    help="timed runs per figure (default 50)")
    sp.add_argument("--json", help="also write the rows as JSON")
    sp.add_argument("--big", action=argparse.BooleanOptionalAction, default=True,
                    help="also time 8192 x 4096 and 16384 x 8192 maps to 64 lights, reading included, with their "
                         "peak memory (default; about 3 minutes, 5 GiB of memory free needed; --no-big skips them)")
    sp.add_argument("--big-dir", metavar="DIR", help="where the big test maps are made once and kept "
                                                     "(default: $TMPDIR/envlights-bench)")
    sp.set_defaults(func=cmd_bench_speed)

    q = bsub.add_parser("quality", help="accuracy against the exact ground truth, per map and geometric mean",
                        description="Relative RMS error of irradiance E and glossy G_s over 1000 normals, power "
                                    "spread, energy error and time, for each method, map and n; then the error "
                                    "ratios of E: accurate / median-cut and progressive / iid (the core targets), "
                                    "and each method against the strongest baseline of its kind: accurate / "
                                    "variance-min, progressive / halton-latlong.")
    _add_run_arguments(q, [16, 64, 256], QUALITY_METHODS)
    q.add_argument("--plot", help="write error against n (log-log) as PNG (needs matplotlib: envlights[plot])")
    q.add_argument("--no-lights", action="store_true",
                   help="skip the rows of angular cuts, strong + weak lights and clustering")
    q.add_argument("--accurate-steps", action="store_true",
                   help="also measure accurate with its power fit and its starts on and off")
    q.set_defaults(func=cmd_bench_quality)

    mo = bsub.add_parser("motion", help="how far light k moves when the map changes a little (exposure, noise, turn)",
                         description="Two frames: a map and the map changed a little (unchanged, an exposure "
                                     "change, relative Gaussian noise, a turn by whole pixels about +y); n lights "
                                     "from each with every method; the largest and the 99th-percentile angle "
                                     "(degrees) that light k moves. Light k of frame 2: the same sequence point "
                                     "(progressive, halton-latlong, iid), the warm start (accurate), or the "
                                     "matched light (median-cut, variance-min; --order index: the same index).")
    _add_run_arguments(mo, [256], MOTION_METHODS)
    mo.add_argument("--width", type=_positive_int, default=256,
                    help="lat-long width the frames are made at (default 256: a pixel is 1.41 degrees)")
    mo.add_argument("--exposure", type=_positive_float, default=1.1, help="exposure factor (default 1.1)")
    mo.add_argument("--noise", type=_positive_float, default=0.01,
                    help="relative Gaussian noise per pixel and channel (default 0.01)")
    mo.add_argument("--turn", type=_positive_int, default=1, help="turn in whole pixels (default 1)")
    mo.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    mo.add_argument("--order", choices=("match", "index"), default="match",
                    help="correspondence of region lights (median-cut, variance-min): matched (default) or index")
    mo.set_defaults(func=cmd_bench_motion)

    r = bsub.add_parser("render", help="reference renders with Mitsuba 3 (needs envlights[reference])",
                        description="Render a built-in scene (spheres on a plane) under the map and under light "
                                    "sets with Mitsuba 3; print the relative RMS image error over geometry pixels "
                                    "and write the images side by side.")
    r.add_argument("map", nargs="?", help="map (default: the first map the repository ships)")
    r.add_argument("-n", type=_positive_int, default=64, help="number of lights (default 64)")
    r.add_argument("--methods", type=method_list(METHODS), default="accurate,progressive,median-cut",
                   help="comma-separated methods")
    r.add_argument("--spp", type=bounded_int(1, MAX_SPP, "a whole number of samples"), default=None,
                   help="samples per pixel of the reference")
    r.add_argument("-o", "--output", default="render.png", help="PNG to write (default render.png)")
    r.add_argument("--renderer", choices=("mitsuba", "gl"), default="mitsuba",
                   help="mitsuba: light sets against the map's reference (default); gl: the real-time renderer's "
                        "speed (ms a frame by pass) and accuracy against Mitsuba")
    r.add_argument("--gl-parts", default="speed,accuracy",
                   help="with --renderer gl: some of speed, accuracy, shadows (the weak lights' shadows on the "
                        "ground: 216 shadowed vs 72 + 5000 nearest / soft against Mitsuba, at --gl-sizes or "
                        "640x360); default speed,accuracy")
    r.add_argument("--frames", type=_positive_int, default=8, help="with --renderer gl: timed frames per row (8)")
    r.add_argument("--gl-sizes", type=_gl_sizes, default=None, metavar="WxH[,WxH...]",
                   help="with --renderer gl: image sizes of the speed rows (default 320x240,1280x720)")
    r.add_argument("--gl-counts", type=_gl_counts, default=None, metavar="STRONG:WEAK[,...]",
                   help="with --renderer gl: light counts of the speed rows (default 72:0,216:0,72:5000,216:5000)")
    r.add_argument("--gl-upper", action="store_true",
                   help="with --renderer gl: lights from the map's upper hemisphere only, so every strong light "
                        "gets a shadow map (the GPU floor's 1000 shadowed lights)")
    r.add_argument("--gl-cuts", type=_gl_cut_counts, default=(0, 72), metavar="STRONG[,...]|none",
                   help="with --renderer gl: rows of the angular cuts' pass at 320x240 (or the first --gl-sizes), "
                        "beside these many strong lights (default 0,72; none: no cut rows)")
    r.add_argument("--json", help="with --renderer gl: write the rows as JSON")
    add_map_arguments(r)
    r.set_defaults(func=cmd_bench_render)

    v = bsub.add_parser("video", help="light streams on synthetic video: flicker, error, delay, motion, speed, memory",
                        description="Flicker (shadow probes), mean error, delay and light motion of every filter "
                                    "and of per-frame baselines on synthetic sequences made from city.exr; the "
                                    "floors of the default stream (PASS/FAIL); speed on one core; memory over a "
                                    "long stream.")
    v.add_argument("-n", type=_positive_int, default=64, help="lights per frame for the quality table (default 64)")
    v.add_argument("--frames", type=_positive_int, default=240, help="frames a sequence (default 240)")
    v.add_argument("--sequences", help="comma-separated subset of: static, turn, turn-fisheye, moving-light, lamp, "
                                       "cross-fade (default all)")
    v.add_argument("--memory-frames", type=int, default=10_000,
                   help="frames of the memory test (default 10000; 0 skips it)")
    v.add_argument("--json", help="also write the results as JSON")
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    v.set_defaults(func=cmd_bench_video)


    bb = bsub.add_parser("batch", help="batch throughput on 1 and 2 local Dask workers, scheduler overhead",
                         description="Time the batch's map task over COUNT maps (made from the shipped maps) on a "
                                     "local Dask cluster of 1, then 2 worker processes (127.0.0.1), after a warm-up; "
                                     "and the scheduler's overhead per no-op task. Run it on a quiet machine.")
    bb.add_argument("--maps", type=_positive_int, default=16, help="maps a run (default 16)")
    bb.add_argument("-n", type=_positive_int, default=64, help="lights a map (default 64)")
    bb.add_argument("--method", default="accurate", help="light method (default accurate)")
    bb.add_argument("--width", type=_positive_int, default=512, help="map width in pixels (default 512)")
    bb.add_argument("--workers", type=_ints, default=[1, 2], help="worker counts, comma-separated (default 1,2)")
    bb.add_argument("--json", help="also write the results as JSON")
    bb.set_defaults(func=cmd_bench_batch)


def _add_run_arguments(p, ns, methods) -> None:
    """The arguments ``bench quality`` and ``bench motion`` share: maps, -n, --methods, --json, --quiet."""
    p.add_argument("maps", nargs="*", help="lat-long maps (default: the maps the repository ships)")
    p.add_argument("-n", type=_ints, default=list(ns), help="numbers of lights, comma-separated (default "
                                                            + ",".join(map(str, ns)) + ")")
    p.add_argument("--methods", type=method_list(METHODS),
                   help="comma-separated methods, each optionally with options NAME:KEY=VALUE[:KEY=VALUE...], "
                        "e.g. median-cut:centroid=image (default: " + ",".join(methods) + ")")
    p.add_argument("--json", help="write all results as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _distinct_maps(maps) -> None:
    """Refuse a map that is missing or given twice (the same file, whatever the name), before any work."""
    seen = []
    for m in maps:
        p = Path(m)
        if not p.exists():
            raise EnvlightsError(f"{m}: no such file")
        for other in seen:
            try:
                same = os.path.samefile(p, other)
            except OSError:
                same = False
            if same:
                raise EnvlightsError(f"{m}: given twice (also as {other})")
        seen.append(m)


def cmd_bench_speed(args) -> int:
    # checked now, entered only for the write: the big-map rows write their own test maps meanwhile
    plan = OutputPlan({"--json": args.json}, inputs={"--map": args.map or default_maps()[0]})
    rows = speed(args.map, repeat=args.repeat, big=args.big, big_dir=args.big_dir,
                 progress=lambda line: print(f"envlights bench speed: {line}", file=sys.stderr, flush=True))
    rows += lights_speed(args.map, repeat=args.repeat)
    print(f"envlights bench speed -- {machine()}, one core (BLAS limited to 1 thread)")
    print(format_speed(rows))
    with plan:
        if args.json:
            write_json(args.json, {"machine": machine(), "rows": rows})
    return 0


def cmd_bench_quality(args) -> int:
    if args.plot:
        require_matplotlib("--plot")
    methods = args.methods or list(QUALITY_METHODS)
    maps = args.maps or [str(m) for m in default_maps()]
    check_light_count(max(args.n), use="quality")
    with OutputPlan({"--json": args.json, "--plot": args.plot}, inputs={m: m for m in maps},
                    suffixes={"--plot": PLOT_SUFFIXES}):
        _distinct_maps(maps)
        results = quality(maps, args.n, methods, progress=not args.quiet)
        print(f"envlights bench quality -- relative RMS error over 1000 normals -- {results['machine']}")
        print(format_quality(results))
        targets = format_targets(results)
        if targets:
            print("\nerror ratios of E (targets: accurate / median-cut <= 0.6 at n = 16, 64 and <= 1 at 256; "
                  "progressive / iid <= 0.5 at n = 64, 256)")
            print(targets)
        ratios = format_ratios(results)
        if ratios:
            print("\nerror ratios of E to the strongest baseline of each kind (below 1: better than the baseline): "
                  "accurate / variance-min (few lights), progressive / halton-latlong (equal power, progressive)")
            print(ratios)
        print(format_accurate_vs_variance_min(results))
        if not args.no_lights:
            results["lights"] = lights_quality(maps, progress=not args.quiet)
            print(format_lights(results["lights"]))
        if args.accurate_steps:
            results["accurate_steps"] = accurate_steps(maps, args.n, progress=not args.quiet)
            print(format_accurate_steps(results["accurate_steps"]))
        if args.json:
            write_json(args.json, results)
        if args.plot:
            plot_quality(results, args.plot)
    return 0


def cmd_bench_motion(args) -> int:
    methods = args.methods or list(MOTION_METHODS)
    maps = args.maps or [str(m) for m in default_maps()]
    check_light_count(max(args.n), use="quality")
    with OutputPlan({"--json": args.json}, inputs={m: m for m in maps}):
        _distinct_maps(maps)
        results = motion(maps, args.n, methods, width=args.width, exposure=args.exposure, noise=args.noise,
                         turn=args.turn, seed=args.seed, order=args.order, progress=not args.quiet)
        print(f"envlights bench motion -- angle light k moves between a map and the map changed a little, "
              f"{results['width']}x{results['width'] // 2} lat-long (turn {args.turn} px = "
              f"{results['turn_degrees']:.3g} degrees; noise seed {args.seed}) -- {results['machine']}")
        print(format_motion(results))
        if args.json:
            write_json(args.json, results)
    return 0


def cmd_bench_render(args) -> int:
    if args.renderer == "gl":
        return cmd_bench_render_gl(args)
    check_map_options(args)
    check_light_count(args.n, use="render")
    path = args.map or str(default_maps()[0])
    with OutputPlan({"-o": args.output}, inputs={"the map": path}, suffixes={"-o": SHEET_SUFFIXES}):
        envmap = load_map(args, path)
        sets = {m: generate_lights(envmap, args.n, method=m) for m in args.methods}
        errors = bench_render(envmap, sets, out_png=args.output, **({} if args.spp is None else {"spp": args.spp}))
    print(f"envlights bench render -- {envmap.name}, n = {args.n}, relative RMS image error over geometry pixels")
    print("| method | error |\n|---|---|")
    for m, e in errors.items():
        print(f"| {m} | {e:.4f} |")
    if args.output:
        print(f"images: {args.output}")
    return 0


def _gl_sizes(text: str):
    """``WxH[,WxH...]``: one or more image sizes (:func:`_size` each)."""
    return tuple(_size(part) for part in text.split(","))


def _gl_counts(text: str):
    try:
        counts = tuple(tuple(int(v) for v in part.split(":")) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected STRONG:WEAK[,...], got '{text}'") from None
    if not counts or any(len(c) != 2 or c[0] < 1 or c[1] < 0 for c in counts):
        raise argparse.ArgumentTypeError(f"expected STRONG:WEAK[,...] (strong >= 1, weak >= 0), got '{text}'")
    return counts


def _gl_cut_counts(text: str):
    if text.strip().lower() == "none":
        return ()
    try:
        counts = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected STRONG[,...] or none, got '{text}'") from None
    if any(c < 0 for c in counts):
        raise argparse.ArgumentTypeError(f"expected non-negative strong counts, got '{text}'")
    return counts


def cmd_bench_render_gl(args) -> int:
    """``bench render --renderer gl``: speed rows and the accuracy table of the real-time renderer."""
    from ..render.gl import gl_info

    check_writable(args.json)
    parts = {p.strip() for p in args.gl_parts.split(",")}
    if not parts or not parts <= {"speed", "accuracy", "shadows"}:
        raise EnvlightsError(f"--gl-parts '{args.gl_parts}': expected some of speed, accuracy, shadows")
    check_map_options(args)
    path = args.map or str(default_maps()[0])
    envmap = load_map(args, path)
    info = gl_info()
    print(f"envlights bench render --renderer gl -- {envmap.name} -- GL_RENDERER {info['GL_RENDERER']} "
          f"({info['GL_VERSION']}) -- {machine()} -- load average {load_average()}")
    out = {"map": envmap.name, "gl": info, "machine": machine()}
    if "speed" in parts:
        sizes = args.gl_sizes or SPEED_SIZES
        rows = gl_speed(envmap, frames=args.frames, sizes=sizes, counts=args.gl_counts or SPEED_COUNTS,
                        upper=args.gl_upper)
        if args.gl_cuts:
            rows += gl_cuts_speed(envmap, sizes=((320, 240),) if args.gl_sizes is None else sizes[:1],
                                  strong_counts=args.gl_cuts, frames=args.frames)
        out["speed"] = rows
        print("\nspeed: 'spheres' scene, progressive lights (strong + weak: lights.strong_weak), 128^2 shadow maps, "
              "median ms a frame "
              f"({rows[0]['occluder_triangles']} occluder triangles"
              + ("; lights from the map's upper hemisphere" if args.gl_upper else "") + "; strong (with maps): "
              "lights below the horizon are dropped under the floor"
              + ("; cuts rows: envlights.lights.angular_cuts defaults (unshadowed alone; beside strong lights of the "
                 "map's concentrated part, each sharing its nearest strong light's shadow)" if args.gl_cuts else "")
              + ")")
        print(format_gl_speed(rows))
        from ..render.gl import is_software

        for line in gl_floors(rows, software=is_software()):
            print(line)
        if args.gl_sizes is not None or args.gl_counts is not None:
            print(f"load average after: {load_average()}")
            if args.json:
                write_json(args.json, out)
            return 0                 # a custom configuration: no brute-force comparison
        base = gl_baseline(envmap)
        out["baseline"] = base
        one, ours = base["one pass per light"], base["envlights"]
        print(f"216 lights at 320x240, timed alternately: one pass per light (a brute-force loop: these shaders, "
              f"passes of one light) "
              f"{one['frame_ms']:.0f} ms ({one['cpu_ms']:.0f} ms CPU), envlights {ours['frame_ms']:.0f} ms "
              f"({ours['cpu_ms']:.0f} ms CPU): {base['speedup']:.2f} x faster ({base['speedup_cpu']:.2f} x in CPU "
              f"time; the 5 frames/s floor is 2.3 x the issue's 460 ms brute-force figure)")
        print(f"load average after: {load_average()}")
    if "accuracy" in parts:
        methods = tuple(args.methods) if args.methods else ("progressive",)
        acc = gl_accuracy(envmap, methods=methods, **({} if args.spp is None else {"spp": args.spp}))
        out["accuracy"] = {k: v for k, v in acc.items() if k != "images"}
        print(f"\naccuracy: relative RMS error over {acc['mask_pixels']} geometry pixels against Mitsuba's render "
              f"of the map ({acc['reference_seconds']:.0f} s); GL at 4 x 4 samples a pixel, 256^2 shadow maps")
        print(format_gl_accuracy(acc))
        for method, e in acc["errors"].items():
            if 216 in e:
                print(f"216 lights, {method}: {e[216]:.4f} (floor 0.05): {'PASS' if e[216] <= 0.05 else 'FAIL'}")
        b = acc["background"]
        for method, e in acc["renderer_errors"].items():
            print(f"216 {method} lights, the GL render against Mitsuba rendering the same lights (the renderer's own "
                  f"error): {e:.4f}")
        print(f"background: {b['equal']} of {b['checked']} pixels checked (of {b['pixels']}; the rest span more "
              f"than a texel) equal the map's bilinear lookup in their direction")
    if "shadows" in parts:
        from ..bench import format_gl_weak_shadows, gl_weak_shadows
        from ..render import Camera

        w, h = (args.gl_sizes or ((640, 360),))[0]
        res = gl_weak_shadows(envmap, Camera(width=w, height=h), **({} if args.spp is None else {"spp": args.spp}))
        out["shadows"] = {"rows": res["rows"], "ground_pixels": res["ground_pixels"], "width": w, "height": h}
        print(f"\nweak lights' shadows: {w}x{h}, 'spheres' scene, against Mitsuba's render of the map; ground edges: "
              f"floor pixels ({res['ground_pixels']}) whose gradient exceeds the reference's 3 x 3 maximum by 2 % of "
              f"the ground's median luminance")
        print(format_gl_weak_shadows(res))
        rows = {r["case"]: r for r in res["rows"]}
        soft, shadowed = rows["72 + 5000 soft"], rows["216 shadowed"]
        ok = soft["error"] <= shadowed["error"] and soft["ground_edges"] == 0
        print(f"72 + 5000 soft: error {soft['error']:.4f} (216 shadowed: {shadowed['error']:.4f}), "
              f"{soft['ground_edges']} ground edges: {'PASS' if ok else 'FAIL'}")
    if args.json:
        write_json(args.json, out)
    return 0


def cmd_bench_video(args) -> int:
    from ..bench._video import SEQUENCES, format_floors, format_speed, format_table, video_bench

    seqs = None
    if args.sequences:
        seqs = [s.strip() for s in args.sequences.split(",") if s.strip()]
        unknown = [s for s in seqs if s not in SEQUENCES]
        if unknown:
            raise EnvlightsError(f"{', '.join(unknown)}: unknown sequence (expected some of {', '.join(SEQUENCES)})")
    if args.memory_frames < 0:
        raise EnvlightsError(f"--memory-frames {args.memory_frames}: must be >= 0")
    with OutputPlan({"--json": args.json}):
        res = video_bench(args.n, args.frames, seqs, args.memory_frames, progress=not args.quiet)
        print(f"envlights bench video -- n = {args.n}, {args.frames} frames a sequence (22 fps), default stream "
              f"'{res['default_method']}' with filter '{res['default_filter']}' -- {res['machine']}")
        print(format_table(res["table"]))
        print("\nfloors of issue 8 for the default stream (unfiltered = the core's progressive frame by frame)")
        print(format_floors(res["floors"]))
        print("\nspeed (threadpoolctl: one thread) and memory")
        print(format_speed(res["speed"], res["memory"]))
        if args.json:
            write_json(args.json, res)
    return 0


def cmd_bench_batch(args) -> int:
    from ..bench import batch_throughput, format_batch

    plan = OutputPlan({"--json": args.json})      # checked now; entered for the write (the bench writes its maps)
    result = batch_throughput(args.maps, args.n, tuple(args.workers), args.method, args.width, progress=True)
    print(f"envlights bench batch -- {args.maps} maps of {args.width} x {args.width // 2}, n = {args.n} "
          f"({args.method}), LocalCluster on 127.0.0.1, one thread a worker -- {result['machine']}")
    print(format_batch(result))
    if len(result["rows"]) > 1:
        print(f"target: {result['rows'][-1]['workers']} workers >= 1.6 x one: "
              f"{result['rows'][-1]['speedup']:.2f} x ({'met' if result['rows'][-1]['speedup'] >= 1.6 else 'NOT met'})")
    with plan:
        if args.json:
            write_json(args.json, result)
    return 0
