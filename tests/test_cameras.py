"""Dual fish-eye frames and calibrated lens models: conventions, solid angles, blending, lens laws."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from envlights import EnvMap
from envlights.errors import EnvlightsError
from envlights.maps import (DualFisheye, Fisheye, LatLongMerge, Lens, LensFisheye, make_projection,
                            rho_of_theta)
from envlights.maps._projections import pixel_solid_angles
from envlights.sphere import rotation_matrix


def _cap(half):
    """Solid angle of a cone of half-angle ``half`` (rad)."""
    return 2 * np.pi * (1 - np.cos(half))


# ------------------------------------------------------------------------------------------ lens laws
def test_opencv_model_matches_cv2_fisheye():
    """Rays projected by the opencv model land where cv2.fisheye.projectPoints puts them (same K and D)."""
    import cv2

    k = (0.05, -0.01, 0.003, -0.0005)
    lens = Lens(500.0, 480.0, 470.0, 190.0, "opencv", k, focal=(300.0, 310.0))
    rng = np.random.default_rng(1)
    theta = rng.uniform(0.01, np.radians(80), 200)                  # cv2 projects points in front (z > 0)
    phi = rng.uniform(0, 2 * np.pi, 200)
    c = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
    x, y, valid = lens.from_camera(c)
    kmat = np.array([[300.0, 0, 500.0], [0, 310.0, 480.0], [0, 0, 1]])
    ref, _ = cv2.fisheye.projectPoints(c.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), kmat, np.array(k))
    assert np.abs(np.stack([x, y], axis=1) - ref.reshape(-1, 2)).max() < 1e-6
    back, inside = lens.to_camera(x, y)                             # and back to the rays
    assert inside.all() and np.abs(back - c).max() < 1e-9


def test_double_sphere_matches_the_papers_unprojection():
    """Double sphere: pixels turned into rays by the closed form of Usenko et al. (eq. 47-50) are the rays the
    model's table-and-Newton inversion gives, and projecting them lands on the same pixels."""
    xi, alpha, f = -0.18, 0.59, 350.0
    lens = Lens(480.0, 480.0, 470.0, 195.0, "double-sphere", (xi, alpha), focal=(f, f))
    rng = np.random.default_rng(2)
    r = rng.uniform(0, 460, 300)
    a = rng.uniform(0, 2 * np.pi, 300)
    x, y = 480.0 + r * np.cos(a), 480.0 + r * np.sin(a)
    mx, my = (x - 480.0) / f, (y - 480.0) / f
    r2 = mx * mx + my * my
    mz = (1 - alpha * alpha * r2) / (alpha * np.sqrt(1 - (2 * alpha - 1) * r2) + 1 - alpha)
    k = (mz * xi + np.sqrt(mz * mz + (1 - xi * xi) * r2)) / (mz * mz + r2)
    ref = np.stack([k * mx, k * my, k * mz - xi], axis=1)
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    c, inside = lens.to_camera(x, y)
    keep = inside
    assert keep.sum() > 250 and np.abs(c[keep] - ref[keep]).max() < 1e-9
    x2, y2, _ = lens.from_camera(c[keep])
    assert np.abs(x2 - x[keep]).max() < 1e-6 and np.abs(y2 - y[keep]).max() < 1e-6


@pytest.mark.parametrize("model", ["equidistant", "equisolid"])
def test_lens_fisheye_is_the_conventions_fisheye(model):
    """The general lens class with an ideal model gives the directions and Jacobians of the conventions' Fisheye."""
    a, b = Fisheye(fov=170.0, model=model), LensFisheye(fov=170.0, model=model)
    y, x = np.meshgrid(np.arange(64) + 0.37, np.arange(64) + 0.61, indexing="ij")
    da, ia = a.to_direction(x, y, 64, 64)
    db, ib = b.to_direction(x, y, 64, 64)
    assert np.array_equal(ia, ib) and np.abs(da - db)[ia].max() < 1e-12
    assert np.abs(a.jacobian(x, y, 64, 64) - b.jacobian(x, y, 64, 64)).max() < 1e-12


def test_opencv_with_zero_coefficients_is_equidistant():
    p = make_projection("fisheye", model="opencv", coefficients=(0, 0, 0, 0), fov=180.0)
    assert isinstance(p, LensFisheye)
    y, x = np.meshgrid(np.arange(32) + 0.5, np.arange(32) + 0.5, indexing="ij")
    d0, _ = Fisheye().to_direction(x, y, 32, 32)
    d1, _ = p.to_direction(x, y, 32, 32)
    assert np.abs(d0 - d1).max() < 1e-12


@pytest.mark.parametrize("model, coefficients", [("equidistant", ()), ("equisolid", ()),
                                                 ("opencv", (0.03, -0.004, 0.001, 0.0)),
                                                 ("double-sphere", (-0.2, 0.6))])
def test_fisheye_solid_angles_sum_to_the_cap(model, coefficients):
    """A 190-degree circle's pixel solid angles (each lens's Jacobian) sum to the cone it sees, 2 pi (1 - cos 95).
    The edge pixels, partly inside, are a quadrature of the 4 x 4 rule: error O(1 / radius) of the rim's share."""
    p = make_projection("fisheye", model=model, coefficients=coefficients, fov=190.0) if coefficients else \
        LensFisheye(fov=190.0, model=model)
    sa = pixel_solid_angles(p, 400, 400)
    rim = 2 * np.pi * np.sin(np.radians(95)) * np.radians(95) / 200 / 16    # a sixteenth-pixel band of the rim
    assert abs(sa.sum() - _cap(np.radians(95))) < rim


def test_bad_lens_laws_are_refused():
    with pytest.raises(EnvlightsError, match="does not increase"):
        EnvMap(np.ones((64, 64, 3), np.float32), make_projection("fisheye", model="opencv",
                                                                 coefficients=(-0.5, 0, 0, 0), fov=190.0))
    with pytest.raises(EnvlightsError, match="takes 4 coefficients"):
        EnvMap(np.ones((64, 64, 3), np.float32), make_projection("fisheye", model="opencv", coefficients=(0.1,)))
    with pytest.raises(EnvlightsError, match="not a rotation"):
        EnvMap(np.ones((64, 128, 3), np.float32),
               DualFisheye(back=Lens(96.0, 32.0, 32.0, rotation=(1, 0, 0, 0, 1, 0, 0, 0, -1))))


def test_rho_derivative_is_the_derivative():
    t = np.linspace(0.05, 1.6, 50)
    for model, c in (("equisolid", ()), ("opencv", (0.03, -0.004, 0.001, 0.0002)), ("double-sphere", (-0.2, 0.6))):
        r, dr = rho_of_theta(t, model, c)
        num = (rho_of_theta(t + 1e-6, model, c)[0] - rho_of_theta(t - 1e-6, model, c)[0]) / 2e-6
        assert np.abs(dr - num).max() < 1e-7


# ------------------------------------------------------------------------------------------ dual fish-eye
def test_dual_fisheye_directions_follow_the_conventions():
    """Front circle (left) looks +z, back circle -z; right of the front centre is -x, of the back centre +x;
    above either centre is +y -- each circle reads like the lat-long map around its axis."""
    p = DualFisheye()
    h, w = 200, 400
    pts = np.array([[100, 100], [140, 100], [100, 60], [300, 100], [340, 100], [300, 60]], float)
    d, inside = p.to_direction(pts[:, 0], pts[:, 1], h, w)
    assert inside.all()
    assert np.allclose(d[0], [0, 0, 1]) and np.allclose(d[3], [0, 0, -1])
    assert d[1, 0] < -0.5 and abs(d[1, 1]) < 1e-12 and d[4, 0] > 0.5 and abs(d[4, 1]) < 1e-12
    assert d[2, 1] > 0.5 and d[5, 1] > 0.5
    theta = np.arccos(d[1, 2])                         # 40 px of a 100-px, 95-degree equidistant radius
    assert abs(theta - np.radians(95) * 0.4) < 1e-12
    # a lat-long map and the dual frame made from it agree at the axes and sideways
    x, y, valid = p.to_pixel(d, h, w)
    assert valid.all() and np.abs(np.stack([x, y], 1) - pts).max() < 1e-9


def test_dual_fisheye_round_trip_and_weights():
    p = DualFisheye(fov=200.0, model="equisolid")
    h, w = 240, 480
    rng = np.random.default_rng(3)
    d = rng.normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    wts = p.weights(d, h, w)
    assert np.allclose(wts.sum(axis=1), 1.0)
    x, y, valid = p.to_pixel(d, h, w)
    assert valid.all()
    d2, inside = p.to_direction(x, y, h, w)
    assert inside.all() and np.abs(d2 - d).max() < 1e-9
    # at each circle's edge its weight is 0, and 1 where the other lens cannot see
    edge = np.array([[np.sin(np.radians(100)), 0, np.cos(np.radians(100))]])
    assert p.weights(edge, h, w)[0, 0] == 0.0
    inner = np.array([[np.sin(np.radians(79)), 0, np.cos(np.radians(79))]])
    assert p.weights(inner, h, w)[0, 0] == 1.0


@pytest.mark.parametrize("fov, model", [(190.0, "equidistant"), (200.0, "equisolid")])
def test_uniform_sky_integrates_to_4_pi(fov, model):
    """A uniform sky of radiance L seen by both lenses: the pixels' blended solid angles count every direction
    once, total 4 pi L. The blend weight falls to 0 at each edge, so the partly covered rim pixels carry no
    weight and the 4 x 4 rule is a smooth quadrature: float rounding plus O(pixel^2) error, well under 1e-6."""
    m = EnvMap(np.full((240, 480, 3), 0.7, np.float32), DualFisheye(fov=fov, model=model))
    assert abs(m.solid_angles.sum() / (4 * np.pi) - 1) < 1e-6
    # total_rgb is the float32 BLAS sum of the H x W products: within its worst-case rounding H W eps32
    assert np.allclose(m.total_rgb / (4 * np.pi * np.float32(0.7)), 1.0, atol=240 * 480 * 6e-8)


def test_uniform_sky_merges_to_exactly_uniform_radiance_with_turned_lenses():
    """The merged lat-long of a uniform dual frame is uniform to float rounding everywhere, overlap ring and seam
    included, also with each lens turned a little in the rig (a calibration's rotation)."""
    h, w = 160, 320
    base = DualFisheye()
    front, back = base.lenses(h, w)
    turned = DualFisheye(front=replace(front, rotation=tuple(rotation_matrix(1.0, -2.0, 0.5).ravel())),
                         back=replace(back, rotation=tuple(rotation_matrix(-2.0, 1.5, 1.0).ravel())))
    m = EnvMap(np.full((h, w, 3), 2.5, np.float32), turned)
    merged = LatLongMerge(m, 128)(m)
    assert np.abs(merged.rgb - 2.5).max() <= 2.5 * 1e-6
    assert abs(m.solid_angles.sum() / (4 * np.pi) - 1) < 1e-6


def test_dual_fisheye_energy_matches_its_latlong_source():
    """A dual frame rendered from a lat-long map holds the map's energy in each part of the sphere: the
    irradiance of the frame and of the map agree on every normal (synthetic source, no noise)."""
    from envlights.metrics import exact_irradiance
    from envlights.video import SyntheticSource

    dual = next(iter(SyntheticSource("static", projection="dual-fisheye", width=480, noise=0, jitter=0,
                                     frames=1))).envmap
    ll = next(iter(SyntheticSource("static", width=512, noise=0, jitter=0, frames=1))).envmap
    assert abs(dual.total_luminance / ll.total_luminance - 1) < 0.01
    normals = np.array([[0, 1, 0], [0, -1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1.0]])
    e_dual, e_ll = exact_irradiance(dual, normals), exact_irradiance(ll, normals)
    assert np.abs(e_dual / e_ll - 1).max() < 0.02


@pytest.mark.parametrize("options", [dict(), dict(supersample=2), dict(model="opencv", k="0.02,-0.003,0,0")])
def test_fisheye_frame_of_a_uniform_sky_shows_it_in_every_pixel_with_a_solid_angle(tmp_path, options):
    """Every pixel that covers part of the circle (a solid angle) shows the sky's radiance, the rim pixels whose
    centre lies outside included, so the frame holds exactly the energy the map's solid angles give a uniform
    sky (these rim pixels were black: 4e-4 of a 180-degree fish-eye's horizon lost at 960 x 960)."""
    from envlights.io import write_exr
    from envlights.video import SyntheticSource

    write_exr(tmp_path / "one.exr", np.ones((64, 128, 3), np.float32))
    src = SyntheticSource("static", projection="fisheye", width=96, height=96, noise=0, jitter=0, frames=1,
                          map=str(tmp_path / "one.exr"), **options)
    frame = next(iter(src)).envmap
    seen = frame.solid_angles > 0
    assert np.count_nonzero(seen & (np.hypot(*np.meshgrid(np.arange(96) + 0.5 - 48, np.arange(96) + 0.5 - 48))
                                     > 48)) > 0          # rim pixels whose centre is outside the circle
    np.testing.assert_allclose(frame.rgb[seen], 1.0, rtol=1e-6)
    assert np.all(frame.rgb[~seen] == 0)


@pytest.mark.parametrize("shape, budget", [((240, 480), 4096), ((120, 240), 1000)])
def test_lloyd_blocks_of_a_camera_frame_are_as_fine_as_the_budget_allows(shape, budget):
    """On a camera frame Lloyd's method reads blocks of b x b pixels with b the least integer that leaves at most
    the budget (65 536 by default; not the least power of 2: on a 1920 x 960 dual fish-eye b = 8 left 28 800 blocks
    of 1.6 degrees and sunrise's 256 lights 1.35 x the lat-long's error, b = 6 51 200 and 0.89 x). Here the
    budgets make the power of 2 differ (240 x 480: 8 against 6; 120 x 240: 8 against 6): every lit block of that b
    once; a lat-long keeps its power-of-2 blocks."""
    from envlights.lights import lloyd_points

    h, w = shape
    frame = EnvMap(np.ones((h, w, 3), np.float32), DualFisheye())
    lit = frame.solid_angles > 0
    points = len(lloyd_points(frame, budget)[0])
    b = next(b for b in range(1, h) if (-(-h // b)) * (-(-w // b)) <= budget)     # blocks, the partial ones too
    blocks_lit = len(np.unique((np.arange(h)[:, None] // b * (-(-w // b)) + np.arange(w)[None, :] // b)[lit]))
    assert points == blocks_lit <= budget                        # every lit block once, blocks of that b
    latlong = EnvMap(np.ones((512, 1024, 3), np.float32))
    assert len(lloyd_points(latlong)[0]) == (512 // 4) * (1024 // 4)
