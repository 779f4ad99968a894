"""Fish-eye lens models: the ideal ones of ../shared/CONVENTIONS.md and two calibrated ones, as one radial law.

Every model is radially symmetric about the lens's axis: a ray at angle ``theta`` from the axis lands at the
normalised image radius ``rho(theta)``, and the pixel offset from the circle's centre is ``(fx a, fy b)`` with
``(a, b)`` of length ``rho`` towards the ray's azimuth (``fx = fy = f`` unless a calibration says otherwise):

* ``equidistant`` -- ``rho = theta``;
* ``equisolid`` -- ``rho = 2 sin(theta / 2)``;
* ``opencv`` -- Kannala-Brandt, as ``cv2.fisheye``: ``rho = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 +
  k4 theta^8)``, coefficients ``(k1, k2, k3, k4)``;
* ``double-sphere`` -- Usenko et al.: ``rho = sin(theta) / (alpha d + (1 - alpha)(xi + cos(theta)))`` with
  ``d = sqrt(1 + 2 xi cos(theta) + xi^2)``, coefficients ``(xi, alpha)``.

Without a focal length the lens's circle of ``radius`` pixels covers exactly ``fov`` degrees,
``f = radius / rho(fov / 2)`` -- for the two ideal models the conventions' formulas. A pixel is inside the lens when
it lies in the circle and its ray is within ``fov / 2`` of the axis. The solid angle a unit of pixel area covers is
``sin(theta) / (rho rho'(theta) fx fy)``; ``theta(rho)`` is inverted from a fine table by Newton steps.

:class:`Lens` is one circle in a frame (centre, radius, fov, model, focal, the lens's rotation in its rig);
:class:`LensFisheye` is the single upward fish-eye of the conventions with any of these models.

References
----------
.. [1] J. Kannala, S. S. Brandt, "A generic camera model and calibration method for conventional, wide-angle, and
   fish-eye lenses", IEEE TPAMI 28(8), 2006 (OpenCV's ``cv2.fisheye`` model).
.. [2] V. Usenko, N. Demmel, D. Cremers, "The Double Sphere Camera Model", 3DV 2018.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..errors import EnvlightsError

#: Lens models and their coefficients.
LENS_MODELS = {"equidistant": (), "equisolid": (), "opencv": ("k1", "k2", "k3", "k4"),
               "double-sphere": ("xi", "alpha")}

#: Samples of the table that ``theta(rho)`` is inverted from.
_TABLE = 4097


def rho_of_theta(theta, model: str, coefficients=()):
    """Normalised image radius ``rho`` and its derivative ``d rho / d theta`` at angles ``theta`` from the axis."""
    t = np.asarray(theta, dtype=np.float64)
    if model == "equidistant":
        return t, np.ones_like(t)
    if model == "equisolid":
        return 2.0 * np.sin(t / 2.0), np.cos(t / 2.0)
    if model == "opencv":
        k1, k2, k3, k4 = coefficients
        t2 = t * t
        poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
        dpoly = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
        return t * poly, dpoly
    if model == "double-sphere":
        xi, alpha = coefficients
        s, c = np.sin(t), np.cos(t)
        d = np.sqrt(1.0 + 2.0 * xi * c + xi * xi)
        den = alpha * d + (1.0 - alpha) * (xi + c)
        dden = -alpha * xi * s / d - (1.0 - alpha) * s
        return s / den, (c * den - s * dden) / (den * den)
    raise EnvlightsError(f"unknown lens model '{model}' (expected one of {', '.join(LENS_MODELS)})")


def check_model(model: str, coefficients, fov: float, what: str = "lens") -> None:
    """Refuse an unknown model, a wrong number of coefficients or a law that does not increase up to ``fov / 2``."""
    if model not in LENS_MODELS:
        raise EnvlightsError(f"{what}: unknown lens model '{model}' (expected one of {', '.join(LENS_MODELS)})")
    names = LENS_MODELS[model]
    if len(coefficients) != len(names):
        raise EnvlightsError(f"{what}: the {model} model takes {len(names)} coefficients "
                             f"({', '.join(names) or 'none'}), got {len(coefficients)}")
    if not np.all(np.isfinite(coefficients)):
        raise EnvlightsError(f"{what}: lens coefficients must be finite, got {list(coefficients)}")
    if not 0 < fov <= 360:
        raise EnvlightsError(f"{what}: field of view must be in (0, 360] degrees, got {fov}")
    if model == "double-sphere" and not (0.0 <= coefficients[1] <= 1.0 and -1.0 <= coefficients[0] <= 1.0):
        raise EnvlightsError(f"{what}: double-sphere needs alpha in [0, 1] and xi in [-1, 1], got "
                             f"xi {coefficients[0]}, alpha {coefficients[1]}")
    t = np.linspace(0.0, np.radians(fov) / 2.0, 1025)
    with np.errstate(all="ignore"):
        rho, drho = rho_of_theta(t, model, coefficients)
    if not (np.all(np.isfinite(rho)) and np.all(drho > 0)):
        raise EnvlightsError(f"{what}: the {model} lens law with these coefficients does not increase over the "
                             f"{fov:g}-degree field of view (not a valid fish-eye calibration)")


@dataclass(frozen=True)
class Lens:
    """One fish-eye circle of a frame: where it is, how it maps angles to pixels, how it is turned in its rig.

    Parameters
    ----------
    cx, cy, radius : float
        The circle's centre and radius in pixels (pixel ``(i, j)`` covers ``[j, j + 1) x [i, i + 1)``).
    fov : float
        Field of view (degrees) of the circle; rays beyond ``fov / 2`` from the axis are not seen.
    model : str
        A key of :data:`LENS_MODELS`; ``coefficients`` its coefficients.
    focal : (fx, fy) or None
        Focal lengths in pixels; ``None``: ``radius / rho(fov / 2)`` (the circle covers exactly ``fov``).
    rotation : 9 floats
        Row-major 3 x 3 rotation of the lens relative to its nominal place in the rig (identity by default).
    vignetting : tuple of floats
        Relative response ``V(q) = 1 + v1 q^2 + v2 q^4 + ...`` at ``q = r / radius``: what the lens reads of a
        uniform field; frames are divided by it (:func:`envlights.maps.vignetting_gain`). Not geometry.
    """

    cx: float
    cy: float
    radius: float
    fov: float = 190.0
    model: str = "equidistant"
    coefficients: tuple = ()
    focal: tuple | None = None
    rotation: tuple = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    vignetting: tuple = ()

    def check(self, height: int, width: int, what: str) -> None:
        cx, cy, radius = self.cx, self.cy, self.radius
        if not np.isfinite([cx, cy, radius]).all():
            raise EnvlightsError(f"{what}: circle centre and radius must be finite numbers, got ({cx}, {cy}), {radius}")
        if not (0 <= cx <= width and 0 <= cy <= height):
            raise EnvlightsError(f"{what}: circle centre ({cx:g}, {cy:g}) lies outside the {width} x {height} image")
        if not radius > 0:
            raise EnvlightsError(f"{what}: circle radius must be positive, got {radius}")
        check_model(self.model, self.coefficients, self.fov, what)
        if self.focal is not None and not (len(self.focal) == 2 and np.all(np.isfinite(self.focal))
                                           and min(self.focal) > 0):
            raise EnvlightsError(f"{what}: focal length must be one or two positive numbers, got {self.focal}")
        r = self.matrix
        if not (np.all(np.isfinite(r)) and np.allclose(r @ r.T, np.eye(3), atol=1e-6)
                and np.linalg.det(r) > 0):
            raise EnvlightsError(f"{what}: the lens rotation is not a rotation matrix")

    # ------------------------------------------------------------------------------------------ the radial law
    @cached_property
    def half(self) -> float:
        return float(np.radians(self.fov) / 2.0)

    @cached_property
    def rho_max(self) -> float:
        return float(rho_of_theta(self.half, self.model, self.coefficients)[0])

    @cached_property
    def f(self) -> tuple:
        """``(fx, fy)`` in pixels."""
        if self.focal is None:
            f = self.radius / self.rho_max
            return float(f), float(f)
        return float(self.focal[0]), float(self.focal[1])

    @cached_property
    def matrix(self) -> np.ndarray:
        return np.asarray(self.rotation, dtype=np.float64).reshape(3, 3)

    @cached_property
    def _table(self):
        t = np.linspace(0.0, self.half, _TABLE)
        return rho_of_theta(t, self.model, self.coefficients)[0], t

    def theta_of_rho(self, rho) -> np.ndarray:
        """Angle from the axis of normalised radii ``rho`` (clamped to ``fov / 2``): table, then Newton steps."""
        rho = np.asarray(rho, dtype=np.float64)
        if self.model == "equidistant":                  # theta = rho: the table's own law, clamped
            return np.minimum(rho, self.half)
        table_rho, table_t = self._table
        t = np.interp(rho, table_rho, table_t)
        for _ in range(2):
            r, dr = rho_of_theta(t, self.model, self.coefficients)
            t = np.clip(t - (r - np.minimum(rho, self.rho_max)) / dr, 0.0, self.half)
        return t

    # ------------------------------------------------------------------------------------------ pixels <-> rays
    def polar(self, x, y):
        """Normalised offsets ``a, b``, radius ``rho``, angle ``theta`` from the axis and inside-ness of pixel
        coordinates (flat arrays)."""
        fx, fy = self.f
        a = (np.asarray(x, dtype=np.float64) - self.cx) / fx
        b = (np.asarray(y, dtype=np.float64) - self.cy) / fy
        rho = np.hypot(a, b)
        theta = self.theta_of_rho(rho)
        r2 = (a * fx) ** 2 + (b * fy) ** 2
        inside = (rho <= self.rho_max) & (r2 <= self.radius * self.radius)
        return a, b, rho, theta, inside

    @staticmethod
    def rays(a, b, rho, theta) -> np.ndarray:
        """Rays in the lens frame of :meth:`polar`'s values."""
        s = np.sin(theta) / np.where(rho > 0, rho, 1.0)
        return np.stack([s * a, s * b, np.cos(theta)], axis=-1)

    def jacobian_of(self, rho, theta, inside) -> np.ndarray:
        """:meth:`jacobian` from :meth:`polar`'s values."""
        fx, fy = self.f
        _, drho = rho_of_theta(theta, self.model, self.coefficients)
        _, d0 = rho_of_theta(0.0, self.model, self.coefficients)
        small = theta < 1e-6
        j = np.where(small, 1.0 / (d0 * d0), np.sin(theta) / (np.where(small, 1.0, rho) * drho))
        return np.where(inside, j / (fx * fy), 0.0)

    def to_camera(self, x, y):
        """Pixel coordinates to rays in the lens frame ``(x right, y down, z along the axis)`` and inside-ness."""
        a, b, rho, theta, inside = self.polar(x, y)
        return self.rays(a, b, rho, theta), inside

    def from_camera(self, c):
        """Rays in the lens frame ``(..., 3)`` to pixel coordinates ``x, y`` and whether the lens sees them."""
        c = np.asarray(c, dtype=np.float64)
        theta = np.arccos(np.clip(c[..., 2], -1.0, 1.0))
        rho = rho_of_theta(np.minimum(theta, self.half), self.model, self.coefficients)[0]
        s = np.hypot(c[..., 0], c[..., 1])
        k = rho / np.where(s > 0, s, 1.0)
        fx, fy = self.f
        x = self.cx + fx * k * c[..., 0]
        y = self.cy + fy * k * c[..., 1]
        valid = (theta <= self.half) & (np.hypot(x - self.cx, y - self.cy) <= self.radius * (1 + 1e-12))
        return x, y, valid

    def jacobian(self, x, y) -> np.ndarray:
        """Solid angle (sr) per unit pixel area, ``sin(theta) / (rho rho'(theta) fx fy)``; 0 outside the lens."""
        _, _, rho, theta, inside = self.polar(x, y)
        return self.jacobian_of(rho, theta, inside)

    def scaled(self, b: float) -> "Lens":
        """The same lens in a frame reduced by ``b`` (centre, radius and focal divided by ``b``)."""
        focal = None if self.focal is None else (self.focal[0] / b, self.focal[1] / b)
        return replace(self, cx=self.cx / b, cy=self.cy / b, radius=self.radius / b, focal=focal)

    def vignetting_at(self, x, y) -> np.ndarray:
        """The lens's relative response ``V(r / radius)`` at pixel coordinates (1 without a vignetting law)."""
        q2 = ((np.asarray(x, dtype=np.float64) - self.cx) ** 2 + (np.asarray(y, dtype=np.float64) - self.cy) ** 2) \
            / self.radius ** 2
        v = np.ones(np.shape(q2))
        for k, c in enumerate(self.vignetting):
            v = v + c * q2 ** (k + 1)
        return v


#: Lens frame -> world of the conventions' single fish-eye: ``(sin t dx / r, cos t, sin t dy / r)``.
_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class LensFisheye:
    """The conventions' upward fish-eye (image right +x, the image's top edge -z) with any lens model.

    The fields are those of :class:`~envlights.maps.Fisheye` plus ``coefficients`` and ``focal`` (see
    :class:`Lens`); ``None`` for the centre or radius is the image centre and half its shorter side.
    :func:`~envlights.maps.make_projection` gives this class for the ``opencv`` and ``double-sphere`` models.
    """

    cx: float | None = None
    cy: float | None = None
    radius: float | None = None
    fov: float = 180.0
    model: str = "equidistant"
    coefficients: tuple = ()
    focal: tuple | None = None
    vignetting: tuple = ()
    kind = "fisheye"

    def geometry(self, height, width):
        cx = width / 2.0 if self.cx is None else float(self.cx)
        cy = height / 2.0 if self.cy is None else float(self.cy)
        radius = min(height, width) / 2.0 if self.radius is None else float(self.radius)
        return cx, cy, radius

    def lens(self, height, width) -> Lens:
        cx, cy, radius = self.geometry(height, width)
        return Lens(cx, cy, radius, self.fov, self.model, tuple(self.coefficients), self.focal,
                    vignetting=tuple(self.vignetting))

    def check(self, height, width, name):
        self.lens(height, width).check(height, width, f"{name}: fisheye")

    def to_direction(self, x, y, height, width):
        c, inside = self.lens(height, width).to_camera(x, y)
        return c @ _UP.T, inside

    def to_pixel(self, d, height, width):
        return self.lens(height, width).from_camera(np.asarray(d, dtype=np.float64) @ _UP)

    def jacobian(self, x, y, height, width):
        return self.lens(height, width).jacobian(x, y)

    def scaled(self, b: float, height: int, width: int) -> "LensFisheye":
        """For a frame reduced by ``b x b`` blocks: centre, radius and focal divided by ``b``."""
        cx, cy, radius = self.geometry(height, width)
        focal = None if self.focal is None else (self.focal[0] / b, self.focal[1] / b)
        return replace(self, cx=cx / b, cy=cy / b, radius=radius / b, focal=focal)
