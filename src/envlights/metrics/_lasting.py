"""Video metrics for lasting changes (issue 15): error, excess flicker, and how far the lights that matter move.

Three figures of a video's light sets against the exact lighting of each frame (its own pixels):

* **error** -- the relative RMS (:func:`relative_rms`) of the irradiance luminance ``E(n)`` over
  :data:`LASTING_NORMALS` Fibonacci normals, against the exact point rule over the frame's pixels
  ``sum_p Y_p omega_p max(0, n . w_p)``, the mean over frames;
* **excess flicker** -- for each of :data:`CUT_AXES` random axes ``a``, the share of the lights' luminance beyond
  a soft half-space cut, ``V = sum_i Y_i s(a . d_i) / sum_i Y_i`` with ``s`` going linearly from 0 to 1 across
  +-:data:`CUT_RAMP_DEG` degrees about the angle ``acos(`` :data:`CUT_COS` ``)`` from ``a``, and the same share
  ``V*`` of the frame's pixels (weights ``Y_p omega_p``); the excess is the mean over frames and axes of
  ``max(0, |V[t+1] - V[t]| - |V*[t+1] - V*[t]|)``: what the lights flicker beyond what the lighting itself does.
  A light crossing the cut moves a share of the set's luminance from one side to the other, as a light crossing
  an occluder's edge moves a shadow; powers that follow the map exactly add nothing;
* **light motion** -- per frame step, the largest angle moved by a light carrying at least
  :data:`ENERGETIC` of the set's luminance (in either frame), beside the angle the ground truth's own brightest
  region moved (:func:`brightest_region`): a jump is a move of more than :data:`JUMP_DEG` degrees that the
  brightest region did not make.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..colour import LUMINANCE
from ..sphere import fibonacci_sphere, normalize
from ._flicker import cosine_weights, lit_pixels
from ._scores import relative_rms

#: Normals of the error, axes of the cut, the cut's cosine and half-ramp, what counts as energetic, and a jump.
LASTING_NORMALS = 500
CUT_AXES = 200
CUT_COS = 0.3
CUT_RAMP_DEG = 3.0
ENERGETIC = 0.02
JUMP_DEG = 3.0


def cut_axes(count: int = CUT_AXES, seed: int = 0) -> np.ndarray:
    """``count`` random unit axes (uniform on the sphere, fixed ``seed``), ``(count, 3)``."""
    return normalize(np.random.default_rng(seed).standard_normal((count, 3)))


def soft_cut(axes, directions) -> np.ndarray:
    """``s(a . d)`` for axes ``(A, 3)`` and directions ``(M, 3)``: ``(A, M)`` float32, 1 well inside the cut
    (angle from ``a`` below ``acos(CUT_COS) - CUT_RAMP_DEG``), 0 well outside, linear in the angle between."""
    c = np.clip(np.asarray(axes, np.float32) @ np.asarray(directions, np.float32).reshape(-1, 3).T, -1.0, 1.0)
    edge = np.float32(np.arccos(CUT_COS))
    ramp = np.float32(np.radians(CUT_RAMP_DEG))
    return np.clip((edge + ramp - np.arccos(c)) / (2 * ramp), 0.0, 1.0)


def brightest_region(directions, energy) -> np.ndarray:
    """Direction of the brightest region of a frame: the energy centroid of the points whose energy (luminance
    times solid angle, ``(M,)``) is at least half the largest, ``(3,)`` (+y for a black frame)."""
    e = np.asarray(energy, dtype=np.float64)
    if not e.size or not e.max() > 0:
        return np.array([0.0, 1.0, 0.0])
    w = np.where(e >= 0.5 * e.max(), e, 0.0)
    m = w @ np.asarray(directions, np.float64).reshape(-1, 3)
    n = np.linalg.norm(m)
    return m / n if n > 0 else np.asarray(directions, np.float64).reshape(-1, 3)[int(np.argmax(e))]


@dataclass
class LastingTruth:
    """Per frame: the exact irradiance luminance on the normals ``E``, the pixels' share ``V*`` beyond each
    cut, and the direction of the brightest region (see the module doc); frames in order of :meth:`add`."""

    normals: np.ndarray
    axes: np.ndarray
    frames: list = field(default_factory=list)
    E: list = field(default_factory=list)
    V: list = field(default_factory=list)
    bright: list = field(default_factory=list)
    _cache: dict = field(default_factory=dict, repr=False)

    def _matrix(self, envmap):
        key = (envmap.projection, envmap.shape, envmap.rotation.tobytes())
        if key not in self._cache:
            lit, d, sa = lit_pixels(envmap)
            wn = cosine_weights(self.normals, d, sa)
            wv = soft_cut(self.axes, d) * np.asarray(sa, np.float32)      # weights Y_p omega_p
            blocks = _blocks(envmap.shape, lit)
            self._cache.clear()                          # one geometry at a time: constant memory
            self._cache[key] = (lit, np.concatenate([wn, wv], axis=0), sa, d, blocks)
        return self._cache[key]

    def add(self, frame) -> None:
        """Integrate one frame (a :class:`~envlights.video.Frame` or an :class:`~envlights.maps.EnvMap`)."""
        envmap = getattr(frame, "envmap", frame)
        lit, w, sa, d, (inverse, nb) = self._matrix(envmap)
        y = envmap.luminance.ravel()[lit].astype(np.float32)
        e = (w @ y).astype(np.float64)
        m = len(self.normals)
        total = float(y.astype(np.float64) @ sa)
        self.frames.append(int(getattr(frame, "index", len(self.frames))))
        self.E.append(e[:m])
        self.V.append(e[m:] / total if total > 0 else np.zeros(len(self.axes)))
        energy = y.astype(np.float64) * sa                # the brightest region, on blocks of about 3 degrees
        be = np.bincount(inverse, energy, nb)
        bd = np.stack([np.bincount(inverse, energy * d[:, c], nb) for c in range(3)], axis=1)
        norm = np.linalg.norm(bd, axis=1, keepdims=True)
        bd = np.where(norm > 0, bd / np.where(norm > 0, norm, 1.0), 0.0)
        self.bright.append(brightest_region(bd, be))


def _blocks(shape, lit):
    """Pixel blocks of about 2 to 4 degrees (a power of two of pixels a side) of a map: block index per lit
    pixel and the block count."""
    h, w = shape
    b = 1
    while max(h, w) // b > 128:
        b *= 2
    wb = -(-w // b)
    block = ((np.arange(h)[:, None] // b) * wb + np.arange(w)[None, :] // b).ravel()[lit]
    _, inverse = np.unique(block, return_inverse=True)
    return inverse, int(inverse.max()) + 1 if inverse.size else 0


def lasting_truth(frames, normals=None, axes=None) -> LastingTruth:
    """The :class:`LastingTruth` of an iterable of frames."""
    truth = LastingTruth(fibonacci_sphere(LASTING_NORMALS) if normals is None else normalize(np.asarray(normals)),
                         cut_axes() if axes is None else normalize(np.asarray(axes)))
    for f in frames:
        truth.add(f)
    return truth


def _angle(a, b) -> np.ndarray:
    chord = np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)
    return np.degrees(2.0 * np.arcsin(np.minimum(1.0, 0.5 * chord)))


def lasting_scores(lightsets, truth: LastingTruth) -> dict:
    """Error, excess flicker and light motion of a video's light sets against its :class:`LastingTruth`.

    The sets are matched to the truth's frames by their ``frame`` number; frames without a set are left out.

    Returns
    -------
    dict
        ``error`` (mean over frames of the relative RMS of ``E``), ``excess_flicker``, ``move_max`` (the largest
        step of an energetic light, degrees), ``jumps`` (steps where an energetic light moved more than
        :data:`JUMP_DEG` degrees and further than the brightest region did), ``worst_jump`` (the largest such
        move beyond the brightest region's, degrees, 0 without jumps), ``frames``.
    """
    pos = {f: i for i, f in enumerate(truth.frames)}
    sets = sorted((s for s in lightsets if s.frame in pos), key=lambda s: s.frame)
    idx = [pos[s.frame] for s in sets]
    exact_e = np.array(truth.E)[idx]
    errs = [relative_rms(s.irradiance(truth.normals) @ LUMINANCE, e) for s, e in zip(sets, exact_e)]
    v_star = np.array(truth.V)[idx]
    y = np.array([np.maximum(s.rgb @ LUMINANCE, 0.0) for s in sets])
    share = y / np.maximum(y.sum(axis=1, keepdims=True), 1e-300)
    v = np.array([soft_cut(truth.axes, s.directions).astype(np.float64) @ w for s, w in zip(sets, share)])
    excess = np.maximum(0.0, np.abs(np.diff(v, axis=0)) - np.abs(np.diff(v_star, axis=0)))
    d = np.array([s.directions for s in sets])
    moves = _angle(d[1:], d[:-1])                                    # (T - 1, n)
    energetic = np.maximum(share[1:], share[:-1]) >= ENERGETIC
    step = np.where(energetic, moves, 0.0).max(axis=1) if moves.size else np.zeros(0)
    bright = np.array(truth.bright)[idx]
    region = _angle(bright[1:], bright[:-1]) if len(bright) > 1 else np.zeros(0)
    jump = (step > JUMP_DEG) & (step > region)
    return {"error": float(np.mean(errs)), "excess_flicker": float(excess.mean()) if excess.size else 0.0,
            "move_max": float(step.max()) if step.size else 0.0, "jumps": int(jump.sum()),
            "worst_jump": float((step - region)[jump].max()) if jump.any() else 0.0, "frames": len(sets)}
