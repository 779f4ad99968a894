"""``envlights bench video``, ``bench cameras`` and ``bench serve``: the benches of streams, cameras and the page
(their parsers are in :mod:`envlights.cli.bench`)."""
from __future__ import annotations

from ..errors import EnvlightsError
from ._progress import progress_enabled


def cmd_bench_video(args) -> int:
    from ..bench import VIDEO_SEQUENCES as SEQUENCES
    from ..bench import format_video_floors as format_floors, format_video_speed as format_speed
    from ..bench import format_video_table as format_table, video_bench
    from ..io import OutputPlan, write_json

    seqs = None
    if args.sequences:
        seqs = [s.strip() for s in args.sequences.split(",") if s.strip()]
        unknown = [s for s in seqs if s not in SEQUENCES]
        if unknown:
            raise EnvlightsError(f"{', '.join(unknown)}: unknown sequence (expected some of {', '.join(SEQUENCES)})")
    if args.memory_frames < 0:
        raise EnvlightsError(f"--memory-frames {args.memory_frames}: must be >= 0")
    parts = {p.strip() for p in args.parts.split(",") if p.strip()}
    if not parts or parts - {"classic", "lasting"}:
        raise EnvlightsError(f"--parts {args.parts}: expected classic, lasting or both")
    with OutputPlan({"--json": args.json}):
        res = {}
        if "classic" in parts:
            res = video_bench(args.n, args.frames, seqs, args.memory_frames, progress=progress_enabled(args))
            print(f"envlights bench video -- n = {args.n}, {args.frames} frames a sequence (22 fps), default stream "
                  f"'{res['default_method']}' with filter '{res['default_filter']}' -- {res['machine']}")
            print(format_table(res["table"]))
            print("\nfloors of issue 8 for the default stream (unfiltered = the core's progressive frame by frame)")
            print(format_floors(res["floors"]))
            print("\nspeed (threadpoolctl: one thread) and memory")
            print(format_speed(res["speed"], res["memory"]))
        if "lasting" in parts:
            from ..bench import format_lasting, lasting_bench

            res["lasting"] = lasting_bench(args.n, args.hdri, progress=progress_enabled(args))
            print(f"\nlasting changes (issue 15), n = {args.n}, 1 % noise -- {res['lasting']['machine']}")
            print(format_lasting(res["lasting"]["table"], res["lasting"]["floors"], res["lasting"]["speed"]))
        if args.json:
            write_json(args.json, res)
    return 0


def cmd_bench_serve(args) -> int:
    from ..bench import format_serve, load_average, machine, serve_bench
    from ..io import OutputPlan, write_json

    with OutputPlan({"--json": args.json}):
        print(f"envlights bench serve -- {args.n} shadowed + {args.weak} weak lights, {args.source}, Chromium WebGL2 "
              f"on ANGLE {args.angle} -- {machine()}")
        res = serve_bench(args.source, args.n, args.weak, [tuple(s) for s in args.sizes], args.frames, args.pages,
                          angle=args.angle, log=lambda line: print(line, flush=True))
        print(format_serve(res, load_average()))
        if args.json:
            write_json(args.json, res)
    return 0


def cmd_bench_cameras(args) -> int:
    import sys

    from ..bench import cameras_bench, format_cameras
    from ..io import OutputPlan, write_json

    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    known = ("irradiance", "seam", "rotation", "sun", "rig", "speed")
    if not parts or any(p not in known for p in parts):
        raise EnvlightsError(f"--parts {args.parts}: expected some of {', '.join(known)}")
    with OutputPlan({"--json": args.json}):
        res = cameras_bench(args.hdri, quick=args.quick, progress=lambda s: print(s, file=sys.stderr),
                            parts=parts, maps=args.maps)
        print(f"envlights bench cameras -- maps {', '.join(res['maps'])} -- {res['machine']}; load average "
              f"{res['load'][0]:.2f} before, {res['load_after'][0]:.2f} after")
        print(format_cameras(res))
        if args.json:
            write_json(args.json, res)
    return 0
