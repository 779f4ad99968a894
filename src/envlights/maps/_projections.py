"""Image projections of an environment map: lat-long, fisheye hemisphere, angular light probe.

Each projection maps continuous pixel coordinates ``(x, y)`` -- x to the right, y downwards, pixel ``(i, j)``
covering ``[j, j + 1) x [i, i + 1)`` with its centre at ``(j + 0.5, i + 0.5)`` -- to directions of the world frame
(+y up) and back, exactly as ../shared/CONVENTIONS.md defines them, and knows the solid angle that a unit of pixel
area covers there (its Jacobian), from which :func:`subsamples` makes equal-weight sub-pixel samples whose weights
sum to each pixel's solid angle. Resampling, ground truth and Lloyd refinement all read a map through these
sub-samples or pixel centres, so every projection is handled by the same code.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import EnvlightsError
from ..sphere import (direction_to_latlong, fisheye_radius, fisheye_theta, latlong_pixel_solid_angle,
                      latlong_to_direction)

PROJECTIONS = ("latlong", "fisheye", "angular", "dual-fisheye")


@dataclass(frozen=True)
class LatLong:
    """Equirectangular map: ``phi = 2 pi u``, ``theta = pi v``, row 0 at the zenith."""

    kind = "latlong"

    def check(self, height: int, width: int, name: str) -> None:
        if width != 2 * height:
            raise EnvlightsError(f"{name}: a lat-long map must be 2:1 (width = 2 x height), got {width} x {height}")

    def to_direction(self, x, y, height, width):
        return latlong_to_direction(np.asarray(x) / width, np.asarray(y) / height), np.ones(np.shape(x), bool)

    def to_pixel(self, d, height, width):
        u, v = direction_to_latlong(d)
        return u * width, v * height, np.ones(u.shape, bool)

    def subsample_offsets(self, i, k, height):
        """Row offsets in [0, 1) spaced uniformly in cos(theta), so that equal weights are exact."""
        a = np.cos(np.pi * i / height)
        b = np.cos(np.pi * (i + 1) / height)
        t = (np.arange(k) + 0.5) / k
        c = a[:, None] + (b - a)[:, None] * t[None, :]
        return np.arccos(np.clip(c, -1, 1)) / np.pi * height - i[:, None]

    def pixel_solid_angles(self, height, width):
        return np.repeat(latlong_pixel_solid_angle(height, width)[:, None], width, axis=1)


def _check_circle(geometry, height, width, name, what):
    """The image circle of a fisheye or angular map: finite, its centre inside the image, a positive radius."""
    cx, cy, radius = geometry
    if not np.isfinite([cx, cy, radius]).all():
        raise EnvlightsError(f"{name}: {what} centre and radius must be finite numbers, got ({cx}, {cy}), {radius}")
    if not (0 <= cx <= width and 0 <= cy <= height):
        raise EnvlightsError(f"{name}: {what} centre ({cx:g}, {cy:g}) lies outside the {width} x {height} image")
    if radius <= 0:
        raise EnvlightsError(f"{name}: {what} radius must be positive, got {radius}")


def _polar(geometry, x, y):
    """Offsets ``dx, dy`` of pixel coordinates from a circle's centre, their radius ``r``, whether they lie inside
    the circle, and ``q = min(r / radius, 1)`` (``geometry`` = centre x, centre y, radius, in pixels)."""
    cx, cy, radius = geometry
    dx = np.asarray(x, dtype=np.float64) - cx
    dy = np.asarray(y, dtype=np.float64) - cy
    r = np.hypot(dx, dy)
    return dx, dy, r, r <= radius, np.minimum(r / radius, 1.0)


@dataclass(frozen=True)
class Fisheye:
    """Fisheye image of the upper hemisphere from a camera looking straight up (+y).

    Circle centre ``(cx, cy)`` and radius ``radius`` in pixels cover ``fov`` degrees; ``model`` is 'equidistant'
    (``r = R theta / (fov / 2)``) or 'equisolid' (``r = R sin(theta / 2) / sin(fov / 4)``). Direction:
    ``(sin(theta) dx / r, cos(theta), sin(theta) dy / r)`` -- image right is +x, the image's top edge is -z.
    ``None`` for a centre or radius means the image centre and half its shorter side.

    Examples
    --------
    A 180-degree fisheye of a constant sky covers the upper hemisphere (``2 pi`` sr); the middle of the image's
    right edge looks along +x at the horizon, the middle of its top edge along -z.

    >>> import numpy as np
    >>> from envlights import EnvMap
    >>> fish = EnvMap(np.ones((100, 100, 3), np.float32), Fisheye())
    >>> (fish.total_rgb / (2 * np.pi)).round(3).tolist()
    [1.0, 1.0, 1.0]
    >>> fish.directions[50, 99].round(2).tolist(), fish.directions[0, 50].round(2).tolist()
    ([1.0, 0.02, 0.01], [0.01, 0.02, -1.0])
    """

    cx: float | None = None
    cy: float | None = None
    radius: float | None = None
    fov: float = 180.0
    model: str = "equidistant"
    kind = "fisheye"

    def geometry(self, height, width):
        cx = width / 2.0 if self.cx is None else float(self.cx)
        cy = height / 2.0 if self.cy is None else float(self.cy)
        radius = min(height, width) / 2.0 if self.radius is None else float(self.radius)
        return cx, cy, radius

    def check(self, height, width, name):
        if self.model not in ("equidistant", "equisolid"):
            raise EnvlightsError(f"{name}: unknown fisheye model '{self.model}' (expected equidistant or equisolid)")
        if not 0 < self.fov <= 360:            # also refuses NaN
            raise EnvlightsError(f"{name}: fisheye field of view must be in (0, 360] degrees, got {self.fov}")
        if self.model == "equisolid" and self.fov > 360:
            raise EnvlightsError(f"{name}: equisolid fisheye field of view must be at most 360 degrees")
        _check_circle(self.geometry(height, width), height, width, name, "fisheye")

    def to_direction(self, x, y, height, width):
        dx, dy, r, inside, q = _polar(self.geometry(height, width), x, y)
        theta = fisheye_theta(q, self.fov, self.model)
        st = np.sin(theta)
        safe = np.where(r > 0, r, 1.0)
        d = np.stack([st * dx / safe, np.cos(theta), st * dy / safe], axis=-1)
        return d, inside

    def to_pixel(self, d, height, width):
        cx, cy, radius = self.geometry(height, width)
        d = np.asarray(d, dtype=np.float64)
        theta = np.arccos(np.clip(d[..., 1], -1, 1))
        valid = theta <= np.radians(self.fov) / 2.0
        r = fisheye_radius(theta, self.fov, self.model) * radius
        s = np.hypot(d[..., 0], d[..., 2])
        safe = np.where(s > 0, s, 1.0)
        return cx + r * d[..., 0] / safe, cy + r * d[..., 2] / safe, valid

    def jacobian(self, x, y, height, width):
        """Solid angle per unit pixel area, ``sin(theta) / r * dtheta/dr``; 0 outside the circle."""
        cx, cy, radius = self.geometry(height, width)
        r = np.hypot(np.asarray(x) - cx, np.asarray(y) - cy)
        q = r / radius
        half = np.radians(self.fov) / 2.0
        if self.model == "equidistant":
            theta = q * half
            dtheta_dr = half / radius
            j = np.where(r > 0, np.sin(theta) / np.where(r > 0, r, 1.0), dtheta_dr) * dtheta_dr
        else:
            s = np.sin(half / 2.0)
            j = np.full(np.shape(r), 4.0 * s * s / radius ** 2)
        return np.where(q <= 1.0, j, 0.0)


@dataclass(frozen=True)
class Angular:
    """Debevec's angular light probe: -z at the centre, ``r / R = theta / pi`` with theta the angle from -z;
    image right is +x, image up is +y. ``None`` centre/radius: the image centre and half its shorter side."""

    cx: float | None = None
    cy: float | None = None
    radius: float | None = None
    kind = "angular"

    geometry = Fisheye.geometry

    def check(self, height, width, name):
        _check_circle(self.geometry(height, width), height, width, name, "angular map")

    def to_direction(self, x, y, height, width):
        dx, dy, r, inside, q = _polar(self.geometry(height, width), x, y)
        theta = np.pi * q
        st = np.sin(theta)
        safe = np.where(r > 0, r, 1.0)
        return np.stack([st * dx / safe, -st * dy / safe, -np.cos(theta)], axis=-1), inside

    def to_pixel(self, d, height, width):
        cx, cy, radius = self.geometry(height, width)
        d = np.asarray(d, dtype=np.float64)
        theta = np.arccos(np.clip(-d[..., 2], -1, 1))
        r = theta / np.pi * radius
        s = np.hypot(d[..., 0], d[..., 1])
        safe = np.where(s > 0, s, 1.0)
        return cx + r * d[..., 0] / safe, cy - r * d[..., 1] / safe, np.ones(theta.shape, bool)

    def jacobian(self, x, y, height, width):
        cx, cy, radius = self.geometry(height, width)
        r = np.hypot(np.asarray(x) - cx, np.asarray(y) - cy)
        q = r / radius
        dtheta_dr = np.pi / radius
        j = np.where(r > 0, np.sin(np.pi * np.minimum(q, 1.0)) / np.where(r > 0, r, 1.0), dtheta_dr) * dtheta_dr
        return np.where(q <= 1.0, j, 0.0)


def make_projection(kind: str = "latlong", **params):
    """The projection named ``kind`` ('latlong', 'fisheye', 'angular', 'dual-fisheye') with its parameters
    (None = default); a fish-eye with a calibrated lens model is a :class:`~envlights.maps.LensFisheye`."""
    params = {k: v for k, v in params.items() if v is not None}
    if kind == "latlong":
        if params:
            raise EnvlightsError(f"the lat-long projection takes no parameters (got {', '.join(params)})")
        return LatLong()
    if kind == "fisheye":
        if params.get("model", "equidistant") in ("equidistant", "equisolid") and not (
                {"coefficients", "focal", "vignetting"} & set(params)):
            return Fisheye(**params)
        from ._lenses import LensFisheye       # calibrated lens models (opencv, double-sphere)

        return LensFisheye(**params)
    if kind == "dual-fisheye":
        from ._dual import DualFisheye

        extra = set(params) - {"front", "back", "fov", "model", "coefficients", "feather"}
        if extra:
            raise EnvlightsError(f"the dual-fisheye projection takes each circle's calibration from a calibration "
                                 f"file, not {', '.join(sorted(extra))}")
        return DualFisheye(**params)
    if kind == "angular":
        allowed = {"cx", "cy", "radius"}
        extra = set(params) - allowed
        if extra:
            raise EnvlightsError(f"the angular projection takes only cx, cy, radius (got {', '.join(sorted(extra))})")
        return Angular(**params)
    raise EnvlightsError(f"unknown projection '{kind}' (expected one of {', '.join(PROJECTIONS)})")


def subsamples(projection, height: int, width: int, k: int, rows=None):
    """Sub-pixel samples of every pixel (or of the rows ``rows = (i0, i1)``): ``k x k`` a pixel.

    Returns
    -------
    directions : ndarray (M, 3)
        Unrotated world directions of the sub-samples.
    weights : ndarray (M,)
        Solid angle each stands for (sr); for a pixel they sum to its solid angle.
    pixel : ndarray (M,) int64
        Flat index ``i * W + j`` of each sub-sample's pixel (in the whole image, also for a band of rows).
    """
    i0, i1 = (0, height) if rows is None else (int(rows[0]), int(rows[1]))
    t = (np.arange(k) + 0.5) / k
    if projection.kind == "latlong":
        # separable: theta depends on the row sub-sample, phi on the column sub-sample; order (i, j, a, b)
        rows = np.arange(i0, i1)
        theta = np.pi * (rows[:, None] + projection.subsample_offsets(rows, k, height)) / height     # (r, k)
        phi = 2.0 * np.pi * (np.arange(width)[:, None] + t[None, :]) / width                      # (W, k)
        st = np.sin(theta)[:, None, :, None]
        ct = np.cos(theta)[:, None, :, None]
        sp = np.sin(phi)[None, :, None, :]
        cp = np.cos(phi)[None, :, None, :]
        shape = (i1 - i0, width, k, k)
        d = np.empty(shape + (3,))
        d[..., 0] = st * sp
        d[..., 1] = ct
        d[..., 2] = -st * cp
        w = np.broadcast_to((latlong_pixel_solid_angle(height, width)[i0:i1] / (k * k))[:, None, None, None], shape)
        pixel = np.broadcast_to(np.arange(i0 * width, i1 * width).reshape(i1 - i0, width, 1, 1), shape)
        return d.reshape(-1, 3), w.ravel(), pixel.ravel()
    i, j = np.meshgrid(np.arange(i0, i1), np.arange(width), indexing="ij")
    i = i.ravel()
    j = j.ravel()
    y = (i[:, None, None] + t[None, :, None] * np.ones((1, 1, k))).ravel()
    x = (j[:, None, None] + t[None, None, :] * np.ones((1, k, 1))).ravel()
    d, inside = projection.to_direction(x, y, height, width)
    w = np.where(inside, projection.jacobian(x, y, height, width) / (k * k), 0.0)
    pixel = np.repeat(i * width + j, k * k)
    keep = w > 0
    return d[keep], w[keep], pixel[keep]


def pixel_solid_angles(projection, height: int, width: int, rows=None, k: int = 4) -> np.ndarray:
    """Solid angle of every pixel of the rows ``rows = (i0, i1)`` (default all), ``(i1 - i0, W)`` float64 (sr).

    Lat-long: the exact closed form of ../shared/CONVENTIONS.md. Fish-eye and probe: the ``k x k`` sub-sample rule
    of :func:`subsamples` (the Jacobian at the sub-sample centres, 0 outside the circle), evaluated a band of rows
    at a time without building the sub-samples' directions, so that a large image costs little extra memory.
    """
    i0, i1 = (0, height) if rows is None else (int(rows[0]), int(rows[1]))
    if projection.kind == "latlong":
        return np.repeat(latlong_pixel_solid_angle(height, width)[i0:i1, None], width, axis=1)
    t = (np.arange(k) + 0.5) / k
    x = (np.arange(width)[:, None] + t[None, :]).reshape(1, 1, width, k)       # (1, 1, W, k)
    out = np.empty((i1 - i0, width))
    step = max(1, (1 << 20) // (width * k * k))
    for a in range(i0, i1, step):
        b = min(i1, a + step)
        y = (np.arange(a, b)[:, None] + t[None, :]).reshape(-1, 1, 1, 1)        # (r k, 1, 1, 1)
        jac = projection.jacobian(x, y, height, width)                        # (r k, 1, W, k)
        out[a - i0:b - i0] = jac.reshape(b - a, k, width, k).sum(axis=(1, 3)) / (k * k)
    return out
