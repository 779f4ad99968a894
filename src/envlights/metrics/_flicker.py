"""Flicker of a video's light sets: shadow probes, and how far the lights' changes stray from the map's.

A light that jumps makes every shadow jump. The **shadow probe** measures that: a surface with normal ``n`` that
sees the sky except a cap of directions (centre ``c``, radius ``alpha`` of 10 to 40 degrees, tilted up to
``tilt`` from the normal) blocked by an occluder. Its irradiance

* from a light set: ``E_L = sum_i Y_i max(0, n . d_i) [c . d_i < cos alpha]`` (a light crossing the cap's edge
  switches on or off, as a moving light moves a shadow's edge);
* from the map, the exact integral over its pixels: ``E_X = sum_p Y_p omega_p max(0, n . w_p) [c . w_p < cos
  alpha]`` (pixel centres ``w_p``, solid angles ``omega_p``, Rec. 709 luminance ``Y``); a matrix of the map's
  geometry (probes x pixels) times each frame's luminance.

**Flicker** is the RMS over probes and frames of the frame-to-frame change of ``E_L`` minus the same change of
``E_X``, relative to the mean of ``E_X``::

    flicker = sqrt(mean_{p,t} ((E_L[t+1, p] - E_L[t, p]) - (E_X[t+1, p] - E_X[t, p]))^2) / mean_{p,t} E_X[t, p]

so lights that change exactly as the map changes score 0 whatever their static error, and lights that jump score
the size of the jumps. A filtered stream's light sets are compared with the frames they belong to (their
``frame`` number): that is, aligned by the filter's delay. Alongside it: the **mean error** (relative RMS error
of the irradiance luminance ``E(n)`` over a set of normals, against the exact pixel sum, averaged over frames)
and the **light motion** (angle each light moves from one frame to the next: 99th percentile and maximum).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..colour import LUMINANCE
from ..sphere import fibonacci_sphere, normalize

#: Probes and normals of the default video metrics.
PROBES = 128
ERROR_NORMALS = 256


@dataclass
class ShadowProbes:
    """Shadow probes: normals ``(P, 3)``, cap centres ``(P, 3)`` and the cosines of the cap radii ``(P,)``."""

    normals: np.ndarray
    caps: np.ndarray
    cap_cos: np.ndarray

    def __len__(self):
        return len(self.normals)

    def weights(self, directions, solid_angles=None) -> np.ndarray:
        """``max(0, n . w) [c . w < cos alpha]`` (times ``solid_angles`` where given) for directions ``(M, 3)``:
        ``(P, M)`` float32."""
        d = np.asarray(directions, dtype=np.float32).reshape(-1, 3)
        w = np.maximum(self.normals.astype(np.float32) @ d.T, 0.0)
        w *= (self.caps.astype(np.float32) @ d.T) < self.cap_cos.astype(np.float32)[:, None]
        if solid_angles is not None:
            w *= np.asarray(solid_angles, dtype=np.float32).reshape(1, -1)
        return w

    def lights(self, lightset) -> np.ndarray:
        """Irradiance luminance ``(P,)`` the probes get from a light set."""
        return self.weights(lightset.directions).astype(np.float64) @ (lightset.rgb @ LUMINANCE)


def shadow_probes(count: int = PROBES, cap_degrees=(10.0, 40.0), tilt_degrees: float = 50.0,
                  seed: int = 0) -> ShadowProbes:
    """``count`` shadow probes: normals spread over the sphere (:func:`fibonacci_sphere`), each with a cap of
    radius drawn uniformly in ``cap_degrees`` whose centre lies up to ``tilt_degrees`` from the normal (uniform
    in angle, random azimuth; fixed ``seed``)."""
    rng = np.random.default_rng(seed)
    n = fibonacci_sphere(count)
    helper = np.where(np.abs(n[:, 1:2]) < 0.9, np.array([[0.0, 1.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]))
    e1 = normalize(np.cross(n, helper))
    e2 = np.cross(n, e1)
    tilt = np.radians(rng.uniform(0.0, tilt_degrees, count))[:, None]
    az = rng.uniform(0.0, 2.0 * np.pi, count)[:, None]
    c = np.cos(tilt) * n + np.sin(tilt) * (np.cos(az) * e1 + np.sin(az) * e2)
    alpha = np.radians(rng.uniform(cap_degrees[0], cap_degrees[1], count))
    return ShadowProbes(n, normalize(c), np.cos(alpha))


def lit_pixels(envmap):
    """The lit pixels of a map: their indices (in ``envmap.shape`` order), directions ``(M, 3)`` and solid angles."""
    sa = envmap.solid_angles.ravel()
    lit = np.flatnonzero(sa > 0)
    return lit, envmap.directions.reshape(-1, 3)[lit], sa[lit]


def cosine_weights(normals, directions, solid_angles) -> np.ndarray:
    """``max(0, n . w_p) omega_p`` for normals ``(m, 3)`` and pixels ``(M, 3)``: ``(m, M)`` float32, the matrix that
    makes the point rule of the irradiance ``E(n) = sum_p L_p omega_p max(0, n . w_p)``."""
    w = np.maximum(np.asarray(normals, np.float32) @ np.asarray(directions, np.float32).T, 0.0)
    return w * np.asarray(solid_angles, np.float32)


@dataclass
class VideoTruth:
    """What the frames of a video give, frame by frame: exact probe irradiance ``probe_E (T, P)`` and exact
    irradiance on the error normals ``E (T, m)`` (luminance), with the frame numbers ``frames (T,)``."""

    probes: ShadowProbes
    normals: np.ndarray
    frames: list = field(default_factory=list)
    probe_E: list = field(default_factory=list)
    E: list = field(default_factory=list)
    _cache: dict = field(default_factory=dict, repr=False)

    def _matrix(self, envmap):
        key = (envmap.projection, envmap.shape, envmap.rotation.tobytes())
        if key not in self._cache:
            lit, d, sa = lit_pixels(envmap)
            wp = self.probes.weights(d, sa)
            wn = cosine_weights(self.normals, d, sa)
            self._cache.clear()                      # one geometry at a time: constant memory
            self._cache[key] = (lit, np.concatenate([wp, wn], axis=0))
        return self._cache[key]

    def add(self, frame) -> None:
        """Integrate one frame (a :class:`~envlights.video.Frame` or an :class:`~envlights.maps.EnvMap`)."""
        envmap = getattr(frame, "envmap", frame)
        lit, w = self._matrix(envmap)
        y = envmap.luminance.ravel()[lit]
        e = (w @ y).astype(np.float64)
        p = len(self.probes)
        self.frames.append(int(getattr(frame, "index", len(self.frames))))
        self.probe_E.append(e[:p])
        self.E.append(e[p:])


def video_truth(frames, probes: ShadowProbes | None = None, normals=None) -> VideoTruth:
    """Exact probe irradiance and irradiance of every frame of an iterable of frames (see :class:`VideoTruth`)."""
    truth = VideoTruth(probes or shadow_probes(), fibonacci_sphere(ERROR_NORMALS) if normals is None else
                       normalize(np.asarray(normals, dtype=np.float64)))
    for f in frames:
        truth.add(f)
    return truth


def flicker(lights_E, exact_E) -> float:
    """Flicker of probe irradiance ``lights_E`` against ``exact_E``, both ``(T, P)`` (see the module doc).

    Dimensionless: 0 when every change of the lights' probe irradiance equals the map's.
    """
    a = np.asarray(lights_E, dtype=np.float64)
    x = np.asarray(exact_E, dtype=np.float64)
    if a.shape != x.shape or a.ndim != 2 or len(a) < 2:
        raise ValueError(f"need two (T >= 2, P) arrays of one shape, got {a.shape} and {x.shape}")
    diff = np.diff(a, axis=0) - np.diff(x, axis=0)
    mean = float(np.mean(x))
    return float(np.sqrt(np.mean(diff ** 2)) / mean) if mean > 0 else float("inf")


def light_moves(lightsets) -> np.ndarray:
    """Angle (degrees) each light moves from one set to the next: ``(T - 1, n)`` (light k to light k)."""
    d = np.array([s.directions for s in lightsets])
    if len(d) < 2:
        return np.zeros((0, d.shape[1] if d.ndim == 3 else 0))
    # the half-angle form is accurate for small moves
    chord = np.linalg.norm(d[1:] - d[:-1], axis=2)
    return np.degrees(2.0 * np.arcsin(np.minimum(1.0, 0.5 * chord)))


def video_scores(lightsets, truth: VideoTruth) -> dict:
    """Flicker, mean error and light motion of a video's light sets against its :class:`VideoTruth`.

    The sets are matched to the truth's frames by their ``frame`` number (so a delayed filter is aligned);
    frames without a set are left out.

    Returns
    -------
    dict
        ``flicker``; ``mean_error`` (mean over frames of the relative RMS error of ``E``); ``move_p99``,
        ``move_max``, ``move_mean`` (degrees a step); ``energy_error`` (largest relative per-channel difference of
        a set's total from its ``total_rgb``); ``frames`` (how many were compared).
    """
    from ._scores import energy_error, relative_rms

    pos = {f: i for i, f in enumerate(truth.frames)}
    sets = sorted((s for s in lightsets if s.frame in pos), key=lambda s: s.frame)
    idx = [pos[s.frame] for s in sets]
    exact_p = np.array(truth.probe_E)[idx]
    exact_e = np.array(truth.E)[idx]
    got_p = np.array([truth.probes.lights(s) for s in sets])
    errs = [relative_rms(s.irradiance(truth.normals) @ LUMINANCE, e) for s, e in zip(sets, exact_e)]
    moves = light_moves(sets)
    return {"flicker": flicker(got_p, exact_p), "mean_error": float(np.mean(errs)),
            "move_p99": float(np.percentile(moves, 99)) if moves.size else 0.0,
            "move_max": float(moves.max()) if moves.size else 0.0,
            "move_mean": float(moves.mean()) if moves.size else 0.0,
            "energy_error": float(max(energy_error(s, s.total_rgb) for s in sets)), "frames": len(sets)}
