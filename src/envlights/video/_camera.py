"""Frames from a live camera through OpenCV, optionally bracketed and merged to HDR per frame (Debevec)."""
from __future__ import annotations

import time
import warnings

import numpy as np

from ..errors import EnvlightsError, EnvlightsWarning
from ._calibration import calibrate_response, check_response, merge_exposures
from ._common import FrameMaker
from ._source import Frame, FrameSource
from ._transfer import TRANSFERS, codes_to_linear, to_linear


def _cv2():
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)   # no "can't open camera" lines of its own
    return cv2


class CameraSource(FrameSource):
    """Frames of a camera (``camera:N``): OpenCV's ``VideoCapture(N)``.

    Parameters
    ----------
    index : int
        The camera's number (``/dev/videoN`` on Linux).
    exposures : list of float, optional
        Bracket every frame: for each value, set ``CAP_PROP_EXPOSURE`` to it (the driver's unit; on V4L2 100 us
        steps, on others log2 seconds), grab and read one picture, then merge the bracket with OpenCV's
        ``MergeDebevec``. ``times`` (seconds) are the exposure times the merge divides by (default
        ``2 ** exposures``).
    response : array, optional
        The camera's response (a calibration file's); default: calibrated from the first bracket with
        ``CalibrateDebevec``.
    transfer : str
        Without bracketing, the 8-bit pictures are display-referred: linearised by this inverse transfer function
        (default ``srgb``) times ``peak`` cd/m2 (default 100).
    fps : float, optional
        Frame rate to report (default: the camera's, else 22); frame times are measured by the clock.
    projection, rotate, scale, **projection_options
        How the pictures map to directions, and a factor on the linear values.

    Raises
    ------
    EnvlightsError
        ``camera:N: no camera found`` when the camera does not open.
    """

    def __init__(self, index: int, *, exposures=None, times=None, response=None, transfer: str = "srgb",
                 peak: float | None = None, fps: float | None = None, on_error: str = "skip",
                 projection: str = "latlong", rotate=None, scale=None, capture=None, **projection_options):
        self.index = int(index)
        self.name = f"camera:{self.index}"
        if transfer not in TRANSFERS:
            raise EnvlightsError(f"unknown transfer function '{transfer}' (expected one of {', '.join(TRANSFERS)})")
        self.transfer, self.peak = transfer, peak
        self.exposures = None if exposures is None else [float(e) for e in np.atleast_1d(exposures)]
        if self.exposures is not None and len(self.exposures) < 2:
            raise EnvlightsError(f"{self.name}: a bracket needs at least 2 exposures")
        if times is None and self.exposures is not None:
            times = [2.0 ** e for e in self.exposures]
        self.times = None if times is None else [float(t) for t in times]
        self.response = None if response is None else check_response(response, f"{self.name}: response")
        self._options = dict(projection=projection, rotate=rotate, scale=scale, **projection_options)
        FrameMaker(self.name, **self._options)
        cv2 = _cv2()
        self._cap = capture if capture is not None else cv2.VideoCapture(self.index)
        if not self._cap.isOpened():
            self._cap.release()
            self._cap = None
            raise EnvlightsError(f"{self.name}: no camera found")
        rate = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = float(fps) if fps is not None else (rate if rate > 0 else 22.0)
        self.length = None

    def _read(self) -> np.ndarray | None:
        ok, bgr = self._cap.read()
        return None if not ok or bgr is None else np.ascontiguousarray(bgr[:, :, ::-1])

    def _bracket(self) -> list | None:
        cv2 = _cv2()
        images = []
        for e in self.exposures:
            self._cap.set(cv2.CAP_PROP_EXPOSURE, e)
            self._cap.grab()                               # one picture to let the new exposure take
            img = self._read()
            if img is None:
                return None
            images.append(img)
        return images

    def linear(self, picture) -> np.ndarray:
        """One 8-bit picture, or a bracket of them, to linear radiance ``(H, W, 3)`` float32."""
        if self.exposures is None:
            picture = np.asarray(picture)
            if picture.dtype == np.uint8:                  # a table of the 256 codes (codes_to_linear)
                return codes_to_linear(picture, 255, self.transfer, self.peak)
            return to_linear(picture.astype(np.float32) / 255.0, self.transfer, self.peak)
        if self.response is None:
            self.response = calibrate_response(picture, self.times)
        return merge_exposures(picture, self.times, self.response)

    def __iter__(self):
        if self._cap is None:
            raise EnvlightsError(f"{self.name}: the camera is closed")
        maker = FrameMaker(self.name, **self._options)
        start = time.perf_counter()
        index = 0
        try:
            while True:
                picture = self._read() if self.exposures is None else self._bracket()
                if picture is None:
                    if index == 0:
                        raise EnvlightsError(f"{self.name}: the camera gives no pictures")
                    warnings.warn(f"{self.name}: the camera stopped after {index} frame(s)", EnvlightsWarning,
                                  stacklevel=2)
                    return
                envmap = maker.make(self.linear(picture), f"{self.name}#{index}")
                yield Frame(index, time.perf_counter() - start, envmap, f"{self.name}#{index}")
                index += 1
        finally:
            self.close()

    def close(self) -> None:
        cap = getattr(self, "_cap", None)
        if cap is not None:
            cap.release()
            self._cap = None
