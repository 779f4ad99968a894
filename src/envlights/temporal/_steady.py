"""Steady lights, the default stream: still where the light sources stay, following where they move (issue 15).

Fixed lights (:class:`~envlights.temporal.StableLights`) flicker least while the sources stay put, but are wrong
as soon as a sun moves or the camera turns; warm-started ``accurate`` follows every change but also moves its
lights when something merely dims a source (a person passing a window), and now and then throws a light far in
one frame. Steady lights keep the directions still until the map's energy has *moved*, then follow it:

* **Motion test.** The frame's luminance energy on about 2048 coarse blocks of the sphere is compared with the
  frame the lights were last placed on (the *anchor*), after a robust gain (the median ratio over the brighter
  half of the blocks: an exposure change is no motion). Energy that moved shows as a loss in some blocks
  balanced by a gain in others; energy that dimmed (an occluder, a lamp off) or brightened (a lamp on) in place
  shows as a loss or a gain alone. The moved share ``min(gain, loss) / total`` above :data:`MOVED` starts the
  following. Camera noise of sigma a pixel gives about 0.56 sigma / sqrt(pixels a block), 0.001-0.003 for 1-2 %
  at the 16 or more pixels a block holds (:data:`MOTION_PIXELS`); a sun moving 0.2 degrees, or
  the camera turning 1 degree, gives 0.01 or more.
* **Following.** While following, each frame runs :data:`ITERATIONS` Lloyd iterations of ``accurate``
  warm-started from the current lights, as warm-started ``accurate`` does, so every light stays at the
  luminance centroid of its Voronoi cell and a source keeps its light (a light that lags behind its source lets
  the source's energy pass to a neighbour, and its shadow with it). A light moves at most :data:`SPEED`
  degrees a frame: no light ever jumps. Where no light was held back, the frame's set is warm-started
  ``accurate``'s own, its power fit included. The following ends when no light carrying at least
  :data:`ENERGETIC` of the set's luminance proposes more than :data:`SETTLE` degrees for
  :data:`SETTLE_FRAMES` frames; that frame becomes the anchor.
* **Powers** of a still frame (or one where a light was held back) as ``accurate`` makes them: each light's
  Voronoi cell over the frame's pixels (the cells are kept while the lights stand still), then the smooth
  degree-2 power fit to the frame's exact irradiance (the clamped-cosine point rule over the pixels, on
  :data:`FIT_NORMALS` normals, luminance: a third of the work of ``accurate``'s fit on 512 normals per
  channel), energy kept exactly. A lamp switching, a person passing, noise and exposure reach
  the powers at once and move no light.

Measured on the lasting-change sequences of ``envlights bench video`` (README and docs/guide/temporal.md).

References
----------
.. [1] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005 (lights that must not flicker).
.. [2] Q. Du, V. Faber, M. Gunzburger, "Centroidal Voronoi tessellations: applications and algorithms", SIAM Review
   41(4), 1999 (Lloyd's method).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..colour import LUMINANCE
from ..lights import LightSet, accurate, fit_powers, fitting_normals, map_irradiance, nearest
from ..sphere import direction_to_latlong
from ._powers import BlockCache, block_energies, block_geometry, block_moments, clamped_cosine_sums

#: Share of the frame's energy that must have moved (balanced loss and gain) since the anchor to follow.
MOVED = 0.005
#: Lloyd iterations a following frame (those of warm-started ``accurate``).
ITERATIONS = 3
#: Share of the set's luminance from which a light counts as energetic (the settle test watches those).
ENERGETIC = 0.01
#: The most degrees a light moves in a frame.
SPEED = 2.0
#: A following ends after ``SETTLE_FRAMES`` frames in which no energetic light's Lloyd step exceeds ``SETTLE``
#: degrees.
SETTLE = 0.05
SETTLE_FRAMES = 5
#: Coarse blocks of the motion test, in latitude x longitude of the block centres (at most), and the fewest
#: pixels a coarse block holds on average (a small frame gets fewer blocks).
MOTION_GRID = (32, 64)
MOTION_PIXELS = 16
#: Normals of the power fit.
FIT_NORMALS = 128
#: The frame's lit pixels are merged into blocks (:func:`block_geometry`) so that at most this many remain: every
#: pixel its own block up to 256 x 256.
POWER_POINTS = 65536


def moved_share(anchor, current) -> float:
    """Share of ``anchor``'s energy that moved to make ``current`` (both ``(B,)`` block energies): the balanced
    part ``min(gain, loss)`` of their difference after ``current`` is divided by the median ratio over
    ``anchor``'s brighter half, over ``anchor``'s total. 0 for a gain change alone, 0 for a pure loss or gain."""
    a, b = np.asarray(anchor, np.float64), np.asarray(current, np.float64)
    total = float(a.sum())
    if not total > 0:
        return 0.0 if not float(b.sum()) > 0 else 1.0
    bright = a >= np.median(a)
    ratio = b[bright] / np.where(a[bright] > 0, a[bright], 1.0)
    gain = float(np.median(ratio)) if ratio.size else 1.0
    d = b / gain - a if gain > 0 else b - a
    return float(min(d[d > 0].sum(), -d[d < 0].sum()) / total)


@dataclass
class _Geometry:
    """What a map geometry gives the steady lights: its pixel blocks (:func:`block_geometry`, one pixel a block
    up to :data:`POWER_POINTS` lit pixels), the coarse block of each (motion test) and, where every block is one
    pixel, the clamped-cosine weights ``max(0, n . w_p)`` of the fit normals ``(m, B)`` float32."""

    key: tuple
    blocks: tuple
    coarse: np.ndarray
    n_coarse: int
    cosine: np.ndarray | None
    moment: np.ndarray | None


def _geometry(envmap, normals, key: tuple, cache: BlockCache) -> _Geometry:
    blocks = block_geometry(envmap, POWER_POINTS, cache)
    lit, inverse, nb, _, centre, _ = blocks
    u, v = direction_to_latlong(centre)
    # at least MOTION_PIXELS pixels a coarse block: the moved share of camera noise alone is about
    # 0.56 sigma / sqrt(pixels a block) (half the mean |difference| of two noisy blocks), so that 1 % to 3 % of
    # noise a pixel stays under MOVED
    rows = int(np.clip(np.sqrt(len(lit) / MOTION_PIXELS / 2.0), 2, MOTION_GRID[0]))
    cols = 2 * rows
    cell = np.minimum((v * rows).astype(np.int64), rows - 1) * cols + np.minimum((u * cols).astype(np.int64),
                                                                               cols - 1)
    _, coarse = np.unique(cell, return_inverse=True)
    single = nb == len(lit)
    cosine = np.maximum(normals.astype(np.float32) @ centre.T.astype(np.float32), 0.0) if single else None
    # beyond: each lit pixel's direction times its solid angle, for the blocks' first moments
    moment = None if single else np.ascontiguousarray(envmap.directions.reshape(-1, 3)[lit] * blocks[3][:, None])
    return _Geometry(key, blocks, coarse, int(coarse.max()) + 1, cosine, moment)


class SteadyLights:
    """Each frame's steady light set (see the module doc): ``n`` lights, still until the energy moves.

    Parameters
    ----------
    n : int
        Lights a frame.
    moved : float
        Share of the energy that must have moved to start following (default :data:`MOVED`).
    speed : float
        Degrees a frame a light may move at most (default :data:`SPEED`).
    iterations : int
        Lloyd iterations a following frame (default :data:`ITERATIONS`).
    energetic : float
        Share of the luminance from which a light's proposed move keeps the following on (default
        :data:`ENERGETIC`).
    """

    def __init__(self, n: int, moved: float = MOVED, speed: float = SPEED, iterations: int = ITERATIONS,
                 energetic: float = ENERGETIC):
        self.n = int(n)
        self.moved, self.energetic = float(moved), float(energetic)
        self.speed = np.radians(float(speed))
        self.iterations = int(iterations)
        self._normals = fitting_normals(FIT_NORMALS)
        self._follow_normals = fitting_normals()
        self.directions = None
        self.following = False
        self._share = None
        self._anchor = None
        self._quiet = 0
        self._geometry = None
        self._cells = None
        self._blocks = BlockCache()      # the frames' pixel blocks, kept while the map geometry stays

    def _geometry_of(self, envmap) -> _Geometry:
        key = (envmap.projection, envmap.shape, envmap.rotation.tobytes())
        if self._geometry is None or self._geometry.key != key:
            self._geometry, self._cells = _geometry(envmap, self._normals, key, self._blocks), None
        return self._geometry

    def _step(self, envmap):
        """Warm Lloyd iterations from the current directions (``accurate``'s), every light's move limited to the
        speed; returns each energetic light's proposed angle (radians, 0 for the others) and, where no light was
        held back, the powers ``(rgb, solid_angle)`` of accurate's own cells (else None)."""
        res = accurate(envmap, self.n, init=self.directions, iterations=self.iterations, fit=False)
        target, d = res.directions, self.directions
        angle = np.arccos(np.clip(np.sum(target * d, axis=1), -1.0, 1.0))
        slow = angle > self.speed                        # along the great circle towards the target
        new = target.copy()
        if slow.any():
            perp = target[slow] - np.sum(target[slow] * d[slow], axis=1, keepdims=True) * d[slow]
            perp /= np.linalg.norm(perp, axis=1, keepdims=True)
            new[slow] = np.cos(self.speed) * d[slow] + np.sin(self.speed) * perp
            new[slow] /= np.linalg.norm(new[slow], axis=1, keepdims=True)
        # where no light was held back the powers are the cells of warm-started accurate's own set, fitted to the
        # frame's irradiance on accurate's 512 normals (in luminance: a third of its per-channel work)
        self.directions, self._cells, powers = new, None, None
        if not slow.any():
            normals = self._follow_normals
            rgb = fit_powers(new, res.rgb, envmap.total_rgb, normals, map_irradiance(envmap, normals, lum=True))
            powers = (rgb, res.solid_angle)
        return np.where(self._share >= self.energetic, angle, 0.0), powers

    def _powers(self, envmap, g: _Geometry, e_rgb, first):
        """rgb ``(n, 3)`` and solid angle ``(n,)``: the lights' Voronoi cells over the blocks ``e_rgb (B, 3)``, then
        the smooth power fit to the frame's irradiance on the fit normals: the point rule ``sum_p Y_p omega_p
        max(0, n . w_p)`` where every block is a pixel; else ``sum_b max(0, n . M_b)`` over the blocks' first
        moments ``M_b = sum_p Y_p omega_p w_p``, each block in the cell of its luminance centroid (exact for a
        block on one side of a normal's horizon; bounded memory for any frame size)."""
        centre, block_sa = g.blocks[4], g.blocks[5]
        y = e_rgb @ LUMINANCE
        if g.cosine is not None:
            if self._cells is None:                      # kept while the lights stand still
                self._cells = nearest(centre, self.directions)
            cells = self._cells
            target = (g.cosine @ y.astype(np.float32)).astype(np.float64)
        else:
            norm = np.linalg.norm(first, axis=1, keepdims=True)
            at = np.where(norm > 0, first / np.where(norm > 0, norm, 1.0), centre)
            cells = nearest(at, self.directions)
            target = clamped_cosine_sums(self._normals, first)
        cell = np.stack([np.bincount(cells, e_rgb[:, c], self.n) for c in range(3)], axis=1)
        sa = np.bincount(cells, block_sa, self.n)
        return fit_powers(self.directions, cell, envmap.total_rgb, self._normals, target), sa

    def __call__(self, envmap) -> LightSet:
        g = self._geometry_of(envmap)
        if g.cosine is None:
            _, e_rgb, _, first = block_moments(envmap, g.moment, POWER_POINTS, self._blocks)
        else:
            (_, e_rgb, _), first = block_energies(envmap, POWER_POINTS, self._blocks), None
        coarse = np.bincount(g.coarse, e_rgb @ LUMINANCE, g.n_coarse)
        powers = None
        if self.directions is None:
            self.directions, self._cells = accurate(envmap, self.n).directions.copy(), None
            self._anchor = coarse
        elif self.following:
            proposed, powers = self._step(envmap)
            self._quiet = self._quiet + 1 if float(proposed.max()) < np.radians(SETTLE) else 0
            if self._quiet >= SETTLE_FRAMES:
                self.following, self._anchor = False, coarse
        elif moved_share(self._anchor, coarse) > self.moved:
            self.following, self._quiet = True, 0
            _, powers = self._step(envmap)
        rgb, sa = powers if powers is not None else self._powers(envmap, g, e_rgb, first)
        lum = np.maximum(rgb @ LUMINANCE, 0.0)
        self._share = lum / lum.sum() if lum.sum() > 0 else np.zeros(self.n)
        return LightSet(self.directions.copy(), rgb, sa, envmap.total_rgb, "steady", envmap.name, None,
                        {"following": bool(self.following)})
