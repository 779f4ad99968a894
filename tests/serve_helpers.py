"""What the serve tests share: a server on a background loop, raw HTTP requests, headless Chromium (Playwright)."""
from __future__ import annotations

import contextlib
import shutil
import socket

import numpy as np
import pytest

from envlights.serve import CHROMIUM_ARGS, INSTALL_CHROMIUM, WHEN_READY


def demo_scene(width=160, height=120, shadow_size=256, mesh=None):
    """``(objects, camera dict, bounds, scene bytes)`` of ``envlights serve``'s demo scene."""
    import argparse

    from envlights.cli.serve import scene_for
    from envlights.serve import scene_payload

    objects, camera, bounds = scene_for(argparse.Namespace(mesh=mesh, size=(width, height)))
    return objects, camera, bounds, scene_payload(objects, camera, bounds, shadow_size)


def background_server(spec: str, n: int = 8, weak: int = 0, width=160, height=120, shadow_size=256, frames=None):
    """A :class:`envlights.serve.BackgroundServer` of ``spec`` (a source) on a free port of 127.0.0.1, its frames
    as fast as they are made (not paced at the source's frame rate: no test waits on the clock)."""
    from envlights.serve import BackgroundServer, FrameLights
    from envlights.video import open_source

    *_, scene = demo_scene(width, height, shadow_size)
    return BackgroundServer(open_source(spec), FrameLights(n, weak), scene, host="127.0.0.1", frames=frames,
                            pace=False)


def raw_get(port: int, target: str, headers: dict | None = None) -> tuple[int, bytes]:
    """Send ``GET <target>`` exactly as written (no client-side normalisation); ``(status, body)``."""
    lines = [f"GET {target} HTTP/1.1", f"Host: 127.0.0.1:{port}", "Connection: close"]
    lines += [f"{k}: {v}" for k, v in (headers or {}).items()]
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode("latin-1"))
        chunks = []
        while True:
            b = s.recv(65536)
            if not b:
                break
            chunks.append(b)
    data = b"".join(chunks)
    status = int(data.split(b" ", 2)[1])
    return status, data.split(b"\r\n\r\n", 1)[-1]


@contextlib.contextmanager
def chromium():
    """A headless Chromium (Debian's ``chromium`` through Playwright), or the test fails with the install line."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail(f"the page tests {INSTALL_CHROMIUM}")
    if exe is None:
        pytest.fail(f"the page tests {INSTALL_CHROMIUM}")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=list(CHROMIUM_ARGS))
        try:
            yield browser
        finally:
            browser.close()


def open_page(browser, url: str):
    """A page at ``url``, its errors collected in ``page.errors``, once the page's script has set up."""
    page = browser.new_page()
    page.errors = []
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.goto(url)
    page.evaluate(WHEN_READY)
    return page


def read_linear(page) -> np.ndarray:
    """The page's last frame as linear radiance ``(h, w, 4)`` float32 (alpha 1 on objects), row 0 at the top."""
    import base64

    w, h = page.evaluate("window.envlights.size()")
    raw = base64.b64decode(page.evaluate("window.envlights.readLinear()"))
    return np.frombuffer(raw, np.float32).reshape(h, w, 4)[::-1]
