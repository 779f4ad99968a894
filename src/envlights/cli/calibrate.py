"""``envlights calibrate FRAME -o camera.json``: a fish-eye camera's calibration file from its own frames.

Finds the image circle of FRAME (centre, radius), takes the lens model, field of view and orientation from the
options, optionally a response curve from a bracketed still (``--bracket``, ``--times``) and an absolute scale
(``--known-luminance`` or ``--scale``), and writes the calibration JSON that ``envlights video`` and every map
option (``--calibration FILE``) read.
"""
from __future__ import annotations

import argparse
import warnings

from ..errors import EnvlightsError
from ._commands import HELP
from ._common import EPILOG, _floats3, check_writable, source_files


def _known(text: str):
    try:
        values = [float(t) for t in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 5:
        raise argparse.ArgumentTypeError(f"expected X,Y,WIDTH,HEIGHT,CD_M2, got '{text}'")
    return values


def _times(text: str):
    try:
        return [float(t) for t in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated exposure times in seconds, got '{text}'") \
            from None


def add_parser(sub) -> None:
    """Register ``calibrate`` on the sub-command parsers ``sub``."""
    s = sub.add_parser("calibrate", help=HELP["calibrate"],
                       description="Find the image circle of a fish-eye frame and write the calibration JSON "
                                   "(projection, cx, cy, radius, fov, lens, rotate, scale, response) that "
                                   "--calibration reads.", epilog=EPILOG)
    s.add_argument("frame", help="an HDR frame (.exr, .hdr, .pfm), a folder of frames or a video file "
                                 "(its first frame)")
    s.add_argument("--projection", choices=("fisheye", "dual-fisheye"), default="fisheye",
                   help="fisheye (one circle, default) or dual-fisheye (a 360 camera's two circles side by side: "
                        "both circles, and the back lens's rotation refined from the overlap)")
    s.add_argument("--lens", choices=("equidistant", "equisolid"), default="equidistant",
                   help="lens model (default equidistant)")
    s.add_argument("--fov", type=float, help="field of view of the circle in degrees (default 180; dual-fisheye: "
                   "of each circle, default 190)")
    s.add_argument("--rotate", type=_floats3, metavar="YAW[,PITCH[,ROLL]]", help="camera orientation (degrees)")
    s.add_argument("--threshold", type=float, help="luminance above which a pixel is inside the circle")
    s.add_argument("--known-luminance", type=_known, metavar="X,Y,W,H,CD_M2",
                   help="a region of the frame (pixels) whose luminance is known (cd/m2): sets the scale")
    s.add_argument("--scale", type=float, help="factor on the linear pixel values (instead of --known-luminance)")
    s.add_argument("--bracket", nargs="+", metavar="IMAGE",
                   help="8-bit pictures of one still scene at different exposures: the response curve")
    s.add_argument("--times", type=_times, metavar="T1,T2,...", help="the bracket's exposure times (seconds)")
    s.add_argument("-o", "--output", required=True, help="calibration JSON to write")
    s.set_defaults(func=cmd_calibrate)


def _first_frame(spec):
    from ..video import open_source

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                  # the circle, not the map: its clamped pixels do not matter
        with open_source(spec, projection="fisheye") as source:
            for frame in source:
                return frame.envmap.rgb
    raise EnvlightsError(f"{spec}: no frames")


def _read_8bit(path):
    import cv2
    import numpy as np

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise EnvlightsError(f"{path}: not a readable 8-bit image")
    return np.ascontiguousarray(img[:, :, ::-1])


def cmd_calibrate(args) -> int:
    from ..video import Calibration, calibrate_response, find_image_circle, save_calibration, scale_from_luminance

    check_writable(args.output, source_files(args.frame))
    if args.fov is None:
        args.fov = 190.0 if args.projection == "dual-fisheye" else 180.0
    if not 0 < args.fov <= 360:
        raise EnvlightsError(f"--fov must be in (0, 360] degrees, got {args.fov}")
    if args.scale is not None and args.known_luminance is not None:
        raise EnvlightsError("--scale and --known-luminance are two ways to say one thing; give one")
    if (args.bracket is None) != (args.times is None):
        raise EnvlightsError("--bracket and --times go together")
    rgb = _first_frame(args.frame)
    if args.projection == "dual-fisheye":
        return _dual(args, rgb)
    try:
        cx, cy, radius = find_image_circle(rgb, threshold=args.threshold)
    except EnvlightsError as exc:                        # say which frame
        raise EnvlightsError(f"{args.frame}: {exc}") from None
    cal = Calibration(projection="fisheye", cx=round(cx, 3), cy=round(cy, 3), radius=round(radius, 3),
                      fov=args.fov, lens=args.lens, rotate=args.rotate)
    if args.known_luminance is not None:
        *region, cd = args.known_luminance
        cal.scale = scale_from_luminance(rgb, region, cd)
    elif args.scale is not None:
        if not args.scale > 0:
            raise EnvlightsError(f"--scale must be positive, got {args.scale}")
        cal.scale = args.scale
    if args.bracket is not None:
        cal.response = calibrate_response([_read_8bit(p) for p in args.bracket], args.times)
    save_calibration(args.output, cal)
    print(f"{args.output}: image circle centre ({cx:.2f}, {cy:.2f}), radius {radius:.2f} px of a "
          f"{rgb.shape[1]} x {rgb.shape[0]} frame; {args.lens} {args.fov:g} degrees"
          + (f"; scale {cal.scale:.6g}" if cal.scale is not None else "")
          + ("; response from a bracket of {}".format(len(args.bracket)) if args.bracket else ""))
    return 0


def _dual(args, rgb) -> int:
    """``--projection dual-fisheye``: both circles and the back lens's rotation (envlights.video.calibrate_dual)."""
    from ..video import calibrate_dual, save_calibration

    if args.scale is not None and not args.scale > 0:
        raise EnvlightsError(f"--scale must be positive, got {args.scale}")
    found = calibrate_dual(rgb, fov=args.fov, model=args.lens, threshold=args.threshold)
    cal = found.calibration
    cal.rotate = args.rotate
    if args.known_luminance is not None:
        *region, cd = args.known_luminance
        cal.scale = scale_from_luminance(rgb, region, cd)
    elif args.scale is not None:
        cal.scale = args.scale
    if args.bracket is not None:
        cal.response = calibrate_response([_read_8bit(p) for p in args.bracket], args.times)
    save_calibration(args.output, cal)
    front, back = cal.lenses
    print(f"{args.output}: front circle ({front.cx:.2f}, {front.cy:.2f}) r {front.radius:.2f} px, back circle "
          f"({back.cx:.2f}, {back.cy:.2f}) r {back.radius:.2f} px of a {rgb.shape[1]} x {rgb.shape[0]} frame; "
          f"{args.lens} {args.fov:g} degrees; back lens turned {found.rotation_deg:.3f} degrees from back-to-back "
          f"(overlap: {found.samples} directions, gain {found.gain_ev:+.3f} EV, residual {found.residual:.4f})")
    return 0
