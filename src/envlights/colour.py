"""Colour: the one luminance of envlights (Rec. 709), the one exposure and the one tone mapper for pictures.

Luminance is ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` (ITU-R BT.709, as ../shared/CONVENTIONS.md says); "equal
power" means equal Y. Pictures for looking at (PNG, MP4) are tone-mapped linear radiance, sRGB-encoded
(IEC 61966-2-1).

The renders' pictures (``envlights render`` / ``composite``, their MP4s, the browser viewer) all use

1. one **fixed exposure** in stops, ``EV``, applied as the factor ``2 ** EV`` to the linear radiance; by default
   :func:`default_exposure` of the map, ``EV = log2(0.18 / Y_med)`` with ``Y_med`` the solid-angle-weighted
   median of the map's Rec. 709 luminance (a mid-grey card lit like the median direction of the map lands on the
   photographic 18 % grey) -- the same for a plate, a render and a composite, and for every frame of a video;
2. the **ACES filmic curve** of Narkowicz (2015), :func:`aces_filmic`,
   ``f(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)`` clamped to [0, 1];
3. the sRGB transfer function (:func:`srgb_encode`).

:func:`tonemap` with ``curve='aces'`` and ``exposure = 2 ** EV`` is that chain; a shader must do exactly the same.

References
----------
K. Narkowicz, "ACES Filmic Tone Mapping Curve", 2015,
https://knarkowicz.wordpress.com/2016/01/06/aces-filmic-tone-mapping-curve/ .
IEC 61966-2-1:1999, the sRGB colour space.

Examples
--------
>>> from envlights.colour import luminance
>>> float(luminance([1.0, 1.0, 1.0]))
1.0
"""
from __future__ import annotations

import numpy as np

#: Rec. 709 luminance weights (CONVENTIONS.md): ``Y = 0.2126 R + 0.7152 G + 0.0722 B``.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

#: Tone curves of :func:`tonemap`.
CURVES = ("aces", "reinhard", "clip")

#: The grey a map's median luminance is exposed to (the photographic 18 % card) by :func:`default_exposure`.
MID_GREY = 0.18


def luminance(rgb) -> np.ndarray:
    """Rec. 709 luminance of ``(..., 3)`` linear RGB values (same units as the input), float64."""
    return np.asarray(rgb, dtype=np.float64) @ LUMINANCE


def srgb_encode(x) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) of linear values, clipped to [0, 1]."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def aces_filmic(x) -> np.ndarray:
    """The ACES filmic tone curve of Narkowicz (2015), clamped to [0, 1] (exposed linear values in, display-linear
    values out; :func:`srgb_encode` follows).

    ``f(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)``, applied to each channel; ``f(0) = 0``, it rises
    monotonically and reaches 1 at ``x = 7.24`` (the root of ``0.08 x^2 - 0.56 x - 0.14``; then clamped).

    References
    ----------
    K. Narkowicz, "ACES Filmic Tone Mapping Curve", 2015.

    Examples
    --------
    >>> aces_filmic([0.0, 0.18, 1.0, 100.0]).round(4)
    array([0.    , 0.2669, 0.8038, 1.    ])
    """
    x = np.maximum(np.asarray(x, dtype=np.float64), 0.0)
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def weighted_median(values, weights) -> float:
    """The smallest value ``v`` whose weight share ``sum(weights[values <= v]) / sum(weights)`` is at least 1/2
    (non-finite values and zero weights are ignored; nan when nothing is left)."""
    v = np.asarray(values, dtype=np.float64).ravel()
    w = np.broadcast_to(np.asarray(weights, dtype=np.float64), np.shape(values)).ravel()
    keep = np.isfinite(v) & (w > 0)
    v, w = v[keep], w[keep]
    if v.size == 0:
        return float("nan")
    order = np.argsort(v, kind="stable")
    cum = np.cumsum(w[order])
    return float(v[order][np.searchsorted(cum, 0.5 * cum[-1])])


def white_point() -> float:
    """The exposed linear value at which a picture's 8-bit pixel reaches 255: the ACES curve (:func:`aces_filmic`)
    then sRGB then rounding (:func:`to_uint8`) give 255 from ``f(x) >= c``, ``c`` the sRGB decoding of 254.5 / 255;
    ``x`` is the positive root of ``(2.51 - 2.43 c) x^2 + (0.03 - 0.59 c) x - 0.14 c = 0`` (6.377)."""
    e = 254.5 / 255.0
    c = ((e + 0.055) / 1.055) ** 2.4
    a, b, k = 2.51 - 2.43 * c, 0.03 - 0.59 * c, -0.14 * c
    return float((-b + np.sqrt(b * b - 4.0 * a * k)) / (2.0 * a))


def _power_and_directions(envmap):
    """The map as at most ~8192 blocks: each block's ``integral L dw`` (rgb) and its power-weighted direction."""
    if hasattr(envmap, "reduced") and hasattr(envmap, "directions"):
        small = envmap.reduced(8192)                # energy-conserving (EnvMap.reduced)
        power = np.asarray(small.rgb, np.float64) * np.asarray(small.solid_angles, np.float64)[..., None]
        return power.reshape(-1, 3), np.asarray(small.directions, np.float64).reshape(-1, 3)
    rgb = np.asarray(envmap, dtype=np.float64)
    h, w = rgb.shape[:2]
    t = np.linspace(0.0, np.pi, h + 1)
    theta = (np.arange(h) + 0.5) * np.pi / h
    phi = (np.arange(w) + 0.5) * 2.0 * np.pi / w
    d = np.stack([np.sin(theta)[:, None] * np.sin(phi), np.broadcast_to(np.cos(theta)[:, None], (h, w)),
                  -np.sin(theta)[:, None] * np.cos(phi)], axis=-1)
    power = rgb * ((np.cos(t[:-1]) - np.cos(t[1:])) * 2.0 * np.pi / w)[:, None, None]
    rows, cols = np.arange(0, h, -(-h // 64)), np.arange(0, w, -(-w // 128))
    block = np.add.reduceat(np.add.reduceat(power, rows, axis=0), cols, axis=1)
    y = power @ LUMINANCE + 1e-300
    dirs = np.add.reduceat(np.add.reduceat(d * y[..., None], rows, axis=0), cols, axis=1)
    dirs /= np.maximum(np.linalg.norm(dirs, axis=-1, keepdims=True), 1e-300)
    return block.reshape(-1, 3), dirs.reshape(-1, 3)


def white_exposure(envmap, normals: int = 1024) -> float:
    """The largest EV at which no white Lambertian surface lit by the map is clipped, in stops (inf for a black map).

    A surface of albedo 1 and normal n shows the radiance ``E(n) / pi``, ``E(n) = integral L(w) max(0, n . w) dw``
    per channel (the brightest a diffuse object can be under the map); ``EV = log2(x_w pi / max_n,c E_c(n))``,
    ``x_w`` the :func:`white_point`. The max is over ``normals`` Fibonacci directions (spaced ~0.11 rad; E is a
    cosine convolution, so it misses the true max by at most ~0.3 %) and the map reduced to ~8192 pixels
    (energy-conserving). What is brighter than any white surface -- the light sources themselves, a sun, a lamp
    -- still clips."""
    power, dirs = _power_and_directions(envmap)
    e = _largest_irradiance(_fibonacci(normals), dirs, np.maximum(power, 0.0))
    return float(np.log2(white_point() * np.pi / e)) if e > 0 else float("inf")


def _irradiance_rows(normals, d, p, rows: int = 128) -> np.ndarray:
    """``max_c sum_j max(0, n . d_j) P_jc`` for each normal, float32, ``rows`` normals at a time (a (rows, blocks)
    cosine matrix that stays in cache instead of one of (normals, blocks) doubles; float32's rounding, ~1e-7 of E,
    moves the EV by ~1e-7 stops). ``d`` (3, B) and ``p`` (B, 3) float32."""
    nf = np.asarray(normals, np.float32)
    out = np.zeros(len(nf))
    for s in range(0, len(nf), rows):
        cos = nf[s:s + rows] @ d
        np.maximum(cos, 0.0, out=cos)
        out[s:s + rows] = (cos @ p).max(axis=1, initial=0.0)
    return out


def _largest_irradiance(normals, dirs, power, cells: int = 64) -> float:
    """``max_n,c sum_j max(0, n . d_j) P_jc`` over ``normals``, evaluated only where it can be the largest.

    The normals are grouped by their nearest of ``cells`` Fibonacci centres ``c``; a cell's normals lie within the
    angle ``r`` of ``c``, so for each of them ``n . d <= cos(max(angle(c, d) - r, 0))`` and the cell's
    ``U = max_c sum_j cos(max(angle(c, d_j) - r, 0))^+ P_jc`` bounds its irradiance. The cells are evaluated
    exactly in decreasing ``U`` while ``U`` (widened by 1e-4 for float32 rounding) can still exceed the largest
    value found: the maximum over every normal, at the cost of the few cells facing the brightest light.
    """
    d = np.ascontiguousarray(np.asarray(dirs).T, np.float32)
    p = np.ascontiguousarray(power, np.float32)
    n = np.asarray(normals, np.float64)
    if len(n) < 4 * cells:
        return float(_irradiance_rows(n, d, p).max(initial=0.0))
    centres = _fibonacci(cells)
    near = n @ centres.T
    cell = np.argmax(near, axis=1)
    cos_r = np.ones(cells)
    np.minimum.at(cos_r, cell, near[np.arange(len(n)), cell])
    cos_r = np.clip(cos_r - 1e-6, -1.0, 1.0)                # the radius widened by a hair against rounding
    sin_r = np.sqrt(1.0 - cos_r * cos_r)
    cos_r, sin_r = (x[:, None].astype(np.float32) for x in (cos_r, sin_r))
    cos_t = (centres.astype(np.float32) @ d)
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    bound = np.where(cos_t >= cos_r, np.float32(1.0), cos_t * cos_r + sin_t * sin_r)
    upper = (np.maximum(bound, 0.0) @ p).max(axis=1) * (1.0 + 1e-4)
    order = np.argsort(-upper)
    best, k = 0.0, 0
    while k < cells and upper[order[k]] > best:
        take = order[k:k + 4]
        take = take[upper[take] > best]
        best = max(best, float(_irradiance_rows(n[np.isin(cell, take)], d, p).max(initial=0.0)))
        k += 4
    return best


def _fibonacci(m: int) -> np.ndarray:
    """``m`` unit vectors of the Fibonacci sphere, ``y`` from ``1 - 1/m`` to ``-1 + 1/m``."""
    k = np.arange(m) + 0.5
    z = 1.0 - 2.0 * k / m
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    a = np.pi * (3.0 - np.sqrt(5.0)) * k
    return np.stack([r * np.cos(a), z, r * np.sin(a)], axis=-1)


def default_exposure(envmap) -> float:
    """The default exposure of pictures of a map, in stops: ``EV = log2(0.18 / Y_med)``, at most
    :func:`white_exposure`.

    ``Y_med`` is the solid-angle-weighted median of the map's Rec. 709 luminance (:func:`weighted_median` of the
    pixels' luminance, each pixel weighted by its solid angle); the picture's linear radiance is multiplied by
    ``2 ** EV`` before the tone curve. A map whose median is 0 (more than half of the sphere black) takes the
    median of its lit (Y > 0) pixels instead; an all-black map gets ``EV = 0``. A map lit by a few bright
    sources over a dark surround (a studio: median 1e-3 of its lamps' irradiance) would be exposed so far up
    that every object it lights turns white: the EV is lowered to :func:`white_exposure`, where a white
    Lambertian surface facing the brightest light just reaches the tone curve's white, so only what is brighter
    than any lit surface (the sources seen directly) clips. Both depend on the map only.

    Parameters
    ----------
    envmap : EnvMap or ndarray
        An :class:`envlights.EnvMap` (its ``luminance`` and ``solid_angles``), or an ``(H, W, 3)`` lat-long image
        (CONVENTIONS.md: row i spans polar angles ``[i, i + 1] pi / H``, solid angle proportional to
        ``cos(theta_i) - cos(theta_{i+1})``).

    Returns
    -------
    float
        EV (stops); ``scale = 2 ** EV``.

    Examples
    --------
    >>> import numpy as np
    >>> default_exposure(np.full((8, 16, 3), 0.72))
    -2.0
    """
    return float(min(median_exposure(envmap), white_exposure(envmap)))


def median_exposure(envmap) -> float:
    """``log2(0.18 / Y_med)`` of :func:`default_exposure`, without its white limit."""
    if hasattr(envmap, "luminance") and hasattr(envmap, "solid_angles"):
        y, sa = np.asarray(envmap.luminance), np.asarray(envmap.solid_angles)
    else:
        rgb = np.asarray(envmap, dtype=np.float64)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"expected an EnvMap or an (H, W, 3) lat-long image, got shape {rgb.shape}")
        h = rgb.shape[0]
        t = np.linspace(0.0, np.pi, h + 1)
        y, sa = luminance(rgb), (np.cos(t[:-1]) - np.cos(t[1:]))[:, None]
    med = weighted_median(y, sa)
    if not med > 0:
        lit = np.asarray(y) > 0
        med = weighted_median(np.asarray(y)[lit], np.broadcast_to(sa, np.shape(y))[lit]) if lit.any() else 0.0
    return float(np.log2(MID_GREY / med)) if med > 0 else 0.0


def tonemap(rgb, exposure: float | None = None, curve: str = "reinhard") -> np.ndarray:
    """Linear radiance ``(..., 3)`` to sRGB-encoded values in [0, 1], for looking at.

    Parameters
    ----------
    rgb : array (..., 3)
        Linear radiance.
    exposure : float, optional
        Factor applied first. Default: one over the 99th percentile of the positive luminances, so that the
        bright part of a map sits near 1.
    curve : {'reinhard', 'aces', 'clip'}
        ``'aces'``: :func:`aces_filmic` of the exposed value (the renders' pictures, with ``exposure = 2 ** EV``);
        ``'reinhard'``: ``x / (1 + x)`` of four times the exposed value (maps, where the sun must stay visible);
        ``'clip'``: the exposed value clipped to [0, 1] (renders compared side by side at one exposure).

    Returns
    -------
    ndarray, float64, same shape
        sRGB-encoded values in [0, 1]; :func:`to_uint8` makes 8-bit pixels of them.

    Examples
    --------
    >>> tonemap([[0.0, 0.5, 2.0]], exposure=1.0, curve="clip").round(3)
    array([[0.   , 0.735, 1.   ]])
    """
    if curve not in CURVES:
        raise ValueError(f"unknown tone curve {curve!r} (expected one of {', '.join(CURVES)})")
    rgb = np.asarray(rgb, dtype=np.float64)
    if exposure is None:
        y = luminance(rgb)
        p = np.percentile(y[y > 0], 99) if np.any(y > 0) else 1.0
        exposure = 1.0 / max(p, 1e-12)
    x = rgb * exposure
    if curve == "aces":
        return srgb_encode(aces_filmic(x))
    if curve == "reinhard":
        x = 4.0 * x
        x = x / (1.0 + x)
    return srgb_encode(x)


def to_uint8(srgb) -> np.ndarray:
    """sRGB values in [0, 1] to 8-bit pixels (rounded)."""
    return np.round(np.clip(np.asarray(srgb, dtype=np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)
