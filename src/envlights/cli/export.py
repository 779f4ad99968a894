"""``envlights export LIGHTS.json|LIGHTS.jsonl --to FORMAT -o FILE``: light sets to glTF, USD, Mitsuba, Blender or
three.js, and the ``--export FORMAT`` option of ``sample`` and ``video``.

Units and axes: :mod:`envlights.export._units` (one factor per export, printed; Blender +z up).
"""
from __future__ import annotations

import argparse

from ..errors import EnvlightsError
from ._commands import HELP
from ._common import EPILOG
from ._names import ANIMATED, EXPORT_FORMATS as FORMATS, EXPORT_SUFFIXES as SUFFIXES


def _scale(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'")
    return value


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got '{text}'")
    return value


def formats_of(text: str | None) -> list[str]:
    """``'gltf,usd'`` -> ``['gltf', 'usd']``; an unknown name is a one-line error."""
    if text is None:
        return []
    names = [t.strip().lower() for t in text.split(",") if t.strip()]
    bad = [t for t in names if t not in FORMATS]
    if bad or not names:
        raise EnvlightsError(f"--export: unknown export format '{','.join(bad) or text}' "
                             f"(expected one or more of {', '.join(FORMATS)}, comma-separated)")
    return list(dict.fromkeys(names))


def add_parser(sub) -> None:
    """Register ``export`` on the sub-command parsers ``sub``."""
    formats = "; ".join(f"{k} ({', '.join(v)})" for k, v in SUFFIXES.items())
    e = sub.add_parser(
        "export", help=HELP["export"],
        description="Write a light set (JSON) or a video's light sets (JSON Lines) as the distant lights of another "
                    f"tool: {formats}. A sequence becomes one animated file in {', '.join(ANIMATED)}, else one "
                    "file a frame (NAME_00017.xml, or {frame} in the name).", epilog=EPILOG)
    e.add_argument("lights", help="light set JSON or JSON Lines (envlights.lights/1)")
    e.add_argument("--to", help=f"format: {', '.join(FORMATS)} (default: from the output's suffix)")
    e.add_argument("-o", "--output", required=True, help="file to write")
    e.add_argument("--scale", type=_scale, help="cd/m2 of one map unit (makes the export absolute: lux, Blender "
                   "W/m2 at 683 lm/W); on a calibrated light set a further factor. Default 1")
    e.add_argument("--shadows", type=_count, metavar="K", help="the first K lights cast shadows (default: the lights "
                   "marked strong, else all; three.js the first 4)")
    e.add_argument("--fps", type=_scale, help="frame rate of a sequence whose sets carry no time (default 22)")
    e.add_argument("--background", metavar="MAP", help="glTF: show this lat-long map around the scene (tone-mapped "
                   "8-bit texture on an unlit sphere; for looking at, not light)")
    e.set_defaults(func=cmd_export)


def cmd_export(args) -> int:
    from pathlib import Path

    from ..export import export_lights, load_frames

    if args.to is not None and args.to.lower() not in FORMATS:
        raise EnvlightsError(f"--to: unknown export format '{args.to}' (expected one of {', '.join(FORMATS)})")
    to = None if args.to is None else args.to.lower()
    src, out = Path(args.lights), Path(args.output)
    if src.exists() and out.exists() and src.resolve() == out.resolve():
        raise EnvlightsError(f"{args.output}: is the input; choose another output")
    from ..export import check_output, format_of

    fmt = format_of(out, to)                        # a bad suffix or output is refused before reading anything
    check_output(out)
    if args.background is not None and fmt != "gltf":
        raise EnvlightsError(f"--background applies to glTF exports only, not {fmt}")
    frames, strong = load_frames(src)
    files, p = export_lights(frames, out, fmt, scale=args.scale, shadows=args.shadows, strong=strong, fps=args.fps,
                             background=args.background)
    print(describe(files, p))
    return 0


def describe(files, p) -> str:
    """One line about an export: what, where, and its factor."""
    where = str(files[0]) if len(files) == 1 else f"{files[0]} ... {files[-1]} ({len(files)} files)"
    frames = f", {len(p.frames)} frames" + (" animated" if len(files) == 1 else "") if p.animated else ""
    return (f"{where}: {p.n} {p.fmt} lights{frames}; intensity x colour = {p.factor:.6g} x rgb ({p.unit})")


# ------------------------------------------------------------------------ --export on sample and video
def add_export_argument(p) -> None:
    """``--export FORMAT[,FORMAT]`` on a command that writes light sets."""
    p.add_argument("--export", metavar="FORMAT[,FORMAT]",
                   help=f"also write the lights as {', '.join(FORMATS)} beside the output (its name, the format's "
                        "suffix: lights.gltf, .usda, .xml, .py, .js)")


def radiance_unit(args) -> dict:
    """``{"radiance_unit": "cd/m2"}`` where the map was calibrated (a calibration file's scale, or ``--scale`` of a
    video), else ``{}``: the key :mod:`envlights.export` reads to export in lux."""
    from ..export import ABSOLUTE_UNIT, UNIT_KEY

    if getattr(args, "scale", None) is not None:
        return {UNIT_KEY: ABSOLUTE_UNIT}
    if getattr(args, "calibration", None) is not None:
        from ..video import load_calibration

        if load_calibration(args.calibration).scale is not None:
            return {UNIT_KEY: ABSOLUTE_UNIT}
    return {}


def export_targets(output, formats) -> list[Path]:
    """The files ``--export`` writes beside ``output``: its name with each format's suffix (checked writable)."""
    from pathlib import Path

    from ..export import check_output, default_suffix

    out = Path(output)
    targets = [out.with_suffix(default_suffix(fmt)) for fmt in formats]
    for t in targets:
        if t.resolve() == out.resolve():
            raise EnvlightsError(f"{output}: --export would overwrite it; name the output .json or .jsonl")
        check_output(t)
    return targets


def check_exports(args) -> None:
    """Refuse a bad ``--export`` before any work (unknown format, unwritable target)."""
    formats = formats_of(getattr(args, "export", None))
    if formats:
        export_targets(args.output, formats)


def run_exports(args, output) -> list[str]:
    """Export the light sets just written to ``output`` in every ``--export`` format; one line each."""
    formats = formats_of(getattr(args, "export", None))
    if not formats:
        return []
    from ..export import export_lights, load_frames

    frames, strong = load_frames(output)
    lines = []
    for fmt, target in zip(formats, export_targets(output, formats)):
        files, p = export_lights(frames, target, fmt, strong=strong)
        lines.append(describe(files, p))
    return lines
