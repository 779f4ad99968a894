"""``envlights serve``: the captured lighting relighting an object live in any web page (issue 18).

- :class:`Server`, :class:`BackgroundServer` -- an aiohttp server: the page (WebGL2, three.js shipped in the
  package, no CDN), one WebSocket per page with a binary frame message a frame (newest frame wins per page), the
  light set as ``GET /lights/latest.json`` and Server-Sent Events ``/lights/stream``; binds 127.0.0.1 unless told;
- :class:`FrameLights`, :class:`Producer` -- the frames' light sets (``envlights video``'s default stream; strong
  lights of the map's strong part, weak progressive lights of the rest) and the thread that makes them;
- :func:`encode_frame`, :func:`decode_frame`, :class:`FrameMessage` -- the binary frame message;
- :func:`scene_payload` -- the meshes, camera and shadow settings the page draws;
- :func:`default_ev`, :func:`tonemap_aces` -- the tone map and exposure of ``envlights render`` (ACES fit of
  Narkowicz 2015, exposure ``2 ** EV`` with EV putting the solid-angle median luminance at 18 % grey).

Needs the extra ``envlights[serve]`` (aiohttp).
"""
from ._app import STATIC, App, static_table
from ._browser import ANGLE_BACKENDS, CHROMIUM_ARGS, INSTALL_CHROMIUM, WHEN_READY, chromium_args, find_chromium
from ._hub import Hub, Mailbox
from ._producer import FrameLights, Packet, Producer, Status, make_packet, plate_jpeg
from ._protocol import ENDED, HEADER, MAGIC, VERSION, FrameMessage, decode_frame, encode_frame
from ._scene import MAX_PAGE_STRONG, read_scene_header, scene_payload
from ._server import DEFAULT_HOST, DEFAULT_PORT, BackgroundServer, Server, configure_log, is_loopback
from ._tone import aces, aces_inverse, default_ev, tonemap_aces, weighted_median

__all__ = ["Server", "BackgroundServer", "DEFAULT_HOST", "DEFAULT_PORT", "is_loopback", "configure_log", "App",
           "STATIC", "static_table", "Hub", "Mailbox", "FrameLights", "Producer", "Packet", "Status", "make_packet",
           "plate_jpeg", "encode_frame", "decode_frame", "FrameMessage", "HEADER", "MAGIC", "VERSION", "ENDED",
           "scene_payload", "read_scene_header", "MAX_PAGE_STRONG", "CHROMIUM_ARGS", "INSTALL_CHROMIUM", "find_chromium",
           "chromium_args", "ANGLE_BACKENDS", "WHEN_READY", "aces", "aces_inverse", "default_ev", "tonemap_aces",
           "weighted_median"]
