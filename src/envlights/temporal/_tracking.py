"""Correspondence of lights across frames: light k of one frame is light k of the next.

* ``progressive`` -- by construction: light k is sequence point k warped through each frame's CDF (or flow),
  one :class:`~envlights.sampling.Sampler` kept and updated frame to frame;
* ``accurate`` -- warm-started from the previous frame's lights (``init=``, 3 Lloyd iterations), so light k is
  the previous light k relaxed a little;
* ``steady`` -- by construction: the lights stay still, or take acceleration-limited Lloyd steps
  (:class:`~envlights.temporal.SteadyLights`);
* ``stable`` -- by construction: the reference lights never move and the key lights are warm-started
  (:class:`~envlights.temporal.StableLights`);
* any other method (``median-cut``, ``variance-min``, ``iid``, ``halton-latlong``) -- made afresh every frame,
  then matched to the previous frame's lights by the assignment of least total cost (Kuhn-Munkres / Jonker-
  Volgenant, :func:`scipy.optimize.linear_sum_assignment` [1]_): the cost of pairing new light i with old light j
  is ``1 - d_i . d_j`` plus ``power_weight`` times the squared difference of their luminances relative to the
  mean, and the new lights are reordered accordingly.

References
----------
.. [1] D. F. Crouse, "On implementing 2D rectangular assignment algorithms", IEEE Transactions on Aerospace and
   Electronic Systems 52(4), 2016 (the algorithm scipy implements).
"""
from __future__ import annotations

import numpy as np

from ..errors import EnvlightsError
from ..lights import METHODS, LightSet, accurate, generate_lights, progressive
from ..sampling import Sampler
from ._stable import StableLights
from ._steady import SteadyLights

#: The methods a stream takes: every one of :data:`envlights.lights.METHODS`, ``'stable'`` and ``'steady'``.
STREAM_METHODS = tuple(METHODS) + ("stable", "steady")


def match_to(previous: LightSet, current: LightSet, power_weight: float = 0.25) -> np.ndarray:
    """Order of ``current``'s lights that best continues ``previous``'s: ``current[order[k]]`` follows light k.

    Parameters
    ----------
    previous, current : LightSet
        Two sets of the same size.
    power_weight : float
        Weight of the luminance term against the angular term ``1 - cos``.

    Returns
    -------
    ndarray (n,) of int
    """
    from scipy.optimize import linear_sum_assignment

    if len(previous) != len(current):
        raise ValueError(f"cannot match {len(current)} lights to {len(previous)}")
    cost = 1.0 - previous.directions @ current.directions.T
    if power_weight:
        y0, y1 = previous.luminance, current.luminance
        scale = max(float(np.mean(y0)), 1e-300)
        cost = cost + power_weight * ((y0[:, None] - y1[None, :]) / scale) ** 2
    rows, cols = linear_sum_assignment(cost)
    order = np.empty(len(previous), dtype=np.int64)
    order[rows] = cols
    return order


def reorder(lights: LightSet, order) -> LightSet:
    """The set with its lights in the given order (same totals and keys)."""
    return LightSet(lights.directions[order], lights.rgb[order],
                    None if lights.solid_angle is None else lights.solid_angle[order], lights.total_rgb,
                    lights.method, lights.source, lights.frame, dict(lights.extra))


class Tracker:
    """Makes each frame's raw light set, in correspondence with the previous frame's.

    Parameters
    ----------
    n : int
        Lights per frame.
    method : str
        One of :data:`STREAM_METHODS`.
    **options
        Passed to the method. ``progressive`` also takes ``warp='flow'`` (default: the transport warp,
        :class:`~envlights.sampling.FlowSampler`, smooth from frame to frame) or ``'cdf'`` (the continuous
        inverse-CDF warp, :class:`~envlights.sampling.Sampler`, the core's frame-by-frame sampling) and the
        sampler's options (``domain``, ``resolution``, the flow's ``lock``, ``blur``, ...); matched methods take
        ``power_weight`` (see :func:`match_to`); ``stable`` takes ``keys``, ``spread_deg``, ``width`` and ``iterations``
        (:class:`~envlights.temporal.StableLights`).
    """

    def __init__(self, n: int, method: str = "progressive", **options):
        if method not in STREAM_METHODS:
            raise EnvlightsError(f"unknown method '{method}' (expected one of {', '.join(STREAM_METHODS)})")
        self.n = int(n)
        self.method = method
        self.options = dict(options)
        self.warp = self.options.pop("warp", "flow") if method == "progressive" else None
        self.power_weight = float(self.options.pop("power_weight", 0.25))
        self._sampler = None
        self._previous = None
        self._sampler_kw = {}
        self._stable = None
        if method in ("stable", "steady"):
            try:
                self._stable = (StableLights if method == "stable" else SteadyLights)(self.n, **self.options)
            except TypeError as exc:
                raise EnvlightsError(f"stable lights: {str(exc).split('() ')[-1]}") from None
        if method == "progressive":          # the sampler's options (domain, resolution, the flow's) go to it
            import inspect

            own = set(inspect.signature(progressive).parameters) - {"envmap", "n", "sampler", "domain"}
            self._sampler_kw = {k: v for k, v in self.options.items() if k not in own}
            self.options = {k: v for k, v in self.options.items() if k in own}

    def _sampler_for(self, envmap):
        if self._sampler is not None:
            try:
                return self._sampler.update(envmap)
            except EnvlightsError:
                pass                    # a frame of another geometry: start again
        if self.warp not in ("cdf", "flow"):
            raise EnvlightsError(f"unknown warp '{self.warp}' (expected flow or cdf)")
        if self.warp == "cdf":
            cls = Sampler
        else:
            from ..sampling import FlowSampler as cls
        try:
            self._sampler = cls(envmap, **self._sampler_kw)
        except TypeError as exc:
            raise EnvlightsError(f"progressive with the {self.warp} warp: {str(exc).split('() ')[-1]}") from None
        return self._sampler

    def __call__(self, envmap) -> LightSet:
        if self.method == "progressive":
            lights = progressive(envmap, self.n, sampler=self._sampler_for(envmap), **self.options)
        elif self.method in ("stable", "steady"):
            lights = self._stable(envmap)
        elif self.method == "accurate":
            lights = accurate(envmap, self.n, init=self._previous, **self.options)
        else:
            lights = generate_lights(envmap, self.n, self.method, **self.options)
            if self._previous is not None:
                lights = reorder(lights, match_to(self._previous, lights, self.power_weight))
        self._previous = lights
        return lights
