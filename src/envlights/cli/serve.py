"""``envlights serve SOURCE``: the captured lighting relighting an object live in a web page (issue 18).

The same sources and default stream as ``envlights video``; the page (``http://127.0.0.1:8765/``) draws the
object (the demo scene of ``envlights render`` without ``--mesh``) lit by each frame's strong lights with shadows
and its weak lights without, over the frame's plate, its ground a shadow catcher (the plate darkened by the
objects' shadows, as ``envlights composite`` does), tone-mapped as ``render`` does. The light
sets also go to ``GET /lights/latest.json`` and the Server-Sent Events of ``/lights/stream``.
"""
from __future__ import annotations

import argparse
import sys

from ..errors import EnvlightsError
from ._commands import HELP
from ._names import FILTERS, ON_ERROR, PRIMARIES, STREAM_METHODS, TRANSFERS
from ._common import EPILOG, _positive_float, _positive_int, _size, add_map_arguments, source_files


def add_parser(sub) -> None:
    """Register ``serve`` on the sub-command parsers ``sub``."""
    s = sub.add_parser(
        "serve", help=HELP["serve"],
        description="Make the lights of every frame of an HDR video as 'envlights video' does and serve a page "
                    "that shows an object lit by them live, with shadows, over the frame's plate; the light sets "
                    "also as JSON (/lights/latest.json) and Server-Sent Events (/lights/stream).", epilog=EPILOG)
    s.add_argument("source", help="a folder of HDR frames, a glob, a video file, camera:N or synthetic:NAME[?...]")
    s.add_argument("-n", type=_positive_int, default=72, help="strong lights (with shadows) a frame (default 72)")
    s.add_argument("--weak", type=int, default=5000,
                   help="weak lights (no shadows) for the rest of the map (default 5000; 0: the n lights are all)")
    s.add_argument("--method", choices=list(STREAM_METHODS), help="light method of the stream (default stable)")
    s.add_argument("--filter", choices=("default",) + tuple(FILTERS), default="default",
                   help="temporal filter (default: as 'envlights video')")
    add_map_arguments(s)
    g = s.add_argument_group("video input")
    g.add_argument("--fps", type=_positive_float, help="frame rate (default: the source's)")
    g.add_argument("--transfer", choices=TRANSFERS, help="video: inverse transfer function")
    g.add_argument("--primaries", choices=tuple(PRIMARIES), help="video: colour primaries")
    g.add_argument("--peak", type=_positive_float, help="video: cd/m2 of signal 1.0 for relative transfers")
    g.add_argument("--scale", type=_positive_float, help="factor on the linear pixel values")
    g.add_argument("--on-error", choices=ON_ERROR, default="skip", help="a frame that cannot be read: skip or stop")
    g.add_argument("--frames", type=_positive_int, metavar="N", help="stop after N frames of the source")
    p = s.add_argument_group("page")
    p.add_argument("--mesh", metavar="MODEL", help="the object: PLY, OBJ or GLB (default: the demo spheres)")
    p.add_argument("--size", type=_size, default=(640, 360), help="WIDTHxHEIGHT of the picture (default 640x360)")
    p.add_argument("--shadow-size", type=_positive_int, default=256, help="texels per shadow map side (256)")
    n = s.add_argument_group("network")
    n.add_argument("--host", default=None, help="address to bind (default 127.0.0.1; another prints a warning)")
    n.add_argument("--port", type=int, default=8765, help="port (default 8765; 0: any free port)")
    s.set_defaults(func=cmd_serve, sequence=None, colour=None, domain=None, iterations=None, warp=None, keys=None)


def scene_for(args):
    """``(objects, camera dict, bounds)`` of ``--mesh`` (a ground plane under it) or the demo scene."""
    from ..render.gl import scene_bounds
    from ._scene import load_objects, scene_camera

    ns = argparse.Namespace(mesh=[args.mesh] if args.mesh else [], albedo=[], glossiness=[], specular=[],
                            shadow_triangles=20000, no_ground=False, camera_origin=None, camera_target=None,
                            fov=None, size=args.size)
    if not args.mesh:
        ns.scene = None
    objects = load_objects(ns)
    cam = scene_camera(ns, objects)
    camera = {"origin": list(map(float, cam.origin)), "target": list(map(float, cam.target)),
              "up": list(map(float, cam.up)), "fov": float(cam.fov), "width": cam.width, "height": cam.height}
    return objects, camera, scene_bounds(objects)


def cmd_serve(args) -> int:
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        raise EnvlightsError("envlights serve needs aiohttp: pip install 'envlights[serve]'") from None
    import asyncio

    from ..serve import DEFAULT_HOST, MAX_PAGE_STRONG, Server, configure_log, is_loopback, scene_payload
    from .video import _method_options

    if args.n > MAX_PAGE_STRONG:
        raise EnvlightsError(f"-n {args.n}: the page takes at most {MAX_PAGE_STRONG} shadowed lights (use --weak for "
                             f"the rest)")
    if args.weak < 0:
        raise EnvlightsError(f"--weak {args.weak}: must be >= 0")
    if not 0 <= args.port <= 65535:
        raise EnvlightsError(f"--port {args.port}: must be in [0, 65535]")
    source_files(args.source)
    host = args.host or DEFAULT_HOST
    if not is_loopback(host):
        import warnings

        from ..errors import EnvlightsWarning
        warnings.warn(f"--host {host}: the page and the lights are open to every machine that reaches this "
                      f"address (no password, no TLS)", EnvlightsWarning, stacklevel=1)
    options = _method_options(args)
    stream_kw = {} if args.method is None else {"method": args.method}

    def stream():
        # the stream's modules (scipy, numba: seconds) are imported here, in a thread, once the server answers:
        # the page loads meanwhile (a thread started before the server would hold the import lock the server's
        # own imports wait for); a bad option still ends the command with its one-line error
        from ..serve import FrameLights
        from .video import _source

        return _source(args), FrameLights(args.n, args.weak, filter=args.filter, **stream_kw, **options)

    objects, camera, bounds = scene_for(args)
    scene = scene_payload(objects, camera, bounds, args.shadow_size, extra={"n_strong": args.n})
    configure_log()

    def on_status(status):
        print(f"envlights serve: source {status.state}: {status.message}", file=sys.stderr, flush=True)

    server = Server(None, None, scene, host=host, port=args.port, frames=args.frames, on_status=on_status)

    async def run():
        await server.start()
        print(f"envlights serve: {server.url} ({args.n} shadowed + {args.weak} weak lights from {args.source}; "
              f"Ctrl-C stops)", flush=True)
        try:
            server.start_producer(*await asyncio.get_running_loop().run_in_executor(None, stream))
            await server.wait()
        finally:
            await server.stop()

    try:
        asyncio.run(run())
    finally:
        if server.producer is not None:
            server.producer.stop()
            server.producer.join(timeout=5)
    return 0
