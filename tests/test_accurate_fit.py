"""accurate's new steps: the power fit, the starts, the map integrals behind them, the Delaunay-walk nearest light."""
import numpy as np
import pytest

from envlights.colour import luminance
from envlights.lights import accurate
from envlights.lights._fit import fit_error, fit_powers, fitting_normals
from envlights.lights._mapint import map_irradiance
from envlights.lights._nearest import _brute_sums, nearest_sums
from envlights.maps import EnvMap, make_projection
from envlights.metrics import NORMALS, evaluate, exact_irradiance, ground_truth
from envlights.sphere import fibonacci_sphere, rotation_matrix

from conftest import small_map


@pytest.fixture(scope="module")
def maps():
    return [small_map("studio.exr", 128), small_map("city.exr", 128)]


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_map_irradiance_matches_the_exact_integral(maps):
    n = fibonacci_sphere(50) @ rotation_matrix(10, 20, 30).T
    for m, bound in [(maps[0], 1e-3), (maps[1], 1e-3), (maps[1].rotated(rotation_matrix(35, -20, 5)), 1e-3),
                     (small_map("studio.exr", 512), 1e-4)]:
        exact = exact_irradiance(m, n)
        assert _rel(map_irradiance(m, n), exact) < bound      # only pixels the horizon cuts are approximated
        assert _rel(map_irradiance(m, n, lum=True), luminance(exact)) < bound
    fish = EnvMap(np.random.default_rng(2).uniform(0, 1, (48, 48, 3)).astype(np.float32), make_projection("fisheye"))
    assert _rel(map_irradiance(fish, n), exact_irradiance(fish, n)) < 2e-3          # the point rule over blocks


def test_fitting_normals_are_not_the_measuring_normals():
    fit = fitting_normals(512)
    measure = fibonacci_sphere(NORMALS)
    nearest = np.max(fit @ measure.T, axis=1)
    assert np.all(nearest < 1 - 1e-6)                         # no fitting normal is a measuring normal
    assert np.allclose(np.linalg.norm(fit, axis=1), 1)


def test_fit_powers_is_energy_exact_non_negative_and_fits(maps):
    m = maps[1]
    n = fitting_normals(512)
    target = map_irradiance(m, n)
    lights = accurate(m, 24, fit=False, restarts=False)
    rgb = fit_powers(lights.directions, lights.rgb, m.total_rgb, n, target)
    assert np.all(rgb >= 0)
    assert np.allclose(rgb.sum(0), m.total_rgb, rtol=1e-12, atol=0)
    assert fit_error(lights.directions, rgb, n, target) < 0.8 * fit_error(lights.directions, lights.rgb, n, target)
    # the correction is smooth: a degree-2 polynomial of the direction times the starting powers
    ratio = rgb[:, 1] / lights.rgb[:, 1]
    d = lights.directions
    basis = np.stack([np.ones(len(d)), *d.T, d[:, 0] ** 2, d[:, 0] * d[:, 1], d[:, 0] * d[:, 2], d[:, 1] ** 2,
                      d[:, 1] * d[:, 2], d[:, 2] ** 2], 1)
    coef = np.linalg.lstsq(basis, ratio, rcond=None)[0]
    assert np.allclose(basis @ coef, ratio, rtol=1e-9)
    assert np.ptp(ratio) > 1e-3                                    # and it did correct something
    # the luminance fit (the video path) keeps each light's colour before the per-channel energy rescale
    rgb_y = fit_powers(lights.directions, lights.rgb, m.total_rgb, n, luminance(target))
    assert np.allclose(rgb_y.sum(0), m.total_rgb, rtol=1e-12)
    chroma = rgb_y / lights.rgb
    assert np.allclose(chroma / chroma[:, :1], (m.total_rgb / m.total_rgb[0]) / (chroma.sum(0) / chroma[:, 0].sum()),
                       rtol=1e-6) or np.all(np.ptp(np.log(chroma / chroma[:, :1]), axis=0) < 1e-9)


def test_accurate_conserves_energy_exactly_cold_and_warm(maps):
    for m in maps:
        cold = accurate(m, 16)
        assert cold.energy_error() < 1e-12 and np.all(cold.rgb >= 0)
        warm = accurate(m.rotated(rotation_matrix(3, 0, 0)), 16, init=cold)
        assert warm.energy_error() < 1e-12 and warm.extra["warm_start"] and warm.extra["start"] == "init"


def test_accurate_beats_plain_lloyd_and_variance_min_on_small_maps(maps):
    from envlights.lights.baselines import variance_min

    for m in maps:
        truth = ground_truth(m)
        for n in (16, 64):
            now = evaluate(accurate(m, n), truth)
            before = evaluate(accurate(m, n, fit=False, restarts=False), truth)
            vm = evaluate(variance_min(m, n), truth)
            assert now["E"] < 0.8 * before["E"], (m.name, n, now["E"], before["E"])
            assert now["E"] < 0.8 * vm["E"], (m.name, n, now["E"], vm["E"])
            assert now["G8"] < 1.2 * before["G8"] and now["G128"] < 1.2 * before["G128"]


def test_the_kept_start_is_the_best_on_the_fitting_normals(maps):
    m = maps[0]
    n = fitting_normals(512)
    target = map_irradiance(m, n)
    best = accurate(m, 12)
    err = fit_error(best.directions, best.rgb, n, target)
    for seq in ("bluenoise", "sobol"):
        one = accurate(m, 12, sequence=seq, restarts=False)
        if one.extra["start"] == best.extra["start"]:
            continue
        assert err <= fit_error(one.directions, one.rgb, n, target) * 1.05


def test_delaunay_walk_finds_the_nearest_light(maps):
    rng = np.random.default_rng(4)
    pts = fibonacci_sphere(20000)[rng.permutation(20000)[:20000]]
    pts = pts[np.lexsort((pts[:, 0], np.round(pts[:, 1], 2)))]          # roughly raster order
    values = rng.uniform(0, 1, (len(pts), 2))
    for n in (40, 300):
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        idx, sums = nearest_sums(pts.astype(np.float32), d, values)
        ref, ref_sums = _brute_sums(pts.astype(np.float32), d, values)
        dots = pts @ d.T
        assert np.all(dots[np.arange(len(pts)), idx] >= dots[np.arange(len(pts)), ref] - 1e-6)
        assert np.mean(idx == ref) > 0.999 and np.allclose(sums.sum(0), ref_sums.sum(0))
    dup = np.concatenate([d, d[:5]])                       # duplicate lights: the hull skips them, brute force runs
    idx, _ = nearest_sums(pts.astype(np.float32), dup, values)
    dots = pts @ dup.T
    assert np.allclose(dots[np.arange(len(pts)), idx], dots.max(1), atol=1e-6)
