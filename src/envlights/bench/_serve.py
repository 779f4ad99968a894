"""``envlights bench serve``: the page of ``envlights serve`` in headless Chromium beside the native renderer.

For each size: the native renderer's fps (:class:`envlights.render.gl.Renderer`, Mesa llvmpipe; the stream's light
sets, weak lights unshadowed as on the page), then one page on a live stream (a synthetic source played at its
frame rate): the page's drawn fps and the latency from the frame's capture to its drawing (p50, p95, from the
page's own reports), the frames' order, and the page's own draw time per pass for its variants (:data:`VARIANTS`:
what each of the page's speed-ups gives). Then 8 pages at once on one stream at the first (full) size, and a
client that never reads: the stream's fps beside one page's and the growth of this process's memory. Last, the
first frame: ``envlights serve SOURCE`` started as a command, the page opened as soon as it prints its address,
the seconds from the command's start to the page's first drawn frame.

Floors (issue 18): 640 x 360: page fps >= 0.8 x native; 320 x 240: page fps >= 10; p95 latency <= 2 frame times
+ 100 ms; no frame out of order; 8 pages: stream fps within 10 % of one page's; the paused client: memory growth
<= 50 MiB; the first frame drawn within 5 s of the command. Timings are wall clock and move with the machine's
load (printed beside them).
"""
from __future__ import annotations

import socket
import time

import numpy as np

#: The page's variants timed: (name, query); the first is the page as served.
VARIANTS = (("as served", ""), ("every map redrawn", "&redraw=all"), ("ground by the light loop", "&ground=loop"),
            ("weak lights as table", "&weak=table"), ("light loop unrolled", "&unroll=1"),
            ("back faces drawn", "&cull=0"), ("every light's ground shadows", "&skip=0"),
            ("G-buffer redrawn every frame", "&gbuf=always"))
#: Passes of the page's profile (milliseconds each, ended by a read-back).
PASSES = ("lights", "objects", "ground", "output")
#: The first frame's floor of issue 18 (seconds from the command to the page's first drawn frame).
FIRST_FRAME_FLOOR_S = 5.0
#: Sizes of the table (the issue's floors are for these two).
SERVE_SIZES = ((640, 360), (320, 240))


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2 ** 20


def _scene(width, height, shadow_size, n=72):
    from ..render import Camera
    from ..render.gl import builtin_scene, scene_bounds
    from ..serve import scene_payload

    objects = builtin_scene("spheres")
    cam = Camera(width=width, height=height)
    camera = {"origin": list(cam.origin), "target": list(cam.target), "up": list(cam.up), "fov": cam.fov,
              "width": width, "height": height}
    bounds = scene_bounds(objects)
    return objects, cam, scene_payload(objects, camera, bounds, shadow_size, extra={"n_strong": n})


def _light_sets(source: str, n: int, weak: int, count: int) -> list:
    from ..serve import FrameLights
    from ..video import open_source

    lights, out = FrameLights(n, weak), []
    with open_source(source) as src:
        for frame in src:
            out += [ls for ls, _ in lights.push(frame)]
            if len(out) >= count:
                break
    return out


def native_fps(objects, cam, sets, shadow_size: int) -> float:
    """Frames a second of the native renderer for these light sets (median frame time, no read-back)."""
    from ..render.gl import Renderer

    r = Renderer(objects, cam, shadow_size=shadow_size, weak_shadows="none")
    r.set_envmap(None)
    times = []
    try:
        for k, ls in enumerate(sets * 2):
            r.set_lights(ls)
            t = time.perf_counter()
            r.render(read=False)
            r.ctx.finish()
            if k >= 2:
                times.append(time.perf_counter() - t)
    finally:
        r.release()
    return 1.0 / float(np.median(times))


def _ready(page) -> None:
    """Wait until the page's script has set up (its ready event)."""
    from ..serve import WHEN_READY

    page.evaluate(WHEN_READY)


def _set_arg(ls) -> dict:
    strong = ls.strong if ls.strong is not None else np.ones(len(ls), bool)
    return {"directions": ls.directions.ravel().tolist(), "rgb": ls.rgb.ravel().tolist(),
            "strong": strong.astype(float).tolist()}


def page_draw_ms(browser, url: str, sets, variants=VARIANTS) -> dict:
    """The page's own milliseconds a frame (median, each pass ended by a read-back) for ``sets`` drawn in turn, per
    variant ``{name: {pass: ms}}``: one page per variant, the variants taking turns at each light set (so that a
    change of the machine's load falls on all of them alike)."""
    pages = []
    for _, query in variants:
        page = browser.new_page()
        page.set_default_timeout(600_000)
        page.goto(url + "?nows=1&profile=1" + query)
        _ready(page)
        pages.append(page)
    rows = [[] for _ in variants]
    for ls in sets:
        arg = _set_arg(ls)
        for k, page in enumerate(pages):
            rows[k].append(page.evaluate("(s) => window.envlights.drawSet(s)", arg))
    for page in pages:
        page.close()
    out = {}
    for (name, _), r in zip(variants, rows):
        r = r[1:]                                                # the first: shaders compiled, every map drawn
        out[name] = {k: float(np.median([x[k] for x in r])) for k in (*PASSES, "maps", "quads")} | \
            {"total": float(np.median([sum(x[k] for k in PASSES) for x in r]))}
    return out


def _stream_page(browser, url: str, frames: int):
    page = browser.new_page()
    page.set_default_timeout(600_000)
    page.goto(url)
    _ready(page)
    page.evaluate("window.envlights.waitDrawn(2)")                 # warm: shaders compiled, maps drawn
    return page


def _page_stats(page, skip: int) -> dict:
    """fps, latency p50 / p95 (capture to drawn) and order of the frames a page drew after its first ``skip``."""
    rows = page.evaluate("window.envlights.reports")[skip:]
    steps = np.array(page.evaluate("window.envlights.steps")[skip:] or [[np.nan] * 3])
    frames = [r[0] for r in rows]
    drawn = np.array([r[2] for r in rows])
    latency = np.array([r[2] - r[1] for r in rows]) * 1e3
    fps = (len(rows) - 1) / (drawn[-1] - drawn[0]) if len(rows) > 1 and drawn[-1] > drawn[0] else 0.0
    return {"fps": fps, "latency_p50_ms": float(np.percentile(latency, 50)) if len(rows) else float("nan"),
            "latency_p95_ms": float(np.percentile(latency, 95)) if len(rows) else float("nan"),
            "in_order": frames == sorted(set(frames)), "frames": len(rows),
            "plate_ms": float(np.median(steps[:, 0])), "draw_ms": float(np.median(steps[:, 1])),
            "map_ms": float(np.median(steps[:, 2]))}


def _paused_client(port: int):
    s = socket.create_connection(("127.0.0.1", port))
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.sendall((f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    return s


def serve_bench(source: str = "synthetic:moving-light", n: int = 72, weak: int = 5000, sizes=SERVE_SIZES,
                frames: int = 10, pages: int = 8, shadow_size: int = 256, angle: str = "gl-egl", log=print) -> dict:
    """Measure the page against the native renderer (module doc); returns the rows and the floors' verdicts."""
    from playwright.sync_api import sync_playwright

    from ..serve import BackgroundServer, FrameLights, chromium_args, find_chromium
    from ..video import open_source

    exe = find_chromium()
    sets = _light_sets(source, n, weak, 8)
    live = f"{source}{'&' if '?' in source else '?'}frames=1000000"
    rows = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=chromium_args(angle))
        try:
            for width, height in sizes:
                objects, cam, scene = _scene(width, height, shadow_size, n)
                row = {"size": f"{width}x{height}", "native_fps": native_fps(objects, cam, sets, shadow_size)}
                log(f"  {row['size']}: native {row['native_fps']:.2f} fps")
                with BackgroundServer(open_source(live), FrameLights(n, weak), scene) as server:
                    for name, v in page_draw_ms(browser, server.url, sets).items():
                        row[f"draw_ms[{name}]"] = v
                        log(f"  {row['size']}: page draw ({name}) " + ", ".join(f"{k} {x:.0f}" for k, x in v.items()))
                    page = _stream_page(browser, server.url, frames)
                    skip = len(page.evaluate("window.envlights.reports"))
                    row["stream_fps"] = _stream_while(server, page, frames)
                    row.update(_page_stats(page, skip))
                    page.close()
                log(f"  {row['size']}: page {row['fps']:.2f} fps, latency p50 {row['latency_p50_ms']:.0f} ms, "
                    f"p95 {row['latency_p95_ms']:.0f} ms, stream {row['stream_fps']:.1f} fps")
                rows.append(row)
            many = _many_pages(browser, source=live, n=n, weak=weak, size=sizes[0], pages=pages, frames=frames,
                               shadow_size=shadow_size, log=log)
            first = first_frame(browser, source, n, weak, sizes[0])
            log(f"  first frame: {first['first_drawn_s']:.2f} s from the command (address printed at "
                f"{first['url_s']:.2f} s, page ready at {first['ready_s']:.2f} s, its first draw {first['draw_ms']:.0f} ms)")
        finally:
            browser.close()
    return _plain({"rows": rows, "many": many, "first": first, "floors": floors(rows, many, first), "angle": angle})


def _plain(value):
    """``value`` with numpy scalars as Python numbers and bools (JSON), lists and dicts walked."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value


def first_frame(browser, source: str, n: int, weak: int, size) -> dict:
    """``envlights serve SOURCE`` as a command (this interpreter, a free port), the page opened when it prints its
    address: seconds from the command's start to the address, the page's script ready and its first drawn frame."""
    import os
    import subprocess
    import sys

    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "envlights", "serve", source, "--port", "0", "-n", str(n),
                             "--weak", str(weak), "--size", f"{size[0]}x{size[1]}"], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=dict(os.environ))
    try:
        line = proc.stdout.readline()
        out = {"url_s": time.perf_counter() - t0}
        url = line.split()[2]
        page = browser.new_page()
        page.set_default_timeout(600_000)
        page.goto(url)
        _ready(page)
        out["ready_s"] = time.perf_counter() - t0
        page.evaluate("window.envlights.waitDrawn(1)")
        out["first_drawn_s"] = time.perf_counter() - t0
        out["draw_ms"] = float(page.evaluate("window.envlights.reports[0][3]"))
        page.close()
    finally:
        proc.terminate()
        proc.wait()
    return out


def _many_pages(browser, source, n, weak, size, pages, frames, shadow_size, log) -> dict:
    from ..serve import BackgroundServer, FrameLights
    from ..video import open_source

    _, _, scene = _scene(*size, shadow_size, n)
    out = {"size": f"{size[0]}x{size[1]}", "pages": pages}
    with BackgroundServer(open_source(source), FrameLights(n, weak), scene) as server:
        paused = _paused_client(server.port)
        one = _stream_page(browser, server.url, frames)
        out["stream_fps_1"] = _stream_while(server, one, frames)
        # the paused client's cost: the server's growth from here (warm: its first frames made, the paused client
        # connected) to the end of the 8-page step; a client whose frames queued would add a frame message
        # (150 KB at 72 + 5000 lights) for every frame the stream makes meanwhile
        rss0, published0 = _rss_mib(), server.hub.published
        others = [_stream_page(browser, server.url, frames) for _ in range(pages - 1)]
        out["stream_fps_n"] = _stream_while(server, one, frames)
        per_page = [_page_stats(p, 2) for p in [one, *others]]
        out["page_fps_n"] = [p["fps"] for p in per_page]
        out["in_order"] = all(p["in_order"] for p in per_page)
        out["paused_rss_growth_mib"] = _rss_mib() - rss0
        out["paused_frames"] = server.hub.published - published0
        for p in others:
            p.close()
        # the server's own cost of more pages, without their drawing on these same cores: the other pages as
        # clients that answer every frame at once
        clients = _FastClients(server.port, pages - 1)
        out["stream_fps_clients"] = _stream_while(server, one, frames)
        out["client_frames"] = clients.stop()
        one.close()
        paused.close()
    log(f"  {pages} pages at {out['size']}: stream {out['stream_fps_n']:.1f} fps (one page: {out['stream_fps_1']:.1f}); "
        f"page fps {', '.join(f'{v:.1f}' for v in out['page_fps_n'])}; memory growth with a paused client "
        f"{out['paused_rss_growth_mib']:.1f} MiB over {out['paused_frames']} frames; one page + {pages - 1} clients answering at once: stream "
        f"{out['stream_fps_clients']:.1f} fps ({out['client_frames']} frames taken)")
    return out


class _FastClients:
    """``count`` WebSocket clients (aiohttp, a thread and loop of their own) that answer every frame at once."""

    def __init__(self, port: int, count: int):
        import asyncio
        import threading

        self.frames = 0
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name="envlights-bench-clients", daemon=True)
        self.thread.start()

        async def start():
            self.task = asyncio.ensure_future(self._run(port, count))
        asyncio.run_coroutine_threadsafe(start(), self.loop).result()

    async def _run(self, port: int, count: int) -> None:
        import asyncio
        import json
        import struct

        import aiohttp

        async def one(session):
            async with session.ws_connect(f"http://127.0.0.1:{port}/ws") as ws:
                async for msg in ws:
                    if msg.type == aiohttp.WSMsgType.BINARY:
                        frame, t = struct.unpack_from("<Id", msg.data, 8)
                        self.frames += 1
                        await ws.send_str(json.dumps({"type": "drawn", "frame": frame, "capture_time": t,
                                                      "drawn_time": t, "ms": 0.0}))

        async with aiohttp.ClientSession() as session:
            await asyncio.gather(*(one(session) for _ in range(count)))

    def stop(self) -> int:
        """End the clients; the frames they took in all."""
        import asyncio

        async def cancel():
            self.task.cancel()
            await asyncio.gather(self.task, return_exceptions=True)
        asyncio.run_coroutine_threadsafe(cancel(), self.loop).result()
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join()
        self.loop.close()
        return self.frames


def _stream_while(server, page, frames: int) -> float:
    published, t = server.hub.published, time.perf_counter()
    page.evaluate(f"window.envlights.waitDrawn({frames})")
    return (server.hub.published - published) / (time.perf_counter() - t)


def floors(rows, many, first=None) -> list:
    """``[(what, measured, floor, passed)]`` of the issue's floors."""
    out = []
    for row in rows:
        frame_ms = 1e3 / row["fps"] if row["fps"] > 0 else float("inf")
        if row["size"] == "640x360":
            out.append((f"{row['size']} page fps >= 0.8 x native ({row['native_fps']:.2f})", row["fps"],
                        0.8 * row["native_fps"], row["fps"] >= 0.8 * row["native_fps"]))
        if row["size"] == "320x240":
            out.append((f"{row['size']} page fps >= 10", row["fps"], 10.0, row["fps"] >= 10.0))
        out.append((f"{row['size']} p95 latency <= 2 frame times + 100 ms (ms)", row["latency_p95_ms"],
                    2 * frame_ms + 100, row["latency_p95_ms"] <= 2 * frame_ms + 100))
        out.append((f"{row['size']} frames in order", float(row["in_order"]), 1.0, row["in_order"]))
    ratio = many["stream_fps_n"] / many["stream_fps_1"] if many["stream_fps_1"] > 0 else 0.0
    out.append((f"{many['pages']} pages: stream fps / one page's within 10 %", ratio, 0.9, ratio >= 0.9))
    out.append((f"{many['pages']} pages: frames in order", float(many["in_order"]), 1.0, many["in_order"]))
    ratio = many["stream_fps_clients"] / many["stream_fps_1"] if many["stream_fps_1"] > 0 else 0.0
    out.append((f"1 page + {many['pages'] - 1} clients that draw nothing: stream fps / one page's within 10 %", ratio,
                0.9, ratio >= 0.9))
    out.append(("paused client: memory growth <= 50 MiB", many["paused_rss_growth_mib"], 50.0,
                many["paused_rss_growth_mib"] <= 50.0))
    if first is not None:
        out.append(("first frame drawn within 5 s of the command (s)", first["first_drawn_s"], FIRST_FRAME_FLOOR_S,
                    first["first_drawn_s"] <= FIRST_FRAME_FLOOR_S))
    return out


def format_serve(result: dict, load: str) -> str:
    """The bench's table and floors as text."""
    lines = [f"envlights bench serve (load average {load})", "",
             f"{'size':>9} {'native fps':>10} {'page fps':>9} {'p50 ms':>8} {'p95 ms':>8} {'stream fps':>10} "
             f"{'in order':>8}"]
    for r in result["rows"]:
        lines.append(f"{r['size']:>9} {r['native_fps']:>10.2f} {r['fps']:>9.2f} {r['latency_p50_ms']:>8.0f} "
                     f"{r['latency_p95_ms']:>8.0f} {r['stream_fps']:>10.1f} {str(r['in_order']):>8}")
    lines += ["", "streamed, ms a frame (median): plate (JPEG decode + texture), draw, lights' map (the small lat-long)"]
    for r in result["rows"]:
        lines.append(f"{r['size']:>9} plate {r['plate_ms']:6.1f}  draw {r['draw_ms']:7.1f}  map {r['map_ms']:6.1f}")
    lines += ["", "page draw, ms a frame (median; lights = shadow maps + weak lights, objects = their light loop, "
                  "ground = the shadow catcher's deficit, output = tone map over the plate):"]
    for r in result["rows"]:
        for key, v in r.items():
            if key.startswith("draw_ms["):
                lines.append(f"{r['size']:>9} {key[8:-1]:<26} total {v['total']:7.1f}  lights {v['lights']:6.1f}  "
                             f"objects {v['objects']:7.1f}  ground {v['ground']:6.1f}  output {v['output']:5.1f}  "
                             f"maps redrawn {v['maps']:.0f}  ground quads {v['quads']:.0f}")
    m = result["many"]
    lines += ["", f"{m['pages']} pages at {m['size']}: stream {m['stream_fps_n']:.1f} fps (one page {m['stream_fps_1']:.1f}), "
                  f"page fps {', '.join(f'{v:.1f}' for v in m['page_fps_n'])}; paused client: memory +"
                  f"{m['paused_rss_growth_mib']:.1f} MiB over {m.get('paused_frames', 0)} frames; 1 page + {m['pages'] - 1} "
                  f"clients answering every frame "
                  f"at once (the server's own cost): stream {m['stream_fps_clients']:.1f} fps"]
    if result.get("first"):
        f = result["first"]
        lines.append(f"first frame: {f['first_drawn_s']:.2f} s from the command (address at {f['url_s']:.2f} s, page "
                     f"ready at {f['ready_s']:.2f} s, first draw {f['draw_ms']:.0f} ms)")
    lines += ["", "floors:"]
    for what, value, floor, ok in result["floors"]:
        lines.append(f"  {'PASS' if ok else 'FAIL'}  {what}: {value:.2f} (floor {floor:.2f})")
    return "\n".join(lines)
