"""Stable lights for video: directions fixed on a reference set, powers re-estimated every frame, a few key lights.

One of the designs issue 8 lists: most lights never move, so their shadows cannot flicker by motion and the
shadow maps of static geometry stay valid from frame to frame; only their powers follow the map. A few *key
lights* follow the concentrated light (a sun, a lamp) the fixed set cannot place:

* the **reference set**: the first frame's :func:`~envlights.lights.accurate` lights, ``n - keys`` of them,
  whose directions are kept for the whole stream;
* the **key lights**: ``keys`` lights of the map's *strong part* (what every pixel holds above the radiance
  ``tau`` at which the brighter pixels cover ``keys`` cones of ``spread_deg``, as
  :func:`envlights.lights.strong_weak` splits a map), made by ``accurate`` warm-started from the previous frame
  (3 Lloyd iterations: light k of this frame is light k of the last, moved a little);
* **powers**: every light's soft Voronoi cell of the whole map (:func:`~envlights.temporal.cell_powers`), so each
  set carries the map's energy exactly and a lamp switching on reaches the lights at once.

Measured with ``envlights bench video`` (n = 64, 8 key lights, no filter; docs/guide/temporal.md): a third of
median cut's flicker on the lamp, 0.7 of unfiltered sampling on a turn with light moves p99 under 1 degree, the
smallest mean error of the streams, but twice the flicker of unfiltered sampling under a bright moving light (8
key lights carry it in larger steps than the 32 equal-power lights of progressive sampling), and about 12 ms a
frame on 256 x 128 (the warm-started Lloyd on the strong part). Not the default for those two reasons.

References
----------
.. [1] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005 (the strong / weak split of the lighting).
"""
from __future__ import annotations

import numpy as np

from ..errors import EnvlightsError
from ..lights import LightSet, accurate
from ..lights._fit import FIT_NORMALS, fit_powers, fitting_normals
from ..lights._mapint import map_irradiance
from ..lights._split import SPREAD_DEG, split_map, split_threshold
from ._powers import cell_powers

#: Key lights of a stable stream by default (none: every light fixed; see the module doc for what keys cost).
STABLE_KEYS = 0

#: Degrees: the soft band about each cell's bisector over which a pixel's energy passes from one light to the next.
STABLE_WIDTH = 12.0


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
        Fit the powers to the frame's irradiance on :data:`~envlights.lights._fit.FIT_NORMALS` normals, as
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
        self._normals = fitting_normals(FIT_NORMALS) if self.fit else None
        self.reference = None
        self._keys = None

    def _key_lights(self, envmap) -> np.ndarray:
        """Directions ``(keys, 3)`` of the key lights of this frame, warm-started from the last frame's."""
        tau = split_threshold(envmap, self.keys, self.spread_deg)
        strong, _ = split_map(envmap, tau)
        if not float(np.max(strong.total_rgb)) > 0:            # nothing above the threshold (a flat map)
            strong = envmap
        opts = {} if self.iterations is None else {"iterations": self.iterations}
        self._keys = accurate(strong, self.keys, init=self._keys, **opts)
        return self._keys.directions

    def __call__(self, envmap) -> LightSet:
        if self.reference is None:
            self.reference = accurate(envmap, self.n - self.keys).directions.copy()
        d = self.reference if not self.keys else np.concatenate([self._key_lights(envmap), self.reference])
        rgb, sa = cell_powers(envmap, d, width=self.width)
        if self.fit:                       # one luminance correction, each light keeping its cell's colour
            rgb = fit_powers(d, rgb, envmap.total_rgb, self._normals,
                             map_irradiance(envmap, self._normals, lum=True))
        rgb *= np.where(rgb.sum(axis=0) > 0, envmap.total_rgb / np.where(rgb.sum(axis=0) > 0, rgb.sum(axis=0),
                                                                          1.0), 0.0)
        return LightSet(d, rgb, sa, envmap.total_rgb, "stable", envmap.name, None,
                        {"keys": self.keys, "spread_deg": self.spread_deg})
