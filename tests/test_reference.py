"""Reference renders with Mitsuba 3 (envlights.render): analytic values, conventions, the bench.

Tests that render need Mitsuba (``pip install 'envlights[reference]'``): without it they fail with that line
(``conftest.require_mitsuba``; no skip, as for every external tool); images
are tiny and sample counts modest so that the file runs in some seconds on 2 cores.
"""
import sys

import numpy as np
import pytest

from envlights import EnvMap, LightSet
from envlights.errors import EnvlightsError
from envlights import render as R
from envlights.colour import to_uint8, tonemap
from envlights.metrics import image_error
from envlights.render._mitsuba import SPHERES, _mi

from conftest import NEED_MITSUBA, require_mitsuba

ALBEDO = 0.8
#: Looking down at the plane (every pixel sees the plane, far from its edge).
PLANE_CAM = R.Camera(origin=(0.0, 4.0, 3.0), target=(0.0, 0.0, 0.0), fov=40.0, width=32, height=24)
#: The built-in spheres, small.
SMALL_CAM = R.Camera(width=64, height=48)


@pytest.fixture(scope="module")
def mi():
    return require_mitsuba()


def lobe_map(direction, height=64, kappa=100.0, ambient=0.0):
    """A lat-long map bright only around ``direction`` (a von Mises-Fisher-like lobe), grey."""
    grid = EnvMap(np.ones((height, 2 * height, 3), np.float32))
    lum = np.exp(kappa * (grid.directions @ np.asarray(direction, float) - 1.0)) + ambient
    return EnvMap((lum[..., None] * np.ones(3)).astype(np.float32), name="lobe")


def patch(img, xy):
    """Mean of the 3 x 3 pixels around continuous pixel coordinates ``xy``."""
    j, i = int(xy[0]), int(xy[1])
    return img[i - 1:i + 2, j - 1:j + 2].reshape(-1, 3).mean(axis=0)


# ------------------------------------------------------------------------------------------- analytic values
def test_constant_map_lights_the_plane_with_pi_c(mi):
    c = np.array([0.5, 1.0, 2.0])
    env = EnvMap(np.ones((32, 64, 3), np.float32) * c.astype(np.float32))
    img = R.render_envmap(env, PLANE_CAM, spp=64, scene="plane")
    assert img.shape == (24, 32, 3) and img.dtype == np.float32
    mask = R.geometry_mask(PLANE_CAM, scene="plane")
    assert mask.all()
    # E = pi c from the upper hemisphere, radiance albedo E / pi = 0.8 c
    ratio = img[mask] / (ALBEDO * c)
    np.testing.assert_allclose(ratio.mean(axis=0), 1.0, rtol=2e-3)
    assert np.sqrt(np.mean((ratio - 1.0) ** 2)) < 0.01          # per-pixel noise at 64 spp: ~0.3 %
    assert np.abs(ratio - 1.0).max() < 0.03


@pytest.mark.parametrize("angle", [0.0, 60.0])
def test_directional_light_gives_albedo_cos_over_pi(mi, angle):
    a = np.radians(angle)
    light = LightSet([[np.sin(a), np.cos(a), 0.0]], [[1.0, 2.0, 3.0]])
    img = R.render_lights(light, PLANE_CAM, spp=4, scene="plane")
    expected = ALBEDO * np.cos(a) / np.pi * np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(img.reshape(-1, 3), np.broadcast_to(expected, (img.size // 3, 3)), rtol=1e-3)


def test_light_below_the_plane_gives_nothing(mi):
    light = LightSet([[0.3, -0.9, 0.1]], [[5.0, 5.0, 5.0]])
    img = R.render_lights(light, PLANE_CAM, spp=1, scene="plane")
    assert np.all(img == 0)


# ------------------------------------------------------------------------------------------- conventions
def test_mitsuba_reads_the_supersampled_map_as_ours(mi):
    """At every pixel centre Mitsuba's envmap emitter returns our pixel's value (supersample >= 2); the raw map
    does not match, because Mitsuba puts its rows on a vertex grid v = i / (H - 1)."""
    _mi()
    rng = np.random.default_rng(3)
    env = EnvMap(rng.uniform(0.1, 2.0, (8, 16, 3)).astype(np.float32))

    def evaluate(supersample):
        emitter = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(R.mitsuba_latlong(env, supersample))})
        out = []
        for d in env.directions.reshape(-1, 3):
            si = mi.SurfaceInteraction3f()
            si.wi = mi.Vector3f(*(-d))          # wi points from the surface back along the ray: -direction
            out.append(np.array(emitter.eval(si)))
        return np.array(out).reshape(env.rgb.shape)

    np.testing.assert_allclose(evaluate(2), env.rgb, rtol=1e-4)
    np.testing.assert_allclose(evaluate(3), env.rgb, rtol=1e-4)
    assert not np.allclose(evaluate(0), env.rgb, rtol=1e-2)


def pixel_ray(cam, i, j):
    """Origin and unit direction of the camera ray through the centre of pixel (i, j)."""
    right, up, forward = cam.basis()
    tan_x = np.tan(np.radians(cam.fov) / 2)
    tan_y = tan_x * cam.height / cam.width
    d = forward + right * (2 * (j + 0.5) / cam.width - 1) * tan_x - up * (2 * (i + 0.5) / cam.height - 1) * tan_y
    return np.asarray(cam.origin, float), d / np.linalg.norm(d)


def test_map_and_light_light_the_same_side(mi):
    """A map bright only towards +x (20 degrees up) and one light in that direction both light the +x side of the
    big sphere, which the camera (on +z, looking at -z) shows on the image's right; and they agree in value."""
    cam = R.Camera(width=96, height=72)
    d0 = np.array([np.cos(np.radians(20)), np.sin(np.radians(20)), 0.0])
    env = lobe_map(d0, ambient=1e-4)                # the ambient keeps the far side from being exactly black
    light = LightSet([d0], [lobe_map(d0).total_rgb])
    n_pos = np.array([0.7, 0.1, 0.7]) / np.linalg.norm([0.7, 0.1, 0.7])
    n_neg = n_pos * [-1, 1, 1]
    centre = np.array(SPHERES[0][0])
    xy_pos, xy_neg = cam.project(np.array([centre + n_pos, centre + n_neg]))
    assert xy_pos[0] > xy_neg[0]                    # +x is on the image's right
    a = R.render_envmap(env, cam, spp=64)
    b = R.render_lights(light, cam, spp=4)
    for img in (a, b):
        assert patch(img, xy_pos).mean() > 10 * patch(img, xy_neg).mean()
    # the lobe is narrow (~6 degrees): its irradiance is nearly that of one light of the map's total
    np.testing.assert_allclose(patch(a, xy_pos), patch(b, xy_pos), rtol=0.03)
    # the light's render is the analytic albedo / pi * cos * E at the pixel's centre ray (camera conventions)
    i, j = int(xy_pos[1]), int(xy_pos[0])
    o, d = pixel_ray(cam, i, j)
    oc = o - centre
    t = -(oc @ d) - np.sqrt((oc @ d) ** 2 - (oc @ oc - 1.0))
    normal = o + t * d - centre
    analytic = ALBEDO / np.pi * (normal @ d0) * light.rgb[0]
    np.testing.assert_allclose(b[i, j], analytic, rtol=0.01)


def test_light_direction_flip_on_the_plane(mi):
    """A light towards +x lights a plane, one towards -y does not: Mitsuba gets -direction."""
    up = R.render_lights(LightSet([[0, 1, 0]], [[1, 1, 1]]), PLANE_CAM, spp=1, scene="plane")
    down = R.render_lights(LightSet([[0, -1, 0]], [[1, 1, 1]]), PLANE_CAM, spp=1, scene="plane")
    assert up.min() > 0.25 and down.max() == 0


def test_project_and_mask_agree(mi):
    cov = R.geometry_coverage(SMALL_CAM)
    assert cov.shape == (48, 64)
    x, y = SMALL_CAM.project(np.array(SPHERES[0][0]))
    assert cov[int(y), int(x)] == 1.0
    x, y = SMALL_CAM.project(np.array([0.0, 2.5 + 1000 * np.tan(np.radians(2)), 6.5 - 1000]))   # 2 deg up: sky
    assert 0 <= x < 64 and 0 <= y < 48 and cov[int(y), int(x)] == 0.0
    mask = R.geometry_mask(SMALL_CAM)
    assert mask.dtype == bool and 0.5 < mask.mean() < 1.0


def test_background_shows_the_map_on_missed_pixels(mi):
    env = lobe_map([0.0, 1.0, 0.0], height=32, kappa=2.0)       # bright towards the zenith, dimmer at the horizon
    light = LightSet([[0, 1, 0]], [[1, 1, 1]])
    plain = R.render_lights(light, SMALL_CAM, spp=4)
    shown = R.render_lights(light, SMALL_CAM, spp=4, envmap=env)
    cov = R.geometry_coverage(SMALL_CAM, spp=4)
    sky = cov == 0
    assert sky.any()
    assert np.all(plain[sky] == 0) and np.all(shown[sky] > 0)
    np.testing.assert_allclose(shown[cov == 1], plain[cov == 1])
    reference = R.render_envmap(env, SMALL_CAM, spp=4)
    np.testing.assert_allclose(shown[sky], reference[sky], rtol=1e-3)


# ------------------------------------------------------------------------------------------- bench
def test_bench_render_errors_and_png(mi, tmp_path):
    import cv2

    d0 = np.array([0.6, 0.7, 0.3]) / np.linalg.norm([0.6, 0.7, 0.3])
    env = lobe_map(d0, height=32, kappa=20.0, ambient=0.002)
    good = LightSet([d0], [env.total_rgb])
    bad = LightSet([d0 * [-1, 1, -1]], [env.total_rgb])
    cam = R.Camera(width=40, height=30)
    out = tmp_path / "bench.png"
    info = {}
    errors = R.bench_render(env, {"good": good, "bad": bad}, out_png=out, spp=32, light_spp=4, camera=cam,
                            info=info)
    assert set(errors) == {"good", "bad"}
    assert all(np.isfinite(e) and e >= 0 for e in errors.values())
    assert errors["good"] < errors["bad"]
    assert 0 <= info["reference_noise"] < 0.1 and info["mask_pixels"] > 0
    assert set(info["seconds"]) == {"reference", "good", "bad"}
    img = cv2.imread(str(out))
    assert img is not None and img.shape == (30 + 18, 3 * 40 + 2 * 2, 3)
    assert img[18:, :40].max() > 100                       # the reference panel is not black


def test_reference_noise_is_small_for_a_smooth_map(mi):
    env = lobe_map([0.3, 0.9, 0.3], height=32, kappa=3.0, ambient=0.1)
    noise = R.reference_noise(env, R.Camera(width=40, height=30), spp=256)
    assert 0 < noise < 0.02


# ------------------------------------------------------------------------------------------- no Mitsuba needed
def test_image_error():
    ref = np.ones((4, 5, 3))
    assert image_error(ref, ref) == 0.0
    assert image_error(1.1 * ref, ref) == pytest.approx(0.1)
    mask = np.zeros((4, 5), bool)
    mask[0, 0] = True
    test = ref.copy()
    test[1:] = 7.0                      # outside the mask: ignored
    assert image_error(test, ref, mask) == 0.0
    test = ref * [1.0, 1.0, 2.0]        # blue differs: RGB sees it fully, luminance weighs it by 0.0722
    assert image_error(test, ref) == pytest.approx(1 / np.sqrt(3))
    assert image_error(test, ref, luminance=True) == pytest.approx(0.0722)
    assert image_error(ref, np.zeros_like(ref)) == float("inf")
    with pytest.raises(EnvlightsError):
        image_error(ref, ref[:, :4])


def test_tonemap():
    out = to_uint8(tonemap(np.array([[[0.0, 0.5, 2.0]]]), 1.0, curve="clip"))
    assert out.dtype == np.uint8 and out.tolist() == [[[0, 188, 255]]]


def test_camera_checks():
    R.Camera().check()
    for bad in (dict(origin=(0, 0, 0), target=(0, 0, 0)), dict(up=(0, 0, 0)), dict(fov=180.0),
                dict(origin=(0, 5, 0), target=(0, 0, 0)), dict(width=0), dict(height=2.5)):
        with pytest.raises(EnvlightsError):
            R.Camera(**bad).check()


def test_clear_error_without_mitsuba(monkeypatch):
    monkeypatch.setitem(sys.modules, "mitsuba", None)        # makes `import mitsuba` fail
    assert R.have_mitsuba() is False
    env = EnvMap(np.ones((8, 16, 3), np.float32))
    light = LightSet([[0, 1, 0]], [[1, 1, 1]])
    for call in (lambda: R.render_envmap(env), lambda: R.render_lights(light), lambda: R.geometry_mask(),
                 lambda: R.bench_render(env, {"x": light})):
        with pytest.raises(EnvlightsError, match=r"reference renders need Mitsuba 3: pip install 'envlights\[reference\]'"):
            call()


@pytest.mark.parametrize("ci", ["true", "1", "", "false"])
def test_missing_mitsuba_fails_with_the_install_line_ci_or_not(monkeypatch, ci):
    monkeypatch.setitem(sys.modules, "mitsuba", None)
    monkeypatch.setenv("CI", ci)
    with pytest.raises(pytest.fail.Exception, match=r"reference renders need Mitsuba 3: pip install 'envlights\[reference\]'"):
        require_mitsuba()
    assert NEED_MITSUBA == "reference renders need Mitsuba 3: pip install 'envlights[reference]'"
