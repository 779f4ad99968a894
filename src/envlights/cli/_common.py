"""What the sub-commands share: argument types, the map options, output checks."""
from __future__ import annotations

import argparse
import math

from ..errors import EnvlightsError
from ._names import LENS_MODELS, PROJECTIONS

EPILOG = """conventions: world frame +y up; lights point from the scene towards the light; rgb is the irradiance
on a surface facing the light (map units x sr). File formats and their JSON Schemas: docs/formats.md
(envlights.schemas)."""


def _ints(text: str) -> list[int]:
    try:
        values = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got '{text}'") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected positive integers, got '{text}'")
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"a number given twice in '{text}'")
    return values


def _floats3(text: str) -> tuple[float, float, float]:
    try:
        values = [float(t) for t in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected YAW[,PITCH[,ROLL]] in degrees, got '{text}'") from None
    if not 1 <= len(values) <= 3:
        raise argparse.ArgumentTypeError(f"expected YAW[,PITCH[,ROLL]] in degrees, got '{text}'")
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite YAW[,PITCH[,ROLL]] in degrees, got '{text}'")
    return tuple(values + [0.0] * (3 - len(values)))


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got '{text}'")
    return value


def _size(text: str) -> tuple:
    """``WIDTHxHEIGHT`` in pixels (1 to 16384 each)."""
    try:
        w, h = (int(t) for t in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got '{text}'") from None
    if w < 1 or h < 1 or w > 16384 or h > 16384:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, got '{text}'")
    return w, h


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'")
    return value


def require_matplotlib(flag: str = "--plot") -> None:
    """Refuse ``flag`` before any work starts where matplotlib (the optional extra ``plot``) is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise EnvlightsError(f"{flag} needs matplotlib: pip install 'envlights[plot]'") from None


def add_map_arguments(p: argparse.ArgumentParser) -> None:
    """The options that say how to read a map (shared by every command that reads one)."""
    g = p.add_argument_group("map projection")
    g.add_argument("--projection", choices=PROJECTIONS, default="latlong",
                   help="how the image maps to directions (default: latlong; dual-fisheye: a 360 camera's two "
                        "circles, front on the left, each circle's calibration from --calibration)")
    g.add_argument("--cx", type=float, help="fisheye/angular: circle centre x in pixels (default: image centre)")
    g.add_argument("--cy", type=float, help="fisheye/angular: circle centre y in pixels (default: image centre)")
    g.add_argument("--radius", type=float, help="fisheye/angular: circle radius in pixels (default: half the shorter side)")
    g.add_argument("--fov", type=float, help="fisheye: field of view in degrees (default 180; dual-fisheye: of "
                   "each circle, default 190)")
    g.add_argument("--lens", choices=LENS_MODELS, help="fisheye lens model of the circle or of each circle "
                   "(default equidistant; opencv and double-sphere take their coefficients from --calibration)")
    g.add_argument("--rotate", type=_floats3, metavar="YAW[,PITCH[,ROLL]]",
                   help="rotate the map (degrees; yaw about +y, pitch about +x, roll about +z)")
    g.add_argument("--calibration", metavar="FILE", help="camera calibration JSON (projection, cx, cy, radius, fov, "
                   "lens, rotate, scale, ...): fills in the options not given")
    g.add_argument("--layer", metavar="NAME",
                   help="OpenEXR: the layer or part to read, e.g. 'diffuse' for diffuse.R/G/B (default: the only "
                        "RGB layer, else the bare R, G, B; a file with several is refused with their names)")


def load_map(args, path):
    """Read the map ``path`` with the projection options of :func:`add_map_arguments`."""
    from ..maps import EnvMap, corrected

    params = {}
    calibration = None
    if getattr(args, "calibration", None) is not None:        # the file fills in what the options leave open
        from ..video import load_calibration

        calibration = load_calibration(args.calibration)
        if args.projection == "latlong" and calibration.projection is not None:
            args.projection = calibration.projection
        for key, value in (("cx", calibration.cx), ("cy", calibration.cy), ("radius", calibration.radius),
                           ("fov", calibration.fov), ("lens", calibration.lens), ("rotate", calibration.rotate)):
            if getattr(args, key) is None and value is not None and (args.projection == "fisheye" or
                                                                     key not in ("fov", "lens")):
                setattr(args, key, value)
    if args.projection in ("fisheye", "angular"):
        params.update(cx=args.cx, cy=args.cy, radius=args.radius)
    if args.projection in ("fisheye", "dual-fisheye"):
        params.update(fov=args.fov, model=args.lens)
        if calibration is not None:             # calibrated lens models, a dual fish-eye's circles
            params.update({k: v for k, v in calibration.projection_options().items()
                           if k in ("coefficients", "focal", "vignetting", "front", "back", "feather")})
    elif args.fov is not None or args.lens is not None:
        raise EnvlightsError("--fov and --lens apply to --projection fisheye only (and dual-fisheye)")
    if args.projection in ("latlong", "dual-fisheye") and any(v is not None for v in (args.cx, args.cy, args.radius)):
        raise EnvlightsError("--cx, --cy and --radius apply to --projection fisheye or angular only")
    envmap = corrected(EnvMap.from_file(path, projection=args.projection, rotate=args.rotate,
                                        layer=getattr(args, "layer", None), **params))
    if calibration is not None and calibration.scale is not None:
        envmap = envmap.with_rgb(envmap.rgb * calibration.scale)
    return envmap


def check_writable(path, inputs=()) -> None:
    """Refuse an output path that cannot be written (see :class:`envlights.io.OutputPlan`), before any work starts.

    A command with several outputs checks them together with an :class:`~envlights.io.OutputPlan`, which also
    writes them all or none.
    """
    if path is not None:
        from ..io import check_outputs

        check_outputs([path], inputs)


def source_files(spec: str) -> list[str]:
    """The files a frame source reads (a folder's files, a glob's matches, the file itself): no output may be one."""
    import glob
    import os

    if os.path.isdir(spec):
        return [os.path.join(spec, name) for name in os.listdir(spec)]
    if os.path.exists(spec):
        return [spec]
    return glob.glob(spec) if any(c in spec for c in "*?[") else []
