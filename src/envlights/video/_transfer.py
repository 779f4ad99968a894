"""Video signals to linear light: Y'CbCr to R'G'B', the transfer functions, and primaries to Rec. 709.

The standards' functions come from colour-science (``colour.models``):

- ``pq`` -- SMPTE ST 2084 / ITU-R BT.2100 PQ EOTF (``eotf_ST2084``): absolute display light, cd/m2 (code 1.0 is
  10 000 cd/m2);
- ``hlg`` -- ITU-R BT.2100 HLG inverse OETF (``oetf_inverse_BT2100_HLG``): relative *scene* light, scaled so that
  1.0 (the signal's nominal peak) is 1000 cd/m2, the BT.2100 reference display's peak -- scene light stays
  proportional to the light in the scene, which lighting needs;
- ``hlg-display`` -- the BT.2100 HLG EOTF at a 1000 cd/m2 display (``eotf_BT2100_HLG``, OOTF gamma 1.2 included);
- display-referred 8-bit video, relative to ``peak`` (default 100 cd/m2, SDR reference white): ``srgb`` (IEC
  61966-2-1 EOTF, ``eotf_sRGB``), ``bt709`` (the BT.709 inverse OETF, ``oetf_inverse_BT709``: scene light),
  ``bt1886`` (the BT.1886 EOTF, gamma 2.4), ``gamma22``, ``linear``.

Y'CbCr to R'G'B' uses the non-constant-luminance matrix of the stream's ``colorspace`` (BT.2020, BT.709, BT.601,
SMPTE 240M) and its range (limited: ``(219 D + 16) 2^(n-8)`` for Y', ``(224 D + 128) 2^(n-8)`` for Cb, Cr;
full: ``D (2^n - 1)``), as ITU-R BT.2100 Table 9 writes them. Primaries other than BT.709 are converted to linear
BT.709 RGB (the primaries of envlights' Rec. 709 luminance) with ``colour.matrix_RGB_to_RGB``.

Decoding video goes through tables of these functions, made once by colour-science and cached
(:func:`transfer_table`), since evaluating them on every pixel (float64, with colour-science's checks) cost
10 - 17 ms a 320 x 240 frame:

- integer codes (RGB pixel formats, 8-bit camera pictures) are looked up in a table of ``2^bits`` entries, the
  function at ``code / (2^bits - 1)`` (:func:`codes_to_linear`): equal to :func:`to_linear` of the same signal,
  since the table is :func:`to_linear` on every code;
- the R'G'B' of Y'CbCr video is not a code (the inverse matrix mixes three codes), so it is interpolated
  linearly in a table of ``2^20 + 1`` entries (:func:`to_linear_table`): relative error under 2e-7 above
  1e-3 cd/m2 for ``pq`` and ``hlg`` (6e-7 for ``srgb``), measured on 2 million signals (tests/test_video.py
  bounds it by 1e-6).

``hlg-display`` is not a per-channel function (its OOTF scales by the pixel's luminance), so it is evaluated
directly; so is ``bt709`` for Y'CbCr video (:data:`INTERPOLATED`).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from ..errors import EnvlightsError

#: Transfer functions :func:`to_linear` knows.
TRANSFERS = ("pq", "hlg", "hlg-display", "srgb", "bt709", "bt1886", "gamma22", "linear")

#: Primaries :func:`primaries_matrix` knows, with their colour-science names.
PRIMARIES = {"bt2020": "ITU-R BT.2020", "bt709": "ITU-R BT.709", "p3": "P3-D65", "dci-p3": "DCI-P3",
             "smpte170m": "SMPTE C", "bt470bg": "EBU Tech. 3213-E", "smpte240m": "SMPTE 240M"}

#: FFmpeg ``AVColorTransferCharacteristic`` codes (as PyAV's ``color_trc``) to our names.
TRC_CODES = {1: "bt709", 6: "bt709", 14: "bt709", 15: "bt709", 13: "srgb", 4: "gamma22", 8: "linear",
             16: "pq", 18: "hlg"}

#: FFmpeg ``AVColorPrimaries`` codes to our names.
PRIMARY_CODES = {1: "bt709", 9: "bt2020", 12: "p3", 11: "dci-p3", 6: "smpte170m", 5: "bt470bg", 7: "smpte240m"}

#: FFmpeg ``AVColorSpace`` (matrix coefficients) codes to ``(Kr, Kb)`` (BT.2020 NCL, BT.709, BT.601, 240M, FCC).
MATRIX_CODES = {9: (0.2627, 0.0593), 1: (0.2126, 0.0722), 5: (0.299, 0.114), 6: (0.299, 0.114),
                7: (0.212, 0.087), 4: (0.30, 0.11)}

#: Nominal peak (cd/m2) that HLG scene light 1.0 is scaled to: the BT.2100 reference display's.
HLG_PEAK = 1000.0

#: Default peak (cd/m2) of display-referred SDR video: signal 1.0.
SDR_PEAK = 100.0

#: Intervals of the table that continuous signals (the R'G'B' of Y'CbCr video) are interpolated in: a power of
#: two, so that ``signal * TABLE_INTERVALS`` is exact in float32.
TABLE_INTERVALS = 1 << 20

#: Transfer functions that act on each channel alone (the ones a table can stand for).
PER_CHANNEL = tuple(t for t in TRANSFERS if t != "hlg-display")

#: Those smooth enough to interpolate: colour-science's BT.709 inverse OETF steps by 0.3 % where its two pieces
#: meet (signal 0.0812), which interpolation would smear over one interval (1e-3 relative error there).
INTERPOLATED = tuple(t for t in PER_CHANNEL if t != "bt709")


def _colour():
    import colour   # imported on first use: colour-science takes a while to import

    return colour


def to_linear(signal, transfer: str, peak: float | None = None) -> np.ndarray:
    """Non-linear R'G'B' signal in [0, 1] to linear light (cd/m2), float32, by the named transfer function.

    ``peak`` scales the relative functions (``hlg``: default 1000; SDR: default 100); ``pq`` and ``hlg-display``
    are absolute already and take no ``peak``.
    """
    if transfer not in TRANSFERS:
        raise EnvlightsError(f"unknown transfer function '{transfer}' (expected one of {', '.join(TRANSFERS)})")
    v = np.clip(np.asarray(signal, dtype=np.float32), 0.0, 1.0)
    models = _colour().models
    if transfer in ("pq", "hlg-display"):
        if peak is not None:
            raise EnvlightsError(f"--peak does not apply to the absolute transfer function '{transfer}'")
        out = models.eotf_ST2084(v) if transfer == "pq" else models.eotf_BT2100_HLG(v, L_B=0.0, L_W=HLG_PEAK)
        return np.asarray(out, dtype=np.float32)
    if transfer == "hlg":
        out, default = models.oetf_inverse_BT2100_HLG(v), HLG_PEAK
    elif transfer == "srgb":
        out, default = models.eotf_sRGB(v), SDR_PEAK
    elif transfer == "bt709":
        out, default = models.oetf_inverse_BT709(v), SDR_PEAK
    elif transfer == "bt1886":
        out, default = models.eotf_BT1886(v), SDR_PEAK
    elif transfer == "gamma22":
        out, default = np.power(v, np.float32(2.2)), SDR_PEAK
    else:
        out, default = v, SDR_PEAK
    scale = default if peak is None else float(peak)
    if not scale > 0:
        raise EnvlightsError(f"--peak must be positive, got {peak}")
    return np.asarray(out, dtype=np.float32) * np.float32(scale)


@lru_cache(maxsize=16)
def transfer_table(transfer: str, peak: float | None, entries: int) -> np.ndarray:
    """:func:`to_linear` at the ``entries`` signals ``k / (entries - 1)`` (float32, cd/m2), computed once and cached.

    Read-only. ``transfer`` must act on each channel alone (not ``hlg-display``).
    """
    if transfer not in PER_CHANNEL:
        raise EnvlightsError(f"no table for the transfer function '{transfer}' (not a per-channel function)")
    signal = np.arange(entries, dtype=np.float32) / np.float32(entries - 1)
    table = to_linear(signal, transfer, peak)
    table.setflags(write=False)
    return table


@lru_cache(maxsize=16)
def _interp_table(transfer: str, peak: float | None):
    table = transfer_table(transfer, peak, TABLE_INTERVALS + 1)
    pairs = np.empty((TABLE_INTERVALS + 1, 2), np.float32)    # value and slope side by side: one cache line
    pairs[:, 0] = table
    pairs[:-1, 1] = np.diff(table)
    pairs[-1, 1] = 0.0
    pairs.setflags(write=False)
    return pairs


def codes_to_linear(codes, code_max: int, transfer: str, peak: float | None = None) -> np.ndarray:
    """Integer codes ``0 .. code_max`` (signal ``code / code_max``) to linear light by a table lookup (float32).

    Equal to ``to_linear(codes / code_max, transfer, peak)`` (the table holds :func:`to_linear` of every code);
    ``hlg-display`` (not per channel) is evaluated directly.
    """
    codes = np.asarray(codes)
    if transfer not in PER_CHANNEL:
        return to_linear(codes.astype(np.float32) / np.float32(code_max), transfer, peak)
    table = transfer_table(transfer, None if peak is None else float(peak), int(code_max) + 1)
    return table[np.minimum(codes, code_max)] if codes.dtype.kind == "u" else table[np.clip(codes, 0, code_max)]


def to_linear_table(signal, transfer: str, peak: float | None = None) -> np.ndarray:
    """:func:`to_linear` by linear interpolation in a table of ``TABLE_INTERVALS + 1`` signals (float32).

    For the continuous R'G'B' of Y'CbCr video (module doc for the error). Signals outside [0, 1] are clipped, as
    :func:`to_linear` clips them; NaN is taken as 0. ``hlg-display`` (not per channel) and ``bt709`` (a step where
    its pieces meet) are evaluated directly.
    """
    if transfer not in INTERPOLATED:
        return to_linear(signal, transfer, peak)
    pairs = _interp_table(transfer, None if peak is None else float(peak))
    v = np.ascontiguousarray(signal, dtype=np.float32)
    out = np.empty(v.shape, np.float32)
    _interp_kernel(v.reshape(-1), pairs, out.reshape(-1))
    return out


@njit(cache=True, nogil=True)
def _interp_kernel(v, pairs, out):
    """:func:`_lookup` on every value, NaN as 0. One pass (the numpy form, with its two gathers and temporaries,
    took 40 ms on a 1280 x 720 frame of noise)."""
    for k in range(v.shape[0]):
        x = v[k]
        out[k] = _lookup(pairs, x if x == x else np.float32(0.0))


def ycbcr_to_linear(planes, bits: int, full_range: bool, kr: float, kb: float, transfer: str,
                    peak: float | None = None, matrix=None) -> np.ndarray:
    """Y'CbCr code planes to linear light in one pass: :func:`ycbcr_to_rgb`, :func:`to_linear_table`, then
    ``matrix`` (3 x 3, to BT.709; negative results set to 0), float32 ``(H, W, 3)``.

    Parameters
    ----------
    planes : ndarray (H, W, 3) uint16
        Y', Cb, Cr as ``yuv444p16le`` holds them: the ``bits``-bit codes times ``2^(16 - bits)``.
    bits, full_range, kr, kb
        As :func:`ycbcr_to_rgb`.
    transfer : str
        One of :data:`INTERPOLATED`.
    peak : float, optional
        As :func:`to_linear`.
    matrix : ndarray (3, 3), optional
        :func:`primaries_matrix` (None: BT.709, no conversion).
    """
    if transfer not in INTERPOLATED:
        raise EnvlightsError(f"no interpolation table for the transfer function '{transfer}'")
    pairs = _interp_table(transfer, None if peak is None else float(peak))
    m = np.eye(3) if matrix is None else np.asarray(matrix, dtype=np.float64)
    out = np.empty(planes.shape[:-1] + (3,), np.float32)
    p = np.ascontiguousarray(planes)
    _ycbcr_kernel(p.reshape(-1, 3), np.float32(2.0 ** (bits - 16)), bool(full_range), np.float32(2 ** bits - 1),
                  np.float32(2 ** (bits - 1)), np.float32(2 ** (bits - 8)), np.float32(kr), np.float32(kb),
                  np.float32(2.0 * (1.0 - kr)), np.float32(2.0 * (1.0 - kb)), np.float32(1.0 - kr - kb),
                  pairs, m.astype(np.float32), matrix is not None, out.reshape(-1, 3))
    return out


@njit(cache=True, nogil=True, inline="always")
def _lookup(pairs, v):
    """``value[i] + f slope[i]`` at ``clip(v, 0, 1) * TABLE_INTERVALS = i + f``."""
    t = min(max(v, np.float32(0.0)), np.float32(1.0)) * np.float32(TABLE_INTERVALS)
    i = min(int(t), TABLE_INTERVALS - 1)
    return pairs[i, 0] + (t - np.float32(i)) * pairs[i, 1]


@njit(cache=True, nogil=True, error_model="numpy")
def _ycbcr_kernel(p, shift, full, top, half, q, kr, kb, ar, ab, kg, pairs, m, convert, out):
    """:func:`ycbcr_to_rgb`'s float32 operations in its order, the interpolation of :func:`to_linear_table`, the
    matrix: one pass over the pixels (the numpy form took 40 - 60 ms a 1280 x 720 frame)."""
    c16, c128, c219, c224 = np.float32(16.0), np.float32(128.0), np.float32(219.0), np.float32(224.0)
    zero = np.float32(0.0)
    for k in range(p.shape[0]):
        y = np.float32(p[k, 0]) * shift
        cb = np.float32(p[k, 1]) * shift
        cr = np.float32(p[k, 2]) * shift
        if full:
            yn, cbn, crn = y / top, (cb - half) / top, (cr - half) / top
        else:
            yn = (y / q - c16) / c219
            cbn, crn = (cb / q - c128) / c224, (cr / q - c128) / c224
        r = yn + ar * crn
        b = yn + ab * cbn
        g = (yn - kr * r - kb * b) / kg
        lr, lg, lb = _lookup(pairs, r), _lookup(pairs, g), _lookup(pairs, b)
        if convert:
            v0 = m[0, 0] * lr + m[0, 1] * lg + m[0, 2] * lb
            v1 = m[1, 0] * lr + m[1, 1] * lg + m[1, 2] * lb
            v2 = m[2, 0] * lr + m[2, 1] * lg + m[2, 2] * lb
            out[k, 0] = v0 if v0 > zero else zero
            out[k, 1] = v1 if v1 > zero else zero
            out[k, 2] = v2 if v2 > zero else zero
        else:
            out[k, 0], out[k, 1], out[k, 2] = lr, lg, lb


def primaries_matrix(primaries: str) -> np.ndarray | None:
    """The 3 x 3 matrix from linear RGB of ``primaries`` to linear BT.709 RGB (``None`` for BT.709 itself)."""
    if primaries not in PRIMARIES:
        raise EnvlightsError(f"unknown primaries '{primaries}' (expected one of {', '.join(PRIMARIES)})")
    if primaries == "bt709":
        return None
    colour = _colour()
    spaces = colour.RGB_COLOURSPACES
    return np.asarray(colour.matrix_RGB_to_RGB(spaces[PRIMARIES[primaries]], spaces["ITU-R BT.709"]))


def ycbcr_to_rgb(y, cb, cr, bits: int, full_range: bool, kr: float, kb: float) -> np.ndarray:
    """Integer Y'CbCr codes of ``bits`` bits (arrays of one shape) to non-linear R'G'B' in [0, 1], ``(..., 3)``.

    The inverse of BT.2100's non-constant-luminance ``Y' = Kr R' + Kg G' + Kb B'``,
    ``Cb = (B' - Y') / (2 (1 - Kb))``, ``Cr = (R' - Y') / (2 (1 - Kr))``, after removing the quantisation of the
    range (limited or full).
    """
    y = np.asarray(y, dtype=np.float32)
    cb = np.asarray(cb, dtype=np.float32)
    cr = np.asarray(cr, dtype=np.float32)
    if full_range:
        top = np.float32(2 ** bits - 1)
        yn, cbn, crn = y / top, (cb - 2 ** (bits - 1)) / top, (cr - 2 ** (bits - 1)) / top
    else:
        q = np.float32(2 ** (bits - 8))
        yn = (y / q - 16.0) / 219.0
        cbn, crn = (cb / q - 128.0) / 224.0, (cr / q - 128.0) / 224.0
    kg = 1.0 - kr - kb
    r = yn + np.float32(2.0 * (1.0 - kr)) * crn
    b = yn + np.float32(2.0 * (1.0 - kb)) * cbn
    g = (yn - np.float32(kr) * r - np.float32(kb) * b) / np.float32(kg)
    return np.clip(np.stack([r, g, b], axis=-1), 0.0, 1.0)


def encode_pq(luminance) -> np.ndarray:
    """The PQ inverse EOTF (cd/m2 to signal in [0, 1]), for making test and preview videos."""
    return np.asarray(_colour().models.eotf_inverse_ST2084(np.asarray(luminance, dtype=np.float64)))
