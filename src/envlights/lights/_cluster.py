"""Clustering lights closer than a radius (the seed system's merging of suns, with a k-d tree).

A bright sun makes many samples of a progressive set land in a few pixels, and a renderer that gives each light a
shadow map pays for every one of them. The seed system [1]_ merges lights closer than a fixed radius (with a BBD
tree, O(N log N)). Here, with scipy's :class:`~scipy.spatial.cKDTree` on the unit vectors (chord
``2 sin(r / 2)`` for the angle ``r``):

1. lights in the same cell of a 3-D grid of cell size ``chord / sqrt(3)`` (cells narrower than the radius) are
   merged at once: this takes the hundreds of samples in a sun's few pixels down to a handful in O(N log N);
2. then rounds of greedy leader clustering on the pairs closer than the radius (``cKDTree.query_pairs``): in
   order of power, a light not yet taken leads and takes every light not yet taken that is closer than the
   radius to it; rounds repeat, on the merged lights, until no two lights are closer than the radius.

A merged light's ``rgb`` and ``solid_angle`` are its members' sums (energy is conserved exactly) and its
direction is the power-weighted (luminance-weighted) mean of theirs, normalised. Each round merges at least one
pair, so the loop ends; in practice two to four rounds.

A set split into strong (shadow-mapped) and weak lights (``LightSet.strong``) is clustered by another rule, since
merging strong lights loses what they are for:

1. *demotion*: in order of power, a strong light closer than the radius to a stronger strong light that is kept
   becomes a weak light, its direction and ``rgb`` unchanged (pairs from ``cKDTree.query_pairs``). In a renderer it
   shares the shadow map of the nearest strong light, which is what a light within the radius of that light needs.
   The kept strong lights are left as they are, and no two of them are closer than the radius;
2. the weak lights, with the demoted ones, are then clustered as above.

Why: merging the strong lights of a split moves power to the weighted mean direction of a group. A merged light of
summed power ``W`` at ``m / |m|`` (``m`` the power-weighted sum of the unit directions) lights a normal ``n`` with
``W n.m/|m|`` instead of ``sum w_i n.d_i = n.m``: brighter by ``W/|m| - 1`` (about half the squared angular
spread), and the normals near the terminator see the spread itself. On sunrise (``../shared/data/hdri``) six
``accurate`` strong lights 0.8 - 2 degrees from the sun light (54 % of the energy) merged into it made the
irradiance error of the 72 + 5000 split 1.130 x that before clustering at 2 degrees (strong lights clustered
apart from the weak ones; clustering the strong ones alone gave 1.111, the weak ones alone 1.016). With demotion
(``envlights bench quality``, 1000 normals, 2 degrees): sunrise 72 -> 66 strong lights, 5072 -> 2516 lights,
E ratio 1.087; city 0.984, interior 1.013, night 1.007 (and, by a script on the same ground truth, the maps
without a sun: sunset 0.988, courtyard 0.978, forest 1.042; docs/guide/lights.md).
The demoted lights still merge with the weak lights around them, but weak lights are faint next to a strong one,
so a demoted light keeps nearly its own direction.

References
----------
.. [1] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005.
.. [2] S. Arya, D. M. Mount, N. S. Netanyahu, R. Silverman, A. Y. Wu, "An optimal algorithm for approximate
   nearest neighbor searching in fixed dimensions", J. ACM 45(6), 1998 (BBD trees).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from ..colour import luminance
from ..errors import EnvlightsError
from ._lightset import LightSet


#: After a round, at most this many moved lights are checked against all by brute force instead of a new tree.
BRUTE_MOVED = 256


def check_radius(radius_deg) -> float:
    """The clustering radius in degrees, checked (one-line :class:`EnvlightsError` if negative or not finite)."""
    try:
        r = float(radius_deg)
    except (TypeError, ValueError):
        raise EnvlightsError(f"--cluster-radius {radius_deg!r}: must be an angle in degrees") from None
    if not (math.isfinite(r) and r >= 0.0):
        raise EnvlightsError(f"--cluster-radius {radius_deg}: must be a non-negative angle in degrees")
    return r


@njit(cache=True)
def _merge_kernel(groups, g, dirs, rgb, w, sa, first):
    new_rgb = np.zeros((g, 3))
    wd = np.zeros((g, 3))
    plain = np.zeros((g, 3))
    new_sa = np.zeros(g)
    new_first = np.full(g, np.iinfo(np.int64).max)
    lead = np.full(g, -1, np.int64)
    for p in range(groups.shape[0]):
        k = groups[p]
        for c in range(3):
            new_rgb[k, c] += rgb[p, c]
            wd[k, c] += w[p] * dirs[p, c]
            plain[k, c] += dirs[p, c]
        new_sa[k] += sa[p]
        if first[p] < new_first[k]:
            new_first[k] = first[p]
            lead[k] = p
    new_dirs = np.empty((g, 3))
    for k in range(g):
        m = wd[k]
        nm = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
        if nm <= 0.0:                          # members without power: their plain mean
            m = plain[k]
            nm = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
        if nm > 0.0:
            for c in range(3):
                new_dirs[k, c] = m[c] / nm
        else:                                  # opposite directions cancelling: the first member's
            for c in range(3):
                new_dirs[k, c] = dirs[lead[k], c]
    return new_dirs, new_rgb, new_sa, new_first


def _merge(groups, dirs, rgb, sa, first):
    """Merge lights by group label (0..g-1): summed rgb and solid angle, power-weighted mean direction."""
    g = int(groups.max()) + 1
    w = np.maximum(luminance(rgb), 0.0)
    sa_in = np.zeros(len(dirs)) if sa is None else np.ascontiguousarray(sa, dtype=np.float64)
    d, c, s, f = _merge_kernel(np.ascontiguousarray(groups, dtype=np.int64), g, np.ascontiguousarray(dirs),
                               np.ascontiguousarray(rgb), w, sa_in, np.ascontiguousarray(first, dtype=np.int64))
    return d, c, None if sa is None else s, f


@njit(cache=True)
def _greedy_leaders(order, ptr, nbr):
    """Greedy leader clustering: in ``order`` (strongest first) an unassigned light leads and takes every
    unassigned neighbour closer than the radius (CSR lists ``ptr``, ``nbr``). Returns group labels 0..g-1."""
    n = order.shape[0]
    group = np.full(n, -1, np.int64)
    g = 0
    for t in range(n):
        a = order[t]
        if group[a] >= 0:
            continue
        group[a] = g
        for e in range(ptr[a], ptr[a + 1]):
            b = nbr[e]
            if group[b] < 0:
                group[b] = g
        g += 1
    return group


def _close_pairs(dirs, chord) -> np.ndarray:
    """Pairs ``(P, 2)`` of unit directions closer than the chord (a k-d tree's candidates, then the exact test)."""
    pairs = cKDTree(dirs, balanced_tree=False, compact_nodes=False).query_pairs(chord, output_type="ndarray")
    if len(pairs):
        pairs = pairs[np.sum(dirs[pairs[:, 0]] * dirs[pairs[:, 1]], axis=1) > 1.0 - 0.5 * chord * chord]
    return pairs


def _neighbour_lists(pairs, n):
    """The pairs as CSR neighbour lists of ``n`` lights: ``ptr (n + 1,)`` and ``nbr``, both int64."""
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(i, minlength=n), out=ptr[1:])
    return ptr, j[np.argsort(i, kind="stable")].astype(np.int64)


def _cluster_arrays(dirs, rgb, sa, radius_rad):
    """Merge until no two lights are closer than ``radius_rad``; returns the arrays (ordered by their first
    member) and the number of rounds."""
    first = np.arange(len(dirs))
    chord = 2.0 * math.sin(0.5 * min(radius_rad, math.pi))
    # 1. grid cells narrower than the radius: their lights are closer than it to each other
    h = chord / math.sqrt(3.0) * (1.0 - 1e-9)
    span = int(math.floor(1.0 / h)) + 2                       # keys lie in [-span, span)
    for shift in (0.0, 0.5):                                  # a second grid, offset half a cell
        keys = np.floor(dirs / h + shift).astype(np.int64)
        if span < 1 << 20:                                    # one int64 a cell: a 1-D sort
            keys = ((keys[:, 0] + span) * (2 * span) + keys[:, 1] + span) * (2 * span) + keys[:, 2] + span
            _, groups = np.unique(keys, return_inverse=True)
        else:
            _, groups = np.unique(keys, axis=0, return_inverse=True)
        if groups.max() + 1 < len(dirs):
            dirs, rgb, sa, first = _merge(groups.ravel(), dirs, rgb, sa, first)
    # 2. greedy leader rounds on the pairs closer than the radius. After a round only merged lights have moved,
    #    and two lights that did not move were not closer than the radius before (else one of them would have
    #    been taken), so the next round need only look at the pairs of a moved light; few moved: brute force.
    rounds = 0
    moved = None
    cos_min = 1.0 - 0.5 * chord * chord
    while len(dirs) > 1:
        rounds += 1
        if moved is None or len(moved) > BRUTE_MOVED:
            pairs = _close_pairs(dirs, chord)
        else:
            a, b = np.nonzero(dirs[moved] @ dirs.T > cos_min)
            a = moved[a]
            keep = a != b
            a, b = a[keep], b[keep]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            pairs = np.stack(np.divmod(np.unique(lo * len(dirs) + hi), len(dirs)), axis=1)
        if not len(pairs):
            break
        order = np.argsort(-luminance(rgb), kind="stable")            # strongest first
        groups = _greedy_leaders(order, *_neighbour_lists(pairs, len(dirs)))
        moved = np.flatnonzero(np.bincount(groups) > 1)
        dirs, rgb, sa, first = _merge(groups, dirs, rgb, sa, first)
    order = np.argsort(first, kind="stable")
    return dirs[order], rgb[order], None if sa is None else sa[order], rounds


@njit(cache=True)
def _demote_kernel(order, ptr, nbr):
    """In ``order`` (strongest first) a light is kept unless a kept light is among its neighbours (CSR lists)."""
    n = order.shape[0]
    kept = np.zeros(n, np.bool_)
    for t in range(n):
        a = order[t]
        ok = True
        for e in range(ptr[a], ptr[a + 1]):
            if kept[nbr[e]]:
                ok = False
                break
        kept[a] = ok
    return kept


def demote_strong(dirs, rgb, radius_rad) -> np.ndarray:
    """Which strong lights stay strong: in order of power (luminance; ties by index), a light closer than
    ``radius_rad`` to a stronger light that is kept is demoted (``False``). O(N log N) with a k-d tree.

    Parameters
    ----------
    dirs : ndarray (n, 3)
        Unit directions (world frame, +y up).
    rgb : ndarray (n, 3)
        Powers (W m^-2 sr^-1 x sr, the light-set unit).
    radius_rad : float
        Angle in radians.

    Returns
    -------
    ndarray (n,) bool
        True where the light stays strong. No two kept lights are closer than the radius, and every demoted light
        is closer than it to a kept, stronger one.
    """
    n = len(dirs)
    if n < 2:
        return np.ones(n, bool)
    pairs = _close_pairs(dirs, 2.0 * math.sin(0.5 * min(radius_rad, math.pi)))
    if not len(pairs):
        return np.ones(n, bool)
    order = np.argsort(-luminance(rgb), kind="stable")
    return _demote_kernel(order.astype(np.int64), *_neighbour_lists(pairs, n))


def cluster_lights(lights: LightSet, radius_deg: float) -> LightSet:
    """Merge lights closer than ``radius_deg`` (module doc). Radius 0 returns ``lights`` itself.

    Without a strong/weak split every light may merge. With one (``lights.strong``), strong lights closer than the
    radius to a stronger kept strong light become weak lights (direction and rgb unchanged), the kept strong
    lights are left as they are, and the weak lights (the demoted ones with them) are merged; the output has the
    strong lights first.

    Parameters
    ----------
    lights : LightSet
    radius_deg : float
        Angle in degrees, 0 or more.

    Returns
    -------
    LightSet
        No two lights closer than the radius (with a split: no two strong ones, no two weak ones); ``rgb`` (and
        ``solid_angle``) summing to the input's; ``extra['clustered']`` = ``{'radius_deg', 'lights_before',
        'lights_after', 'shadow_maps_saved', 'rounds'}`` (with a split also ``'demoted'``):
        ``shadow_maps_saved`` is the number of strong lights demoted where there is a split (only strong lights
        get shadow maps), else the number of lights merged away.
    """
    r = check_radius(radius_deg)
    if r == 0.0 or len(lights) < 2:
        return lights
    rad = math.radians(r)
    strong = lights.strong
    before = len(lights)
    sa_all = lights.solid_angle
    extra = dict(lights.extra)
    if strong is None:
        d, c, sa, rounds = _cluster_arrays(lights.directions, lights.rgb, sa_all, rad)
        extra["clustered"] = {"radius_deg": r, "lights_before": before, "lights_after": len(d),
                              "shadow_maps_saved": before - len(d), "rounds": rounds}
        return LightSet(d, c, sa, lights.total_rgb, lights.method, lights.source, lights.frame, extra)
    s_idx = np.flatnonzero(strong)
    kept = demote_strong(lights.directions[s_idx], lights.rgb[s_idx], rad)
    now_strong = np.zeros(before, bool)
    now_strong[s_idx[kept]] = True
    k_idx = np.flatnonzero(now_strong)                       # kept strong lights, in their input order
    w_idx = np.flatnonzero(~now_strong)                      # demoted and weak lights, in their input order
    out_d, out_rgb = [lights.directions[k_idx]], [lights.rgb[k_idx]]
    out_sa = [None if sa_all is None else sa_all[k_idx]]
    rounds = 0
    if len(w_idx):
        d, c, sa, rounds = _cluster_arrays(lights.directions[w_idx], lights.rgb[w_idx],
                                           None if sa_all is None else sa_all[w_idx], rad)
        out_d.append(d)
        out_rgb.append(c)
        out_sa.append(sa)
    directions = np.concatenate(out_d)
    after = len(directions)
    new_strong = np.arange(after) < len(k_idx)
    extra["clustered"] = {"radius_deg": r, "lights_before": before, "lights_after": after,
                          "shadow_maps_saved": len(s_idx) - len(k_idx), "demoted": int((~kept).sum()),
                          "rounds": rounds}
    return LightSet(directions, np.concatenate(out_rgb), None if sa_all is None else np.concatenate(out_sa),
                    lights.total_rgb, lights.method, lights.source, lights.frame, extra, strong=new_strong)
