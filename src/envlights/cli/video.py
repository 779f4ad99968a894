"""``envlights video SOURCE -n 72 -o lights.jsonl``: an HDR video to filtered light sets, one JSON line a frame.

The lines go through the one output path (:class:`envlights.io.OutputPlan`): written as the frames arrive, each
flushed, to a unique temporary file beside the output, which replaces the output when the command ends; the
output is never half-written and is not touched before then. On an error or an interrupt after some frames the
complete light sets so far are put in place (every line whole: docs/formats.md, one light-set object a line,
``"frame"`` the frame number, the same number of lights in every line, light k the same light in every line);
before the first light set nothing is. ``--preview out.mp4`` writes a video of the frames with their lights drawn
over them.
"""
from __future__ import annotations

import itertools
import time

from ..errors import EnvlightsError
from ._commands import HELP
from ._names import (COLOURS, DEFAULT_METHOD, DOMAINS, FILTERS, ON_ERROR, PRIMARIES, SEQUENCES, STABLE_KEYS,
                     STREAM_METHODS, TRANSFERS)
from ._common import EPILOG, _positive_float, _positive_int, add_map_arguments, check_writable, source_files
from ._progress import frames_bar
from .export import add_export_argument, check_exports, radiance_unit, run_exports


def add_parser(sub) -> None:
    """Register ``video`` on the sub-command parsers ``sub``."""
    s = sub.add_parser(
        "video", help=HELP["video"],
        description="Make N directional lights for every frame of an HDR video -- light k the same light in every "
                    "frame (by default the first frame's lights, their directions fixed and their powers from "
                    "every frame; other methods filtered over time) -- and write one light-set JSON object a line "
                    "(docs/formats.md) as the frames arrive.", epilog=EPILOG)
    s.add_argument("source", nargs="?", help="a folder of HDR frames (.exr, .hdr, .pfm), a glob, a video file, "
                   "camera:N or synthetic:NAME[?key=value&...] (static, turn, moving-light, lamp, crossfade, "
                   "sun-crossing, hand-held, person, lamp-switch, pan); "
                   "or --rig")
    s.add_argument("-n", type=_positive_int, default=72, help="number of lights a frame (default 72)")
    s.add_argument("--method", choices=list(STREAM_METHODS),
                   help=f"light method (default {DEFAULT_METHOD}: accurate lights that stay still while the light "
                        f"sources stay and follow, without jumps, once the light has moved; powers from every "
                        f"frame; stable: the first frame's lights fixed; progressive: light k is sequence point k "
                        f"in every frame; see docs/guide/temporal.md)")
    s.add_argument("--filter", choices=("default",) + tuple(FILTERS), default="default",
                   help="temporal filter of each light's direction and power (default: none for steady and "
                        "stable lights, one-euro for the other methods)")
    s.add_argument("--warp", choices=("cdf", "flow"), help="progressive: the warp (cdf, or the smooth flow warp)")
    s.add_argument("--sequence", choices=SEQUENCES, help="progressive or accurate: the point sequence")
    s.add_argument("--colour", "--color", choices=COLOURS, help="progressive: colour of a light (simple, integration)")
    s.add_argument("--domain", choices=DOMAINS, help="sampling domain (default auto)")
    s.add_argument("--iterations", type=_positive_int, help="accurate, stable, steady: Lloyd iterations a frame")
    s.add_argument("--keys", type=int, metavar="K", help=f"stable: key lights that follow the concentrated light "
                   f"(default {STABLE_KEYS}; 0 to n-1)")
    add_map_arguments(s)
    g = s.add_argument_group("video input")
    g.add_argument("--fps", type=_positive_float, help="frame rate (default: the source's; 22 for frames in files)")
    g.add_argument("--transfer", choices=TRANSFERS,
                   help="video: inverse transfer function (default from the stream's tags; 8-bit untagged: srgb)")
    g.add_argument("--primaries", choices=tuple(PRIMARIES), help="video: colour primaries (default from the tags)")
    g.add_argument("--peak", type=_positive_float,
                   help="video: cd/m2 of signal 1.0 for relative transfer functions (hlg 1000, SDR 100)")
    g.add_argument("--scale", type=_positive_float, help="factor on the linear pixel values (absolute calibration)")
    g.add_argument("--on-error", choices=ON_ERROR, default="skip",
                   help="a frame that cannot be read: skip it with a warning (default) or stop")
    g.add_argument("--frames", type=_positive_int, metavar="N", help="stop after N frames of the source")
    g.add_argument("--rig", metavar="RIG.json", help="several cameras merged into one sphere a frame (each camera's "
                   "source, calibration, rotation; synced by their start times, else by the files' timecodes or creation "
                   "times, else by brightness changes)")
    g.add_argument("--fill", choices=("black", "mirror-ground", "constant"),
                   help="--rig: what the sphere no camera sees gets (default: the rig file's, else black)")
    s.add_argument("-o", "--output", required=True, help="JSON Lines file to write (one light set a line)")
    s.add_argument("--preview", metavar="VIDEO", help="also write a video of the frames with their lights drawn")
    add_export_argument(s)
    s.set_defaults(func=cmd_video)


def _method_options(args) -> dict:
    method = args.method or DEFAULT_METHOD
    given = {"sequence": args.sequence, "colour": args.colour, "domain": args.domain,
             "iterations": args.iterations, "warp": args.warp, "keys": args.keys}
    allowed = {"progressive": {"sequence", "colour", "domain", "warp"},
               "accurate": {"sequence", "domain", "iterations"},
               "stable": {"iterations", "keys"}, "steady": {"iterations"}}.get(method, set())
    for key, value in given.items():
        if value is not None and key not in allowed:
            raise EnvlightsError(f"--{key} does not apply to --method {method}")
    return {k: v for k, v in given.items() if v is not None}


def _source(args):
    from ..video import open_source

    if getattr(args, "rig", None) is not None:       # serve shares this and has no --rig
        from ..video import RigSource

        return RigSource(args.rig, fill=args.fill, on_error=args.on_error, fps=args.fps)
    if args.calibration is not None and args.projection == "latlong":
        projection = None                          # the calibration file says (default latlong)
    else:
        projection = args.projection
    return open_source(args.source, projection=projection, fps=args.fps, on_error=args.on_error,
                       rotate=args.rotate, scale=args.scale, transfer=args.transfer, primaries=args.primaries,
                       peak=args.peak, calibration=args.calibration, cx=args.cx, cy=args.cy, radius=args.radius,
                       fov=args.fov, model=args.lens)


class _Lines:
    """The JSON Lines output through the one output path: checked at once (:class:`envlights.io.OutputPlan`: a
    regular file or a new name, never one of ``inputs``); a unique temporary file beside it made at the first light
    set, one line written and flushed a light set, every line the same number of lights; :meth:`close` puts the
    complete lines in place over the output (none written: the output is not touched)."""

    def __init__(self, path, inputs=()):
        from pathlib import Path

        from ..io import OutputPlan

        self.path, self.file, self.count, self.n = Path(path), None, 0, None
        # not entered as the active plan: --preview writes through a plan of its own meanwhile, and the lines are
        # kept on an error or interrupt where the preview is not
        self._plan = OutputPlan([path], inputs)
        self._end = 0                                     # bytes of the complete lines written

    def write(self, lights) -> None:
        import json

        if self.n is None:
            self.n = len(lights)
        elif len(lights) != self.n:
            raise EnvlightsError(f"frame {lights.frame}: {len(lights)} lights, expected {self.n} as every frame")
        lights.extra.update(getattr(self, "extra", {}))
        data = (json.dumps(lights.to_dict()) + "\n").encode("utf-8")
        try:
            if self.file is None:
                self.file = open(self._plan.temporary(self.path), "wb")
            self.file.write(data)
            self.file.flush()
        except OSError as exc:
            raise EnvlightsError(f"{self.path}: cannot write the file ({exc.strerror or exc})") from None
        self._end += len(data)
        self.count += 1

    def close(self) -> None:
        """Put the complete lines written in place over the output (fsync, atomic replace, signals held); with
        none, remove the temporary and leave the output as it was."""
        import os

        plan, self._plan = self._plan, None
        if plan is None:
            return
        keep = self.count > 0
        try:
            if self.file is not None:
                self.file.close()
                if keep:
                    os.truncate(self.file.name, self._end)    # a line cut by a failed write is not kept
        except OSError:
            keep = False                                  # the lines cannot be trusted: keep none
        finally:
            self.file = None
        if keep:
            plan.commit()
        else:
            plan.abort()


def cmd_video(args) -> int:
    from pathlib import Path

    from ..temporal import LightStream
    from ..video import PreviewWriter

    if (args.source is None) == (args.rig is None):
        raise EnvlightsError("give a SOURCE or --rig RIG.json (one of them)")
    if args.fill is not None and args.rig is None:
        raise EnvlightsError("--fill applies to --rig only")
    if args.rig is not None:
        args.source = args.rig
    inputs = source_files(args.source) + [getattr(args, "calibration", None)]
    lines = _Lines(args.output, inputs)                 # checked now, written from the first light set
    check_writable(args.preview, inputs)
    check_exports(args)
    if args.preview is not None:
        from ..video import pick_codec

        pick_codec(args.preview)                      # an unknown suffix is refused before any work
    src_path = Path(args.source)
    for out in (args.output, args.preview):
        if out is not None and src_path.exists() and Path(out).resolve() == src_path.resolve():
            raise EnvlightsError(f"{out}: is the input; choose another output")
    options = _method_options(args)
    stream_kw = {} if args.method is None else {"method": args.method}
    stream = LightStream(args.n, filter=args.filter, **stream_kw, **options)
    lines.extra = radiance_unit(args)
    preview = None
    pending = {}                                          # frame number -> map, for the preview (delay frames)
    t0 = time.perf_counter()
    frames_in = 0
    with _source(args) as source:
        lines.extra.update(getattr(source, "metadata", {}))    # a rig: its cameras, offsets, sync, fill
        if args.preview is not None:
            preview = PreviewWriter(args.preview, fps=source.fps)
        total = source.length if args.frames is None else min(args.frames, source.length or args.frames)
        bar = _progress(args, total)
        ok = False
        try:
            frames = source if args.frames is None else itertools.islice(source, args.frames)
            for frame in frames:
                frames_in += 1
                if preview is not None:
                    pending[frame.index] = frame.envmap
                for lights in stream.push(frame):
                    _emit(lights, lines, preview, pending)
                if bar is not None:
                    bar.update(1)
            for lights in stream.flush():
                _emit(lights, lines, preview, pending)
            ok = True
        finally:
            if bar is not None:
                bar.close()
            try:
                lines.close()                             # the complete light sets, also after an error
            finally:
                if preview is not None:
                    preview.close(ok=ok and preview.frames > 0)
    seconds = time.perf_counter() - t0
    if lines.count == 0:
        raise EnvlightsError(f"{args.source}: no frames to make lights from")
    name = stream.filter.name if hasattr(stream.filter, "name") else args.filter
    print(f"{args.output}: {lines.count} light sets of {lines.n} lights ({stream.method}, filter {name}, delay "
          f"{stream.delay} frames) from {frames_in} frames of {source.name} in {seconds:.2f} s "
          f"({frames_in / max(seconds, 1e-9):.1f} frames/s)" + (f"; preview {args.preview}" if preview else "")
          + _rig_line(source))
    for line in run_exports(args, args.output):
        print(line)
    return 0


def _emit(lights, lines, preview, pending) -> None:
    lines.write(lights)
    if preview is not None:
        envmap = pending.pop(lights.frame, None)
        if envmap is not None:
            preview.write(envmap, lights.directions, lights.rgb)
        for k in [k for k in pending if k < lights.frame]:    # frames the stream gave no set for
            del pending[k]


def _progress(args, total):
    return frames_bar(args, total, unit="frame", desc="envlights video")


def _rig_line(source) -> str:
    rig = getattr(source, "metadata", {}).get("rig")
    if not rig:
        return ""
    by = rig["sync"] if rig["sync"] != "timestamps" else f"timestamps: {rig['clocks'][0]}"
    return (f"; rig offsets {dict(zip(rig['cameras'], rig['offsets']))} frames (by {by}), fill "
            f"{rig['fill']}, unseen {100 * rig.get('unseen', 0):.2f} %")
