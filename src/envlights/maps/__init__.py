"""Environment maps: :class:`EnvMap` (an HDR image, its projection and rotation), the projections of
../shared/CONVENTIONS.md (lat-long, fish-eye, angular probe, dual fish-eye), the fish-eye lens models
(:class:`Lens`: equidistant, equisolid, OpenCV / Kannala-Brandt, double sphere) and energy-conserving resampling.

A map knows every pixel's direction and exact solid angle, so ``total_rgb = integral L dw`` and the ground truth
of :mod:`envlights.metrics` are sums over pixels whatever the projection.
"""
from ._balance import GainSmoother, LensBalance, balance_for, corrected, fit_vignetting, vignetting_factor
from ._dual import LENS_NAMES, DualFisheye, LatLongMerge, bilinear, lens_pixel
from ._envmap import EnvMap
from ._lenses import LENS_MODELS, Lens, LensFisheye, check_model, rho_of_theta
from ._projections import PROJECTIONS, Angular, Fisheye, LatLong, make_projection, subsamples
from ._reduce import block_factor
from ._resample import latlong_cell, splat_matrix
from ._shipped import shipped_maps

__all__ = ["EnvMap", "LatLong", "Fisheye", "Angular", "PROJECTIONS", "make_projection", "subsamples",
           "splat_matrix", "latlong_cell", "shipped_maps", "DualFisheye", "LENS_NAMES", "Lens", "LensFisheye",
           "LENS_MODELS", "check_model", "rho_of_theta", "LensBalance", "GainSmoother", "fit_vignetting", "balance_for", "corrected", "vignetting_factor", "bilinear", "lens_pixel", "LatLongMerge",
           "block_factor"]
