"""A preview video: each frame tone-mapped, its lights drawn over it (OpenCV circles), encoded with PyAV."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..colour import luminance, to_uint8, tonemap
from ..errors import EnvlightsError
from ..io import atomic_path

#: Encoders tried for a preview, by file suffix, first available wins.
CODECS = {".mp4": ("libx264", "h264", "mpeg4"), ".mov": ("libx264", "h264", "mpeg4"),
          ".mkv": ("libx264", "h264", "mpeg4", "ffv1"), ".avi": ("mpeg4",), ".webm": ("libvpx-vp9", "libvpx")}


def pick_codec(path) -> str:
    """The first encoder this PyAV build has for the file's suffix (an unknown suffix is refused)."""
    import av

    suffix = Path(path).suffix.lower()
    if suffix not in CODECS:
        raise EnvlightsError(f"{path}: a preview is {', '.join(CODECS)} (got '{suffix or '(none)'}')")
    for name in CODECS[suffix]:
        try:
            av.codec.Codec(name, "w")
            return name
        except Exception:   # an encoder this build lacks
            continue
    raise EnvlightsError(f"{path}: PyAV here has none of the encoders {', '.join(CODECS[suffix])}")


class PreviewWriter:
    """Writes a preview video frame by frame, through the one output path (a temporary file beside ``path``
    that replaces it when :meth:`close` succeeds; removed on failure, ``path`` left as it was).

    Parameters
    ----------
    path : path-like
        ``.mp4`` / ``.mov`` / ``.mkv`` (H.264, else MPEG-4 Part 2), ``.avi`` (MPEG-4), ``.webm`` (VP9).
    fps : float
        Frame rate of the video.
    min_width : int
        Small frames are enlarged (nearest pixel) to at least this width.
    exposure : float, optional
        Tone-mapping exposure; default: fixed from the first frame (so brightness changes stay visible).
    """

    def __init__(self, path, fps: float = 22.0, min_width: int = 512, exposure: float | None = None):
        import av

        self.path = Path(path)
        self.codec = pick_codec(path)
        self.fps = fps
        self.min_width = int(min_width)
        self.exposure = exposure
        self._ctx = atomic_path(self.path)
        self._tmp = self._ctx.__enter__()
        try:
            self._container = av.open(str(self._tmp), "w")
        except Exception as exc:
            self._ctx.__exit__(type(exc), exc, None)
            raise EnvlightsError(f"{path}: cannot write the preview ({exc})") from None
        self._stream = None
        self.frames = 0

    def _open_stream(self, width: int, height: int):
        from fractions import Fraction

        rate = Fraction(self.fps).limit_denominator(1001)
        s = self._container.add_stream(self.codec, rate=rate)
        s.width, s.height = width, height
        s.pix_fmt = "yuv420p"
        if self.codec in ("libx264", "h264"):
            s.options = {"crf": "20", "preset": "veryfast"}
        self._stream = s

    def image(self, envmap, directions, rgb=None) -> np.ndarray:
        """The preview picture of one frame, 8-bit RGB: the tone-mapped map and a circle at each light
        (radius growing with the light's share of the brightest light's luminance)."""
        import cv2

        if self.exposure is None:
            y = envmap.luminance
            pos = y[y > 0]
            self.exposure = 1.0 / max(float(np.percentile(pos, 99)) if pos.size else 1.0, 1e-12)
        img = to_uint8(tonemap(envmap.rgb, exposure=self.exposure))
        h, w = img.shape[:2]
        k = max(1, math.ceil(self.min_width / w))
        height, width = h * k + (h * k) % 2, w * k + (w * k) % 2
        big = np.zeros((height, width, 3), np.uint8)
        big[:h * k, :w * k] = cv2.resize(img, (w * k, h * k), interpolation=cv2.INTER_NEAREST) if k > 1 else img
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        if len(d):
            x, y, ok = envmap.projection.to_pixel(d @ envmap.rotation, h, w)       # R^T d: image directions
            share = np.ones(len(d)) if rgb is None else luminance(rgb) / max(float(luminance(rgb).max()), 1e-300)
            for xi, yi, good, s in zip(x * k, y * k, ok, share):
                if good and np.isfinite(xi) and np.isfinite(yi):
                    centre = (int(round(xi)), int(round(yi)))
                    r = int(round((2 + 6 * math.sqrt(max(s, 0.0))) * max(1, k / 2)))
                    cv2.circle(big, centre, r + 1, (0, 0, 0), 1, cv2.LINE_AA)
                    cv2.circle(big, centre, r, (40, 255, 40), 1, cv2.LINE_AA)
        return big

    def write(self, envmap, directions, rgb=None) -> None:
        """Add one frame: ``envmap`` with lights at ``directions`` ``(n, 3)`` of irradiance ``rgb``."""
        import av

        picture = self.image(envmap, directions, rgb)
        if self._stream is None:
            self._open_stream(picture.shape[1], picture.shape[0])
        elif picture.shape[:2] != (self._stream.height, self._stream.width):
            raise EnvlightsError(f"{self.path}: preview frames must share one size")
        frame = av.VideoFrame.from_ndarray(picture, format="rgb24")
        frame.pts, frame.time_base = self.frames, 1 / self._stream.average_rate   # explicit: no encoder guesses
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self, ok: bool = True) -> None:
        """Finish the video and put it in place (``ok``), or throw it away."""
        if self._container is None:
            return
        try:
            if ok and self._stream is not None:
                for packet in self._stream.encode():
                    self._container.mux(packet)
            self._container.close()
        finally:
            self._container = None
        if ok and self.frames:
            self._ctx.__exit__(None, None, None)
        else:
            err = EnvlightsError("no preview frames")
            self._ctx.__exit__(type(err), err, None)
            if os.path.exists(self._tmp):
                os.unlink(self._tmp)

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        self.close(ok=kind is None)
        return False
