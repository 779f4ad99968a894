"""The lens fields of a calibration file: lens models beyond the ideal two, and the two circles of a dual fish-eye.

A calibration file (:mod:`envlights.video._calibration`) may say, for a fish-eye (top level) or for each lens of a
dual fish-eye (``"lenses": {"front": {...}, "back": {...}}``):

* ``"lens"`` -- ``equidistant``, ``equisolid``, ``opencv`` (Kannala-Brandt, as ``cv2.fisheye``) or
  ``double-sphere`` (Usenko et al. 2018);
* ``"k": [k1, k2, k3, k4]`` -- the ``opencv`` model's coefficients (``cv2.fisheye``'s ``D``);
* ``"xi"``, ``"alpha"`` -- the ``double-sphere`` model's;
* ``"f"`` -- focal length in pixels, one number or ``[fx, fy]`` (``cv2.fisheye``'s ``K[0, 0]``, ``K[1, 1]``);
  default: the circle's radius covers exactly ``fov``;
* ``"vignetting": [v1, v2, ...]`` -- the lens's relative response ``1 + v1 q^2 + v2 q^4 + ...`` at
  ``q = r / radius``, divided out of every frame.

A dual fish-eye lens object also holds ``cx``, ``cy``, ``radius`` (pixels, required), ``fov`` (degrees, default
190) and the lens's rotation in the rig, ``"rotate": [yaw, pitch, roll]`` (degrees) or ``"rotation"`` (a 3 x 3
matrix, rows), relative to the nominal back-to-back rig of ../shared/CONVENTIONS.md.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import EnvlightsError
from ..maps import LENS_MODELS, LENS_NAMES, Lens, check_model
from ..sphere import rotation_matrix

#: The lens-model fields (top level of a fish-eye calibration, or in each dual fish-eye lens).
MODEL_FIELDS = ("lens", "k", "xi", "alpha", "f", "vignetting")

#: Fields of one lens of a dual fish-eye.
LENS_FIELDS = ("cx", "cy", "radius", "fov", "rotate", "rotation", "comment") + MODEL_FIELDS


def _num(path, key, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise EnvlightsError(f"{path}: field '{key}' must be a number, got {value!r}")
    return float(value)


def _nums(path, key, value, n=None) -> tuple:
    if not isinstance(value, list) or (n is not None and len(value) != n):
        want = f"a list of {n} numbers" if n is not None else "a list of numbers"
        raise EnvlightsError(f"{path}: field '{key}' must be {want}, got {value!r}")
    return tuple(_num(path, key, v) for v in value)


def parse_model(obj: dict, path: str) -> dict:
    """``model, coefficients, focal, vignetting`` (those given) from a calibration object's model fields."""
    out = {}
    model = obj.get("lens")
    if model is not None and model not in LENS_MODELS:
        raise EnvlightsError(f"{path}: field 'lens' must be equidistant or equisolid (ideal lenses), opencv or "
                             f"double-sphere (calibrated), got {model!r}")
    if model is not None:
        out["model"] = model
    given = [k for k in ("k", "xi", "alpha") if k in obj]
    want = {"opencv": ("k",), "double-sphere": ("xi", "alpha")}.get(model, ())
    if given and set(given) != set(want):
        raise EnvlightsError(f"{path}: field '{given[0]}' does not go with lens {model or 'equidistant'} "
                             f"({'opencv takes k; double-sphere takes xi and alpha'})")
    if want and set(given) != set(want):
        raise EnvlightsError(f"{path}: lens {model} needs field(s) {', '.join(want)}")
    if model == "opencv":
        out["coefficients"] = _nums(path, "k", obj["k"], 4)
    elif model == "double-sphere":
        out["coefficients"] = (_num(path, "xi", obj["xi"]), _num(path, "alpha", obj["alpha"]))
    if "f" in obj:
        f = obj["f"]
        focal = _nums(path, "f", f if isinstance(f, list) else [f])
        if len(focal) == 1:
            focal = focal * 2
        if len(focal) != 2 or min(focal) <= 0:
            raise EnvlightsError(f"{path}: field 'f' must be a positive focal length or [fx, fy], got {f!r}")
        out["focal"] = focal
    if "vignetting" in obj:
        out["vignetting"] = _nums(path, "vignetting", obj["vignetting"])
    return out


def _rotation(obj: dict, path: str) -> tuple:
    if "rotate" in obj and "rotation" in obj:
        raise EnvlightsError(f"{path}: give 'rotate' or 'rotation', not both")
    if "rotate" in obj:
        values = _nums(path, "rotate", obj["rotate"])
        if not 1 <= len(values) <= 3:
            raise EnvlightsError(f"{path}: field 'rotate' must be [yaw, pitch, roll] in degrees")
        return tuple(float(v) for v in rotation_matrix(*(values + (0.0,) * (3 - len(values)))).ravel())
    if "rotation" in obj:
        rows = obj["rotation"]
        if not isinstance(rows, list) or len(rows) != 3:
            raise EnvlightsError(f"{path}: field 'rotation' must be a 3 x 3 matrix (three rows of three numbers)")
        m = np.array([_nums(path, "rotation", r, 3) for r in rows])
        if not (np.allclose(m @ m.T, np.eye(3), atol=1e-4) and np.linalg.det(m) > 0):
            raise EnvlightsError(f"{path}: field 'rotation' is not a rotation matrix (orthonormal, determinant +1)")
        u, _, vt = np.linalg.svd(m)                     # the nearest exact rotation
        return tuple(float(v) for v in (u @ vt).ravel())
    return tuple(float(v) for v in np.eye(3).ravel())


def parse_lens(obj, path: str) -> Lens:
    """One lens of a dual fish-eye calibration (see the module doc); every bad field is a one-line error."""
    if not isinstance(obj, dict):
        raise EnvlightsError(f"{path}: a lens is a JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(LENS_FIELDS))
    if unknown:
        raise EnvlightsError(f"{path}: unknown field '{unknown[0]}' (expected some of {', '.join(LENS_FIELDS)})")
    missing = [k for k in ("cx", "cy", "radius") if k not in obj]
    if missing:
        raise EnvlightsError(f"{path}: a lens needs its circle: field '{missing[0]}' is missing")
    fov = _num(path, "fov", obj["fov"]) if "fov" in obj else 190.0
    radius = _num(path, "radius", obj["radius"])
    if not radius > 0:
        raise EnvlightsError(f"{path}: field 'radius' must be positive, got {radius}")
    lens = Lens(_num(path, "cx", obj["cx"]), _num(path, "cy", obj["cy"]), radius, fov,
                rotation=_rotation(obj, path), **parse_model(obj, path))
    check_model(lens.model, lens.coefficients, lens.fov, path)
    return lens


def parse_lenses(obj, path: str) -> tuple:
    """The ``lenses`` field: ``{"front": {...}, "back": {...}}`` to two :class:`~envlights.maps.Lens`."""
    if not isinstance(obj, dict) or set(obj) != set(LENS_NAMES):
        raise EnvlightsError(f"{path}: field 'lenses' must be an object with 'front' and 'back' lenses")
    return tuple(parse_lens(obj[name], f"{path}: lens '{name}'") for name in LENS_NAMES)


def read_lens_fields(obj, path, c) -> None:
    """The lens model's fields and a dual fish-eye's lenses of a calibration object into the Calibration ``c``."""
    model = parse_model(obj, path)
    c.lens, c.coefficients = model.get("model"), model.get("coefficients")
    c.focal, c.vignetting = model.get("focal"), model.get("vignetting")
    if "feather" in obj:
        c.feather = _num(path, "feather", obj["feather"])
        if not 0 <= c.feather <= 90:
            raise EnvlightsError(f"{path}: field 'feather' must be in [0, 90] degrees, got {c.feather}")
    if "lenses" in obj:
        c.lenses = parse_lenses(obj["lenses"], path)
    dual = obj.get("projection") == "dual-fisheye"
    if (c.lenses is not None or c.feather is not None) and not dual:
        raise EnvlightsError(f"{path}: fields 'lenses' and 'feather' apply to the dual-fisheye projection only")
    if dual and any(k in obj for k in ("cx", "cy", "radius", "f", "vignetting")):
        raise EnvlightsError(f"{path}: a dual-fisheye calibration gives each circle's cx, cy, radius, f and "
                             f"vignetting in 'lenses'")
    if c.lens is not None and c.lens not in ("equidistant", "equisolid") and not dual and \
            obj.get("projection", "fisheye") != "fisheye":
        raise EnvlightsError(f"{path}: lens {c.lens} applies to the fisheye projections only")


def model_dict(model, coefficients, focal, vignetting) -> dict:
    """The model fields of a calibration object (the inverse of :func:`parse_model`)."""
    out = {}
    if model is not None:
        out["lens"] = model
    if model == "opencv":
        out["k"] = [float(c) for c in coefficients]
    elif model == "double-sphere":
        out["xi"], out["alpha"] = float(coefficients[0]), float(coefficients[1])
    if focal is not None:
        out["f"] = float(focal[0]) if focal[0] == focal[1] else [float(focal[0]), float(focal[1])]
    if vignetting:
        out["vignetting"] = [float(v) for v in vignetting]
    return out


def lens_dict(lens: Lens) -> dict:
    """A :class:`~envlights.maps.Lens` as a calibration file's lens object."""
    out = {"cx": round(float(lens.cx), 4), "cy": round(float(lens.cy), 4), "radius": round(float(lens.radius), 4),
           "fov": float(lens.fov)}
    out.update(model_dict(lens.model, lens.coefficients, lens.focal, lens.vignetting))
    m = np.asarray(lens.rotation).reshape(3, 3)
    if not np.allclose(m, np.eye(3), atol=1e-12):
        out["rotation"] = [[float(v) for v in row] for row in m]
    return out
