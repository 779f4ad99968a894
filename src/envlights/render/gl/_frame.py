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
