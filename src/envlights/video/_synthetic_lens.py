"""What a synthetic source needs for calibrated lenses and 360 cameras: lens options, per-lens exposure.

:class:`~envlights.video.SyntheticSource` renders a frame by looking up every pixel's direction in the source map,
so any projection works as it is; this module turns the spec's lens options into projection parameters and makes
the per-pixel response that a real camera would add: a dual fish-eye's back lens ``gain`` EV brighter than the front
one (and ``gain_step`` EV more from frame ``step_frame`` on: an auto-exposure step), and each lens's vignetting
(the calibration's law, multiplied in so that the reader's correction divides it out).

Spec options (``synthetic:NAME?projection=dual-fisheye&...``): ``k=K1,K2,K3,K4`` (``lens=opencv``), ``xi``,
``alpha`` (``lens=double-sphere``), ``front_rotate`` / ``back_rotate = YAW,PITCH,ROLL`` (degrees: each lens's
rotation in the rig), ``gain``, ``gain_step``, ``step_frame``, ``feather``; for any fish-eye ``camera_rotate =
YAW,PITCH,ROLL`` (the camera turned in the world: its frames carry that rotation) and ``start`` (frame 0 shows
scene frame ``start``: a rig's camera that started late).
"""
from __future__ import annotations

import numpy as np

from ..errors import EnvlightsError
from ..maps import Lens, vignetting_factor
from ..sphere import rotation_matrix

#: Options this module takes out of a synthetic source's options.
LENS_OPTIONS = ("k", "xi", "alpha", "front_rotate", "back_rotate", "gain", "gain_step", "step_frame",
                "camera_rotate", "start")


def _floats(label, key, value, n=None) -> tuple:
    if isinstance(value, (int, float)):
        value = (value,)
    if isinstance(value, str):
        try:
            value = tuple(float(v) for v in value.split(","))
        except ValueError:
            raise EnvlightsError(f"{label}: {key} must be comma-separated numbers, got '{value}'") from None
    value = tuple(float(v) for v in value)
    if (n is not None and len(value) != n) or not np.all(np.isfinite(value)):
        raise EnvlightsError(f"{label}: {key} must be {n or 'some'} finite numbers, got {value}")
    return value


def take_lens_options(label: str, projection: str, options: dict) -> dict:
    """Remove :data:`LENS_OPTIONS` from ``options`` (in place): the lens coefficients go back in as
    ``coefficients``; returns the rest (rotations, gains) for :func:`dual_lenses` and :class:`LensResponse`."""
    taken = {k: options.pop(k) for k in LENS_OPTIONS if k in options and options[k] is not None}
    if "k" in taken:
        options["coefficients"] = _floats(label, "k", taken.pop("k"), 4)
    if "xi" in taken or "alpha" in taken:
        if not ("xi" in taken and "alpha" in taken):
            raise EnvlightsError(f"{label}: the double-sphere lens needs both xi and alpha")
        options["coefficients"] = (float(taken.pop("xi")), float(taken.pop("alpha")))
    if projection == "latlong" and "camera_rotate" in taken:
        raise EnvlightsError(f"{label}: camera_rotate applies to fish-eye projections (turn a lat-long with turn)")
    if projection != "dual-fisheye" and set(taken) & {"front_rotate", "back_rotate", "gain", "gain_step"}:
        raise EnvlightsError(f"{label}: {', '.join(sorted(taken))} apply to projection=dual-fisheye only")
    return taken


def camera_pose(label: str, taken: dict):
    """The camera's rotation in the world (``camera_rotate = YAW,PITCH,ROLL`` degrees: a rig's camera turned) and
    the scene frame its frame 0 shows (``start``, an integer >= 0: a camera that started late)."""
    angles = _floats(label, "camera_rotate", taken.get("camera_rotate", (0.0,)))
    if not 1 <= len(angles) <= 3:
        raise EnvlightsError(f"{label}: camera_rotate must be YAW[,PITCH[,ROLL]] in degrees")
    start = taken.get("start", 0)
    if int(start) != start or start < 0:
        raise EnvlightsError(f"{label}: start must be an integer >= 0, got {start}")
    return rotation_matrix(*(angles + (0.0,) * (3 - len(angles)))), int(start)


def dual_lenses(label: str, projection, taken: dict, height: int, width: int):
    """The dual fish-eye ``projection`` with the lens rotations of ``taken`` (front_rotate, back_rotate)."""
    from dataclasses import replace

    if projection.kind != "dual-fisheye" or not {"front_rotate", "back_rotate"} & set(taken):
        return projection
    lenses = []
    for lens, key in zip(projection.lenses(height, width), ("front_rotate", "back_rotate")):
        if key in taken:
            angles = _floats(label, key, taken[key])
            if not 1 <= len(angles) <= 3:
                raise EnvlightsError(f"{label}: {key} must be YAW[,PITCH[,ROLL]] in degrees")
            r = rotation_matrix(*(angles + (0.0,) * (3 - len(angles))))
            lens = replace(lens, rotation=tuple((r @ lens.matrix).ravel()))
        lenses.append(lens)
    return replace(projection, front=lenses[0], back=lenses[1])


class LensResponse:
    """Per-pixel factor a camera puts on the radiance: the back lens's gain and the lenses' vignetting."""

    def __init__(self, label: str, projection, height: int, width: int, length: int, taken: dict):
        self.gain = float(taken.get("gain", 0.0))
        self.step = float(taken.get("gain_step", 0.0))
        self.step_frame = int(taken.get("step_frame", length // 2))
        for key, value in (("gain", self.gain), ("gain_step", self.step)):
            if not np.isfinite(value) or abs(value) > 10:
                raise EnvlightsError(f"{label}: {key} must be a number of EV within +-10, got {value}")
        inv = vignetting_factor(projection, height, width)
        self._vignetting = None if inv is None else (1.0 / inv).astype(np.float32)
        self._back = None
        if projection.kind == "dual-fisheye" and (self.gain or self.step):
            self._back = (projection.lens_pixels(height, width) == 1)
        self._cache = {}

    def factor(self, t: int) -> np.ndarray | None:
        """``(H, W, 1)`` float32 factor of frame ``t``, or None where it is 1 everywhere."""
        ev = self.gain + (self.step if t >= self.step_frame else 0.0)
        if ev not in self._cache:
            f = None if self._vignetting is None else self._vignetting.copy()
            if self._back is not None and ev:
                f = np.ones(self._back.shape, np.float32) if f is None else f
                f[self._back] *= np.float32(2.0 ** ev)
            self._cache[ev] = None if f is None else f[..., None]
        return self._cache[ev]


__all__ = ["Lens", "LENS_OPTIONS", "take_lens_options", "dual_lenses", "camera_pose", "LensResponse"]


def seen_directions(projection, x, y, height: int, width: int, k: int):
    """Directions of the sub-pixel points ``x, y`` (``(H k, W k)``) and the mask of the points a pixel shows.

    A pixel shows its sub-points where it has a solid angle (:attr:`envlights.maps.EnvMap.solid_angles`: the
    part of its area inside the image circle); the map reads every such pixel's value as the radiance over that
    inside part. So a rim pixel whose centre lies just outside the circle, which still covers a sliver of the
    sky, shows the radiance of the circle's edge: the sub-points outside the circle look along the nearest
    direction of the edge (along their own radius). Taking a rim pixel whose centre is outside as black (as the
    frames did) lost a 180-degree fish-eye's last ring of the horizon: 4e-4 of a uniform sky's energy at
    960 x 960, 8e-4 of courtyard's (a bright horizon).
    """
    from ..maps import EnvMap

    d, inside = projection.to_direction(x, y, height, width)
    if projection.kind != "fisheye":
        return d, inside                     # a dual fish-eye's rim weighs nothing (the blend's ramp ends there)
    area = EnvMap(np.ones((height, width, 3), np.float32), projection).solid_angles
    seen = np.repeat(np.repeat(area > 0, k, axis=0), k, axis=1)
    out = np.flatnonzero((seen & ~inside).ravel())
    if len(out):
        cx, cy, radius = projection.geometry(height, width)
        dx, dy = x.ravel()[out] - cx, y.ravel()[out] - cy
        s = (radius * (1.0 - 1e-9)) / np.maximum(np.hypot(dx, dy), 1e-12)
        edge, ok = projection.to_direction(cx + dx * s, cy + dy * s, height, width)
        flat = d.reshape(-1, 3)
        flat[out[ok]] = edge[ok]
        d = flat.reshape(d.shape)
    return d, seen | inside
