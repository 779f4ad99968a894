"""Reading and writing HDR images: OpenEXR, Radiance ``.hdr`` and PFM, through one input path.

Pixel values are linear radiance, returned as ``float32`` arrays of shape ``(H, W, 3)`` in RGB order, row 0 at the
top. Every read goes the same way (:func:`read_hdr`): the path is checked to be a regular file before it is
opened (:mod:`._detect`), the format is known by the file's magic bytes, each reader checks the sizes its header
claims against the file's length before it allocates, and every failure is one :class:`EnvlightsError` line,
``<file>: <what is wrong>``. OpenEXR goes through the official ``OpenEXR`` bindings after its headers and chunk
table are checked here (:mod:`._exr`); Radiance RGBE (:mod:`._radiance`) and PFM (:mod:`._pfm`) are decoded here.

Negative, NaN and infinite pixels are not light (../shared/CONVENTIONS.md): :func:`read_hdr` clamps them to zero and
emits one :class:`~envlights.errors.EnvlightsWarning` that counts them.
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from ..errors import EnvlightsError, EnvlightsWarning
from ._detect import KIND, detect, foreign, open_image, quiet_output
from ._exr import read_exr
from ._files import atomic_path
from ._pfm import read_pfm
from ._radiance import read_radiance

#: File suffixes :func:`read_hdr` understands, with the format each names.
FORMATS = {".exr": "OpenEXR", ".hdr": "Radiance RGBE", ".pic": "Radiance RGBE", ".pfm": "PFM"}
_SUFFIX_KEY = {".exr": "exr", ".hdr": "radiance", ".pic": "radiance", ".pfm": "pfm"}


def _cv2():
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    return cv2


def clamp_invalid(rgb: np.ndarray, name: str = "image", copy: bool = True) -> np.ndarray:
    """Return ``rgb`` with negative, NaN and infinite values set to 0, warning with their count.

    ``copy=False`` clamps a float32 array in place (a reader's own array). The work goes a band of rows at a time,
    so a large image needs no full-size temporaries beyond the one copy."""
    with np.errstate(all="ignore"):                             # huge finite values overflow the sum: no warning
        # the usual case: two vectorised passes (min and max propagate a NaN; +inf is the only bad value > 0)
        if rgb.min(initial=0.0) >= 0 and rgb.max(initial=0.0) < np.inf:
            return rgb
    own = not copy and rgb.dtype == np.float32 and rgb.flags.writeable and rgb.flags.c_contiguous
    out = rgb if own else np.array(rgb, dtype=np.float32, order="C")
    count = n_nonfinite = 0
    flat = out.reshape(-1)
    for i in range(0, flat.size, 1 << 22):
        band = flat[i:i + (1 << 22)]
        nonfinite = ~np.isfinite(band)
        bad = nonfinite | (band < 0)
        n_nonfinite += int(np.count_nonzero(nonfinite))
        count += int(np.count_nonzero(bad))
        band[bad] = 0.0
    if count:
        warnings.warn(
            f"{name}: clamped {count} pixel value(s) to 0 ({n_nonfinite} NaN or infinite, "
            f"{count - n_nonfinite} negative)", EnvlightsWarning, stacklevel=3)
    return out


def _decode(buf: np.ndarray, name: str, suffix: str, layer: str | None, stream=None) -> np.ndarray:
    key = detect(buf[:16])
    expected = _SUFFIX_KEY.get(suffix)
    if key is None:
        what = foreign(buf[:16])
        if what:
            raise EnvlightsError(f"{name}: {what}, not an HDR image (envlights reads OpenEXR, Radiance RGBE and PFM)")
        if expected is None:
            raise EnvlightsError(
                f"{name}: unknown image format '{suffix or '(none)'}' (expected one of {', '.join(FORMATS)})")
        raise EnvlightsError(f"{name}: not a readable {KIND[expected]} file (no {KIND[expected]} signature)")
    if expected is not None and key != expected:
        warnings.warn(f"{name}: the file is {KIND[key]}, not {KIND[expected]} as its name says; read as {KIND[key]}",
                      EnvlightsWarning, stacklevel=3)
    if layer is not None and key != "exr":
        raise EnvlightsError(f"{name}: --layer {layer!r}: a {KIND[key]} file has no layers")
    try:
        with np.errstate(all="ignore"):
            if key == "exr":
                return read_exr(buf, name, layer, stream)
            return read_radiance(buf, name) if key == "radiance" else read_pfm(buf, name)
    except EnvlightsError as exc:           # the last guard of "one line": a file name or quote with a line break
        msg = str(exc)
        if "\n" in msg or "\r" in msg:
            raise EnvlightsError(msg.replace("\r", "\\r").replace("\n", "\\n")) from None
        raise


def decode_hdr(data, name: str = "<bytes>", layer: str | None = None) -> np.ndarray:
    """Decode an HDR image held in memory (``bytes`` or a ``uint8`` array), exactly as :func:`read_hdr` would.

    The suffix of ``name`` plays the part of a file's suffix. For the fuzz targets and the property tests.
    """
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    if buf.size == 0:
        raise EnvlightsError(f"{name}: the file is empty")
    rgb = _decode(buf, name, Path(name).suffix.lower(), layer)
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise EnvlightsError(f"{name}: the image is empty")
    return clamp_invalid(rgb, name)


def read_hdr(path: str | os.PathLike, layer: str | None = None) -> np.ndarray:
    """Read an HDR image as linear RGB radiance.

    Parameters
    ----------
    path : path-like
        An OpenEXR, Radiance RGBE or PFM file, known by its content (a suffix that says otherwise gets a warning).
        Directories, named pipes, devices and sockets are refused before they are opened.
    layer : str, optional
        OpenEXR only: the layer or part to read (``diffuse`` for ``diffuse.R``, ``diffuse.G``, ``diffuse.B``; a
        part's name). By default the only RGB layer, else the bare R, G, B; ambiguous files are refused with the
        list of their layers.

    Returns
    -------
    ndarray, float32, shape (H, W, 3)
        RGB radiance, row 0 at the top; alpha, where present, is dropped; a grey image (PFM ``Pf``, OpenEXR ``Y``)
        is replicated to RGB. Invalid values are clamped to 0 with one warning.

    Raises
    ------
    EnvlightsError
        One line, ``<path>: <what is wrong>``: missing, not a regular file, empty, of another format, truncated or
        damaged, larger than memory, of an unsupported kind, or without RGB channels.
    """
    path = Path(path)
    with open_image(path) as f:
        rgb = _decode(f.buf, str(path), path.suffix.lower(), layer, f.stream)
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise EnvlightsError(f"{path}: the image is empty")
    return clamp_invalid(rgb, str(path), copy=False)        # the array is ours: clamp it in place


def write_exr(path: str | os.PathLike, rgb: np.ndarray, half: bool = False) -> None:
    """Write linear RGB radiance ``(H, W, 3)`` as an OpenEXR file (float, or half with ``half=True``), through
    :func:`~envlights.io.atomic_path` (whole or not at all)."""
    import OpenEXR

    rgb = np.ascontiguousarray(rgb, dtype=np.float16 if half else np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise EnvlightsError(f"{path}: write_exr needs an (H, W, 3) array, got shape {rgb.shape}")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    error = None
    with atomic_path(path) as tmp:
        with quiet_output() as said:
            try:
                with OpenEXR.File(header, {"RGB": rgb}) as f:
                    f.write(str(tmp))
            except Exception as exc:        # the bindings raise bare RuntimeError (a full disk too); their text went to `said`
                error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if error is not None:
            raise EnvlightsError(f"{path}: cannot write the OpenEXR file ({(said or [error])[0][:120]})")


def write_hdr(path: str | os.PathLike, rgb: np.ndarray) -> None:
    """Write linear RGB radiance as Radiance ``.hdr`` or ``.pfm`` (by the suffix), through OpenCV and
    :func:`~envlights.io.atomic_path` (whole or not at all)."""
    cv2 = _cv2()
    bgr = np.ascontiguousarray(np.asarray(rgb, dtype=np.float32)[:, :, ::-1])
    with atomic_path(path) as tmp:
        with quiet_output():
            try:
                ok = cv2.imwrite(str(tmp), bgr)
            except cv2.error:
                ok = False
        if not ok:
            raise EnvlightsError(f"{path}: could not write the image")
