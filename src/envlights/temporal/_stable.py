"""Stable lights for video, the default stream: directions fixed on a reference set, powers from every frame.

One of the designs issue 8 lists, and the one ``envlights video`` writes by default. A light that does not move
cannot make a shadow jump, and the shadow maps of static geometry stay valid from frame to frame; only the
powers follow the map:

* the **reference set**: the first frame's :func:`~envlights.lights.accurate` lights (Lloyd on the luminance, so
  the cells are compact where the light is), kept for the whole stream;
* **powers**: each light's soft Voronoi cell of the frame, ``integral L dw`` over the pixels (merged into at most
  16384 blocks), a pixel near the bisector of its two nearest lights shared between them across a band of
  :data:`STABLE_WIDTH` degrees (:func:`~envlights.temporal.cell_powers`): a bright source moving between two
  lights hands its power from one to the other over the band instead of at once; then, with ``fit``, the smooth
  degree-2 power correction that ``accurate`` fits to the frame's irradiance (on :data:`STABLE_FIT_NORMALS`
  normals, energy kept), which halves the irradiance error once the lighting has moved away from where the set
  was made. Each set carries the frame's energy exactly; a lamp switching on reaches the lights at once;
* optional **key lights** (``keys``, default 0): lights of the map's *strong part* (what every pixel holds above
  the radiance at which the brighter pixels cover ``keys`` cones of ``spread_deg``, as
  :func:`envlights.lights.strong_weak` splits a map), ``accurate`` warm-started from the previous frame, placed
  first. They lower the mean error (a sun gets lights of its own wherever it goes) but move, and moving lights
  flicker: with 8 key lights the flicker under a moving light is 2.5 times that of the fixed set.

Why fixed. The flicker metric (shadow probes, :func:`envlights.metrics.flicker`) counts every light that crosses
an occluder's edge. Measured while choosing this design (``envlights bench video``, n = 64): every kind of motion
we tried raised it -- the flow warp's lights (the background ones, re-routed as a bright light moves elsewhere,
carry most of it), warm-started Lloyd, Lloyd steps limited to 0.05 degrees a frame (x2), a deadband on the Lloyd
moves, re-anchoring the set when its fit error grew (one re-anchoring raised a sequence's flicker by 70 %). The
choice of the fixed set matters: the first frame's ``accurate`` lights gave a third of the static flicker of a
Fibonacci lattice or of the first frame's flow-warp lights, and luminance weights (not tempered or squared). 

The cell band, measured with the same metrics on the sequences of ``bench video`` and on the same sequences made
from the hold-out maps of ../shared/data/hdri: widening it from 2 to 12 to 20 degrees lowers the flicker under a
moving light (city 0.0128 -> 0.0110 before the power fit; forest 1.00 -> 0.96 of unfiltered sampling's from 12 to
20) and its error (studio 1.36 -> 1.26 of unfiltered's), while the static flicker, flat up to about 12 degrees,
rises on the maps with a sun (city 0.00036 -> 0.00062, 0.66 of the floor's third of median cut; 0.79 at 24
degrees). 20 is the compromise.

Limits. The set is made for the first frame: a scene that changes for good (the camera turned far, a sun moved
across the sky) keeps lights placed for where the light was, and the error grows (the studio map turning 120
degrees: 1.79 times that of unfiltered sampling, above the 1.3 of issue 8's floor; a light crossing it: 1.26);
restart the stream (a new :class:`LightStream`) where a scene cuts, and use the flow stream (``progressive``) for a
camera that turns far. Turning the fixed set with the map's moment frame (:class:`~envlights.sampling.MomentLock`,
as the flow's domain) took that error to 0.04 but the turn's flicker to 1.3 times unfiltered sampling's, so it is
not done. A sun moving between fixed lights is shared between them: its
shadow fades from one light's direction to the next instead of moving.

References
----------
.. [1] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005 (the strong / weak split of the lighting).
.. [2] Q. Du, V. Faber, M. Gunzburger, "Centroidal Voronoi tessellations: applications and algorithms", SIAM Review
   41(4), 1999.
"""
from __future__ import annotations

import numpy as np

from ..errors import EnvlightsError
from ..colour import LUMINANCE
from ..lights import SPREAD_DEG, LightSet, accurate, fit_powers, fitting_normals, split_map, split_threshold
from ._powers import BlockCache, block_energies, scaled_to, soft_cell_powers

#: Key lights of a stable stream by default (none: every light fixed; see the module doc for what keys cost).
STABLE_KEYS = 0

#: Normals the powers are fitted on each frame: the correction has 9 terms; 128 normals fit it as well as
#: ``accurate``'s 512 do (flicker and error equal to 2 digits in ``envlights bench video``) at a quarter of the cost.
STABLE_FIT_NORMALS = 128

#: Degrees: the soft band about each cell's bisector over which a pixel's energy passes from one light to the next.
STABLE_WIDTH = 20.0


class StableLights:
    """Each frame's stable light set: ``keys`` tracked key lights first, then the fixed reference lights.

    Parameters
    ----------
    n : int
        Lights a frame.
    keys : int
        Key lights (0 to ``n - 1``; default :data:`STABLE_KEYS`).
    spread_deg : float
        Half-angle of the cones the key lights' strong part covers (default 3 degrees, as the strong / weak split).
    width : float
        Degrees: the soft band of the cells the powers are integrated over (:func:`cell_powers`; default
        :data:`STABLE_WIDTH`): a bright source moving between two fixed lights hands its power from one to the
        other over this band, instead of at the bisector.
    iterations : int, optional
        Lloyd iterations of a key-light frame (default: ``accurate``'s warm start, 3).
    fit : bool
        Fit the powers to the frame's irradiance on :data:`STABLE_FIT_NORMALS` normals, as
        ``accurate`` does (a smooth degree-2 correction of the cell powers, energy kept; default True): the
        irradiance error of a fixed set under a light that moved away from where the set was made halves.
    """

    def __init__(self, n: int, keys: int | None = None, spread_deg: float = SPREAD_DEG,
                 width: float = STABLE_WIDTH, iterations: int | None = None, fit: bool = True):
        self.n = int(n)
        k = min(STABLE_KEYS, self.n - 1) if keys is None else keys
        try:
            k_int = int(k)
        except (TypeError, ValueError):
            raise EnvlightsError(f"--keys {k!r}: must be an integer") from None
        if k_int != k or not 0 <= k_int < self.n:
            raise EnvlightsError(f"--keys {k}: must be an integer from 0 to {self.n - 1} (fewer than the lights)")
        if not 0 <= width <= 90:
            raise EnvlightsError(f"stable lights: cell band {width}: must be an angle from 0 to 90 degrees")
        if not spread_deg > 0:
            raise EnvlightsError(f"stable lights: spread {spread_deg}: must be a positive angle in degrees")
        self.keys, self.spread_deg, self.width, self.iterations = k_int, float(spread_deg), float(width), iterations
        self.fit = bool(fit)
        self._normals = fitting_normals(STABLE_FIT_NORMALS) if self.fit else None
        self.reference = None
        self._keys = None
        self._cos = None                   # (key, max(0, normals . blocks)) for the fit's target, per geometry
        self._blocks = BlockCache()        # the frames' pixel blocks, kept while the map geometry stays

    def _key_lights(self, envmap) -> np.ndarray:
        """Directions ``(keys, 3)`` of the key lights of this frame, warm-started from the last frame's."""
        tau = split_threshold(envmap, self.keys, self.spread_deg)
        strong, _ = split_map(envmap, tau)
        if not float(np.max(strong.total_rgb)) > 0:            # nothing above the threshold (a flat map)
            strong = envmap
        opts = {} if self.iterations is None else {"iterations": self.iterations}
        self._keys = accurate(strong, self.keys, init=self._keys, **opts)
        return self._keys.directions

    def _irradiance(self, envmap, centre, e_rgb) -> np.ndarray:
        """The frame's irradiance luminance on the fitting normals: the point rule over the pixel blocks the cells
        are made of, ``sum_b max(0, n . c_b) Y_b`` (the clamped cosines kept while the geometry stays)."""
        key = (envmap.projection, envmap.shape, envmap.rotation.tobytes())
        if self._cos is None or self._cos[0] != key:
            self._cos = (key, np.maximum(self._normals @ centre.T, 0.0).astype(np.float32))
        return (self._cos[1] @ (e_rgb @ LUMINANCE).astype(np.float32)).astype(np.float64)

    def __call__(self, envmap) -> LightSet:
        if self.reference is None:
            self.reference = accurate(envmap, self.n - self.keys).directions.copy()
        d = self.reference if not self.keys else np.concatenate([self._key_lights(envmap), self.reference])
        centre, e_rgb, block_sa = block_energies(envmap, cache=self._blocks)
        rgb, sa = soft_cell_powers(centre, e_rgb, block_sa, d, width=self.width)
        if self.fit:                       # one luminance correction, each light keeping its cell's colour
            rgb = fit_powers(d, rgb, envmap.total_rgb, self._normals, self._irradiance(envmap, centre, e_rgb))
        return LightSet(d, scaled_to(rgb, envmap.total_rgb), sa, envmap.total_rgb, "stable", envmap.name, None,
                        {"keys": self.keys, "spread_deg": self.spread_deg})
