"""Pictures for looking at: the one exposure (EV from the map's median luminance) and the ACES filmic tone curve
(envlights.colour), used alike by render, composite and their MP4s."""
import numpy as np
import pytest

from envlights import EnvMap
from envlights.colour import MID_GREY, aces_filmic, default_exposure, tonemap, weighted_median

from gl_helpers import require_gl


def test_aces_curve_is_narkowicz_fit_clamped_and_monotone():
    x = np.concatenate([[0.0], np.geomspace(1e-4, 1e3, 400)])
    f = aces_filmic(x)
    assert f[0] == 0.0 and np.all(np.diff(f) >= 0) and f.max() == 1.0 and f.min() >= 0.0
    # the fit's value at 1 (2.54 / 3.16) and its asymptote 2.51 / 2.43 > 1, hence the clamp
    assert aces_filmic(1.0) == pytest.approx(2.54 / 3.16, rel=1e-15)
    assert aces_filmic(-3.0) == 0.0
    # tonemap('aces') = sRGB OETF of the curve of the exposed value
    v = tonemap([[0.09, 0.09, 0.09]], exposure=2.0, curve="aces")[0, 0]
    a = aces_filmic(0.18)
    assert v == pytest.approx(1.055 * a ** (1 / 2.4) - 0.055, rel=1e-12)


def test_default_exposure_is_log2_of_mid_grey_over_the_solid_angle_weighted_median():
    assert default_exposure(np.full((8, 16, 3), 2.0)) == pytest.approx(np.log2(MID_GREY / 2.0), abs=1e-12)
    # two polar caps of 5 rows each at 10 over a band of 6 rows at 1: most pixels (10 of 16 rows) are bright, but
    # the caps hold 2 (1 - cos(5 pi / 16)) / 2 = 0.44 of the sphere, so the median by solid angle is 1
    h = 16
    rgb = np.ones((h, 2 * h, 3))
    rgb[:5], rgb[-5:] = 10.0, 10.0
    assert np.median(rgb[..., 1]) == 10.0 and 1.0 - np.cos(5 * np.pi / 16) < 0.5
    assert default_exposure(rgb) == pytest.approx(np.log2(MID_GREY / 1.0), abs=1e-12)
    rgb[5], rgb[-6] = 10.0, 10.0                      # 6 rows a cap: 1 - cos(6 pi / 16) = 0.62 > 0.5
    assert default_exposure(rgb) == pytest.approx(np.log2(MID_GREY / 10.0), abs=1e-12)
    # an EnvMap gives the same as its lat-long array (its own solid angles)
    rng = np.random.default_rng(3)
    img = rng.lognormal(0.0, 2.0, (12, 24, 3)).astype(np.float32)
    assert default_exposure(EnvMap(img)) == pytest.approx(default_exposure(img), abs=1e-6)
    # a mostly black map: the median of the lit part; an all-black one: 0
    dark = np.zeros((8, 16, 3))
    dark[3, 2] = 0.36
    assert default_exposure(dark) == pytest.approx(-1.0, abs=1e-12)
    assert default_exposure(np.zeros((8, 16, 3))) == 0.0


def test_white_point_is_where_the_picture_reaches_255():
    from envlights.colour import to_uint8, white_point

    x = white_point()
    assert to_uint8(tonemap([[x * (1 - 1e-9)] * 3], 1.0, curve="aces")).max() == 254
    assert to_uint8(tonemap([[x * (1 + 1e-9)] * 3], 1.0, curve="aces")).min() == 255


def test_white_exposure_is_that_of_the_brightest_white_surface():
    """A uniform map L: every normal gets E = pi L, a white surface shows L: EV = log2(x_w / L); a black map has no
    limit; the default never exceeds log2(0.18 / Y_med)."""
    from envlights.colour import median_exposure, white_exposure, white_point

    # the pixel sums are a midpoint rule: at 64 x 128 within ~0.03 % of pi L (2e-3 stops = 0.14 %)
    assert white_exposure(np.full((64, 128, 3), 0.5)) == pytest.approx(np.log2(white_point() / 0.5), abs=2e-3)
    assert white_exposure(np.zeros((8, 16, 3))) == np.inf
    rng = np.random.default_rng(5)
    img = rng.lognormal(0.0, 3.0, (32, 64, 3))
    assert default_exposure(img) == min(median_exposure(img), white_exposure(img))


@pytest.mark.parametrize("case", ["uniform", "one pixel", "sun and sky", "lognormal", "two suns", "black half"])
def test_largest_irradiance_bounded_by_cells_is_the_maximum_over_every_normal(case):
    """The white exposure's ``max_n E(n)`` evaluates only the cells of normals whose bound can reach the largest
    value: it equals the maximum over all 1024 normals (float64, every normal), to float32 rounding, on maps where
    every cell is close (uniform), one direction dominates (a single pixel 1e5 x the rest), and in between."""
    from envlights.colour import _fibonacci, _largest_irradiance, _power_and_directions

    rng = np.random.default_rng(11)
    img = np.full((64, 128, 3), 0.2)
    if case == "one pixel":
        img[20, 37] = 2e4
    elif case == "sun and sky":
        img[10:13, 90:93] = 5e3 * np.array([1.0, 0.9, 0.7])
    elif case == "lognormal":
        img = rng.lognormal(0.0, 2.0, img.shape)
    elif case == "two suns":
        img[8, 10], img[50, 80] = [1e3, 1e3, 10.0], [10.0, 10.0, 1.2e3]           # the largest channel differs
    elif case == "black half":
        img[:, 64:] = 0.0
    power, dirs = _power_and_directions(img)
    normals = _fibonacci(1024)
    every = (np.maximum(normals @ dirs.T, 0.0) @ np.maximum(power, 0.0)).max()
    assert _largest_irradiance(normals, dirs, np.maximum(power, 0.0)) == pytest.approx(every, rel=1e-5)


@pytest.mark.parametrize("name", ["city", "forest", "studio"])
def test_default_exposure_clips_no_white_object_on_any_shipped_map(name):
    """The demo scene, every surface of albedo 0.9 (a white paper), under 72 + 5000 lights of each shipped map and
    tone-mapped at the map's default EV: no object or floor pixel is white-clipped (the brightest white surface
    sits at the white point; 0.9 leaves room for the lights' approximation of the map, ~1 %). The studio map
    (a few lamps over black: EV log2(0.18 / Y_med) = +5.4) clipped two thirds of them at the median's EV."""
    gl = require_gl()
    from envlights.colour import median_exposure, to_uint8
    from envlights.lights import strong_weak
    from envlights.maps import shipped_maps
    from envlights.render import Camera

    env = EnvMap.from_file([p for p in shipped_maps() if p.stem == name][0])
    r = gl.Renderer(gl.builtin_scene("spheres", albedo=0.9), Camera(width=96, height=54), weak_shadows="none")
    r.set_envmap(env)
    r.set_lights(strong_weak(env, 72, 5000))
    img = r.render()
    geometry = r.ids > 0
    r.release()
    clipped = (to_uint8(tonemap(img, 2.0 ** default_exposure(env), curve="aces")) == 255).any(-1)
    assert not clipped[geometry].any(), clipped[geometry].mean()
    if name == "studio":
        at_median = (to_uint8(tonemap(img, 2.0 ** median_exposure(env), curve="aces")) == 255).any(-1)
        assert at_median[geometry].mean() > 0.5


def test_weighted_median_counts_weights_not_samples():
    assert weighted_median([1.0, 2.0, 3.0], [1.0, 1.0, 1.0]) == 2.0
    assert weighted_median([1.0, 2.0, 3.0], [0.1, 0.1, 5.0]) == 3.0
    assert weighted_median([1.0, np.nan, 3.0], [3.0, 9.0, 1.0]) == 1.0
    assert np.isnan(weighted_median([], []))


def _ball(tmp_path):
    import trimesh
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=2, radius=0.5).apply_translation((0, 0.5, 0)).export(path)
    return path


def test_plate_render_and_composite_share_one_exposure(tmp_path):
    """The composite PNG shows the plate's untouched pixels exactly as the plate tone-mapped at the map's EV, and a
    bright patch added to the plate changes no other pixel (no per-image auto exposure)."""
    require_gl()
    import cv2

    from envlights.cli import main
    from envlights.io import write_exr

    rng = np.random.default_rng(5)
    env_rgb = rng.uniform(0.2, 3.0, (16, 32, 3)).astype(np.float32)
    env = tmp_path / "env.exr"
    write_exr(env, env_rgb)
    plate_rgb = rng.uniform(0.0, 2.0, (24, 32, 3)).astype(np.float32)
    ev = default_exposure(env_rgb)
    expected = np.round(tonemap(plate_rgb, exposure=2.0 ** ev, curve="aces") * 255).astype(np.uint8)
    outs = []
    for k, patch in enumerate((0.0, 500.0)):
        p = plate_rgb.copy()
        p[0:3, 0:3] += patch                        # a sun in the plate's corner, away from the object
        plate = tmp_path / f"plate{k}.exr"
        write_exr(plate, p)
        out = tmp_path / f"comp{k}.png"
        assert main(["composite", "--background", str(plate), "--env", str(env), "-n", "8", "--mesh",
                     str(_ball(tmp_path)), "--camera-origin", "0,1.5,3", "--camera-target", "0,0.3,0",
                     "-o", str(out)]) == 0
        outs.append(cv2.imread(str(out))[..., ::-1])
    same = np.all(outs[0] == expected, axis=-1)
    assert same.mean() > 0.3 and (~same).sum() > 20    # the object and its shadow changed pixels, the rest is the plate
    # the plate's region: equal in both composites, and equal to the plate at the same EV
    region = same.copy()
    region[0:3, 0:3] = False
    np.testing.assert_array_equal(outs[1][region], expected[region])
    # a render of the map at the same default EV: its background pixels are the map at 2**EV as well
    png = tmp_path / "render.png"
    assert main(["render", "--env", str(env), "-n", "8", "--scene", "plane", "--size", "16x12", "-o",
                 str(png)]) == 0
    exr = tmp_path / "render.exr"
    assert main(["render", "--env", str(env), "-n", "8", "--scene", "plane", "--size", "16x12", "-o",
                 str(exr)]) == 0
    from envlights.io import read_hdr
    lin = read_hdr(exr)
    want = np.round(tonemap(lin, exposure=2.0 ** ev, curve="aces") * 255).astype(np.uint8)
    np.testing.assert_array_equal(cv2.imread(str(png))[..., ::-1], want)
    assert main(["render", "--env", str(env), "-n", "8", "--scene", "plane", "--size", "16x12", "--exposure", "1",
                 "-o", str(png)]) == 0
    want = np.round(tonemap(lin, exposure=2.0, curve="aces") * 255).astype(np.uint8)
    np.testing.assert_array_equal(cv2.imread(str(png))[..., ::-1], want)


# ------------------------------------------------------------------------------------------------ the background
def _background(gl, rgb, cam):
    r = gl.Renderer([], cam)
    r.set_envmap(EnvMap(np.asarray(rgb, np.float32)))
    r.set_lights(_no_lights())
    img = r.render()
    assert np.all(r.ids == 0)
    r.release()
    return img


def _no_lights():
    from envlights import LightSet
    return LightSet(np.zeros((0, 3)), np.zeros((0, 3)))


def _texel_directions(h, w):
    return EnvMap(np.ones((h, w, 3), np.float32)).directions


@pytest.mark.parametrize("view", ["seam", "north", "south", "side"])
def test_background_of_a_smooth_map_is_within_the_bilinear_bound_at_seam_and_poles(view):
    """A map g(d) = a + b.d sampled at its texel centres: the background in every pixel direction is within the
    bilinear interpolation bound ``|b| ((h_theta^2 + h_phi^2) / 8 + (h_theta / 2)^3)`` of g (second derivatives of g
    in (theta, phi) are at most |b|; the polar half-rows blend to the row mean, off by at most |b| h_theta^2 / 8 and
    |b| (h_theta / 2)^3), plus 1e-4 of float32 direction rounding. A texel-nearest lookup is off by up to
    |b| h / 2 ~ 10 x that, a pole clamped to the first row by |b| h_theta / 2."""
    gl = require_gl()
    from envlights.render import Camera
    from gl_helpers import camera_rays

    h, w = 16, 32
    a, b = 1.0, np.array([0.3, -0.4, 0.3])
    g = a + _texel_directions(h, w) @ b
    rgb = np.repeat(g[..., None], 3, axis=-1)
    targets = {"seam": ((0, 0, -1), (0, 1, 0)), "north": ((0.05, 1, 0.02), (0, 0, -1)),
               "south": ((0.02, -1, 0.05), (0, 0, -1)), "side": ((1, 0.3, 0.2), (0, 1, 0))}
    target, up = targets[view]
    cam = Camera(origin=(0, 0, 0), target=target, up=up, fov=100.0, width=40, height=30)
    img = _background(gl, rgb, cam)
    d = camera_rays(cam)
    exact = a + d @ b
    ht, hp = np.pi / h, 2 * np.pi / w
    bound = np.linalg.norm(b) * ((ht ** 2 + hp ** 2) / 8 + (ht / 2) ** 3) + 1e-4
    err = np.abs(img[..., 1] - exact)
    assert err.max() <= bound, (err.max(), bound)
    assert np.ptp(exact) > 20 * bound          # the view spans a real gradient
    np.testing.assert_allclose(img[..., 0], img[..., 2], atol=1e-6)


def test_a_feature_across_the_seam_renders_as_the_same_feature_away_from_it():
    """A bright blob at -z straddles the lat-long seam (u = 0 = 1). Rolling the map by half its width puts the blob
    at +z, mid-map; a camera turned by 180 degrees sees the same picture (up to float32 direction rounding)."""
    gl = require_gl()
    from envlights.render import Camera

    h, w = 16, 32
    d = _texel_directions(h, w)
    blob = 1.0 + 5.0 * np.exp(-np.sum((d - [0, 0.1, -1]) ** 2, axis=-1) / (2 * 0.35 ** 2))
    rgb = np.stack([blob, 0.5 * blob, np.ones_like(blob)], axis=-1)
    assert rgb[:, 0, 0].max() > 4 and rgb[:, -1, 0].max() > 4          # the blob is on both sides of the seam
    cams = [Camera(origin=(0, 0, 0), target=(0, 0.1, -1), fov=80.0, width=40, height=30),
            Camera(origin=(0, 0, 0), target=(0, 0.1, 1), fov=80.0, width=40, height=30)]
    across = _background(gl, rgb, cams[0])
    mid = _background(gl, np.roll(rgb, w // 2, axis=1), cams[1])
    # slope of the interpolant <= 5 per texel step over 0.2 rad; float32 directions ~1e-6 rad
    np.testing.assert_allclose(across, mid, rtol=0, atol=1e-3)


def test_a_map_finer_than_the_pixels_is_box_filtered_not_aliased():
    """A texel checkerboard of 0 and 2 (mean 1) seen with pixels of more than two texels: the trilinear lookup
    reads the 2 x 2 means (all exactly 1), where a level-0 lookup would show 0 .. 2."""
    gl = require_gl()
    from envlights.render import Camera

    h, w = 64, 128
    i, j = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    rgb = np.repeat((2.0 * ((i + j) % 2))[..., None], 3, axis=-1)
    cam = Camera(origin=(0, 0, 0), target=(1, 0.2, -0.5), fov=90.0, width=8, height=6)
    # pixel angle 2 tan(45 deg) / 8 x cos(ray, axis) >= 0.25 x 0.6 = 0.15 rad > 2 texels (2 x pi / 64 = 0.098)
    img = _background(gl, rgb, cam)
    np.testing.assert_allclose(img, 1.0, atol=1e-5)


# ------------------------------------------------------------------------------------------------ weak lights' shadows
def test_soft_weak_shadows_have_no_cell_borders_on_the_ground():
    """72 strong + 5000 weak lights of the shipped city map against Mitsuba's render of the map (96 x 54): with each
    weak light borrowing its nearest strong light's hard shadow ('nearest') the ground shows edges Mitsuba's render
    lacks (the strong lights' cell borders) and the error is 4 x that of 216 shadowed lights; with 'soft' there is
    no such edge and the error is at most the 216 shadowed lights' (0.3 % above it while the strong lights' own
    shadows were hard; with the penumbra of their solid angle 0.8 % below it, bench at 128 spp)."""
    require_gl()
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        pytest.fail("this comparison needs Mitsuba 3: pip install 'envlights[reference]'")
    from envlights.bench import gl_weak_shadows
    from envlights.maps import shipped_maps
    from envlights.render import Camera

    city = [p for p in shipped_maps() if p.stem == "city"][0]
    res = gl_weak_shadows(EnvMap.from_file(city), Camera(width=96, height=54), spp=64)
    rows = {r["case"].split()[-1]: r for r in res["rows"]}
    shadowed, nearest, soft = rows["shadowed"], rows["nearest"], rows["soft"]
    assert res["ground_pixels"] > 1500
    assert nearest["ground_edges"] > 0                  # the measure sees the borders
    assert soft["ground_edges"] == 0
    assert nearest["error"] > 2 * shadowed["error"]
    assert soft["error"] <= shadowed["error"], (soft["error"], shadowed["error"])


def _disk_visibility(points, d, radius, samples=576):
    """Analytic visibility of a uniform disk light (the directions within ``radius`` rad of ``d``) past the
    'spheres' from ``points`` (..., 3): the share of ``samples`` directions of the cap, each the centre of an equal
    solid angle (golden-angle spiral), whose ray misses every sphere."""
    from envlights.render._mitsuba import SPHERES

    t = np.cross(d, [0.0, 0.0, 1.0])
    t /= np.linalg.norm(t)
    b = np.cross(d, t)
    k = np.arange(samples)
    cos_r = 1.0 - (k + 0.5) / samples * (1.0 - np.cos(radius))
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    sin_r = np.sqrt(1.0 - cos_r ** 2)
    dirs = cos_r[:, None] * d + sin_r[:, None] * (np.cos(phi)[:, None] * t + np.sin(phi)[:, None] * b)
    vis = np.zeros(points.shape[:-1])
    for s in dirs:
        free = np.ones(points.shape[:-1], bool)
        for c, r in SPHERES:
            v = np.asarray(c) - points
            along = np.maximum(v @ s, 0.0)
            free &= np.linalg.norm(v - along[..., None] * s, axis=-1) >= r
        vis += free
    return vis / samples


@pytest.mark.parametrize("radius_deg", [4.0, 8.0])
def test_soft_shadows_give_a_strong_light_the_penumbra_of_its_solid_angle(radius_deg):
    """With soft weak shadows a strong light's own shadow is that of the disk of its solid angle (a sun's penumbra,
    widening with the distance from the occluder; its lack left 390 ground pixels at 640 x 360 with an edge
    Mitsuba's render lacks). One light of solid angle 2 pi (1 - cos r) over the spheres: on the floor's penumbra
    (the disk light's analytic visibility in (0.05, 0.95)) the rendered visibility is at least twice as close to
    the disk's as the hard shadow-mapped one ('nearest', the same light as a point)."""
    gl = require_gl()
    import cv2

    from envlights import LightSet
    from gl_helpers import ALBEDO, SPHERES_CAM, camera_rays, grey_map

    d = np.array([0.5, 0.6, 0.35]) / np.linalg.norm([0.5, 0.6, 0.35])
    r = np.radians(radius_deg)
    # the strong light and a powerless weak one (soft shadows are the weak lights' option)
    lights = LightSet(np.vstack([d, d]), np.array([[2.0, 2.0, 2.0], [0.0, 0.0, 0.0]]),
                      np.array([2 * np.pi * (1 - np.cos(r)), 0.0]))
    cam = SPHERES_CAM
    o = np.asarray(cam.origin, float)
    rays = camera_rays(cam)
    p = o + (-o[1] / np.where(rays[..., 1] < 0, rays[..., 1], -1))[..., None] * rays
    true = _disk_visibility(p, d, r)
    err = {}
    for mode in ("soft", "nearest"):
        ren = gl.Renderer(gl.builtin_scene("spheres"), cam, weak_shadows=mode, shadow_size=256)
        ren.set_envmap(grey_map())
        ren.set_lights(lights, strong=1)
        vis = ren.render()[..., 1] / (ALBEDO / np.pi * 2.0 * d[1])     # the plane's unshadowed radiance
        plane = cv2.erode((ren.ids == 1).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        ren.release()
        penumbra = plane & (rays[..., 1] < 0) & (true > 0.05) & (true < 0.95)
        assert penumbra.sum() > 20
        err[mode] = float(np.abs(vis - true)[penumbra].mean())
    assert err["soft"] < 0.5 * err["nearest"], err


# ------------------------------------------------------------------------------------------------ silhouettes
@pytest.mark.parametrize("bias, specks, mode", [(None, False, "nearest"), (None, False, "soft"),
                                               ((0.0, 0.0), True, "nearest")])
def test_no_dark_specks_on_the_silhouettes_of_the_demo_scene(bias, specks, mode):
    """The demo scene (the built-in spheres, 216 lights of the shipped city map, every one with a shadow map; and
    72 + 5000 lights with soft weak shadows, the render command's default), 160 x 120, one sample a pixel: no
    pixel of a sphere's silhouette is darker than both its neighbours along the silhouette
    (:func:`envlights.bench.silhouette_specks`, the rendered luminance itself). With no shadow bias the count
    sees the acne (10-23 at reach 1-4). Neighbours taken as the plain next outline pixels instead count 78
    'specks' in the correct render (19 even at a 20 % drop): the staircase's different insets into the dark rim."""
    require_gl()
    from envlights import generate_lights
    from envlights.bench import demo_specks
    from envlights.maps import shipped_maps
    from envlights.render import Camera

    env = EnvMap.from_file([p for p in shipped_maps() if p.stem == "city"][0])
    if mode == "soft":
        from envlights.lights import strong_weak
        lights = strong_weak(env, 72, 5000)
    else:
        lights = generate_lights(env, 216)
    options = {"weak_shadows": mode} if bias is None else {"bias": bias}
    count = demo_specks(env, lights, Camera(width=160, height=120), **options)
    assert (count > 0) == specks, count


def test_shadow_catcher_ratio_is_clamped_to_0_1_and_scales_the_plate():
    """On floor samples the composite is the plate times with / without, clamped to [0, 1]: a plate 5 x brighter
    than the local floor keeps its brightness outside the shadow and is darkened by the same fraction inside it
    (a difference would subtract the local scene's absolute shadow and leave the bright plate's shadow too light);
    a render brighter than its 'without' (not possible with direct light, forced here) is clamped to the plate."""
    require_gl()
    from envlights.render.gl import differential

    rng = np.random.default_rng(4)
    without = rng.uniform(0.5, 1.0, (8, 8, 3)).astype(np.float32)
    ratio = rng.uniform(0.0, 1.0, (8, 8, 3)).astype(np.float32)
    with_ = without * ratio
    with_[0, 0] = without[0, 0] * 3.0                  # brighter than without: ratio clamped to 1
    plate = 5.0 * rng.uniform(0.5, 1.0, (8, 8, 3)).astype(np.float32)
    ids = np.ones((8, 8), np.int32)                    # all floor
    out = differential(with_, without, plate, ids)
    expected = plate * np.clip(with_ / without, 0.0, 1.0)
    np.testing.assert_allclose(out, expected, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(out[0, 0], plate[0, 0])
    assert np.all(out <= plate + 1e-6) and np.all(out >= 0)
