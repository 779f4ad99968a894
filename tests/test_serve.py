"""``envlights serve``: the frame message, the tone map, the server's safety, and the page in headless Chromium.

The page tests drive Debian's ``chromium`` through Playwright (WebGL2 on SwiftShader); without them they fail with
the install line. Nothing here waits on the clock: the page resolves a promise when it has drawn, the server's
state is read on its own loop.
"""
import asyncio
import json
import random
import socket
import tracemalloc

import numpy as np
import pytest
from serve_helpers import background_server, chromium, demo_scene, open_page, raw_get, read_linear

from envlights.colour import luminance
from envlights.lights import LightSet
from envlights.maps import EnvMap
from envlights.serve import aces, decode_frame, default_ev, encode_frame, tonemap_aces, weighted_median


# --------------------------------------------------------------------------------------------- message, tone map
def test_frame_message_round_trip():
    rng = np.random.default_rng(1)
    d = rng.normal(size=(7, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rgb = rng.random((7, 3))
    strong = np.array([1, 1, 1, 0, 0, 0, 0], bool)
    msg = encode_frame(42, 1.7e9 + 0.25, -3.5, d, rgb, strong, b"\xff\xd8jpeg", fps=21.5)
    assert len(msg) == 44 + 7 * 7 * 4 + 6
    m = decode_frame(msg)
    assert (m.frame, m.capture_time, m.ev, m.plate, m.fps) == (42, 1.7e9 + 0.25, -3.5, b"\xff\xd8jpeg", 21.5)
    np.testing.assert_array_equal(m.directions, d.astype(np.float32))
    np.testing.assert_array_equal(m.rgb, rgb.astype(np.float32))
    np.testing.assert_array_equal(m.strong, strong)


def test_aces_and_exposure():
    # Narkowicz's fit at 0 is 0, clamps to 1, and at 0.18: 0.18 (2.51 0.18 + 0.03) / (0.18 (2.43 0.18 + 0.59) + 0.14)
    x = 0.18
    assert aces(0.0) == 0.0 and aces(100.0) == 1.0
    assert aces(x) == pytest.approx(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), rel=1e-12)
    # a constant map L: the median is L, so EV = log2(0.18 / L) and the exposed value is 0.18
    env = EnvMap(np.full((16, 32, 3), 3.0, np.float32))
    assert default_ev(env) == pytest.approx(np.log2(0.18 / 3.0), rel=1e-9)
    assert tonemap_aces([[3.0, 3.0, 3.0]], default_ev(env))[0, 0] == pytest.approx(
        1.055 * aces(0.18) ** (1 / 2.4) - 0.055, rel=1e-9)
    # the median is weighted: a value holding more than half the weight is the median
    assert weighted_median([1.0, 2.0, 3.0], [0.2, 0.7, 0.1]) == 2.0
    # more than half the solid angle black (a night sky, a dark room): the median of the lit pixels, as render's
    rgb = np.zeros((16, 32, 3), np.float32)
    rgb[:3] = 5.0
    assert default_ev(EnvMap(rgb)) == pytest.approx(np.log2(0.18 / 5.0), rel=1e-9)
    black = EnvMap(rgb).with_rgb(np.zeros((16, 32, 3), np.float32))             # a black video frame
    assert default_ev(black) == 0.0                                              # no infinite scale


# --------------------------------------------------------------------------------------------- server safety
TRAVERSALS = ["/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/%2E%2E/%2E%2E/etc/passwd",
              "/..%2f..%2fetc%2fpasswd", "/..%2F..%2Fetc%2Fpasswd", "/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
              "/%252e%252e/%252e%252e/etc/passwd", "/..%5c..%5cetc%5cpasswd", "/%2e%2e%5c%2e%2e%5cetc%5cpasswd",
              "/static/../../../etc/passwd", "/app.js/../../etc/passwd", "//etc/passwd", "/./../etc/passwd",
              "/%c0%ae%c0%ae/%c0%ae%c0%ae/etc/passwd", "/..;/..;/etc/passwd", "/.%2e/.%2e/etc/passwd",
              "/index.html%00/../../etc/passwd", "/etc/passwd", "/serve/_app.py", "/envlights/serve/static/app.js",
              "/__init__.py", "/../_app.py", "/%2e%2e/_app.py"]


@pytest.fixture(scope="module")
def server():
    with background_server("synthetic:static?frames=3&width=32", n=4) as s:
        yield s


def test_own_files_only(server):
    status, body = raw_get(server.port, "/")
    assert status == 200 and b"app.js" in body
    assert raw_get(server.port, "/three.module.js")[0] == 200
    for target in TRAVERSALS:
        status, body = raw_get(server.port, target)
        assert status == 404, target
        assert b"root:" not in body and b"import" not in body, target


def _raw_ws(port: int, *headers: str) -> socket.socket:
    """A socket that has sent the WebSocket upgrade for ``/ws`` (with the extra header lines ``headers``) and read
    nothing yet: a client that reads only what a test makes it read."""
    lines = ["GET /ws HTTP/1.1", f"Host: 127.0.0.1:{port}", "Upgrade: websocket", "Connection: Upgrade",
             "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version: 13", *headers]
    s = socket.create_connection(("127.0.0.1", port))
    s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
    return s


def _read_until(s: socket.socket, marker: bytes) -> bytes:
    """What the socket gives until ``marker`` has come (the test fails if the server closes it first)."""
    got = b""
    while marker not in got:
        chunk = s.recv(4096)
        assert chunk, "the server closed the socket"
        got += chunk
    return got


def _ws_handshake(port: int, origin: str | None) -> int:
    with _raw_ws(port, *([f"Origin: {origin}"] if origin is not None else [])) as s:
        head = _read_until(s, b"\r\n")
    return int(head.split(b" ", 2)[1])


def test_foreign_origin_refused(server):
    assert _ws_handshake(server.port, f"http://127.0.0.1:{server.port}") == 101
    assert _ws_handshake(server.port, None) == 101                          # a program, not a page
    for origin in ("http://evil.example", f"http://127.0.0.1:{server.port + 1}", "null",
                   f"https://127.0.0.1:{server.port}", f"http://127.0.0.1:{server.port}.evil.example"):
        assert _ws_handshake(server.port, origin) == 403, origin
    assert raw_get(server.port, "/lights/stream", {"Origin": "http://evil.example"})[0] == 403
    # DNS rebinding: a name that resolves here but is not the server's
    lines = ["GET / HTTP/1.1", f"Host: evil.example:{server.port}", "Connection: close"]
    with socket.create_connection(("127.0.0.1", server.port)) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        assert int(s.recv(1024).split(b" ", 2)[1]) == 403


def _first_frame(port):
    import aiohttp

    async def run():
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(f"http://127.0.0.1:{port}/ws") as ws:
                await ws.receive_str()
                return decode_frame(await ws.receive_bytes())
    return asyncio.run(run())


def test_latest_json_is_a_light_set(server):
    first = _first_frame(server.port)                 # a frame has been published
    status, body = raw_get(server.port, "/lights/latest.json")
    assert status == 200
    lights = LightSet.from_dict(json.loads(body))
    assert lights.frame >= first.frame
    assert len(lights) == 4 and np.allclose(np.linalg.norm(lights.directions, axis=1), 1.0)


def test_event_stream_sends_light_sets_in_order():
    """``/lights/stream`` (Server-Sent Events): each ``lights`` event is a light set (its JSON made when asked
    for, off the event loop) with the stream's exposure, frames increasing, the last frame's set before the
    source's ``ended`` status (newest wins: a follower may miss frames, never the last one)."""
    with background_server("synthetic:static?frames=6&width=32", n=4) as srv, \
            socket.create_connection(("127.0.0.1", srv.port), timeout=120) as s:
        s.sendall(f"GET /lights/stream HTTP/1.1\r\nHost: 127.0.0.1:{srv.port}\r\n\r\n".encode())
        buf, events = b"", []
        while not any(b"event: status" in e and b"ended" in e for e in events):
            chunk = s.recv(65536)
            assert chunk, "the event stream closed before the source's end"
            buf += chunk
            *done, buf = buf.split(b"\n\n")
            events += done
    frames = []
    for e in [e for e in events if b"event: lights" in e]:
        fields = dict(line.split(": ", 1) for line in e.decode().split("\n") if ": " in line)
        obj = json.loads(fields["data"])
        lights = LightSet.from_dict(obj)
        assert int(fields["id"]) == lights.frame and np.isfinite(obj["exposure_ev"])
        assert len(lights) == 4 and np.allclose(np.linalg.norm(lights.directions, axis=1), 1.0)
        frames.append(lights.frame)
    assert frames and frames == sorted(set(frames)) and frames[-1] == 5


def test_random_messages_leave_it_serving(server):
    import aiohttp

    async def run():
        rng = random.Random(7)
        url = f"http://127.0.0.1:{server.port}/ws"
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(url) as ws:
                hello = await ws.receive_str()
                assert json.loads(hello)["type"] == "hello"
                first = decode_frame(await ws.receive_bytes())
                for k in range(1000):
                    size = rng.randrange(0, 2000)
                    if k % 3 == 0:
                        await ws.send_bytes(rng.randbytes(size))
                    elif k % 3 == 1:
                        await ws.send_str("".join(chr(rng.randrange(32, 0x2FFF)) for _ in range(size // 8)))
                    else:
                        junk = {"type": rng.choice(["drawn", "skip", "", None, 3, "hello"]),
                                "frame": rng.choice([1, "x", None, float("inf"), [1]])}
                        await ws.send_str(json.dumps(junk))
                # the same connection still answers: a proper 'drawn' gets the next (newest) frame
                await ws.send_str(json.dumps({"type": "drawn", "frame": first.frame, "capture_time": 0.0,
                                              "drawn_time": 0.0, "ms": 1.0}))
                nxt = await ws.receive()
                assert nxt.type in (aiohttp.WSMsgType.BINARY, aiohttp.WSMsgType.TEXT)
                assert not ws.closed
            async with session.get(f"http://127.0.0.1:{server.port}/") as r:
                assert r.status == 200
            async with session.ws_connect(url) as ws:
                assert json.loads(await ws.receive_str())["type"] == "hello"

    asyncio.run(run())
    dropped = server.app.dropped_messages
    assert dropped >= 1000 - 1000 // 3 // 6 - 5        # every message but the few accidental valid 'drawn' ones


def _live_messages() -> int:
    """Bytes of frame messages alive now (allocated by the message encoder and not freed)."""
    snap = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(True, "*serve/_protocol.py")])
    return sum(stat.size for stat in snap.statistics("filename"))


def test_paused_client_bounded_and_not_waited_for():
    """A client that never reads holds one frame; another reads every frame to the end meanwhile."""
    import aiohttp

    frames = 40
    tracemalloc.start()
    try:
        with background_server(f"synthetic:turn?frames={frames}&width=128", n=4) as s:
            paused = _raw_ws(s.port)
            paused.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            assert paused.recv(12).startswith(b"HTTP/1.1 101")        # it is a client of the server now

            async def follow():
                seen = []
                async with aiohttp.ClientSession() as session:
                    async with session.ws_connect(f"http://127.0.0.1:{s.port}/ws") as ws:
                        while True:
                            msg = await ws.receive()
                            if msg.type == aiohttp.WSMsgType.TEXT:
                                m = json.loads(msg.data)
                                if m["type"] == "status":
                                    return seen, m
                                continue
                            f = decode_frame(msg.data)
                            seen.append(f.frame)
                            await ws.send_str(json.dumps({"type": "drawn", "frame": f.frame, "capture_time": 0,
                                                          "drawn_time": 0, "ms": 0}))
            seen, status = asyncio.run(follow())
            live = _live_messages()
            message = len(s.hub.latest.message)
            paused.close()
    finally:
        tracemalloc.stop()
    assert status["state"] == "ended"
    assert seen == sorted(set(seen)) and seen[-1] == frames - 1        # in order, to the last frame
    # if frames queued for the paused client it would hold ~all 40; bounded: the latest and one in its slot
    assert live <= 3 * message, (live, message)


# --------------------------------------------------------------------------------------------- the command
def test_command_warns_ends_and_stops_on_ctrl_c():
    """``envlights serve``: the address line, a warning for a non-loopback --host, one line when the source ends,
    then Ctrl-C (SIGINT) stops it: status 130, no traceback."""
    import os
    import signal
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "envlights", "serve", "synthetic:static?frames=2&width=32", "-n", "4", "--weak",
           "16", "--host", "0.0.0.0", "--port", "0", "--size", "64x48"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        warning = p.stderr.readline()
        assert "warning: --host 0.0.0.0" in warning, warning
        line = p.stdout.readline()
        assert line.startswith("envlights serve: http://0.0.0.0:"), line
        ended = p.stderr.readline()                                # the producer's end: one line
        assert ended.startswith("envlights serve: source ended:"), ended
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, (p.returncode, err)
    assert "Traceback" not in err and err.strip() == "envlights: interrupted", err


def test_command_bad_input_one_line(tmp_path):
    from envlights.cli import main

    for argv, what in ((["serve", str(tmp_path / "missing")], "missing"),
                       (["serve", "synthetic:static", "--mesh", str(tmp_path / "none.ply")], "none.ply"),
                       (["serve", "synthetic:static", "--port", "70000"], "--port 70000"),
                       (["serve", "synthetic:static", "--weak", "-3"], "--weak -3"),
                       (["serve", "synthetic:static", "-n", "500"], "-n 500")):
        import contextlib
        import io

        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            assert main(argv) == 2
        text = err.getvalue().strip()
        assert text.startswith("envlights: error:") and what in text and "\n" not in text, text


def test_the_page_is_exposed_as_render_is_also_where_the_white_limit_binds():
    """The studio map's median would expose its lit objects to white; the page takes the EV of `envlights render`
    (the median's, lowered to the white limit), not the median's alone."""
    from envlights.colour import default_exposure, median_exposure
    from envlights.maps import shipped_maps

    studio = EnvMap.from_file(next(p for p in shipped_maps() if p.stem == "studio"))
    assert default_ev(studio) == default_exposure(studio) < median_exposure(studio) - 1.0


def test_bench_serve_result_is_json():
    """``envlights bench serve --json``: the floors of measured numpy values serialise (numpy bools are not JSON)."""
    from envlights.bench._serve import _plain, floors

    rows = [{"size": "640x360", "fps": np.float64(1.2), "native_fps": np.float64(2.0), "latency_p95_ms": np.float64(900),
             "in_order": True}]
    many = {"pages": 8, "stream_fps_n": np.float64(20), "stream_fps_1": np.float64(22), "in_order": np.bool_(True),
            "stream_fps_clients": np.float64(21), "paused_rss_growth_mib": np.float64(3)}
    out = json.loads(json.dumps(_plain({"floors": floors(rows, many, {"first_drawn_s": np.float64(4.0)})})))
    assert [f[3] for f in out["floors"]] == [False, True, True, True, True, True, True, True]


def test_back_faces_culled_only_on_closed_outward_meshes():
    """The page culls the back faces of a mesh only when it bounds a volume wound outward (scene.bin's
    ``closed``, and ``shadow_closed`` for the shadow proxy): the demo spheres (their UV seams welded) and their
    proxies are; turned inside out, opened by one face, or the ground plane, they are not."""
    from envlights.serve._scene import is_closed_outward, read_scene_header

    objects, *_, scene = demo_scene()
    header = {o["name"]: o for o in read_scene_header(scene)["objects"]}
    flags = {name: o["closed"] for name, o in header.items()}
    sphere = next(o for o in objects if o.name == "sphere0")
    assert flags["sphere0"] and not flags["ground"]
    assert header["sphere0"]["shadow_closed"] and "shadow_closed" not in header["ground"]   # its decimated proxy
    assert is_closed_outward(*sphere.shadow_mesh())
    assert is_closed_outward(sphere.vertices, sphere.faces)
    assert not is_closed_outward(sphere.vertices, sphere.faces[:, ::-1])
    assert not is_closed_outward(sphere.vertices, sphere.faces[1:])


def test_frames_are_not_deflated(server):
    """A browser offers per-message deflate; the server declines it (float32 lights and a JPEG shrink by a quarter
    for about 17 ms of a core per message and per page)."""
    with _raw_ws(server.port, "Sec-WebSocket-Extensions: permessage-deflate; client_max_window_bits") as s:
        s.settimeout(60)
        head = _read_until(s, b"\r\n\r\n")
    status, *headers = head.split(b"\r\n\r\n")[0].decode().split("\r\n")
    assert status.startswith("HTTP/1.1 101")
    assert not any(h.lower().startswith("sec-websocket-extensions") for h in headers), headers


@pytest.mark.parametrize("page_open", [False, True])
def test_frame_messages_made_by_the_producer_while_a_page_is_open(page_open):
    """While a page is open the producer makes each packet's frame message before publishing it (so a page that
    answers gets the next frame at once, not after its exposure, plate and message are made); with none it leaves
    them to the first client. Either way the message is the one a client would make."""
    from envlights.serve import FrameLights
    from envlights.serve._producer import Producer, make_packet
    from envlights.video import open_source

    packets, statuses = [], []
    producer = Producer(open_source("synthetic:static?frames=3&width=32"), FrameLights(4), packets.append,
                        statuses.append, pace=False, prepare=lambda: page_open)
    producer.run()                                                   # in this thread: deterministic
    assert len(packets) == 3 and statuses[-1].state == "ended"
    assert all(("message" in p.__dict__) == page_open for p in packets)
    for p in packets:
        fresh = make_packet(p.lights, p.envmap, p.capture_time, p.fps)
        assert p.message == fresh.message


def test_producer_makes_messages_only_for_pages_that_take_frames():
    """``App.wants_messages`` (the producer's ``prepare``): true while a page has answered its last frame or was
    sent it at most IDLE_PACKETS frames ago; a page silent for longer (a paused tab) and no page at all: false."""
    from envlights.serve._app import IDLE_PACKETS, App, _Flow
    from envlights.serve._hub import Hub
    from envlights.serve._producer import Status

    hub = Hub(Status("running", ""))
    app = App(hub, b"")
    assert app.wants_messages() is False and app.pages_open == 0
    flow = app._flows[0] = _Flow()
    assert app.wants_messages() is True                              # answered: waits for the next frame
    flow.acked.clear()
    flow.sent_at = hub.published = 100                              # a frame just went out to it
    assert app.wants_messages() is True
    hub.published += IDLE_PACKETS
    assert app.wants_messages() is True
    hub.published += 1
    assert app.wants_messages() is False                            # silent for longer: paused
    flow.acked.set()
    assert app.wants_messages() is True


def test_a_paused_page_costs_the_producer_no_messages():
    """A client that takes its first frame and never answers: once the stream has run on past IDLE_PACKETS frames
    the producer makes no more frame messages (the last frame's is never made). The source starts only once the
    client's socket is open (its 'hello' read), so the order does not depend on the clock."""
    from envlights.serve import BackgroundServer, FrameLights
    from envlights.serve._app import IDLE_PACKETS
    from envlights.video import open_source

    frames = IDLE_PACKETS + 40
    *_, scene = demo_scene()
    bg = BackgroundServer(None, None, scene, host="127.0.0.1", pace=False)
    with bg as s:
        paused = _raw_ws(s.port)
        assert _read_until(paused, b"hello").startswith(b"HTTP/1.1 101")
        bg.call(s.start_producer, open_source(f"synthetic:static?frames={frames}&width=32"), FrameLights(4))
        s.producer.join()                                             # the source's end: no clock
        last = s.hub.latest
        paused.close()
    assert last.frame == frames - 1 and "message" not in last.__dict__
