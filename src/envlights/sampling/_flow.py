"""A smooth warp for video: sequence points carried by a transport flow (Dacorogna-Moser) from the uniform density
to the map's, on a sampling domain locked to the map's own luminance-moment frame.

The inverse-CDF warp (:class:`~envlights.sampling.Warp2D`) is continuous but steep: as a bright source crosses the
domain's rows a point's conditional blends from one row to the next and the same quantile lies far apart in the
two, so lights jump tens of degrees while a map turns half a degree (issue 8). This warp moves each point of the
unit square along the flow of Dacorogna and Moser [1]_ [2]_ instead:

* the target density ``f`` (mean 1) is the map's luminance on an equal-area square (the octahedral sphere or the
  hemigon, :class:`~envlights.sampling.SamplingDomain`), floored at ``floor`` so that no part is empty;
* ``f_t = (1 - t) + t f`` interpolates from the uniform density; the velocity ``v_t = grad(psi) / f_t`` with
  ``laplacian(psi) = 1 - f`` carries ``f_0 = 1`` into ``f_1 = f`` (continuity: ``d f_t / dt + div(f_t v_t) = 0``);
* the Poisson equation is solved by FFT on the square with its edges glued as the domain glues them: the
  octahedral square's folded edges (``(1, v) ~ (1, 1 - v)``, pbrt's equal-area sphere) make it periodic after
  point reflections about the edge midpoints (the ``2N x 2N`` array ``[[f, F], [F, f]]``, ``F`` the square turned
  by 180 degrees, is periodic and invariant under those reflections, so the solution is too); the hemigon's border
  is the horizon, where no mass may cross: the even reflection (a Neumann condition);
* each point is integrated from ``t = 0`` to ``1`` by classical Runge-Kutta in ``s = -ln(1 - t)`` (where the
  velocity stays bounded even in dark parts), with bilinear interpolation of ``grad(psi)`` and ``f``. Every point
  moves on its own, so every point carries the same mass (equal power) and the first k points of a sequence stay
  the k-point set (the prefix property);
* the domain is *locked to the map's own luminance-moment frame* (:class:`~envlights.sampling.MomentLock`): the
  first frame puts the first moment ``sum Y w dw`` at the square's centre (the sphere; for the hemisphere a yaw
  puts its horizontal part on +x), and each later frame turns the domain by the rotation that best carries the
  previous frame's moment tensors onto this frame's, where it explains most of their change. A map that turns
  turns its lights with it;
* the map's pixels (merged into blocks no wider than ``block`` flow cells, each at its energy centroid) are
  splatted onto the locked grid with bilinear (tent) weights, which keep the energy exactly and move it
  continuously as the map turns, and the density is blurred by a Gaussian of ``blur`` cells in the Fourier domain
  of the Poisson solve (a map's resampling changes at the scale of a cell then do not move the lights).

Cost a frame: the map's luminance and moments over its pixels (numba), one equal-area mapping and tent splat of
the pixel blocks, three real FFTs of ``2N x 2N``, and ``4 x steps`` bilinear lookups a point (numba). Measured
in ``envlights bench video``.

References
----------
.. [1] B. Dacorogna, J. Moser, "On a partial differential equation involving the Jacobian determinant", Annales de
   l'IHP Analyse non lineaire 7(1), 1990.
.. [2] J. Moser, "On the volume elements on a manifold", Transactions of the AMS 120, 1965.
.. [3] P. Clarberg, "Fast equal-area mapping of the (hemi)sphere using SIMD", Journal of Graphics Tools 13(3), 2008.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import EnvlightsError
from ._domain import DOMAINS, SamplingDomain, default_domain
from ._lock import MomentLock
from ._sequences import PointSource


# --------------------------------------------------------------------------------------------- kernels
@njit(cache=True, inline="always")
def _bilinear(grid, x, y):
    """Bilinear value of a periodic grid (rows = y) at grid coordinates (x, y) (cell centres at integers)."""
    n0, n1 = grid.shape
    fx = math.floor(x)
    fy = math.floor(y)
    tx = x - fx
    ty = y - fy
    j0 = int(fx) % n1
    i0 = int(fy) % n0
    j1 = (j0 + 1) % n1
    i1 = (i0 + 1) % n0
    return ((1.0 - ty) * ((1.0 - tx) * grid[i0, j0] + tx * grid[i0, j1])
            + ty * ((1.0 - tx) * grid[i1, j0] + tx * grid[i1, j1]))


@njit(cache=True)
def _splat(uv, energy, n):
    """Tent (bilinear) splats of point energies at ``uv`` onto the periodic ``2N x 2N`` extension of an ``N x N``
    grid (cell centres at ``(j + 0.5) / N``): every point's energy lands on its four nearest cell centres."""
    ext = np.zeros((2 * n, 2 * n))
    m = 2 * n
    for k in range(uv.shape[0]):
        x = uv[k, 0] * n - 0.5
        y = uv[k, 1] * n - 0.5
        fx = math.floor(x)
        fy = math.floor(y)
        tx = x - fx
        ty = y - fy
        j0 = int(fx) % m
        i0 = int(fy) % m
        j1 = (j0 + 1) % m
        i1 = (i0 + 1) % m
        e = energy[k]
        ext[i0, j0] += e * (1.0 - tx) * (1.0 - ty)
        ext[i0, j1] += e * tx * (1.0 - ty)
        ext[i1, j0] += e * (1.0 - tx) * ty
        ext[i1, j1] += e * tx * ty
    return ext


@njit(cache=True)
def _integrate(points, gx, gy, dens, s_end, steps, out, out_dens):
    """Carry points of the square along ``dx/ds = (1 - t) grad(psi) / f_t``, ``t = 1 - exp(-s)``, s in [0, s_end].

    ``gx, gy, dens`` are periodic ``2N x 2N`` grids (cell centres); coordinates stay unwrapped (the caller folds
    them back into the square)."""
    n = gx.shape[0] // 2
    h = s_end / steps
    for k in range(points.shape[0]):
        x = points[k, 0] * n - 0.5
        y = points[k, 1] * n - 0.5
        s = 0.0
        for _ in range(steps):
            # classical Runge-Kutta, the velocity in grid units per unit s
            k1x, k1y = _velocity(gx, gy, dens, x, y, s, n)
            k2x, k2y = _velocity(gx, gy, dens, x + 0.5 * h * k1x, y + 0.5 * h * k1y, s + 0.5 * h, n)
            k3x, k3y = _velocity(gx, gy, dens, x + 0.5 * h * k2x, y + 0.5 * h * k2y, s + 0.5 * h, n)
            k4x, k4y = _velocity(gx, gy, dens, x + h * k3x, y + h * k3y, s + h, n)
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            s += h
        out[k, 0] = (x + 0.5) / n
        out[k, 1] = (y + 0.5) / n
        out_dens[k] = _bilinear(dens, x, y)


@njit(cache=True, inline="always")
def _velocity(gx, gy, dens, x, y, s, n):
    w = math.exp(-s)                         # 1 - t
    f = _bilinear(dens, x, y)
    ft = w + (1.0 - w) * f
    scale = w / ft * n                      # unit-square velocity to grid units
    return _bilinear(gx, x, y) * scale, _bilinear(gy, x, y) * scale


# --------------------------------------------------------------------------------------------- helpers
def _fold_back(ext, kind):
    """Sum the four blocks of a ``2N x 2N`` extended grid back onto the ``N x N`` square (the inverse of
    :func:`_extend` for splatted mass)."""
    n = ext.shape[0] // 2
    a, b, c, d = ext[:n, :n], ext[:n, n:], ext[n:, :n], ext[n:, n:]
    if kind == "sphere":
        return a + b[::-1, ::-1] + c[::-1, ::-1] + d
    return a + b[:, ::-1] + c[::-1, :] + d[::-1, ::-1]


def _extend(f, kind):
    """The ``2N x 2N`` periodic extension of a square grid (rows = v) as the domain glues its edges."""
    if kind == "sphere":
        r = f[::-1, ::-1]                    # the point reflection about an edge midpoint
        return np.block([[f, r], [r, f]])
    return np.block([[f, f[:, ::-1]], [f[::-1, :], f[::-1, ::-1]]])


def _fold(uv, kind):
    """Unwrapped coordinates back into the unit square (inverse of the extension's symmetries)."""
    u = np.mod(uv[:, 0], 2.0)
    v = np.mod(uv[:, 1], 2.0)
    if kind == "sphere":
        a, b = u >= 1.0, v >= 1.0
        both, only_u, only_v = a & b, a & ~b, ~a & b
        u = np.where(both, u - 1.0, np.where(only_u, 2.0 - u, np.where(only_v, 1.0 - u, u)))
        v = np.where(both, v - 1.0, np.where(only_u, 1.0 - v, np.where(only_v, 2.0 - v, v)))
    else:
        u = np.where(u >= 1.0, 2.0 - u, u)
        v = np.where(v >= 1.0, 2.0 - v, v)
    out = np.stack([u, v], axis=1)
    return np.clip(out, 0.0, np.nextafter(1.0, 0.0))


class FlowSampler(PointSource):
    """A map on a sampling domain with the transport-flow warp: points of the unit square to light directions.

    Same interface as :class:`~envlights.sampling.Sampler` (``update``, ``directions``, ``domain``,
    ``total_luminance``), so ``progressive(envmap, n, sampler=FlowSampler(envmap))`` uses it. Keep one sampler for
    a whole video: the frame lock is carried from frame to frame.

    Parameters
    ----------
    envmap : EnvMap
    domain : {'auto', 'sphere', 'hemisphere'}
        'auto': the hemisphere for a 180-degree fisheye, else the sphere (as :class:`Sampler`).
    resolution : int, optional
        Cells a side of the flow grid (default 80; the Poisson equation is solved on twice that). Cells should be
        larger than the map's pixels (each pixel's energy is splatted at its centre).
    lock : bool
        Lock the domain to the map's moment frame, tracked frame to frame (default True).
    floor : float
        Least density, relative to the mean (default 0.01): the flow needs a positive density; this share of the
        lights' mass is spread uniformly.
    steps : int
        Runge-Kutta steps in ``s = -ln(1 - t)`` (default 24).
    blur : float
        Gaussian blur of the density, in flow cells (default 1): what a frame's resampling changes at the scale of
        a cell does not move the lights.
    third : bool
        Track the third moment tensor as well as the first two (default True).
    explain : (float, float)
        The frame lock follows a tracked rotation fully where it explains at least ``explain[1]`` of the change of
        the moment tensors (a turning camera explains all of it), not at all below ``explain[0]`` (a lamp switching
        on, a cross-fade: the frame stays), in proportion between (default 0.5, 0.8: a bright light moving over a
        still map explains about 0.8 and turns the frame partly with it, which flickers less than holding it).
    max_turn : float
        Degrees a frame: a larger tracked rotation is not followed (default 10).
    block : float
        Pixels are merged into blocks of up to this many flow cells a side (default 1.5), each splatted at its
        energy centroid: fewer points to map and splat per frame.

    Attributes
    ----------
    frame : ndarray (3, 3)
        The locked domain's axes in world coordinates (columns): a domain direction ``d`` is ``frame @ d``.
    explained : float
        Share of the moment tensors' change that the last tracked rotation explains (1 for a pure turn).
    """

    def __init__(self, envmap, domain: str = "auto", resolution: int | None = None, lock: bool = True,
                 floor: float = 0.01, steps: int = 24, blur: float = 1.0, third: bool = True,
                 block: float = 1.5, explain=(0.5, 0.8), max_turn: float = 10.0):
        if domain not in DOMAINS:
            raise EnvlightsError(f"unknown sampling domain '{domain}' (expected one of {', '.join(DOMAINS)})")
        kind = default_domain(envmap) if domain == "auto" else domain
        n = 80 if resolution is None else int(resolution)
        if not 4 <= n <= 1024:
            raise EnvlightsError(f"flow resolution must be between 4 and 1024, got {n}")
        if not 0 < floor < 1:
            raise EnvlightsError(f"flow density floor must be in (0, 1), got {floor}")
        if kind == "hemisphere":
            below = envmap.directions[..., 1] < -1e-9
            if np.any(envmap.solid_angles[below] > 0):
                raise EnvlightsError(f"{envmap.name}: the hemisphere domain cannot hold a map that sees below the "
                                     f"horizon")
        self.domain = SamplingDomain(kind, n)
        self._geometry = (envmap.projection, envmap.shape, envmap.rotation.tobytes())
        self.lock, self.floor, self.steps = bool(lock), float(floor), int(steps)
        self.blur, self._third = float(blur), bool(third)
        self.explain, self.max_turn = (float(explain[0]), float(explain[1])), float(max_turn)
        # pixels merged into b x b blocks no wider than ``block`` flow cells (a block's energy lands at its centroid)
        sa = envmap.solid_angles
        cell = np.sqrt(self.domain.cell_solid_angle)
        pix = np.sqrt(float(sa[sa > 0].max()))
        b = 1
        while 2 * b * pix <= block * cell and 2 * b <= min(sa.shape):
            b *= 2
        h, w = sa.shape
        wb = -(-w // b)
        block = ((np.arange(h)[:, None] // b) * wb + np.arange(w)[None, :] // b).ravel()
        lit = np.flatnonzero(sa.ravel() > 0)
        self._b = b
        self._lit = lit
        self._sa = sa.ravel()[lit].astype(np.float64)
        self._pix_dirs = envmap.directions.reshape(-1, 3)[lit].astype(np.float64)
        blocks, self._block = np.unique(block[lit], return_inverse=True)
        self._nblocks = len(blocks)
        if b == 1:
            self._dirs = np.ascontiguousarray(self._pix_dirs)
        k = np.fft.fftfreq(2 * n) * 2.0 * np.pi                    # radians per cell of the 2N grid
        kr = np.fft.rfftfreq(2 * n) * 2.0 * np.pi
        lap = (2.0 * np.cos(k)[:, None] - 2.0) + (2.0 * np.cos(kr)[None, :] - 2.0)
        lap[0, 0] = 1.0
        self._inv_lap = 1.0 / (lap * n * n)                         # unit-square spacing h = 1 / N
        self._inv_lap[0, 0] = 0.0
        self._dx = 1j * np.sin(kr)[None, :] * n                     # central differences, spectrally
        self._dy = 1j * np.sin(k)[:, None] * n
        self._blur = np.exp(-0.5 * self.blur ** 2 * (k[:, None] ** 2 + kr[None, :] ** 2))
        self._lock = MomentLock(kind, self._third, self.explain, self.max_turn)
        self.frame = np.eye(3)
        self.update(envmap)

    @property
    def explained(self) -> float:
        """Share of the moment tensors' change that the last tracked rotation explains (1 for a pure turn)."""
        return self._lock.explained

    # ------------------------------------------------------------------------------------------ per frame
    def update(self, envmap) -> "FlowSampler":
        """Take a (new) frame of the same geometry: track the lock, splat the map onto the locked grid, solve the
        flow."""
        if (envmap.projection, envmap.shape, envmap.rotation.tobytes()) != self._geometry:
            raise EnvlightsError(f"{envmap.name}: a new frame must have the size, projection and rotation of the "
                                 f"map the sampler was built for ({self._geometry[1][1]} x {self._geometry[1][0]})")
        e = envmap.luminance.ravel()[self._lit] * self._sa
        total = float(e.sum())
        if not total > 0:
            raise EnvlightsError(f"{envmap.name}: the map is black (no light to make lights from)")
        self.total_luminance = total
        if self._b > 1:                                # block energies at their energy centroids
            nb, idx = self._nblocks, self._block
            m = np.stack([np.bincount(idx, e * self._pix_dirs[:, c], nb) for c in range(3)], axis=1)
            e = np.bincount(idx, e, nb)
            norm = np.linalg.norm(m, axis=1)
            ok = norm > 0
            e = e[ok]
            self._dirs = np.ascontiguousarray(m[ok] / norm[ok, None])
        if self.lock:
            self._lock.update(self._dirs, e)
            self.frame = self._lock.frame
        n = self.domain.resolution
        uv = self.domain.from_direction(self._dirs @ self.frame)       # world to the locked domain: frame^T d
        f = _fold_back(_splat(np.ascontiguousarray(uv), e, n), self.domain.kind) * (n * n / total)
        ext = _extend((1.0 - self.floor) * f + self.floor, self.domain.kind)
        g_hat = np.fft.rfft2(1.0 - ext)
        if self.blur > 0:
            g_hat *= self._blur
            ext = 1.0 - np.fft.irfft2(g_hat, s=ext.shape)
        self.density = ext[:n, :n]
        psi_hat = g_hat * self._inv_lap
        self._gx = np.ascontiguousarray(np.fft.irfft2(psi_hat * self._dx, s=ext.shape))
        self._gy = np.ascontiguousarray(np.fft.irfft2(psi_hat * self._dy, s=ext.shape))
        self._dens = np.ascontiguousarray(ext)
        return self

    def density_cells(self, coarsen: int = 1):
        """The flow's target density as world cell directions ``(M, 3)``, their share of the mass ``(M,)``
        (summing to 1) and a cell's solid angle: the last frame's luminance, blurred and floored as the flow sees
        it, on the flow grid merged ``coarsen x coarsen`` (where the grid divides)."""
        n = self.domain.resolution
        k = coarsen if coarsen > 1 and n % coarsen == 0 else 1
        if getattr(self, "_cells_k", None) != k:
            self._cells_k = k
            self._cells_domain = SamplingDomain(self.domain.kind, n // k)
            self._cell_dirs = self._cells_domain.cell_directions()
        mass = self.density.reshape(n // k, k, n // k, k).sum(axis=(1, 3)).ravel()
        return self._cell_dirs @ self.frame.T, mass / mass.sum(), self._cells_domain.cell_solid_angle

    def warp(self, points):
        """Points of ``[0, 1)^2`` ``(n, 2)`` carried by the flow: points of the (locked) square and the density
        there (relative to the mean)."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        out = np.empty_like(pts)
        dens = np.empty(len(pts))
        s_end = -math.log(0.1 * self.floor)
        _integrate(pts, self._gx, self._gy, self._dens, s_end, self.steps, out, dens)
        return _fold(out, self.domain.kind), dens

    def directions(self, points, return_solid_angle: bool = False):
        """Warp points of ``[0, 1)^2`` ``(n, 2)`` to unit world directions ``(n, 3)`` (as ``Sampler.directions``);
        with ``return_solid_angle`` also ``1 / (n pdf)``, the part of the sphere each of the n points stands for."""
        uv, dens = self.warp(points)
        out = self.domain.to_direction(uv) @ self.frame.T
        if not return_solid_angle:
            return out
        pdf_w = np.maximum(dens, 1e-12) / self.domain.area
        return out, 1.0 / (len(out) * pdf_w)
