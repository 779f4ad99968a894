"""A rig of several cameras as one frame source: every camera's frame merged into one sphere map per frame.

The rig file (``--rig rig.json``)::

    {"cameras": [{"name": "up", "source": "up.mp4", "calibration": "up.json", "rotate": [0, 0, 0]},
                 {"name": "down", "source": "down.mp4", "calibration": "down.json",
                  "rotation": [[1, 0, 0], [0, -1, 0], [0, 0, -1]], "start": 12.28}],
     "fill": "mirror-ground"}

Each camera has a ``source`` (any SOURCE of ``envlights video``; a relative path is relative to the rig file),
optionally a ``calibration`` file, ``projection``, its rotation in the rig (``rotate`` in degrees or ``rotation``,
a 3 x 3 matrix, rows) and ``start``, the capture time of its first frame (seconds, a shared clock).

* **Time sync** -- with every camera's ``start`` the offsets are ``round((start_c - start_0) fps)``; otherwise they
  are estimated from the content: each camera's total luminance over its first ``sync_frames`` frames, the lag
  that best correlates the frame-to-frame changes of its log with the first camera's (a light switched, a cloud,
  an exposure change), and reported (:attr:`RigSource.metadata`).
* **Merge** -- every camera's map is resampled onto one lat-long grid by the normalised splat of
  :class:`~envlights.maps.LatLongMerge` summed over cameras, ``L_cell = sum_c g_c A_c L_c / sum_c A_c 1``, with
  ``g_c`` each camera's gain against the first measured on the cells both see (exposure matching between
  cameras, smoothed as a dual fish-eye's lenses are).
* **Fill** -- cells no camera sees are ``black`` (no light), ``constant`` (the mean radiance of the seen sphere, or
  ``fill_value``), or ``mirror-ground`` (the radiance seen at the direction mirrored in the horizon,
  ``(x, -y, z)``; black where that is unseen too). The fill and the unseen share are in the metadata.

Bad rig files -- no cameras, a camera without a source or whose source does not exist, a rotation that is not one,
cameras of different frame rates -- are one-line errors.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..errors import EnvlightsError, EnvlightsWarning
from ..io import read_json
from ..maps import EnvMap, GainSmoother, LatLong
from ..sphere import latlong_to_direction, rotation_matrix
from ._source import Frame, FrameSource

#: How unseen parts of the sphere are filled.
FILLS = ("black", "mirror-ground", "constant")

CAMERA_FIELDS = ("name", "source", "calibration", "projection", "rotate", "rotation", "start", "comment")


def _rotation(obj, where) -> np.ndarray:
    if "rotate" in obj and "rotation" in obj:
        raise EnvlightsError(f"{where}: give 'rotate' or 'rotation', not both")
    if "rotation" in obj:
        try:
            m = np.array(obj["rotation"], dtype=np.float64)
        except (TypeError, ValueError):
            m = np.zeros((0,))
        if m.shape != (3, 3) or not np.all(np.isfinite(m)):
            raise EnvlightsError(f"{where}: 'rotation' must be a 3 x 3 matrix of numbers")
        if not (np.allclose(m @ m.T, np.eye(3), atol=1e-4) and np.linalg.det(m) > 0):
            raise EnvlightsError(f"{where}: 'rotation' is not a rotation matrix (orthonormal, determinant +1)")
        u, _, vt = np.linalg.svd(m)
        return u @ vt
    r = obj.get("rotate", [0.0])
    if not isinstance(r, list) or not 1 <= len(r) <= 3 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in r):
        raise EnvlightsError(f"{where}: 'rotate' must be [yaw, pitch, roll] in degrees, got {r!r}")
    return rotation_matrix(*(list(r) + [0.0] * (3 - len(r))))


def load_rig(path) -> dict:
    """The rig file as ``{"cameras": [{name, source, calibration, projection, rotation, start}], "fill"}``."""
    path = Path(path)
    obj = read_json(path)
    if not isinstance(obj, dict) or not isinstance(obj.get("cameras"), list) or not obj["cameras"]:
        raise EnvlightsError(f"{path}: a rig file holds an object with a non-empty list 'cameras'")
    unknown = sorted(set(obj) - {"cameras", "fill", "comment"})
    if unknown:
        raise EnvlightsError(f"{path}: unknown field '{unknown[0]}' (expected cameras, fill, comment)")
    cameras = []
    for k, cam in enumerate(obj["cameras"]):
        where = f"{path}: camera {k}"
        if not isinstance(cam, dict):
            raise EnvlightsError(f"{where}: a camera is a JSON object")
        where = f"{path}: camera '{cam.get('name', k)}'"
        bad = sorted(set(cam) - set(CAMERA_FIELDS))
        if bad:
            raise EnvlightsError(f"{where}: unknown field '{bad[0]}' (expected some of {', '.join(CAMERA_FIELDS)})")
        if not isinstance(cam.get("source"), str):
            raise EnvlightsError(f"{where}: the camera has no 'source'")
        source = cam["source"]
        if ":" not in source.split("/")[0] or Path(source).exists():      # a file, not synthetic:/camera:
            source = str((path.parent / source) if not Path(source).is_absolute() else Path(source))
            if not Path(source).exists():
                raise EnvlightsError(f"{where}: {cam['source']}: no such file (the camera's source is missing)")
        cal = cam.get("calibration")
        if cal is not None:
            cal = str(path.parent / cal) if not Path(cal).is_absolute() else cal
        start = cam.get("start")
        if start is not None and (isinstance(start, bool) or not isinstance(start, (int, float))
                                  or not math.isfinite(start)):
            raise EnvlightsError(f"{where}: 'start' must be a time in seconds, got {start!r}")
        cameras.append(dict(name=str(cam.get("name", k)), source=source, calibration=cal,
                            projection=cam.get("projection"), rotation=_rotation(cam, where), start=start))
    fill = obj.get("fill", "black")
    if fill not in FILLS:
        raise EnvlightsError(f"{path}: 'fill' must be one of {', '.join(FILLS)}, got {fill!r}")
    return {"path": str(path), "cameras": cameras, "fill": fill}


def brightness_offset(signals, max_lag: int) -> tuple[list[int], list[float]]:
    """Per camera, the lag (frames) that best aligns its brightness signal with the first camera's.

    ``signals[c][k]`` is camera c's total luminance at its frame k. Frame k of camera c shows the scene of the
    first camera's frame ``k + lag_c``. The frame-to-frame changes of ``log`` luminance are correlated (normalised,
    over the frames both have) at every lag within ``+-max_lag`` and a third of the frames (so that every lag is
    judged on at least two thirds of them: a lag near the end of short signals, compared on a few frames, correlates
    by chance). Returns the lags and each one's correlation."""
    ref = np.diff(np.log(np.maximum(np.asarray(signals[0], float), 1e-30)))
    lags, scores = [0], [1.0]
    for s in signals[1:]:
        x = np.diff(np.log(np.maximum(np.asarray(s, float), 1e-30)))
        length = min(len(ref), len(x))
        reach = min(int(max_lag), max(0, length // 3))        # every lag compared over >= 2/3 of the frames
        best, best_c = 0, -np.inf
        for lag in range(-reach, reach + 1):
            a = ref[max(lag, 0):]
            b = x[max(-lag, 0):]
            m = min(len(a), len(b))
            if m < max(3, length - reach):
                continue
            a, b = a[:m] - a[:m].mean(), b[:m] - b[:m].mean()
            den = float(np.sqrt((a * a).sum() * (b * b).sum()))
            c = float((a * b).sum() / den) if den > 0 else -np.inf
            if c > best_c:
                best, best_c = lag, c
        lags.append(best)
        scores.append(best_c)
    return lags, scores


class RigSource(FrameSource):
    """The frames of a rig's cameras merged into one lat-long sphere map per frame (module doc).

    Parameters
    ----------
    rig : path or dict
        A rig file or :func:`load_rig`'s result.
    width : int
        Width of the merged lat-long map (height ``width / 2``), default 512.
    fill : str, optional
        :data:`FILLS` (default: the rig file's, else black); ``fill_value`` the constant's radiance (default the
        mean radiance of the seen sphere).
    sync_frames : int
        Frames read to estimate the offsets from the content (when the cameras' ``start`` times are not all given).
    """

    def __init__(self, rig, width: int = 512, fill: str | None = None, fill_value=None, sync_frames: int = 96,
                 **source_options):
        from ._open import open_source

        self.rig = rig if isinstance(rig, dict) else load_rig(rig)
        self.fill = fill or self.rig["fill"]
        if self.fill not in FILLS:
            raise EnvlightsError(f"--fill must be one of {', '.join(FILLS)}, got {self.fill!r}")
        self.fill_value = fill_value
        self.width, self.name = int(width), f"rig:{Path(self.rig['path']).name}" if "path" in self.rig else "rig"
        self._open = lambda cam: open_source(cam["source"], calibration=cam["calibration"],
                                             projection=cam["projection"], **source_options)
        sources = [self._open(cam) for cam in self.rig["cameras"]]
        rates = [s.fps for s in sources]
        for cam, s in zip(self.rig["cameras"][1:], sources[1:]):
            if abs(s.fps - rates[0]) > 1e-6 * rates[0]:
                for src in sources:
                    src.close()
                raise EnvlightsError(f"{self.rig.get('path', 'rig')}: camera '{cam['name']}' runs at {s.fps:g} "
                                     f"frames/s, camera '{self.rig['cameras'][0]['name']}' at {rates[0]:g}: a rig's "
                                     f"cameras must share one frame rate")
        self.fps = rates[0]
        # capture times: the rig file's 'start', else the file's own (timecode, creation time); used when every
        # camera has one on the same clock
        clocks = [("rig file", cam["start"]) if cam["start"] is not None else (s.capture_clock, s.capture_start)
                  for cam, s in zip(self.rig["cameras"], sources)]
        starts = [t for _, t in clocks]
        if all(t is not None for t in starts) and len({c for c, _ in clocks}) == 1:
            offsets = [int(round((t - starts[0]) * self.fps)) for t in starts]
            sync, scores = "timestamps", None
        elif len(sources) > 1:
            signals = [[f.envmap.total_luminance for _, f in zip(range(sync_frames), s)] for s in sources]
            offsets, scores = brightness_offset(signals, max_lag=sync_frames // 3)
            sync = "content"
            flat = [cam["name"] for cam, c in zip(self.rig["cameras"], scores) if not np.isfinite(c)]
            if flat:
                warnings.warn(f"{self.name}: camera(s) {', '.join(flat)} saw no change of brightness in the first "
                              f"{sync_frames} frames: not synced (offset 0); give each camera's 'start'",
                              EnvlightsWarning, stacklevel=2)
        else:
            offsets, sync, scores = [0], "single camera", None
        for s in sources:
            s.close()
        self.offsets = offsets
        lengths = [s.length for s in sources]
        self.length = None if any(n is None for n in lengths) else max(
            0, min(n - max(0, -o) for n, o in zip(lengths, offsets)) - max(0, max(offsets)))
        self.metadata = {"rig": {"cameras": [c["name"] for c in self.rig["cameras"]], "offsets": offsets,
                                 "sync": sync, "fill": self.fill,
                                 "clocks": [c if t is not None else None for c, t in clocks]}}
        if scores is not None:
            self.metadata["rig"]["sync_correlation"] = [round(float(c), 4) if np.isfinite(c) else None
                                                        for c in scores]

    def __iter__(self):
        sources = [self._open(cam) for cam in self.rig["cameras"]]
        # camera c's frame k is the rig's frame k - offset_c: skip frames before the rig's frame 0 for each camera
        first = max(self.offsets)
        skips = [first - o for o in self.offsets]
        its = [iter(s) for s in sources]
        try:
            for it, skip in zip(its, skips):
                for _ in range(skip):
                    next(it)
            merger = None
            index = 0
            while True:
                frames = []
                for it in its:
                    f = next(it, None)
                    if f is None:
                        return
                    frames.append(f)
                if merger is None:
                    merger = _Merge([f.envmap for f in frames], [c["rotation"] for c in self.rig["cameras"]],
                                    self.width)
                envmap, unseen, gains = merger([f.envmap for f in frames], self.fill, self.fill_value)
                self.metadata["rig"]["unseen"] = round(unseen, 6)
                self.metadata["rig"]["gains_ev"] = [round(float(g), 4) for g in gains]
                envmap.name = self.name
                yield Frame(index, frames[0].time, envmap, f"{self.name}#{index}")
                index += 1
        finally:
            for s in sources:
                s.close()


class _Merge:
    """The cameras' splat matrices onto one lat-long grid (built for the first frames' geometry)."""

    def __init__(self, maps, rotations, width):
        from ..maps import splat_matrix
        from ..maps import latlong_cell

        self.h, self.w = width // 2, width
        self.mats, self.weights = [], []
        for m, r in zip(maps, rotations):
            mat = splat_matrix(m.rotated(r), lambda d: latlong_cell(d, self.h, self.w), self.h * self.w, 4)
            self.mats.append(mat)
            self.weights.append(np.asarray(mat.sum(axis=1)).ravel())
        self.sa = LatLong().pixel_solid_angles(self.h, self.w).ravel()
        self.smoothers = [GainSmoother() for _ in maps]
        y, x = np.divmod(np.arange(self.h * self.w), self.w)
        d = latlong_to_direction((x + 0.5) / self.w, (y + 0.5) / self.h)
        # cells finer than a camera's pixels get no sub-sample: they take the pixel each camera sees there
        self.empty = np.flatnonzero(sum(self.weights) <= 0)
        self.lookups = []
        for m, r in zip(maps, rotations):
            turned = m.rotated(r)
            px, py, valid = turned.projection.to_pixel(d[self.empty] @ turned.rotation, *m.shape)
            j, i = np.floor(px).astype(np.int64), np.floor(py).astype(np.int64)
            valid &= (i >= 0) & (i < m.shape[0]) & (j >= 0) & (j < m.shape[1])
            self.lookups.append((np.where(valid, i * m.shape[1] + j, 0), valid))
        d[:, 1] *= -1.0
        u = np.arctan2(d[:, 0], -d[:, 2]) / (2 * np.pi) % 1.0
        v = np.arccos(np.clip(d[:, 1], -1, 1)) / np.pi
        self.mirror = np.minimum((v * self.h).astype(np.int64), self.h - 1) * self.w + np.minimum(
            (u * self.w).astype(np.int64), self.w - 1)

    def __call__(self, maps, fill, fill_value):
        energies = [mat @ m.rgb.reshape(-1, 3).astype(np.float64) for mat, m in zip(self.mats, maps)]
        gains = [0.0]
        ref_ok = self.weights[0] > 0.5 * self.sa
        for k in range(1, len(maps)):
            both = ref_ok & (self.weights[k] > 0.5 * self.sa)
            measured = None
            if np.count_nonzero(both) >= 16:
                a = energies[0][both] @ np.array([0.2126, 0.7152, 0.0722]) / self.weights[0][both]
                b = energies[k][both] @ np.array([0.2126, 0.7152, 0.0722]) / self.weights[k][both]
                ok = (a > 0) & (b > 0)
                if np.count_nonzero(ok) >= 16:
                    measured = float(np.median(np.log2(a[ok] / b[ok])))
            gains.append(self.smoothers[k].update(measured))
        energy = sum(e * 2.0 ** g for e, g in zip(energies, gains))
        weight = sum(self.weights)
        seen = weight > 0
        rgb = np.zeros((self.h * self.w, 3))
        rgb[seen] = energy[seen] / weight[seen, None]
        if len(self.empty):
            acc, count = np.zeros((len(self.empty), 3)), np.zeros(len(self.empty))
            for (pix, valid), m, g in zip(self.lookups, maps, gains):
                acc += valid[:, None] * m.rgb.reshape(-1, 3)[pix] * 2.0 ** g
                count += valid
            hit = count > 0
            rgb[self.empty[hit]] = acc[hit] / count[hit, None]
            seen[self.empty[hit]] = True
        unseen = float(self.sa[~seen].sum() / self.sa.sum())
        if fill == "constant" and np.any(~seen):
            value = fill_value if fill_value is not None else (
                (rgb[seen] * self.sa[seen, None]).sum(axis=0) / max(self.sa[seen].sum(), 1e-30))
            rgb[~seen] = value
        elif fill == "mirror-ground" and np.any(~seen):
            src = self.mirror[~seen]
            rgb[~seen] = np.where(seen[src, None], rgb[src], 0.0)
        return EnvMap(rgb.reshape(self.h, self.w, 3), LatLong(), name="rig"), unseen, gains
