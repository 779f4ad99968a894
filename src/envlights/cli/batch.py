"""``envlights batch INPUTS... -n 64 -o OUTDIR``: many maps and videos to light sets on a Dask cluster.

One task per map and per chunk of a video; a local cluster on 127.0.0.1 by default (``--workers K``), or an
existing one (``--scheduler tcp://host:8786``, whose workers must see OUTDIR); a rerun skips inputs whose
checksums and options are unchanged (OUTDIR/envlights-batch.json); a failing input is listed and the rest go on.
"""
from __future__ import annotations

from ..errors import EnvlightsError
from ._commands import HELP
from ._common import EPILOG, _positive_int
from ._names import DEFAULT_CHUNK, FILTERS, METHODS
from ._progress import progress_enabled
from .export import formats_of


def _workers(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of workers >= 0, got '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number of workers >= 0, got '{text}'")
    return value


def add_parser(sub) -> None:
    """Register ``batch`` on the sub-command parsers ``sub``."""
    b = sub.add_parser(
        "batch", help=HELP["batch"],
        description="Make N lights from every input -- HDR maps (.exr, .hdr, .pfm: NAME.json) and videos (a folder "
                    "or glob of frames, a video file, synthetic:NAME: NAME.jsonl) -- as tasks on a dask.distributed "
                    "cluster: a local one on 127.0.0.1 by default, or --scheduler. Outputs are written atomically; "
                    "a rerun skips unchanged inputs (OUTDIR/envlights-batch.json); a failing input is listed in "
                    "the summary and the others go on.", epilog=EPILOG)
    b.add_argument("inputs", nargs="+", help="maps and videos")
    b.add_argument("-n", type=_positive_int, required=True, help="lights per map or frame")
    b.add_argument("--method", choices=list(METHODS),
                   help="light method (default: accurate for maps, the default stream of envlights video for videos)")
    b.add_argument("--export", metavar="FORMAT[,FORMAT]", help="also write each light set as these formats "
                   "(gltf, usd, mitsuba, blender, threejs)")
    b.add_argument("--scale", type=float, help="exports: cd/m2 of one map unit (see envlights export)")
    b.add_argument("--filter", choices=("default",) + tuple(FILTERS), default="default",
                   help="videos: temporal filter (default: the method's, as envlights video; a video is cut into "
                        "chunks only where the stream carries nothing beyond the filter's reach: progressive with "
                        "warp cdf and fir or none)")
    b.add_argument("--chunk", type=_positive_int, default=DEFAULT_CHUNK,
                   help=f"videos: frames a task makes (default {DEFAULT_CHUNK}; plus the filter's reach each side)")
    b.add_argument("--projection", choices=("latlong", "fisheye", "angular"), default="latlong",
                   help="how every input maps to directions (default latlong; default circle for the others)")
    b.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output folder (made if missing)")
    where = b.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786")
    where.add_argument("--workers", type=_workers, metavar="K",
                       help="local cluster of K worker processes (default: one per core); 0: in this process")
    b.add_argument("--timeout", type=float, help="stop the run after this many seconds (default: no limit)")
    b.set_defaults(func=cmd_batch, results_on_stdout=True)      # the summary names the failed inputs: -q keeps it


def cmd_batch(args) -> int:
    from ..batch import run_batch

    exports = formats_of(args.export)
    if args.scale is not None and not (args.scale > 0 and args.scale != float("inf")):
        raise EnvlightsError(f"--scale: expected a positive number, got {args.scale}")
    if args.timeout is not None and not args.timeout > 0:
        raise EnvlightsError(f"--timeout: expected a positive number of seconds, got {args.timeout}")
    progress = progress_enabled(args)
    projection = {} if args.projection == "latlong" else {"projection": args.projection}
    summary = run_batch(args.inputs, args.output, args.n, args.method or "accurate",
                        video_method=args.method, exports=exports, scheduler=args.scheduler,
                        workers=args.workers, sequential=args.workers == 0, projection=projection,
                        filter=args.filter, chunk=args.chunk, source_options={"projection": args.projection},
                        scale=args.scale, progress=progress, timeout=args.timeout)
    for line in summary.lines():
        print(line)
    return 1 if summary.failed else 0
