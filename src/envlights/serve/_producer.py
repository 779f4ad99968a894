"""The producer: frames from a source, light sets from the stream, one message per frame for the pages.

It runs in a thread of its own (the stream's numpy and numba work releases the GIL only in part, and a camera read
blocks); each finished frame is handed to the server's event loop through a thread-safe callback, where the newest
frame replaces the older one in every page's one-slot mailbox (:mod:`._hub`).

The lights are those of ``envlights video``: :class:`envlights.temporal.LightStream` with its defaults (stable
lights, no filter). With ``weak = M > 0`` the map is first split at the threshold of the first frame
(:func:`envlights.lights.split_threshold` for the ``n`` strong lights, kept for the whole stream so the split does
not jump): the stream makes the ``n`` strong lights of the strong part and :func:`envlights.lights.progressive`
the ``M`` weak lights of the weak part (light k is sequence point k in every frame), so the set sums to the map's
total, strong lights first (CONVENTIONS.md).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import EnvlightsError
from ._protocol import ENDED, encode_frame
from ._tone import default_ev, tonemap_aces

#: Widest plate sent (pixels of the lat-long JPEG).
PLATE_WIDTH = 1024
#: JPEG quality of the plate.
JPEG_QUALITY = 85


@dataclass(frozen=True)
class Packet:
    """One frame for the pages: its light set and map, and what is made of them when a client first takes the frame
    (:attr:`message`, :attr:`json`, made once and shared by every client). A frame that every page drops (a page
    slower than the stream) costs no exposure, plate or message: the producer only makes the lights."""

    frame: int
    capture_time: float
    lights: object = field(repr=False)
    envmap: object = field(default=None, repr=False)
    fps: float = 0.0
    ended: bool = False

    @cached_property
    def ev(self) -> float:
        """The exposure of ``envlights render`` for the frame's map (:func:`._tone.default_ev`), in stops."""
        return float(default_ev(self.envmap)) if self.envmap is not None else 0.0

    @cached_property
    def message(self) -> bytes:
        """The binary frame message of :mod:`._protocol` (lights, header, the plate as JPEG)."""
        lights = self.lights
        plate = plate_jpeg(self.envmap, self.ev) if self.envmap is not None else b""
        strong = lights.strong if lights.strong is not None else np.ones(len(lights), bool)
        return encode_frame(lights.frame, self.capture_time, self.ev, lights.directions, lights.rgb, strong, plate,
                            self.fps, ENDED if self.ended else 0)

    @cached_property
    def json(self) -> str:
        """The light set (CONVENTIONS.md light-set JSON) with ``exposure_ev``."""
        import json

        d = self.lights.to_dict()
        d["exposure_ev"] = self.ev
        return json.dumps(d)


@dataclass(frozen=True)
class Status:
    """The source's state for the pages: 'running', 'ended' or 'failed', with a one-line message."""

    state: str
    message: str = ""


class FrameLights:
    """Frames in, light sets (strong then weak) out, with the frame's map for its plate.

    Parameters
    ----------
    n : int
        Strong lights (the stream's lights).
    weak : int
        Weak lights of the weak part of the map (0: none; the stream's lights are then all of the map).
    **stream_options
        Passed to :class:`~envlights.temporal.LightStream` (``method=``, ``filter=`` ...).
    """

    def __init__(self, n: int, weak: int = 0, **stream_options):
        from ..temporal import LightStream            # here, not at import: the server answers the page meanwhile

        if int(weak) != weak or weak < 0:
            raise EnvlightsError(f"--weak {weak}: must be an integer >= 0")
        self.n, self.weak = int(n), int(weak)
        self.stream = LightStream(self.n, **stream_options)
        self.tau = None
        self.pending: dict = {}                  # frame number -> (map, weak lights) until the stream gives its set

    def push(self, frame) -> list:
        """``[(LightSet, EnvMap)]`` the stream has ready after this frame (0 or 1 for the default stream)."""
        from ..lights import progressive, split_map, split_threshold
        from ..video import Frame

        env = frame.envmap
        weak = None
        if self.weak:
            if self.tau is None:
                self.tau = split_threshold(env, self.n)
            strong_map, weak_map = split_map(env, self.tau)
            if weak_map.total_luminance > 0:
                weak = progressive(weak_map, self.weak)
            frame = Frame(frame.index, frame.time, strong_map, frame.name)
        self.pending[frame.index] = (env, weak)
        return [self._combine(s) for s in self.stream.push(frame)]

    def flush(self) -> list:
        return [self._combine(s) for s in self.stream.flush()]

    def _combine(self, strong):
        from ..lights import LightSet

        env, weak = self.pending.pop(strong.frame, (None, None))
        for k in [k for k in self.pending if k < strong.frame]:
            del self.pending[k]
        n_weak = self.weak
        if weak is None:
            wd, wc, ws = np.tile([[0.0, 1.0, 0.0]], (n_weak, 1)), np.zeros((n_weak, 3)), np.zeros(n_weak)
        else:
            wd, wc = weak.directions, weak.rgb
            ws = weak.solid_angle if weak.solid_angle is not None else np.zeros(len(weak))
        ss = strong.solid_angle if strong.solid_angle is not None else np.zeros(len(strong))
        total = env.total_rgb if env is not None else strong.total_rgb
        flags = np.r_[np.ones(len(strong), bool), np.zeros(len(wd), bool)] if n_weak else None
        lights = LightSet(np.vstack([strong.directions, wd]), np.vstack([strong.rgb, wc]), np.r_[ss, ws], total,
                          strong.method, strong.source, strong.frame, dict(strong.extra), strong=flags)
        return lights, env


def plate_jpeg(envmap, ev: float) -> bytes:
    """The map's lat-long picture, tone-mapped as ``render`` does (``ev``, ACES, sRGB), as JPEG bytes."""
    import cv2

    latlong = envmap.to_latlong()
    rgb = np.asarray(latlong.rgb, np.float32)
    if rgb.shape[1] > PLATE_WIDTH:
        rgb = cv2.resize(rgb, (PLATE_WIDTH, PLATE_WIDTH // 2), interpolation=cv2.INTER_AREA)
    px = np.round(tonemap_aces(rgb, ev) * 255.0).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(px[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise EnvlightsError("cannot encode the plate as JPEG")
    return buf.tobytes()


def make_packet(lights, envmap, capture_time: float, fps: float, ended: bool = False) -> Packet:
    """The packet of one light set and its frame's map (its message and JSON made when first asked for)."""
    return Packet(int(lights.frame), capture_time, lights, envmap, float(fps), ended)


class Producer(threading.Thread):
    """Reads ``source`` (a :class:`~envlights.video.FrameSource`), makes each frame's packet and hands it to
    ``publish(packet)``; ``status(Status)`` when the source ends or fails. :meth:`stop` ends it at the next frame.

    ``publish`` and ``status`` are called from this thread (the server wraps them in
    ``loop.call_soon_threadsafe``). ``pace``: a source of known length (files, a synthetic sequence) is played at
    its frame rate (frame times from its first frame), not as fast as frames can be made; a live source (a camera)
    paces itself. ``prepare()``, when given and true (a page takes frames), has each packet's frame message made here
    before it is published, so that a page that answers its last frame gets the next one at once instead of
    waiting for its exposure, plate and message to be made; else the first client that takes a packet makes it.
    """

    def __init__(self, source, lights: FrameLights, publish, status, frames: int | None = None, pace: bool = True,
                 prepare=None):
        super().__init__(name="envlights-serve-producer", daemon=True)
        self.source, self.lights, self.publish, self.status = source, lights, publish, status
        self.prepare = prepare
        self.frames = frames
        self.pace = bool(pace) and getattr(source, "length", None) is not None
        self._stop_event = threading.Event()
        self.count = 0

    def stop(self) -> None:
        self._stop_event.set()

    def run(self) -> None:
        # BLAS on one thread: its small products gain nothing from a second one, and OpenBLAS's threads spin
        # against the browser drawing on the same cores (a map's white exposure: 20 ms on one, 190 on two)
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            self._run()

    def _publish(self, packet) -> None:
        if self.prepare is not None and self.prepare():
            packet.message                                      # noqa: B018 -- made here (cached on the packet)
        self.publish(packet)

    def _run(self) -> None:
        times = []
        start = None
        try:
            with self.source as source:
                for frame in source:
                    if self._stop_event.is_set():
                        return
                    if self.pace and frame.time is not None:
                        if start is None:
                            start = time.perf_counter() - float(frame.time)
                        ahead = start + float(frame.time) - time.perf_counter()
                        if ahead > 0 and self._stop_event.wait(ahead):
                            return
                    captured = time.time()
                    times.append(time.perf_counter())
                    times = times[-30:]
                    fps = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 0.0
                    for lights, env in self.lights.push(frame):
                        self._publish(make_packet(lights, env, captured, fps))
                    self.count += 1
                    if self.frames is not None and self.count >= self.frames:
                        break
                for lights, env in self.lights.flush():
                    self._publish(make_packet(lights, env, time.time(), 0.0))
            if not self._stop_event.is_set():
                self.status(Status("ended", f"{getattr(self.source, 'name', 'source')}: the source ended after "
                                            f"{self.count} frames"))
        except EnvlightsError as exc:
            self.status(Status("failed", " ".join(str(exc).split())))
        except Exception as exc:  # noqa: BLE001 -- a source's failure is shown, not a traceback
            self.status(Status("failed", f"{type(exc).__name__}: {' '.join(str(exc).split())}"))
