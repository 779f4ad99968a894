"""Each filtered light's power re-estimated on its own frame: the map's radiance over the light's (soft) cell.

A light set's directions are filtered; its powers need not be. :func:`cell_powers` gives each light the integral
``integral L dw`` of the map over its spherical Voronoi cell [1]_, as :func:`envlights.lights.accurate` does, so a
set's lights sum to the map's ``total_rgb`` and follow every change of the map at once (a lamp switching on, the
camera's noise), as the exact irradiance does. The cells are *soft*: a pixel block near the bisector of its two
nearest lights is shared between them, its share going linearly from 0 to 1 across a band of ``width`` degrees
about the bisector. So when lights move, or a sun moves between two lights, power flows from one to the other
over a few frames instead of jumping (a hard cell hands the whole block over at once, and with it every shadow
the block's light casts).

References
----------
.. [1] Q. Du, V. Faber, M. Gunzburger, "Centroidal Voronoi tessellations: applications and algorithms", SIAM Review
   41(4), 1999.
"""
from __future__ import annotations

import math

from typing import NamedTuple

import numpy as np
from numba import njit


@njit(cache=True)
def _soft_cells(points, e_rgb, sa, dirs, half_width, rgb, omega):
    """Soft Voronoi cells: each point's energy split between its two nearest directions (see the module doc)."""
    n = dirs.shape[0]
    for k in range(points.shape[0]):
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        b1, b2 = -1, -1
        c1, c2 = -2.0, -2.0
        for i in range(n):
            c = px * dirs[i, 0] + py * dirs[i, 1] + pz * dirs[i, 2]
            if c > c1:
                b2, c2 = b1, c1
                b1, c1 = i, c
            elif c > c2:
                b2, c2 = i, c
        w1 = 1.0
        if b2 >= 0 and half_width > 0.0:
            dx = dirs[b1, 0] - dirs[b2, 0]
            dy = dirs[b1, 1] - dirs[b2, 1]
            dz = dirs[b1, 2] - dirs[b2, 2]
            chord = math.sqrt(dx * dx + dy * dy + dz * dz)
            if chord > 0.0:
                # (c1 - c2) / chord: the point's (sine of its) angular distance from the bisector
                t = (c1 - c2) / chord / half_width
                if t < 1.0:
                    w1 = 0.5 + 0.5 * t
        w2 = 1.0 - w1
        for c in range(3):
            rgb[b1, c] += w1 * e_rgb[k, c]
        omega[b1] += w1 * sa[k]
        if w2 > 0.0:
            for c in range(3):
                rgb[b2, c] += w2 * e_rgb[k, c]
            omega[b2] += w2 * sa[k]


class Blocks(NamedTuple):
    """A map geometry's lit pixels merged into ``b x b`` blocks (see :func:`cell_powers`)."""

    lit: np.ndarray            #: ``(L,)`` indices of the lit pixels (solid angle > 0) in the flattened map
    inverse: np.ndarray        #: ``(L,)`` the block of each lit pixel
    count: int                 #: the number of blocks ``B``
    lit_solid_angle: np.ndarray    #: ``(L,)`` float64 the lit pixels' solid angles (sr)
    centre: np.ndarray         #: ``(B, 3)`` the blocks' solid-angle centroids (unit)
    solid_angle: np.ndarray    #: ``(B,)`` the blocks' solid angles (sr)


def _blocks(envmap, max_points) -> Blocks:
    h, w = envmap.shape
    sa = envmap.solid_angles
    b = 1
    while (h // b) * (w // b) > max_points and b < min(h, w):
        b *= 2
    wb = -(-w // b)
    block = ((np.arange(h)[:, None] // b) * wb + np.arange(w)[None, :] // b).ravel()
    lit = np.flatnonzero(sa.ravel() > 0)
    _, inverse = np.unique(block[lit], return_inverse=True)
    nb = int(inverse.max()) + 1
    sa_lit = sa.ravel()[lit].astype(np.float64)
    m = envmap.directions.reshape(-1, 3)[lit] * sa_lit[:, None]
    centre = np.stack([np.bincount(inverse, m[:, c], nb) for c in range(3)], axis=1)
    centre /= np.linalg.norm(centre, axis=1, keepdims=True)
    return Blocks(lit, inverse, nb, sa_lit, np.ascontiguousarray(centre), np.bincount(inverse, sa_lit, nb))


class BlockCache:
    """The :class:`Blocks` of the last map geometry asked for (one at a time), for an object that asks every frame
    (a light tracker owns one: the blocks of a video's frames are computed once)."""

    __slots__ = ("_key", "_blocks")

    def __init__(self):
        self._key, self._blocks = None, None

    def get(self, envmap, max_points: int) -> Blocks:
        """The blocks of ``envmap``'s geometry (projection, shape, rotation) at ``max_points``."""
        key = (envmap.projection, envmap.shape, envmap.rotation.tobytes(), int(max_points))
        if self._key != key:
            self._key, self._blocks = None, None         # one geometry at a time: the old one let go first
            self._blocks, self._key = _blocks(envmap, max_points), key
        return self._blocks


def _geometry(envmap, max_points, cache: BlockCache | None) -> Blocks:
    return _blocks(envmap, max_points) if cache is None else cache.get(envmap, max_points)


@njit(cache=True)
def _block_sums(rgb, lit, inverse, weight, nb):
    """``out[b] = sum_{i: inverse[i] = b} rgb[lit[i]] weight[i]`` (one pass over the lit pixels, float64)."""
    out = np.zeros((nb, 3))
    for i in range(lit.shape[0]):
        p, b, w = lit[i], inverse[i], weight[i]
        for c in range(3):
            out[b, c] += rgb[p, c] * w
    return out


@njit(cache=True)
def _block_moments(rgb, lit, inverse, weight, moment, coef, nb):
    """:func:`_block_sums` of ``weight`` and, in the same pass, ``sum_{i: inverse[i] = b} moment[i] Y(rgb[lit[i]])``,
    ``Y`` the luminance of weights ``coef``."""
    out = np.zeros((nb, 3))
    first = np.zeros((nb, 3))
    for i in range(lit.shape[0]):
        p, b, w = lit[i], inverse[i], weight[i]
        r, g, bl = rgb[p, 0], rgb[p, 1], rgb[p, 2]
        out[b, 0] += r * w
        out[b, 1] += g * w
        out[b, 2] += bl * w
        y = coef[0] * r + coef[1] * g + coef[2] * bl
        for c in range(3):
            first[b, c] += moment[i, c] * y
    return out, first


@njit(cache=True, fastmath=True)
def clamped_cosine_sums(normals, first):
    """``sum_b max(0, normals[j] . first[b])`` for every normal ``j`` ``(m, 3)`` over the rows ``(B, 3)``: the
    irradiance of point lights (or of pixel blocks' first moments) on each normal, without the ``(m, B)`` matrix
    of cosines (float64)."""
    fx, fy, fz = first[:, 0].copy(), first[:, 1].copy(), first[:, 2].copy()
    out = np.zeros(normals.shape[0])
    for j in range(normals.shape[0]):
        a, b, c = normals[j, 0], normals[j, 1], normals[j, 2]
        s = 0.0
        for k in range(fx.shape[0]):                   # branch-free: vectorised
            s += max(a * fx[k] + b * fy[k] + c * fz[k], 0.0)
        out[j] = s
    return out


def _pixels(envmap) -> np.ndarray:
    """The map's pixels as a C-contiguous ``(H W, 3)`` array (a view where the map's rgb already is one)."""
    return np.ascontiguousarray(envmap.rgb).reshape(-1, 3)


def block_moments(envmap, moment, max_points: int = 16384, cache: BlockCache | None = None):
    """:func:`block_energies` and, per block, the sum over its lit pixels of ``moment (L, 3)`` (one row a lit
    pixel, e.g. its direction times its solid angle) times the pixel's luminance: ``centre, e_rgb, block_sa,
    first``, one compiled pass over the lit pixels (a video frame's cost)."""
    from ..colour import LUMINANCE

    lit, inverse, nb, sa_lit, centre, block_sa = _geometry(envmap, max_points, cache)
    e_rgb, first = _block_moments(_pixels(envmap), lit, inverse, sa_lit, moment, np.asarray(LUMINANCE, np.float64),
                                  nb)
    return centre, e_rgb, block_sa, first


def block_geometry(envmap, max_points: int = 16384, cache: BlockCache | None = None) -> Blocks:
    """The block geometry of a map (:class:`Blocks`: lit pixel indices, their block index, the block count, the lit
    pixels' solid angles, the blocks' solid-angle centroids ``(B, 3)`` and solid angles ``(B,)``), from ``cache``
    where it holds this geometry's (else computed, and kept there)."""
    return _geometry(envmap, max_points, cache)


def cell_powers(envmap, directions, width: float = 2.0, max_points: int = 16384, cache: BlockCache | None = None):
    """rgb ``(n, 3)`` and solid angle ``(n,)`` of each direction's soft Voronoi cell over the map.

    Parameters
    ----------
    envmap : EnvMap
    directions : array (n, 3)
        Unit directions of the lights.
    width : float
        Degrees: the band about each bisector where a block is shared by its two nearest lights (0: hard cells).
    max_points : int
        The map's lit pixels are merged into ``b x b`` blocks (at their solid-angle centroids) so that at most
        this many remain.
    cache : BlockCache, optional
        Keeps the block geometry while the map geometry stays (a caller with a cache of its own: a video frame
        then costs one pass over its pixels and one over the blocks); None: computed for this call.

    Returns
    -------
    rgb : ndarray (n, 3)
        ``integral L dw`` over each (soft) cell: they sum to the map's integral.
    solid_angle : ndarray (n,)
        Each (soft) cell's solid angle.
    """
    centre, e_rgb, block_sa = block_energies(envmap, max_points, cache)
    return soft_cell_powers(centre, e_rgb, block_sa, directions, width)


def scaled_to(rgb, total) -> np.ndarray:
    """``rgb (n, 3)`` scaled channel by channel so that its lights sum to ``total (3,)`` (a channel summing to 0
    stays 0): a set's energy made the map's."""
    got = rgb.sum(axis=0)
    return rgb * np.where(got > 0, total / np.where(got > 0, got, 1.0), 0.0)


def block_energies(envmap, max_points: int = 16384, cache: BlockCache | None = None):
    """The map's lit pixels merged into blocks (see :func:`cell_powers`): block directions ``(B, 3)`` (their
    solid-angle centroids; kept in ``cache`` while the map geometry stays), energies ``integral L dw`` ``(B, 3)``
    and solid angles ``(B,)``."""
    lit, inverse, nb, sa_lit, centre, block_sa = _geometry(envmap, max_points, cache)
    return centre, _block_sums(_pixels(envmap), lit, inverse, sa_lit, nb), block_sa


def soft_cell_powers(centre, e_rgb, block_sa, directions, width: float = 2.0):
    """rgb ``(n, 3)`` and solid angle ``(n,)`` of each direction's soft cell over blocks (:func:`block_energies`)."""
    n = len(directions)
    rgb = np.zeros((n, 3))
    omega = np.zeros(n)
    _soft_cells(centre, e_rgb, block_sa, np.ascontiguousarray(directions, dtype=np.float64),
                0.5 * np.sin(np.radians(width)), rgb, omega)
    return rgb, omega


def density_powers(cell_dirs, mass, cell_sa, directions, width: float = 2.0):
    """Luminance share ``(n,)`` and solid angle ``(n,)`` of each direction's soft Voronoi cell over the cells of a
    density grid (``cell_dirs (M, 3)``, ``mass (M,)`` summing to 1, ``cell_sa`` a cell's solid angle)."""
    n = len(directions)
    e = np.ascontiguousarray(np.repeat(np.asarray(mass, dtype=np.float64)[:, None], 3, axis=1))
    rgb = np.zeros((n, 3))
    omega = np.zeros(n)
    _soft_cells(np.ascontiguousarray(cell_dirs), e, np.full(len(mass), float(cell_sa)),
                np.ascontiguousarray(directions, dtype=np.float64), 0.5 * np.sin(np.radians(width)), rgb, omega)
    return rgb[:, 0], omega
