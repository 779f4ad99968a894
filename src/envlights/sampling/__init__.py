"""Sampling: progressive point sequences, the equal-area sampling domain of a map, and the continuous warp.

The seed system (Havran et al., EGSR 2005) turns a map's luminance into a 2D density over an equal-area square
(:class:`SamplingDomain`, :class:`Sampler`) and warps points of a progressive sequence (:func:`sequence`, or an
engine: :class:`Halton`, :class:`Sobol`, :class:`BlueNoise`) through its inverse CDF (:class:`Warp2D`) into
directions; :class:`FlowSampler` carries them along a transport flow instead (smooth frame to frame, for
video). The warp speaks pbrt-v4's verbs: ``sample(u) -> (p, pdf)``, ``pdf(p)``, ``invert(p)``, built on the
1D kernels :func:`sample_linear`, :func:`invert_linear_sample`, :func:`find_interval` and
:func:`find_blended_interval`.

The engines (``scipy.stats.qmc.QMCEngine`` subclasses) are loaded on first use: :mod:`scipy.stats` is slow to import (docs/timings.md) (docs/timings.md), which ``import envlights`` does not pay.
"""
from ._domain import DOMAINS, Sampler, SamplingDomain, default_domain, default_resolution, resampling_matrix
from ._flow import FlowSampler
from ._lock import MomentLock
from ._sequences import SEQUENCES, bluenoise_length, make_engine, sequence
from ._warp import Warp2D, find_blended_interval, find_interval, invert_linear_sample, sample_linear

_ENGINES = ("Halton", "Sobol", "BlueNoise")

__all__ = ["Sampler", "SamplingDomain", "DOMAINS", "default_domain", "default_resolution", "resampling_matrix",
           "Warp2D", "FlowSampler", "MomentLock", "sample_linear", "invert_linear_sample", "find_interval", "find_blended_interval",
           "sequence", "make_engine", "SEQUENCES", "bluenoise_length", *_ENGINES]


def __getattr__(name):
    if name in _ENGINES:
        from . import _engines

        return getattr(_engines, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_ENGINES))
