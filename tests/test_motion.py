"""Light motion under a changing map (envlights.bench.motion): what holds, on the shipped maps at 256 x 128.

``envlights bench motion`` measures the figures the README quotes; these tests assert the properties behind them:
an exposure change moves no light, small noise moves every light a little and less for less noise, a turn about
the vertical moves the lat-long CDF lights in longitude only.
"""
import json

import numpy as np
import pytest

from envlights.bench import CORRESPONDENCE, MOTION_METHODS, changes, light_moves, motion
from envlights.cli import main
from envlights.lights import generate_lights
from envlights.sphere import direction_to_latlong, fibonacci_sphere, rotation_matrix

N = 256
DETERMINISTIC = [m for m in MOTION_METHODS if m != "accurate"]     # functions of the map alone


def _change(label_start, **kwargs):
    return next(f for label, f in changes(**kwargs) if label.startswith(label_start))


def _moves(method, before_map, after_map, n=N):
    first = generate_lights(before_map, n, method=method)
    second = generate_lights(after_map, n, method=method, **({"init": first} if method == "accurate" else {}))
    return light_moves(first, second, match=CORRESPONDENCE[method] == "matched")


def test_light_moves_by_index_and_matched():
    d = fibonacci_sphere(20)
    turn = rotation_matrix(3.0)
    # a point at distance sin(theta) from the axis moves along a chord 2 sin(theta) sin(3 / 2 degrees)
    expected = np.degrees(2 * np.arcsin(np.hypot(d[:, 0], d[:, 2]) * np.sin(np.radians(1.5))))
    np.testing.assert_allclose(light_moves(d, d @ turn.T), expected, rtol=1e-9)
    shuffled = d[np.random.default_rng(0).permutation(20)]
    assert light_moves(d, shuffled).max() > 10.0
    np.testing.assert_array_equal(light_moves(d, shuffled, match=True), 0.0)
    assert light_moves(d, d).max() == 0.0                         # atan2: exactly 0, not acos's 1e-6 degrees


@pytest.mark.parametrize("method", DETERMINISTIC)
def test_exposure_change_moves_no_light(real_map, method):
    """Every method reads the map's relative luminance: doubling the exposure gives the very same directions
    (bit for bit), 10 % more gives the same up to rounding; the same map twice gives the same lights."""
    first = generate_lights(real_map, N, method=method)
    np.testing.assert_array_equal(generate_lights(real_map.with_rgb(real_map.rgb * 2), N, method=method).directions,
                                  first.directions)
    np.testing.assert_array_equal(generate_lights(real_map, N, method=method).directions, first.directions)
    moves = _moves(method, real_map, _change("exposure", exposure=1.1)(real_map))
    bound = _rounding_bound(method, real_map)
    assert np.all(moves <= bound), (moves.max(), bound[np.argmax(moves - bound)] if bound.ndim else bound)


#: Relative change of a pixel's luminance (and so of every cell mass, a sum of them with non-negative weights in
#: float64) when the map is scaled by 1.1 in float32, beyond the exact factor 1.1: the scaled pixel is rounded
#: once (u = 2^-24), and the luminance dot product of three non-negative terms rounds up to 3 times in either
#: map (gamma_3 ~ 3u each; BLAS may order and fuse them differently on another processor, which changes which
#: rounding happens, not this bound): |eps_j| <= u + 3u + 3u = 7u.
_EPS = 7 * 2.0 ** -24


def _rounding_bound(method, envmap):
    """How far rounding alone can move each light when the map is scaled by 1.1 (degrees): a derived bound.

    Sequence-point methods (progressive's warp, the lat-long CDF of halton-latlong and iid) invert normalised
    CDFs ``F = S(x) / S(1)`` at fixed targets. Cell masses changed by relative ``|eps_j| <= eps`` change the CDF
    by ``|dF| <= 2 eps F (1 - F) <= eps / 2`` (the float64 cumulative sums add ~1e-12, negligible). The light of
    the changed map solves ``F'(x') = target``, i.e. ``F(x') = target - dF(x')``: it is, to first order, the
    *unchanged* warp evaluated at a target moved by at most ``eps / 2`` in each coordinate (the conditional's
    dependence on the row is included, since the unchanged warp is evaluated whole). So each light moves at most
    as far as the unchanged warp moves it when its sequence point is shifted by ``eta = eps`` (twice the
    first-order value, for the second-order term) to the corners of the box around it -- a bound per light
    that is tight where the density is high and loose in near-black parts, where a tiny CDF change moves a
    light far (studio: up to ~1 degree there, ~1e-5 degrees elsewhere). It is machine-independent: it depends
    only on the map and the float32 unit roundoff.

    The matched methods (median-cut, variance-min) keep their cuts (the splits compare sums whose rounding
    is ~1e-7 relative; a split within that of a tie would move a light by a pixel, which these maps do not
    have) and place each light at the normalised weighted mean ``c`` of its region's directions: weights
    changed by ``|eps_j| <= eps`` move ``c`` by at most ``eps max|d_j - c| <= 2 eps``, i.e. by ``2 eps / |c|``
    radians, and a region of 1/256 of a map spans far less than a hemisphere, so ``|c| > 0.1``: ``20 eps``.
    """
    if method in ("median-cut", "variance-min"):
        return np.degrees(2 * _EPS / 0.1)
    from scipy.stats import qmc

    from envlights.lights.baselines._latlong_cdf import _cdf_lights
    from envlights.sampling import Sampler

    if method == "progressive":
        sampler = Sampler(envmap)
        points, warp = sampler.points("halton", N), sampler.directions
    else:
        if method == "iid":
            points = np.random.default_rng(0).random((N, 2))
        else:
            gen = qmc.Halton(d=2, scramble=False)
            gen.fast_forward(1)
            points = gen.random(N)

        def warp(p):
            return _cdf_lights(envmap, len(p), p, method, None, True).directions
    at = warp(points)
    assert light_moves(at, generate_lights(envmap, N, method=method)).max() == 0.0   # the same points, the same warp
    bound = np.zeros(N)
    for da in (-_EPS, 0.0, _EPS):
        for db in (-_EPS, 0.0, _EPS):
            shifted = np.clip(points + [da, db], 0.0, np.nextafter(1.0, 0.0))
            bound = np.maximum(bound, light_moves(at, warp(shifted)))
    return bound + 1e-9             # + the direction's own float64 rounding (atan2 of ~1e-16: 1e-14 degrees)


def test_exposure_change_does_not_touch_a_warm_start(city256):
    """accurate, warm-started from the previous frame's lights, moves them the same under an exposure change as
    on the unchanged map (Lloyd's centroids do not depend on the scale): only its own further convergence."""
    first = generate_lights(city256, 64, method="accurate")
    same = generate_lights(city256, 64, method="accurate", init=first)
    brighter = generate_lights(city256.with_rgb(city256.rgb * 2), 64, method="accurate", init=first)
    np.testing.assert_allclose(brighter.directions, same.directions, atol=1e-12)


@pytest.mark.parametrize("method", DETERMINISTIC)
def test_small_noise_moves_little_and_less_for_less_noise(real_map, method):
    """1 % relative Gaussian noise per pixel: 99 % of the lights move less than 3 degrees (measured 0.01 to 1.9
    on these maps); ten times less noise moves them at least five times less (measured 9.5 to 1000 times less:
    the warp and the region cuts move with the map, not in jumps, for all but the odd light where the map is
    nearly black between bright parts -- the max, which the README quotes, is not asserted)."""
    big = _moves(method, real_map, _change("noise", noise=1e-2)(real_map))
    small = _moves(method, real_map, _change("noise", noise=1e-3)(real_map))
    assert np.percentile(big, 99) < 3.0
    assert np.percentile(small, 99) <= 0.2 * np.percentile(big, 99) + 1e-9


@pytest.mark.parametrize("method", ["halton-latlong", "iid"])
def test_turn_moves_latlong_cdf_lights_in_longitude_only(real_map, method):
    """Turning the map about +y by a pixel (rolling its columns) leaves every row's total, so the marginal over
    rows and every light's zenith angle, the same: the lat-long CDF lights move in longitude only."""
    first = generate_lights(real_map, N, method=method)
    turned = generate_lights(_change("turn", turn=1)(real_map), N, method=method)
    np.testing.assert_allclose(direction_to_latlong(turned.directions)[1], direction_to_latlong(first.directions)[1],
                               atol=1e-12)


def test_bench_motion_command(tmp_path, small_exr, capsys):
    js = tmp_path / "m.json"
    assert main(["bench", "motion", str(small_exr), "-n", "32", "--methods", "progressive,accurate,median-cut",
                 "--noise", "0.02", "--turn", "2", "--json", str(js), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "studio256.exr@256x128" not in out and "studio256.exr, n = 32" in out and "turn 2 px" in out
    res = json.loads(js.read_text())
    assert res["changes"] == ["unchanged", "exposure x1.1", "noise 2%", "turn 2 px"]
    assert res["turn_degrees"] == pytest.approx(720 / 256)
    per = res["per_map"]["studio256.exr"]["32"]
    assert set(per) == {"progressive", "accurate", "median-cut"}
    assert per["progressive"]["unchanged"] == {"max": 0.0, "p99": 0.0}
    assert per["median-cut"]["turn 2 px"]["max"] > 0 and per["accurate"]["unchanged"]["max"] >= 0
    assert all(v["p99"] <= v["max"] for m in per.values() for v in m.values())
    assert main(["bench", "motion", str(small_exr), "--methods", "nope", "--quiet"]) == 2
    assert "unknown method(s) nope" in capsys.readouterr().err


def test_motion_index_order_for_region_lights(city256, tmp_path):
    """Region lights in their own (image) order jump when a cut moves; matched, they move little."""
    path = tmp_path / "city.exr"
    from envlights.io import write_exr
    write_exr(path, city256.rgb)
    res = {order: motion([path], (64,), ("median-cut",), order=order, progress=False) for order in ("match", "index")}
    matched = res["match"]["per_map"]["city.exr"]["64"]["median-cut"]["noise 1%"]
    index = res["index"]["per_map"]["city.exr"]["64"]["median-cut"]["noise 1%"]
    assert matched["max"] <= index["max"] + 1e-12
