"""Strong and weak lights: shadow-mapped lights for the concentrated lighting, many faint ones for the rest.

The seed system [1]_ lights glossy surfaces with two sets: a few high-intensity sources (72, each with a shadow
map) and many low-intensity ones (5000, no shadows) that carry the rest of the lighting and the fine detail a
narrow glossy lobe picks up. Here the map is split pixel by pixel at a radiance threshold ``tau``:

* the *strong* part is what every pixel holds above it, ``L_s = L max(0, Y - tau) / Y`` (Y the pixel's Rec. 709
  luminance; colour kept), made into ``n_strong`` lights by :func:`~envlights.lights.accurate` (few lights, small
  error);
* the *weak* part is the rest, ``L_w = L - L_s`` (nowhere brighter than ``tau``), made into ``n_weak``
  equal-power lights by :func:`~envlights.lights.progressive`.

``L_s + L_w = L`` for every pixel and each set sums to its part's ``integral L dw``, so the strong and weak lights
together carry the map's energy. ``tau`` is the radiance at which the pixels brighter than it cover the solid
angle of ``n_strong`` cones of half-angle ``spread_deg`` (default 3 degrees): the strong lights then stand for
compact, bright regions -- suns, lamps, windows -- that deserve sharp shadows, whatever the map's overall
brightness. Measured on ../shared/data/hdri with 72 + 5000 lights, the Phong s = 128 error is 0.05 to 0.25 of
that of the 72 best (``accurate``) lights of the whole map (``envlights bench quality``; docs/readme/lights.md).

References
----------
.. [1] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import EnvlightsError, EnvlightsWarning
from ..sphere import fibonacci_sphere
from ._accurate import accurate
from ._lightset import LightSet
from ._progressive import progressive

#: Half-angle (degrees) of the cone each strong light stands for when the threshold is chosen.
SPREAD_DEG = 3.0


def split_threshold(envmap, n_strong: int, spread_deg: float = SPREAD_DEG) -> float:
    """The radiance ``tau`` (luminance) above which the map's pixels cover ``n_strong`` cones of ``spread_deg``.

    The brightest pixels are taken until they cover that solid angle (at least one pixel, so that a map whose
    pixels are wider than the cones -- a small map with a sun in one pixel -- still gives its sun to the strong
    lights); ``tau`` is the luminance of the brightest pixel dimmer than all of them (so that pixels as bright as
    the last one taken, a sun of several equal pixels, are all above it). Where the lit pixels cover less than the
    cones (a map lit by a few pixels over black) ``tau`` is 0: the whole map is strong. Where no pixel is dimmer
    (a flat map) ``tau`` is the map's one level: nothing is above it.
    """
    omega = n_strong * 2.0 * math.pi * (1.0 - math.cos(math.radians(spread_deg)))
    y = envmap.luminance.ravel()
    sa = envmap.solid_angles.ravel()
    order = np.argsort(-y, kind="stable")
    covered = np.cumsum(sa[order])
    values = y[order]                                           # descending
    last = values[min(int(np.searchsorted(covered, omega)), len(values) - 1)]
    dimmer = int(np.searchsorted(-values, -last, side="right"))   # the first pixel below the last one taken
    return float(values[dimmer] if dimmer < len(values) else last)


def split_map(envmap, tau: float):
    """The map's strong and weak parts at the threshold ``tau``: two maps of the same geometry, summing to it."""
    y = envmap.luminance
    # the weak part first, L tau / Y: as 1 - (Y - tau) / Y it would lose the digits of tau / Y to cancellation
    # (a 1e5 sun over a sky of 1 kept its weak part to 1e-2 of tau in float32); L_s = L - L_w >= 0 since tau / Y < 1
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(y > tau, np.float32(tau) / y, np.float32(1.0)).astype(np.float32)
    weak_rgb = envmap.rgb * g[..., None]
    return envmap.with_rgb(envmap.rgb - weak_rgb), envmap.with_rgb(weak_rgb)


def strong_lights(strong_map, n_strong: int) -> LightSet:
    """``accurate`` lights of a map's strong part (:func:`split_map`); where the part is empty (a flat map: no
    pixel above the threshold) ``n_strong`` lights without power, with a warning."""
    if not np.max(strong_map.total_rgb) > 0:
        warnings.warn(f"{strong_map.name}: no pixel is brighter than the others; the strong lights carry no power",
                      EnvlightsWarning, stacklevel=3)
        return LightSet(np.tile([[0.0, 1.0, 0.0]], (int(n_strong), 1)), np.zeros((int(n_strong), 3)),
                        np.zeros(int(n_strong)))
    return accurate(strong_map, int(n_strong))


def strong_weak(envmap, n_strong: int = 72, n_weak: int = 5000, spread_deg: float = SPREAD_DEG,
                sequence: str = "halton") -> LightSet:
    """``n_strong`` strong lights and ``n_weak`` weak ones, strong first (module doc).

    Parameters
    ----------
    envmap : EnvMap
    n_strong, n_weak : int
        Numbers of strong (shadow-mapped) and weak lights, 1 or more each.
    spread_deg : float
        Half-angle of the cone each strong light stands for when choosing the threshold (degrees, > 0).
    sequence : str
        The weak lights' progressive sequence.

    Returns
    -------
    LightSet
        ``strong`` marks the first ``n_strong`` lights; ``extra['split']`` holds ``tau``, the strong part's
        share of the luminance and the counts. The lights sum to the map's ``total_rgb`` (to float32 rounding
        of the two parts).
    """
    for name, v in (("--strong", n_strong), ("--weak", n_weak)):
        if int(v) != v or v < 1:
            raise EnvlightsError(f"{name} {v}: must be a positive integer")
    if not (math.isfinite(spread_deg) and 0.0 < spread_deg <= 90.0):
        raise EnvlightsError(f"spread {spread_deg}: must be in (0, 90] degrees")
    tau = split_threshold(envmap, int(n_strong), spread_deg)
    strong_map, weak_map = split_map(envmap, tau)
    share = float(strong_map.total_luminance / envmap.total_luminance)
    s = strong_lights(strong_map, int(n_strong))
    if not np.max(weak_map.total_rgb) > 0:     # a map lit by a few pixels over black: all of it is strong
        warnings.warn(f"{envmap.name}: the map's light lies in fewer pixels than the {int(n_strong)} strong lights "
                      "cover; the weak lights carry no power", EnvlightsWarning, stacklevel=2)
        w = LightSet(fibonacci_sphere(int(n_weak)), np.zeros((int(n_weak), 3)), np.zeros(int(n_weak)))
    else:
        w = progressive(weak_map, int(n_weak), sequence=sequence)
    sa_w = w.solid_angle if w.solid_angle is not None else np.zeros(len(w))
    sa_s = s.solid_angle if s.solid_angle is not None else np.zeros(len(s))
    return LightSet(np.vstack([s.directions, w.directions]), np.vstack([s.rgb, w.rgb]), np.concatenate([sa_s, sa_w]),
                    envmap.total_rgb, method="strong-weak", source=envmap.name,
                    extra={"split": {"tau": tau, "strong_share": share, "strong": int(n_strong),
                                     "weak": int(n_weak), "spread_deg": float(spread_deg),
                                     "strong_method": "accurate", "weak_method": "progressive"}},
                    strong=np.arange(int(n_strong) + int(n_weak)) < int(n_strong))
