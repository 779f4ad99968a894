"""What the frame sources share: one geometry for every frame, per-frame error handling, natural name order."""
from __future__ import annotations

import re
import warnings

import numpy as np

from ..errors import EnvlightsError, EnvlightsWarning
from ..maps import EnvMap, balance_for, make_projection
from ..sphere import rotation_matrix

#: What a source does with a frame it cannot read: warn and go on, or stop the run.
ON_ERROR = ("skip", "stop")


def natural_key(text: str):
    """Sort key that orders embedded numbers by value: ``frame2`` before ``frame10``."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", str(text))]


def check_on_error(on_error: str) -> str:
    if on_error not in ON_ERROR:
        raise EnvlightsError(f"on_error must be one of {', '.join(ON_ERROR)}, got '{on_error}'")
    return on_error


def bad_frame(name: str, reason: str, on_error: str) -> None:
    """Report a frame that cannot be used: ``<name>: skipped: <reason>`` (a warning), or stop with that error."""
    reason = str(reason).splitlines()[0] if str(reason) else "unreadable"
    if on_error == "stop":
        raise EnvlightsError(f"{name}: {reason}")
    warnings.warn(f"{name}: skipped: {reason}", EnvlightsWarning, stacklevel=3)


def reason_of(exc: Exception, name) -> str:
    """An error's message without a leading ``<name>: `` (the file name is said once)."""
    text = str(exc)
    for prefix in (f"{name}: ", f"{getattr(name, 'name', name)}: "):
        if text.startswith(prefix):
            return text[len(prefix):]
    return text


class FrameSizeError(EnvlightsError):
    """A frame of another size than the first frame of its source (always stops the run)."""


class FrameMaker:
    """Makes the :class:`~envlights.maps.EnvMap` of every frame of one source with one geometry.

    The first frame builds the map (projection, rotation, its solid-angle and direction caches); later frames
    reuse it through :meth:`EnvMap.with_rgb`, so ``Sampler.update`` and every geometry cache hold. A frame of
    another size is refused by name.

    Parameters
    ----------
    label : str
        The map's name (the source's), used in light-set files.
    projection : str
        'latlong', 'fisheye' or 'angular', with ``projection_options`` as :func:`~envlights.maps.make_projection`.
    rotate : (yaw, pitch, roll) degrees, optional
    scale : float, optional
        Factor on every pixel (an absolute calibration).
    """

    def __init__(self, label: str, projection: str = "latlong", rotate=None, scale: float | None = None,
                 **projection_options):
        self.label = label
        self.projection = make_projection(projection, **projection_options)
        self.rotation = None if rotate is None else rotation_matrix(*rotate)
        if scale is not None and not (np.isfinite(scale) and scale > 0):
            raise EnvlightsError(f"{label}: scale must be a positive number, got {scale}")
        self.scale = None if scale is None or scale == 1 else np.float32(scale)
        self.first: EnvMap | None = None
        self.balance = None                   # the lenses' corrections (made with the first frame; False: none)

    def make(self, rgb: np.ndarray, name: str) -> EnvMap:
        """The map of a frame's linear pixels ``rgb`` ``(H, W, 3)``; ``name`` is the frame's (for messages)."""
        rgb = np.asarray(rgb, dtype=np.float32)
        if self.scale is not None:
            rgb = rgb * self.scale
        if self.balance is None and rgb.ndim == 3:       # the lenses' vignetting, a dual fish-eye's exposures
            self.projection.check(*rgb.shape[:2], self.label)
            self.balance = balance_for(self.projection, *rgb.shape[:2]) or False
        if self.balance and rgb.shape[:2] == self.balance.shape:
            rgb = self.balance(rgb)
        if self.first is None:
            self.first = EnvMap(rgb, self.projection, self.rotation, name=self.label)
            return self.first
        if rgb.shape != self.first.rgb.shape:
            h, w = self.first.shape
            raise FrameSizeError(f"{name}: frame size {rgb.shape[1]} x {rgb.shape[0]} differs from the first "
                                 f"frame's {w} x {h} (frames of one source must share one size)")
        return self.first.with_rgb(rgb)
