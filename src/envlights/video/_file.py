"""Frames from a video file through PyAV: 10-bit HDR (PQ, HLG; BT.2020) or 8-bit display-referred video.

Each decoded picture is read at its own bit depth -- Y'CbCr planes through FFmpeg's swscale only to upsample the
chroma to ``yuv444p16le`` (an exact shift of the codes), RGB formats as they are decoded -- then turned into
linear light by :mod:`envlights.video._transfer` (the stream's ``colorspace``, ``color_range``, ``color_trc`` and
``color_primaries`` tags, or the options that override them), converted to linear BT.709 RGB and scaled.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import EnvlightsError, EnvlightsWarning
from ._common import FrameMaker, FrameSizeError, bad_frame, check_on_error, reason_of
from ._source import Frame, FrameSource
from ._transfer import (INTERPOLATED, MATRIX_CODES, PRIMARIES, PRIMARY_CODES, TRANSFERS, TRC_CODES,
                        codes_to_linear, primaries_matrix, to_linear, to_linear_table, ycbcr_to_linear,
                        ycbcr_to_rgb)

#: RGB pixel formats read as decoded (no swscale: its RGB depth conversions dither), with their code maximum.
RGB_FORMATS = {"rgb24": 255, "bgr24": 255, "gbrp": 255, "rgb48le": 65535, "gbrp10le": 1023, "gbrp12le": 4095,
               "gbrp16le": 65535, "gbrpf32le": 1.0}


def _av():
    try:
        import av
    except ImportError:
        raise EnvlightsError("reading video files needs PyAV: pip install 'envlights[video]' (or pip install av)") \
            from None
    av.logging.set_level(av.logging.PANIC)
    return av


def frame_signal(frame) -> tuple[np.ndarray, dict]:
    """A decoded PyAV frame to its non-linear R'G'B' signal in [0, 1] ``(H, W, 3)`` and its colour tags."""
    kind, data, tags = _frame_values(frame)
    return _signal(kind, data), tags


def _signal(kind, data) -> np.ndarray:
    """The non-linear R'G'B' signal in [0, 1] of what :func:`_frame_values` returned."""
    if kind == "codes":
        return np.asarray(data[0], dtype=np.float32) / np.float32(data[1])
    if kind == "signal":
        return data
    planes, bits, full, kr, kb = data
    codes = planes.astype(np.float32) * np.float32(2.0 ** (bits - 16))
    return ycbcr_to_rgb(codes[..., 0], codes[..., 1], codes[..., 2], bits, full, kr, kb)


def _frame_values(frame):
    """What a decoded PyAV frame holds, with its colour tags: ``("codes", (codes, code_max), tags)`` for integer
    RGB formats (as decoded), ``("signal", rgb, tags)`` for float RGB, ``("ycbcr", (planes, bits, full, kr, kb),
    tags)`` for Y'CbCr (``planes`` (H, W, 3) uint16 ``yuv444p16le``: codes << (16 - bits), chroma upsampled)."""
    fmt = frame.format.name
    tags = {"trc": int(frame.color_trc), "primaries": int(frame.color_primaries),
            "colorspace": int(frame.colorspace), "range": int(frame.color_range), "format": fmt}
    comps = frame.format.components
    bits = int(comps[0].bits)
    tags["bits"] = bits
    if fmt in RGB_FORMATS:
        arr = frame.to_ndarray()
        if fmt == "bgr24":
            arr = arr[..., ::-1]
        if fmt == "gbrpf32le":
            return "signal", np.asarray(arr, dtype=np.float32), tags
        return "codes", (arr, RGB_FORMATS[fmt]), tags
    if frame.format.is_rgb:
        raise EnvlightsError(f"unsupported RGB pixel format '{fmt}'")
    if len(comps) < 3:
        raise EnvlightsError(f"unsupported pixel format '{fmt}' (grey or no colour)")
    planes = frame.reformat(format="yuv444p16le").to_ndarray()
    full = tags["range"] == 2 or fmt.startswith("yuvj")
    kr_kb = MATRIX_CODES.get(tags["colorspace"])
    if kr_kb is None:
        if tags["colorspace"] in (10, 14):
            raise EnvlightsError("constant-luminance or ICtCp Y'CbCr is not supported (BT.2020 NCL is)")
        kr_kb = MATRIX_CODES[9] if PRIMARY_CODES.get(tags["primaries"]) == "bt2020" else MATRIX_CODES[1]
    return "ycbcr", (planes, bits, full, *kr_kb), tags


def _tag(container, stream, key):
    """A metadata tag of the stream or else the container, any case (Matroska writes ``TIMECODE``)."""
    for tags in (stream.metadata, container.metadata):
        for k, v in tags.items():
            if k.lower() == key:
                return str(v)
    return None


def capture_time(container, stream, fps: float) -> tuple[float | None, str | None]:
    """The capture time of a video's first frame and its clock, from the file's metadata, else ``(None, None)``.

    * a SMPTE ``timecode`` tag (MOV/MP4's tmcd track, Matroska's TIMECODE tag: ``HH:MM:SS:FF``, ``;`` for
      drop-frame, read as if non-drop): ``(HH 3600 + MM 60 + SS + FF / round(fps))`` seconds of the day, frame-exact;
    * else a ``creation_time`` with a fraction of a second (ISO 8601; Matroska keeps microseconds) plus the first
      frame's presentation time (``start_time time_base``): POSIX seconds. A creation time in whole seconds (MOV and
      MP4 keep no more) is not used: it would sync to a second, tens of frames.
    """
    import re
    from datetime import datetime

    code = _tag(container, stream, "timecode")
    if code is not None:
        m = re.fullmatch(r"\s*(\d{1,2}):(\d{2}):(\d{2})[:;.,](\d{1,3})\s*", code)
        if m and fps > 0:
            h, mi, sec, ff = (int(g) for g in m.groups())
            return h * 3600.0 + mi * 60.0 + sec + ff / max(1, round(fps)), "timecode"
    made = _tag(container, stream, "creation_time")
    if made is not None:
        try:
            when = datetime.fromisoformat(made.strip().replace("Z", "+00:00"))
        except ValueError:
            return None, None
        if when.microsecond and when.tzinfo is not None:
            first = float(stream.start_time * stream.time_base) if stream.start_time is not None and \
                stream.time_base else 0.0
            return when.timestamp() + first, "creation_time"
    return None, None


class VideoSource(FrameSource):
    """Frames of a video file decoded to linear light.

    Parameters
    ----------
    path : path-like
        Any file FFmpeg (through PyAV) reads: MP4, MKV, MOV with HEVC, AV1, VP9, ProRes, FFV1, H.264, ...
    transfer : str, optional
        Override the stream's transfer characteristics (:data:`~envlights.video._transfer.TRANSFERS`). Default:
        from ``color_trc`` (SMPTE 2084 -> ``pq``, ARIB STD-B67 -> ``hlg``, BT.709 / BT.2020 -> ``bt709``,
        IEC 61966-2-1 -> ``srgb``); an untagged 8-bit stream is taken as ``srgb`` (with a warning), an untagged
        deeper one is refused (say ``--transfer``).
    primaries : str, optional
        Override ``color_primaries`` (:data:`~envlights.video._transfer.PRIMARIES`). Default: from the tag; untagged
        streams are BT.2020 for PQ and HLG, else BT.709.
    peak : float, optional
        cd/m2 of signal 1.0 for relative transfer functions (``hlg`` default 1000, SDR default 100).
    fps : float, optional
        Override the stream's frame rate (frame times then are ``index / fps``).
    on_error : {'skip', 'stop'}
        A packet that does not decode is reported (``<file>#<packet>: skipped: <reason>``) and skipped, or stops.
    projection, rotate, scale, **projection_options
        How the pictures map to directions, and a factor on the linear values (an absolute calibration).
    """

    def __init__(self, path, *, transfer: str | None = None, primaries: str | None = None,
                 peak: float | None = None, fps: float | None = None, on_error: str = "skip",
                 projection: str = "latlong", rotate=None, scale=None, **projection_options):
        av = _av()
        self.path = Path(path)
        self.name = str(path)
        self.on_error = check_on_error(on_error)
        if transfer is not None and transfer not in TRANSFERS:
            raise EnvlightsError(f"unknown transfer function '{transfer}' (expected one of {', '.join(TRANSFERS)})")
        if primaries is not None and primaries not in PRIMARIES:
            raise EnvlightsError(f"unknown primaries '{primaries}' (expected one of {', '.join(PRIMARIES)})")
        self.transfer, self.primaries, self.peak = transfer, primaries, peak
        self._options = dict(projection=projection, rotate=rotate, scale=scale, **projection_options)
        FrameMaker(self.name, **self._options)
        if not self.path.exists():
            raise EnvlightsError(f"{path}: no such file")
        try:
            self._container = av.open(str(path))
        except av.error.EOFError:
            raise EnvlightsError(f"{path}: the video has no frames (the file ends before its first frame)") \
                from None
        except av.error.FFmpegError as exc:
            raise EnvlightsError(f"{path}: not a readable video file ({exc.strerror or type(exc).__name__})") \
                from None
        if not self._container.streams.video:
            self._container.close()
            raise EnvlightsError(f"{path}: the file has no video stream")
        stream = self._container.streams.video[0]
        stream.thread_type = "AUTO"
        rate = stream.average_rate or stream.guessed_rate or stream.base_rate
        self.stream_fps = float(rate) if rate else None
        self.fps = float(fps) if fps is not None else (self.stream_fps or 22.0)
        if not self.fps > 0:
            raise EnvlightsError(f"{path}: the frame rate must be positive, got {fps}")
        self._fps_override = fps is not None
        self.length = int(stream.frames) if stream.frames else None
        if self.length is None and self.stream_fps:        # an estimate from the duration (for the progress bar)
            if stream.duration and stream.time_base:
                seconds = float(stream.duration * stream.time_base)
            else:
                seconds = (self._container.duration or 0) / 1e6     # microseconds (AV_TIME_BASE)
            self.length = int(round(seconds * self.stream_fps)) or None
        self.capture_start, self.capture_clock = capture_time(self._container, stream, self.fps)
        self._stream = stream
        self._conversion = None
        self._iterated = False

    # ------------------------------------------------------------------------------------------ colour
    def conversion(self, tags: dict) -> tuple[str, str]:
        """The transfer function and primaries used for a stream with these tags (override first)."""
        transfer = self.transfer or TRC_CODES.get(tags["trc"])
        if transfer is None:
            if tags["bits"] > 8:
                raise EnvlightsError(f"{self.name}: the stream does not say its transfer function (color_trc "
                                     f"{tags['trc']}); say --transfer pq, hlg, ...")
            warnings.warn(f"{self.name}: the stream does not say its transfer function; taken as sRGB "
                          f"(say --transfer)", EnvlightsWarning, stacklevel=2)
            transfer = "srgb"
        if self.peak is not None and transfer in ("pq", "hlg-display"):
            raise EnvlightsError(f"--peak does not apply to the absolute transfer function '{transfer}'")
        primaries = self.primaries or PRIMARY_CODES.get(tags["primaries"])
        if primaries is None:
            primaries = "bt2020" if transfer in ("pq", "hlg", "hlg-display") else "bt709"
        return transfer, primaries

    def linear(self, frame) -> np.ndarray:
        """A decoded PyAV frame to linear BT.709 RGB (cd/m2 for PQ and HLG), ``(H, W, 3)`` float32."""
        kind, data, tags = _frame_values(frame)
        if self._conversion is None:
            transfer, primaries = self.conversion(tags)
            self._conversion = transfer, primaries, primaries_matrix(primaries)
        transfer, _, matrix = self._conversion
        if kind == "ycbcr" and transfer in INTERPOLATED:       # one pass: matrix, table, primaries
            return ycbcr_to_linear(*data, transfer, self.peak, matrix)
        if kind == "codes":                        # integer codes: an exact table lookup
            rgb = codes_to_linear(*data, transfer, self.peak)
        elif kind == "signal":                     # float RGB: interpolated in a fine table
            rgb = to_linear_table(data, transfer, self.peak)
        else:                                      # hlg-display, bt709: colour-science on every pixel
            rgb = to_linear(_signal(kind, data), transfer, self.peak)
        if matrix is not None:
            rgb = rgb @ matrix.T.astype(np.float32)
            np.maximum(rgb, 0.0, out=rgb)          # colours outside the BT.709 gamut: their negative part dropped
        return rgb

    @property
    def colour_info(self) -> dict | None:
        """The transfer function and primaries in use (after the first frame), for messages and files."""
        return None if self._conversion is None else {"transfer": self._conversion[0], "primaries": self._conversion[1]}

    # ------------------------------------------------------------------------------------------ frames
    def _decoded(self):
        av = _av()
        for k, packet in enumerate(self._container.demux(self._stream)):
            try:
                frames = packet.decode()
            except av.error.FFmpegError as exc:
                bad_frame(f"{self.name}#packet{k}", exc.strerror or type(exc).__name__, self.on_error)
                continue
            yield from frames

    def __iter__(self):
        if self._iterated:
            raise EnvlightsError(f"{self.name}: a video source is read once (open it again)")
        self._iterated = True
        maker = FrameMaker(self.path.name, **self._options)
        start, index = None, 0
        try:
            for frame in self._decoded():
                name = f"{self.name}#{index}"
                if start is None and frame.time is not None:
                    start = frame.time                    # times count from the first decoded picture
                if getattr(frame, "is_corrupt", False):
                    bad_frame(name, "corrupt picture", self.on_error)
                    index += 1
                    continue
                try:
                    envmap = maker.make(self.linear(frame), name)
                except FrameSizeError:
                    raise
                except EnvlightsError as exc:
                    if self._conversion is None:          # the stream's colour cannot be read: no frame can
                        raise
                    bad_frame(name, reason_of(exc, maker.label), self.on_error)
                    index += 1
                    continue
                t = frame.time
                if self._fps_override or t is None:
                    t = index / self.fps
                else:
                    t = t - start
                yield Frame(index, float(t), envmap, name)
                index += 1
        finally:
            self.close()
        if maker.first is None:
            raise EnvlightsError(f"{self.name}: the video has no frames" if index == 0 else
                                 f"{self.name}: none of the {index} frame(s) could be decoded")

    def close(self) -> None:
        c = getattr(self, "_container", None)
        if c is not None:
            c.close()
            self._container = None
