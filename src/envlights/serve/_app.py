"""The aiohttp application: the page's own files from memory, the frame WebSocket, the light-set JSON and SSE.

Routes (nothing else answers; no path of a request reaches the file system):

- ``GET /`` and the page's files (:data:`STATIC`): read from the package once, served from an in-memory table
  looked up by the exact path -- ``/../../etc/passwd`` and every encoded variant are simply not in it (404);
- ``GET /scene.bin``: the meshes, camera and shadow settings (:mod:`._scene`);
- ``GET /ws``: the page's WebSocket, one binary frame message a frame (:mod:`._protocol`), newest frame wins
  (:mod:`._hub`), the next one sent when the page has answered the last with ``{"type": "drawn", "frame": ...,
  "capture_time": ..., "drawn_time": ..., "ms": ...}`` (kept for the statistics) or ``{"type": "skipped",
  "frame": ...}``; any other message is dropped with a log line and the connection kept;
- ``GET /lights/latest.json``: the latest light set (CONVENTIONS.md light-set JSON, plus ``exposure_ev``);
- ``GET /lights/stream``: the same as Server-Sent Events, one ``lights`` event a frame (newest wins too), a
  ``status`` event when the source ends or fails.

A WebSocket or SSE request with an ``Origin`` other than the server's own address is refused (403), and so is a
request whose ``Host`` is not one of the server's names (DNS rebinding); a request without ``Origin`` (a program,
not a browser page) is served.
"""
from __future__ import annotations

import asyncio
import json
import logging
import math
from collections import deque
from importlib import resources

from aiohttp import WSMsgType, web

LOG = logging.getLogger("envlights.serve")

#: The page's files: request path -> (file in ``envlights/serve/static``, content type).
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/page.js": ("page.js", "text/javascript; charset=utf-8"),
    "/atlas.js": ("atlas.js", "text/javascript; charset=utf-8"),
    "/weak.js": ("weak.js", "text/javascript; charset=utf-8"),
    "/shaders.js": ("shaders.js", "text/javascript; charset=utf-8"),
    "/ground.js": ("ground.js", "text/javascript; charset=utf-8"),
    "/three.module.js": ("three.module.js", "text/javascript; charset=utf-8"),
    "/three.core.js": ("three.core.js", "text/javascript; charset=utf-8"),
    "/LICENSE.three.txt": ("LICENSE.three.txt", "text/plain; charset=utf-8"),
}
#: Largest message a page may send (bytes); a larger one closes its connection (aiohttp's limit).
MAX_CLIENT_MESSAGE = 4096
#: A page that has not answered its last frame within this many published frames (2 s at 22 frames/s) is taken
#: as paused: the producer stops making frame messages for it (:meth:`App.wants_messages`).
IDLE_PACKETS = 44
#: Per page, how many 'drawn' reports are kept for the statistics.
KEEP_REPORTS = 4096

_HEADERS = {"X-Content-Type-Options": "nosniff", "Cache-Control": "no-store", "Referrer-Policy": "no-referrer",
            "Content-Security-Policy": "default-src 'self'; img-src 'self' blob:; connect-src 'self'; "
                                       "style-src 'self' 'unsafe-inline'; frame-ancestors 'none'"}


def static_table() -> dict:
    """``{path: (bytes, content type)}`` of the page's files, read once from the package."""
    root = resources.files("envlights.serve") / "static"
    return {path: (root.joinpath(name).read_bytes(), ctype) for path, (name, ctype) in STATIC.items()}


class Stats:
    """What the pages report they drew: per page a bounded deque of ``(frame, capture_time, drawn_time, ms)``."""

    def __init__(self):
        self.pages: dict = {}

    def add(self, page: int, report) -> None:
        self.pages.setdefault(page, deque(maxlen=KEEP_REPORTS)).append(report)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class _Flow:
    """One page's flow: set while it has answered its last frame; ``sent_at`` the hub's count of published frames
    when its last frame went out."""

    def __init__(self):
        self.acked = asyncio.Event()
        self.acked.set()
        self.sent_at = 0


class App:
    """Builds the :class:`aiohttp.web.Application` of one server (``hub``: :class:`._hub.Hub`).

    ``hosts``: the ``Host`` header values accepted (``None``: any, for a server bound to every interface).
    """

    def __init__(self, hub, scene: bytes, hosts=None):
        self.hub, self.scene, self.hosts = hub, scene, hosts
        self.files = static_table()
        self.stats = Stats()
        self.refused = 0
        self.dropped_messages = 0
        self._next_page = 0
        self._flows: dict = {}               # page -> _Flow while its WebSocket is open

    def application(self) -> web.Application:
        app = web.Application(middlewares=[self._headers], client_max_size=MAX_CLIENT_MESSAGE)
        app.router.add_get("/ws", self.websocket)
        app.router.add_get("/lights/latest.json", self.latest)
        app.router.add_get("/lights/stream", self.events)
        app.router.add_get("/scene.bin", self.scene_file)
        app.router.add_get("/{tail:.*}", self.static)
        return app

    @web.middleware
    async def _headers(self, request, handler):
        if self.hosts is not None and request.host not in self.hosts:
            self.refused += 1
            LOG.warning("refused a request for Host %r", request.host[:80])
            return web.Response(status=403, text="forbidden host\n")
        try:
            response = await handler(request)
        except web.HTTPException as exc:
            response = web.Response(status=exc.status, text=f"{exc.reason.lower()}\n")
        if not getattr(response, "prepared", False):
            response.headers.update(_HEADERS)
        return response

    def _foreign(self, request) -> bool:
        origin = request.headers.get("Origin")
        if origin is None:
            return False
        return origin != f"http://{request.host}"

    async def static(self, request):
        item = self.files.get(request.path)
        if item is None:
            return web.Response(status=404, text="not found\n")
        body, ctype = item
        return web.Response(body=body, headers={"Content-Type": ctype})

    async def scene_file(self, request):
        return web.Response(body=self.scene, headers={"Content-Type": "application/octet-stream"})

    async def latest(self, request):
        packet = self.hub.latest
        if packet is None:
            return web.Response(status=503, text='{"error": "no frame yet"}\n', content_type="application/json")
        text = await asyncio.get_running_loop().run_in_executor(None, lambda: packet.json)   # off the loop
        return web.Response(text=text, content_type="application/json")

    async def events(self, request):
        if self._foreign(request):
            self.refused += 1
            LOG.warning("refused an event stream for Origin %r", request.headers.get("Origin", "")[:80])
            return web.Response(status=403, text="forbidden origin\n")
        response = web.StreamResponse(headers={"Content-Type": "text/event-stream", **_HEADERS})
        await response.prepare(request)
        box = self.hub.join()
        try:
            while True:
                item = await box.get()
                if hasattr(item, "state"):
                    text = json.dumps({"state": item.state, "message": item.message})
                    await response.write(f"event: status\ndata: {text}\n\n".encode())
                else:
                    text = await asyncio.get_running_loop().run_in_executor(None, lambda: item.json)
                    await response.write(f"id: {item.frame}\nevent: lights\ndata: {text}\n\n".encode())
        except (ConnectionResetError, asyncio.CancelledError):
            pass
        finally:
            self.hub.leave(box)
        return response

    async def websocket(self, request):
        if self._foreign(request):
            self.refused += 1
            LOG.warning("refused a WebSocket for Origin %r", request.headers.get("Origin", "")[:80])
            return web.Response(status=403, text="forbidden origin\n")
        # no per-message deflate: float32 lights and a JPEG shrink by a quarter for 17 ms of a core per message
        # and per page (72 + 5000 lights), which would make each page cost the server what the stream costs
        ws = web.WebSocketResponse(max_msg_size=MAX_CLIENT_MESSAGE, compress=False)
        await ws.prepare(request)
        page = self._next_page
        self._next_page += 1
        box = self.hub.join()
        flow = self._flows[page] = _Flow()
        sender = asyncio.ensure_future(self._send(ws, box, flow))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    if self._message(page, msg.data):
                        flow.acked.set()
                elif msg.type == WSMsgType.BINARY:
                    self._drop(page, f"a binary message of {len(msg.data)} bytes")
                elif msg.type == WSMsgType.ERROR:
                    break
        finally:
            self._flows.pop(page, None)
            sender.cancel()
            self.hub.leave(box)
        return ws

    @property
    def pages_open(self) -> int:
        """WebSockets open now."""
        return len(self._flows)

    def wants_messages(self) -> bool:
        """Whether a page will take a frame soon (called by the producer thread): one has answered its last frame,
        or was sent its last at most :data:`IDLE_PACKETS` frames ago. A page that has not answered for longer (a
        paused or hidden tab) does not count, so it costs the producer no frame messages."""
        published = self.hub.published
        return any(f.acked.is_set() or published - f.sent_at <= IDLE_PACKETS for f in list(self._flows.values()))

    async def _send(self, ws, box, flow) -> None:
        """Frames to one page, one at a time: the next (the newest then) goes when the page has answered the last
        with a 'drawn' or 'skipped' message, so no frame waits in the page's own queue (a browser reads its socket
        whatever the page's speed; without this, frames would pile up there and the latency with them)."""
        try:
            await ws.send_str(json.dumps({"type": "hello", "version": 1}))
            while not ws.closed:
                await flow.acked.wait()
                item = await box.get()
                if hasattr(item, "state"):
                    await ws.send_str(json.dumps({"type": "status", "state": item.state, "message": item.message}))
                else:
                    flow.acked.clear()
                    flow.sent_at = self.hub.published
                    # made by the producer while a page takes frames, else by the first client that takes the
                    # frame, off the loop (exposure, plate, message)
                    message = await asyncio.get_running_loop().run_in_executor(None, lambda: item.message)
                    await ws.send_bytes(message)
        except (ConnectionResetError, asyncio.CancelledError, RuntimeError):
            pass

    def _drop(self, page: int, what: str) -> None:
        self.dropped_messages += 1
        LOG.info("page %d: dropped %s (not understood)", page, what)

    def _message(self, page: int, text: str) -> bool:
        """Take a page's text message; True for an answer to the last frame ('drawn' or 'skipped')."""
        try:
            msg = json.loads(text)
        except ValueError:
            self._drop(page, "a text message that is not JSON")
            return False
        kind = msg.get("type") if isinstance(msg, dict) else None
        if kind == "skipped" and _number(msg.get("frame")):
            return True
        if kind != "drawn":
            self._drop(page, f"a message of type {str(kind if kind is not None else type(msg).__name__)[:40]!r}")
            return False
        fields = ("frame", "capture_time", "drawn_time", "ms")
        if not all(_number(msg.get(k)) for k in fields):
            self._drop(page, "a 'drawn' message without its numbers")
            return False
        self.stats.add(page, tuple(float(msg[k]) for k in fields))
        return True
