"""``open_source(spec)``: the frame source a command-line SOURCE names."""
from __future__ import annotations

from pathlib import Path
from urllib.parse import parse_qsl

from ..errors import EnvlightsError
from ..io import FORMATS
from ._calibration import Calibration, load_calibration
from ._camera import CameraSource
from ._common import check_on_error
from ._file import VideoSource
from ._folder import GLOB_CHARS, FolderSource
from ._source import FrameSource
from ._synthetic_spec import parse_synthetic

SPECS = "a folder of HDR frames, a glob, an HDR image, a video file, camera:N or synthetic:NAME"


def _camera(spec: str, **options) -> CameraSource:
    body = spec.split(":", 1)[1]
    number, _, query = body.partition("?")
    try:
        index = int(number)
    except ValueError:
        raise EnvlightsError(f"{spec}: expected camera:N with N a camera number") from None
    extra = {}
    for key, value in parse_qsl(query):
        if key in ("exposures", "times"):
            try:
                extra[key] = [float(v) for v in value.split(",")]
            except ValueError:
                raise EnvlightsError(f"{spec}: {key} must be comma-separated numbers, got '{value}'") from None
        else:
            raise EnvlightsError(f"{spec}: unknown camera option '{key}' (expected exposures, times)")
    return CameraSource(index, **extra, **options)


def open_source(spec, *, projection: str | None = None, fps: float | None = None, on_error: str = "skip",
                rotate=None, scale: float | None = None, transfer: str | None = None,
                primaries: str | None = None, peak: float | None = None, calibration=None,
                **projection_options) -> FrameSource:
    """The :class:`FrameSource` that ``spec`` names.

    Parameters
    ----------
    spec : str or path
        A folder of HDR frames (.exr, .hdr, .pfm, natural name order), a glob (``'shots/*.exr'``), one HDR image, a
        video file (PyAV), ``camera:N[?exposures=E1,E2,...]`` (OpenCV; bracketed and merged to HDR with
        exposures), or ``synthetic:NAME[?key=value&...]`` (:class:`~envlights.video.SyntheticSource`).
    projection : {'latlong', 'fisheye', 'angular'}, optional
        How the frames map to directions (default: the calibration's, else latlong), with ``projection_options``
        (``cx, cy, radius, fov, model``) as :func:`~envlights.maps.make_projection`.
    fps : float, optional
        Frame rate (default: the stream's; 22 for frames in files).
    on_error : {'skip', 'stop'}
        A frame that cannot be read is reported by name and skipped, or stops the run.
    rotate : (yaw, pitch, roll), optional
        Orientation of the camera (degrees), as the core's ``--rotate``.
    scale : float, optional
        Factor on the linear pixel values (absolute calibration).
    transfer, primaries, peak : optional
        Video files and cameras: the inverse transfer function, the primaries, the cd/m2 of signal 1.0
        (:mod:`envlights.video._transfer`).
    calibration : Calibration or path, optional
        A calibration (file): its fields fill in the options not given here.
    """
    check_on_error(on_error)
    spec = str(spec)
    calib = (calibration if isinstance(calibration, Calibration) or calibration is None
             else load_calibration(calibration))
    opts = {k: v for k, v in projection_options.items() if v is not None}
    if calib is not None:
        projection = projection or calib.projection
        for key, value in calib.projection_options().items():
            opts.setdefault(key, value)
        rotate = rotate if rotate is not None else calib.rotate
        scale = scale if scale is not None else calib.scale
        transfer = transfer or calib.transfer
    projection = projection or "latlong"
    common = dict(projection=projection, rotate=rotate, scale=scale, **opts)

    if spec.startswith("synthetic:"):
        for key, value in (("rotate", rotate), ("scale", scale), ("transfer", transfer), ("primaries", primaries),
                           ("peak", peak)):
            if value is not None:
                raise EnvlightsError(f"{spec}: {key} does not apply to a synthetic source")
        defaults = {"projection": projection, **opts}
        if fps is not None:
            defaults["fps"] = fps
        return parse_synthetic(spec, **defaults)
    if spec.startswith("camera:"):
        if primaries is not None:
            raise EnvlightsError(f"{spec}: primaries do not apply to a camera (its pictures are taken as sRGB)")
        response = None if calib is None else calib.response
        return _camera(spec, transfer=transfer or "srgb", peak=peak, fps=fps, on_error=on_error,
                       response=response, **common)
    path = Path(spec)
    if path.is_dir() or (GLOB_CHARS & set(spec) and not path.exists()) or \
            (path.is_file() and path.suffix.lower() in FORMATS):
        for key, value in (("transfer", transfer), ("primaries", primaries), ("peak", peak)):
            if value is not None:
                raise EnvlightsError(f"{spec}: {key} applies to video files and cameras, not to HDR frames")
        return FolderSource(spec, fps=fps, on_error=on_error, **common)
    if path.is_file():
        return VideoSource(path, transfer=transfer, primaries=primaries, peak=peak, fps=fps, on_error=on_error,
                           **common)
    raise EnvlightsError(f"{spec}: no such file, folder or source (expected {SPECS})")
