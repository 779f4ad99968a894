"""Energy-exact area reduction of a map to a working resolution, in bands of rows (bounded memory).

A reduced pixel's energy ``integral L dw`` is the sum of the energies of the source pixels (or the parts of them)
it covers, each source pixel's radiance taken as uniform over the pixel -- the same assumption
:func:`envlights.maps.splat_matrix` makes -- and its radiance is that energy over its own solid angle. So the
reduced map's ``total_rgb`` equals the source's to float rounding, however the energy is spread.

* Lat-long ``H x W`` to ``h x 2h``: separable. A source row ``i`` gives the reduced row ``I`` the part of its
  ``cos(theta)`` interval that the reduced row covers, ``cos(max(theta_i, Theta_I)) - cos(min(theta_i+1,
  Theta_I+1))`` (closed form), a column the part of its ``phi`` interval; for ``H = b h`` (8192 x 4096 and
  16384 x 8192 to 2048 x 1024) every source pixel lies in one reduced pixel and the reduction is a sum over
  ``b x b`` blocks.
* Fish-eye and probe images: ``b x b`` blocks (the last ones padded with nothing), each source pixel weighted by its
  solid angle (:func:`envlights.maps.pixel_solid_angles`, the rule :attr:`EnvMap.solid_angles` uses); the reduced
  map keeps those block sums as its pixels' solid angles, with the circle's centre and radius divided by ``b``.

Lat-long maps are reduced in one pass by a compiled kernel that accumulates every reduced pixel in float64; fish-eye
and probe images a band of rows at a time. Neither copies the image or builds its full-resolution geometry, so the
extra memory is the reduced map and a few tens of MB, whatever the map's size.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._projections import Angular, Fisheye, pixel_solid_angles

#: Source elements (pixels x channels) converted to float64 at a time.
BAND_ELEMENTS = 1 << 22


def _latlong_overlaps(n_in: int, n_out: int, rows: bool):
    """Start index ``(n_out,)`` and weights ``(n_out, p)`` of the source intervals each reduced interval covers.

    Interval ``I`` of ``n_out`` covers ``[I n_in / n_out, (I + 1) n_in / n_out)`` in source units; the weight of
    source interval ``s_I + q`` is the measure of the overlap: the ``cos(theta)`` difference for rows
    (``theta = pi x / n_in``), the ``phi`` length for columns (``phi = 2 pi x / n_in``)."""
    edges = np.arange(n_out + 1) * (n_in / n_out)
    edges[-1] = n_in
    start = np.floor(edges[:-1]).astype(np.int64)
    p = int(np.max(np.ceil(edges[1:] - 1e-9).astype(np.int64) - start))
    src = start[:, None] + np.arange(p)[None, :]                       # (n_out, p) source indices
    lo = np.maximum(src, edges[:-1, None])
    hi = np.minimum(src + 1, edges[1:, None])
    hi = np.maximum(hi, lo)
    if rows:   # cos(a) - cos(b) = 2 sin((a + b) / 2) sin((b - a) / 2), accurate for thin slivers near the poles
        scale = math.pi / n_in
        wts = 2.0 * np.sin(0.5 * (lo + hi) * scale) * np.sin(0.5 * (hi - lo) * scale)
    else:
        wts = (hi - lo) * (2.0 * math.pi / n_in)
    return np.minimum(src, n_in - 1), wts


def _column_table(n_in: int, n_out: int):
    """For every source column: the reduced column its start lies in, the ``phi`` length it gives that column,
    and the next reduced column with the rest (length 0 where the source column lies in one reduced column)."""
    j = np.arange(n_in, dtype=np.int64)
    ja = np.minimum((j * n_out) // n_in, n_out - 1)
    split = (ja + 1) * n_in < (j + 1) * n_out          # exact integer test: the column crosses a reduced edge
    dphi = 2.0 * math.pi / n_in
    part = np.where(split, ((ja + 1) * n_in - j * n_out) / n_out, 1.0)    # source-column units before the edge
    return ja, part * dphi, np.minimum(ja + 1, n_out - 1), np.where(split, (1.0 - part) * dphi, 0.0)


@njit(cache=True)
def _reduce_latlong_kernel(rgb, rsrc, rw, ja, wa, jb, wb, sa_out, out):  # pragma: no cover - compiled
    width = out.shape[1]
    for r in range(out.shape[0]):
        acc = np.zeros((width, 3))
        for q in range(rsrc.shape[1]):
            wr = rw[r, q]
            if wr == 0.0:
                continue
            row = rgb[rsrc[r, q]]
            for j in range(row.shape[0]):
                a = wr * wa[j]
                c = ja[j]
                acc[c, 0] += a * row[j, 0]
                acc[c, 1] += a * row[j, 1]
                acc[c, 2] += a * row[j, 2]
                if wb[j] != 0.0:
                    a = wr * wb[j]
                    c = jb[j]
                    acc[c, 0] += a * row[j, 0]
                    acc[c, 1] += a * row[j, 1]
                    acc[c, 2] += a * row[j, 2]
        for c in range(width):
            out[r, c, 0] = acc[c, 0] / sa_out[r]
            out[r, c, 1] = acc[c, 1] / sa_out[r]
            out[r, c, 2] = acc[c, 2] / sa_out[r]


def reduce_latlong(rgb: np.ndarray, height: int) -> np.ndarray:
    """A lat-long map ``(H, 2H, 3)`` reduced to ``(height, 2 height, 3)`` float32, conserving its energy.

    One pass over the pixels (numba), each reduced pixel's energy accumulated in float64;
    no copy of ``rgb`` (float32 or float64; other types are converted first) and no geometry array is made.
    """
    if rgb.dtype not in (np.float32, np.float64):
        rgb = np.asarray(rgb, dtype=np.float32)
    h_in, w_in = rgb.shape[:2]
    width = 2 * height
    rsrc, rw = _latlong_overlaps(h_in, height, rows=True)             # (height, p): source rows, cos(theta) parts
    ja, wa, jb, wb = _column_table(w_in, width)
    sa_out = (2.0 * math.pi / width) * rw.sum(axis=1)                  # reduced pixels' solid angles, by row
    out = np.empty((height, width, 3), np.float32)
    _reduce_latlong_kernel(rgb, rsrc, rw, ja, wa, jb, wb, sa_out, out)
    return out


def reduce_blocks(rgb: np.ndarray, projection, b: int):
    """A fish-eye or probe image reduced by ``b x b`` blocks, conserving its energy.

    Returns ``(rgb (ceil(H / b), ceil(W / b), 3) float32, projection, solid_angles)``, the solid angles (float64)
    being the block sums of the source pixels' solid angles.
    """
    h_in, w_in = rgb.shape[:2]
    h, w = -(-h_in // b), -(-w_in // b)
    if hasattr(projection, "scaled"):                  # calibrated lens models, dual fish-eye
        proj = projection.scaled(b, h_in, w_in)
    elif isinstance(projection, Fisheye):
        cx, cy, radius = projection.geometry(h_in, w_in)
        proj = Fisheye(cx / b, cy / b, radius / b, projection.fov, projection.model)
    elif isinstance(projection, Angular):
        cx, cy, radius = projection.geometry(h_in, w_in)
        proj = Angular(cx / b, cy / b, radius / b)
    else:
        raise ValueError(f"reduce_blocks: no block reduction for projection {projection.kind!r}")
    energy = np.zeros((h, w, 3))
    sa = np.zeros((h, w))
    per_band = max(1, BAND_ELEMENTS // (b * w_in * 16))     # the 4 x 4 solid-angle rule's temporaries
    for r0 in range(0, h, per_band):
        r1 = min(h, r0 + per_band)
        f0, f1 = r0 * b, min(h_in, r1 * b)
        s = pixel_solid_angles(projection, h_in, w_in, rows=(f0, f1))
        e = np.zeros(((r1 - r0) * b, w * b, 3))
        e[:f1 - f0, :w_in] = rgb[f0:f1] * s[..., None]
        energy[r0:r1] = e.reshape(r1 - r0, b, w, b, 3).sum(axis=(1, 3))
        pad = np.zeros(((r1 - r0) * b, w * b))
        pad[:f1 - f0, :w_in] = s
        sa[r0:r1] = pad.reshape(r1 - r0, b, w, b).sum(axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(sa[..., None] > 0, energy / sa[..., None], 0.0).astype(np.float32)
    return out, proj, sa


def working_height(max_pixels: int) -> int:
    """Rows of the largest lat-long map ``h x 2h`` of at most ``max_pixels`` pixels."""
    return max(1, int(math.isqrt(int(max_pixels) // 2)))


def block_factor(height: int, width: int, max_pixels: int) -> int:
    """The smallest ``b`` with ``ceil(H / b) * ceil(W / b) <= max_pixels``."""
    b = max(1, math.ceil(math.sqrt(height * width / max_pixels)))
    while (-(-height // b)) * (-(-width // b)) > max_pixels:
        b += 1
    return b
