"""Filters over a stream of light sets, their state carried from frame to frame (constant memory).

Every filter works on a state array ``x`` of shape ``(n, 7)`` per frame -- for light k its direction (3, a unit
vector), its rgb (3) and its solid angle (1) -- and keeps only what it needs of the past (a ring buffer of
``order + 1`` frames for the FIR, a few arrays for the others), never the history. ``push(x)`` returns the
filtered state of the frame ``delay`` frames back, or ``None`` while the filter is still filling; ``flush()``
returns the states still held. A filtered direction is renormalised by the caller (filter then renormalise:
a weighted mean of nearby unit vectors, projected back onto the sphere).

Presets
-------
``'fir'``
    The seed system's FIR [1]_, order 8 at 22 Hz (pass 7 Hz, stop 9 Hz), the taps of issue 8:
    ``b0 = b8 = 0.06216, b1 = b7 = 0.01296, b2 = b6 = -0.13816, b3 = b5 = 0.28315, b4 = 0.65223``; linear phase,
    a delay of 4 frames. The taps sum to 1.09245, not 1 (a DC gain of 1.09): directions are renormalised and a
    set's rgb are rescaled to the map's total by :class:`~envlights.temporal.LightStream`, so the gain does not
    reach the lights. The stream starts with the first frame repeated into the past and ends with the last frame
    repeated into the future (one output per input).
``'iir'``
    A second-order Butterworth low-pass with the FIR's pass-band edge (7 Hz at 22 Hz,
    ``scipy.signal.butter(2, 7 / 11)``), direct form II transposed, its state started at the steady state of the
    first frame (``scipy.signal.lfilter_zi``); causal, output delay 0 (group delay about half a frame).
``'none'``
    Frame by frame, as sampled.

References
----------
.. [1] V. Havran, M. Smyk, G. Krawczyk, K. Myszkowski, H.-P. Seidel, "Interactive system for dynamic scene
   lighting using captured video environment maps", EGSR 2005 (FIR filtering of light positions and powers).
"""
from __future__ import annotations

import numpy as np

#: The seed's FIR taps (issue 8): order 8 at 22 Hz, pass 7 Hz, stop 9 Hz.
FIR_TAPS = np.array([0.06216, 0.01296, -0.13816, 0.28315, 0.65223, 0.28315, -0.13816, 0.01296, 0.06216])

#: The IIR preset: ``scipy.signal.butter(2, 7 / 11)`` (7 Hz at 22 Hz), numerator and denominator.
IIR_B = np.array([0.4306867771649877, 0.8613735543299754, 0.4306867771649877])
IIR_A = np.array([1.0, 0.5056149652003032, 0.21713214345964743])


class LightFilter:
    """Base of the stream filters: ``push`` one frame's state ``(n, 7)``, get the state ``delay`` frames back."""

    name = "filter"
    delay = 0

    def push(self, x: np.ndarray, dt: float | None = None):
        """Take one frame's state (``dt``: seconds since the last frame, where known); return a state or None."""
        raise NotImplementedError

    def flush(self) -> list:
        return []


class NoFilter(LightFilter):
    """Frame by frame: the state as sampled."""

    name = "none"

    def push(self, x, dt=None):
        return np.array(x, dtype=np.float64)


class FIRFilter(LightFilter):
    """A causal FIR ``y_t = sum_k b_k x_{t - k}`` reported for frame ``t - delay`` (a linear-phase filter's delay).

    Parameters
    ----------
    taps : array (L,)
        ``b_0 .. b_{L-1}`` (default the seed's :data:`FIR_TAPS`).
    delay : int, optional
        Frames the output lags the input (default ``(L - 1) // 2``, the delay of a symmetric filter).

    Notes
    -----
    A ring buffer of the last L states; the first state is repeated into the past (so the first output comes
    after ``delay`` frames, for frame 0) and ``flush`` repeats the last state into the future.
    """

    name = "fir"

    def __init__(self, taps=FIR_TAPS, delay: int | None = None):
        self.taps = np.asarray(taps, dtype=np.float64).ravel()
        self.delay = (len(self.taps) - 1) // 2 if delay is None else int(delay)
        self._buf = None
        self._pos = 0           # slot of the newest state
        self._count = 0         # frames pushed

    def _insert(self, x):
        if self._buf is None:
            self._buf = np.repeat(np.asarray(x, dtype=np.float64)[None], len(self.taps), axis=0)
            self._pos = 0
        else:
            self._pos = (self._pos + 1) % len(self.taps)
            self._buf[self._pos] = x

    def _output(self):
        # newest state at _pos: x_{t-k} sits at (_pos - k) mod L
        order = (self._pos - np.arange(len(self.taps))) % len(self.taps)
        return np.tensordot(self.taps, self._buf[order], axes=1)

    def push(self, x, dt=None):
        self._insert(x)
        self._count += 1
        return self._output() if self._count > self.delay else None

    def flush(self):
        out = []
        if self._buf is None:
            return out
        held = min(self.delay, self._count)       # frames pushed and not yet output
        last = self._buf[self._pos].copy()
        for _ in range(self.delay):               # output k of the flush is centred on frame count - 1 + k - delay:
            self._insert(last)                    # the last `held` are those frames' (a stream shorter than the
            out.append(self._output())            # delay too)
        self._buf, self._count = None, 0
        return out[self.delay - held:]


class IIRFilter(LightFilter):
    """A causal IIR ``a_0 y_t = sum b_k x_{t-k} - sum_{k>0} a_k y_{t-k}`` (direct form II transposed), delay 0.

    Parameters
    ----------
    b, a : arrays
        Numerator and denominator (default the :data:`IIR_B`, :data:`IIR_A` preset).

    Notes
    -----
    The state (``max(len(a), len(b)) - 1`` arrays of the frame's shape) filters the deviation from the first
    frame, which is the filter started at the first frame's steady state for a unit DC gain: a constant input
    gives exactly that input from frame 0, and pushing frames one by one equals
    ``scipy.signal.lfilter(b, a, X, axis=0, zi=lfilter_zi(b, a) * X[0])`` on the whole sequence.
    """

    name = "iir"
    delay = 0

    def __init__(self, b=IIR_B, a=IIR_A):
        b = np.asarray(b, dtype=np.float64).ravel()
        a = np.asarray(a, dtype=np.float64).ravel()
        m = max(len(a), len(b))
        self.b = np.pad(b, (0, m - len(b))) / a[0]
        self.a = np.pad(a, (0, m - len(a))) / a[0]
        self._z = None

    def push(self, x, dt=None):
        # filtered as the deviation from the first frame: a constant input gives exactly the first frame back
        # (the DC gain is 1), and the result equals lfilter with the steady-state zi of the first frame
        x = np.asarray(x, dtype=np.float64)
        if self._z is None:
            self._x0 = x.copy()
            self._z = np.zeros((len(self.b) - 1,) + x.shape)
        b, a, z = self.b, self.a, self._z
        dx = x - self._x0
        y = b[0] * dx + z[0]
        m = len(b)
        for k in range(m - 2):
            z[k] = b[k + 1] * dx + z[k + 1] - a[k + 1] * y
        z[m - 2] = b[m - 1] * dx - a[m - 1] * y
        return y + self._x0
