"""Running the server: the aiohttp site, the producer thread, a clean stop (Ctrl-C) and a background form."""
from __future__ import annotations

import asyncio
import ipaddress
import logging
import threading

from aiohttp import web

from ..errors import EnvlightsError
from ._app import LOG, App
from ._hub import Hub
from ._producer import Producer, Status

#: The address bound unless told otherwise.
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
LOCAL_NAMES = ("127.0.0.1", "localhost", "[::1]")


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def allowed_hosts(host: str, port: int):
    """The ``Host`` header values a server bound to ``host:port`` answers (None: any, bound to every interface)."""
    if host in ("0.0.0.0", "::", ""):
        return None
    names = set(LOCAL_NAMES) | {host, f"[{host}]" if ":" in host else host}
    return {f"{n}:{port}" for n in names} | ({n for n in names} if port == 80 else set())


class Server:
    """One ``envlights serve``: a source's frames, through :class:`._producer.FrameLights`, to every page.

    Parameters
    ----------
    source : FrameSource or None
        Frames (:func:`envlights.video.open_source`); opened by the producer thread, closed when it ends. None:
        given later to :meth:`start_producer` (the page is served meanwhile).
    lights : FrameLights or None
        The light sets of the frames (None: given to :meth:`start_producer`).
    scene : bytes
        ``/scene.bin`` (:func:`._scene.scene_payload`).
    host, port : str, int
        Where to listen (port 0: any free port; :attr:`port` is the one bound).
    on_status : callable, optional
        Called on the event loop with the source's :class:`Status` when it ends or fails (the CLI's one line).
    frames : int, optional
        Stop after this many frames of the source.
    pace : bool
        Play a source of known length at its frame rate (default; :class:`._producer.Producer`).
    """

    def __init__(self, source, lights, scene: bytes, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 frames: int | None = None, on_status=None, pace: bool = True):
        self.source, self.lights, self.scene = source, lights, scene
        self.host, self.port, self.frames = host, int(port), frames
        self.on_status = on_status
        self.pace = pace
        self.hub = Hub(Status("running"))
        self.app = None
        self.runner = None
        self.producer = None
        self.loop = None
        self._stopped = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    async def start(self) -> None:
        """Bind the address and start the producer (on the running event loop)."""
        self.loop = asyncio.get_running_loop()
        self._stopped = asyncio.Event()
        self.app = App(self.hub, self.scene, hosts=None)
        self.runner = web.AppRunner(self.app.application(), access_log=None, handle_signals=False,
                                    shutdown_timeout=0.5)
        await self.runner.setup()
        site = web.TCPSite(self.runner, self.host, self.port)
        try:
            await site.start()
        except OSError as exc:
            await self.runner.cleanup()
            raise EnvlightsError(f"{self.host}:{self.port}: cannot listen ({exc.strerror or exc})") from None
        self.port = int(self.runner.addresses[0][1])
        self.app.hosts = allowed_hosts(self.host, self.port)
        if self.source is not None and self.lights is not None:
            self.start_producer(self.source, self.lights)

    def start_producer(self, source, lights) -> None:
        """Start making the frames of ``source`` with ``lights`` (on the loop, after :meth:`start`)."""
        self.source, self.lights = source, lights
        self.producer = Producer(source, lights, self._publish, self._status, frames=self.frames, pace=self.pace,
                                 prepare=lambda: self.app is not None and self.app.wants_messages())
        self.producer.start()

    def _call(self, fn, *args) -> None:
        try:
            self.loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:                # the loop has closed (stopping): nobody is left to tell
            self.producer.stop()

    def _publish(self, packet) -> None:
        self._call(self.hub.publish, packet)

    def _status(self, status) -> None:
        def apply():
            self.hub.set_status(status)
            if self.on_status is not None:
                self.on_status(status)
        self._call(apply)

    async def wait(self) -> None:
        await self._stopped.wait()

    async def stop(self) -> None:
        """Stop the producer (at its next frame) and close every connection."""
        if self.producer is not None:
            self.producer.stop()
        if self.runner is not None:
            await self.runner.cleanup()
            self.runner = None
        if self._stopped is not None:
            self._stopped.set()


class BackgroundServer:
    """A :class:`Server` on an event loop of its own thread (tests, the bench): ``with BackgroundServer(...) as s``.

    :meth:`call` runs a function on the server's loop and returns its result (to read its state safely).
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("port", 0)
        self.server = Server(*args, **kwargs)
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name="envlights-serve-loop", daemon=True)

    def __enter__(self) -> Server:
        self.thread.start()
        asyncio.run_coroutine_threadsafe(self.server.start(), self.loop).result()
        return self.server

    def call(self, fn, *args):
        async def run():
            return fn(*args)
        return asyncio.run_coroutine_threadsafe(run(), self.loop).result()

    def __exit__(self, *exc) -> None:
        asyncio.run_coroutine_threadsafe(self.server.stop(), self.loop).result()
        if self.server.producer is not None:
            self.server.producer.join()
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join()
        self.loop.close()


def configure_log(level=logging.INFO) -> None:
    """The server's log lines on stderr, ``envlights serve: <message>``."""
    if not LOG.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("envlights serve: %(message)s"))
        LOG.addHandler(handler)
    LOG.setLevel(level)
    LOG.propagate = False
