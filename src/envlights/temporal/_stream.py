"""A stream of video frames in, a stream of filtered light sets out, in constant memory."""
from __future__ import annotations

from collections import deque

import numpy as np

from ..colour import LUMINANCE
from ..errors import EnvlightsError
from ..lights import LightSet
from ._powers import BlockCache, cell_powers, density_powers, scaled_to
from ._table import DEFAULT_FILTER, make_filter
from ._tracking import Tracker

#: How a filtered set's rgb are made: 'method' -- the method's rgb, filtered with the directions and rescaled to
#: the map's total; 'cells' -- each light's (soft) Voronoi cell integral over its own frame (exact energy, follows
#: every change of the map at once, noise included, as the exact irradiance does); 'density' -- each light's soft
#: cell share of the flow warp's density (the map's luminance blurred by a flow cell) times the map's total, the
#: light's colour kept: the changes of the map under a light reach its power at once, as with 'cells', but a sun
#: smaller than the lights' spacing is shared by the lights about it as the flow spreads them, not given whole to
#: the nearest (which would flicker as it crosses shadow edges).
POWERS = ("method", "cells", "density")

#: The filters whose stream uses ``power='cells'`` under ``power='auto'``.
ADAPTIVE = ("one-euro", "kalman")

#: The method of a stream (and of ``envlights video``) by default: steady lights (:class:`SteadyLights`).
DEFAULT_METHOD = "steady"

#: The methods that make each frame's powers themselves and need no filter.
UNFILTERED = ("stable", "steady")


def default_filter(method: str) -> str:
    """What ``filter='default'`` means for ``method``: ``'none'`` for stable lights (their directions do not move
    and their powers are each frame's own), :data:`~envlights.temporal.DEFAULT_FILTER` for the others."""
    return "none" if method in UNFILTERED else DEFAULT_FILTER


class LightStream:
    """Filtered light sets of a video, frame by frame: light k is the same light in every output.

    Each pushed frame is sampled (:class:`~envlights.temporal.Tracker`: light k of this frame continues light k
    of the last), its state -- per light the direction, rgb and solid angle -- goes through the filter, and each
    filtered state comes out as a :class:`~envlights.lights.LightSet` of the frame it belongs to, ``delay`` frames
    after that frame went in. Filtered directions are renormalised (filter, then project back onto the sphere);
    rgb are clamped at 0 and each set is rescaled, channel by channel, so that its lights sum to the map's
    ``total_rgb`` of its own frame (the energy of a filtered set tracks the map's).

    Parameters
    ----------
    n : int
        Lights per frame.
    method : str
        Light method (:data:`~envlights.temporal.STREAM_METHODS`), default :data:`DEFAULT_METHOD` (``'steady'``).
    filter : str or LightFilter
        A name of :data:`envlights.temporal.FILTERS`, ``'default'`` (:func:`default_filter`: ``'none'`` for
        stable lights, :data:`~envlights.temporal.DEFAULT_FILTER` for the others) or a
        :class:`~envlights.temporal.LightFilter`.
    filter_options : dict, optional
        Keyword arguments of the filter's class.
    power : {'auto', 'method', 'cells', 'density'}
        How the output rgb are made (:data:`POWERS`): 'cells' and 'density' re-estimate each filtered light's
        power on the frame it belongs to (the directions are filtered, the powers follow the map); 'method'
        filters the method's own rgb with the directions. 'auto' (default): 'method' for stable lights (their
        powers are already each frame's cells); for the adaptive filters (:data:`ADAPTIVE`) 'density' with the
        flow warp and 'cells' otherwise; 'method' for the others (the seed's recipe; frame by frame as the method
        makes them).
    **method_options
        Passed to :class:`~envlights.temporal.Tracker` and the method (``sequence=``, ``warp=``, ...).

    Notes
    -----
    Memory: the filter's state (a ring buffer of ``order + 1`` states for the FIR) and, for the frames not yet
    output, their number, time, name and total (and, with ``power='cells'``, the frames themselves: ``delay + 1``
    of them at most). Frame times are taken as the
    filter is designed for (one step a frame); a source's frame rate does not change the taps.

    Examples
    --------
    >>> from envlights.video import SyntheticSource
    >>> stream = LightStream(8)                                  # stable lights, no filter
    >>> sets = []
    >>> for frame in SyntheticSource("turn", frames=3, width=64):
    ...     sets += stream.push(frame)                             # 0 or 1 set a frame (a delayed filter: later)
    >>> sets += stream.flush()
    >>> [(s.frame, len(s)) for s in sets]
    [(0, 8), (1, 8), (2, 8)]
    """

    def __init__(self, n: int, method: str = DEFAULT_METHOD, filter="default", filter_options=None,
                 power: str = "auto", **method_options):
        self.n = int(n)
        if self.n < 1:
            raise EnvlightsError(f"number of lights must be a positive integer, got {n!r}")
        self.method = method
        spec = default_filter(method) if isinstance(filter, str) and filter == "default" else filter
        self.filter = make_filter(spec, **(filter_options or {}))
        self.tracker = Tracker(self.n, method, **method_options)
        if power == "auto":
            power = "method" if self.filter.name not in ADAPTIVE or method in UNFILTERED else \
                "density" if self.tracker.warp == "flow" else "cells"
        if power not in POWERS:
            raise EnvlightsError(f"unknown power estimate '{power}' (expected auto or one of {', '.join(POWERS)})")
        if power == "density" and self.tracker.warp != "flow":
            raise EnvlightsError("power 'density' needs the flow warp (method progressive, warp flow)")
        self.power = power
        self._meta = deque()
        self._maps = deque()
        self._blocks = BlockCache()        # power 'cells': the frames' pixel blocks, kept while the geometry stays
        self._count = 0
        self._last_time = None

    @property
    def delay(self) -> int:
        """Frames an output lags its input: the output for frame t comes with the push of frame ``t + delay``."""
        return int(self.filter.delay)

    def push(self, frame) -> list:
        """Sample one :class:`~envlights.video.Frame` (or an :class:`~envlights.maps.EnvMap`); return the light sets
        now ready (0 or 1 of them), each with ``.frame`` the number of the frame it belongs to."""
        envmap = getattr(frame, "envmap", frame)
        index = getattr(frame, "index", self._count)
        raw = self.tracker(envmap)
        self._count += 1
        sa = raw.solid_angle if raw.solid_angle is not None else np.zeros(len(raw))
        # the powers filtered as shares of the frame's luminance (each output is scaled to its own frame's total):
        # a frame 100 x brighter than its neighbours would otherwise drive a filter's negative taps below zero
        y_total = float(np.asarray(envmap.total_rgb, dtype=np.float64) @ LUMINANCE)
        share = raw.rgb / (y_total if y_total > 0 else 1.0)
        state = np.concatenate([raw.directions, share, sa[:, None]], axis=1)
        self._meta.append((index, getattr(frame, "time", None), getattr(frame, "name", ""),
                           np.asarray(envmap.total_rgb, dtype=np.float64), envmap.name, raw.extra))
        time = getattr(frame, "time", None)
        dt = None if time is None or self._last_time is None else float(time) - self._last_time
        self._last_time = None if time is None else float(time)
        if self.power == "cells":
            self._maps.append(envmap)
        elif self.power == "density":
            self._maps.append(self.tracker._sampler.density_cells())             # the frames not yet output: delay + 1 of them at most
        out = self.filter.push(state, dt=dt)
        return [] if out is None else [self._emit(out)]

    def flush(self) -> list:
        """The light sets of the frames still held by the filter (call once at the end of the stream)."""
        out = [self._emit(x) for x in self.filter.flush()]
        self._meta.clear()
        self._maps.clear()
        return out

    def _emit(self, state) -> LightSet:
        index, time, name, total, source, extra = self._meta.popleft()
        d = state[:, :3]
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.where(norm > 0, d / np.where(norm > 0, norm, 1.0), np.array([0.0, 1.0, 0.0]))
        if self.power == "cells":                 # each light's Voronoi cell of its own frame: exact energy
            rgb, sa = cell_powers(self._maps.popleft(), d, cache=self._blocks)
        elif self.power == "density":             # the cell's share of the flow's (blurred) density, the colour kept
            dirs, mass, cell_sa = self._maps.popleft()
            y, sa = density_powers(dirs, mass, cell_sa, d)
            rgb = np.maximum(state[:, 3:6], 0.0)
            lum = rgb @ LUMINANCE
            chroma = np.where(lum[:, None] > 0, rgb / np.where(lum > 0, lum, 1.0)[:, None], 1.0)
            rgb = scaled_to(chroma * y[:, None], total)
        else:
            rgb = scaled_to(np.maximum(state[:, 3:6], 0.0), total)
            sa = np.maximum(state[:, 6], 0.0)
        info = {k: v for k, v in extra.items() if k in ("sequence", "colour", "domain", "warp")}
        info.update(filter=self.filter.name, delay=self.delay, power=self.power)
        if time is not None:
            info["time"] = float(time)
        return LightSet(d, rgb, sa, total, self.method, source, index, info)
