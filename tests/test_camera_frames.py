"""Synthetic fish-eye frames keep a tiny sun's energy (the exact splat of the map's peaks), and the per-calibration
caches of the camera path give what the uncached computations give."""
from __future__ import annotations

import numpy as np
import pytest

from envlights import EnvMap
from envlights.colour import LUMINANCE, luminance
from envlights.io import clamp_invalid, write_exr
from envlights.metrics import exact_irradiance
from envlights.sphere import fibonacci_sphere
from envlights.video import SyntheticSource

SUN = 1e4


def _sun_map(path, cols, level=SUN, size=(240, 480)):
    """A uniform sky of radiance 1 with a 2 x 2-pixel sun of radiance ``level`` at rows 70-71 and ``cols``."""
    rgb = np.ones(size + (3,), np.float32)
    rgb[70:72, cols:cols + 2] = level
    write_exr(path, rgb)
    return path


def _frames(path, projection, scene="static", **options) -> SyntheticSource:
    """A noise-free synthetic source of the map ``path``: a 480 x 240 dual fish-eye or a 240 x 240 fish-eye."""
    size = dict(width=480) if projection == "dual-fisheye" else dict(width=240, height=240)
    return SyntheticSource(scene, map=str(path), projection=projection, noise=0.0, jitter=0.0, frames=4, **size,
                           **options)


def _pixel_angle(src) -> float:
    """The largest angle (rad) across a frame pixel: its diagonal at the lens's radial scale (equidistant)."""
    h, w = src.shape
    if src.projection.kind == "dual-fisheye":
        lens = src.projection.lenses(h, w)[0]
        fov, radius = lens.fov, lens.radius
    else:
        fov, radius = src.projection.fov, src.projection.geometry(h, w)[2]
    return float(np.sqrt(2.0) * np.radians(fov) / 2.0 / radius)


@pytest.mark.parametrize("projection", ["dual-fisheye", "fisheye"])
@pytest.mark.parametrize("cols", [280, 360])                     # 360: the sun in the dual fish-eye's overlap ring
@pytest.mark.parametrize("scene", ["static", "turn", "camera turned"])
def test_a_splatted_tiny_sun_keeps_its_energy_and_irradiance(tmp_path, projection, cols, scene):
    """With the whole sun above the split level (``peak=1``: the sky is the 99th percentile), the frame minus
    the sky's frame holds exactly the sun's energy (float rounding), and its irradiance on any normal is the
    sun's within ``S delta``: every sub-pixel's energy lands in a pixel at most ``delta`` (the pixel's diagonal)
    from its direction, and the clamped cosine is 1-Lipschitz in the direction."""
    path = _sun_map(tmp_path / "sun.exr", cols)
    sky = _sun_map(tmp_path / "sky.exr", cols, level=1.0)
    opts = dict(peak=1.0, degrees_per_frame=7.3)
    if scene == "camera turned":                                 # a rig's camera: its frames carry the turn
        scene, opts["camera_rotate"] = "static", "30,20,10"
    src, base = _frames(path, projection, scene, **opts), _frames(sky, projection, scene, **opts)
    t = 3 if scene == "turn" else 0
    frame = EnvMap(src.render(t), src.projection, src.camera_rotation)
    d = frame.rgb - base.render(t)
    assert np.all(d >= -1e-6 * SUN)                              # the sky's frame is under the sun's everywhere
    diff = frame.with_rgb(np.maximum(d, 0.0))
    truth = src.source_map()
    sun = truth.with_rgb(np.maximum(truth.rgb - 1.0, 0.0))
    if scene == "turn":
        sun = sun.rotated(src.rotation(t))
    if projection == "fisheye":                                  # the fish-eye sees the sun
        assert (frame.directions.reshape(-1, 3) @ sun.directions[70, cols] > np.cos(0.01))[
            frame.solid_angles.ravel() > 0].any()
    s = float(luminance(sun.total_rgb))
    assert abs(float(luminance(diff.total_rgb)) / s - 1.0) < 1e-5
    nrm = fibonacci_sphere(200)
    err = np.abs(exact_irradiance(diff, nrm) @ LUMINANCE - exact_irradiance(sun, nrm) @ LUMINANCE)
    assert err.max() <= s * _pixel_angle(src)


@pytest.mark.parametrize("projection", ["dual-fisheye", "fisheye"])
def test_a_tiny_suns_energy_is_kept_at_the_default_split(tmp_path, projection):
    """The default split (PEAK x the 99th percentile) of a sharp sun (``blur=0``): the frame's sun energy is the
    map's within the energy the split leaves to the bilinear look-up, ``(T - 1)`` times the solid angle the
    looked-up sun part covers in the map plus in the frame (each side's looked-up part lies in [0, T - 1] a
    pixel). One bilinear look-up a pixel (``peak=0``) misses far more of a sun 1e5 x the sky."""
    from envlights.video._synthetic_splat import PEAK

    cols = 280
    path, sky = _sun_map(tmp_path / "sun.exr", cols, level=1e5), _sun_map(tmp_path / "sky.exr", cols, level=1.0)
    src, base = _frames(path, projection, blur=0.0), _frames(sky, projection, blur=0.0)
    frame = EnvMap(src.render(0), src.projection)
    d = frame.rgb - base.render(0)
    truth = src.source_map()
    y = truth.luminance
    level = PEAK * float(np.percentile(y, 99.0))
    lit = truth.solid_angles[y > 1.0 + 1e-6].sum() + frame.solid_angles[d @ LUMINANCE > 1e-6].sum()
    bound = (level - 1.0) * lit
    s = float(luminance(truth.total_rgb)) - 4 * np.pi
    got = float(luminance(frame.with_rgb(d).total_rgb))
    assert abs(got - s) <= bound
    assert bound < 0.01 * s                                      # the bound says something
    old = _frames(path, projection, blur=0.0, peak=0)
    e_old = float(luminance(EnvMap(old.render(0), old.projection).total_rgb)) - 4 * np.pi
    assert abs(e_old - s) > bound                                # what the split is for


# ------------------------------------------------------------------------------------------ caches
def test_cached_latlong_of_a_new_frame_equals_a_fresh_maps():
    """to_latlong of a frame made by with_rgb reads the shared splat matrix: the same result as a fresh map."""
    from envlights.maps import DualFisheye

    proj = DualFisheye()
    rng = np.random.default_rng(3)
    a = EnvMap(rng.random((60, 120, 3)).astype(np.float32), proj)
    first = a.to_latlong(64)
    b_rgb = rng.random((60, 120, 3)).astype(np.float32)
    b = a.with_rgb(b_rgb)
    assert b.__dict__["_latlong_cache"] is a.__dict__["_latlong_cache"]
    fresh = EnvMap(b_rgb, proj)
    assert np.array_equal(b.to_latlong(64).rgb, fresh.to_latlong(64).rgb)
    assert np.array_equal(a.to_latlong(64).rgb, first.rgb)
    assert np.array_equal(b.total_rgb, fresh.total_rgb)


def test_clamped_cosine_sums_equal_the_dense_product():
    from envlights.temporal._powers import clamped_cosine_sums

    rng = np.random.default_rng(4)
    n, f = rng.standard_normal((17, 3)), rng.standard_normal((1000, 3))
    ref = np.maximum(n @ f.T, 0.0).sum(axis=1)
    assert np.allclose(clamped_cosine_sums(n, f), ref, rtol=1e-12, atol=0)


def test_lens_balance_table_reads_the_bilinear_luminance():
    from envlights.maps import bilinear
    from envlights.maps._balance import _table_luminance, bilinear_table

    rng = np.random.default_rng(5)
    img = rng.random((40, 70, 3)).astype(np.float32)
    x, y = rng.uniform(0, 70, 300), rng.uniform(0, 40, 300)
    idx, wts = bilinear_table(x, y, 40, 70)
    got = _table_luminance(img.reshape(-1, 3), idx, wts, LUMINANCE.astype(np.float32))
    assert np.allclose(got, bilinear(img, x, y) @ LUMINANCE, rtol=1e-5, atol=0)


def test_clamp_invalid_finds_every_bad_value_and_keeps_huge_finite_ones():
    good = np.full((4, 4, 3), 3e38, np.float32)                 # its float64 sum is finite, the float32 one not
    assert clamp_invalid(good) is good
    for bad in (np.nan, np.inf, -np.inf, -1.0):
        img = np.ones((4, 4, 3), np.float32)
        img[1, 2, 0] = bad
        with pytest.warns(Warning):
            out = clamp_invalid(img)
        assert out[1, 2, 0] == 0 and np.count_nonzero(out == 1) == 47


def test_equidistant_inversion_is_the_law_itself():
    from envlights.maps import Lens

    lens = Lens(100.0, 100.0, 90.0, 190.0)
    rho = np.linspace(0, lens.rho_max * 1.1, 1001)
    assert np.array_equal(lens.theta_of_rho(rho), np.minimum(rho, lens.half))
    table_rho, table_t = lens._table
    assert np.abs(np.interp(rho, table_rho, table_t) - lens.theta_of_rho(rho)).max() < 1e-12


@pytest.mark.parametrize("projection", ["dual-fisheye", "fisheye"])
def test_map_irradiance_of_a_camera_frame_is_the_pixel_point_rule(projection):
    """The light fit's target on a fish-eye or dual fish-eye frame is the pixel point rule ``sum_p L_p omega_p
    max(0, n . d_p)`` to float rounding (whole blocks by their first moments only where no pixel of the block is
    below the horizon); the point rule over blocks at their centroids was off by the blocks' extent (1.7e-4 of a
    1920 x 960 dual frame's irradiance, as much as 256 lights' error)."""
    from envlights.lights import fitting_normals, map_irradiance
    from envlights.maps import make_projection

    rng = np.random.default_rng(6)
    shape = (240, 480) if projection == "dual-fisheye" else (300, 300)
    rgb = rng.gamma(2.0, 1.0, shape + (3,)).astype(np.float32)
    rgb[60:62, 200:202] = 5e3                                        # a sun
    frame = EnvMap(rgb, make_projection(projection))
    normals = fitting_normals(64)
    y = (frame.luminance.astype(np.float64) * frame.solid_angles).ravel()
    e = frame.rgb.reshape(-1, 3).astype(np.float64) * frame.solid_angles.reshape(-1, 1)
    cos = np.maximum(normals @ frame.directions.reshape(-1, 3).T, 0.0)
    assert np.allclose(map_irradiance(frame, normals, lum=True), cos @ y, rtol=1e-10, atol=0)
    assert np.allclose(map_irradiance(frame, normals), cos @ e, rtol=1e-10, atol=0)


def test_a_frames_one_pass_luminance_and_total_are_the_exact_sums():
    """A dual fish-eye frame's luminance and ``total_rgb`` from the one compiled pass: the luminance as the
    matrix product gives it, the total the float64 sum ``sum_p L_p omega_p`` to float32 solid-angle rounding."""
    from envlights.maps import DualFisheye

    rng = np.random.default_rng(8)
    rgb = rng.gamma(2.0, 1.0, (120, 240, 3)).astype(np.float32)
    rgb[30, 40] = 1e5
    frame = EnvMap(rgb, DualFisheye())
    assert np.allclose(frame.luminance, rgb @ LUMINANCE.astype(np.float32), rtol=1e-6, atol=0)
    exact = frame.solid_angles.ravel() @ rgb.reshape(-1, 3).astype(np.float64)
    assert np.allclose(frame.total_rgb, exact, rtol=1e-6, atol=0)           # float32 solid angles: 6e-8
    again = frame.with_rgb(rgb.copy())                                     # a new frame: total first
    assert np.array_equal(again.total_rgb, frame.total_rgb) and np.array_equal(again.luminance, frame.luminance)
