"""The bright peaks of a synthetic fish-eye frame, splatted exactly: a small sun keeps its energy in the frame.

A synthetic frame looks the source map up bilinearly at (sub-)pixel centres. That is accurate where the map is
smooth at the scale of a pixel, but a sun a few pixels wide is sampled at a handful of points: the frame's energy
is then off by the sampling error of those points (sunrise, a sun about 3 pixels wide: 0.24 % of the whole
map's irradiance without any noise, more than 256 lights' own error). A real camera's pixel integrates the
radiance over its footprint.

So the map is split, ``L = min(L, T) + max(L - T, 0)`` in luminance (each pixel keeps its colour), at a level
``T`` (``peak`` times the map's 99th luminance percentile): the first part, bounded by ``T``, is looked up as
before; the excess, a few hundred pixels of a sun or lamps, is splatted. Each excess pixel is cut into ``s x s``
sub-pixels (their exact lat-long solid angles: they sum to the pixel's), each sub-pixel's direction projected
into the frame; a dual fish-eye gives each lens the sub-pixel's energy times that lens's blend weight, so the
energies of both lenses sum to the sub-pixel's. A frame pixel ``p`` then shows ``E_p / omega_p``, ``E_p`` the
energy it received and ``omega_p`` its solid angle as the map reads it (:func:`envlights.maps.pixel_solid_angles`'s
sub-pixel rule, the blend weight included): ``sum_p L_p omega_p`` is the excess's energy, to float rounding,
wherever the camera sees it. The pixel's value is the mean radiance over its footprint (weighted by the blend
in a dual fish-eye's overlap ring), as a camera integrates it.
"""
from __future__ import annotations

import numpy as np

from ..colour import LUMINANCE
from ..sphere import latlong_to_direction

#: The split level, as a multiple of the map's 99th luminance percentile.
PEAK = 16.0
#: At most this many sub-pixels are splatted (the sub-pixels a side of an excess pixel shrink to fit, 2 to 16).
SPLAT_POINTS = 1 << 18


def _subpixel_solid_angles(projection, height: int, width: int, pixels: np.ndarray, k: int = 4) -> np.ndarray:
    """Solid angle (sr) of the flat frame ``pixels`` by the ``k x k`` sub-pixel rule of
    :func:`envlights.maps.pixel_solid_angles` (the Jacobian at the sub-pixel centres, blend weight included)."""
    i, j = np.divmod(np.asarray(pixels, dtype=np.int64), width)
    t = (np.arange(k) + 0.5) / k
    y = i[:, None, None] + t[None, :, None] + np.zeros((1, 1, k))
    x = j[:, None, None] + t[None, None, :] + np.zeros((1, k, 1))
    jac = projection.jacobian(x.ravel(), y.ravel(), height, width).reshape(len(i), k, k)
    return jac.sum(axis=(1, 2)) / (k * k)


class PeakSplat:
    """The split of one lat-long map ``(h, w, 3)`` and its excess's image in a fish-eye frame (module doc).

    Attributes
    ----------
    clipped : ndarray (h, w, 3) float32
        The map with every pixel's luminance limited to the split level (what the frame looks up).
    count : int
        Excess pixels (0: nothing is splatted; :meth:`image` gives None).
    """

    def __init__(self, latlong: np.ndarray, projection, height: int, width: int, camera_rotation,
                 peak: float = PEAK):
        from ..sphere import latlong_pixel_solid_angle

        self.projection, self.shape, self.camera = projection, (height, width), np.asarray(camera_rotation)
        y = latlong @ LUMINANCE.astype(np.float32)
        level = float(peak) * float(np.percentile(y, 99.0)) if peak else np.inf
        hot = np.flatnonzero(y.ravel() > level) if level > 0 else np.zeros(0, np.int64)
        self.count = len(hot)
        self.clipped = latlong
        self._cache = {}
        if not self.count:
            return
        hb, wb = y.shape
        flat = latlong.reshape(-1, 3)
        scale = (level / y.ravel()[hot]).astype(np.float32)
        self.clipped = latlong.copy()
        self.clipped.reshape(-1, 3)[hot] = flat[hot] * scale[:, None]
        excess = flat[hot].astype(np.float64) * (1.0 - scale[:, None])
        s = int(np.clip(np.sqrt(SPLAT_POINTS / self.count), 2, 16))
        i, j = np.divmod(hot, wb)
        t = (np.arange(s) + 0.5) / s
        v = (i[:, None, None] + t[None, :, None]) / hb + np.zeros((1, 1, s))      # (n, s rows, s cols)
        u = (j[:, None, None] + t[None, None, :]) / wb + np.zeros((1, s, 1))
        self._dirs = latlong_to_direction(u.ravel(), v.ravel())                     # the map's frame
        # each sub-row's exact band: 2 pi / (w s) (cos theta_top - cos theta_bottom); they sum to the pixel's
        edges = np.cos(np.pi * (i[:, None] + np.arange(s + 1)[None, :] / s) / hb)
        band = (edges[:, :-1] - edges[:, 1:]) * (2.0 * np.pi / (wb * s))           # (n, s)
        band *= (latlong_pixel_solid_angle(hb, wb)[i] / (s * band.sum(axis=1)))[:, None]   # exact to rounding
        self._energy = (excess[:, None, None, :] * band[:, :, None, None] * np.ones((1, 1, s, 1))).reshape(-1, 3)

    def image(self, rotation=None) -> np.ndarray | None:
        """The excess's radiance in the frame's pixels ``(H, W, 3)`` float32 with the map turned by ``rotation``
        (the frame's direction ``d`` showing the map's ``R^T d``; None: unturned), or None where nothing is
        splatted."""
        if not self.count:
            return None
        key = None if rotation is None else np.asarray(rotation, dtype=np.float64).tobytes()
        if key in self._cache:
            return self._cache[key]
        d = self._dirs if rotation is None else self._dirs @ np.asarray(rotation, dtype=np.float64).T
        d = d @ self.camera                               # world -> camera (the camera's rotation C: C^T w)
        h, w = self.shape
        pixels, energy = [], []
        if self.projection.kind == "dual-fisheye":
            from ..maps import lens_pixel

            weights = self.projection.weights(d, h, w)
            for k in range(2):
                x, y, ok = lens_pixel(self.projection, d, k, h, w)
                ok &= (weights[:, k] > 0) & (self.projection.assignment(x, y, h, w) == k)
                pixels.append(self._flat(x[ok], y[ok]))
                energy.append(self._energy[ok] * weights[ok, k][:, None])
        else:
            x, y, ok = self.projection.to_pixel(d, h, w)
            pixels.append(self._flat(x[ok], y[ok]))
            energy.append(self._energy[ok])
        pixels, energy = np.concatenate(pixels), np.concatenate(energy)
        keep = pixels >= 0
        where, inverse = np.unique(pixels[keep], return_inverse=True)
        e = np.stack([np.bincount(inverse, energy[keep][:, c], len(where)) for c in range(3)], axis=1)
        omega = _subpixel_solid_angles(self.projection, h, w, where)
        seen = omega > 0
        out = np.zeros((h * w, 3), np.float32)
        out[where[seen]] = (e[seen] / omega[seen, None]).astype(np.float32)
        out = out.reshape(h, w, 3)
        if rotation is None:
            self._cache[key] = out
        return out

    def _flat(self, x, y) -> np.ndarray:
        """Flat pixel index of pixel coordinates (-1 outside the frame)."""
        h, w = self.shape
        j, i = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        return np.where(inside, i * w + j, -1)
