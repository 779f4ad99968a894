"""Calibration of a dual fish-eye camera from one of its frames: both circles and the lenses' relative rotation.

1. **Circles** -- each half of the frame holds one lens's circle: :func:`~envlights.video.find_image_circle` on
   the left half (front lens) and on the right half (back lens), each alone (the other half dark).
2. **Back-to-back** -- the nominal rig of ../shared/CONVENTIONS.md: front along +z, back along -z, both upright.
3. **Relative rotation** -- refined by direct alignment of the overlapping radiance: both lenses see the ring
   about the horizon of their axes, so the back lens's rotation ``R`` (the front lens defines the rig) and the
   log gain ``g`` between them minimise ``sum_i (log Y_front(d_i) - log Y_back(R, d_i) - g)^2`` over fixed
   directions ``d_i`` of the ring, each lens read bilinearly in its own log-luminance image. Gauss-Newton on the
   rotation vector and ``g`` (numerical Jacobian), coarse to fine over Gaussian-blurred images (sigma 8 to 0.7
   pixels, each circle blurred alone, normalised by its blurred mask so that the dark surround does not leak into
   the ring at the rim; a pyramid that brings a few degrees of error within reach of the finest level), the
   residuals trimmed
   at each step (the 10 % largest dropped: an edge seen past the circle's rim, a clipped sun).

References
----------
.. [1] B. D. Lucas, T. Kanade, "An iterative image registration technique with an application to stereo
   vision", IJCAI 1981 (direct alignment of image intensities).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..colour import LUMINANCE
from ..errors import EnvlightsError
from ..maps import DualFisheye, Lens, bilinear, lens_pixel
from ..sphere import fibonacci_sphere
from ._calibration import Calibration, find_image_circle

#: Blur (sigma, pixels of the frame) of each level of the alignment, coarse to fine.
LEVELS = (8.0, 4.0, 2.0, 1.0, 0.7)


@dataclass
class DualCalibration:
    """What :func:`calibrate_dual` found: the calibration and how well the overlap agrees."""

    calibration: Calibration
    rotation_deg: float          # the back lens's refined rotation from the nominal rig (degrees)
    gain_ev: float               # the back lens's gain against the front one (EV)
    residual: float              # RMS of the log2-luminance differences over the ring after alignment
    samples: int                 # ring directions used


def _rodrigues(w) -> np.ndarray:
    a = float(np.linalg.norm(w))
    if a < 1e-15:
        return np.eye(3)
    k = np.asarray(w, dtype=np.float64) / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * kx + (1 - np.cos(a)) * kx @ kx


def find_circles(rgb, threshold=None):
    """``((cx, cy, r) front, (cx, cy, r) back)`` of a dual fish-eye frame: one circle in each half."""
    img = np.asarray(rgb, dtype=np.float32)
    h, w = img.shape[:2]
    half = w // 2
    out = []
    for k in range(2):
        part = np.zeros_like(img)
        cols = slice(0, half) if k == 0 else slice(half, w)
        part[:, cols] = img[:, cols]
        try:
            out.append(find_image_circle(part, _half_threshold(img[:, cols]) if threshold is None else threshold))
        except EnvlightsError as exc:
            raise EnvlightsError(f"{('front (left)', 'back (right)')[k]} circle: {exc}") from None
    return tuple(out)


def _half_threshold(half) -> float:
    """Luminance above which a pixel of one half of a dual frame is inside its circle: four times the half's 10th
    percentile (a half is a square about its circle: a fifth of it is the dark surround, its noise floor), and at
    least 1e-4 of the 95th percentile of the lit pixels (a surround that is exactly black).

    Not :func:`find_image_circle`'s default (0.5 % of the 95th percentile): an HDR frame's dark ground is often
    below that (courtyard: 14 % of the front circle, its whole lower rim, so the lit region was a half disc)."""
    lum = np.asarray(half, dtype=np.float32) @ LUMINANCE.astype(np.float32)
    pos = lum[lum > 0]
    if pos.size == 0:
        raise EnvlightsError("image circle: the frame is black")
    return max(1e-4 * float(np.percentile(pos, 95)), 4.0 * float(np.percentile(lum, 10)))


class _Ring:
    """Log luminance of both lenses at the ring directions, for one blur level."""

    def __init__(self, projection, lum, dirs, shape):
        self.projection, self.lum, self.dirs, self.shape = projection, lum, dirs, shape
        xf, yf, ok_f = lens_pixel(projection, dirs, 0, *shape)
        self.front = bilinear(lum, xf, yf)
        self.ok_front = ok_f & self._off_rim(0, xf, yf)

    def _off_rim(self, k, x, y):
        lens = self.projection.lenses(*self.shape)[k]
        return np.hypot(x - lens.cx, y - lens.cy) <= lens.radius - 2.0

    def back(self, projection):
        xb, yb, ok = lens_pixel(projection, self.dirs, 1, *self.shape)
        ok &= self._off_rim(1, xb, yb)
        return bilinear(self.lum, xb, yb), ok


def calibrate_dual(rgb, fov: float = 190.0, model: str = "equidistant", threshold=None, refine: bool = True,
                   samples: int = 400_000, iterations: int = 12) -> DualCalibration:
    """A dual fish-eye camera's calibration from one frame (module doc): circles, then the relative rotation.

    Parameters
    ----------
    rgb : array (H, W, 3)
        A frame of the camera (linear radiance), front circle on the left.
    fov, model : float, str
        Each lens's field of view (degrees) and model (the ideal ones; a calibrated model is given in the file).
    threshold : float, optional
        Luminance above which a pixel is inside a circle (:func:`find_image_circle`).
    refine : bool
        Refine the back lens's rotation from the overlap (else the nominal back-to-back rig).
    """
    img = np.asarray(rgb, dtype=np.float32)
    h, w = img.shape[:2]
    (fx, fy, fr), (bx, by, br) = find_circles(img, threshold)
    front = Lens(fx, fy, fr, float(fov), model)
    back = Lens(bx, by, br, float(fov), model)
    proj = DualFisheye(front=front, back=back)
    proj.check(h, w, "calibration")
    gain, residual, used = 0.0, float("nan"), 0
    if refine:
        back, gain, residual, used = _refine(img, proj, samples, iterations)
        proj = replace(proj, back=back)
    angle = float(np.degrees(np.arccos(np.clip((np.trace(back.matrix) - 1) / 2, -1.0, 1.0))))
    cal = Calibration(projection="dual-fisheye", lenses=(proj.front, proj.back))
    return DualCalibration(cal, angle, gain, residual, used)


def _refine(img, proj, samples, iterations):
    import cv2

    h, w = img.shape[:2]
    lum = img @ LUMINANCE.astype(np.float32)
    floor = max(float(np.percentile(lum[lum > 0], 1)) if np.any(lum > 0) else 1e-6, 1e-12)
    log = np.log2(np.maximum(lum, floor)).astype(np.float32)
    front, back = proj.lenses(h, w)
    d = fibonacci_sphere(samples)
    t_front = np.arccos(np.clip(d[:, 2], -1, 1))
    t_back = np.pi - t_front
    band = (t_front <= front.half) & (t_back <= back.half + np.radians(3.0))  # the ring, and the 3 degrees past
    dirs = d[band]
    if len(dirs) < 100:
        raise EnvlightsError("calibration: the two lenses' fields of view do not overlap (fov under 180 degrees?)")
    base = back.matrix
    theta = np.zeros(4)                                         # rotation vector (rad), log2 gain
    inside = (proj.lens_pixels(h, w) >= 0).astype(np.float32)
    for sigma in LEVELS:
        # blurred inside the circles only (normalised by the blurred mask): the dark outside does not leak in
        blur = cv2.GaussianBlur(log * inside, (0, 0), sigma) / np.maximum(cv2.GaussianBlur(inside, (0, 0), sigma),
                                                                        1e-6)
        ring = _Ring(proj, blur.astype(np.float32), dirs, (h, w))

        def residuals(p, keep=None):
            lens = replace(back, rotation=tuple((_rodrigues(p[:3]) @ base).ravel()))
            vals, ok = ring.back(replace(proj, back=lens))
            r = ring.front - vals - p[3]
            ok &= ring.ok_front
            return r, ok

        for _ in range(iterations):
            r, ok = residuals(theta)
            if np.count_nonzero(ok) < 50:
                raise EnvlightsError("calibration: too little of the overlap ring is seen by both lenses")
            keep = ok & (np.abs(r - np.median(r[ok])) <= np.percentile(np.abs(r[ok] - np.median(r[ok])), 90))
            jac = np.empty((np.count_nonzero(keep), 4))
            step = np.array([1e-4, 1e-4, 1e-4, 1e-3])
            for j in range(4):
                e = np.zeros(4)
                e[j] = step[j]
                rp, _ = residuals(theta + e)
                rm, _ = residuals(theta - e)
                jac[:, j] = (rp[keep] - rm[keep]) / (2 * step[j])
            delta, *_ = np.linalg.lstsq(jac, -r[keep], rcond=None)
            turn = np.linalg.norm(delta[:3])
            if turn > np.radians(0.5):                    # a trust region: at most half a degree a step
                delta = delta * (np.radians(0.5) / turn)
            cost = float(np.mean(r[keep] ** 2))
            for _ in range(5):                           # and only a step that lowers the cost (halved if not)
                r_new, ok_new = residuals(theta + delta)
                kept = keep & ok_new
                if np.any(kept) and float(np.mean(r_new[kept] ** 2)) <= cost:
                    break
                delta = delta / 2
            theta = theta + delta
            if np.linalg.norm(delta[:3]) < np.radians(0.002):
                break
    r, ok = residuals(theta)
    back = replace(back, rotation=tuple(float(v) for v in (_rodrigues(theta[:3]) @ base).ravel()))
    return back, float(theta[3]), float(np.sqrt(np.mean(r[ok & ring.ok_front] ** 2))), int(np.count_nonzero(ok))
