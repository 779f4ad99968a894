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
* **Following.** While following, each frame runs one Lloyd step of ``accurate`` warm-started from the current
  lights, and each light moves towards its step with an acceleration limit (:data:`ACCELERATION` degrees a frame
  more than its last move, at most :data:`SPEED` degrees a frame): no light that carries energy ever jumps, and a
  light that starts to move does so smoothly (a light that catches up at once makes its shadow jump). The
  following ends when no light's step exceeds :data:`SETTLE` degrees for :data:`SETTLE_FRAMES` frames; that
  frame becomes the anchor.
* **Powers** every frame, as stable lights make them: the soft Voronoi cells of the lights (a band of
  :data:`STEADY_WIDTH` degrees), then the smooth degree-2 power fit of ``accurate`` to the frame's irradiance on
  128 normals, here the point rule over the blocks' *first moments* ``sum_p Y_p omega_p w_p`` (exact for every
  block on one side of a normal's horizon), energy kept exactly. A lamp switching, a person passing, noise and
  exposure reach the powers at once and move no light.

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
from ..lights import LightSet, accurate, fit_powers, fitting_normals
from ..sphere import direction_to_latlong
from ._powers import block_geometry, block_moments, scaled_to, soft_cell_powers

#: Share of the frame's energy that must have moved (balanced loss and gain) since the anchor to follow.
MOVED = 0.005
#: Degrees a frame a light may move faster than it did the frame before, and the most it moves in a frame.
ACCELERATION = 0.1
SPEED = 2.0
#: A following ends after ``SETTLE_FRAMES`` frames in which no Lloyd step proposes more than ``SETTLE`` degrees.
SETTLE = 0.05
SETTLE_FRAMES = 5
#: Degrees: the soft band of the power cells (narrow: the lights follow the sources, so a source stays in its
#: light's cell; a wide band spreads a sun over its neighbours and costs accuracy).
STEADY_WIDTH = 2.0
#: Coarse blocks of the motion test, in latitude x longitude of the block centres (at most), and the fewest
#: pixels a coarse block holds on average (a small frame gets fewer blocks).
MOTION_GRID = (32, 64)
MOTION_PIXELS = 16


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
    """What a map geometry gives the steady lights: the coarse block of each power block, the first-moment
    weights ``omega_p w_p`` of the lit pixels and their block index."""

    key: tuple
    coarse: np.ndarray
    n_coarse: int
    moment: np.ndarray


class SteadyLights:
    """Each frame's steady light set (see the module doc): ``n`` lights, still until the energy moves.

    Parameters
    ----------
    n : int
        Lights a frame.
    moved : float
        Share of the energy that must have moved to start following (default :data:`MOVED`).
    acceleration, speed : float
        Degrees a frame (default :data:`ACCELERATION`, :data:`SPEED`).
    width : float
        Degrees: the soft band of the power cells (default :data:`STEADY_WIDTH`).
    iterations : int
        Lloyd iterations of a following frame's step (default 1).
    """

    def __init__(self, n: int, moved: float = MOVED, acceleration: float = ACCELERATION, speed: float = SPEED,
                 width: float = STEADY_WIDTH, iterations: int = 1):
        self.n = int(n)
        self.iterations = int(iterations)
        self.moved, self.width = float(moved), float(width)
        self.acceleration, self.speed = np.radians(float(acceleration)), np.radians(float(speed))
        self._normals = fitting_normals(128)
        self.directions = None
        self.following = False
        self._velocity = np.zeros(self.n)
        self._anchor = None
        self._quiet = 0
        self._geometry = None

    def _geometry_of(self, envmap) -> _Geometry:
        lit, inverse, nb, sa_lit, centre, _ = block_geometry(envmap)
        key = (envmap.projection, envmap.shape, envmap.rotation.tobytes())
        if self._geometry is None or self._geometry.key != key:
            u, v = direction_to_latlong(centre)
            # at least MOTION_PIXELS pixels a coarse block: the moved share of camera noise alone is about
            # 0.56 sigma / sqrt(pixels a block) (half the mean |difference| of two noisy blocks), so that 1 % to
            # 3 % of noise a pixel stays under MOVED
            rows = int(np.clip(np.sqrt(len(lit) / MOTION_PIXELS / 2.0), 2, MOTION_GRID[0]))
            cols = 2 * rows
            cell = np.minimum((v * rows).astype(np.int64), rows - 1) * cols + np.minimum((u * cols).astype(np.int64),
                                                                                       cols - 1)
            _, coarse = np.unique(cell, return_inverse=True)
            moment = envmap.directions.reshape(-1, 3)[lit] * sa_lit[:, None]
            self._geometry = _Geometry(key, coarse, int(coarse.max()) + 1, moment)
        return self._geometry

    def _irradiance(self, first) -> np.ndarray:
        """The frame's irradiance luminance on the fitting normals: ``sum_b max(0, n . M_b)`` over the blocks'
        first moments ``M_b = sum_p Y_p omega_p w_p`` (:func:`block_moments`)."""
        first = first.astype(np.float32)
        return np.maximum(self._normals.astype(np.float32) @ first.T, 0.0).sum(axis=1).astype(np.float64)

    def _step(self, envmap) -> np.ndarray:
        """One acceleration-limited Lloyd step from the current directions; returns the proposed angles."""
        target = accurate(envmap, self.n, init=self.directions, iterations=self.iterations,
                          fit=False).directions
        d = self.directions
        angle = np.arccos(np.clip(np.sum(target * d, axis=1), -1.0, 1.0))
        limit = np.minimum(self._velocity + self.acceleration, self.speed)
        step = np.minimum(angle, limit)                  # along the great circle towards the step's target
        perp = target - np.sum(target * d, axis=1, keepdims=True) * d
        norm = np.linalg.norm(perp, axis=1, keepdims=True)
        perp = np.where(norm > 0, perp / np.where(norm > 0, norm, 1.0), 0.0)
        new = np.where((norm > 0) & (step[:, None] < angle[:, None]),
                       np.cos(step)[:, None] * d + np.sin(step)[:, None] * perp, target)
        new /= np.linalg.norm(new, axis=1, keepdims=True)
        self._velocity = np.arccos(np.clip(np.sum(new * d, axis=1), -1.0, 1.0))
        self.directions = new
        return angle

    def __call__(self, envmap) -> LightSet:
        geometry = self._geometry_of(envmap)
        centre, e_rgb, block_sa, first = block_moments(envmap, geometry.moment)
        coarse = np.bincount(geometry.coarse, e_rgb @ LUMINANCE, geometry.n_coarse)
        if self.directions is None:
            self.directions = accurate(envmap, self.n).directions.copy()
            self._anchor = coarse
        elif self.following:
            proposed = self._step(envmap)
            self._quiet = self._quiet + 1 if float(proposed.max()) < np.radians(SETTLE) else 0
            if self._quiet >= SETTLE_FRAMES:
                self.following, self._anchor = False, coarse
                self._velocity[:] = 0.0
        elif moved_share(self._anchor, coarse) > self.moved:
            self.following, self._quiet = True, 0
            self._step(envmap)
        d = self.directions
        rgb, sa = soft_cell_powers(centre, e_rgb, block_sa, d, width=self.width)
        rgb = fit_powers(d, rgb, envmap.total_rgb, self._normals, self._irradiance(first))
        return LightSet(d.copy(), scaled_to(rgb, envmap.total_rgb), sa, envmap.total_rgb, "steady", envmap.name,
                        None, {"following": bool(self.following)})
