"""Ground truth and scores: the measuring instrument of envlights.

A light set stands in for a map. How well it does is measured on a fixed, well-spread set of unit vectors
(:func:`envlights.sphere.fibonacci_sphere`, :data:`NORMALS` of them) by comparing what the lights give with what the map gives:

* **Diffuse irradiance** ``E(n) = integral L(w) max(0, n . w) dw`` (map pixel units x sr), against
  :meth:`LightSet.irradiance <envlights.lights.LightSet.irradiance>`;
* **Glossy (normalised Phong) lobes** ``G_s(r) = (s + 1) / (2 pi) integral L(w) max(0, r . w)^s dw``
  (map pixel units), ``s`` in (8, 32, 128), against :meth:`LightSet.glossy <envlights.lights.LightSet.glossy>`.

The map is taken for what it is: each pixel a patch of constant radiance covering its exact part of the sphere
(../shared/CONVENTIONS.md). The integrals are computed over those patches without random sampling and, for
lat-long maps, to about 1e-9 relative or better (much finer than any light set's error), so that the metrics
measure the lights, not the instrument:

* :func:`exact_irradiance` -- every pixel away from the normal's horizon contributes ``L_p n . m_p`` with
  ``m_p = integral_p w dw`` its exact (closed-form) first moment; prefix sums along each row make that part
  ``O(normals x rows)``. The few pixels that straddle the horizon, where ``max(0, .)`` has its kink, are
  integrated exactly in phi (closed form) and by Gauss-Legendre in theta between the points where the horizon
  crosses the pixel's edges, where the integrand is smooth.
* :func:`exact_glossy` -- the map's spherical-harmonic coefficients, computed exactly for its piecewise-constant
  pixels (phi integrals in closed form by FFT, theta by Gauss-Legendre exact to rounding), times the Phong lobe's
  Funk-Hecke coefficients, which are known in closed form and vanish fast enough that truncation costs < 1e-11.

Other projections (fisheye, angular probe) are integrated over Gauss-Legendre sub-samples of each pixel in image
coordinates (weights = solid angle per unit image area); see the functions for their accuracy.

Video metrics (:mod:`._flicker`): :func:`shadow_probes`, :func:`video_truth`, :func:`flicker`, :func:`light_moves`,
:func:`video_scores` -- how much a video's lights flicker against the map's own changes; for lasting changes
(:mod:`._lasting`): :func:`lasting_truth`, :func:`lasting_scores` -- error, excess flicker, energetic light motion.

Metrics (:func:`relative_rms`, :func:`power_spread`, :func:`energy_error`) and :func:`evaluate` then compare a
light set with a :class:`GroundTruth`.

References
----------
.. [1] R. Ramamoorthi, P. Hanrahan, "An efficient representation for irradiance environment maps",
   SIGGRAPH 2001; and "On the relationship between radiance and irradiance: determining the illumination from
   images of a convex Lambertian object", JOSA A 18(10), 2001.
.. [2] R. Ramamoorthi, P. Hanrahan, "Frequency space environment map rendering", SIGGRAPH 2002 (Phong lobes in
   spherical harmonics, Funk-Hecke).
.. [3] P. Debevec, "A median cut algorithm for light probe sampling", SIGGRAPH 2005 poster (the light sets
   these metrics judge).
.. [4] J. Arvo, "Applications of irradiance tensors to the simulation of non-Lambertian phenomena",
   SIGGRAPH 1995 (first moments of a region of the sphere).
.. [5] A. Gonzalez, "Measurement of areas on a sphere using Fibonacci and latitude-longitude lattices",
   Mathematical Geosciences 42, 2010.
"""
from ._common import EXPONENTS, NORMALS, gauss_subsamples
from ._flicker import (ERROR_NORMALS, PROBES, ShadowProbes, VideoTruth, flicker, light_moves, shadow_probes,
                       video_scores, video_truth)
from ._glossy import direct_glossy, exact_glossy, latlong_sh_glossy, phong_coefficients
from ._irradiance import exact_irradiance
from ._latlong import latlong_first_moments
from ._lasting import (CUT_AXES, ENERGETIC, JUMP_DEG, LASTING_NORMALS, LastingTruth, brightest_region, cut_axes,
                       lasting_scores, lasting_truth, soft_cut)
from ._scores import energy_error, evaluate, image_error, power_spread, relative_rms
from ._truth import GroundTruth, ground_truth

__all__ = ["NORMALS", "EXPONENTS", "exact_irradiance", "exact_glossy", "direct_glossy", "latlong_sh_glossy",
           "phong_coefficients", "latlong_first_moments", "gauss_subsamples", "GroundTruth", "ground_truth",
           "relative_rms", "image_error", "power_spread", "energy_error", "evaluate",
           "ShadowProbes", "shadow_probes", "VideoTruth", "video_truth", "flicker", "light_moves", "video_scores",
           "PROBES", "ERROR_NORMALS", "LastingTruth", "lasting_truth", "lasting_scores", "cut_axes", "soft_cut",
           "brightest_region", "LASTING_NORMALS", "CUT_AXES", "ENERGETIC", "JUMP_DEG"]
