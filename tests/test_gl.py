"""The real-time renderer (envlights.render.gl), headless on EGL (Mesa llvmpipe where no GPU is).

A missing GL stack FAILS these tests with what to install (no silent skip). Images are tiny so that the file runs
in well under a minute on 2 cores.
"""
import numpy as np
import pytest

from envlights import EnvMap, LightSet
from envlights.render import Camera
from envlights.render._mitsuba import SPHERES

from gl_helpers import (ALBEDO, PLANE_CAM, SPHERES_CAM, camera_rays, grey_map, one_light, ray_sphere, require_gl,
                        trace_spheres)


@pytest.fixture(scope="module")
def gl():
    return require_gl()


# ------------------------------------------------------------------------------------------------ analytic values
@pytest.mark.parametrize("elevation", [80.0, 30.0, 8.0])
def test_plane_under_one_light_renders_albedo_over_pi_times_e(gl, elevation):
    e = np.radians(elevation)
    light = one_light([np.cos(e) * 0.6, np.sin(e), np.cos(e) * 0.8])
    r = gl.Renderer(gl.builtin_scene("plane"), PLANE_CAM)
    r.set_envmap(grey_map())
    r.set_lights(light)
    img = r.render()
    assert img.shape == (24, 32, 3) and img.dtype == np.float32
    assert (r.ids > 0).all()
    expected = ALBEDO / np.pi * np.sin(e) * light.rgb[0]
    # no shadow acne even at a grazing light: every pixel is the analytic value
    np.testing.assert_allclose(img.reshape(-1, 3), np.broadcast_to(expected, (24 * 32, 3)), rtol=1e-5)
    r.release()


def test_glossy_plane_adds_the_normalised_phong_lobe_of_the_metrics(gl):
    s, ks = 20.0, 0.15
    light = one_light([0.0, 0.6, 0.8])
    plane = gl.ground_plane(half_size=50.0, albedo=0.6, glossiness=s, specular=ks)
    r = gl.Renderer([plane], PLANE_CAM)
    r.set_envmap(grey_map())
    r.set_lights(light)
    img = r.render()
    rays = camera_rays(PLANE_CAM)
    mirror = rays * [1, -1, 1]                       # reflect about +y
    expected = 0.6 / np.pi * 0.6 * light.rgb[0] + ks * light.glossy(mirror.reshape(-1, 3), s).reshape(24, 32, 3)
    np.testing.assert_allclose(img, expected, rtol=2e-4, atol=1e-6)
    r.release()


def test_a_sphere_shadow_falls_where_geometry_says_without_acne_or_peter_panning(gl):
    """Against an analytic ray caster: every plane pixel more than 2 shadow texels from the shadow boundary is
    either fully lit (the analytic value: no acne) or black (no light leaking: no peter-panning at the contact);
    lit sphere pixels match the analytic shading."""
    light = one_light([0.5, 0.6, 0.35], rgb=(2.0, 2.0, 2.0))
    cam = SPHERES_CAM
    r = gl.Renderer(gl.builtin_scene("spheres"), cam)
    r.set_envmap(grey_map())
    r.set_lights(light)
    img = r.render()
    rgb, plane, sphere, margin, cos, cos_view = trace_spheres(cam, light)
    texel = 2 * r.bounds[1] / r.shadows.tile
    # silhouettes: keep pixels whose kind agrees with the render's object ids (plane = object 1)
    plane &= r.ids == 1
    sphere &= r.ids > 1
    far = plane & (margin > 2 * texel)
    shadowed = far & (rgb[..., 0] == 0)
    lit = far & (rgb[..., 0] > 0)
    assert shadowed.sum() > 100 and lit.sum() > 1000
    assert np.abs(img[shadowed]).max() < 1e-6
    np.testing.assert_allclose(img[lit], rgb[lit], rtol=1e-4)
    # the contact point: plane pixels in the analytic shadow within a sphere radius of each contact are dark
    o = np.asarray(cam.origin, float)
    rays = camera_rays(cam)
    p = o + (-o[1] / np.where(rays[..., 1] < 0, rays[..., 1], -1))[..., None] * rays
    near_contact = np.zeros_like(plane)
    for c, rad in SPHERES:
        near_contact |= np.linalg.norm(p - [c[0], 0, c[2]], axis=-1) < 0.5 * rad
    contact = shadowed & near_contact
    assert contact.sum() > 10
    # lit sphere pixels away from the terminator and the silhouette: analytic shading (mesh ~ 1e-3 off)
    lit_sphere = sphere & (cos > 0.2) & (cos_view > 0.3) & (rgb[..., 0] > 0) & (margin > 2 * texel)
    assert lit_sphere.sum() > 200
    np.testing.assert_allclose(img[lit_sphere], rgb[lit_sphere], rtol=0.01)
    r.release()


def test_shadow_edges_are_percentage_closer_filtered(gl):
    """Hardware PCF: a shadow lookup returns the bilinear filter of the 2 x 2 nearest depth comparisons, so across
    a shadow boundary the visibility ramps from 0 to 1 over about one shadow texel instead of stepping. With
    coarse texels (shadow_size 32) and one light, the plane pixels within a quarter texel of the analytic
    boundary must mostly take intermediate values (a hard lookup gives 0 or 1 at every pixel), the ramp must
    rise with the distance into the light, and the pixels beyond 1.5 texels keep the exact lit / dark values."""
    light = one_light([0.5, 0.6, 0.35], rgb=(2.0, 2.0, 2.0))
    cam = Camera(width=192, height=144)
    r = gl.Renderer(gl.builtin_scene("spheres"), cam, shadow_size=32)
    r.set_envmap(grey_map())
    r.set_lights(light)
    img = r.render()
    rgb, plane, sphere, margin, cos, _ = trace_spheres(cam, light)
    texel = 2 * r.bounds[1] / r.shadows.tile
    plane &= r.ids == 1
    full = ALBEDO / np.pi * cos[..., None] * light.rgb[0]                 # unshadowed radiance
    vis = np.divide(img[..., 0], full[..., 0], out=np.zeros(cos.shape), where=full[..., 0] > 0)
    lit_side = rgb[..., 0] > 0
    signed = np.where(lit_side, margin, -margin) / texel                   # texels into the light (> 0) or shadow
    edge = plane & (np.abs(signed) < 0.25)
    assert edge.sum() > 50
    between = (vis[edge] > 0.02) & (vis[edge] < 0.98)
    assert between.mean() > 0.5, between.mean()                            # hard lookups: 0
    # the filtered edge rises into the light: mean visibility per band of signed distance, increasing
    bands = [plane & (signed > a) & (signed <= a + 0.5) for a in (-1.5, -1.0, -0.5, 0.0, 0.5, 1.0)]
    means = [vis[b].mean() for b in bands if b.sum() > 20]
    assert len(means) >= 5 and np.all(np.diff(means) > 0), means
    far = plane & (np.abs(signed) > 1.5 + 2.0)    # beyond the ramp and the bias's reach: exact values
    np.testing.assert_allclose(vis[far & lit_side], 1.0, rtol=1e-4)
    assert np.abs(vis[far & ~lit_side]).max() < 1e-6
    r.release()


def test_background_is_the_maps_bilinear_lookup_in_each_pixel_direction(gl):
    """The background pixels equal the numpy reference of the lookup (render/gl/_background.py: bilinear, seam
    wrapped, poles blended), float32 direction rounding aside; at a map texel's centre that is the texel."""
    from envlights.render.gl import lookup_bilinear

    rng = np.random.default_rng(3)
    env = EnvMap(rng.uniform(0.1, 5.0, (16, 32, 3)).astype(np.float32), name="noise")
    cam = Camera(origin=(0.0, 2.5, 6.5), target=(0.5, 3.0, 3.0), fov=100.0, width=48, height=36)
    r = gl.Renderer(gl.builtin_scene("spheres"), cam)
    r.set_envmap(env)
    r.set_lights(one_light([0, 1, 0]))
    img = r.render()
    bg = r.ids == 0
    assert bg.mean() > 0.5
    d = camera_rays(cam)
    expected = lookup_bilinear(env.rgb, d)
    # a float32 direction is off by ~1e-7 rad, the texel ~0.2 rad: 1e-5 of a texel step of at most 4.9
    np.testing.assert_allclose(img[bg], expected[bg], rtol=0, atol=1e-4)
    centres = env.directions[[3, 8, 12], [0, 17, 31]]
    np.testing.assert_allclose(lookup_bilinear(env.rgb, centres), env.rgb[[3, 8, 12], [0, 17, 31]], atol=1e-6)
    r.release()


# ------------------------------------------------------------------------------------------------ weak lights, updates
def test_weak_lights_tables_give_the_irradiance_of_the_light_set(gl):
    """A lone sphere under 3000 unshadowed (weak) lights: the table lookup is sum_j max(0, n.d_j) rgb_j."""
    rng = np.random.default_rng(0)
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lights = LightSet(d, rng.uniform(0, 1e-3, (3000, 3)) * (1.5 + d[:, 1:2]))
    cam = Camera(origin=(0.0, 1.0, 4.0), target=(0.0, 1.0, 0.0), fov=40, width=48, height=36)
    r = gl.Renderer([gl.sphere_object((0.0, 1.0, 0.0), 1.0)], cam)
    r.set_envmap(grey_map())
    r.set_lights(lights, strong=0)
    img = r.render()
    assert r.weak.count == 3000 and len(r._strong_dirs) == 0
    rays = camera_rays(cam)
    t = ray_sphere(np.asarray(cam.origin), rays, np.array([0.0, 1.0, 0.0]), 1.0)
    inner = np.isfinite(t) & (r.ids == 1)
    p = np.asarray(cam.origin) + np.where(np.isfinite(t), t, 0)[..., None] * rays
    n = p - [0.0, 1.0, 0.0]
    view_cos = -np.einsum("ijk,ijk->ij", n, rays)
    inner &= view_cos > 0.3
    expected = ALBEDO / np.pi * lights.irradiance(n[inner])
    np.testing.assert_allclose(img[inner], expected, rtol=0.01)
    r.release()


def test_only_the_lights_that_moved_get_new_shadow_maps(gl):
    env = grey_map()
    rng = np.random.default_rng(1)
    d = rng.normal(size=(40, 3)) * [1, 0.3, 1] + [0, 1.2, 0]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lights = LightSet(d, np.full((40, 3), 0.05))
    r = gl.Renderer(gl.builtin_scene("spheres"), SPHERES_CAM)
    r.set_envmap(env)
    r.set_lights(lights)
    r.render()
    assert r.times.shadow_maps_drawn == 40
    brighter = LightSet(d, np.full((40, 3), 0.08))           # a changing map: same directions, new rgb
    r.set_lights(brighter)
    again = r.render()
    assert r.times.shadow_maps_drawn == 0
    moved = d.copy()
    moved[[3, 17]] = d[[17, 3]][:, [2, 1, 0]]
    r.set_lights(LightSet(moved, brighter.rgb))
    partial = r.render()
    assert r.times.shadow_maps_drawn == 2
    fresh = gl.Renderer(gl.builtin_scene("spheres"), SPHERES_CAM)
    fresh.set_envmap(env)
    fresh.set_lights(LightSet(moved, brighter.rgb))
    np.testing.assert_allclose(partial, fresh.render(), rtol=1e-5, atol=1e-7)
    assert np.abs(partial - again).max() > 1e-3
    r.release()
    fresh.release()


def test_matches_mitsuba_rendering_the_same_lights(gl):
    """The 'spheres' scene under 6 lights (two below the horizon, two grazing): the GL render against Mitsuba's
    render of the same directional lights, relative RMS over the geometry pixels (shadows on the whole plane)."""
    try:
        from envlights.render import geometry_mask, render_lights
        import mitsuba  # noqa: F401
    except ImportError:
        pytest.fail("this comparison needs Mitsuba 3: pip install 'envlights[reference]'")
    from envlights.metrics import image_error

    d = np.array([[0.4, 0.8, 0.3], [-0.7, 0.3, 0.2], [0.1, 0.05, -0.9], [0.9, 0.12, 0.1], [0.2, -0.5, 0.5],
                  [-0.3, -0.1, -0.8]])
    lights = LightSet(d / np.linalg.norm(d, axis=1, keepdims=True), [[1.0, 0.8, 0.6], [0.5, 0.5, 0.7],
                                                                     [0.3, 0.3, 0.3], [0.6, 0.4, 0.2],
                                                                     [1.0, 1.0, 1.0], [0.5, 0.5, 0.5]])
    cam = Camera(width=80, height=60)
    ref = render_lights(lights, cam, spp=16)
    r = gl.Renderer(gl.builtin_scene("spheres"), cam, supersample=4, shadow_size=256)
    r.set_envmap(grey_map())
    r.set_lights(lights)
    err = image_error(r.render(), ref, geometry_mask(cam))
    # measured 0.0073 (Mesa llvmpipe, Mitsuba 3.9 at 16 spp; hard shadow lookups: 0.0084, which
    # test_shadow_edges_are_percentage_closer_filtered catches). The bound is 1.5x the measurement: the margin is for
    # another rasteriser's sub-pixel coverage of the silhouettes and shadow edges and another Mitsuba version's
    # sample pattern (its seed is fixed, so one version renders the same reference every run).
    assert err < 1.5 * 0.0073, err
    r.release()


def test_pass_culling_never_drops_a_pixel_a_light_of_the_pass_could_light(gl):
    """The depth test of a light pass rejects a normal only if every light of the pass is behind it."""
    from envlights.render.gl._shaders import chunk_culling, key

    rng = np.random.default_rng(4)
    normals = rng.normal(size=(4000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    for centre in (-0.9, -0.4, -0.05, 0.0, 0.3, 0.8):
        d = rng.normal(size=(16, 3)) * [1, 0.05, 1] + [0, centre, 0]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        func, depth = chunk_culling(d[:, 1])
        stored = key(normals[:, 1])
        passes = depth > stored if func == ">" else depth < stored
        lit = (normals @ d.T > 0).any(axis=1)
        assert not np.any(lit & ~passes)
        if d[:, 1].max() < -0.2:                           # lights below: the floor's normal (+y) is culled
            assert not (depth > key(1.0))
        assert (func == ">") or depth > key(-1.0) - 1e-3 and depth < key(1.0)
    assert chunk_culling([0.5, 0.6])[1] > 0.0                  # the background (key 0) fails "<"


def test_glossy_sphere_under_weak_lights_matches_the_light_sets_phong_lobe(gl):
    rng = np.random.default_rng(5)
    d = rng.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lights = LightSet(d, rng.uniform(0, 1e-3, (2000, 3)) * (1.2 + d[:, :1]))
    cam = Camera(origin=(0.0, 1.0, 4.0), target=(0.0, 1.0, 0.0), fov=40, width=48, height=36)
    s, ks = 8.0, 0.2
    r = gl.Renderer([gl.sphere_object((0.0, 1.0, 0.0), 1.0, albedo=0.5, glossiness=s, specular=ks)], cam,
                    weak_res=64)
    r.set_envmap(grey_map())
    r.set_lights(lights, strong=0)
    img = r.render()
    rays = camera_rays(cam)
    t = ray_sphere(np.asarray(cam.origin), rays, np.array([0.0, 1.0, 0.0]), 1.0)
    p = np.asarray(cam.origin) + np.where(np.isfinite(t), t, 0)[..., None] * rays
    n = p - [0.0, 1.0, 0.0]
    inner = np.isfinite(t) & (r.ids == 1) & (-np.einsum("ijk,ijk->ij", n, rays) > 0.3)
    nn, rr = n[inner], rays[inner]
    mirror = rr - 2 * np.einsum("ij,ij->i", rr, nn)[:, None] * nn
    expected = 0.5 / np.pi * lights.irradiance(nn) + ks * lights.glossy(mirror, s)
    np.testing.assert_allclose(img[inner], expected, rtol=0.02)
    r.release()


def test_the_looped_gpu_form_of_the_light_passes_renders_the_same(gl):
    rng = np.random.default_rng(6)
    d = rng.normal(size=(40, 3)) + [0, 0.8, 0]
    lights = LightSet(d / np.linalg.norm(d, axis=1, keepdims=True), rng.uniform(0, 0.1, (40, 3)))
    images = []
    for unroll in (True, False):
        r = gl.Renderer(gl.builtin_scene("spheres", glossiness=12.0, specular=0.1), SPHERES_CAM, unroll=unroll)
        r.set_envmap(grey_map())
        r.set_lights(lights)
        images.append(r.render())
        r.release()
    np.testing.assert_allclose(images[0], images[1], rtol=1e-5, atol=1e-7)


def _bunch(axis, seed, count=300, spread_deg=2.0):
    """One light on ``axis`` and ``count`` around it (Gaussian tangent jitter of ``spread_deg``), equal powers
    summing to 2: the strong light first."""
    rng = np.random.default_rng(seed)
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    jitter = rng.normal(size=(count, 3)) * np.radians(spread_deg)
    d = np.vstack([axis, axis + jitter - (jitter @ axis)[:, None] * axis])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return axis, LightSet(d, np.full((count + 1, 3), 2.0 / (count + 1)))


def test_weak_lights_share_the_shadow_of_their_nearest_strong_light(gl):
    """One strong light and 300 weak ones within 4 degrees of it: with shared shadows the sphere's shadow on the
    floor stays black (deep inside it) and the lit floor gets every light's irradiance; unshadowed weak lights
    would light the shadow with their 300 / 301 of the power."""
    axis, lights = _bunch([0.5, 0.6, 0.35], seed=7)
    cam = SPHERES_CAM
    results = {}
    for mode in ("nearest", "none"):
        r = gl.Renderer(gl.builtin_scene("spheres"), cam, weak_shadows=mode)
        r.set_envmap(grey_map())
        r.set_lights(lights, strong=1)
        results[mode] = (r.render(), r.ids.copy(), r)
    img, ids, r = results["nearest"]
    rgb, plane, sphere, margin, cos, _ = trace_spheres(cam, one_light(axis, (2.0, 2.0, 2.0)))
    texel = 2 * r.bounds[1] / r.shadows.tile
    floor = plane & (ids == 1)
    deep = floor & (rgb[..., 0] == 0) & (margin > 2 * texel + 0.3)       # beyond the weak lights' penumbra
    open_floor = floor & (rgb[..., 0] > 0) & (margin > 2 * texel + 0.3)
    assert deep.sum() > 20 and open_floor.sum() > 500
    assert img[deep].max() < 1e-6
    expected = ALBEDO / np.pi * lights.irradiance(np.array([[0.0, 1.0, 0.0]]))[0]
    np.testing.assert_allclose(img[open_floor], np.broadcast_to(expected, img[open_floor].shape), rtol=0.01)
    unshadowed = results["none"][0]
    np.testing.assert_allclose(unshadowed[deep], np.broadcast_to(expected * 300 / 301, unshadowed[deep].shape),
                               rtol=0.01)
    for _, _, rr in results.values():
        rr.release()


def test_weak_lights_glossy_lobes_share_the_shadow_too(gl):
    """A glossy floor seen at the mirror angle of one strong light (behind the spheres) and 300 weak lights within
    4 degrees of it: with shared shadows the sphere's shadow stays black, glossy highlight included, while the open
    floor gets the same light as with unshadowed weak lights (the cluster lobes sum to the unshadowed lobe table);
    unshadowed weak lights put their highlight into the shadow."""
    axis, lights = _bunch([0.15, 0.45, -0.88], seed=8)
    cam = SPHERES_CAM
    results = {}
    for mode in ("nearest", "none"):
        r = gl.Renderer(gl.builtin_scene("spheres", glossiness=20.0, specular=0.5), cam, weak_shadows=mode,
                        weak_res=64)
        r.set_envmap(grey_map())
        r.set_lights(lights, strong=1)
        results[mode] = r.render()
        ids, texel = r.ids.copy(), 2 * r.bounds[1] / r.shadows.tile
        r.release()
    rgb, plane, sphere, margin, cos, _ = trace_spheres(cam, one_light(axis, (2.0, 2.0, 2.0)))
    floor = plane & (ids == 1)
    deep = floor & (rgb[..., 0] == 0) & (margin > 2 * texel + 0.3)
    open_floor = floor & (rgb[..., 0] > 0) & (margin > 2 * texel + 0.3)
    assert deep.sum() > 20 and open_floor.sum() > 500
    shared, unshadowed = results["nearest"], results["none"]
    assert shared[deep].max() < 1e-6
    # the weak lights' highlight is what unshadowed lights leave in the shadow: glossy, not only diffuse
    diffuse_share = 0.8 / np.pi * lights.irradiance(np.array([[0.0, 1.0, 0.0]]))[0] * 300 / 301
    assert np.median(unshadowed[deep][:, 0]) > 1.5 * diffuse_share[0]
    np.testing.assert_allclose(shared[open_floor], unshadowed[open_floor], rtol=1e-3, atol=1e-6)
