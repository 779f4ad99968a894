"""The irradiance of a map of any projection on normals: the pixel point rule, summed a block at a time.

``E(n) = sum_p L_p omega_p max(0, n . d_p)`` over the map's lit pixels (``d_p`` the pixel's centre direction).
The pixels are grouped in the ``b x b`` blocks of :func:`~envlights.lights.lloyd_points`; each block has a fixed
centre ``c_b`` (its solid-angle centroid) and angular radius ``r_b`` (the largest angle from ``c_b`` to one of its
pixel centres). A block with ``n . c_b >= sin(r_b)`` lies wholly above the horizon of ``n`` and gives exactly
``n . M_b``, ``M_b = sum_p L_p omega_p d_p`` its first moment; one with ``n . c_b <= -sin(r_b)`` gives 0; only the
blocks the horizon cuts are summed pixel by pixel. So the result is the pixel point rule itself (to float
rounding) at the cost of a block sum -- not the point rule over the blocks at their luminance centroids, whose
horizon-cut blocks err by their own extent: 1.7e-4 relative RMS on a 1920 x 960 dual fish-eye frame (8 x 8-pixel
blocks, 1.6 degrees), as large as 256 lights' own error there, against 3e-6 for the pixel rule (both against
:func:`envlights.metrics.exact_irradiance`).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _moments(values, dirs, ptr):
    """Each block's first moments ``(3, C, B)``: ``sum_q values[q, c] dirs[q, k]`` over its pixels."""
    nb, nc = ptr.shape[0] - 1, values.shape[1]
    mom = np.zeros((3, nc, nb))
    for b in range(nb):
        for q in range(ptr[b], ptr[b + 1]):
            for c in range(nc):
                v = values[q, c]
                for k in range(3):
                    mom[k, c, b] += v * dirs[q, k]
    return mom


@njit(cache=True, fastmath=True)
def _point_rule(normals, values, dirs, ptr, centre, sin_r):
    """``out[j, c] = sum_q values[q, c] max(0, normals[j] . dirs[q])``, the pixels ``q`` in block order
    (block ``b`` holds ``ptr[b]:ptr[b + 1]``; ``centre`` ``(3, B)``), whole blocks above a horizon by their first
    moments, blocks below skipped, the others pixel by pixel."""
    nb, nc = ptr.shape[0] - 1, values.shape[1]
    mom = _moments(values, dirs, ptr)
    out = np.zeros((normals.shape[0], nc))
    cut = np.empty(nb, np.int64)
    for j in range(normals.shape[0]):
        nx, ny, nz = normals[j, 0], normals[j, 1], normals[j, 2]
        ncut = 0
        for c in range(nc):
            acc = 0.0
            for b in range(nb):                                # vectorised: whole blocks above the horizon
                t = nx * centre[0, b] + ny * centre[1, b] + nz * centre[2, b]
                e = nx * mom[0, c, b] + ny * mom[1, c, b] + nz * mom[2, c, b]
                acc += e if t >= sin_r[b] else 0.0
            out[j, c] += acc
        for b in range(nb):
            t = nx * centre[0, b] + ny * centre[1, b] + nz * centre[2, b]
            if -sin_r[b] < t < sin_r[b]:
                cut[ncut] = b
                ncut += 1
        for i in range(ncut):                                  # the blocks the horizon cuts: pixel by pixel
            b = cut[i]
            for q in range(ptr[b], ptr[b + 1]):
                cs = nx * dirs[q, 0] + ny * dirs[q, 1] + nz * dirs[q, 2]
                if cs > 0.0:
                    for c in range(nc):
                        out[j, c] += values[q, c] * cs
    return out


def _geometry(envmap, max_blocks: int):
    """Lit pixels in block order, the block pointers, each block's centre and ``sin`` of its radius (cached with
    the map's Lloyd geometry: shared by every frame of the geometry). The blocks are ``b x b`` pixels, ``b`` the
    power of 2 nearest the cheapest size for the map (below), at least the least that leaves ``max_blocks``."""
    cache = envmap.__dict__.setdefault("_lloyd_cache", {})
    key = ("point-rule", int(max_blocks))
    if key not in cache:
        h, w = envmap.shape
        bs = 1
        while (h // bs) * (w // bs) > max_blocks and bs < min(h, w):
            bs *= 2
        # the cost a normal is ~ N / b^2 whole blocks + ~ pi sqrt(N) b pixels of the blocks its horizon cuts, least
        # at b = (2 sqrt(N) / pi)^(1/3) (4 for 320 x 240, 8 for 1920 x 960); the result is the pixel rule either way
        best = 2 ** int(round(np.log2(max((2.0 * np.sqrt(h * w) / np.pi) ** (1.0 / 3.0), 1.0))))
        bs = max(bs, min(best, min(h, w)))
        wb = -(-w // bs)
        nb = -(-h // bs) * wb
        block = ((np.arange(h)[:, None] // bs) * wb + np.arange(w)[None, :] // bs).ravel()
        sa = envmap.solid_angles.ravel()
        lit = np.flatnonzero(sa > 0)
        order = lit[np.argsort(block[lit], kind="stable")]
        _, b = np.unique(block[order], return_inverse=True)          # the blocks that hold a lit pixel
        nb = int(b.max()) + 1 if len(b) else 0
        ptr = np.concatenate([[0], np.cumsum(np.bincount(b, minlength=nb))]).astype(np.int64)
        d = np.ascontiguousarray(envmap.directions.reshape(-1, 3)[order], dtype=np.float64)
        centre = np.stack([np.bincount(b, d[:, c] * sa[order], nb) for c in range(3)], axis=1)
        norm = np.linalg.norm(centre, axis=1, keepdims=True)
        centre = np.where(norm > 0, centre / np.where(norm > 0, norm, 1.0), 0.0)
        cos_r = np.ones(nb)
        np.minimum.at(cos_r, b, np.sum(d * centre[b], axis=1))
        # the radius widened by a hair so that rounding never calls a block whole whose edge pixel is below
        sin_r = np.sin(np.minimum(np.arccos(np.clip(cos_r, -1.0, 1.0)) + 1e-9, np.pi / 2))
        cache[key] = (order, ptr, d, np.ascontiguousarray(centre.T), sin_r)
    return cache[key]


def block_point_rule(envmap, normals, lum: bool = False, max_blocks: int = 65536) -> np.ndarray:
    """The pixel point rule's irradiance of a map on unit ``normals`` ``(m, 3)``: ``(m, 3)`` rgb or, with ``lum``,
    ``(m, 1)`` luminance (see the module doc)."""
    order, ptr, d, centre, sin_r = _geometry(envmap, max_blocks)
    sa = envmap.solid_angles.ravel()[order]
    if lum:
        values = (envmap.luminance.ravel()[order].astype(np.float64) * sa)[:, None]
    else:
        values = envmap.rgb.reshape(-1, 3)[order].astype(np.float64) * sa[:, None]
    return _point_rule(np.ascontiguousarray(normals, dtype=np.float64), values, d, ptr, centre, sin_r)
