"""``envlights bench [speed|quality|motion|render]``: the benchmarks that measure every figure the README states."""
from __future__ import annotations

import argparse
import builtins
import os

from ..errors import EnvlightsError
from ._commands import BENCHES, HELP
from ._checks import bounded_int, check_light_count, check_map_options, method_list
from ._common import (_ints, _positive_float, _positive_int, _size, add_map_arguments, load_map,
                      require_matplotlib)
from ._names import METHODS, MOTION_METHODS, QUALITY_METHODS, VIDEO_SEQUENCES
from ._bench_gl import _gl_counts, _gl_cut_counts, _gl_sizes, cmd_bench_render_gl
from ._bench_pages import write_markdown
from ._bench_streams import cmd_bench_cameras, cmd_bench_serve, cmd_bench_video
from ._progress import frames_bar, progress_enabled, quiet

#: The most timed runs --repeat takes (bench speed keeps a 256 x 128 frame, 0.4 MB, for each).
MAX_REPEAT = 10_000
#: The most samples per pixel --spp takes (Mitsuba counts them in 32 bits; a 2^20-sample reference is hours).
MAX_SPP = 2 ** 20


def add_parser(sub) -> None:
    """Register ``bench`` and its benchmarks on the sub-command parsers ``sub``."""
    b = sub.add_parser("bench", help=HELP["bench"],
                       description="The benchmarks that measure the figures the README states: "
                                   f"{', '.join(BENCHES)}. 'envlights bench' alone runs 'bench speed'; "
                                   "'envlights bench BENCH --help' says what each measures and how.")
    b.set_defaults(func=cmd_bench_speed, map=None, repeat=50, json=None, big=True, big_dir=None,
                   results_on_stdout=True)
    bsub = b.add_subparsers(dest="bench", metavar="BENCH")
    sp = bsub.add_parser("speed", help=BENCHES["speed"])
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

    q = bsub.add_parser("quality", help=BENCHES["quality"],
                        description="Relative RMS error of irradiance E and glossy G_s over 1000 normals, power "
                                    "spread, energy error and time, for each method, map and n; then the error "
                                    "ratios of E: accurate / median-cut and progressive / iid (the core targets), "
                                    "and each method against the strongest baseline of its kind: accurate / "
                                    "variance-min, progressive / halton-latlong.")
    _add_run_arguments(q, [16, 64, 256], QUALITY_METHODS)
    q.add_argument("--plot", help="write error against n (log-log) as PNG (needs matplotlib: envlights[plot])")
    q.add_argument("--markdown", metavar="FILE.md", help="also write the tables printed as a Markdown page, with the "
                   "command line, machine and load that made them (docs/quality.md is made so)")
    q.add_argument("--no-lights", action="store_true",
                   help="skip the rows of angular cuts, strong + weak lights and clustering")
    q.add_argument("--accurate-steps", action="store_true",
                   help="also measure accurate with its power fit and its starts on and off")
    q.set_defaults(func=cmd_bench_quality)

    mo = bsub.add_parser("motion", help=BENCHES["motion"],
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

    r = bsub.add_parser("render", help=BENCHES["render"],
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
                        "640x360), exposure (the share of white-clipped pixels at the map's default EV, with and "
                        "without its white limit), specks (silhouette pixels darker than both neighbours along the "
                        "silhouette, demo scene); default speed,accuracy")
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

    v = bsub.add_parser("video", help=BENCHES["video"],
                        description="Flicker (shadow probes), mean error, delay and light motion of every filter "
                                    "and of per-frame baselines on synthetic sequences made from city.exr; the "
                                    "floors of the default stream (PASS/FAIL); speed on one core; memory over a "
                                    "long stream.")
    v.add_argument("-n", type=_positive_int, default=64, help="lights per frame for the quality table (default 64)")
    v.add_argument("--frames", type=_positive_int, default=240, help="frames a sequence (default 240)")
    v.add_argument("--sequences", help=f"comma-separated subset of: {', '.join(VIDEO_SEQUENCES)} (default all)")
    v.add_argument("--memory-frames", type=int, default=10_000,
                   help="frames of the memory test (default 10000; 0 skips it)")
    v.add_argument("--parts", default="classic,lasting",
                   help="comma-separated: classic (issue 8's sequences from city.exr), lasting (issue 15's lasting "
                        "changes: sun-crossing, hand-held, person, lamp-switch, pan; lat-long and fish-eye); "
                        "default both")
    v.add_argument("--hdri", metavar="DIR", default=os.path.join("..", "shared", "data", "hdri"),
                   help="lasting: folder of the lat-long maps the sequences are made from (default "
                        "../shared/data/hdri; the shipped maps where a map is missing)")
    v.add_argument("--json", help="also write the results as JSON")
    v.set_defaults(func=cmd_bench_video)


    cam = bsub.add_parser("cameras", help="360 dual fish-eye and fish-eye frames against their lat-long: "
                          "irradiance, seam, rotation, sun on the seam, speed (issue 19's floors)")
    cam.add_argument("--hdri", metavar="DIR", help="folder of the lat-long maps (default ../shared/data/hdri; "
                     "the shipped city.exr where it is missing)")
    cam.add_argument("--quick", action="store_true", help="one map only")
    cam.add_argument("--maps", type=_positive_int, help="the first N maps only (city, courtyard, sunrise)")
    cam.add_argument("--parts", default="irradiance,seam,rotation,sun,rig,speed",
                     help="comma-separated parts (default all: irradiance,seam,rotation,sun,rig,speed)")
    cam.add_argument("--json", help="also write the results as JSON")
    cam.set_defaults(func=cmd_bench_cameras)

    bb = bsub.add_parser("batch", help=BENCHES["batch"],
                         description="Time the batch's map task over COUNT maps (made from the shipped maps) in 1, "
                                     "then 2 plain processes (the machine's ceiling, no Dask) and on a local Dask "
                                     "cluster of as many worker processes (127.0.0.1), each after a warm-up; and the "
                                     "scheduler's overhead per no-op task. Floor: Dask's speed-up >= 0.85 x the "
                                     "ceiling (and >= 1.6 x on 4 or more real cores).")
    bb.add_argument("--maps", type=_positive_int, default=16, help="maps a run (default 16)")
    bb.add_argument("-n", type=_positive_int, default=64, help="lights a map (default 64)")
    bb.add_argument("--method", default="accurate", help="light method (default accurate)")
    bb.add_argument("--width", type=_positive_int, default=512, help="map width in pixels (default 512)")
    bb.add_argument("--workers", type=_ints, default=[1, 2], help="worker counts, comma-separated (default 1,2)")
    bb.add_argument("--json", help="also write the results as JSON")
    bb.set_defaults(func=cmd_bench_batch)

    st = bsub.add_parser("start", help=BENCHES["start"],
                         description="Time 'python -m envlights --help' and every 'envlights CMD --help', each in a "
                                     "fresh process, best and median wall time and least CPU time of --repeat runs, "
                                     "against the 0.3 s floor (for an idle core: the load average is printed beside; "
                                     "the CPU time is what an idle core would take).")
    st.add_argument("--repeat", type=bounded_int(1, 1000, "a whole number of runs"), default=5,
                    help="runs per command (default 5)")
    st.add_argument("--json", help="also write the rows as JSON")
    st.set_defaults(func=cmd_bench_start)
    sv = bsub.add_parser("serve", help=BENCHES["serve"],
                         description="Page fps and latency (capture to drawn, p50 / p95) for n shadowed + M weak "
                                     "lights at each size beside the native renderer's fps for the same lights, "
                                     "mesh and size; the page's draw time per pass and variant; 8 pages on one "
                                     "stream and a client that never reads; the floors of issue 18 as PASS/FAIL. "
                                     "Needs Debian's chromium and Playwright (make setup).")
    sv.add_argument("--source", default="synthetic:moving-light", help="the stream (default synthetic:moving-light)")
    sv.add_argument("-n", type=_positive_int, default=72, help="shadowed lights (default 72)")
    sv.add_argument("--weak", type=_positive_int, default=5000, help="weak lights (default 5000)")
    sv.add_argument("--sizes", type=lambda t: [_size(x) for x in t.split(",")], default=[(640, 360), (320, 240)],
                    help="WIDTHxHEIGHT,... (default 640x360,320x240)")
    sv.add_argument("--frames", type=_positive_int, default=10, help="frames drawn per measurement (default 10)")
    sv.add_argument("--pages", type=_positive_int, default=8, help="pages at once (default 8)")
    sv.add_argument("--angle", choices=("gl-egl", "swiftshader"), default="gl-egl",
                    help="Chromium's WebGL back-end: ANGLE on the system GL (Mesa llvmpipe; default) or SwiftShader")
    sv.add_argument("--json", help="also write the results as JSON")
    sv.set_defaults(func=cmd_bench_serve)


def _add_run_arguments(p, ns, methods) -> None:
    """The arguments ``bench quality`` and ``bench motion`` share: maps, -n, --methods, --json."""
    p.add_argument("maps", nargs="*", help="lat-long maps (default: the maps the repository ships)")
    p.add_argument("-n", type=_ints, default=list(ns), help="numbers of lights, comma-separated (default "
                                                            + ",".join(map(str, ns)) + ")")
    p.add_argument("--methods", type=method_list(METHODS),
                   help="comma-separated methods, each optionally with options NAME:KEY=VALUE[:KEY=VALUE...], "
                        "e.g. median-cut:centroid=image (default: " + ",".join(methods) + ")")
    p.add_argument("--json", help="write all results as JSON")


def _distinct_maps(maps) -> None:
    """Refuse a map that is missing or given twice (the same file, whatever the name), before any work."""
    from pathlib import Path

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
    from ..bench import default_maps, format_speed, lights_speed, machine, speed
    from ..io import OutputPlan, write_json

    # checked now, entered only for the write: the big-map rows write their own test maps meanwhile
    plan = OutputPlan({"--json": args.json}, inputs={"--map": args.map or default_maps()[0]})
    rows = speed(args.map, repeat=args.repeat, big=args.big, big_dir=args.big_dir,
                 progress=None if quiet(args) else lambda line: args.steps.write(f"envlights bench speed: {line}"))
    rows += lights_speed(args.map, repeat=args.repeat)
    print(f"envlights bench speed -- {machine()}, one core (BLAS limited to 1 thread)")
    print(format_speed(rows))
    with plan:
        if args.json:
            write_json(args.json, {"machine": machine(), "rows": rows})
    return 0


def cmd_bench_quality(args) -> int:
    from ..bench import (accurate_steps, default_maps, format_accurate_steps, format_accurate_vs_variance_min,
                         format_lights, format_quality, format_ratios, format_targets, lights_quality, load_average,
                         plot_quality, quality)
    from ..io import OutputPlan, write_json
    from ..render import PLOT_SUFFIXES

    if args.plot:
        require_matplotlib("--plot")
    methods = args.methods or list(QUALITY_METHODS)
    maps = args.maps or [str(m) for m in default_maps()]
    check_light_count(max(args.n), use="quality")
    printed = []

    def print(*parts):                  # every table goes to stdout and, with --markdown, to the page
        text = " ".join(str(p) for p in parts)
        printed.append(text)
        builtins.print(text)

    with OutputPlan({"--json": args.json, "--plot": args.plot, "--markdown": args.markdown},
                    inputs={m: m for m in maps}, suffixes={"--plot": PLOT_SUFFIXES, "--markdown": (".md",)}):
        _distinct_maps(maps)
        load_before = load_average()
        results = quality(maps, args.n, methods, progress=progress_enabled(args))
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
            results["lights"] = lights_quality(maps, progress=progress_enabled(args))
            print(format_lights(results["lights"]))
        if args.accurate_steps:
            results["accurate_steps"] = accurate_steps(maps, args.n, progress=progress_enabled(args))
            print(format_accurate_steps(results["accurate_steps"]))
        if args.json:
            write_json(args.json, results)
        if args.plot:
            plot_quality(results, args.plot)
        if args.markdown:
            write_markdown(args, printed, load_before, load_average())
    return 0


def cmd_bench_motion(args) -> int:
    from ..bench import default_maps, format_motion, motion
    from ..io import OutputPlan, write_json

    methods = args.methods or list(MOTION_METHODS)
    maps = args.maps or [str(m) for m in default_maps()]
    check_light_count(max(args.n), use="quality")
    with OutputPlan({"--json": args.json}, inputs={m: m for m in maps}):
        _distinct_maps(maps)
        results = motion(maps, args.n, methods, width=args.width, exposure=args.exposure, noise=args.noise,
                         turn=args.turn, seed=args.seed, order=args.order, progress=progress_enabled(args))
        print(f"envlights bench motion -- angle light k moves between a map and the map changed a little, "
              f"{results['width']}x{results['width'] // 2} lat-long (turn {args.turn} px = "
              f"{results['turn_degrees']:.3g} degrees; noise seed {args.seed}) -- {results['machine']}")
        print(format_motion(results))
        if args.json:
            write_json(args.json, results)
    return 0


def cmd_bench_render(args) -> int:
    from ..bench import default_maps
    from ..io import OutputPlan
    from ..lights import generate_lights
    from ..render import SHEET_SUFFIXES, bench_render

    if args.renderer == "gl":
        return cmd_bench_render_gl(args)
    check_map_options(args)
    check_light_count(args.n, use="render")
    path = args.map or str(default_maps()[0])
    with OutputPlan({"-o": args.output}, inputs={"the map": path}, suffixes={"-o": SHEET_SUFFIXES}):
        args.steps.plan("read the map", "make the lights", "render with Mitsuba")
        args.steps.step("read the map")
        envmap = load_map(args, path)
        args.steps.step("make the lights")
        sets = {m: generate_lights(envmap, args.n, method=m) for m in args.methods}
        args.steps.step("render with Mitsuba")
        errors = bench_render(envmap, sets, out_png=args.output, **({} if args.spp is None else {"spp": args.spp}))
    print(f"envlights bench render -- {envmap.name}, n = {args.n}, relative RMS image error over geometry pixels")
    print("| method | error |\n|---|---|")
    for m, e in errors.items():
        print(f"| {m} | {e:.4f} |")
    if args.output:
        print(f"images: {args.output}")
    return 0


def cmd_bench_batch(args) -> int:
    from ..bench import batch_throughput, format_batch
    from ..io import OutputPlan, write_json

    plan = OutputPlan({"--json": args.json})      # checked now; entered for the write (the bench writes its maps)
    result = batch_throughput(args.maps, args.n, tuple(args.workers), args.method, args.width,
                              progress=not quiet(args))
    print(f"envlights bench batch -- {args.maps} maps of {args.width} x {args.width // 2}, n = {args.n} "
          f"({args.method}), LocalCluster on 127.0.0.1, one thread a worker -- {result['machine']}")
    print(format_batch(result))                   # with the floors: against the plain processes' ceiling, and 1.6 x
    with plan:
        if args.json:
            write_json(args.json, result)
    return 0


def cmd_bench_start(args) -> int:
    from ..bench import load_average, machine
    from ..io import OutputPlan, write_json
    from . import build_parser
    from ._bench_pages import format_start, start_commands, start_times

    with OutputPlan({"--json": args.json}):
        commands = start_commands(build_parser())
        before = load_average()
        bar = frames_bar(args, len(commands), unit="command", desc="envlights bench start")
        rows = start_times(commands, repeat=args.repeat, progress=None if bar is None else bar.update)
        if bar is not None:
            bar.close()
        after = load_average()
        print(f"envlights bench start -- python -m envlights ... in a fresh process, best of {args.repeat} -- "
              f"{machine()} -- load average {before} before, {after} after")
        print(format_start(rows))
        for key, what in (("ok", "wall time"), ("ok_cpu", "CPU time")):
            failed = [r["command"] for r in rows if not r[key]]
            print(f"floor {rows[0]['floor_s']:.1f} s, {what}: " + ("PASS (every command)" if not failed else
                                                                   f"FAIL ({len(failed)} of {len(rows)} over it)"))
        if args.json:
            write_json(args.json, {"machine": machine(), "load_before": before, "load_after": after, "rows": rows})
    return 0
