"""Progressive point sequences on the unit square, the inputs of the inverse-CDF warp.

The 'progressive' lights for ``n`` points are the first ``n`` lights for any ``N > n`` points, so the points come
from a *sequence*: ``sequence(name, n)[:k]`` equals ``sequence(name, k)`` exactly, and every prefix should be well
spread. Three sequences are offered, each as a :class:`scipy.stats.qmc.QMCEngine` with ``random(n)``, ``reset()``
and ``fast_forward(n)`` (:class:`~envlights.sampling.Halton`, :class:`~envlights.sampling.Sobol`,
:class:`~envlights.sampling.BlueNoise`, defined in :mod:`envlights.sampling._engines`); :func:`sequence` is the
one-call convenience and :func:`make_engine` gives the engine of a name:

``'halton'``
    The unscrambled Halton sequence in bases 2 and 3 [1]_ (:class:`scipy.stats.qmc.Halton`), without its first
    point ``(0, 0)`` (a corner of the square: the nadir of the octahedral map).
``'sobol'``
    Owen-scrambled Sobol' points [2]_ [3]_ (:class:`scipy.stats.qmc.Sobol`, ``scramble=True``), seeded by
    ``seed``. Any ``n`` may be drawn; the balance properties of the Sobol' net hold exactly only for powers of two.
``'bluenoise'``
    A precomputed progressive blue-noise sequence of 16384 points (``data/bluenoise.npy``, built by
    ``scripts/make_bluenoise.py``; its cost: docs/timings.md), relaxed by Lloyd's method [4]_ on the **sphere** through the
    equal-area octahedral map [5]_ (:func:`envlights.sphere.square_to_sphere`), so that neighbours across the
    folds of the square's edges push each other too. It is built level by level (sizes ``2^l``, earlier levels
    fixed, new points started farthest point first), with the dipole and quadrupole of every level cancelled
    (what equal-weight lights need to integrate a cosine lobe) and the new points of each level ordered farthest
    point first [6]_ with herding on those moments, so that every prefix is well spread and balanced. Normalised
    by the spacing ``sqrt(4 pi / K)`` of K equal-area cells, the minimum geodesic distance of every prefix is at
    least 0.62 (Halton's falls to 0.05) and the covering radius of the prefixes 0.7 to 0.98 (Halton 0.9 to 1.5).
    The seed system [7]_ relaxed a Halton sequence once by Lloyd's method; this one is progressive. On the
    hemisphere (``square_to_hemisphere``) the square's border is the horizon and does not wrap: the points are
    uniform there too, but not optimised for it.

References
----------
.. [1] J. H. Halton, "On the efficiency of certain quasi-random sequences of points in evaluating
   multi-dimensional integrals", Numerische Mathematik 2, 1960.
.. [2] I. M. Sobol', "On the distribution of points in a cube and the approximate evaluation of integrals",
   USSR Computational Mathematics and Mathematical Physics 7(4), 1967.
.. [3] A. B. Owen, "Scrambling Sobol' and Niederreiter-Xing points", Journal of Complexity 14(4), 1998.
.. [4] S. P. Lloyd, "Least squares quantization in PCM", IEEE Transactions on Information Theory 28(2), 1982.
.. [5] P. Clarberg, "Fast equal-area mapping of the (hemi)sphere using SIMD", Journal of Graphics Tools 13(3), 2008.
.. [6] T. F. Gonzalez, "Clustering to minimize the maximum intercluster distance", Theoretical Computer Science 38,
   1985.
.. [7] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005.
"""
from __future__ import annotations

from functools import cache
from importlib import resources

import numpy as np

from ..errors import EnvlightsError

__all__ = ["SEQUENCES", "sequence", "make_engine", "bluenoise_length", "shipped_bluenoise", "check_count"]

SEQUENCES = ("halton", "sobol", "bluenoise")

_BLUENOISE_FILE = "bluenoise.npy"


@cache
def shipped_bluenoise() -> np.ndarray:
    """The shipped blue-noise points, float64 ``(16384, 2)``, read-only: the package file, loaded once."""
    with resources.files("envlights.data").joinpath(_BLUENOISE_FILE).open("rb") as f:
        points = np.load(f, allow_pickle=False)
    points = np.ascontiguousarray(points, dtype=np.float64)
    points.setflags(write=False)
    return points


def bluenoise_length() -> int:
    """Number of points in the shipped blue-noise sequence (the largest ``n`` for ``sequence('bluenoise', n)``)."""
    return int(shipped_bluenoise().shape[0])


def check_count(name: str, n) -> int:
    """``n`` as an int if ``name`` is a known sequence and ``n`` a count of points it can give, else EnvlightsError."""
    if name not in SEQUENCES:
        raise EnvlightsError(f"unknown sequence {name!r} (expected one of {', '.join(SEQUENCES)})")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise EnvlightsError(f"number of points must be an integer, got {n!r}")
    n = int(n)
    if n < 1:
        raise EnvlightsError(f"number of points must be at least 1, got {n}")
    if name == "bluenoise" and n > bluenoise_length():
        raise EnvlightsError(f"sequence 'bluenoise' has {bluenoise_length()} points, {n} requested "
                             f"(use 'halton' or 'sobol' for more)")
    return n


def make_engine(name: str, seed: int = 0):
    """The :class:`scipy.stats.qmc.QMCEngine` of the 2D sequence ``name``, at its first point.

    ``'halton'``: :class:`~envlights.sampling.Halton`; ``'sobol'``: :class:`~envlights.sampling.Sobol` with
    ``seed``; ``'bluenoise'``: :class:`~envlights.sampling.BlueNoise` (``seed`` ignored by the deterministic two).
    """
    check_count(name, 1)
    from . import _engines     # scipy.stats is slow to import (docs/timings.md): paid on first use only

    if name == "halton":
        return _engines.Halton()
    if name == "sobol":
        return _engines.Sobol(seed=int(seed))
    return _engines.BlueNoise()


def sequence(name: str, n: int, seed: int = 0) -> np.ndarray:
    """The first ``n`` points of a progressive 2D point sequence on the unit square.

    Parameters
    ----------
    name : str
        One of :data:`SEQUENCES`: ``'halton'``, ``'sobol'`` or ``'bluenoise'``.
    n : int
        Number of points, at least 1 (at most 16384, the shipped length, for ``'bluenoise'``).
    seed : int, optional
        Seed of the scrambling of ``'sobol'`` (passed to :class:`scipy.stats.qmc.Sobol`); ignored by the
        deterministic ``'halton'`` and ``'bluenoise'``. Default 0.

    Returns
    -------
    numpy.ndarray
        Points of shape ``(n, 2)``, float64, in ``[0, 1)``. The sequence is progressive: for ``k <= n``,
        ``sequence(name, n, seed)[:k]`` equals ``sequence(name, k, seed)`` exactly.

    Raises
    ------
    EnvlightsError
        For an unknown ``name``, ``n < 1``, or ``n`` beyond the shipped length of ``'bluenoise'``.

    Notes
    -----
    ``make_engine(name, seed).random(n)``: a new engine every call, so ``'halton'`` and ``'sobol'`` pay
    scipy's engine set-up each time. Code that asks for points again and again (every frame of a video) holds
    an engine instead, or a :class:`~envlights.sampling.Sampler`, whose :meth:`~envlights.sampling.Sampler.points`
    keeps one per sequence. ``'halton'`` is :class:`scipy.stats.qmc.Halton` ``(d=2, scramble=False)`` after
    ``fast_forward(1)``, which skips the point ``(0, 0)``; ``'sobol'`` is :class:`scipy.stats.qmc.Sobol`
    ``(d=2, scramble=True, seed=seed)`` (scipy's warning that the balance properties need ``n`` to be a power
    of two is silenced); ``'bluenoise'`` is a copy of the first ``n`` shipped points.

    References
    ----------
    .. [1] J. H. Halton, "On the efficiency of certain quasi-random sequences of points in evaluating
       multi-dimensional integrals", Numerische Mathematik 2, 1960.
    .. [2] A. B. Owen, "Scrambling Sobol' and Niederreiter-Xing points", Journal of Complexity 14(4), 1998.
    .. [3] S. P. Lloyd, "Least squares quantization in PCM", IEEE Transactions on Information Theory 28(2), 1982.

    Examples
    --------
    >>> from envlights.sampling import sequence
    >>> sequence("halton", 3)
    array([[0.5       , 0.33333333],
           [0.25      , 0.66666667],
           [0.75      , 0.11111111]])
    >>> bool((sequence("bluenoise", 100)[:10] == sequence("bluenoise", 10)).all())
    True
    """
    n = check_count(name, n)
    if name == "bluenoise":           # no engine needed: a copy of the shipped prefix (and no scipy import)
        return shipped_bluenoise()[:n].copy()
    return make_engine(name, seed).random(n)


class PointSource:
    """What a sampler of a video holds: one sequence engine per sequence, kept with the points it drew.

    :meth:`points` gives the same points as :func:`sequence` ``(name, n, seed)``, but the engine
    (:func:`make_engine`) is made once per holder, so every later frame of a video gets its prefix for the price of
    a copy. :class:`~envlights.sampling.Sampler` and :class:`~envlights.sampling.FlowSampler` are point sources.
    """

    def points(self, sequence: str, n: int, seed: int = 0) -> np.ndarray:
        """The first ``n`` points ``(n, 2)`` of the progressive sequence ``sequence`` (seeded for 'sobol')."""
        n = check_count(sequence, n)
        key = (sequence, int(seed) if sequence == "sobol" else 0)
        engines = self.__dict__.setdefault("_engines", {})
        engine = engines.get(key)
        if sequence == "bluenoise":      # the shipped points themselves, held: no engine, no scipy.stats import
            if engine is None:
                engine = engines[key] = shipped_bluenoise()
            return engine[:n].copy()
        if engine is None:
            engine = engines[key] = make_engine(sequence, seed)
        return engine.reset().random(n)
