"""The environment map: an HDR image, its projection and an optional rotation.

:class:`EnvMap` is the one input type of envlights. It knows every pixel's direction and solid angle, so its
integral ``total_rgb = integral L dw`` (map pixel units x sr) and the exact irradiance of :mod:`envlights.metrics`
are sums over pixels, whatever the projection (../shared/CONVENTIONS.md).
"""
from __future__ import annotations

import os
from functools import cached_property
from pathlib import Path

import numpy as np
from numba import njit

from ..colour import LUMINANCE, luminance
from ..errors import EnvlightsError
from ..io import clamp_invalid, read_hdr
from ..sphere import latlong_pixel_solid_angle, latlong_to_direction, rotation_matrix
from ._projections import LatLong, make_projection, pixel_solid_angles, subsamples
from ._reduce import block_factor, reduce_blocks, reduce_latlong, working_height
from ._resample import latlong_cell, splat_matrix

@njit(cache=True)
def _luminance_total(rgb, sa, coef):
    """Every pixel's luminance (float32) and the map's ``sum_p L_p omega_p`` (float64), one pass over ``(N, 3)``."""
    lum = np.empty(rgb.shape[0], np.float32)
    total = np.zeros(3)
    for p in range(rgb.shape[0]):
        r, g, b = rgb[p, 0], rgb[p, 1], rgb[p, 2]
        lum[p] = coef[0] * r + coef[1] * g + coef[2] * b
        w = sa[p]
        if w != 0:
            total[0] += w * r
            total[1] += w * g
            total[2] += w * b
    return lum, total


#: What depends on a map's size, projection and rotation only (shared by :meth:`EnvMap.with_rgb`).
_GEOMETRY = ("solid_angles", "_solid_angles32", "directions", "_subsample_cache", "_lloyd_cache", "_latlong_cache")


class EnvMap:
    """An HDR environment map.

    Parameters
    ----------
    rgb : array (H, W, 3)
        Linear radiance. Negative and non-finite values are clamped to 0 with a warning.
    projection : projection object, optional
        :class:`~envlights.maps.LatLong` (default), ``Fisheye`` or ``Angular``.
    rotation : array (3, 3), optional
        World rotation: the map shows in direction ``R d`` what its image shows in direction ``d``.
    name : str
        The file name or a label, used in messages and in light-set files (``source``).

    Notes
    -----
    A map of more than :attr:`WORKING_PIXELS` pixels is sampled through :attr:`working`, its energy-exact
    reduction to that size (:meth:`reduced`): the sampling domain, the Lloyd points and the classic extractors read
    the working map, and none of the full-resolution geometry (:attr:`directions`, :attr:`solid_angles`,
    :meth:`subsamples`) is built. :attr:`rgb`, :meth:`lookup` and :attr:`total_rgb` stay at full resolution.

    Examples
    --------
    A grey lat-long map: its integral is ``4 pi`` sr times its radiance; row 0 looks at the zenith (+y).

    >>> import numpy as np
    >>> from envlights import EnvMap
    >>> grey = EnvMap(np.full((64, 128, 3), 0.5, np.float32), name="grey")
    >>> (grey.total_rgb / (4 * np.pi)).round(6).tolist()
    [0.5, 0.5, 0.5]
    >>> grey.directions[0, 0].round(3).tolist(), grey.lookup([[0.0, 1.0, 0.0]]).tolist()
    ([0.001, 1.0, -0.025], [[0.5, 0.5, 0.5]])
    """

    #: Maps of more pixels than this (2048 x 1024) are sampled through :attr:`working`. The sampling domain's
    #: default resolution tops out at 1024 x 1024 cells (:func:`envlights.sampling.default_resolution`) for any map
    #: of 2048 x 1024 pixels or more, and a 2048 x 1024 pixel is already about as small as such a cell.
    WORKING_PIXELS = 2048 * 1024

    #: ``(H, W)`` of the map this one was reduced from (:meth:`reduced`); None for a map read or made as it is.
    source_shape = None

    def __init__(self, rgb, projection=None, rotation=None, name: str = "map"):
        rgb = np.asarray(rgb, dtype=np.float32)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise EnvlightsError(f"{name}: expected an (H, W, 3) RGB image, got shape {rgb.shape}")
        self.name = str(name)
        self.projection = projection if projection is not None else LatLong()
        self.projection.check(rgb.shape[0], rgb.shape[1], self.name)
        self.rgb = clamp_invalid(rgb, self.name)
        self.rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        if not self.total_luminance > 0:
            raise EnvlightsError(f"{self.name}: the map is black (no light to make lights from)")

    # ----------------------------------------------------------------------------------------- construction
    @classmethod
    def from_file(cls, path: str | os.PathLike, projection: str = "latlong", rotate=None, layer: str | None = None,
                  **params) -> "EnvMap":
        """Read a map from an EXR, HDR or PFM file.

        ``projection`` is 'latlong', 'fisheye' (params ``cx, cy, radius, fov, model``) or 'angular'
        (``cx, cy, radius``); ``rotate`` is ``(yaw, pitch, roll)`` in degrees (see
        :func:`~envlights.sphere.rotation_matrix`); ``layer`` names the OpenEXR layer or part to read (see
        :func:`~envlights.io.read_hdr`).
        """
        rgb = read_hdr(path, layer=layer)
        proj = make_projection(projection, **params)
        rot = None if rotate is None else rotation_matrix(*rotate)
        return cls(rgb, proj, rot, name=Path(path).name)

    def rotated(self, rotation) -> "EnvMap":
        """The same map turned by a further world rotation (3 x 3 matrix)."""
        out = EnvMap.__new__(EnvMap)
        out.name, out.projection, out.rgb = self.name, self.projection, self.rgb
        out.rotation = np.asarray(rotation, dtype=np.float64) @ self.rotation
        for key in ("source_shape", "solid_angles"):      # independent of the rotation
            if key in self.__dict__:
                out.__dict__[key] = self.__dict__[key]
        if self.__dict__.get("_working", self) is not self:        # the reduction does not depend on the rotation
            out.__dict__["_working"] = self.working.rotated(rotation)
        return out

    def with_rgb(self, rgb) -> "EnvMap":
        """A map of the same projection, rotation and size with new pixel values (a new video frame, say)."""
        rgb = np.asarray(rgb, dtype=np.float32)
        if rgb.shape != self.rgb.shape:
            raise EnvlightsError(f"{self.name}: new pixels have shape {rgb.shape}, expected {self.rgb.shape}")
        out = EnvMap.__new__(EnvMap)
        out.name, out.projection, out.rotation = self.name, self.projection, self.rotation
        out.rgb = clamp_invalid(rgb, self.name)
        # share the geometry caches: they depend on the size and projection only. The solid angles are made here
        # once (a map at working size needs them for its total), so that every frame of a video holds the same array
        if self.shape[0] * self.shape[1] <= self.WORKING_PIXELS:
            self.solid_angles  # noqa: B018 -- computed for the cache
            self.directions  # noqa: B018 -- likewise: every frame made from this one shares them
        for key in ("_subsample_cache", "_lloyd_cache", "_latlong_cache"):   # one dict every derived frame fills
            self.__dict__.setdefault(key, {})
        for key in _GEOMETRY + ("source_shape",):
            if key in self.__dict__:
                out.__dict__[key] = self.__dict__[key]
        if self.__dict__.get("_working", self) is not self:        # its working map will share the old one's
            out._working_template = self.working
        return out

    # ----------------------------------------------------------------------------------------- working size
    def reduced(self, max_pixels: int) -> "EnvMap":
        """This map reduced to at most ``max_pixels`` pixels, conserving its energy; itself if it is that small.

        A lat-long map becomes the largest ``h x 2h`` lat-long map that fits; a fish-eye or probe image is summed
        over ``b x b`` blocks (the circle's centre and radius divided by ``b``). Every reduced pixel's energy
        ``integral L dw`` is the sum of the energies of the source pixels or parts of pixels it covers, so
        ``total_rgb`` is kept to float rounding (:mod:`envlights.maps._reduce`). The pixels are read in one
        pass (lat-long) or in bands of rows: no full-resolution geometry or copy of the image is made. Same name
        and rotation; :attr:`source_shape` says what it was reduced from.
        """
        h, w = self.shape
        if h * w <= int(max_pixels):
            return self
        sa = None
        if self.is_latlong:
            rgb, proj = reduce_latlong(self.rgb, working_height(max_pixels)), LatLong()
        else:
            rgb, proj, sa = reduce_blocks(self.rgb, self.projection, block_factor(h, w, max_pixels))
        out = EnvMap.__new__(EnvMap)
        out.name, out.projection, out.rotation, out.rgb = self.name, proj, self.rotation, rgb
        out.source_shape = self.source_shape or (h, w)
        if sa is not None:      # the block sums of the source pixels' solid angles: total_rgb kept exactly
            out.__dict__["solid_angles"] = sa
        return out

    @property
    def working(self) -> "EnvMap":
        """The map the samplers read: :meth:`reduced` to :attr:`WORKING_PIXELS` (``self`` for a map that small).

        A reduced map is made once and kept; ``self`` is not stored in ``self`` (that reference cycle would keep
        every video frame alive until the cyclic garbage collector ran: memory growing with the frame rate)."""
        out = self.__dict__.get("_working")
        if out is not None:
            return out
        out = self.reduced(self.WORKING_PIXELS)
        if out is self:
            self.__dict__.pop("_working_template", None)
            return self
        template = self.__dict__.pop("_working_template", None)
        if template is not None and out is not self and template.shape == out.shape:
            for key in _GEOMETRY:              # a new video frame: the reduced geometry is the same
                if key in template.__dict__:
                    out.__dict__.setdefault(key, template.__dict__[key])
        self.__dict__["_working"] = out
        return out

    # ----------------------------------------------------------------------------------------- geometry
    @property
    def shape(self):
        return self.rgb.shape[:2]

    @property
    def is_latlong(self) -> bool:
        return self.projection.kind == "latlong"

    @cached_property
    def solid_angles(self) -> np.ndarray:
        """Solid angle of every pixel (sr), ``(H, W)``; 0 for pixels outside a fisheye or probe circle."""
        h, w = self.shape
        if self.is_latlong:
            return self.projection.pixel_solid_angles(h, w)
        return pixel_solid_angles(self.projection, h, w, k=4)

    @cached_property
    def directions(self) -> np.ndarray:
        """World direction of every pixel centre, ``(H, W, 3)``."""
        h, w = self.shape
        y, x = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
        d, _ = self.projection.to_direction(x, y, h, w)
        return d @ self.rotation.T

    def subsamples(self, k: int):
        """``k x k`` sub-samples a pixel: world directions (M, 3), solid-angle weights (M,), flat pixel index (M,)."""
        cache = self.__dict__.setdefault("_subsample_cache", {})
        if k not in cache:
            d, wts, pix = subsamples(self.projection, *self.shape, k)
            cache[k] = (d @ self.rotation.T, wts, pix)
        return cache[k]

    # ----------------------------------------------------------------------------------------- radiometry
    @cached_property
    def luminance(self) -> np.ndarray:
        """Rec. 709 luminance of every pixel, ``(H, W)`` (float32, as the pixels)."""
        if self._one_pass:
            self._luminance_and_total()
            return self.__dict__["luminance"]
        return self.rgb @ LUMINANCE.astype(np.float32)

    @property
    def _one_pass(self) -> bool:
        """Whether luminance and total come from one compiled pass over the pixels (a video frame's size, not
        lat-long: its total needs no pixel's solid angle)."""
        return (not self.is_latlong and self.rgb.ndim == 3 and self.rgb.dtype == np.float32
                and self.rgb.flags.c_contiguous and self.shape[0] * self.shape[1] <= self.WORKING_PIXELS)

    def _luminance_and_total(self) -> None:
        lum, total = _luminance_total(self.rgb.reshape(-1, 3), self._solid_angles32.ravel(),
                                      LUMINANCE.astype(np.float32))
        self.__dict__.setdefault("luminance", lum.reshape(self.shape))
        self.__dict__.setdefault("total_rgb", total)

    @cached_property
    def total_rgb(self) -> np.ndarray:
        """The map's integral of radiance over the sphere, ``integral L dw`` (pixel units x sr), ``(3,)``.

        A lat-long map needs no geometry for it (one solid angle a row, summed in float32 by BLAS: relative rounding
        ~1e-7); a fish-eye or probe frame is summed in float64 in the same compiled pass that makes its
        :attr:`luminance` (a video frame's cost); a large one takes its working map's.
        """
        h, w = self.shape
        if self.is_latlong:          # one solid angle per row: a matrix-vector product over rows
            rows = latlong_pixel_solid_angle(h, w).astype(np.float32) @ self.rgb.reshape(h, w * 3)
            return rows.reshape(w, 3).sum(axis=0, dtype=np.float64)
        if self.working is not self:
            return self.working.total_rgb
        if self._one_pass:
            self._luminance_and_total()
            return self.__dict__["total_rgb"]
        return (self._solid_angles32 @ self.rgb.reshape(-1, 3)).astype(np.float64).ravel()

    @cached_property
    def _solid_angles32(self) -> np.ndarray:
        """:attr:`solid_angles` as one float32 row ``(1, H W)`` for :attr:`total_rgb` (shared by every frame)."""
        return self.solid_angles.astype(np.float32).reshape(1, -1)

    @property
    def total_luminance(self) -> float:
        return float(luminance(self.total_rgb))

    def lookup(self, directions) -> np.ndarray:
        """Radiance of the pixel seen in each world direction ``(..., 3)`` (nearest pixel; 0 outside the image)."""
        d = np.asarray(directions, dtype=np.float64) @ self.rotation   # R^T d, row vectors
        h, w = self.shape
        x, y, valid = self.projection.to_pixel(d, h, w)
        j = np.floor(x).astype(np.int64)
        i = np.floor(y).astype(np.int64)
        if self.is_latlong:
            j %= w
            i = np.clip(i, 0, h - 1)
        ok = valid & (i >= 0) & (i < h) & (j >= 0) & (j < w)
        out = np.zeros(d.shape[:-1] + (3,))
        out[ok] = self.rgb[i[ok], j[ok]]
        return out

    def to_latlong(self, width: int | None = None) -> "EnvMap":
        """This map resampled to an unrotated lat-long map of ``width x width / 2`` pixels, conserving energy.

        Sub-samples of every source pixel deposit their energy in the lat-long pixel they fall in; lat-long
        pixels that no sub-sample reaches (finer than the source) take the source radiance in their direction.
        A lat-long map without rotation is returned as it is. The classic extractors (median cut, variance
        minimisation, the lat-long CDF) read maps this way. A map larger than :attr:`WORKING_PIXELS` is read
        through :attr:`working` unless ``width`` asks for more than the working map has.
        """
        if self.working is not self and (width is None or width <= 2 * working_height(self.WORKING_PIXELS)):
            return self.working.to_latlong(width)
        if self.is_latlong and np.allclose(self.rotation, np.eye(3)) and (width is None or width == self.shape[1]):
            return self
        if width is None:
            # lat-long pixels at the equator as large as the source's mean pixel: (2 pi / W)(pi / H) = 4 pi^2 / W^2
            covered = float(self.solid_angles.sum())
            width = int(round(2.0 * np.pi * np.sqrt(np.count_nonzero(self.solid_angles) / covered)))
            width = max(16, width + width % 2)
        height = width // 2
        cache = self.__dict__.setdefault("_latlong_cache", {})     # shared by every frame of this geometry
        if width not in cache:
            mat = splat_matrix(self, lambda d: latlong_cell(d, height, width), height * width, k=4)
            empty = np.flatnonzero(mat.getnnz(axis=1) == 0)
            y, x = np.divmod(empty, width)
            cache.clear()                                           # one width at a time: bounded memory
            cache[width] = (mat, empty, latlong_to_direction((x + 0.5) / width, (y + 0.5) / height))
        mat, empty, empty_dirs = cache[width]
        energy = mat @ self.rgb.reshape(-1, 3).astype(np.float64)
        sa = LatLong().pixel_solid_angles(height, width).ravel()
        rgb = energy / sa[:, None]
        if len(empty):
            rgb[empty] = self.lookup(empty_dirs)
        return EnvMap(rgb.reshape(height, width, 3), LatLong(), None, name=self.name)

    def __repr__(self):
        h, w = self.shape
        src = "" if self.source_shape is None else f", reduced from {self.source_shape[1]}x{self.source_shape[0]}"
        return f"EnvMap({self.name!r}, {w}x{h}, {self.projection.kind}{src})"
