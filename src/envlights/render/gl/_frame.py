"""Small parts of a frame: the pass timings, the strong / weak split of a light set, the camera's matrix."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import EnvlightsError
from .._camera import Camera


@dataclass
class FrameTimes:
    """Wall-clock milliseconds of the parts of the last frame (each pass ended with ``glFinish``)."""

    shadow: float = 0.0
    weak: float = 0.0
    shading: float = 0.0
    readback: float = 0.0
    shadow_maps_drawn: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def frame(self) -> float:
        """Shadow + weak tables + shading (what a displayed frame costs; the readback is apart)."""
        return self.shadow + self.weak + self.shading


def split_lights(lightset, strong: int | None = None):
    """Strong (shadowed) and weak light indices of a light set.

    ``strong`` given: the first ``strong`` lights are strong (CONVENTIONS.md: the strong ones come first).
    Otherwise the light set's own flags -- :attr:`LightSet.strong` (the per-light ``"strong"`` keys of its JSON,
    as :func:`envlights.lights.strong_weak` makes them), or a list in ``extra['strong']`` -- else every light is
    strong.
    """
    n = len(lightset)
    if strong is not None:
        if isinstance(strong, bool) or int(strong) != strong or strong < 0:
            raise EnvlightsError(f"number of strong lights must be a non-negative integer, got {strong!r}")
        k = min(int(strong), n)
        return np.arange(k), np.arange(k, n)
    flags = getattr(lightset, "strong", None)
    if flags is None and isinstance(getattr(lightset, "extra", None), dict):
        flags = lightset.extra.get("strong")
    if flags is not None:
        flags = np.asarray(flags, dtype=bool).reshape(-1)
        if len(flags) != n:
            raise EnvlightsError(f"the light set has {n} lights but {len(flags)} 'strong' flags")
        return np.flatnonzero(flags), np.flatnonzero(~flags)
    return np.arange(n), np.arange(0)


def own_radius(lightset, index) -> np.ndarray:
    """Angular radius (rad) of the disk each light ``index`` stands for: the spherical cap of its solid angle
    (:attr:`LightSet.solid_angle`, the part of the map the light was made from), ``arccos(1 - omega / 2 pi)``;
    0 (a point light, a hard shadow) where the set has no solid angles. With ``weak_shadows='soft'`` a strong
    light's own shadow is that of this disk (PCSS, as its cluster's)."""
    omega = getattr(lightset, "solid_angle", None)
    index = np.asarray(index, np.int64)
    if omega is None:
        return np.zeros(len(index))
    omega = np.clip(np.nan_to_num(np.asarray(omega, np.float64).reshape(-1)[index]), 0.0, 2.0 * np.pi)
    return np.arccos(1.0 - omega / (2.0 * np.pi))


def _view_proj(cam: Camera, near: float, far: float) -> np.ndarray:
    right, up, forward = cam.basis()
    origin = np.asarray(cam.origin, np.float64)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -forward
    view[:3, 3] = -view[:3, :3] @ origin
    tan_x = np.tan(np.radians(cam.fov) / 2.0)
    tan_y = tan_x * cam.height / cam.width
    proj = np.zeros((4, 4))
    proj[0, 0], proj[1, 1] = 1.0 / tan_x, 1.0 / tan_y
    proj[2, 2], proj[2, 3] = -(far + near) / (far - near), -2.0 * far * near / (far - near)
    proj[3, 2] = -1.0
    return proj @ view
