"""The README's picture of ``envlights serve``'s page: ``synthetic:moving-light``, 72 + 5000 lights, 640 x 360,
headless Chromium (Debian's ``chromium`` through Playwright, ANGLE on Mesa llvmpipe), after 20 drawn frames.

``PYTHONPATH=src python scripts/serve_screenshot.py [docs/readme/serve.png]``
"""
import sys

from playwright.sync_api import sync_playwright

from envlights.bench._serve import _scene
from envlights.io import atomic_path
from envlights.serve import WHEN_READY, BackgroundServer, FrameLights, chromium_args, find_chromium
from envlights.video import open_source


def main(out: str = "docs/readme/serve.png") -> None:
    _, _, scene = _scene(640, 360, 256, 72)
    with BackgroundServer(open_source("synthetic:moving-light?frames=1000000"), FrameLights(72, 5000), scene) as server, \
            sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=find_chromium(), args=chromium_args("gl-egl"))
        page = browser.new_page(viewport={"width": 640, "height": 500})
        page.goto(server.url)
        page.evaluate(WHEN_READY)
        page.evaluate("window.envlights.waitDrawn(20)")
        png = page.screenshot(type="png", full_page=True)
        with atomic_path(out) as tmp, open(tmp, "wb") as f:
            f.write(png)
        browser.close()
    print(out)


if __name__ == "__main__":
    main(*sys.argv[1:])
