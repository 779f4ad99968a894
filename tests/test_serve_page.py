"""The page of ``envlights serve`` in headless Chromium (Debian's ``chromium``, WebGL2, Playwright).

- the objects on the page against the native renderer (:class:`envlights.render.gl.Renderer`) of the same lights,
  meshes and camera: relative RMS of the linear luminance over the objects <= 3 %;
- the page's composite (the objects over the frame's plate, the ground a shadow catcher) against the native
  differential rendering of ``envlights composite`` (:func:`envlights.render.gl.differential`) of the same frame,
  plate and camera: relative RMS of the linear luminance over the objects and the ground <= 3 %, in a scene where
  the strong lights' shadows darken the plate; the plate itself unchanged where no shadow falls;
- frames drawn in order, the source's end shown on the page.

No test waits on the clock: ``envlights.whenEnded()`` resolves when the page has drawn the last frame and shown the
source's end.
"""
import base64
import json
import urllib.request

import numpy as np
import pytest
from serve_helpers import background_server, chromium, demo_scene, open_page, read_linear

from envlights.colour import luminance
from envlights.lights import LightSet

#: The relative RMS bound of the issue (page against the native renderer).
BOUND = 0.03


@pytest.fixture(scope="module", params=[(160, 120), (320, 240)], ids=["160x120", "320x240"])
def drawn(request):
    """The page's last frame of a short moving-light stream (16 strong + 300 weak lights), with what it showed and
    the frame's plate (the JPEG of the last message)."""
    from envlights.serve import decode_frame

    W, H = request.param
    with background_server("synthetic:moving-light?frames=4&width=64&degrees_per_frame=15", n=16, weak=300, width=W,
                           height=H) as server, chromium() as browser:
        page = open_page(browser, server.url)
        state = page.evaluate("window.envlights.whenEnded()")
        w, h = page.evaluate("window.envlights.size()")
        composite = np.frombuffer(base64.b64decode(page.evaluate("window.envlights.readComposite()")),
                                  np.float32).reshape(h, w, 4)[::-1]
        out = {"state": state, "errors": list(page.errors), "order": page.evaluate("window.envlights.drawn"),
               "status_text": page.inner_text("#status"), "last": page.evaluate("window.envlights.lastFrame().frame"),
               "linear": read_linear(page), "composite": composite,
               "lights": json.loads(urllib.request.urlopen(server.url + "lights/latest.json").read()), "size": (W, H),
               "plate": decode_frame(server.hub.latest.message).plate}
    return out


def test_page_ends_in_order(drawn):
    assert drawn["errors"] == []
    assert drawn["state"] == "ended" and "ended" in drawn["status_text"]
    order = drawn["order"]
    assert order == sorted(set(order)), order                      # never out of order, never twice
    assert drawn["last"] == drawn["lights"]["frame"] == order[-1]


def _native(drawn, objects):
    """The native renderer's picture of ``objects`` under the frame's light set: (linear rgb, ids)."""
    from envlights.render import Camera
    from envlights.render.gl import Renderer

    W, H = drawn["size"]
    _, camera, *_ = demo_scene(W, H)
    cam = Camera(origin=tuple(camera["origin"]), target=tuple(camera["target"]), fov=camera["fov"], width=W,
                 height=H)
    lights = LightSet.from_dict(drawn["lights"])
    assert lights.strong is not None and lights.strong.sum() == 16
    r = Renderer(objects, cam, shadow_size=256, weak_shadows="none")
    r.set_envmap(None)
    r.set_lights(lights)
    r.render()
    out = r.samples, r.ids                                           # ids: object index + 1, row 0 at the top
    r.release()
    return out


def _plate_seen(drawn):
    """The plate as the page samples it at each pixel centre (bilinear in display values, lat-long of
    CONVENTIONS.md), back to linear radiance through the inverse of the tone map: (h, w, 3), row 0 at the top."""
    import cv2

    from envlights.serve import aces_inverse

    W, H = drawn["size"]
    _, camera, *_ = demo_scene(W, H)
    img = cv2.imdecode(np.frombuffer(drawn["plate"], np.uint8), cv2.IMREAD_COLOR)[..., ::-1] / 255.0
    o, t = np.array(camera["origin"], float), np.array(camera["target"], float)
    f = (t - o) / np.linalg.norm(t - o)
    right = np.cross(f, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    tx = np.tan(np.radians(camera["fov"]) / 2)
    x = 2 * (np.arange(W) + 0.5) / W - 1
    y = 2 * (np.arange(H)[::-1] + 0.5) / H - 1
    d = f + x[None, :, None] * tx * right + y[:, None, None] * tx * H / W * up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.mod(np.arctan2(d[..., 0], -d[..., 2]) / (2 * np.pi), 1.0)
    v = np.arccos(np.clip(d[..., 1], -1, 1)) / np.pi
    ph, pw = img.shape[:2]
    fx, fy = u * pw - 0.5, np.clip(v * ph - 0.5, 0, ph - 1)
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    ax, ay = (fx - x0)[..., None], (fy - y0)[..., None]
    x1, y1 = (x0 + 1) % pw, np.minimum(y0 + 1, ph - 1)
    x0 %= pw
    p = (img[y0, x0] * (1 - ax) * (1 - ay) + img[y0, x1] * ax * (1 - ay) + img[y1, x0] * (1 - ax) * ay
         + img[y1, x1] * ax * ay)
    return aces_inverse(p) / 2.0 ** drawn["lights"]["exposure_ev"]


def test_page_objects_match_native_renderer(drawn):
    W, H = drawn["size"]
    objects, *_ = demo_scene(W, H)
    native, ids = _native(drawn, objects)
    page = drawn["linear"]
    assert np.mean((ids > 1) != (page[..., 3] > 0)) < 0.01             # the same pixels covered (silhouettes)
    mask = (ids > 1) & (page[..., 3] > 0)
    assert mask.mean() > 0.1
    y_page, y_native = luminance(page[..., :3])[mask], luminance(native)[mask]
    rel = np.sqrt(np.mean((y_page - y_native) ** 2)) / np.sqrt(np.mean(y_native ** 2))
    assert rel <= BOUND, rel


def test_page_with_the_weak_lights_table_matches_native_renderer():
    """``?weak=table``: the weak lights summed exactly into the native renderer's octahedral table instead of
    order-2 SH. The table is what the native renderer itself interpolates, so the page drawn so matches the native
    picture to float rounding; the default SH page within the issue's bound (a moving-light frame's 16 strong +
    300 weak lights, 160 x 120)."""
    W, H = 160, 120
    objects, *_ = demo_scene(W, H)
    with background_server("synthetic:moving-light?frames=1&width=64", n=16, weak=300, width=W, height=H) as server, \
            chromium() as browser:
        server.producer.join()                                       # the one frame made: no clock
        lights_json = json.loads(urllib.request.urlopen(server.url + "lights/latest.json").read())
        lights = LightSet.from_dict(lights_json)
        light_set = {"directions": lights.directions.ravel().tolist(), "rgb": lights.rgb.ravel().tolist(),
                     "strong": lights.strong.astype(float).tolist()}
        pages = [open_page(browser, server.url + "?nows=1" + q) for q in ("&weak=table", "")]
        for p in pages:
            p.evaluate("(s) => window.envlights.drawSet(s)", light_set)
        table, sh = (read_linear(p) for p in pages)
        errors = pages[0].errors + pages[1].errors
    assert errors == []
    native, ids = _native({"size": (W, H), "lights": lights_json}, objects)
    rels = []
    for page in (table, sh):
        mask = (ids > 1) & (page[..., 3] > 0)
        assert mask.mean() > 0.1
        y_page, y_native = luminance(page[..., :3])[mask], luminance(native)[mask]
        rels.append(np.sqrt(np.mean((y_page - y_native) ** 2)) / np.sqrt(np.mean(y_native ** 2)))
    # the table is the native renderer's, sampled the same way: float32 rounding apart (measured 3e-7); SH: 0.27 %
    assert rels[0] <= 1e-4 and rels[1] <= BOUND, rels


def test_page_composite_matches_native_composite(drawn):
    from envlights.render.gl import differential

    W, H = drawn["size"]
    objects, *_ = demo_scene(W, H)
    assert objects[0].name == "ground"
    with_objects, ids = _native(drawn, objects)
    without, _ = _native(drawn, objects[:1])
    plate = _plate_seen(drawn)
    native = differential(with_objects, without, plate, ids)
    page = drawn["composite"][..., :3]
    y_page, y_native, y_plate = luminance(page), luminance(native), luminance(plate)
    ground = ids == 1
    # the strong lights' shadows darken the plate's ground
    shadow = ground & (y_native < 0.8 * y_plate)
    assert shadow.mean() > 0.01
    mask = ids > 0
    for where in (mask, shadow):                    # over the objects and the ground; over the shadows alone
        rel = np.sqrt(np.mean((y_page[where] - y_native[where]) ** 2)) / np.sqrt(np.mean(y_native[where] ** 2))
        assert rel <= BOUND, rel
    # where nothing is drawn and no shadow falls, the page shows the plate: the same display value up to the
    # 8-bit texture filtering (1/255 of a display step through the tone map's slope)
    bare = ~mask | (ground & (y_native >= y_plate))
    np.testing.assert_allclose(page[bare], plate[bare], rtol=0.02, atol=1e-3 * float(y_plate.max()))


def test_moved_lights_maps_redrawn_as_a_fresh_page_draws_them():
    """Only the shadow maps of the lights that moved are redrawn (their tiles cleared first): a page that drew light
    set A and then B (four of A's lights turned 20 degrees, the others unchanged) shows what a fresh page drawing B
    shows, to float rounding (the same maps, the same passes)."""
    rng = np.random.default_rng(3)
    d = rng.normal(size=(12, 3))
    d[:, 1] = np.abs(d[:, 1]) + 0.3                                 # above the ground
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    moved = d.copy()
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    moved[:4] = moved[:4] @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T
    rgb = rng.uniform(0.2, 1.0, size=(12, 3))
    sets = [{"directions": x.ravel().tolist(), "rgb": rgb.ravel().tolist(), "strong": [1.0] * 12} for x in (d, moved)]
    with background_server("synthetic:static?frames=1&width=32", n=12) as server, chromium() as browser:
        pages = [open_page(browser, server.url + "?nows=1") for _ in range(2)]
        maps = [pages[0].evaluate("(s) => window.envlights.drawSet(s).maps", sets[0]),
                pages[0].evaluate("(s) => window.envlights.drawSet(s).maps", sets[1]),
                pages[1].evaluate("(s) => window.envlights.drawSet(s).maps", sets[1])]
        after, fresh = read_linear(pages[0]), read_linear(pages[1])
        errors = pages[0].errors + pages[1].errors
    assert errors == [] and maps == [12, 4, 12]
    lit = fresh[..., 3] > 0
    assert lit.sum() > 100
    y_after, y_fresh = luminance(after[..., :3]), luminance(fresh[..., :3])
    assert np.max(np.abs(y_after - y_fresh)) <= 1e-5 * np.max(y_fresh)


def test_kept_g_buffer_shows_what_a_fresh_page_shows_and_a_moved_camera_redraws_it():
    """The G-buffer is drawn again only when the camera moved: a page that drew light set A and then B with the same
    camera (its G-buffer kept) shows what a fresh page drawing B shows, and after the camera turns (orbit) what a
    fresh page with that camera shows -- to float rounding, over the objects and the ground's deficit alike."""
    rng = np.random.default_rng(4)
    sets = []
    for _ in range(2):
        d = rng.normal(size=(10, 3))
        d[:, 1] = np.abs(d[:, 1]) + 0.3
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        rgb = rng.uniform(0.2, 1.0, size=(10, 3))
        sets.append({"directions": d.ravel().tolist(), "rgb": rgb.ravel().tolist(), "strong": [1.0] * 10})
    turn = """() => { const p = window.envlights.page, o = p.origin, t = p.target, c = Math.cos(0.5), s = Math.sin(0.5);
        const x = o[0] - t[0], z = o[2] - t[2];
        window.envlights.setCamera([t[0] + c * x + s * z, o[1] + 0.3, t[2] - s * x + c * z], t, p.hfov); }"""
    draw = "(s) => window.envlights.drawSet(s).gbuf"
    with background_server("synthetic:static?frames=1&width=32", n=10) as server, chromium() as browser:
        pages = [open_page(browser, server.url + "?nows=1") for _ in range(3)]
        kept = [pages[0].evaluate(draw, sets[0]), pages[0].evaluate(draw, sets[1])]
        same_camera = [read_linear(pages[0]), pages[1].evaluate(draw, sets[1]), read_linear(pages[1])]
        pages[0].evaluate(turn)
        pages[2].evaluate(turn)
        turned = [pages[0].evaluate(draw, sets[1]), read_linear(pages[0]), pages[2].evaluate(draw, sets[1]),
                  read_linear(pages[2])]
        errors = pages[0].errors + pages[1].errors + pages[2].errors
    assert errors == [] and kept == [True, False] and same_camera[1] and turned[0] and turned[2]
    for after, fresh in ((same_camera[0], same_camera[2]), (turned[1], turned[3])):
        drawn = fresh[..., :3].max(axis=-1) > 0
        assert drawn.sum() > 100
        assert np.array_equal(after[..., 3] > 0, fresh[..., 3] > 0)          # the same object pixels
        assert np.max(np.abs(after[..., :3] - fresh[..., :3])) <= 1e-5 * np.max(fresh[..., :3])
    assert not np.allclose(same_camera[2], turned[3])                      # the turn moved the picture


def test_shadow_maps_of_front_faces_only_shade_as_the_double_sided_maps():
    """The shadow maps of closed casters keep only their faces towards the light (scene.bin's ``shadow_closed``):
    lights low and high, the spheres shadowing each other and the ground, give the picture of the page that draws
    every face into the maps (``?cull=0``), over the objects and the ground's deficit."""
    rng = np.random.default_rng(8)
    n = 24
    elev = np.radians(np.r_[rng.uniform(5, 15, 8), rng.uniform(20, 85, n - 8)])
    az = rng.uniform(0, 2 * np.pi, n)
    d = np.stack([np.cos(elev) * np.sin(az), np.sin(elev), -np.cos(elev) * np.cos(az)], axis=1)
    rgb = rng.uniform(0.3, 1.0, (n, 3))
    light_set = {"directions": d.ravel().tolist(), "rgb": rgb.ravel().tolist(), "strong": [1.0] * n}
    with background_server("synthetic:static?frames=1&width=32", n=n, width=320, height=240) as server, \
            chromium() as browser:
        pages = [open_page(browser, server.url + "?nows=1" + q) for q in ("", "&cull=0")]
        culled = [p.evaluate("(s) => { window.envlights.drawSet(s); return window.envlights.page.shadows.culled; }",
                             light_set) for p in pages]
        front, both = (read_linear(p) for p in pages)
        errors = pages[0].errors + pages[1].errors
    assert errors == [] and culled == [True, False]
    objects = both[..., 3] > 0
    shadowed = ~objects & (both[..., :3].max(axis=-1) > 0.02)              # the ground's deficit where a shadow falls
    assert objects.sum() > 1000 and shadowed.sum() > 1000
    y_front, y_both = luminance(front[..., :3]), luminance(both[..., :3])
    for where in (objects, shadowed):
        assert np.sqrt(np.mean((y_front - y_both)[where] ** 2)) <= 1e-4 * np.sqrt(np.mean(y_both[where] ** 2))


def test_negligible_shadows_left_out_change_the_ground_by_at_most_one_plate_step():
    """The ground's pass leaves out the lights whose shadows together darken the ground by at most 1/255 (ground.js
    NEGLIGIBLE): against the page that draws every light's shadows, the catcher's deficit differs by at most that,
    and some lights were left out (low ones, whose long shadows cost the most)."""
    rng = np.random.default_rng(5)
    n = 40
    elev = np.radians(np.r_[rng.uniform(2, 8, 12), rng.uniform(20, 80, n - 12)])
    az = rng.uniform(0, 2 * np.pi, n)
    d = np.stack([np.cos(elev) * np.sin(az), np.sin(elev), -np.cos(elev) * np.cos(az)], axis=1)
    rgb = np.repeat(rng.uniform(0.5, 1.0, (n, 1)), 3, axis=1)
    light_set = {"directions": d.ravel().tolist(), "rgb": rgb.ravel().tolist(), "strong": [1.0] * n}
    with background_server("synthetic:static?frames=1&width=32", n=n) as server, chromium() as browser:
        pages = [open_page(browser, server.url + "?nows=1" + q) for q in ("", "&skip=0")]
        skipped = [p.evaluate("(s) => window.envlights.drawSet(s).skipped", light_set) for p in pages]
        lean, full = (read_linear(p) for p in pages)
        errors = pages[0].errors + pages[1].errors
    assert errors == [] and skipped[1] == 0 and skipped[0] > 0
    ground = (full[..., 3] == 0) & (full[..., :3].max(axis=-1) > 0)         # the catcher's pixels with a deficit
    assert ground.sum() > 100
    assert np.abs(lean[..., :3] - full[..., :3])[ground].max() <= 1 / 255 + 1e-5


def test_more_strong_lights_than_the_page_was_made_for_draw_every_map():
    """A page compiled for 8 strong lights (no n_strong in the scene) that drew 8 and then gets 16 grows its light
    loop and draws all 16 maps: it shows what a fresh page drawing the 16 shows (three.js fixes an instanced
    geometry's largest instance count at its first draw; a longer attribute set later drew only the first 8)."""
    rng = np.random.default_rng(11)

    def light_set(n):
        elev, az = np.radians(rng.uniform(20, 80, n)), rng.uniform(0, 2 * np.pi, n)
        d = np.stack([np.cos(elev) * np.sin(az), np.sin(elev), -np.cos(elev) * np.cos(az)], axis=1)
        return {"directions": d.ravel().tolist(), "rgb": [0.8] * (3 * n), "strong": [1.0] * n}

    first, second = light_set(8), light_set(16)
    with background_server("synthetic:static?frames=1&width=32", n=16) as server, chromium() as browser:
        grown, fresh = (open_page(browser, server.url + "?nows=1") for _ in range(2))
        assert grown.evaluate("window.envlights.page.shadows.nmax") == 8
        grown.evaluate("(s) => window.envlights.drawSet(s)", first)
        maps = [grown.evaluate("(s) => window.envlights.drawSet(s).maps", second),
                fresh.evaluate("(s) => window.envlights.drawSet(s).maps", second)]
        a, b = read_linear(grown), read_linear(fresh)
        errors = grown.errors + fresh.errors
    assert errors == [] and maps == [16, 16]
    assert np.max(np.abs(a - b)) <= 1e-5 * np.max(np.abs(b))
