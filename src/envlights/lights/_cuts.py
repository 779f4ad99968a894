"""Angular cuts: the light list of every surface normal, drawn from one progressive pool (Havran et al. 2005).

A surface with normal ``n`` sees only the lights above its horizon. The seed system [1]_ draws one progressive
pool of P equal-power lights and, since a progressive sequence stays progressive inside any sub-domain, uses the
first lights of the pool that fall inside an *angular cut* -- here a spherical cap about an axis -- as the light
set of every normal that the cut serves; a look-up table gives each normal its cut.

Geometry (map-independent, cached per number of cuts and table size):

* ``K`` cut axes, :func:`~envlights.sphere.fibonacci_sphere` ``(K)`` (well spread: neighbours 3.1 / sqrt(K) to
  3.5 / sqrt(K) rad apart).
* The look-up table: an ``R x R`` texture over the equal-area octahedral square (Clarberg 2008,
  :func:`~envlights.sphere.square_to_sphere`; the same map as the sampling domain: texel ``(i, j)`` covers
  ``u in [j, j + 1) / R``, ``v in [i, i + 1) / R``). Texel ``(i, j)`` holds the index of the cut whose axis is
  nearest its centre direction. A shader reads the texel of ``sphere_to_square(n)`` with nearest filtering.
* Cut ``c`` *serves* every normal whose texel holds ``c``. Its served radius ``alpha_c`` is the largest angle
  between its axis and a point of one of its texels: ``max (angle(axis, texel centre) + texel radius)``, the
  texel radius measured on 9 points of each texel edge. A normal ``n`` it serves is within ``alpha_c`` of the
  axis, so every direction ``w`` of n's hemisphere (``n . w >= 0``: within 90 degrees of n) is within
  ``90 deg + alpha_c`` of the axis. The cut is therefore the cap of half-angle
  ``beta_c = 90 deg + alpha_c + margin`` about its axis: it covers the hemisphere of every normal it serves.

Per map: the pool is :func:`~envlights.lights.progressive` (P lights); cut c's list is the first ``m`` pool
lights inside its cap, in pool order. Their powers are rescaled so that the list carries exactly the map's
energy inside the cap (:func:`~envlights.lights._mapint.nested_cap_energy`: the pixels whose centre lies in
the cap). The seed rescales the whole list by one factor; here the cap is cut into ``rings`` (default 8) rings
of equal solid angle about the axis and each ring's lights are scaled, per channel, to the map's energy in that
ring (a ring without lights hands its energy to the nearest ring with some), so the list also carries the right
energy at each distance from the axis. With m = 64 this cuts the irradiance error of the lists to 0.21 - 0.54 of
the global 64-light progressive set's on the eight maps of ../shared/data/hdri, against 0.54 - 1.06 with one
factor a cut (docs/readme/lights.md). A light's solid angle is its pool solid angle times ``P / (J + 1)`` with J
the pool index of the cut's last light: the first J + 1 pool lights restricted to the cap are an equal-power set
of J + 1 lights there. A map without light (the weak part of a map lit by a few pixels) has every list empty.
Were a cap to hold no pool light but some energy (a cap over a part of the map holding
less than one pool light's energy), its list is one light carrying that energy at the luminance-weighted mean
direction of the cap's lit pixels (its axis if that mean is zero).

Laid out for a GPU: one flat light array (all cuts' lists one after the other), per-cut ``offsets`` and
``counts``, the table of cut indices; :meth:`CutSet.save` writes them as ``.npz`` (with a float32 ``packed``
array of ``[dx, dy, dz, solid_angle, r, g, b, 0]`` per light, two vec4 a light) or as JSON, one light set of
../shared/CONVENTIONS.md per cut.

References
----------
.. [1] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005.
.. [2] P. Clarberg, "Fast equal-area mapping of the (hemi)sphere using SIMD", Journal of Graphics Tools 13(3),
   2008.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit

from ..errors import EnvlightsError
from ..sphere import fibonacci_sphere, sphere_to_square, square_to_sphere
from ._lightset import LightSet
from ._mapint import nested_cap_energy
from ._progressive import progressive

#: Defaults: pool size, number of cuts, lights per cut, table size, margin (degrees), rings per cut.
POOL, CUTS, PER_CUT, LUT_SIZE, MARGIN_DEG, RINGS = 5000, 128, 64, 64, 1.0, 8


def _angle(a, b):
    """Angle (rad) between unit vectors along the last axis, accurate for small angles."""
    return 2.0 * np.arcsin(np.minimum(1.0, 0.5 * np.linalg.norm(a - b, axis=-1)))


@lru_cache(maxsize=8)
def cut_geometry(cuts: int = CUTS, lut_size: int = LUT_SIZE):
    """Axes ``(K, 3)``, table ``(R, R)`` of cut indices and served radii ``alpha`` ``(K,)`` (rad); see the module.

    Depends only on ``cuts`` and ``lut_size`` (cached; the arrays are read-only).
    """
    axes = fibonacci_sphere(cuts)
    r = int(lut_size)
    c = (np.arange(r) + 0.5) / r
    v, u = np.meshgrid(c, c, indexing="ij")
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    centre = square_to_sphere(uv)
    lut = np.argmax(centre @ axes.T, axis=1)
    t = np.linspace(0.0, 1.0, 9)
    zero, one = np.zeros_like(t), np.ones_like(t)
    edge = np.concatenate([np.stack(p, axis=1) for p in ((t, zero), (t, one), (zero, t), (one, t))])   # (36, 2)
    corner = np.floor(uv * r)                                                   # texel (j, i) of each centre
    bound = square_to_sphere(np.clip((corner[:, None, :] + edge[None]) / r, 0.0, 1.0))   # (R R, 36, 3)
    radius = _angle(bound, centre[:, None, :]).max(axis=1)
    reach = _angle(centre, axes[lut]) + radius
    served = np.zeros(cuts)
    np.maximum.at(served, lut, reach)
    out = (axes, lut.reshape(r, r).astype(np.int32), served)
    for a in out:
        a.setflags(write=False)
    return out


def lut_lookup(lut, normals) -> np.ndarray:
    """Cut index of each unit normal ``(m, 3)`` from the octahedral table ``lut`` ``(R, R)`` (nearest texel)."""
    r = lut.shape[0]
    uv = sphere_to_square(np.asarray(normals, dtype=np.float64).reshape(-1, 3))
    j = np.clip((uv[:, 0] * r).astype(np.int64), 0, r - 1)
    i = np.clip((uv[:, 1] * r).astype(np.int64), 0, r - 1)
    return lut[i, j]


@dataclass
class CutSet:
    """The light lists of angular cuts, laid out for a GPU (see :mod:`envlights.lights._cuts`).

    Attributes
    ----------
    axes : ndarray (K, 3)
        Unit cut axes (world frame, +y up).
    half_angle : ndarray (K,)
        Cap half-angles ``beta_c`` (rad); a direction w is in cut c when ``axes[c] . w >= cos(half_angle[c])``.
    served : ndarray (K,)
        Served radii ``alpha_c`` (rad): every normal the table maps to c is within it of the axis.
    offsets, counts : ndarray (K,) int
        Cut c's lights are ``directions[offsets[c] : offsets[c] + counts[c]]`` (and rgb, solid_angle).
    directions, rgb, solid_angle : ndarray (L, 3), (L, 3), (L,)
        The flat light array: unit directions towards the lights, irradiance on a surface facing each light
        (map pixel units x sr), the part of the sphere each stands for (sr).
    pool_index : ndarray (L,) int
        Each light's index in the progressive pool.
    cut_rgb : ndarray (K, 3)
        The map's ``integral L dw`` inside each cut (what each list sums to).
    lut : ndarray (R, R) int
        Cut index of every texel of the equal-area octahedral square.
    total_rgb : ndarray (3,)
        The map's ``integral L dw`` over the sphere.
    """

    axes: np.ndarray
    half_angle: np.ndarray
    served: np.ndarray
    offsets: np.ndarray
    counts: np.ndarray
    directions: np.ndarray
    rgb: np.ndarray
    solid_angle: np.ndarray
    pool_index: np.ndarray
    cut_rgb: np.ndarray
    lut: np.ndarray
    total_rgb: np.ndarray
    source: str = ""
    frame: int | None = None
    extra: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.axes)

    def cut_of(self, normals) -> np.ndarray:
        """The cut serving each unit normal ``(m, 3)``: its look-up-table texel's index."""
        return lut_lookup(self.lut, normals)

    def cut(self, k: int) -> LightSet:
        """Cut ``k``'s lights as a :class:`LightSet` (``total_rgb`` is the map's; ``extra`` says which cut)."""
        s = slice(int(self.offsets[k]), int(self.offsets[k] + self.counts[k]))
        return LightSet(self.directions[s], self.rgb[s], self.solid_angle[s], self.total_rgb, method="cuts",
                        source=self.source, frame=self.frame,
                        extra={"cut": int(k), "axis": self.axes[k].tolist(),
                               "half_angle_deg": math.degrees(float(self.half_angle[k])),
                               "cut_rgb": self.cut_rgb[k].tolist()})

    def _per_normal(self, normals, fn) -> np.ndarray:
        normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        which = self.cut_of(normals)
        out = np.zeros((len(normals), 3))
        for k in np.unique(which):
            sel = which == k
            s = slice(int(self.offsets[k]), int(self.offsets[k] + self.counts[k]))
            out[sel] = fn(normals[sel], self.directions[s], self.rgb[s])
        return out

    def irradiance(self, normals) -> np.ndarray:
        """``E(n) = sum over n's cut of max(0, n . d_i) rgb_i`` for unit normals ``(m, 3)``; returns ``(m, 3)``."""
        return self._per_normal(normals, lambda n, d, c: np.maximum(n @ d.T, 0.0) @ c)

    def glossy(self, directions, exponent: float) -> np.ndarray:
        """Normalised Phong lobe about each ``r`` ``(m, 3)`` from the lights of r's cut (the lobe lies in r's
        hemisphere, which the cut covers)."""
        s = float(exponent)
        return self._per_normal(directions, lambda r, d, c: (s + 1.0) / (2.0 * np.pi)
                                * np.maximum(r @ d.T, 0.0) ** s @ c)

    def energy_error(self) -> float:
        """Largest relative per-channel difference between a cut's lights' sum and the map's energy in the cut."""
        # a light's cut from the counts (np.add.reduceat would index past the end where the last cuts are empty,
        # as on a map lit by one pixel, and repeats a light for an empty cut in the middle)
        owner = np.repeat(np.arange(len(self.counts)), self.counts)
        sums = np.stack([np.bincount(owner, self.rgb[:, c], len(self.counts)) for c in range(3)], axis=1)
        scale = np.where(self.cut_rgb > 0, self.cut_rgb, 1.0)
        return float(np.max(np.abs(sums - self.cut_rgb) / scale))

    def save(self, path) -> None:
        """Write ``.npz`` (the GPU layout) or ``.json`` (a light set per cut), chosen by the file's suffix."""
        from ._cuts_io import save_cuts

        save_cuts(self, path)


def _check(name: str, value, low: int):
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise EnvlightsError(f"{name} {value!r}: must be an integer") from None
    if v != value or v < low:
        raise EnvlightsError(f"{name} {value}: must be an integer of at least {low}")
    return v


def check_cut_options(pool=POOL, cuts=CUTS, per_cut=PER_CUT, lut_size=LUT_SIZE, rings=RINGS, margin_deg=MARGIN_DEG):
    """Check the options of :func:`angular_cuts` (one-line :class:`EnvlightsError`); returns the integers."""
    pool = _check("--pool", pool, 1)
    cuts = _check("--cuts", cuts, 1)
    per_cut = _check("--per-cut", per_cut, 1)
    lut_size = _check("--lut-size", lut_size, 1)
    rings = _check("--rings", rings, 1)
    if cuts > pool:
        raise EnvlightsError(f"--cuts {cuts}: more cuts than pool lights ({pool})")
    if lut_size > 4096:
        raise EnvlightsError(f"--lut-size {lut_size}: at most 4096")
    if not (np.isfinite(margin_deg) and 0.0 <= margin_deg <= 90.0):
        raise EnvlightsError(f"--margin {margin_deg}: must be between 0 and 90 degrees")
    return pool, cuts, per_cut, lut_size, rings


def angular_cuts(envmap, pool: int = POOL, cuts: int = CUTS, per_cut: int = PER_CUT, margin_deg: float = MARGIN_DEG,
                 lut_size: int = LUT_SIZE, rings: int = RINGS, sequence: str = "halton", sampler=None,
                 pool_lights=None) -> CutSet:
    """Angular cuts of a map: K caps, each with the first ``per_cut`` pool lights inside it (module doc).

    Parameters
    ----------
    envmap : EnvMap
    pool : int
        Size P of the progressive pool (default 5000).
    cuts : int
        Number of cuts K (default 128); at most ``pool``.
    per_cut : int
        Lights per cut m (default 64): the budget of lights a shader loops over per normal.
    margin_deg : float
        Degrees added to each cap beyond ``90 + alpha_c`` (default 1).
    lut_size : int
        Side R of the octahedral look-up table (default 64; at most 4096).
    rings : int
        Rings of equal solid angle about each axis whose energies the list keeps (default 8; 1: one scale a
        cut, the seed system's rescaling).
    sequence : str
        The pool's sequence (:func:`~envlights.lights.progressive`, default 'halton').
    sampler : Sampler, optional
        A prepared sampler of this map (a video frame).
    pool_lights : LightSet, optional
        A pool made already (it must be progressive: each cut takes its first lights).

    Returns
    -------
    CutSet
    """
    pool, cuts, per_cut, lut_size, rings = check_cut_options(pool, cuts, per_cut, lut_size, rings, margin_deg)
    if pool_lights is None and not np.max(envmap.total_rgb) > 0:
        return _no_light(envmap, cuts, lut_size, margin_deg, per_cut, pool, rings, sequence)
    if pool_lights is None:
        pool_lights = progressive(envmap, pool, sequence=sequence, sampler=sampler)
    elif len(pool_lights) != pool:
        raise EnvlightsError(f"the pool has {len(pool_lights)} lights, expected {pool}")
    axes, lut, served = cut_geometry(cuts, lut_size)
    half = np.minimum(np.pi, 0.5 * np.pi + served + math.radians(margin_deg))
    cut_idx, pool_idx = _first_inside(pool_lights.directions, axes, np.cos(half), per_cut)
    frac = (np.arange(1, rings + 1) / rings)[None, :]
    bounds = np.arccos(np.clip(1.0 - (1.0 - np.cos(half))[:, None] * frac, -1.0, 1.0))     # (K, R)
    bounds[:, -1] = half
    nested = nested_cap_energy(envmap, axes, bounds)                            # (K, R, 3), cumulative
    cut_rgb = nested[:, -1].copy()
    ring_e = np.maximum(np.diff(nested, axis=1, prepend=0.0), 0.0)
    counts = np.bincount(cut_idx, minlength=cuts)
    empty = np.flatnonzero((counts == 0) & np.any(cut_rgb > 0, axis=1))
    dirs = pool_lights.directions[pool_idx]
    rgb = pool_lights.rgb[pool_idx].astype(np.float64)
    sa_pool = (pool_lights.solid_angle if pool_lights.solid_angle is not None
               else np.full(pool, 4.0 * np.pi / pool))[pool_idx]
    if len(empty):                      # no pool light in a lit cap: one light at its lit centroid (module doc)
        cut_idx = np.concatenate([cut_idx, empty])
        order = np.argsort(cut_idx, kind="stable")
        cut_idx = cut_idx[order]
        pool_idx = np.concatenate([pool_idx, np.full(len(empty), -1)])[order]
        dirs = np.concatenate([dirs, _cap_centroids(envmap, axes[empty], np.cos(half[empty]))])[order]
        rgb = np.concatenate([rgb, np.ones((len(empty), 3))])[order]
        sa_pool = np.concatenate([sa_pool, 2.0 * np.pi * (1.0 - np.cos(half[empty]))])[order]
        counts = np.bincount(cut_idx, minlength=cuts)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    rgb = _rescale(axes, half, ring_e, cut_rgb, cut_idx, dirs, rgb)
    last = np.where(counts > 0, pool_idx[np.minimum(offsets + counts - 1, len(pool_idx) - 1)], -1)
    last = np.where(last < 0, pool - 1, last)
    sa = sa_pool * (pool / (last[cut_idx] + 1.0))
    return CutSet(axes.copy(), half, served.copy(), offsets, counts.astype(np.int64), dirs, rgb, sa,
                  pool_idx.astype(np.int64), cut_rgb, lut.copy(), np.asarray(envmap.total_rgb, dtype=np.float64),
                  source=envmap.name, extra={"pool": pool, "per_cut": per_cut, "margin_deg": float(margin_deg),
                                             "rings": rings,
                                             "sequence": pool_lights.extra.get("sequence", sequence)})


def _no_light(envmap, cuts, lut_size, margin_deg, per_cut, pool, rings, sequence) -> CutSet:
    """The cuts of a map without light (the weak part of a map lit by a few pixels): every list empty."""
    axes, lut, served = cut_geometry(cuts, lut_size)
    half = np.minimum(np.pi, 0.5 * np.pi + served + math.radians(margin_deg))
    zero = np.zeros(cuts, np.int64)
    return CutSet(axes.copy(), half, served.copy(), zero, zero.copy(), np.zeros((0, 3)), np.zeros((0, 3)),
                  np.zeros(0), np.zeros(0, np.int64), np.zeros((cuts, 3)), lut.copy(),
                  np.asarray(envmap.total_rgb, dtype=np.float64), source=envmap.name,
                  extra={"pool": pool, "per_cut": per_cut, "margin_deg": float(margin_deg), "rings": rings,
                         "sequence": sequence})


def _cap_centroids(envmap, axes, cos_half):
    """The luminance-weighted mean direction of the pixels whose centre lies in each cap (the axis where it has
    none with light): where a cap with energy holds no pool light, its one light goes there."""
    m = envmap.working
    lit = (m.luminance > 0) & (m.solid_angles > 0)
    d = m.directions[lit]
    w = (m.luminance[lit] * m.solid_angles[lit]).astype(np.float64)
    out = np.array(axes, dtype=np.float64)
    for k in range(len(out)):
        mom = (w * (d @ axes[k] >= cos_half[k])) @ d
        norm = float(np.linalg.norm(mom))
        if norm > 0:
            out[k] = mom / norm
    return out


@njit(cache=True)
def _first_inside_kernel(pool_dirs, axes, cos_half, per_cut):
    k_caps = axes.shape[0]
    cut = np.empty(k_caps * per_cut, np.int64)
    idx = np.empty(k_caps * per_cut, np.int64)
    n = 0
    for k in range(k_caps):
        got = 0
        for p in range(pool_dirs.shape[0]):
            if (pool_dirs[p, 0] * axes[k, 0] + pool_dirs[p, 1] * axes[k, 1]
                    + pool_dirs[p, 2] * axes[k, 2]) >= cos_half[k]:
                cut[n] = k
                idx[n] = p
                n += 1
                got += 1
                if got == per_cut:
                    break
    return cut[:n], idx[:n]


def _first_inside(pool_dirs, axes, cos_half, per_cut):
    """``(cut, pool index)`` of the first ``per_cut`` pool lights inside each cap, sorted by cut then pool order.

    Each cut scans the pool in order until it has its lights: about ``per_cut / (cap's share of the pool)``
    dot products a cut.
    """
    return _first_inside_kernel(np.ascontiguousarray(pool_dirs, dtype=np.float64), np.ascontiguousarray(axes),
                                np.ascontiguousarray(cos_half), int(per_cut))


def _rescale(axes, half, ring_e, cut_rgb, cut_idx, dirs, rgb):
    """Scale each ring's lights (per channel) to the ring's exact energy ``ring_e`` ``(K, R, 3)`` (module doc)."""
    k, rings = ring_e.shape[:2]
    # a light's ring: equal solid angle, 1 - cos(angle to the axis) in R equal steps up to the cap's
    t = (1.0 - np.sum(dirs * axes[cut_idx], axis=1)) / (1.0 - np.cos(half[cut_idx]))
    ring = np.clip((t * rings).astype(np.int64), 0, rings - 1)
    slot = cut_idx * rings + ring
    n_in = np.bincount(slot, minlength=k * rings).reshape(k, rings)
    # a ring without lights hands its energy to the nearest ring that has some (the outer one on a tie)
    q = np.arange(rings)[None, :]
    has = n_in > 0
    below = np.maximum.accumulate(np.where(has, q, -1), axis=1)
    above = np.minimum.accumulate(np.where(has, q, rings)[:, ::-1], axis=1)[:, ::-1]
    use_above = (above < rings) & ((below < 0) | (above - q <= q - below))
    target = (np.arange(k)[:, None] * rings + np.where(use_above, above, np.maximum(below, 0))).ravel()
    flat = ring_e.reshape(-1, 3)
    merged = np.stack([np.bincount(target, flat[:, c], k * rings) for c in range(3)], axis=1)
    sums = np.stack([np.bincount(slot, rgb[:, c], k * rings) for c in range(3)], axis=1)
    scale = np.where(sums > 0, merged / np.where(sums > 0, sums, 1.0), 0.0)
    share = np.where(sums <= 0, merged / np.maximum(n_in.reshape(-1), 1)[:, None], 0.0)
    return rgb * scale[slot] + share[slot]
