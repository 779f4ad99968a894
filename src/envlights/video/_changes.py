"""Synthetic video of *lasting* lighting changes, from a real map: ``synthetic:sun-crossing`` and friends.

The scenes of :class:`~envlights.video.SyntheticSource` change the lighting and come back (a turn goes on for
ever, a lamp blinks every second). Real footage also changes *for good*: a sun crosses the sky, the camera is
panned and then held, a lamp is switched off and stays off. These are the five sequences of issue 15, each made
from any lat-long map (the lighting of the scene) seen in the output projection (lat-long, or a 180-degree
fish-eye looking up, ../shared/CONVENTIONS.md), with camera noise (default 1 %):

``sun-crossing``
    A small sun (a lobe of ``sun_size`` degrees diameter, total luminance ``power`` times the map's) crossing
    ``arc`` degrees of sky (default 120) in ``frames`` frames (default 600): along a great circle 30 degrees
    above the horizon at each end, over the sky, tilted 25 degrees towards +z.
``hand-held``
    The camera yawing ``amplitude`` degrees (default 10) each way about +y, a sine of ``period`` frames
    (default 100).
``person``
    Someone passing in front of the map's brightest region: a dark band (radiance times ``occlusion``, default
    0.05) ``person_width`` degrees wide (default 20) and 120 degrees tall crossing it from left to right in
    ``duration`` frames (default 60), starting at frame ``start`` (default 40) of ``frames`` (default 200).
``lamp-switch``
    A lamp (a lobe of ``light_size`` degrees, ``power`` times the map's luminance, fixed 35 degrees above the
    horizon) switched off, then on, every ``period`` frames (default 100; on first).
``pan``
    The camera panning ``arc`` degrees (default 90) about +y over ``duration`` frames (default 400), then still
    until ``frames`` (default 600).

Frames are rendered one at a time by bilinear lookup of each output pixel's direction in the (pre-filtered)
map, as :class:`~envlights.video.SyntheticSource` renders its own, so memory stays constant and iterating twice
gives the same frames; every frame's exact lighting is its own pixels (the metrics integrate them,
:func:`envlights.metrics.lasting_truth`).
"""
from __future__ import annotations

import numpy as np

from ..colour import LUMINANCE
from ..errors import EnvlightsError
from ..maps import EnvMap, make_projection
from ..sphere import direction_to_latlong, normalize, rotation_matrix
from ._source import Frame, FrameSource
from ._synthetic import LIGHT_COLOUR, _load_latlong, _lobe_amplitude, _pad, _prefilter, _shipped, camera_noise

#: The scenes of :class:`ChangeSource` and their default frame counts.
CHANGE_SCENES = {"sun-crossing": 600, "hand-held": 300, "person": 200, "lamp-switch": 400, "pan": 600}


def _arc_point(a_deg: float, tilt_deg: float = 25.0, rise_deg: float = 30.0, arc_deg: float = 120.0):
    """The sun's direction at ``a_deg`` degrees along its arc: a great circle tilted ``tilt_deg`` towards +z,
    from ``rise_deg`` above the +x horizon over the sky, ``arc_deg`` long."""
    a = np.radians(rise_deg + (180.0 - 2.0 * rise_deg) * a_deg / arc_deg) if arc_deg > 0 else np.radians(90.0)
    t = np.radians(tilt_deg)
    return np.array([np.cos(a), np.sin(a) * np.cos(t), np.sin(a) * np.sin(t)])


class ChangeSource(FrameSource):
    """Synthetic video of a lasting change of the lighting (see the module docstring for the scenes).

    Parameters
    ----------
    scene : str
        One of :data:`CHANGE_SCENES`.
    map : path, optional
        The lat-long map of the scene's lighting (default the shipped ``city.exr``).
    frames : int, optional
        Number of frames (default: the scene's, :data:`CHANGE_SCENES`).
    projection : {'latlong', 'fisheye'}
        Output projection (fish-eye: a centred 180-degree equidistant circle filling the shorter side, or the
        options of :class:`~envlights.maps.Fisheye`).
    width, height : int, optional
        Output size (lat-long: ``width`` by ``width / 2``, default 256; fish-eye: default 320 x 240).
    noise : float
        Relative camera noise: each pixel and channel times ``1 + noise N(0, 1)`` (default 0.01).
    seed : int
        Seed of the noise.
    fps : float
        Frame rate (default 22).
    power : float
        ``sun-crossing`` and ``lamp-switch``: the light's total luminance as a multiple of the map's (default 2
        for the sun, 1 for the lamp).
    sun_size, light_size : float
        Angular diameter of the sun (default 1 degree) and lobe sigma of the lamp (default 3 degrees). The sun's
        lobe is widened to half an output pixel where it is smaller, so its energy does not alias on the grid.
    arc, amplitude, period, duration, start, occlusion, person_width : float
        The scenes' parameters (module docstring).
    """

    def __init__(self, scene: str, *, map=None, frames: int | None = None, projection: str = "latlong",
                 width: int | None = None, height: int | None = None, noise: float = 0.01, seed: int = 0,
                 fps: float = 22.0, power: float | None = None, sun_size: float = 1.0, light_size: float = 3.0,
                 arc: float | None = None, amplitude: float = 10.0, period: int = 100, duration: int | None = None,
                 start: int = 40, occlusion: float = 0.05, person_width: float = 20.0, **projection_options):
        label = f"synthetic:{scene}"
        if scene not in CHANGE_SCENES:
            raise EnvlightsError(f"{label}: unknown scene (expected one of {', '.join(CHANGE_SCENES)})")
        frames = CHANGE_SCENES[scene] if frames is None else frames
        if int(frames) != frames or frames < 1:
            raise EnvlightsError(f"{label}: frames must be an integer >= 1, got {frames}")
        if not noise >= 0 or not fps > 0 or not period >= 1:
            raise EnvlightsError(f"{label}: noise >= 0, fps > 0 and period >= 1 needed")
        self.scene, self.name, self.length, self.fps = scene, label, int(frames), float(fps)
        self.noise, self.seed = float(noise), int(seed)
        self.power = float(power if power is not None else (2.0 if scene == "sun-crossing" else 1.0))
        self.arc = float(arc if arc is not None else (120.0 if scene == "sun-crossing" else 90.0))
        self.amplitude, self.period, self.start = float(amplitude), int(period), int(start)
        self.duration = int(duration if duration is not None else (60 if scene == "person" else 400))
        self.occlusion, self.person_width = float(occlusion), float(person_width)
        self.projection = make_projection(projection, **{k: v for k, v in projection_options.items()
                                                          if v is not None})
        if self.projection.kind == "latlong":
            w = int(width or 256)
            h, base_width = w // 2, w
        else:
            w, h = int(width or 320), int(height or 240)
            base_width = 2 * max(w, h)
        self.projection.check(h, w, label)
        self.shape = (h, w)
        if self.projection.kind == "latlong":
            pixel_deg = 360.0 / w
        else:
            pixel_deg = self.projection.fov / 2.0 / self.projection.geometry(h, w)[2]
        blur = 0.0 if self.projection.kind == "latlong" and scene != "person" else 1.1
        base = _load_latlong(map or _shipped("city.exr"), base_width, label)
        self._map = _pad(_prefilter(base, blur * pixel_deg / (360.0 / base_width)))
        self._base_size = base.shape[:2]
        self.map_luminance = EnvMap(base).total_luminance
        sun_sigma = np.radians(float(sun_size)) / 2.0
        self._sigma = np.radians(float(light_size)) if scene == "lamp-switch" else \
            float(np.hypot(sun_sigma, np.radians(pixel_deg) / 2.0))
        y, x = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
        d, inside = self.projection.to_direction(x, y, h, w)
        self._dirs = d.reshape(-1, 3).astype(np.float32)
        self._inside = inside.astype(np.float32)
        self.window = self._brightest(base)
        self._lamp = None
        self._still = None

    # ------------------------------------------------------------------------------------------ the scene
    @staticmethod
    def _brightest(latlong: np.ndarray) -> np.ndarray:
        """Direction of the map's brightest region (luminance centroid of the pixels within half the peak of a
        5-pixel blur), where the ``person`` scene's person passes."""
        import cv2

        y = cv2.GaussianBlur(np.ascontiguousarray(latlong @ LUMINANCE.astype(np.float32)), (0, 0), 2.0)
        env = EnvMap(np.repeat(y[..., None], 3, axis=2))
        w = y * env.solid_angles * (y >= 0.5 * y.max())
        return normalize((env.directions * w[..., None]).reshape(-1, 3).sum(axis=0))

    def rotation(self, t: int) -> np.ndarray:
        """Rotation of the world seen by the camera at frame ``t`` (``hand-held`` and ``pan``; else identity)."""
        if self.scene == "hand-held":
            return rotation_matrix(self.amplitude * np.sin(2.0 * np.pi * t / self.period), 0, 0)
        if self.scene == "pan":
            return rotation_matrix(self.arc * min(t, self.duration) / self.duration, 0, 0)
        return np.eye(3)

    def light_direction(self, t: int) -> np.ndarray | None:
        """The sun's or the lamp's direction at frame ``t`` (``None`` where the scene has none or it is off)."""
        if self.scene == "sun-crossing":
            return _arc_point(self.arc * t / max(self.length - 1, 1), arc_deg=self.arc)
        if self.scene == "lamp-switch" and (t // self.period) % 2 == 0:
            e = np.radians(35.0)
            return np.array([-np.cos(e) * 0.6, np.sin(e), np.cos(e) * 0.8])
        return None

    def person_offset(self, t: int) -> float | None:
        """``person``: degrees of azimuth from the brightest region to the person's centre at frame ``t`` (``None``
        when nobody is in the way)."""
        if self.scene != "person" or not self.start <= t < self.start + self.duration:
            return None
        s = (t - self.start + 0.5) / self.duration
        return (s - 0.5) * (2.0 * self.person_width + 40.0)

    def _lookup(self, d: np.ndarray) -> np.ndarray:
        import cv2

        h, w = self.shape
        hb, wb = self._base_size
        u, v = direction_to_latlong(d)
        mx = (u.astype(np.float32) * np.float32(wb) + np.float32(0.5)).reshape(h, w)
        my = (v.astype(np.float32) * np.float32(hb) + np.float32(0.5)).reshape(h, w)
        return cv2.remap(self._map, mx, my, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def _lobe(self, direction) -> np.ndarray:
        c = self._dirs @ normalize(direction).astype(np.float32)
        lobe = np.exp((c - np.float32(1.0)) * np.float32(1.0 / self._sigma ** 2))
        peak = _lobe_amplitude(self._sigma) * self.power * self.map_luminance
        return (lobe.reshape(self.shape) * np.float32(peak))[..., None] * LIGHT_COLOUR.astype(np.float32)

    def _person(self, offset: float) -> np.ndarray:
        """Transmission ``(H, W)`` of the person at ``offset`` degrees of azimuth from the brightest region: a
        band of ``person_width`` degrees (soft edges of 2 degrees), 120 degrees tall about the region's height."""
        wd = self.window
        az0 = np.degrees(np.arctan2(wd[0], -wd[2]))
        el0 = np.degrees(np.arcsin(np.clip(wd[1], -1, 1)))
        d = self._dirs.astype(np.float64)
        az = np.degrees(np.arctan2(d[:, 0], -d[:, 2]))
        el = np.degrees(np.arcsin(np.clip(d[:, 1], -1, 1)))
        dx = (az - az0 - offset + 180.0) % 360.0 - 180.0
        dx *= np.cos(np.radians(np.clip(el0, -80, 80)))
        inside_x = np.clip((self.person_width / 2.0 - np.abs(dx)) / 2.0 + 0.5, 0.0, 1.0)
        inside_y = np.clip((60.0 - np.abs(el - el0)) / 2.0 + 0.5, 0.0, 1.0)
        block = inside_x * inside_y
        return (1.0 - (1.0 - self.occlusion) * block).reshape(self.shape).astype(np.float32)

    def render(self, t: int, rng=None) -> np.ndarray:
        """Linear radiance of frame ``t``, ``(H, W, 3)`` float32 (noise drawn from ``rng`` where given)."""
        rot = self.rotation(t)
        if self.scene in ("hand-held", "pan"):
            rgb = self._lookup(self._dirs @ rot.astype(np.float32))        # R^T d for each direction d
        else:
            if self._still is None:
                self._still = self._lookup(self._dirs)
            rgb = self._still.copy()
        d = self.light_direction(t)
        if d is not None:
            if self.scene == "lamp-switch":
                if self._lamp is None:
                    self._lamp = self._lobe(d)
                rgb += self._lamp
            else:
                rgb += self._lobe(d)
        off = self.person_offset(t)
        if off is not None:
            rgb *= self._person(off)[..., None]
        rgb *= self._inside[..., None]
        if rng is not None and self.noise:
            rgb = camera_noise(rgb, rng, self.noise)
        return np.ascontiguousarray(rgb, dtype=np.float32)

    def __iter__(self):
        rng = np.random.default_rng(self.seed)
        first = None
        for t in range(self.length):
            rgb = self.render(t, rng)
            envmap = first = EnvMap(rgb, self.projection, name=self.name) if first is None else first
            if t:
                envmap = first.with_rgb(rgb)
            yield Frame(t, t / self.fps, envmap, f"{self.name}#{t}")
