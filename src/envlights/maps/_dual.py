"""The dual fish-eye frame of a 360 camera: two back-to-back circles in one image, blended into one sphere.

Layout (../shared/CONVENTIONS.md): both circles upright; the **front** lens, the left circle, looks along +z, the
**back** lens, the right circle, along -z. A pixel at offset ``(dx, dy)`` from its circle's centre looks along
front ``(-sin t dx / r, -sin t dy / r, cos t)``, back ``(sin t dx / r, -sin t dy / r, -cos t)``, ``t`` the angle
from the lens's axis by the lens's own model (:mod:`envlights.maps._lenses`), then turned by the lens's calibrated
rotation relative to this nominal rig. A pixel belongs to the circle whose centre is nearer.

Blending. Both lenses see the ring about the horizon of their axes where their fields of view (each a little over
180 degrees) overlap. Every direction ``w`` gets weights ``w_front(w) + w_back(w) = 1`` (where a lens sees it):
``s_L = smoothstep((fov_L / 2 - t_L(w)) / feather)``, 0 at the lens's circle edge and 1 ``feather`` degrees
inside it (default: the width of the overlap, ``fov_front / 2 + fov_back / 2 - 180``), and ``w_L = s_L / (s_front +
s_back)``. A pixel's solid angle is its own lens's Jacobian times its weight, so the map's integral
``sum_p L_p dw_p`` counts every direction once: a uniform sky of radiance L integrates to ``4 pi L`` (to the
sub-pixel quadrature), the two lenses' readings of the overlap are averaged with weights that fall to zero at
each circle's edge (no seam), and everything the core does with a map's pixels and solid angles -- the exact
resampling to the equal-area sampling domain, the ground truth, the lights -- reads a dual fish-eye as it reads
any other projection.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import EnvlightsError
from ._lenses import Lens

#: Lens frame (x right, y down, z along the axis) to the rig frame, per lens (proper rotations, det +1).
NOMINAL = (np.diag([-1.0, -1.0, 1.0]), np.diag([1.0, -1.0, -1.0]))

#: Names of the two lenses, in order.
LENS_NAMES = ("front", "back")


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@dataclass(frozen=True)
class DualFisheye:
    """Two back-to-back fish-eye circles side by side in one frame (module doc).

    Parameters
    ----------
    front, back : Lens, optional
        Each circle's calibration (centre, radius, fov, model, coefficients, focal, rotation in the rig, vignetting).
        ``None``: the circle centred in its half of the frame, radius the smaller of a quarter of the width and
        half the height, with ``fov``, ``model`` and ``coefficients`` below.
    fov, model, coefficients
        The default lenses' field of view (degrees, default 190), model and coefficients.
    feather : float, optional
        Width (degrees) of the blend ramp inside each circle's edge; default the overlap's width.

    Examples
    --------
    A uniform sky seen by two 190-degree circles integrates to ``4 pi``: the overlap ring is counted once.

    >>> import numpy as np
    >>> from envlights import EnvMap
    >>> dual = EnvMap(np.ones((200, 400, 3), np.float32), DualFisheye())
    >>> round(float(dual.total_rgb[0] / (4 * np.pi)), 3)
    1.0
    >>> dual.directions[100, 100].round(2).tolist(), dual.directions[100, 300].round(2).tolist()
    ([-0.01, -0.01, 1.0], [0.01, -0.01, -1.0])
    """

    front: Lens | None = None
    back: Lens | None = None
    fov: float = 190.0
    model: str = "equidistant"
    coefficients: tuple = ()
    feather: float | None = None
    kind = "dual-fisheye"

    # ------------------------------------------------------------------------------------------ geometry
    def lenses(self, height: int, width: int) -> tuple[Lens, Lens]:
        """The front and back :class:`Lens` of an ``height x width`` frame."""
        radius = min(width / 4.0, height / 2.0)
        default = dict(radius=radius, fov=self.fov, model=self.model, coefficients=tuple(self.coefficients))
        front = self.front or Lens(width / 4.0, height / 2.0, **default)
        back = self.back or Lens(3.0 * width / 4.0, height / 2.0, **default)
        return front, back

    def frames(self, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
        """Lens frame to rig frame of each lens: ``R_lens @ NOMINAL`` (3 x 3)."""
        return tuple(lens.matrix @ nom for lens, nom in zip(self.lenses(height, width), NOMINAL))

    def feather_radians(self, height: int, width: int) -> float:
        front, back = self.lenses(height, width)
        if self.feather is not None:
            return float(np.radians(self.feather))
        return max(0.0, front.half + back.half - np.pi)

    def check(self, height, width, name):
        lenses = self.lenses(height, width)
        for lens, what in zip(lenses, LENS_NAMES):
            lens.check(height, width, f"{name}: {what} lens")
        if np.hypot(lenses[0].cx - lenses[1].cx, lenses[0].cy - lenses[1].cy) < 1.0:
            raise EnvlightsError(f"{name}: the two circles of a dual fish-eye frame must have different centres")
        if self.feather is not None and not 0 <= self.feather <= 90:
            raise EnvlightsError(f"{name}: the dual fish-eye feather must be in [0, 90] degrees, got {self.feather}")

    def scaled(self, b: float, height: int, width: int) -> "DualFisheye":
        """The same frame reduced by ``b x b`` blocks (every lens's centre, radius and focal divided by ``b``)."""
        front, back = self.lenses(height, width)
        return replace(self, front=front.scaled(b), back=back.scaled(b))

    def assignment(self, x, y, height, width) -> np.ndarray:
        """0 where a pixel coordinate belongs to the front circle (its centre is nearer), 1 for the back."""
        front, back = self.lenses(height, width)
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        nearer = (x - front.cx) ** 2 + (y - front.cy) ** 2 <= (x - back.cx) ** 2 + (y - back.cy) ** 2
        return np.where(nearer, 0, 1)

    # ------------------------------------------------------------------------------------------ weights
    def weights(self, d, height: int, width: int) -> np.ndarray:
        """Blend weights ``(..., 2)`` (front, back) of rig directions ``d``: they sum to 1 where a lens sees ``d``."""
        d = np.asarray(d, dtype=np.float64)
        lenses = self.lenses(height, width)
        ramp = self.feather_radians(height, width)
        s = []
        for lens, frame in zip(lenses, self.frames(height, width)):
            edge = lens.half - np.arccos(np.clip(d @ frame[:, 2], -1.0, 1.0))
            s.append(_smoothstep(edge / ramp) if ramp > 0 else (edge >= 0).astype(np.float64))
        s = np.stack(s, axis=-1)
        total = s.sum(axis=-1, keepdims=True)
        return np.divide(s, total, out=np.zeros_like(s), where=total > 0)

    # ------------------------------------------------------------------------------------------ the projection
    def _per_lens(self, x, y, height, width):
        """Flat pixel coordinates, their shape and, per lens, the flat indices of the pixels that belong to it."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        shape = x.shape
        x, y = x.ravel(), y.ravel()
        which = self.assignment(x, y, height, width)
        return x, y, shape, (np.flatnonzero(which == 0), np.flatnonzero(which == 1))

    def to_direction(self, x, y, height, width):
        x, y, shape, parts = self._per_lens(x, y, height, width)
        d = np.zeros((len(x), 3))
        inside = np.zeros(len(x), bool)
        for idx, lens, frame in zip(parts, self.lenses(height, width), self.frames(height, width)):
            c, ok = lens.to_camera(x[idx], y[idx])
            d[idx] = c @ frame.T
            inside[idx] = ok
        return d.reshape(shape + (3,)), inside.reshape(shape)

    def jacobian(self, x, y, height, width):
        """Solid angle per unit pixel area: the pixel's own lens's Jacobian times its blend weight."""
        x, y, shape, parts = self._per_lens(x, y, height, width)
        out = np.zeros(len(x))
        lenses, frames = self.lenses(height, width), self.frames(height, width)
        ramp = self.feather_radians(height, width)
        tilt = np.arccos(np.clip(-frames[0][:, 2] @ frames[1][:, 2], -1.0, 1.0))    # axes off back-to-back
        for k, (idx, lens, frame) in enumerate(zip(parts, lenses, frames)):
            a, b, rho, theta, inside = lens.polar(x[idx], y[idx])
            lit = np.flatnonzero(inside)
            j = lens.jacobian_of(rho[lit], theta[lit], True)
            # the weight is 1 unless the ray is within the ramp of this lens's edge or the other lens sees it
            start = min(lens.half - ramp, np.pi - lenses[1 - k].half - tilt) - 1e-9
            near = theta[lit] > start
            e = lit[near]
            c = lens.rays(a[e], b[e], rho[e], theta[e]) @ frame.T
            j[near] *= self.weights(c, height, width)[:, k]
            out[idx[lit]] = j
        return out.reshape(shape)

    def to_pixel(self, d, height, width):
        """Pixel coordinates of rig directions in the lens that weighs more there (the front one on a tie)."""
        d = np.asarray(d, dtype=np.float64)
        wts = self.weights(d, height, width)
        use_back = wts[..., 1] > wts[..., 0]
        x = np.zeros(d.shape[:-1])
        y = np.zeros(d.shape[:-1])
        valid = np.zeros(d.shape[:-1], bool)
        for k, (lens, frame) in enumerate(zip(self.lenses(height, width), self.frames(height, width))):
            sel = use_back == bool(k)
            xs, ys, ok = lens.from_camera(d[sel] @ frame)
            x[sel], y[sel], valid[sel] = xs, ys, ok & (wts[sel][:, k] > 0)
        return x, y, valid

    def lens_pixels(self, height: int, width: int) -> np.ndarray:
        """Per pixel ``(H, W)`` int8: 0 front, 1 back, -1 outside both circles (by the pixel's centre)."""
        y, x = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
        which = self.assignment(x, y, height, width).astype(np.int8)
        out = np.full((height, width), -1, np.int8)
        for k, lens in enumerate(self.lenses(height, width)):
            sel = which == k
            out[sel & (np.hypot(x - lens.cx, y - lens.cy) <= lens.radius)] = k
        return out


def lens_pixel(projection, d, k: int, height: int, width: int):
    """Pixel coordinates ``x, y`` and visibility of rig directions ``d`` in lens ``k`` (0 front, 1 back)."""
    lens = projection.lenses(height, width)[k]
    return lens.from_camera(np.asarray(d, dtype=np.float64) @ projection.frames(height, width)[k])


def bilinear(image, x, y) -> np.ndarray:
    """Bilinear samples of ``image`` ``(H, W[, C])`` at pixel coordinates ``x, y`` (pixel centres at ``j + 0.5``)."""
    h, w = image.shape[:2]
    fx = np.clip(np.asarray(x, dtype=np.float64) - 0.5, 0.0, w - 1.0)
    fy = np.clip(np.asarray(y, dtype=np.float64) - 0.5, 0.0, h - 1.0)
    j0 = np.minimum(fx.astype(np.int64), w - 2 if w > 1 else 0)
    i0 = np.minimum(fy.astype(np.int64), h - 2 if h > 1 else 0)
    ax, ay = fx - j0, fy - i0
    j1, i1 = np.minimum(j0 + 1, w - 1), np.minimum(i0 + 1, h - 1)
    if image.ndim == 3:
        ax, ay = ax[:, None], ay[:, None]
    top = image[i0, j0] * (1 - ax) + image[i0, j1] * ax
    bottom = image[i1, j0] * (1 - ax) + image[i1, j1] * ax
    return top * (1 - ay) + bottom * ay


class LatLongMerge:
    """The normalised resampling of a map's frames onto a lat-long grid: ``L_cell = (A L) / (A 1)``.

    ``A`` is :func:`~envlights.maps.splat_matrix` (the solid angle every pixel, with its blend weight, gives every
    cell), so each cell's radiance is the weighted mean of the pixels that see it: a uniform sky gives exactly
    uniform radiance (to float rounding) across the overlap ring and the seam, whatever the sub-sample
    discretisation. Cells no sub-sample reaches take the radiance of the nearest pixel in their direction. The
    matrix is built once for the geometry; :meth:`__call__` is one sparse product a frame.
    """

    def __init__(self, envmap, width: int, k: int = 4):
        from ._resample import latlong_cell, splat_matrix
        from ..sphere import latlong_to_direction

        self.height, self.width = width // 2, width
        self.matrix = splat_matrix(envmap, lambda d: latlong_cell(d, self.height, width), self.height * width, k)
        self.weight = np.asarray(self.matrix.sum(axis=1)).ravel()
        self.empty = np.flatnonzero(self.weight <= 0)
        y, x = np.divmod(self.empty, width)
        self._empty_dirs = latlong_to_direction((x + 0.5) / width, (y + 0.5) / self.height)

    def __call__(self, envmap):
        from ._envmap import EnvMap
        from ._projections import LatLong

        energy = self.matrix @ envmap.rgb.reshape(-1, 3).astype(np.float64)
        rgb = energy / np.where(self.weight > 0, self.weight, 1.0)[:, None]
        if len(self.empty):
            rgb[self.empty] = envmap.lookup(self._empty_dirs)
        return EnvMap(rgb.reshape(self.height, self.width, 3), LatLong(), None, name=envmap.name)
