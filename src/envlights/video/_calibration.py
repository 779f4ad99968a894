"""Fish-eye camera calibration: the image circle, the calibration file, the response curve, the absolute scale.

- :func:`find_image_circle` -- the circle (centre, radius, pixels) a fish-eye lens draws on the sensor, from one
  frame: the lit region (threshold), its outline (OpenCV contours) and a least-squares circle fitted to the outline
  points away from the image border (so a circle cropped by the sensor is still found);
- :class:`Calibration` and :func:`load_calibration` / :func:`save_calibration` -- the small JSON file
  ``{"projection": "fisheye", "cx": ..., "cy": ..., "radius": ..., "fov": 180, "lens": "equisolid",
  "rotate": [yaw, pitch, roll], "scale": 1.0, "response": [...]}`` that ``envlights video`` and the core's map
  options (``--calibration FILE``) read; every field is optional, a bad one gets a one-line error;
- :func:`calibrate_response` and :func:`merge_exposures` -- a camera's response curve from a bracketed sequence
  and the merge of a bracket to HDR (Debevec & Malik, SIGGRAPH 1997, through OpenCV's ``CalibrateDebevec`` and
  ``MergeDebevec``);
- :func:`scale_from_luminance` -- the factor that makes a region of known luminance (cd/m2) read right.
"""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field

import numpy as np

from ..colour import LUMINANCE
from ..errors import EnvlightsError
from ..io import read_json, write_json
from ..maps import PROJECTIONS
from ._lenscal import lens_dict, model_dict, read_lens_fields

#: Fields of a calibration file and what each holds.
FIELDS = {"projection": "latlong, fisheye, angular or dual-fisheye", "cx": "circle centre x (pixels)",
          "cy": "circle centre y (pixels)", "radius": "circle radius (pixels)", "fov": "field of view (degrees)",
          "lens": "equidistant, equisolid, opencv or double-sphere", "k": "opencv lens: [k1, k2, k3, k4]",
          "xi": "double-sphere lens: xi", "alpha": "double-sphere lens: alpha",
          "f": "focal length (pixels) or [fx, fy]", "vignetting": "[v1, v2, ...]: response 1 + v1 q^2 + v2 q^4 ...",
          "lenses": "dual-fisheye: {front: {...}, back: {...}}", "feather": "dual-fisheye: blend ramp (degrees)",
          "rotate": "[yaw, pitch, roll] (degrees)",
          "scale": "factor on the linear pixel values", "response": "camera response, 256 values or 256 [r, g, b]",
          "transfer": "video transfer function", "comment": "free text"}


@dataclass
class Calibration:
    """A camera's calibration (every field optional: ``None`` leaves the command line's or the default value)."""

    projection: str | None = None
    cx: float | None = None
    cy: float | None = None
    radius: float | None = None
    fov: float | None = None
    lens: str | None = None
    rotate: tuple | None = None
    scale: float | None = None
    response: np.ndarray | None = field(default=None, repr=False)
    transfer: str | None = None
    comment: str | None = None
    coefficients: tuple | None = None          # the lens model's (file: k, or xi and alpha)
    focal: tuple | None = None                 # (fx, fy) pixels (file: f)
    vignetting: tuple | None = None
    lenses: tuple | None = None                # dual-fisheye: (front, back) Lens
    feather: float | None = None

    def projection_options(self) -> dict:
        """``cx, cy, radius, fov, model`` of the projection (those set), as :func:`~envlights.maps.make_projection`;
        also the lens model's ``coefficients, focal, vignetting`` and a dual fish-eye's ``front, back, feather``."""
        out = {"cx": self.cx, "cy": self.cy, "radius": self.radius}
        if self.projection in (None, "fisheye", "dual-fisheye"):
            out.update(fov=self.fov, model=self.lens, coefficients=self.coefficients, focal=self.focal,
                       vignetting=self.vignetting)
        if self.projection == "dual-fisheye":
            out = {k: v for k, v in out.items() if k in ("fov", "model", "coefficients")}
            out.update(feather=self.feather, **dict(zip(("front", "back"), self.lenses or (None, None))))
        return {k: v for k, v in out.items() if v is not None}

    def to_dict(self) -> dict:
        extra = ("response", "coefficients", "focal", "vignetting", "lenses", "lens")
        out = {k: v for k, v in asdict(self).items() if v is not None and k not in extra}
        out.update(model_dict(self.lens, self.coefficients, self.focal, self.vignetting))
        if self.lenses is not None:
            out["lenses"] = {name: lens_dict(lens) for name, lens in zip(("front", "back"), self.lenses)}
        if self.rotate is not None:
            out["rotate"] = [float(a) for a in self.rotate]
        if self.response is not None:
            out["response"] = check_response(self.response).reshape(256, 3).astype(float).round(6).tolist()
        return out


def _number(path, key, value, positive=False, low=None, high=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise EnvlightsError(f"{path}: field '{key}' must be a number, got {value!r}")
    if positive and not value > 0:
        raise EnvlightsError(f"{path}: field '{key}' must be positive, got {value!r}")
    if (low is not None and value <= low) or (high is not None and value > high):
        raise EnvlightsError(f"{path}: field '{key}' must be in ({low}, {high}], got {value!r}")
    return float(value)


def parse_calibration(obj, path="calibration") -> Calibration:
    """A calibration from its JSON object; a missing or wrong field type, value or an unknown key is one line."""
    if not isinstance(obj, dict):
        raise EnvlightsError(f"{path}: a calibration file holds one JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(FIELDS))
    if unknown:
        raise EnvlightsError(f"{path}: unknown field '{unknown[0]}' (expected some of {', '.join(FIELDS)})")
    c = Calibration()
    if "projection" in obj:
        if obj["projection"] not in PROJECTIONS:
            raise EnvlightsError(f"{path}: field 'projection' must be one of {', '.join(PROJECTIONS)}, "
                                 f"got {obj['projection']!r}")
        c.projection = obj["projection"]
    for key in ("cx", "cy"):
        if key in obj:
            setattr(c, key, _number(path, key, obj[key]))
    if "radius" in obj:
        c.radius = _number(path, "radius", obj["radius"], positive=True)
    if "fov" in obj:
        c.fov = _number(path, "fov", obj["fov"], low=0, high=360)
    if "scale" in obj:
        c.scale = _number(path, "scale", obj["scale"], positive=True)
    read_lens_fields(obj, path, c)          # lens models, a dual fish-eye's lenses (_lenscal)
    if "rotate" in obj:
        r = obj["rotate"]
        if not isinstance(r, list) or not 1 <= len(r) <= 3:
            raise EnvlightsError(f"{path}: field 'rotate' must be [yaw, pitch, roll] in degrees, got {r!r}")
        values = [_number(path, "rotate", v) for v in r]
        c.rotate = tuple(values + [0.0] * (3 - len(values)))
    if "response" in obj:
        c.response = check_response(obj["response"], f"{path}: field 'response'")
    if "transfer" in obj:
        from ._transfer import TRANSFERS

        if obj["transfer"] not in TRANSFERS:
            raise EnvlightsError(f"{path}: field 'transfer' must be one of {', '.join(TRANSFERS)}, "
                                 f"got {obj['transfer']!r}")
        c.transfer = obj["transfer"]
    if "comment" in obj:
        c.comment = str(obj["comment"])
    if c.projection not in (None, "fisheye", "dual-fisheye") and (c.fov is not None or c.lens is not None):
        raise EnvlightsError(f"{path}: fields 'fov' and 'lens' apply to the fisheye projection only")
    if c.projection == "latlong" and any(v is not None for v in (c.cx, c.cy, c.radius)):
        raise EnvlightsError(f"{path}: fields 'cx', 'cy' and 'radius' do not apply to the latlong projection")
    return c


def load_calibration(path: str | os.PathLike) -> Calibration:
    """Read a calibration file (JSON); a missing file, invalid JSON or a bad field is a one-line error."""
    return parse_calibration(read_json(path), str(path))


def save_calibration(path: str | os.PathLike, calibration: Calibration) -> None:
    """Write a calibration file (whole or not at all)."""
    write_json(path, calibration.to_dict())


def check_response(response, what="response") -> np.ndarray:
    """A response curve as OpenCV's ``(256, 1, 3)`` float32: 256 numbers (all channels) or 256 ``[r, g, b]``."""
    try:
        arr = np.asarray(response, dtype=np.float64)
    except (TypeError, ValueError):
        raise EnvlightsError(f"{what}: expected 256 numbers or 256 [r, g, b] triples") from None
    if arr.shape == (256,):
        arr = np.repeat(arr[:, None], 3, axis=1)
    arr = arr.reshape(arr.shape[0], -1) if arr.ndim == 3 else arr
    if arr.shape != (256, 3):
        raise EnvlightsError(f"{what}: expected 256 numbers or 256 [r, g, b] triples, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or arr.min() < 0 or np.any(np.diff(arr, axis=0) < 0):
        raise EnvlightsError(f"{what}: a response must be finite, non-negative and non-decreasing")
    return arr.reshape(256, 1, 3).astype(np.float32)


# ------------------------------------------------------------------------------------------ the image circle
def find_image_circle(image, threshold: float | None = None) -> tuple[float, float, float]:
    """The image circle of a fish-eye frame: ``(cx, cy, radius)`` in pixels (the conventions' pixel coordinates:
    pixel (i, j) covers ``[j, j + 1) x [i, i + 1)``).

    Parameters
    ----------
    image : array (H, W, 3) or (H, W)
        A frame (linear or not): the lens's circle must be lit and the area around it dark.
    threshold : float, optional
        Pixels brighter than this are inside. Default: the larger of 0.5 % of the 95th percentile of the positive
        luminances and four times the 10th percentile of all pixels (the dark surround's noise floor).

    Notes
    -----
    The lit region is cleaned by a morphological opening (isolated hot pixels outside), its largest outline taken
    and replaced by its convex hull (the circle is convex: dark parts of the scene at the rim, holes inside, do not
    pull the edge in); a circle is fitted by least squares (Kasa's algebraic fit) to the hull's outline points that
    are not on the image border, so a circle that the sensor crops is still found. The outline runs through the
    centres of the outermost lit pixels; as pixels only partly inside the circle are lit too, these lie on the edge
    to a fraction of a pixel. On fish-eye images made from real maps (tests) centre and radius come within 0.3
    pixel. A frame whose lit region is not a disc -- a lat-long map, an ordinary photo -- is refused with a
    one-line :class:`EnvlightsError` (:func:`_check_circle` says the tests and their bounds).
    """
    import cv2

    img = np.asarray(image, dtype=np.float32)
    lum = img @ LUMINANCE.astype(np.float32) if img.ndim == 3 else img
    h, w = lum.shape
    if threshold is None:
        pos = lum[lum > 0]
        if pos.size == 0:
            raise EnvlightsError("image circle: the frame is black")
        threshold = max(0.005 * float(np.percentile(pos, 95)), 4.0 * float(np.percentile(lum, 10)))
    mask = (lum > threshold).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise EnvlightsError("image circle: no lit region in the frame")
    hull = np.zeros_like(mask)
    cv2.fillConvexPoly(hull, cv2.convexHull(max(contours, key=cv2.contourArea)), 1)
    contours, _ = cv2.findContours(hull, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts = contours[0].reshape(-1, 2).astype(np.float64)
    keep = (pts[:, 0] > 0) & (pts[:, 0] < w - 1) & (pts[:, 1] > 0) & (pts[:, 1] < h - 1)
    pts = pts[keep]
    if len(pts) < 8:
        raise EnvlightsError(f"image circle: {NO_CIRCLE}: the lit region fills the frame (no circle edge inside the "
                             f"image){NOT_FISHEYE}")
    x, y = pts[:, 0] + 0.5, pts[:, 1] + 0.5                 # pixel centres
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    sol, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    cx, cy = sol[0] / 2.0, sol[1] / 2.0
    r = math.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0))
    if not r > 2:
        raise EnvlightsError("image circle: no circle found (the lit region is too small)")
    _check_circle(x, y, cx, cy, r, mask, hull)
    return float(cx), float(cy), float(r)


#: What a frame without a fish-eye circle is told, and the hint after it.
NO_CIRCLE = "no fish-eye image circle in the frame"
NOT_FISHEYE = ("; calibrate reads a fish-eye frame, a lit disc on a dark surround (not a lat-long map or an ordinary "
               "photo); for a fish-eye whose rim is dark, lower --threshold")


def _check_circle(x, y, cx, cy, r, mask, hull) -> None:
    """Refuse a fitted circle that is not the frame's lit region (a lat-long map, an ordinary photo).

    A fish-eye frame's lit region is a disc (cropped by the sensor, perhaps): the outline points are centres of
    pixels the circle's edge crosses, so each lies within half a pixel diagonal (0.71 px) of the edge, plus the
    chords of the hull between them; the hull and the disc differ by a band of about a pixel along the visible
    arc; the lens axis meets the sensor (the centre lies in the frame); beyond the edge the surround is dark.
    The bounds allow twice that: 2 px (and 1 % of r for a soft edge) from the circle, a 2-pixel band (twice the
    outline's point count plus 16 pixels), at most 1 % of the lit pixels more than 2 px outside the circle. On
    fish-eye images made from the shipped maps the residual is under 0.9 px and the band about 0.5 a point; on
    the shipped lat-long maps the residual is 18 px or more and the band 6 or more a point.
    """
    h, w = mask.shape
    why = None
    resid = float(np.max(np.abs(np.hypot(x - cx, y - cy) - r)))
    yy, xx = np.mgrid[0:h, 0:w]
    dist = np.hypot(xx + 0.5 - cx, yy + 0.5 - cy)
    mismatch = int(np.count_nonzero((dist <= r) != hull.astype(bool)))
    lit = mask.astype(bool)
    outside = int(np.count_nonzero(lit & (dist > r + 2.0)))
    if resid > 2.0 + 0.01 * r:
        why = f"the lit region's edge is {resid:.1f} px from the best circle (radius {r:.1f} px): it is not round"
    elif mismatch > 2 * len(x) + 16:
        why = f"{mismatch} pixels differ between the lit region and the circle (radius {r:.1f} px)"
    elif outside > 0.01 * np.count_nonzero(lit):
        why = f"{outside} lit pixels lie outside the circle (radius {r:.1f} px)"
    elif not (0.0 <= cx <= w and 0.0 <= cy <= h):
        why = f"the fitted centre ({cx:.1f}, {cy:.1f}) lies outside the {w} x {h} frame"
    if why is not None:
        raise EnvlightsError(f"image circle: {NO_CIRCLE}: {why}{NOT_FISHEYE}")


# ------------------------------------------------------------------------------------------ response and merge
def _bracket(images, times, what):
    imgs = [np.ascontiguousarray(np.asarray(i)) for i in images]
    if len(imgs) < 2:
        raise EnvlightsError(f"{what}: a bracket needs at least 2 exposures, got {len(imgs)}")
    if any(i.dtype != np.uint8 or i.ndim != 3 or i.shape[2] != 3 for i in imgs):
        raise EnvlightsError(f"{what}: bracketed images must be 8-bit RGB")
    if len({i.shape for i in imgs}) != 1:
        raise EnvlightsError(f"{what}: bracketed images must share one size")
    t = np.asarray(times, dtype=np.float32).ravel()
    if len(t) != len(imgs) or not np.all(t > 0):
        raise EnvlightsError(f"{what}: need one positive exposure time (s) per image, got {list(times)}")
    return imgs, t


def calibrate_response(images, times, samples: int = 70, smoothness: float = 10.0) -> np.ndarray:
    """A camera's response curve from one bracketed still: ``(256, 1, 3)`` float32, ``g(z)``'s exponential.

    ``images``: 8-bit RGB of one static scene at exposure ``times`` (seconds). OpenCV's ``CalibrateDebevec``
    (Debevec & Malik 1997) solves for the log inverse response from ``samples`` pixel positions with
    ``smoothness`` the weight of its second-derivative term.
    """
    import cv2

    imgs, t = _bracket(images, times, "response")
    return cv2.createCalibrateDebevec(samples, float(smoothness)).process(imgs, t)


def merge_exposures(images, times, response=None) -> np.ndarray:
    """One HDR frame from a bracket: relative linear radiance ``(H, W, 3)`` float32 (OpenCV ``MergeDebevec``).

    ``response``: the camera's curve (:func:`calibrate_response` or a calibration file's), default a linear one.
    """
    import cv2

    imgs, t = _bracket(images, times, "merge")
    resp = np.repeat(np.linspace(1e-3, 1.0, 256, dtype=np.float32)[:, None], 3, axis=1).reshape(256, 1, 3) \
        if response is None else check_response(response)
    hdr = cv2.createMergeDebevec().process(imgs, t, resp)
    return np.nan_to_num(np.asarray(hdr, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)


def scale_from_luminance(image, region, luminance: float) -> float:
    """The factor on pixel values that makes ``region`` (x, y, width, height in pixels) read ``luminance`` (cd/m2).

    The region's mean Rec. 709 luminance is compared with the known value (a grey card, a sky patch measured
    with a luminance meter).
    """
    img = np.asarray(image, dtype=np.float64)
    try:
        x, y, w, h = (int(v) for v in region)
    except (TypeError, ValueError):
        raise EnvlightsError(f"known luminance: region must be x, y, width, height, got {region!r}") from None
    if w < 1 or h < 1 or x < 0 or y < 0 or x + w > img.shape[1] or y + h > img.shape[0]:
        raise EnvlightsError(f"known luminance: region {x},{y},{w},{h} is not inside the "
                             f"{img.shape[1]} x {img.shape[0]} frame")
    if not (math.isfinite(luminance) and luminance > 0):
        raise EnvlightsError(f"known luminance: must be positive, got {luminance}")
    mean = float((img[y:y + h, x:x + w] @ LUMINANCE).mean())
    if not mean > 0:
        raise EnvlightsError(f"known luminance: the region {x},{y},{w},{h} is black")
    return luminance / mean

