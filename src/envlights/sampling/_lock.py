"""A frame locked to a map's luminance moments, tracked from frame to frame: lights that turn with a turning map.

The first frame puts the luminance first moment ``sum Y w dw`` on the frame's +y (on the hemisphere a yaw takes its
horizontal part to +x); each later frame turns the frame by the rotation that best carries the previous frame's
moment tensors (orders 1, 2 and 3; linear in the map, so a turned map turns them exactly whatever the resampling)
onto this frame's: Gauss-Newton on the rotation vector from a constant-velocity guess, a yaw only on the
hemisphere. Guards: the rotation is followed fully only where it explains at least ``explain[1]`` of the tensors'
change (a turning camera explains all of it; a lamp switching on or a cross-fade little, and the frame stays), not
at all below ``explain[0]``, in proportion between; a turn larger than ``max_turn`` degrees a frame is not
followed; a weak first moment at the start keeps the world frame. No eigenvector is taken, so signs and eigen-gaps
do not arise.

Used by the flow warp (:class:`~envlights.sampling.FlowSampler`: its sampling domain is locked, so its lights turn
with a turning map).
"""
from __future__ import annotations

import numpy as np
from numba import njit



@njit(cache=True)
def _moments(d, e, third):
    """Luminance moments of points: ``sum e d`` (3), ``sum e d d^T`` (3 x 3) and ``sum e d d d`` (3 x 3 x 3)."""
    m1 = np.zeros(3)
    m2 = np.zeros((3, 3))
    m3 = np.zeros((3, 3, 3))
    for k in range(d.shape[0]):
        w = e[k]
        if w == 0.0:
            continue
        x0 = d[k, 0]
        x1 = d[k, 1]
        x2 = d[k, 2]
        v = (x0, x1, x2)
        for i in range(3):
            wi = w * v[i]
            m1[i] += wi
            for j in range(i, 3):
                wij = wi * v[j]
                m2[i, j] += wij
                if third:
                    for c in range(j, 3):
                        m3[i, j, c] += wij * v[c]
    for i in range(3):                         # symmetric completion
        for j in range(i, 3):
            m2[j, i] = m2[i, j]
            for c in range(j, 3):
                val = m3[i, j, c]
                m3[i, c, j] = val
                m3[j, i, c] = val
                m3[j, c, i] = val
                m3[c, i, j] = val
                m3[c, j, i] = val
    return m1, m2, m3


@njit(cache=True)
def _turn_tensors(q, m1, m2, m3, third, out):
    """``q m1``, ``q m2 q^T`` and (``third``) ``m3`` turned by q on every index, written flat into ``out``."""
    for a in range(3):
        acc = 0.0
        for i in range(3):
            acc += q[a, i] * m1[i]
        out[a] = acc
    t = np.zeros((3, 3))
    for a in range(3):
        for j in range(3):
            acc = 0.0
            for i in range(3):
                acc += q[a, i] * m2[i, j]
            t[a, j] = acc
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for j in range(3):
                acc += t[a, j] * q[b, j]
            out[3 + 3 * a + b] = acc
    if third:
        t1 = np.zeros((3, 3, 3))
        for a in range(3):
            for j in range(3):
                for k in range(3):
                    acc = 0.0
                    for i in range(3):
                        acc += q[a, i] * m3[i, j, k]
                    t1[a, j, k] = acc
        t2 = np.zeros((3, 3, 3))
        for a in range(3):
            for b in range(3):
                for k in range(3):
                    acc = 0.0
                    for j in range(3):
                        acc += q[b, j] * t1[a, j, k]
                    t2[a, b, k] = acc
        for a in range(3):
            for b in range(3):
                for c in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += q[c, k] * t2[a, b, k]
                    out[12 + 9 * a + 3 * b + c] = acc


def _axis_rotation(axis, angle):
    """Rotation by ``angle`` (rad) about a unit world ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


class MomentLock:
    """A frame (3 x 3, its axes in world coordinates as columns) locked to a map's luminance moments.

    Parameters
    ----------
    kind : {'sphere', 'hemisphere'}
        On the hemisphere the frame only yaws (about +y).
    third : bool
        Track the third moment tensor as well as the first two (default True).
    explain : (float, float)
        The share of the moment tensors' change a rotation must explain to be followed: fully from
        ``explain[1]``, not at all below ``explain[0]``, in proportion between (default 0.5, 0.8).
    max_turn : float
        Degrees a frame: a larger tracked rotation is not followed (default 10).

    Attributes
    ----------
    frame : ndarray (3, 3)
        The locked frame: a direction ``d`` of the frame is ``frame @ d`` in the world.
    explained : float
        Share of the tensors' change the last tracked rotation explains (1 for a pure turn).
    """

    def __init__(self, kind: str = "sphere", third: bool = True, explain=(0.5, 0.8), max_turn: float = 10.0):
        self.kind, self._third = kind, bool(third)
        self.explain, self.max_turn = (float(explain[0]), float(explain[1])), float(max_turn)
        self.frame = np.eye(3)
        self._features_prev = None
        self._velocity = np.eye(3)
        self.explained = 1.0

    def update(self, directions, energies) -> np.ndarray:
        """Take a frame's points (unit ``directions (M, 3)`` with luminance ``energies (M,)``): the first sets the
        frame, each later one turns it; returns the rotation applied (world coordinates; the identity at first)."""
        e = np.asarray(energies, dtype=np.float64)
        total = float(e.sum())
        m1, m2, m3 = _moments(np.ascontiguousarray(directions, dtype=np.float64), e / total if total > 0 else e,
                              self._third)
        if self._features_prev is None:
            self.frame = self._moment_frame(m1, 1.0)
            self._features_prev = (m1, m2, m3)
            return np.eye(3)
        q = self._track((m1, m2, m3))
        self._features_prev = (m1, m2, m3)
        self.frame = q @ self.frame
        return q

    def _moment_frame(self, m1, total):
        """The first frame's lock: the luminance first moment to the domain's +y (sphere; for the hemisphere a
        yaw taking the horizontal moment to +x); the world frame where the moment is weak."""
        if self.kind == "hemisphere":
            h = np.array([m1[0], 0.0, m1[2]])
            if np.linalg.norm(h) < 0.05 * total:
                return np.eye(3)
            x = _unit(h)
            y = np.array([0.0, 1.0, 0.0])
            return np.stack([x, y, np.cross(x, y)], axis=1)
        if np.linalg.norm(m1) < 0.05 * total:
            return np.eye(3)
        y = _unit(m1)
        x = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
        x = _unit(x - (x @ y) * y)
        return np.stack([x, y, np.cross(x, y)], axis=1)

    def _turned(self, q):
        m1, m2, m3 = self._features_prev
        out = np.empty(39 if self._third else 12)
        _turn_tensors(np.ascontiguousarray(q), m1, m2, m3, self._third, out)
        return out

    def _track(self, feats):
        """The rotation ``Q`` that best carries the last frame's moment tensors onto this frame's (Gauss-Newton
        on the rotation vector from a constant-velocity guess; a yaw only on the hemisphere), scaled down where it
        explains little of their change (a light switching on, a cross-fade: no turn)."""
        m1, m2, m3 = feats
        target = np.concatenate([m1, m2.ravel()] + ([m3.ravel()] if self._third else []))
        axes = [np.array([0.0, 1.0, 0.0])] if self.kind == "hemisphere" else list(np.eye(3))
        q = self._velocity.copy()
        eps = 1e-4
        for _ in range(3):
            base = self._turned(q)
            jac = np.stack([(self._turned(_axis_rotation(ax, eps) @ q) - base) / eps for ax in axes], axis=1)
            step = -np.linalg.lstsq(jac, base - target, rcond=None)[0]
            for a, ax in enumerate(axes):
                q = _axis_rotation(ax, step[a]) @ q
            if np.max(np.abs(step)) < 1e-10:
                break
        r0 = float(np.sum((self._turned(np.eye(3)) - target) ** 2))
        r1 = float(np.sum((self._turned(q) - target) ** 2))
        explained = 1.0 - r1 / r0 if r0 > 1e-24 else 0.0
        angle = np.arccos(np.clip((np.trace(q) - 1.0) / 2.0, -1.0, 1.0))
        k = float(np.clip((explained - self.explain[0]) / (self.explain[1] - self.explain[0]), 0.0, 1.0))
        if angle > np.radians(self.max_turn):
            k = 0.0
        if k < 1.0:                                    # part of the rotation: the same axis, k times the angle
            angle = np.arccos(np.clip((np.trace(q) - 1.0) / 2.0, -1.0, 1.0))
            axis = np.array([q[2, 1] - q[1, 2], q[0, 2] - q[2, 0], q[1, 0] - q[0, 1]])
            norm = np.linalg.norm(axis)
            q = _axis_rotation(axis / norm, k * angle) if norm > 1e-12 else np.eye(3)
        self._velocity = q
        self.explained = explained
        return q
