"""Exposure matching of a dual fish-eye's two lenses and their vignetting, frame by frame.

Each lens of a 360 camera meters on its own: one circle may read 0.5 EV brighter than the other, and an
auto-exposure step may change one of them between two frames. Both see the overlap ring, so the gain of the back
lens against the front one is measured there every frame: the ring is sampled at fixed directions (a Fibonacci
set of the directions both lenses see, off the last pixel of each circle), each lens read there bilinearly, and
the gain is a robust mean of the per-direction log ratios (median, then the mean of the ratios within 0.1 of it,
so a misregistered edge or a clipped pixel does not pull it). The log gain is smoothed over time (an
exponential average with factor ``smoothing``) except where it jumps by more than ``step_ev`` (an exposure step:
followed at once, so no frame is made with half a correction). The back lens is scaled to the front one (the
front lens is the reference of the calibration's ``scale``).

Vignetting: each lens's relative response ``V(r / R)`` (the calibration's ``vignetting`` polynomial, or one
fitted to a flat-field frame by :func:`fit_vignetting`) divides its pixels before the gain is measured.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..colour import LUMINANCE
from ..errors import EnvlightsError
from ..sphere import fibonacci_sphere
from ._dual import lens_pixel


class GainSmoother:
    """A log gain smoothed over frames: an exponential average (weight ``smoothing`` for the new frame), except a
    change of more than ``step_ev`` (an exposure step), which is taken at once. ``value`` is None before the first
    measurement."""

    def __init__(self, smoothing: float = 0.3, step_ev: float = 0.05):
        if not 0 < smoothing <= 1:
            raise EnvlightsError(f"gain smoothing must be in (0, 1], got {smoothing}")
        self.smoothing, self.step_ev, self.value = float(smoothing), float(step_ev), None

    def update(self, measured: float | None) -> float:
        """The smoothed value after a frame measuring ``measured`` (None: unknown, the last value is kept)."""
        if measured is None:
            return self.value or 0.0
        if self.value is None or abs(measured - self.value) > self.step_ev:
            self.value = measured
        else:
            self.value += self.smoothing * (measured - self.value)
        return self.value


class LensBalance:
    """Per-frame exposure matching (and vignetting correction) of a :class:`~envlights.maps.DualFisheye` frame.

    Parameters
    ----------
    projection : DualFisheye
    height, width : int
        The frames' size.
    smoothing : float
        Weight of a new frame's log gain in the running estimate (1 = no smoothing).
    step_ev : float
        A change of the measured gain larger than this (EV) is an exposure step, followed at once.
    match : bool
        Measure and apply the gain (False: only the vignetting correction).
    samples : int
        Directions of the Fibonacci set the overlap is taken from (about 9 % fall in a 10-degree ring).

    Attributes
    ----------
    gain_ev : float or None
        The back lens's gain applied to the last frame (EV, ``log2``); None before the first frame.
    measured_ev : float or None
        The last frame's own measurement (before smoothing).
    """

    def __init__(self, projection, height: int, width: int, smoothing: float = 0.3, step_ev: float = 0.05,
                 match: bool = True, samples: int = 200_000):
        self.projection, self.shape = projection, (height, width)
        self.match = bool(match)
        self.measured_ev = None
        self._smoother = GainSmoother(smoothing, step_ev)
        self._vignetting = vignetting_factor(projection, height, width)
        if projection.kind != "dual-fisheye":
            self.match, self._pairs = False, None
            return
        which = projection.lens_pixels(height, width)
        back = which == 1
        self._back_mask = back
        rows, cols = np.flatnonzero(back.any(axis=1)), np.flatnonzero(back.any(axis=0))
        front_box = (which == 0)[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1] if len(rows) else None
        self._back_box = None if front_box is None or front_box.any() else \
            (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        self._pairs = self._overlap(samples) if match else None

    def _overlap(self, samples):
        """Pixel coordinates in both lenses of the overlap directions: ``(xf, yf, xb, yb)``, or None."""
        h, w = self.shape
        d = fibonacci_sphere(samples)
        cols = []
        ok = np.ones(len(d), bool)
        for k, lens in enumerate(self.projection.lenses(h, w)):
            x, y, valid = lens_pixel(self.projection, d, k, h, w)
            r = np.hypot(x - lens.cx, y - lens.cy)
            ok &= valid & (r <= lens.radius - 1.5)          # off the circle's last pixel (partly covered)
            cols += [x, y]
        if np.count_nonzero(ok) < 16:
            return None
        order = np.argsort(np.floor(cols[1][ok]) * w + cols[0][ok], kind="stable")   # front pixels in memory order
        xf, yf, xb, yb = (c[ok][order] for c in cols)
        return bilinear_table(xf, yf, h, w), bilinear_table(xb, yb, h, w)

    def measure(self, rgb) -> float | None:
        """The back lens's gain against the front one in this frame (EV), from the overlap; None if unknown."""
        if self._pairs is None:
            return None
        flat = np.ascontiguousarray(rgb, dtype=np.float32).reshape(-1, 3)
        lum = LUMINANCE.astype(np.float32)
        front, back = (_table_luminance(flat, idx, wts, lum) for idx, wts in self._pairs)
        floor = 1e-6 * max(float(np.median(front)), float(np.median(back)), 1e-30)
        ok = (front > floor) & (back > floor)
        if np.count_nonzero(ok) < 16:
            return None
        r = np.log2(front[ok]) - np.log2(back[ok])
        m = float(np.median(r))
        near = np.abs(r - m) < 0.1
        return float(r[near].mean()) if np.any(near) else m

    def update(self, measured: float | None) -> float:
        """The smoothed gain (EV) after a frame whose own measurement is ``measured`` (None: keep the last)."""
        self.measured_ev = measured
        return self._smoother.update(measured)

    @property
    def gain_ev(self):
        return self._smoother.value

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        """The frame ``rgb`` ``(H, W, 3)`` with vignetting divided out and the back lens scaled (a new array)."""
        rgb = np.asarray(rgb, dtype=np.float32)
        if self._vignetting is None and self.match and self._back_box is not None:
            # the gain measured on the frame itself, then one pass: the back lens's box scaled, the rest copied
            g = np.float32(2.0 ** self.update(self.measure(rgb)))
            r, c = self._back_box
            out = np.empty_like(rgb)
            np.multiply(rgb[r, c], g, out=out[r, c])
            out[:r.start], out[r.stop:] = rgb[:r.start], rgb[r.stop:]
            out[r, :c.start], out[r, c.stop:] = rgb[r, :c.start], rgb[r, c.stop:]
            return out
        out = rgb * self._vignetting[..., None] if self._vignetting is not None else rgb.copy()
        if not self.match:
            return out
        g = np.float32(2.0 ** self.update(self.measure(out)))
        if g != 1:
            if self._back_box is not None:
                out[self._back_box] *= g
            else:
                out[self._back_mask] *= g
        return out


@njit(cache=True)
def _table_luminance(flat, idx, wts, lum):
    """``sum_k wts[k, n] Y(flat[idx[k, n]])`` for every column ``n`` of a :func:`bilinear_table` (float32): the
    luminance of a frame read bilinearly at the table's points, one pass over the four gathers."""
    out = np.zeros(idx.shape[1], np.float32)
    for n in range(idx.shape[1]):
        s = np.float32(0.0)
        for k in range(4):
            p = idx[k, n]
            s += wts[k, n] * (lum[0] * flat[p, 0] + lum[1] * flat[p, 1] + lum[2] * flat[p, 2])
        out[n] = s
    return out


def bilinear_table(x, y, height: int, width: int):
    """The four flat pixel indices ``(4, N)`` and weights ``(4, N)`` (float32) of :func:`bilinear` at pixel
    coordinates ``x, y``: a fixed set of directions read from every frame by four gathers (the table made once
    per calibration)."""
    fx = np.clip(np.asarray(x, dtype=np.float64) - 0.5, 0.0, width - 1.0)
    fy = np.clip(np.asarray(y, dtype=np.float64) - 0.5, 0.0, height - 1.0)
    j0 = np.minimum(fx.astype(np.int64), width - 2 if width > 1 else 0)
    i0 = np.minimum(fy.astype(np.int64), height - 2 if height > 1 else 0)
    ax, ay = fx - j0, fy - i0
    j1, i1 = np.minimum(j0 + 1, width - 1), np.minimum(i0 + 1, height - 1)
    idx = np.stack([i0 * width + j0, i0 * width + j1, i1 * width + j0, i1 * width + j1])
    wts = np.stack([(1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay]).astype(np.float32)
    return idx, wts


def _lenses_and_pixels(projection, height, width):
    """The lenses of a fish-eye or dual fish-eye projection and each pixel's lens (-1: none)."""
    if projection.kind == "dual-fisheye":
        return projection.lenses(height, width), projection.lens_pixels(height, width)
    lens = projection.lens(height, width)
    y, x = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    return (lens,), np.where(np.hypot(x - lens.cx, y - lens.cy) <= lens.radius, 0, -1).astype(np.int8)


def vignetting_factor(projection, height: int, width: int) -> np.ndarray | None:
    """``1 / V`` per pixel ``(H, W)`` float32 of the lenses' vignetting laws; None where no lens has one."""
    if not any(getattr(lens, "vignetting", ()) for lens in _lens_list(projection, height, width)):
        return None
    lenses, which = _lenses_and_pixels(projection, height, width)
    y, x = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    inv = np.ones((height, width), np.float32)
    for k, lens in enumerate(lenses):
        if lens.vignetting:
            sel = which == k
            v = lens.vignetting_at(x[sel], y[sel])
            if np.any(v <= 0):
                raise EnvlightsError(f"lens {k}: the vignetting law is not positive inside the circle")
            inv[sel] = (1.0 / v).astype(np.float32)
    return inv


def _lens_list(projection, height, width):
    if projection.kind == "dual-fisheye":
        return projection.lenses(height, width)
    return (projection,) if projection.kind == "fisheye" else ()


def balance_for(projection, height: int, width: int):
    """A :class:`LensBalance` for frames of this projection, or None where there is nothing to correct (a
    lat-long or probe map, a fish-eye without a vignetting law)."""
    if projection.kind == "dual-fisheye":
        return LensBalance(projection, height, width)
    if vignetting_factor(projection, height, width) is not None:
        return LensBalance(projection, height, width, match=False)
    return None


def corrected(envmap):
    """A still map with its lenses' vignetting divided out and a dual fish-eye's back lens matched to the front."""
    balance = balance_for(envmap.projection, *envmap.shape)
    return envmap if balance is None else envmap.with_rgb(balance(envmap.rgb))


def fit_vignetting(flat, projection, degree: int = 3) -> tuple:
    """Vignetting polynomials ``(v1, v2, ...)`` of each lens from a flat-field frame (a uniform field).

    Each lens's pixels (off the last two pixels of the circle) are fitted by least squares with
    ``c0 V(q) = c0 (1 + v1 q^2 + ... + v_degree q^(2 degree))``, ``c0`` the field's level (so the law's value at
    the centre is 1 by construction, not by the mean of the central pixels).
    Returns one tuple of coefficients per lens (front, back).
    """
    img = np.asarray(flat, dtype=np.float64)
    lum = img @ LUMINANCE if img.ndim == 3 else img
    h, w = lum.shape
    which = projection.lens_pixels(h, w)
    y, x = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    out = []
    for k, lens in enumerate(projection.lenses(h, w)):
        q = np.hypot(x - lens.cx, y - lens.cy) / lens.radius
        sel = (which == k) & (q <= 1.0 - 2.0 / lens.radius)
        centre = sel & (q < 0.1)
        if not np.any(centre) or not lum[centre].mean() > 0:
            raise EnvlightsError("flat field: a lens's centre is dark (not a flat-field frame)")
        a = np.stack([q[sel] ** (2 * i) for i in range(degree + 1)], axis=1)    # c0 (1 + v1 q^2 + ...)
        coef, *_ = np.linalg.lstsq(a, lum[sel] / lum[centre].mean(), rcond=None)
        out.append(tuple(float(c / coef[0]) for c in coef[1:]))
    return tuple(out)
