"""The tone map and exposure of ``envlights render``'s pictures, as the page applies them.

- exposure: a scale ``2 ** EV`` with, by default, ``EV = log2(0.18 / Y_med)``: ``Y_med`` the solid-angle-weighted
  median luminance (Rec. 709) of the frame's map, so that the map's median radiance lands on 18 % grey;
- the curve: the ACES filmic fit of Narkowicz (2015), ``f(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)``
  clamped to [0, 1], then the sRGB OETF (IEC 61966-2-1).

The page's GLSL (``static/app.js``, ``TONEMAP``) is the same formula; :func:`tonemap_aces` is what the server
applies to the plate it sends as JPEG. Local to the server until the colour module carries the same
(``default_exposure`` and the ACES curve in :mod:`envlights.colour`).

References
----------
.. [1] K. Narkowicz, "ACES Filmic Tone Mapping Curve", 2015 (blog post; the fit of the ACES reference rendering
   transform + output device transform used by real-time engines).
"""
from __future__ import annotations

import numpy as np

from ..colour import srgb_encode


def weighted_median(values, weights) -> float:
    """The weighted median of ``values`` (the value where the cumulative weight reaches half); 0 for no weight."""
    v = np.asarray(values, np.float64).ravel()
    w = np.asarray(weights, np.float64).ravel()
    total = float(w.sum())
    if not total > 0:
        return 0.0
    order = np.argsort(v, kind="stable")
    k = int(np.searchsorted(np.cumsum(w[order]), 0.5 * total))
    return float(v[order[min(k, len(v) - 1)]])


def default_ev(envmap) -> float:
    """The exposure of ``envlights render`` and ``composite`` for a map, in stops:
    :func:`envlights.colour.default_exposure` (``log2(0.18 / Y_med)``, at most the EV at which a white diffuse
    surface facing the brightest light just reaches white; 0 for a black map)."""
    from ..colour import default_exposure

    total = float(envmap.total_luminance)
    return default_exposure(envmap) if total > 0 and np.isfinite(total) else 0.0   # a black frame: EV 0


def aces(x) -> np.ndarray:
    """Narkowicz's ACES fit on linear values, clamped to [0, 1]."""
    x = np.maximum(np.asarray(x, np.float64), 0.0)
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def tonemap_aces(rgb, ev: float) -> np.ndarray:
    """Linear RGB to display sRGB in [0, 1]: scale ``2 ** ev``, ACES fit, sRGB OETF."""
    return srgb_encode(aces(np.asarray(rgb, np.float64) * 2.0 ** float(ev)))



def aces_inverse(display) -> np.ndarray:
    """Display sRGB values in [0, 1] back to exposed linear values (the inverse of :func:`tonemap_aces` at EV 0):
    the sRGB EOTF, then ``aces(x) = y`` solved for ``x``, ``(2.51 - 2.43 y) x^2 + (0.03 - 0.59 y) x - 0.14 y = 0``
    (the fit reaches 1 at ``x = 7.24``, so every display value has one). The page's shadow catcher darkens the
    plate in this linear space (``static/ground.js``, ``UNTONEMAP``)."""
    v = np.clip(np.asarray(display, np.float64), 0.0, 1.0)
    y = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)        # the sRGB EOTF
    a, b, c = 2.51 - 2.43 * y, 0.03 - 0.59 * y, -0.14 * y
    return (-b + np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
