"""The page of ``envlights serve`` in headless Chromium (Debian's ``chromium``, WebGL2 on SwiftShader, Playwright).

- the page's picture of a frame against the native renderer (:class:`envlights.render.gl.Renderer`) of the same
  lights, meshes and camera: relative RMS of the linear luminance over the objects and the ground <= 3 %, in a
  scene where strong lights' shadows fall on the ground;
- frames drawn in order, the source's end shown on the page.

No test waits on the clock: ``envlights.whenEnded()`` resolves when the page has drawn the last frame and shown the
source's end.
"""
import json
import urllib.request

import numpy as np
import pytest
from serve_helpers import background_server, chromium, demo_scene, open_page, read_linear

from envlights.colour import luminance
from envlights.lights import LightSet

@pytest.fixture(scope="module", params=[(160, 120), (320, 240)], ids=["160x120", "320x240"])
def drawn(request):
    """The page's last frame of a short moving-light stream (16 strong + 300 weak lights), with what it showed, at
    a size where the page shades the ground at full resolution and one where it shades its shadows at half."""
    W, H = request.param
    with background_server("synthetic:moving-light?frames=4&width=64&degrees_per_frame=15", n=16, weak=300, width=W,
                           height=H) as server, chromium() as browser:
        page = open_page(browser, server.url)
        state = page.evaluate("window.envlights.whenEnded()")
        out = {"state": state, "errors": list(page.errors), "order": page.evaluate("window.envlights.drawn"),
               "status_text": page.inner_text("#status"), "last": page.evaluate("window.envlights.lastFrame().frame"),
               "linear": read_linear(page),
               "lights": json.loads(urllib.request.urlopen(server.url + "lights/latest.json").read()), "size": (W, H)}
    return out


def test_page_ends_in_order(drawn):
    assert drawn["errors"] == []
    assert drawn["state"] == "ended" and "ended" in drawn["status_text"]
    order = drawn["order"]
    assert order == sorted(set(order)), order                      # never out of order, never twice
    assert drawn["last"] == drawn["lights"]["frame"] == order[-1]


def test_page_matches_native_renderer(drawn):
    from envlights.render import Camera
    from envlights.render.gl import Renderer

    W, H = drawn["size"]
    objects, camera, *_ = demo_scene(W, H)
    cam = Camera(origin=tuple(camera["origin"]), target=tuple(camera["target"]), fov=camera["fov"], width=W,
                 height=H)
    lights = LightSet.from_dict(drawn["lights"])
    assert lights.strong is not None and lights.strong.sum() == 16
    r = Renderer(objects, cam, shadow_size=256, weak_shadows="none")
    r.set_envmap(None)
    r.set_lights(lights)
    native = r.render()
    ids = r.ids                                                        # object index + 1, row 0 at the top
    r.release()
    page = drawn["linear"]
    mask = (ids > 0) & (page[..., 3] > 0)
    assert mask.mean() > 0.5                                          # objects and ground fill most of the picture
    assert np.mean((ids > 0) != (page[..., 3] > 0)) < 0.01             # the same pixels covered (silhouettes)
    y_page, y_native = luminance(page[..., :3])[mask], luminance(native)[mask]
    # a shadow on the ground: ground pixels far darker than the unshadowed ground
    ground = (ids == 1)[mask]
    assert np.percentile(y_native[ground], 2) < 0.8 * np.percentile(y_native[ground], 98)
    rel = np.sqrt(np.mean((y_page - y_native) ** 2)) / np.sqrt(np.mean(y_native ** 2))
    assert rel <= 0.03, rel
