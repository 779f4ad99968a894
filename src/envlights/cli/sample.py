"""``envlights sample MAP -n N``: a map to N lights, written as the light-set JSON of docs/formats.md."""
from __future__ import annotations

import time

from ..errors import EnvlightsError
from ._commands import HELP
from ._checks import MAX_SEED, bounded_int, check_light_count, check_map_options
from ._common import EPILOG, _positive_int, add_map_arguments, load_map, require_matplotlib
from ._names import COLOURS, DOMAINS, METHODS, SEQUENCES
from .export import add_export_argument, check_exports, radiance_unit, run_exports

#: The most Lloyd iterations --iterations takes (each costs a pass over the map's points).
MAX_ITERATIONS = 1_000_000


def add_parser(sub) -> None:
    """Register ``sample`` on the sub-command parsers ``sub``."""
    s = sub.add_parser("sample", help=HELP["sample"],
                       description="Make N directional lights from an HDR map (EXR, HDR, PFM) and write the light "
                                   "set JSON of docs/formats.md.", epilog=EPILOG)
    s.add_argument("map", help="HDR map: .exr, .hdr or .pfm")
    s.add_argument("-n", type=_positive_int, help="number of lights (not with --strong/--weak)")
    s.add_argument("--method", choices=list(METHODS), default="accurate",
                   help="accurate (default: Lloyd-refined, fewest lights for the error), progressive (equal "
                        "power, prefix property), or a classic baseline")
    s.add_argument("--sequence", choices=SEQUENCES,
                   help="point sequence: progressive's (default halton) or accurate's starting set (default bluenoise)")
    s.add_argument("--colour", "--color", choices=COLOURS, default="simple",
                   help="progressive: colour from the map at the light (simple) or its Voronoi cell (integration)")
    s.add_argument("--domain", choices=DOMAINS, default="auto",
                   help="sampling domain (default auto: hemisphere for a 180-degree fisheye)")
    s.add_argument("--init", metavar="LIGHTS.json", help="accurate: warm-start from this light set")
    s.add_argument("--iterations", type=bounded_int(1, MAX_ITERATIONS, "a whole number of iterations"),
                   help="accurate: maximum Lloyd iterations")
    s.add_argument("--seed", type=bounded_int(0, MAX_SEED, "a non-negative integer seed"), default=0,
                   help="iid: random seed (a non-negative integer)")
    s.add_argument("--strong", type=_positive_int, metavar="N", help="strong (shadow-mapped) lights for the "
                   "concentrated lighting, made by accurate; with --weak instead of -n")
    s.add_argument("--weak", type=_positive_int, metavar="N", help="weak lights (equal power, progressive) for "
                   "the rest and the fine detail; with --strong")
    s.add_argument("--cluster-radius", type=float, metavar="DEG", help="merge lights closer than this angle "
                   "(degrees; strong and weak apart) and say how many shadow maps that saves")
    add_map_arguments(s)
    s.add_argument("-o", "--output", required=True, help="light set JSON to write")
    s.add_argument("--plot", metavar="PNG", help="also write a picture of the lights over the map")
    add_export_argument(s)
    s.set_defaults(func=cmd_sample)


def cmd_sample(args) -> int:
    from ..io import OutputPlan
    from ..lights import LightSet, cluster_lights, generate_lights, strong_weak
    from ..lights import check_radius
    from ..render import PLOT_SUFFIXES, plot_lights

    if args.plot:
        require_matplotlib("--plot")
    split = args.strong is not None or args.weak is not None
    if split and (args.strong is None or args.weak is None):
        raise EnvlightsError("--strong and --weak go together")
    if split and args.n is not None:
        raise EnvlightsError("-n: give either -n or --strong and --weak")
    if not split and args.n is None:
        raise EnvlightsError("-n: the number of lights is required (or --strong and --weak)")
    if split and (args.method != "accurate" or args.init or args.iterations or args.sequence):
        raise EnvlightsError("--strong/--weak make their own lights (accurate strong, progressive weak): "
                             "no --method, --init, --iterations or --sequence")
    if args.cluster_radius is not None:
        check_radius(args.cluster_radius)
    check_exports(args)
    for flag, name in ((args.init, "--init"), (args.iterations, "--iterations")):
        if flag is not None and args.method != "accurate":
            raise EnvlightsError(f"{name} applies to --method accurate only")
    if args.sequence is not None and args.method not in ("progressive", "accurate"):
        raise EnvlightsError("--sequence applies to --method progressive or accurate only")
    check_map_options(args)
    total = args.strong + args.weak if split else args.n
    check_light_count(total, option="--strong/--weak" if split else "-n", plot=args.plot is not None)
    with OutputPlan({"-o": args.output, "--plot": args.plot}, inputs={"the map": args.map, "--init": args.init},
                    suffixes={"--plot": PLOT_SUFFIXES}):
        args.steps.plan("read the map", "make the lights", args.cluster_radius and "cluster", "write",
                        args.plot and "plot", args.export and "export")
        args.steps.step("read the map")
        init = LightSet.load(args.init) if args.init else None
        if init is not None and len(init) != args.n:
            raise EnvlightsError(f"{args.init}: has {len(init)} lights, but -n asks for {args.n}")
        envmap = load_map(args, args.map)
        options = {} if args.sequence is None else {"sequence": args.sequence}
        if args.method == "progressive":
            options.update(colour=args.colour, domain=args.domain)
        elif args.method == "accurate":
            options.update(domain=args.domain, iterations=args.iterations)
            if init is not None:
                options["init"] = init
        elif args.method == "iid":
            options.update(seed=args.seed)
        args.steps.step("make the lights")
        t = time.perf_counter()
        if split:
            lights = strong_weak(envmap, args.strong, args.weak)
        else:
            lights = generate_lights(envmap, args.n, method=args.method, **options)
        if args.cluster_radius:
            args.steps.step("cluster")
            lights = cluster_lights(lights, args.cluster_radius)
        seconds = time.perf_counter() - t
        lights.extra["seconds"] = round(seconds, 6)
        lights.extra.update(radiance_unit(args))
        args.steps.step("write")
        lights.save(args.output)
        if args.plot:
            args.steps.step("plot")
            plot_lights(envmap, lights, args.plot)
    y = lights.luminance
    what = (f"{int(lights.strong.sum())} strong + {int((~lights.strong).sum())} weak" if lights.strong is not None
            else args.method)
    print(f"{args.output}: {len(lights)} lights ({what}) from {envmap.name} in {seconds * 1e3:.1f} ms; "
          f"total luminance {y.sum():.4g} (map {envmap.total_luminance:.4g}), energy error {lights.energy_error():.1e}"
          + (f"; plot {args.plot}" if args.plot else ""))
    if "clustered" in lights.extra:
        c = lights.extra["clustered"]
        print(f"clustering at {c['radius_deg']:g} degrees: {c['lights_before']} -> {c['lights_after']} lights, "
              f"{c['shadow_maps_saved']} shadow map(s) saved"
              + (f" ({c['demoted']} strong light(s) within the radius of a stronger one made weak)"
                 if "demoted" in c else ""))
    if args.export:
        args.steps.step("export")
    for line in run_exports(args, args.output):
        print(line)
    return 0
