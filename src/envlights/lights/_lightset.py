"""Light sets: directional lights made from a map, and their JSON files (../shared/CONVENTIONS.md).

A light is a unit ``direction`` from the scene **towards** the light and an ``rgb`` that is the irradiance it gives
a surface facing it (map pixel units x sr). A Lambertian surface with normal n receives
``E(n) = sum_i max(0, n . d_i) rgb_i``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..colour import luminance
from ..errors import EnvlightsError
from ..io import read_json, write_json

FORMAT = "envlights.lights/1"


def _numbers(name: str, key: str, rows: list, width: int) -> np.ndarray:
    """``rows`` as a finite float64 array ``(len(rows), width)``, or a one-line error naming the first bad row."""
    for k, row in enumerate(rows):
        if (not isinstance(row, list) or len(row) != width
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            what = "a number" if width == 1 else f"a list of {width} numbers"
            where = key if key == "total_rgb" else f"light {k}'s {key}"
            raise EnvlightsError(f"{name}: {where} must be {what}, got {row[0] if width == 1 else row!r:.60}")
    try:
        out = np.array(rows, dtype=np.float64).reshape(len(rows), width)
    except OverflowError:
        raise EnvlightsError(f"{name}: a {key} value is too large to be a number") from None
    bad = np.flatnonzero(~np.isfinite(out).all(axis=1))
    if bad.size:
        where = key if key == "total_rgb" else f"light {bad[0]}'s {key}"
        raise EnvlightsError(f"{name}: {where} is not finite")
    return out


@dataclass
class LightSet:
    """Directional lights.

    Attributes
    ----------
    directions : ndarray (n, 3)
        Unit vectors towards the lights, world frame (+y up).
    rgb : ndarray (n, 3)
        Irradiance of each light on a surface facing it.
    solid_angle : ndarray (n,) or None
        Part of the sphere each light stands for (sr), where known.
    total_rgb : ndarray (3,)
        The map's ``integral L dw``.
    method, source : str
        How the set was made and from which map.
    frame : int or None
        Frame number for a light set of a video.
    extra : dict
        Further keys written to the JSON object (timings, parameters).
    strong : ndarray (n,) bool or None
        Where the lights are split into shadow-casting (strong) and not (weak), which are strong (the strong
        ones first, ../shared/CONVENTIONS.md); None where there is no split (the JSON then has no ``strong``).

    Examples
    --------
    One light straight overhead: a surface facing up gets its rgb, one tilted by ``acos(0.8)`` gets 0.8 of it,
    one facing down nothing.

    >>> from envlights import LightSet
    >>> sun = LightSet([[0.0, 1.0, 0.0]], [[3.0, 3.0, 3.0]])
    >>> sun.irradiance([[0.0, 1.0, 0.0], [0.6, 0.8, 0.0], [0.0, -1.0, 0.0]])[:, 0].round(12).tolist()
    [3.0, 2.4, 0.0]
    >>> sorted(sun.to_dict())            # the light-set JSON object of CONVENTIONS.md
    ['format', 'frame', 'lights', 'method', 'source', 'total_rgb']
    """

    directions: np.ndarray
    rgb: np.ndarray
    solid_angle: np.ndarray | None = None
    total_rgb: np.ndarray | None = None
    method: str = ""
    source: str = ""
    frame: int | None = None
    extra: dict = field(default_factory=dict)
    strong: np.ndarray | None = None

    def __post_init__(self):
        self.directions = np.asarray(self.directions, dtype=np.float64).reshape(-1, 3)
        self.rgb = np.asarray(self.rgb, dtype=np.float64).reshape(-1, 3)
        if len(self.rgb) != len(self.directions):
            raise ValueError(f"{len(self.directions)} directions but {len(self.rgb)} rgb values")
        if self.solid_angle is not None:
            self.solid_angle = np.asarray(self.solid_angle, dtype=np.float64).reshape(-1)
        self.total_rgb = (self.rgb.sum(axis=0) if self.total_rgb is None
                          else np.asarray(self.total_rgb, dtype=np.float64).reshape(3))
        if self.strong is not None:
            self.strong = np.asarray(self.strong, dtype=bool).reshape(-1)
            if len(self.strong) != len(self.directions):
                raise ValueError(f"{len(self.directions)} lights but {len(self.strong)} strong flags")

    def __len__(self):
        return len(self.directions)

    @property
    def luminance(self) -> np.ndarray:
        """Rec. 709 luminance of each light, ``(n,)``."""
        return luminance(self.rgb)

    def irradiance(self, normals) -> np.ndarray:
        """``E(n) = sum_i max(0, n . d_i) rgb_i`` for normals ``(m, 3)``; returns ``(m, 3)``."""
        cos = np.asarray(normals, dtype=np.float64) @ self.directions.T
        return np.maximum(cos, 0.0) @ self.rgb

    def glossy(self, directions, exponent: float) -> np.ndarray:
        """Normalised Phong lobe ``(s + 1) / (2 pi) sum_i max(0, r . d_i)^s rgb_i`` for ``(m, 3)`` directions r."""
        cos = np.maximum(np.asarray(directions, dtype=np.float64) @ self.directions.T, 0.0)
        return (exponent + 1.0) / (2.0 * np.pi) * (cos ** exponent) @ self.rgb

    def energy_error(self) -> float:
        """Largest relative per-channel difference between the lights' sum and ``total_rgb``."""
        total = np.where(self.total_rgb > 0, self.total_rgb, 1.0)
        return float(np.max(np.abs(self.rgb.sum(axis=0) - self.total_rgb) / total))

    # ------------------------------------------------------------------------------------------ JSON
    def to_dict(self) -> dict:
        # whole arrays to lists once (not a tolist per light: 5000 lights a frame in `serve`)
        lights = [{"index": k, "direction": d, "rgb": c}
                  for k, (d, c) in enumerate(zip(self.directions.tolist(), self.rgb.tolist()))]
        if self.solid_angle is not None:
            for item, w in zip(lights, np.asarray(self.solid_angle, np.float64).tolist()):
                item["solid_angle"] = w
        if self.strong is not None:
            for item, s in zip(lights, np.asarray(self.strong, bool).tolist()):
                item["strong"] = s
        out = {"format": FORMAT, "frame": self.frame, "source": self.source, "method": self.method,
               "total_rgb": self.total_rgb.tolist(), "lights": lights}
        for key, value in self.extra.items():
            out.setdefault(key, value)
        return out

    @classmethod
    def from_dict(cls, obj: dict, name: str = "light set") -> "LightSet":
        """A light set from its JSON object (../shared/CONVENTIONS.md), every required key checked.

        Raises :class:`EnvlightsError` (one line naming ``name``) unless ``lights`` is a list of objects whose
        ``index`` values are 0 .. n-1, each with a unit ``direction`` and an ``rgb`` of three finite numbers
        (and a finite, non-negative ``solid_angle`` where given), and ``total_rgb`` is three finite numbers.
        """
        if not isinstance(obj, dict) or obj.get("format") != FORMAT:
            raise EnvlightsError(f"{name}: not an {FORMAT} light set (format key missing or different)")
        for key in ("lights", "total_rgb"):
            if key not in obj:
                raise EnvlightsError(f"{name}: light set lacks the required key '{key}'")
        lights = obj["lights"]
        if not isinstance(lights, list):
            raise EnvlightsError(f"{name}: 'lights' must be a list of light objects, got {type(lights).__name__}")
        for k, item in enumerate(lights):
            if not isinstance(item, dict):
                raise EnvlightsError(f"{name}: light {k} is not an object")
            for key in ("index", "direction", "rgb"):
                if key not in item:
                    raise EnvlightsError(f"{name}: light {k} lacks the required key '{key}'")
        index = [item["index"] for item in lights]
        if not all(isinstance(i, int) and not isinstance(i, bool) for i in index) or sorted(index) != list(
                range(len(lights))):
            raise EnvlightsError(f"{name}: light 'index' values must be the integers 0 to {len(lights) - 1}, "
                                 "each once")
        lights = sorted(lights, key=lambda item: item["index"])
        dirs = _numbers(name, "direction", [item["direction"] for item in lights], 3)
        norm = np.linalg.norm(dirs, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-4)
        if bad.size:
            raise EnvlightsError(f"{name}: light {bad[0]}'s direction is not a unit vector (length {norm[bad[0]]:.6g})")
        rgb = _numbers(name, "rgb", [item["rgb"] for item in lights], 3)
        total = _numbers(name, "total_rgb", [obj["total_rgb"]], 3)[0]
        strong = [item.get("strong") for item in lights]
        if any(v is not None and not isinstance(v, bool) for v in strong):
            raise EnvlightsError(f"{name}: a light's 'strong' must be true or false")
        strong = None if not strong or any(v is None for v in strong) else np.array(strong, dtype=bool)
        sa = [item.get("solid_angle") for item in lights]
        if any(s is None for s in sa):
            sa = None
        else:
            sa = _numbers(name, "solid_angle", [[s] for s in sa], 1)[:, 0]
            if (sa < 0).any():
                raise EnvlightsError(f"{name}: a light's solid_angle is negative")
        frame = obj.get("frame")
        if frame is not None and (not isinstance(frame, int) or isinstance(frame, bool)):
            raise EnvlightsError(f"{name}: 'frame' must be an integer or null, got {frame!r}")
        for key in ("method", "source"):
            if not isinstance(obj.get(key, ""), str):
                raise EnvlightsError(f"{name}: '{key}' must be a string")
        known = {"format", "frame", "source", "method", "total_rgb", "lights"}
        return cls(dirs, rgb, sa, total, obj.get("method", ""), obj.get("source", ""), frame,
                   {k: v for k, v in obj.items() if k not in known}, strong)

    def save(self, path: str | os.PathLike) -> None:
        """Write the light set as one JSON object through :func:`envlights.io.atomic_path` (whole or not at all).

        A set with a non-finite value or a direction that is not a unit vector is refused (nothing written): it is
        not a light set of ../shared/CONVENTIONS.md.
        """
        for what, values in (("direction", self.directions), ("rgb", self.rgb), ("total_rgb", self.total_rgb),
                             ("solid_angle", self.solid_angle)):
            if values is not None and not np.isfinite(values).all():
                raise EnvlightsError(f"{path}: the light set has NaN or infinite {what} values; nothing written")
        norm = np.linalg.norm(self.directions, axis=1)
        if len(norm) and float(np.max(np.abs(norm - 1.0))) > 1e-6:
            raise EnvlightsError(f"{path}: the light set has directions that are not unit vectors; nothing written")
        write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "LightSet":
        """Read a light-set JSON file (../shared/CONVENTIONS.md); anything else is a one-line error."""
        return cls.from_dict(read_json(path), str(path))
