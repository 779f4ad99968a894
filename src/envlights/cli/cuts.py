"""``envlights cuts MAP -o cuts.npz``: angular cuts (the light list of every normal) in the GPU layout, or JSON."""
from __future__ import annotations

import time

from ..errors import EnvlightsError
from ._commands import HELP
from ._common import EPILOG, add_map_arguments, check_writable, load_map
from ._names import CUTS, LUT_SIZE, MARGIN_DEG, PER_CUT, POOL, RINGS, SEQUENCES


def add_parser(sub) -> None:
    """Register ``cuts`` on the sub-command parsers ``sub``."""
    c = sub.add_parser("cuts", help=HELP["cuts"],
                       description="Draw a progressive pool of lights, cut the sphere into caps around well-spread "
                                   "axes, give each cap the first pool lights inside it (their powers rescaled to "
                                   "the map's energy in the cap) and write the lists, per-cut offsets and counts and "
                                   "an octahedral look-up table normal -> cut (.npz: GPU layout; .json: a light set "
                                   "of docs/formats.md per cut).", epilog=EPILOG)
    c.add_argument("map", help="HDR map: .exr, .hdr or .pfm")
    c.add_argument("--pool", type=int, default=POOL, help=f"progressive pool size (default {POOL})")
    c.add_argument("--cuts", type=int, default=CUTS, help=f"number of cuts (default {CUTS})")
    c.add_argument("--per-cut", type=int, default=PER_CUT, help=f"lights per cut (default {PER_CUT})")
    c.add_argument("--lut-size", type=int, default=LUT_SIZE, help=f"look-up table side (default {LUT_SIZE})")
    c.add_argument("--margin", type=float, default=MARGIN_DEG,
                   help=f"degrees added to each cap beyond the hemispheres it covers (default {MARGIN_DEG:g})")
    c.add_argument("--rings", type=int, default=RINGS,
                   help=f"equal-area rings per cap whose energies the list keeps (default {RINGS}; 1 = one scale)")
    c.add_argument("--sequence", choices=SEQUENCES, default="halton", help="the pool's sequence (default halton)")
    add_map_arguments(c)
    c.add_argument("-o", "--output", required=True, help="cuts file to write: .npz (GPU layout) or .json")
    c.add_argument("--json", metavar="JSON", help="also write the JSON form here")
    c.set_defaults(func=cmd_cuts)


def cmd_cuts(args) -> int:
    from pathlib import Path

    import numpy as np

    from ..lights import angular_cuts
    from ..lights import check_cut_options

    for path in (args.output, args.json):
        if path is not None and Path(path).suffix.lower() not in (".npz", ".json"):
            raise EnvlightsError(f"{path}: write .npz (GPU layout) or .json (a light set per cut)")
        check_writable(path, [args.map, getattr(args, "calibration", None)])
    check_cut_options(args.pool, args.cuts, args.per_cut, args.lut_size, args.rings, args.margin)
    args.steps.plan("read the map", "make the cuts", "write", args.json and "write the JSON")
    args.steps.step("read the map")
    envmap = load_map(args, args.map)
    args.steps.step("make the cuts")
    t = time.perf_counter()
    cuts = angular_cuts(envmap, pool=args.pool, cuts=args.cuts, per_cut=args.per_cut, margin_deg=args.margin,
                        lut_size=args.lut_size, rings=args.rings, sequence=args.sequence)
    seconds = time.perf_counter() - t
    args.steps.step("write")
    cuts.save(args.output)
    if args.json:
        args.steps.step("write the JSON")
        cuts.save(args.json)
    print(f"{args.output}: {len(cuts)} cuts of up to {args.per_cut} lights ({int(cuts.counts.sum())} in all) from "
          f"a pool of {args.pool} of {envmap.name} in {seconds * 1e3:.1f} ms; caps of "
          f"{np.degrees(cuts.half_angle.min()):.1f} to {np.degrees(cuts.half_angle.max()):.1f} degrees, {cuts.lut.shape[0]}x{cuts.lut.shape[1]} look-up "
          f"table; energy error {cuts.energy_error():.1e}" + (f"; JSON {args.json}" if args.json else ""))
    return 0
