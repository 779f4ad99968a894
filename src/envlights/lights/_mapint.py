"""Integrals of a map that the light fitting and the angular cuts need: irradiance on normals, energy in caps.

For a lat-long map both are sums over *row arcs*: on the row of colatitude ``theta`` the pixels whose centre
direction ``d`` satisfies ``a . d >= c`` (a normal's upper hemisphere: ``c = 0``; a cap of half-angle ``beta``
about the axis ``a``: ``c = cos(beta)``) form one circular run of columns, because
``a . d = a_y cos(theta) + rho sin(theta) cos(phi - phi_a)`` with ``rho = |(a_x, a_z)|`` and ``phi_a`` the azimuth
of ``a`` (../shared/CONVENTIONS.md: ``d = (sin theta sin phi, cos theta, -sin theta cos phi)``). Prefix sums
along every row of ``L``, ``L cos(phi)`` and ``L sin(phi)`` then give each row's share in ``O(1)``: a cap costs
``O(rows)`` and a normal's irradiance ``O(rows)``, against ``O(pixels)`` for a sum over pixels.

* :func:`cap_energy` -- ``sum_{p : a . d_p >= cos(beta)} L_p omega_p`` exactly (pixels counted by their centre
  direction, the same membership a test by brute force over pixels uses), for any projection (other projections
  and rotated maps are summed over pixels, in chunks).
* :func:`map_irradiance` -- ``E(n) = integral L max(0, n . w) dw`` with each pixel above the horizon (by its
  centre) contributing its exact first moment ``L_p n . integral_p w dw``; only the kink at the horizon is
  approximated (a pixel is in or out by its centre), measured at 3e-6 to 4e-6 relative RMS against
  :func:`envlights.metrics.exact_irradiance` on the 1024 x 512 maps of ../shared/data/hdri (4e-4 at 128 x 64: the
  error grows with the pixels' size). Other projections use the pixel point rule (each pixel's centre
  direction), whole blocks of pixels above or below a horizon by their first moments
  (:mod:`envlights.lights._mapint_blocks`): 3e-6 relative RMS on a 1920 x 960 dual fish-eye frame, where the
  point rule over the blocks at their luminance centroids (before) erred by 1.7e-4.

Both loops over (axis or normal) x row are compiled with numba: they are what the angular cuts and the light
fitting spend their time on.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


#: Directions per chunk of the brute-force cap sums (projections other than unrotated lat-long).
_CHUNK = 1 << 16


@njit(cache=True)
def _prefix_kernel(values, cos_phi, sin_phi, moments):
    h, w, nc = values.shape
    pre = np.zeros((h, w + 1, 3 * nc if moments else nc))
    for i in range(h):
        for j in range(w):
            for c in range(nc):
                v = np.float64(values[i, j, c])
                pre[i, j + 1, c] = pre[i, j, c] + v
                if moments:
                    pre[i, j + 1, nc + c] = pre[i, j, nc + c] + v * cos_phi[j]
                    pre[i, j + 1, 2 * nc + c] = pre[i, j, 2 * nc + c] + v * sin_phi[j]
    return pre


def _row_prefix(envmap, moments: bool, lum: bool = False):
    """Per-row prefix sums ``(H, W + 1, C or 3 C)`` of ``L`` (and ``L cos phi``, ``L sin phi``), cached on the map;
    ``C`` = 3 (rgb) or 1 (``lum``: the luminance)."""
    cache = envmap.__dict__.setdefault("_mapint_cache", {})
    if (moments, lum) not in cache:
        w = envmap.shape[1]
        phi = 2.0 * np.pi * (np.arange(w) + 0.5) / w
        values = envmap.luminance[..., None] if lum else envmap.rgb
        cache[(moments, lum)] = _prefix_kernel(np.ascontiguousarray(values), np.cos(phi), np.sin(phi), moments)
    return cache[(moments, lum)]


@njit(cache=True, inline="always")
def _run(ax, ay, az, cos_min, ct, st, w):
    """Columns ``[lo, lo + count)`` (wrapping, lo in [0, W)) of the row at colatitude ``theta`` (``ct, st`` its
    cosine and sine) whose pixel centres ``d`` have ``a . d >= cos_min``."""
    a = ay * ct
    b = math.hypot(ax, az) * st
    if b <= 0.0:
        return 0, (w if a >= cos_min else 0)
    q = (cos_min - a) / b                          # cos(phi - phi_a) >= q
    if q <= -1.0:
        return 0, w
    if q > 1.0:
        return 0, 0
    half = math.acos(q)
    phi_a = math.atan2(ax, -az)
    scale = w / (2.0 * math.pi)
    lo = math.ceil((phi_a - half) * scale - 0.5)
    hi = math.floor((phi_a + half) * scale - 0.5)
    count = min(max(int(hi - lo) + 1, 0), w)
    return int(lo) % w, count


@njit(cache=True, inline="always")
def _run_sum(pre, i, lo, count, c):
    """Sum over the wrapped run of row ``i`` from its prefix sums ``pre[i]`` (``pre[i, 0] = 0``), channel c."""
    w = pre.shape[1] - 1
    end = lo + count
    if end <= w:
        return pre[i, end, c] - pre[i, lo, c]
    return pre[i, w, c] - pre[i, lo, c] + pre[i, end - w, c]


@njit(cache=True)
def _cap_kernel(axes, cos_min, pre, ct, st, omega):
    k_caps = axes.shape[0]
    h = pre.shape[0]
    w = pre.shape[1] - 1
    out = np.zeros((k_caps, 3))
    for k in range(k_caps):
        for i in range(h):
            lo, count = _run(axes[k, 0], axes[k, 1], axes[k, 2], cos_min[k], ct[i], st[i], w)
            if count == 0:
                continue
            for c in range(3):
                out[k, c] += omega[i] * _run_sum(pre, i, lo, count, c)
    return out


@njit(cache=True)
def _irradiance_kernel(normals, pre, ct, st, cy, cs):
    m = normals.shape[0]
    h = pre.shape[0]
    w = pre.shape[1] - 1
    nc = pre.shape[2] // 3
    out = np.zeros((m, nc))
    rho = np.empty(m)
    cp = np.empty(m)
    sp = np.empty(m)
    for k in range(m):
        rho[k] = math.hypot(normals[k, 0], normals[k, 2])
        phi_n = math.atan2(normals[k, 0], -normals[k, 2])
        cp[k], sp[k] = math.cos(phi_n), math.sin(phi_n)
    for i in range(h):                            # rows outside: one row's prefix sums stay in the cache
        for k in range(m):
            nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
            lo, count = _run(nx, ny, nz, 0.0, ct[i], st[i], w)
            if count == 0:
                continue
            # n . m_p = n_y cy + rho cs cos(phi_p - phi_n), over the run's L, L cos phi, L sin phi
            for c in range(nc):
                out[k, c] += (ny * cy[i] * _run_sum(pre, i, lo, count, c)
                              + rho[k] * cs[i] * (cp[k] * _run_sum(pre, i, lo, count, nc + c)
                                                  + sp[k] * _run_sum(pre, i, lo, count, 2 * nc + c)))
    return out


@njit(cache=True, inline="always")
def _acos_fast(x):
    """``acos(x)`` to 2e-8 rad (Abramowitz and Stegun 4.4.46), for the inner rings' boundaries."""
    ax = abs(x)
    p = -0.0012624911
    p = p * ax + 0.0066700901
    p = p * ax - 0.0170881256
    p = p * ax + 0.0308918810
    p = p * ax - 0.0501743046
    p = p * ax + 0.0889789874
    p = p * ax - 0.2145988016
    p = p * ax + 1.5707963050
    r = math.sqrt(1.0 - ax) * p
    return r if x >= 0.0 else math.pi - r


@njit(cache=True)
def _nested_cap_kernel(axes, cos_min, pre, ct, st, omega):
    """``out[k, q]``: ``sum omega L`` over the pixels inside cap ``(axes[k], cos_min[k, q])``; the caps of an
    axis nested (``cos_min[k]`` decreasing with q), so a row that misses a cap misses the caps inside it. The
    outermost cap's boundary is found with ``acos`` (exact), the inner ones' with :func:`_acos_fast`."""
    k_caps, nq = cos_min.shape
    h = pre.shape[0]
    w = pre.shape[1] - 1
    scale = w / (2.0 * math.pi)
    out = np.zeros((k_caps, nq, 3))
    rho = np.empty(k_caps)
    phi_a = np.empty(k_caps)
    for k in range(k_caps):
        rho[k] = math.hypot(axes[k, 0], axes[k, 2])
        phi_a[k] = math.atan2(axes[k, 0], -axes[k, 2])
    pa = phi_a * scale - 0.5                      # pixel-column units
    for i in range(h):                            # rows outside: one row's prefix sums stay in the cache
        row = pre[i]
        om = omega[i]
        tot0, tot1, tot2 = row[w, 0], row[w, 1], row[w, 2]
        for k in range(k_caps):
            a = axes[k, 1] * ct[i]
            b = rho[k] * st[i]
            inv_b = 1.0 / b if b > 0.0 else 0.0
            for q in range(nq - 1, -1, -1):
                cm = cos_min[k, q]
                if b <= 0.0:
                    if a < cm:
                        break
                    s0, s1, s2 = tot0, tot1, tot2
                else:
                    x = (cm - a) * inv_b
                    if x > 1.0:
                        break                     # this cap and the ones inside it miss the row
                    if x <= -1.0:
                        s0, s1, s2 = tot0, tot1, tot2
                    else:
                        half = (math.acos(x) if q == nq - 1 else _acos_fast(x)) * scale
                        lo_f = math.ceil(pa[k] - half)
                        count = min(int(math.floor(pa[k] + half) - lo_f) + 1, w)
                        if count <= 0:
                            break
                        lo = int(lo_f) % w
                        end = lo + count
                        if end <= w:
                            s0 = row[end, 0] - row[lo, 0]
                            s1 = row[end, 1] - row[lo, 1]
                            s2 = row[end, 2] - row[lo, 2]
                        else:
                            end -= w
                            s0 = tot0 - row[lo, 0] + row[end, 0]
                            s1 = tot1 - row[lo, 1] + row[end, 1]
                            s2 = tot2 - row[lo, 2] + row[end, 2]
                out[k, q, 0] += om * s0
                out[k, q, 1] += om * s1
                out[k, q, 2] += om * s2
    return out


def _row_trig(h):
    theta = np.pi * (np.arange(h) + 0.5) / h
    return np.cos(theta), np.sin(theta)


def cap_energy(envmap, axes, half_angle) -> np.ndarray:
    """The map's ``integral L dw`` over spherical caps, pixels counted by their centre direction.

    Parameters
    ----------
    envmap : EnvMap
    axes : array (K, 3)
        Unit cap axes, world frame.
    half_angle : array (K,) or float
        Half-angles (radians); a cap is ``{w : a . w >= cos(half_angle)}``.

    Returns
    -------
    ndarray (K, 3)
        ``sum_{p in cap} L_p omega_p`` per channel (map pixel units x sr), float64.
    """
    envmap = envmap.working          # a big map: its energy-exact working reduction, in bounded memory
    axes = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    cos_min = np.broadcast_to(np.cos(np.asarray(half_angle, dtype=np.float64)), (len(axes),)).copy()
    h, w = envmap.shape
    if envmap.is_latlong:
        ct, st = _row_trig(h)
        return _cap_kernel(np.ascontiguousarray(axes @ envmap.rotation), cos_min, _row_prefix(envmap, False),
                           ct, st, np.ascontiguousarray(envmap.solid_angles[:, 0], dtype=np.float64))
    d = envmap.directions.reshape(-1, 3)
    e = envmap.rgb.reshape(-1, 3).astype(np.float64) * envmap.solid_angles.reshape(-1, 1)
    lit = np.flatnonzero(np.any(e > 0, axis=1))
    d, e = d[lit], e[lit]
    out = np.zeros((len(axes), 3))
    for s in range(0, len(d), _CHUNK):
        inside = (d[s:s + _CHUNK] @ axes.T) >= cos_min[None, :]
        out += inside.T.astype(np.float64) @ e[s:s + _CHUNK]
    return out


def nested_cap_energy(envmap, axes, half_angles) -> np.ndarray:
    """The map's ``integral L dw`` over nested caps ``(axes[k], half_angles[k, q])``, ``(K, Q, 3)``.

    ``half_angles[k]`` must increase with q. Exact as :func:`cap_energy` (pixels counted by their centre); for a
    lat-long map one pass over the rows serves all of an axis's caps.
    """
    envmap = envmap.working
    axes = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    half_angles = np.asarray(half_angles, dtype=np.float64).reshape(len(axes), -1)
    nq = half_angles.shape[1]
    if not envmap.is_latlong:
        return cap_energy(envmap, np.repeat(axes, nq, axis=0), half_angles.ravel()).reshape(len(axes), nq, 3)
    h, w = envmap.shape
    ct, st = _row_trig(h)
    return _nested_cap_kernel(np.ascontiguousarray(axes @ envmap.rotation), np.cos(half_angles),
                              _row_prefix(envmap, False), ct, st,
                              np.ascontiguousarray(envmap.solid_angles[:, 0], dtype=np.float64))


def map_irradiance(envmap, normals, lum: bool = False) -> np.ndarray:
    """Irradiance ``E(n) = integral L max(0, n . w) dw`` of the map for unit normals ``(m, 3)``; returns ``(m, 3)``
    (rgb) or, with ``lum``, ``(m,)`` (its Rec. 709 luminance, a third of the work).

    Every pixel whose centre is above the horizon of ``n`` gives its exact first moment ``L_p n . m_p``
    (per row: ``m_p`` has ``y`` part ``dphi integral sin(t) cos(t) dt`` and horizontal part
    ``dphi integral sin(t)^2 dt`` times ``sinc(dphi / 2)`` towards the pixel's azimuth); the pixels the horizon
    cuts are in or out by their centre (see the module note for the accuracy). A big map is integrated through
    its energy-exact working reduction (:attr:`EnvMap.working`), in bounded memory.
    """
    envmap = envmap.working
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if not envmap.is_latlong:                       # the pixel point rule, a block of pixels at a time
        from ._mapint_blocks import block_point_rule

        out = block_point_rule(envmap, normals, lum)
        return out[:, 0] if lum else out
    h, w = envmap.shape
    nimg = normals @ envmap.rotation
    pre = _row_prefix(envmap, True, lum)
    t0 = np.pi * np.arange(h) / h
    t1 = np.pi * (np.arange(h) + 1) / h
    dphi = 2.0 * np.pi / w
    cy = dphi * 0.5 * (np.sin(t1) ** 2 - np.sin(t0) ** 2)              # dphi integral sin cos dtheta
    cs = dphi * (0.5 * (t1 - t0) - 0.25 * (np.sin(2 * t1) - np.sin(2 * t0)))  # dphi integral sin^2 dtheta
    cs = cs * (np.sin(0.5 * dphi) / (0.5 * dphi))
    ct, st = _row_trig(h)
    out = _irradiance_kernel(np.ascontiguousarray(nimg), pre, ct, st, cy, cs)
    return out[:, 0] if lum else out
