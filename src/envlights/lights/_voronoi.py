"""Spherical Voronoi cells of a light set over a map's lit pixels, and the pixel blocks Lloyd's method reads."""
from __future__ import annotations

import numpy as np

from ..maps import block_factor
from ._assign import nearest


def voronoi_cells(envmap, directions):
    """Each light's spherical Voronoi cell over the map's lit points (:func:`lloyd_points`).

    Returns ``(rgb_energy (n, 3), solid_angle (n,), index (M,))``: each cell's integral of radiance
    ``integral L dw``, its solid angle, and the light index of every point.
    """

    pts, _, _, energy_rgb, sa = lloyd_points(envmap)
    idx = nearest(pts, directions)
    n = len(directions)
    rgb = np.stack([np.bincount(idx, energy_rgb[:, c], n) for c in range(3)], axis=1)
    return rgb, np.bincount(idx, sa, n), idx


# --------------------------------------------------------------------------------------------- accurate
def lloyd_points(envmap, max_points: int = 65536):
    """The map's lit pixels, merged into blocks of b x b pixels so that at most ``max_points`` remain: on a
    lat-long ``b`` the least power of 2 that does, on a camera frame (fish-eye, dual fish-eye) the least integer
    (:func:`envlights.maps.block_factor`; a 1920 x 960 dual fish-eye: b = 6, 51 200 blocks of 1.2 degrees, not
    28 800 of 1.6 at b = 8, whose cells left 256 lights 1.35 x the lat-long's irradiance error on sunrise; 0.89 x
    at b = 6).

    Each point carries its block's luminance energy ``sum Y dw``, radiance energy ``sum L dw``, solid angle and
    luminance first moment ``sum Y w dw``; its direction (float32, for the nearest-light search) is the first
    moment normalised. Cell integrals and
    centroids computed from blocks are exact sums of pixel values; only which cell a block belongs to is decided
    per block. A very large map is read through its energy-exact working reduction
    (:attr:`envlights.maps.EnvMap.working`), whose blocks hold the same energies.
    """
    envmap = envmap.working
    cache = envmap.__dict__.setdefault("_lloyd_cache", {})     # geometry only: shared by EnvMap.with_rgb
    h, w = envmap.shape
    if envmap.is_latlong:
        b = 1
        while (h // b) * (w // b) > max_points and b < min(h, w):
            b *= 2
    else:
        b = block_factor(h, w, max_points)
    if (b, "geom") not in cache:
        sa = envmap.solid_angles
        hb, wb = -(-h // b), -(-w // b)
        i = np.arange(h)[:, None] // b
        j = np.arange(w)[None, :] // b
        block = (i * wb + j).ravel()
        d = envmap.directions.reshape(-1, 3)
        cache[(b, "geom")] = (block, hb * wb, sa.ravel(), d, d.astype(np.float32))
    block, nb, sa, d, d32 = cache[(b, "geom")]
    y = envmap.luminance.ravel().astype(np.float64) * sa
    rgb = envmap.rgb.reshape(-1, 3).astype(np.float64) * sa[:, None]
    if b == 1:                    # every pixel is its own point
        keep = y > 0
        if keep.all():
            return d32, y, y[:, None] * d, rgb, sa
        return d32[keep], y[keep], y[keep, None] * d[keep], rgb[keep], sa[keep]
    e_y = np.bincount(block, y, nb)
    keep = e_y > 0
    m1 = np.stack([np.bincount(block, y * d[:, c], nb) for c in range(3)], axis=1)[keep]
    e_rgb = np.stack([np.bincount(block, rgb[:, c], nb) for c in range(3)], axis=1)[keep]
    s = np.bincount(block, sa, nb)[keep]
    norm = np.linalg.norm(m1, axis=1, keepdims=True)
    return (m1 / norm).astype(np.float32), e_y[keep], m1, e_rgb, s
