"""Synthetic HDR video from a real map, for tests, benchmarks and demos: ``synthetic:NAME``.

Every scene is the (downsampled) map seen through a time-dependent rotation, plus optional small bright lights,
plus camera noise and exposure jitter, rendered into the output projection (lat-long or a 180-degree fish-eye per
../shared/CONVENTIONS.md) by bilinear lookup of each output pixel's direction; a fish-eye frame gets the map's
bright peaks (a small sun) splatted exactly instead (:mod:`._synthetic_splat`: each pixel the mean radiance over
its footprint). Frames are made one at a time when iterated, so memory stays constant over any number of frames,
and iterating twice gives the same frames.

Scenes
------
``static``
    The map as it is, with camera noise (default 2 %) and exposure jitter (default 1 %).
``turn``
    The map turning ``degrees_per_frame`` (default 0.5) a frame about ``axis`` (``y``, up, by default; or ``x``,
    ``z``).
``moving-light``
    A bright small light (Gaussian lobe of ``light_size`` degrees, total luminance ``power`` times the map's) moving
    ``degrees_per_frame`` (default 0.5) a frame along a great circle from the +x horizon over the sky (tilted 20
    degrees towards +z) to the -x horizon and back.
``lamp``
    A lamp (the same lobe, fixed 45 degrees above the +x horizon, :data:`LAMP_DIRECTION`) switching on and off
    every ``period`` frames (default 24): a step in brightness.
``crossfade``
    Between the map and ``map2`` (default the shipped ``forest.exr``): ``hold`` frames of the first, a linear fade
    over ``fade`` frames, ``hold`` of the second, a fade back, and so on.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..colour import LUMINANCE
from ..errors import EnvlightsError, EnvlightsWarning
from ..io import read_hdr
from ..maps import EnvMap, make_projection, shipped_maps
from ..sphere import direction_to_latlong, normalize, rotation_matrix
from ._source import Frame, FrameSource
from ._synthetic_lens import LensResponse, camera_pose, dual_lenses, seen_directions, take_lens_options
from ._synthetic_splat import PEAK, PeakSplat

#: The scenes of :class:`SyntheticSource`.
SCENES = ("static", "turn", "moving-light", "lamp", "crossfade")

#: Where the ``lamp`` scene's lamp is (45 degrees above the +x horizon).
LAMP_DIRECTION = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0])

#: Colour of the synthetic lights (warm white), scaled to luminance 1.
LIGHT_COLOUR = np.array([1.0, 0.9, 0.75]) / (np.array([1.0, 0.9, 0.75]) @ LUMINANCE)


def _shipped(name: str) -> Path:
    for p in shipped_maps():
        if p.name == name:
            return p
    raise EnvlightsError(f"{name}: not a shipped map")


def _load_latlong(path, width: int, label: str) -> np.ndarray:
    """The lat-long map ``path`` resampled to ``width x width / 2`` by area averaging, float32."""
    import cv2

    if Path(path).parent == _shipped("city.exr").parent:     # the shipped maps' few negative pixels: no warning
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EnvlightsWarning)
            rgb = read_hdr(path)
    else:
        rgb = read_hdr(path)
    h, w = rgb.shape[:2]
    if w != 2 * h:
        raise EnvlightsError(f"{label}: {path}: the synthetic source needs a 2:1 lat-long map, got {w} x {h}")
    interp = cv2.INTER_AREA if width < w else cv2.INTER_LINEAR
    return np.ascontiguousarray(cv2.resize(rgb, (width, width // 2), interpolation=interp), dtype=np.float32)


def _pad(latlong: np.ndarray) -> np.ndarray:
    """One column wrapped on each side and one row repeated at each pole, for bilinear lookup across the seam."""
    p = np.concatenate([latlong[:, -1:], latlong, latlong[:, :1]], axis=1)
    return np.ascontiguousarray(np.concatenate([p[:1], p, p[-1:]], axis=0))


def _prefilter(latlong: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian blur of ``sigma`` pixels, wrapping around in longitude (energy kept)."""
    if sigma <= 0:
        return latlong
    import cv2

    pad = int(np.ceil(3 * sigma)) + 1
    wide = np.concatenate([latlong[:, -pad:], latlong, latlong[:, :pad]], axis=1)
    return np.ascontiguousarray(cv2.GaussianBlur(wide, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)[:, pad:-pad])


def camera_noise(rgb: np.ndarray, rng, noise: float, gain=np.float32(1.0)) -> np.ndarray:
    """``rgb`` times ``gain (1 + noise N(0, 1))`` per pixel and channel, the factor clamped at 0 (float32)."""
    n = rng.standard_normal(rgb.shape, dtype=np.float32)
    n *= np.float32(noise)
    n += np.float32(1.0)
    np.maximum(n, np.float32(0.0), out=n)
    n *= gain
    return rgb * n


def _lobe_amplitude(sigma: float) -> float:
    """Radiance peak of the lobe ``exp((cos a - 1) / sigma^2)`` that integrates to 1 over the sphere."""
    s2 = sigma * sigma
    return 1.0 / (2.0 * np.pi * s2 * (1.0 - np.exp(-2.0 / s2)))


class SyntheticSource(FrameSource):
    """A synthetic HDR video made from a real map (see the module docstring for the scenes).

    Parameters
    ----------
    scene : str
        One of :data:`SCENES`.
    frames : int
        Number of frames (default 240).
    fps : float
        Frame rate (default 22, the seed system's camera).
    noise : float, optional
        Relative camera noise: every pixel and channel is multiplied by ``1 + noise * N(0, 1)`` (clamped at 0).
        Default 0.02 for ``static``, else 0.
    jitter : float, optional
        Exposure jitter: every frame is multiplied by ``exp(jitter * N(0, 1))``. Default 0.01 for ``static``, else 0.
    seed : int
        Seed of the noise (default 0).
    degrees_per_frame : float
        ``turn``: the rotation a frame; ``moving-light``: the light's step along its path (default 0.5).
    axis : {'y', 'x', 'z'}
        ``turn``: the axis of the rotation (default y, up).
    map, map2 : path, optional
        The lat-long map (default the shipped ``city.exr``) and, for ``crossfade``, the second map (default the
        shipped ``forest.exr``).
    width, height : int, optional
        Output size. Lat-long: ``width`` (default 256) by ``width / 2``. Fish-eye: default 256 x 256. In a spec,
        ``size=WxH`` sets both.
    projection : {'latlong', 'fisheye', 'dual-fisheye'}
        Output projection; fish-eye options (``fov``, ``model``, ``cx``, ``cy``, ``radius``) as the core's
        :class:`~envlights.maps.Fisheye` (default a centred 180-degree equidistant circle filling the shorter side);
        dual-fisheye (default 1920 x 960, two 190-degree circles) and lens options as
        :mod:`envlights.video._synthetic_lens` (``k``, ``xi``, ``alpha``, ``back_rotate``, ``gain``, ...).
    power : float
        ``moving-light`` and ``lamp``: the light's total luminance as a multiple of the map's (default 1).
    light_size : float
        ``moving-light`` and ``lamp``: the light's angular size (lobe sigma) in degrees (default 3).
    period : int
        ``lamp``: frames on, then frames off (default 24).
    hold, fade : int
        ``crossfade``: frames held on each map and frames of each fade (defaults 24 and 48).
    supersample : int
        Sub-pixels a side averaged into each output pixel (default 1).
    blur : float, optional
        Gaussian pre-filter of the source map, sigma in output pixels, so that a small sun keeps its energy as it
        moves over pixels that do not follow the lat-long grid. Default 1.1 for fish-eye frames and lat-long
        frames turning about x or z (their total luminance then varies by about 0.1 % over a turn, against
        2.5 % unfiltered), 0 otherwise (a turn about +y of a lat-long frame is an exact shift of its columns).
    peak : float, optional
        Fish-eye frames: the map's luminance above ``peak`` times its 99th percentile (default
        :data:`~envlights.video._synthetic_splat.PEAK`) is splatted into the frame's pixels, each pixel showing
        the mean radiance over its footprint, so a small sun keeps its energy (:mod:`._synthetic_splat`); 0 looks
        every pixel up bilinearly.
    """

    def __init__(self, scene: str = "turn", *, frames: int = 240, fps: float = 22.0, noise: float | None = None,
                 jitter: float | None = None, seed: int = 0, degrees_per_frame: float = 0.5, axis: str = "y",
                 map=None, map2=None, width: int | None = None, height: int | None = None,
                 projection: str = "latlong", power: float = 1.0, light_size: float = 3.0, period: int = 24,
                 hold: int = 24, fade: int = 48, supersample: int = 1, blur: float | None = None,
                 peak: float | None = None, **projection_options):
        label = f"synthetic:{scene}"
        if scene not in SCENES:
            raise EnvlightsError(f"{label}: unknown synthetic scene (expected one of {', '.join(SCENES)})")
        if axis not in ("x", "y", "z"):
            raise EnvlightsError(f"{label}: axis must be x, y or z, got '{axis}'")
        if projection not in ("latlong", "fisheye", "dual-fisheye"):
            raise EnvlightsError(f"{label}: synthetic frames are latlong or fisheye (one circle or dual-fisheye), "
                                 f"got '{projection}'")
        for key, value, low in (("frames", frames, 1), ("period", period, 1), ("hold", hold, 0), ("fade", fade, 1)):
            if int(value) != value or value < low:
                raise EnvlightsError(f"{label}: {key} must be an integer >= {low}, got {value}")
        for key, value in (("fps", fps), ("light_size", light_size), ("power", power)):
            if not value > 0:
                raise EnvlightsError(f"{label}: {key} must be positive, got {value}")
        for key, value in (("noise", noise), ("jitter", jitter)):
            if value is not None and not value >= 0:
                raise EnvlightsError(f"{label}: {key} must be >= 0, got {value}")
        projection_options = {k: v for k, v in projection_options.items() if v is not None}
        lens_taken = take_lens_options(label, projection, projection_options)   # lens models, 360 cameras
        self.scene, self.name, self.fps, self.length = scene, label, float(fps), int(frames)
        self.noise = (0.02 if scene == "static" else 0.0) if noise is None else float(noise)
        self.jitter = (0.01 if scene == "static" else 0.0) if jitter is None else float(jitter)
        self.seed, self.step, self.axis = int(seed), float(degrees_per_frame), axis
        self.power, self.sigma, self.period = float(power), np.radians(light_size), int(period)
        self.hold, self.fade = int(hold), int(fade)

        if projection == "latlong":
            if projection_options:
                raise EnvlightsError(f"{label}: the lat-long projection takes no options "
                                     f"(got {', '.join(projection_options)})")
            w = int(width or 256)
            if height is not None and int(height) * 2 != w:
                raise EnvlightsError(f"{label}: a lat-long frame is 2:1, got width {w} and height {height}")
            h, base_width = w // 2, w
        elif projection == "dual-fisheye":               # two circles side by side, 1920 x 960 by default
            w = int(width or (2 * height if height else 1920))
            h = int(height or w // 2)
            base_width = w                               # about as fine as the circles' pixels
        else:
            w = int(width or (height or 256))
            h = int(height or w)
            base_width = 2 * max(w, h)                   # the source about as fine as the sub-pixels
        if w < 4 or h < 2:
            raise EnvlightsError(f"{label}: frame size {w} x {h} is too small")
        self.projection = dual_lenses(label, make_projection(projection, **projection_options), lens_taken, h, w)
        self.projection.check(h, w, label)
        self.shape = (h, w)
        if int(supersample) != supersample or supersample < 1:
            raise EnvlightsError(f"{label}: supersample must be a positive integer, got {supersample}")
        self.supersample = k = int(supersample)
        if blur is None:
            blur = 1.1 if projection != "latlong" or (scene == "turn" and axis != "y") else 0.0
        if not blur >= 0:
            raise EnvlightsError(f"{label}: blur must be >= 0, got {blur}")
        if projection == "latlong":
            pixel_deg = 360.0 / w
        elif projection == "dual-fisheye":
            front = self.projection.lenses(h, w)[0]
            pixel_deg = front.fov / 2.0 / front.radius
        else:
            pixel_deg = self.projection.fov / 2.0 / self.projection.geometry(h, w)[2]
        sigma = float(blur) * pixel_deg / k / (360.0 / base_width)       # in source pixels

        self._full = [_prefilter(_load_latlong(map or _shipped("city.exr"), base_width, label), sigma)]
        if scene == "crossfade":
            self._full.append(_prefilter(_load_latlong(map2 or _shipped("forest.exr"), base_width, label), sigma))
        hb, wb = self._full[0].shape[:2]
        self._base_size = (hb, wb)
        base = EnvMap(self._full[0], name=label)
        self.map_luminance = base.total_luminance           # the map's integral of luminance over the sphere (sr)
        self.camera_rotation, self.start = camera_pose(label, lens_taken)     # a rig's camera: turned, late
        if peak is not None and not peak >= 0:
            raise EnvlightsError(f"{label}: peak must be >= 0, got {peak}")
        # a fish-eye frame: the maps' bright peaks splatted exactly, the rest looked up (a small sun's energy kept)
        self._splats = [PeakSplat(m, self.projection, h, w, self.camera_rotation, PEAK if peak is None else peak)
                        if projection != "latlong" else None for m in self._full]
        self._maps = [_pad(m if sp is None else sp.clipped) for m, sp in zip(self._full, self._splats)]

        y, x = np.meshgrid((np.arange(h * k) + 0.5) / k, (np.arange(w * k) + 0.5) / k, indexing="ij")
        d, inside = seen_directions(self.projection, x, y, h, w, k)
        d = d @ self.camera_rotation.T
        self._dirs = d.reshape(-1, 3).astype(np.float32)
        self._cols = [np.ascontiguousarray(self._dirs[:, i]) for i in range(3)]
        self._inside = inside.astype(np.float32)[..., None]
        self._u0, self._v0 = (a.astype(np.float32) for a in direction_to_latlong(self._dirs))
        self._template = None
        self._lamp = None
        self._response = LensResponse(label, self.projection, h, w, self.length, lens_taken)

    # ------------------------------------------------------------------------------------------ the scene
    def source_map(self, k: int = 0) -> EnvMap:
        """The (pre-filtered) lat-long map the frames are rendered from (``k = 1``: crossfade's second map)."""
        return EnvMap(self._full[k], name=self.name)

    def rotation(self, t: int) -> np.ndarray:
        """World rotation of the map at frame ``t`` (the ``turn`` scene; identity otherwise)."""
        if self.scene != "turn":
            return np.eye(3)
        a = self.step * t
        return rotation_matrix(*{"y": (a, 0, 0), "x": (0, a, 0), "z": (0, 0, a)}[self.axis])

    def light_direction(self, t: int) -> np.ndarray | None:
        """Direction of the scene's small light at frame ``t`` (``moving-light``, ``lamp``), else ``None``."""
        if self.scene == "lamp":
            return LAMP_DIRECTION
        if self.scene == "moving-light":
            span = 160.0                                   # from 10 to 170 degrees along the arc, and back
            s = (self.step * t) % (2 * span)
            a = np.radians(10.0 + (s if s <= span else 2 * span - s))
            tilt = np.radians(20.0)
            return np.array([np.cos(a), np.sin(a) * np.cos(tilt), np.sin(a) * np.sin(tilt)])
        return None

    def light_on(self, t: int) -> bool:
        """Whether the lamp is on at frame ``t`` (on for ``period`` frames, then off for ``period``)."""
        return self.scene != "lamp" or (t // self.period) % 2 == 0

    def fade_weight(self, t: int) -> float:
        """``crossfade``: the weight of the second map at frame ``t`` (0 to 1)."""
        cycle = 2 * (self.hold + self.fade)
        s = t % cycle
        half = self.hold + self.fade
        ramp = np.clip((s % half - self.hold) / self.fade, 0.0, 1.0) if self.fade else 1.0
        return float(ramp if s < half else 1.0 - ramp)

    def _lookup(self, padded: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        import cv2

        h, w = self.shape[0] * self.supersample, self.shape[1] * self.supersample
        hb, wb = self._base_size
        mx = (u * np.float32(wb) + np.float32(0.5)).reshape(h, w)   # +1 for the padding, -0.5 for pixel centres
        my = (v * np.float32(hb) + np.float32(0.5)).reshape(h, w)
        return cv2.remap(padded, mx, my, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def _turned_uv(self, rot):
        """Lat-long ``(u, v)`` of ``R^T d`` for every output direction ``d`` (float32, column by column)."""
        r = rot.astype(np.float32)
        x, y, z = (self._cols[0] * r[0, j] + self._cols[1] * r[1, j] + self._cols[2] * r[2, j] for j in range(3))
        u = np.arctan2(x, -z) * np.float32(0.5 / np.pi)
        u += u < 0
        v = np.arccos(np.clip(y, -1.0, 1.0)) * np.float32(1.0 / np.pi)
        return u, v

    def _finish(self, rgb: np.ndarray) -> np.ndarray:
        """Sub-pixel image to output pixels: zero outside the fish-eye circle, mean of each k x k block."""
        import cv2

        if self.projection.kind != "latlong":
            rgb = rgb * (self._inside if rgb.ndim == 3 else self._inside[..., 0])
        if self.supersample > 1:
            h, w = self.shape
            rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)      # the mean of each k x k block
        return rgb

    def _with_peaks(self, rgb: np.ndarray, k: int, rotation=None) -> np.ndarray:
        """``rgb`` plus map ``k``'s splatted peaks (turned by ``rotation``), where it has any."""
        splat = self._splats[k]
        peaks = None if splat is None else splat.image(rotation)
        return rgb if peaks is None else rgb + peaks

    def _background(self, t: int) -> np.ndarray:
        if self.scene == "turn":
            a = self.step * t
            rot = self.rotation(t)
            if self.axis == "y":                            # a turn about +y only shifts u: R^T d has phi + a
                u = self._u0 + np.float32(a / 360.0 % 1.0)
                u -= u >= 1
                return self._with_peaks(self._finish(self._lookup(self._maps[0], u, self._v0)), 0, rot)
            return self._with_peaks(self._finish(self._lookup(self._maps[0], *self._turned_uv(rot))), 0, rot)
        if self._template is None:                          # a still background: rendered once
            self._template = [self._with_peaks(self._finish(self._lookup(m, self._u0, self._v0)), i)
                              for i, m in enumerate(self._maps)]
        if self.scene == "crossfade":
            w = np.float32(self.fade_weight(t))
            return (np.float32(1.0) - w) * self._template[0] + w * self._template[1]
        return self._template[0]

    def _lobe(self, d) -> np.ndarray:
        """The small light's radiance image (one channel, output pixels) for a light in direction ``d``."""
        n = normalize(d).astype(np.float32)
        c = self._cols[0] * n[0] + self._cols[1] * n[1] + self._cols[2] * n[2]
        k = self.supersample
        lobe = np.exp((c - np.float32(1.0)) * np.float32(1.0 / self.sigma ** 2))
        peak = _lobe_amplitude(self.sigma) * self.power * self.map_luminance
        return self._finish(lobe.reshape(self.shape[0] * k, self.shape[1] * k)) * np.float32(peak)

    def render(self, t: int, rng=None) -> np.ndarray:
        """Linear radiance of frame ``t``, ``(H, W, 3)`` float32 (noise drawn from ``rng`` where given)."""
        t = t + self.start
        rgb = self._background(t)
        d = self.light_direction(t)
        if d is not None and self.light_on(t):
            if self.scene == "lamp":                        # a fixed lamp: its image is made once
                if self._lamp is None:
                    self._lamp = self._lobe(d)
                lobe = self._lamp
            else:
                lobe = self._lobe(d)
            rgb = rgb + lobe[..., None] * LIGHT_COLOUR.astype(np.float32)
        response = self._response.factor(t)             # a lens's gain, vignetting
        if response is not None:
            rgb = rgb * response
        if rng is not None and (self.noise or self.jitter):
            gain = np.float32(np.exp(self.jitter * rng.standard_normal())) if self.jitter else np.float32(1.0)
            if self.noise:
                rgb = camera_noise(rgb, rng, self.noise, gain)
            else:
                rgb = rgb * gain
        if self._template is not None and rgb is self._template[0]:
            rgb = rgb.copy()                                # frames never share the cached template
        return np.ascontiguousarray(rgb, dtype=np.float32)

    def __iter__(self):
        rng = np.random.default_rng(self.seed)
        first = None
        for t in range(self.length):
            rgb = self.render(t, rng)
            if first is None:
                first = EnvMap(rgb, self.projection, self.camera_rotation, name=self.name)
                envmap = first
            else:
                envmap = first.with_rgb(rgb)
            yield Frame(t, t / self.fps, envmap, f"{self.name}#{t}")
