"""Temporal coherence for HDR video: lights that do not jump when the lighting moves (issue 8).

- :class:`LightStream` -- frames in, filtered light sets out (light k the same light in every frame), constant
  memory;
- :class:`Tracker` -- each frame's raw lights in correspondence with the last frame's (progressive by
  construction, ``accurate`` warm-started, other methods matched by :func:`match_to`);
- :class:`SteadyLights` -- ``method='steady'``, the default: still while the sources stay, following (without
  jumps) once the map's energy has moved;
- :class:`StableLights` -- ``method='stable'``: directions fixed on the first frame's reference set, powers
  re-estimated every frame, a few tracked key lights for a sun;
- filters with their state carried frame to frame (:data:`FILTERS`, :func:`make_filter`): the seed's FIR and
  IIR presets, ``'none'``, and the adaptive ``'one-euro'`` and ``'kalman'`` that filter directions on the sphere.
"""
from ._adaptive import KalmanFilter, OneEuroFilter
from ._filters import FIR_TAPS, IIR_A, IIR_B, FIRFilter, IIRFilter, LightFilter, NoFilter
from ._stream import ADAPTIVE, DEFAULT_METHOD, POWERS, LightStream, cell_powers, default_filter
from ._table import DEFAULT_FILTER, FILTER_CLASSES, FILTERS, make_filter
from ._stable import STABLE_KEYS, STABLE_WIDTH, StableLights
from ._steady import ENERGETIC, SteadyLights, moved_share
from ._tracking import STREAM_METHODS, Tracker, match_to, reorder

__all__ = ["SteadyLights", "ENERGETIC", "moved_share", "StableLights", "STABLE_KEYS", "STABLE_WIDTH", "DEFAULT_METHOD", "default_filter", "STREAM_METHODS", "LightStream", "POWERS", "ADAPTIVE", "cell_powers", "OneEuroFilter", "KalmanFilter", "Tracker", "match_to", "reorder", "LightFilter", "NoFilter", "FIRFilter", "IIRFilter",
           "FIR_TAPS", "IIR_A", "IIR_B", "FILTERS", "FILTER_CLASSES", "DEFAULT_FILTER", "make_filter"]
