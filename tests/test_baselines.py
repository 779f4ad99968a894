"""Tests of the classic light-extraction methods (envlights.lights.baselines)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from envlights import EnvMap, LightSet
from envlights.colour import luminance
from envlights.errors import EnvlightsError
from envlights.lights import METHODS
from envlights.lights.baselines import halton_latlong, iid, median_cut, variance_min
from envlights.lights.baselines._median_cut import _median_cut_regions
from envlights.lights.baselines._variance_min import _variance_min_regions
from envlights.maps import Fisheye
from envlights.sphere import direction_to_latlong, fibonacci_sphere, latlong_to_direction, normalize, rotation_matrix

from conftest import angle_deg, irradiance_error, pixel_irradiance, small_map

METHOD_FUNCS = {"iid": iid, "halton-latlong": halton_latlong, "median-cut": median_cut, "variance-min": variance_min}
ALL = list(METHOD_FUNCS)
NORMALS = fibonacci_sphere(300)


# --------------------------------------------------------------------------------------------- fixtures, helpers
@pytest.fixture(scope="module")
def city():
    return small_map("city")


TEXEL = (10, 40)          # row, column of the bright texel


def _texel_map(brightness: float = 1e6) -> EnvMap:
    rgb = np.ones((32, 64, 3), dtype=np.float32)
    rgb[TEXEL] = brightness
    return EnvMap(rgb, name="texel")


def _lobe_map(h: int = 128, axis=(0.3, 0.8, 0.5), power: int = 4) -> EnvMap:
    """A smooth grey lat-long map: ``1 + 20 max(0, d . axis)^power``."""
    grid = EnvMap(np.ones((h, 2 * h, 3), np.float32))
    lum = 1.0 + 20.0 * np.maximum(grid.directions @ normalize(np.asarray(axis, float)), 0.0) ** power
    return EnvMap((lum[..., None] * np.ones(3)).astype(np.float32), name="lobe")


# --------------------------------------------------------------------------------------------- every method
def test_registered():
    for name, fn in METHOD_FUNCS.items():
        assert METHODS[name] is fn


# How close a method's lights sum to the map's total_rgb on a real 256 x 128 map (measured on city, forest,
# studio at n = 64): the region methods sum the map's float64 integral, which the float32-summed total_rgb
# matches to 4e-8; iid and halton-latlong carry the luminance of the midpoint rule in theta, about
# (pi / H)^2 / 24 = 2.5e-5 off at H = 128 (measured 2.6e-5 to 2.8e-5).
ENERGY_RTOL = {"median-cut": 1e-6, "variance-min": 1e-6, "iid": 1e-4, "halton-latlong": 1e-4}


def assert_energy(lights, envmap, method, rows):
    """The lights sum to the map's total_rgb to what the method can reach (a derived bound, no measurement).

    Region methods sum the pixels' integrals: equal to the float32-summed total_rgb to its rounding, 1e-6. The
    lat-long CDF methods (iid, halton-latlong) weight a pixel by ``sin(theta_c) dtheta dphi``, the pixel-centre
    rule, where the pixel's solid angle is ``2 sin(theta_c) sin(dtheta / 2) dphi``: every row is off by the same
    factor ``(dtheta / 2) / sin(dtheta / 2) - 1 ~ dtheta^2 / 24`` (dtheta = pi / rows), so the lights' total
    luminance is off by ``eps = dtheta^2 / 24``; the colour balance then puts the residual, less its luminance,
    into the channels, which leaves each channel off by ``eps Y_total`` (absolute). 10 % margin on eps for its
    higher-order term.
    """
    got = lights.rgb.sum(axis=0)
    total = np.asarray(envmap.total_rgb, dtype=np.float64)
    if method in ("median-cut", "variance-min"):
        np.testing.assert_allclose(got, total, rtol=1e-6)
    else:
        eps = (np.pi / rows) ** 2 / 24
        np.testing.assert_allclose(got, total, rtol=1e-6, atol=1.1 * eps * float(luminance(total)))


@pytest.mark.parametrize("method", ALL)
def test_energy_conserved(real_map, method):
    n = 64
    lights = METHOD_FUNCS[method](real_map, n)
    assert len(lights) == n
    np.testing.assert_allclose(lights.rgb.sum(axis=0), real_map.total_rgb, rtol=ENERGY_RTOL[method])
    np.testing.assert_allclose(lights.total_rgb, real_map.total_rgb, rtol=1e-12)
    assert lights.energy_error() < ENERGY_RTOL[method]
    assert np.all(lights.rgb >= 0)
    np.testing.assert_allclose(np.linalg.norm(lights.directions, axis=1), 1.0, atol=1e-12)
    assert lights.method == method and lights.source == real_map.name
    if method in ("median-cut", "variance-min"):          # exact by construction: region integrals
        np.testing.assert_allclose(lights.rgb.sum(axis=0), real_map.total_rgb, rtol=1e-6)  # total_rgb is summed in float32
        np.testing.assert_allclose(lights.solid_angle.sum(), 4 * np.pi, rtol=1e-9)


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("n", [1, 3, 7, 16, 100])
def test_any_n(city, method, n):
    lights = METHOD_FUNCS[method](city, n)
    assert len(lights) == n
    assert lights.directions.shape == (n, 3) and lights.rgb.shape == (n, 3) and lights.solid_angle.shape == (n,)
    assert np.all(np.isfinite(lights.rgb)) and np.all(np.isfinite(lights.directions))
    assert_energy(lights, city, method, city.shape[0])


@pytest.mark.parametrize("method", ["median-cut", "variance-min"])
def test_more_lights_than_pixels(method):
    """An 8 x 4 map asked for 100 lights: single pixels hold several lights, nothing crashes, energy is kept."""
    rng = np.random.default_rng(1)
    envmap = EnvMap(rng.random((4, 8, 3)).astype(np.float32) + 0.1, name="tiny")
    lights = METHOD_FUNCS[method](envmap, 100)
    assert len(lights) == 100
    np.testing.assert_allclose(lights.rgb.sum(axis=0), envmap.total_rgb, rtol=1e-6)
    # the lights of one pixel share its direction and its energy evenly
    _, idx, count = np.unique(np.round(lights.directions, 12), axis=0, return_inverse=True, return_counts=True)
    assert len(count) <= 32 and count.max() > 1
    for g in np.flatnonzero(count > 1):
        members = lights.rgb[idx.ravel() == g]
        np.testing.assert_allclose(members, np.broadcast_to(members[0], members.shape), rtol=1e-12)


@pytest.mark.parametrize("method", ALL)
def test_rotated_map_goes_through_latlong(method):
    """A rotated map is read through to_latlong: the bright texel's light turns with the map."""
    base = _texel_map()
    rot = rotation_matrix(90.0, 20.0, 0.0)
    turned = base.rotated(rot)
    lights = METHOD_FUNCS[method](turned, 16, width=64)
    texel_dir = rot @ latlong_to_direction((TEXEL[1] + 0.5) / 64, (TEXEL[0] + 0.5) / 32)
    brightest = lights.directions[np.argmax(lights.luminance)]
    if method in ("iid", "halton-latlong"):       # equal-power samples: most of them land on the texel
        near = angle_deg(lights.directions, texel_dir) < 8.0
        assert near.mean() > 0.8
    else:
        assert angle_deg(brightest, texel_dir) < 8.0      # a texel is 5.6 degrees wide; resampling spreads it
    assert_energy(lights, turned, method, 32)                           # read at width 64: 32 rows


@pytest.mark.parametrize("method", ALL)
def test_fisheye_map(method):
    """A fisheye (upper hemisphere) map: energy kept; the lights that carry energy are above the horizon."""
    envmap = EnvMap(np.ones((64, 64, 3), dtype=np.float32), Fisheye(), name="sky")
    lights = METHOD_FUNCS[method](envmap, 12, width=64)
    # the lights carry the energy of the lat-long map they are made from (the fisheye read at width 64; how
    # closely that resampling keeps the fisheye's own total is the maps' business: its rim pixels, 7e-4 here)
    assert_energy(lights, envmap.to_latlong(64), method, 32)
    lit = lights.luminance > 1e-9 * lights.luminance.sum()
    assert np.all(lights.directions[lit, 1] > -0.05)


# --------------------------------------------------------------------------------------------- median cut, variance-min
@pytest.mark.parametrize("method", ["median-cut", "variance-min"])
@pytest.mark.parametrize("n", [4, 16, 23])
def test_bright_texel_gets_one_light(method, n):
    envmap = _texel_map()
    texel_energy = envmap.rgb[TEXEL].astype(np.float64) * envmap.solid_angles[TEXEL]
    total = envmap.total_rgb
    lights = METHOD_FUNCS[method](envmap, n)
    u, v = direction_to_latlong(lights.directions)
    on_texel = (np.floor(v * 32).astype(int) == TEXEL[0]) & (np.floor(u * 64).astype(int) == TEXEL[1])
    if method == "median-cut" and n == 23:
        # n = 23 cuts a region of 3 lights at 1/3 of its energy: the texel alone is left holding 2 lights,
        # which share its direction and its energy evenly (the single-pixel rule)
        assert on_texel.sum() == 2
        np.testing.assert_allclose(lights.directions[on_texel][0], lights.directions[on_texel][1], atol=1e-12)
        np.testing.assert_allclose(lights.rgb[on_texel], lights.rgb[on_texel][[1, 0]], rtol=1e-12)
        merged = LightSet(np.vstack([lights.directions[on_texel][:1], lights.directions[~on_texel]]),
                          np.vstack([lights.rgb[on_texel].sum(axis=0), lights.rgb[~on_texel]]))
        lights, on_texel = merged, np.arange(len(merged)) == 0
    assert on_texel.sum() == 1                           # exactly one light, and inside the texel
    k = int(np.flatnonzero(on_texel)[0])
    texel_dir = latlong_to_direction((TEXEL[1] + 0.5) / 64, (TEXEL[0] + 0.5) / 32)
    assert angle_deg(lights.directions[k], texel_dir) < 0.5 * 360 / 64     # well within the texel's size
    # that light carries nearly all of the texel's energy (plus at most a little of the dim background)
    np.testing.assert_allclose(lights.rgb[k], texel_energy, rtol=2e-3)
    # the others share the rest, each far dimmer
    others = np.delete(lights.rgb, k, axis=0)
    np.testing.assert_allclose(others.sum(axis=0) + lights.rgb[k], total, rtol=1e-6)
    assert np.all(luminance(others) < 1e-3 * luminance(texel_energy))
    assert np.all(others.sum(axis=0) <= total - texel_energy + 1e-6 * total)  # float32 total


def test_median_cut_constant_map_irradiance():
    """L = 1 everywhere: E(n) = pi for every normal."""
    envmap = EnvMap(np.ones((64, 128, 3), dtype=np.float32), name="constant")
    lights = median_cut(envmap, 64)
    e = lights.irradiance(NORMALS)
    rel_rms = np.sqrt(np.mean((e - np.pi) ** 2)) / np.pi
    assert rel_rms < 0.03
    np.testing.assert_allclose(lights.rgb.sum(axis=0), 4 * np.pi, rtol=1e-6)
    # equal-energy regions: every light carries 4 pi / 64 within the cuts' pixel granularity (regions of ~11 x 11)
    np.testing.assert_allclose(lights.rgb[:, 0], 4 * np.pi / 64, rtol=0.25)


def test_median_cut_error_falls_with_n(city):
    """More median-cut lights, less irradiance error, on a real map."""
    truth = pixel_irradiance(city, NORMALS)
    errors = [irradiance_error(median_cut(city, n), truth, NORMALS) for n in (8, 32, 128)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.02


@pytest.mark.parametrize("n", [3, 5, 7, 12, 23])
def test_median_cut_splits_energy_in_proportion_to_the_lights(n):
    """A region that must hold k lights is cut at the energy fraction floor(k / 2) / k, not in halves: on a smooth
    map (regions of hundreds of pixels, so the pixel granularity is small) every light carries 1 / n of the
    energy, for odd counts and counts that are no power of two too (cutting 50/50 leaves lights 13 to 70 % off)."""
    lights = median_cut(_lobe_map(), n)
    share = lights.luminance / (lights.luminance.sum() / n)
    assert np.all(np.abs(share - 1.0) < 0.06), share          # measured: within 5 % at n = 23, 1.3 % at n = 5


def test_median_cut_first_cut_of_five_lights_is_two_fifths():
    """n = 5: the whole map is cut across (it is wider than tall) into a part of 2 lights and one of 3, at the
    column where the energy on the left is 2 / 5 of the total."""
    envmap = _lobe_map()
    energy = luminance(envmap.rgb) * envmap.solid_angles
    regions, counts = _median_cut_regions(energy, 5)
    assert counts == [1] * 5
    cuts = [c for c in range(1, envmap.shape[1]) if all(j1 <= c or j0 >= c for _, _, j0, j1 in regions)]
    left = [c for c in cuts if sum(j1 <= c for _, _, _, j1 in regions) == 2]
    assert len(left) == 1
    fraction = energy[:, :left[0]].sum() / energy.sum()
    column = energy.sum(axis=0).max() / energy.sum()          # the cut is at a column boundary: within a column
    assert abs(fraction - 0.4) <= column, (fraction, column)


def test_median_cut_longer_side_measured_on_the_sphere():
    """The longer side of a region is its width at its central latitude (cos latitude = sin theta) against its
    height. A constant 128 x 64 map, 16 lights: the map is cut into quarters of longitude (90 degrees wide), each
    at the equator; each half-quarter spans 90 degrees of latitude but is only 90 sin(45) = 64 degrees wide at its
    centre, so it is cut by a latitude line (at 60 degrees from the pole, where the energy halves) and not sliced,
    as a width without the cos factor (90 >= 90 degrees) would slice it, into pole-to-equator segments."""
    envmap = EnvMap(np.ones((64, 128, 3), np.float32), name="constant")
    energy = luminance(envmap.rgb) * envmap.solid_angles
    regions, _ = _median_cut_regions(energy, 16)
    assert len(regions) == 16
    rows = sorted({i for i0, i1, _, _ in regions for i in (i0, i1)})
    cols = sorted({j for _, _, j0, j1 in regions for j in (j0, j1)})
    # theta = 60, 90, 120 degrees: cos(60 deg) = 1/2 halves a hemisphere's solid angle (row 21.3 -> 21)
    assert rows == [0, 21, 32, 43, 64]
    assert cols == [0, 32, 64, 96, 128]


def test_median_cut_light_at_the_energy_centroid_on_the_sphere(city):
    """By default a region's light is the normalised energy-weighted mean of its pixel directions; with
    ``centroid="image"`` it is the paper's energy-weighted mean of the pixel centres in image coordinates. Both
    keep every other part of the set (rgb, solid angle) the same."""
    energy = luminance(city.rgb) * city.solid_angles
    regions, _ = _median_cut_regions(energy, 12)
    regions = sorted(regions, key=lambda r: (r[0], r[2]))             # the lights' order
    h, w = city.shape
    sphere, image = median_cut(city, 12), median_cut(city, 12, centroid="image")
    assert sphere.extra["centroid"] == "sphere" and image.extra["centroid"] == "image"
    for k, (i0, i1, j0, j1) in enumerate(regions):
        e = energy[i0:i1, j0:j1]
        mean = np.einsum("ij,ijc->c", e, city.directions[i0:i1, j0:j1])
        np.testing.assert_allclose(sphere.directions[k], mean / np.linalg.norm(mean), atol=1e-9)
        v = (e.sum(axis=1) @ (np.arange(i0, i1) + 0.5)) / e.sum() / h
        u = (e.sum(axis=0) @ (np.arange(j0, j1) + 0.5)) / e.sum() / w
        np.testing.assert_allclose(image.directions[k], latlong_to_direction(u, v), atol=1e-9)
    np.testing.assert_array_equal(sphere.rgb, image.rgb)
    np.testing.assert_array_equal(sphere.solid_angle, image.solid_angle)
    assert angle_deg(sphere.directions, image.directions).max() > 0.5       # the two really differ
    with pytest.raises(EnvlightsError, match="centroid must be 'sphere' or 'image'"):
        median_cut(city, 4, centroid="plane")


def test_median_cut_polar_region_light_on_the_sphere():
    """Two equal texels at the same latitude on opposite sides of the zenith, one light: on the sphere it sits
    between them over the pole (32.5 degrees from each); the image-plane centroid puts it on their row, 90 degrees
    of longitude from both (45 degrees from each)."""
    rgb = np.zeros((36, 72, 3), np.float32)
    rgb[6, 0] = rgb[6, 36] = 1.0                          # theta 32.5 degrees at the pixel centres, phi 2.5 and 182.5
    envmap = EnvMap(rgb)
    d = envmap.directions[[6, 6], [0, 36]]
    sphere = median_cut(envmap, 1).directions[0]
    image = median_cut(envmap, 1, centroid="image").directions[0]
    np.testing.assert_allclose(sphere, [0.0, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(angle_deg(d, sphere), 32.5, atol=1e-6)
    assert np.all(angle_deg(d, image) > 40.0)


def test_variance_min_measures_distances_on_the_sphere():
    """Variance minimisation's horizontal distances are scaled by sin(theta): two texels near the zenith, 90
    degrees apart in longitude but only 12 degrees apart on the sphere, belong together, and a third texel far from
    both (70 degrees from the zenith) gets the other light. Measured in plain longitude (no sin(theta)) the two
    would be 90 degrees apart and one of them would be put with the third."""
    h, w = 32, 64
    rgb = np.full((h, w, 3), 1e-6, np.float32)
    texels = [(1, 1), (1, 17), (12, 9)]                   # (row, column): theta 8.4, 8.4, 70.3; phi 8.4, 98.4, 53.4
    for i, j in texels:
        rgb[i, j] = 1.0 / np.sin(np.pi * (i + 0.5) / h)   # equal energy (luminance x solid angle)
    envmap = EnvMap(rgb)
    lights = variance_min(envmap, 2)
    d = envmap.directions[tuple(np.array(texels).T)]
    assert angle_deg(d[0], d[1]) < 13.0 and angle_deg(d[0], d[2]) > 60.0
    pair, single = np.argsort(-lights.luminance)
    np.testing.assert_allclose(lights.luminance[pair] / lights.luminance.sum(), 2 / 3, rtol=1e-3)
    assert angle_deg(lights.directions[pair], normalize(d[0] + d[1])) < 3.0
    assert angle_deg(lights.directions[single], d[2]) < 1.0


def test_variance_min_energy_is_luminance_times_solid_angle():
    """The region energy is ``Y x pixel solid angle`` (the default 'solid-angle' weighting): one light of a map
    uniform over the upper hemisphere sits at the solid-angle-weighted mean polar angle of its rows,
    ``sum_i theta_i w_i / sum_i w_i`` (about 1 radian from the zenith; the plain mean row, as summing
    luminance alone gives, is pi / 4). Exact up to rounding; the image weighting keeps the plain mean."""
    h = 32
    rgb = np.zeros((h, 2 * h, 3), np.float32)
    rgb[: h // 2] = 1.0
    envmap = EnvMap(rgb, name="upper")
    theta = np.pi * (np.arange(h // 2) + 0.5) / h
    w = envmap.solid_angles[: h // 2].sum(axis=1)
    expected = np.sum(theta * w) / np.sum(w)
    light = variance_min(envmap, 1)
    polar = np.arccos(np.clip(light.directions[0, 1], -1.0, 1.0))
    assert abs(polar - expected) < 1e-9, (np.degrees(polar), np.degrees(expected))
    assert abs(expected - np.pi / 4) > np.radians(5)                       # the two weightings differ by 9 degrees
    plain = np.arccos(np.clip(variance_min(envmap, 1, weighting="image").directions[0, 1], -1.0, 1.0))
    assert abs(plain - np.mean(theta)) < 1e-9
    # and with more lights the regions split the energy (Y x solid angle), not the luminance sum: every light of
    # the constant upper half carries the rgb of its region, which sums to the map's total
    four = variance_min(envmap, 4)
    np.testing.assert_allclose(four.rgb.sum(axis=0), envmap.total_rgb, rtol=1e-6)


@pytest.mark.parametrize("criterion", ["max", "sum"])
@pytest.mark.parametrize("order", ["heap", "levels"])
def test_variance_min_options(city, criterion, order):
    truth = pixel_irradiance(city, NORMALS)
    lights = variance_min(city, 32, criterion=criterion, order=order)
    assert len(lights) == 32
    np.testing.assert_allclose(lights.rgb.sum(axis=0), city.total_rgb, rtol=1e-6)
    assert irradiance_error(lights, truth, NORMALS) < 0.03
    assert lights.extra == {"criterion": criterion, "order": order, "weighting": "solid-angle"}


def test_variance_min_sat_matches_brute_force():
    """The summed-area-table costs pick the same cut as a direct computation of every candidate."""
    rng = np.random.default_rng(5)
    e = rng.random((6, 12)) ** 4
    x = np.arange(12) + 0.5 - 6.0
    y = np.arange(6) + 0.5 - 3.0
    s = np.sin(np.pi * (np.arange(6) + 0.5) / 6)

    def var(block_e, block_y, block_x, block_s):
        tot = block_e.sum()
        cx = (block_e * block_x).sum() / tot
        cy = (block_e * block_y).sum() / tot
        return float((block_e * ((block_s * (block_x - cx)) ** 2 + (block_y - cy) ** 2)).sum())

    yy, xx = np.meshgrid(y, x, indexing="ij")
    ss = np.repeat(s[:, None], 12, axis=1)
    best = None
    for c in range(1, 12):
        cost = max(var(e[:, :c], yy[:, :c], xx[:, :c], ss[:, :c]), var(e[:, c:], yy[:, c:], xx[:, c:], ss[:, c:]))
        best = min(best or (np.inf, None), (cost, ("col", c)))
    for r in range(1, 6):
        cost = max(var(e[:r], yy[:r], xx[:r], ss[:r]), var(e[r:], yy[r:], xx[r:], ss[r:]))
        best = min(best, (cost, ("row", r)))
    regions, _ = _variance_min_regions(e, 2, x, y, s, "max", "heap")
    kind, c = best[1]
    expected = {(0, 6, 0, c), (0, 6, c, 12)} if kind == "col" else {(0, c, 0, 12), (c, 6, 0, 12)}
    assert set(regions) == expected


def test_variance_min_against_colour_hdri():
    """Compare with colour-hdri's implementation of Viriyothai and Debevec (2009) at n = 2^4 on a real map.

    1. With colour-hdri's weighting (``weighting="image"``: luminance per pixel, pixel distances) and its level-by-
       level order, the partition is the same up to colour-hdri's integer centroids: most regions are identical
       and every light is within two pixels of colour-hdri's (whose lights sit on whole pixels).
    2. Measured by irradiance against the map itself, the default (solid-angle weighted, sphere metric) set is far
       more accurate than colour-hdri's lights (their colour, the plain pixel sum, rescaled to the map's total
       luminance; placed at the centres of their pixels).
    """
    from colour.models import RGB_COLOURSPACES, RGB_luminance
    from colour.utilities import centroid
    from colour_hdri.sampling.variance_minimization import find_regions_variance_minimization_Viriyothai2009

    envmap = small_map("city")
    h, w = envmap.shape
    iterations = 4
    srgb = RGB_COLOURSPACES["sRGB"]
    y = RGB_luminance(envmap.rgb.astype(np.float64), srgb.primaries, srgb.whitepoint)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # its centroid of an empty candidate half divides by zero
        theirs = find_regions_variance_minimization_Viriyothai2009(y, iterations)
        # their lights exactly as light_probe_sampling_variance_minimization_Viriyothai2009 makes them
        index = np.array([centroid(y[i0:i1, j0:j1]) + np.array([i0, j0]) for i0, i1, j0, j1 in theirs])
    colour = np.array([envmap.rgb[i0:i1, j0:j1].astype(np.float64).sum(axis=(0, 1)) for i0, i1, j0, j1 in theirs])
    colour *= envmap.total_luminance / luminance(colour).sum()
    their_lights = LightSet(latlong_to_direction((index[:, 1] + 0.5) / w, (index[:, 0] + 0.5) / h), colour)

    # 1. the same algorithm with their weighting
    x = np.arange(w) + 0.5 - 0.5 * w
    yc = np.arange(h) + 0.5 - 0.5 * h
    ours_regions, _ = _variance_min_regions(luminance(envmap.rgb), 2 ** iterations, x, yc, np.ones(h),
                                            "max", "levels")
    shared = len(set(map(tuple, theirs)) & set(ours_regions))
    assert shared >= 12                                     # measured: 16 of 16 on city at 256 x 128
    image_lights = variance_min(envmap, 2 ** iterations, weighting="image", order="levels")
    pixel_deg = 360.0 / w
    nearest = angle_deg(image_lights.directions[:, None, :], their_lights.directions[None, :, :]).min(axis=0)
    assert np.all(nearest < 2.0 * pixel_deg)              # measured: median 0.78, max 1.46 degrees (pixel 1.41)

    # 2. irradiance accuracy
    truth = pixel_irradiance(envmap, NORMALS)
    err_theirs = irradiance_error(their_lights, truth, NORMALS)
    err_ours = irradiance_error(variance_min(envmap, 2 ** iterations), truth, NORMALS)
    err_ours_image = irradiance_error(image_lights, truth, NORMALS)
    assert err_ours < 0.05                                   # measured 0.024
    assert err_ours < 0.5 * err_theirs                       # measured 0.024 vs 0.122
    assert err_ours_image < err_theirs                       # measured 0.069: their colours cost the most


# --------------------------------------------------------------------------------------------- lat-long CDF
@pytest.mark.parametrize("method", ["iid", "halton-latlong"])
def test_cdf_lights_equal_luminance(real_map, method):
    n = 50
    fn = METHOD_FUNCS[method]
    balanced = fn(real_map, n)
    raw = fn(real_map, n, balance=False)
    np.testing.assert_allclose(balanced.directions, raw.directions)
    # every sample carries total / n in luminance (the midpoint rule in theta: ~3e-5 off at 128 rows) ...
    np.testing.assert_allclose(raw.luminance, raw.luminance[0], rtol=1e-9)
    np.testing.assert_allclose(raw.luminance, real_map.total_luminance / n, rtol=1e-3)
    # ... and balancing the colours changes no light's luminance, but makes the channels sum to the map's
    np.testing.assert_allclose(balanced.luminance, raw.luminance, rtol=1e-9)
    assert_energy(balanced, real_map, method, real_map.shape[0])
    assert np.abs(balanced.rgb.sum(axis=0) - real_map.total_rgb).max() <= \
        np.abs(raw.rgb.sum(axis=0) - real_map.total_rgb).max() + 1e-12


def test_iid_deterministic(city):
    a = iid(city, 40, seed=7)
    b = iid(city, 40, seed=7)
    c = iid(city, 40, seed=8)
    np.testing.assert_array_equal(a.directions, b.directions)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    assert not np.allclose(a.directions, c.directions)
    assert a.extra["seed"] == 7


def test_halton_deterministic_and_progressive(city):
    a = halton_latlong(city, 64)
    b = halton_latlong(city, 64)
    np.testing.assert_array_equal(a.directions, b.directions)
    prefix = halton_latlong(city, 16)
    np.testing.assert_allclose(a.directions[:16], prefix.directions, atol=1e-12)


def test_cdf_samples_follow_the_map():
    """Samples never land on black pixels, and land on a bright texel in proportion to its weight."""
    rgb = np.zeros((32, 64, 3), dtype=np.float32)
    rgb[5:9, 10:30] = 1.0
    rgb[TEXEL] = 1e3
    envmap = EnvMap(rgb, name="patch")
    for method in ("iid", "halton-latlong"):
        lights = METHOD_FUNCS[method](envmap, 2000)
        u, v = direction_to_latlong(lights.directions)
        i = np.floor(v * 32).astype(int)
        j = np.floor(u * 64).astype(int)
        assert np.all(rgb[i, j, 0] > 0)
        sin_c = np.sin(np.pi * (np.arange(32) + 0.5) / 32)
        wts = rgb[:, :, 0] * sin_c[:, None]
        p_texel = wts[TEXEL] / wts.sum()
        frac = np.mean((i == TEXEL[0]) & (j == TEXEL[1]))
        assert abs(frac - p_texel) < 4 * np.sqrt(p_texel * (1 - p_texel) / 2000)
        assert_energy(lights, envmap, method, 32)


def test_halton_constant_map_irradiance():
    envmap = EnvMap(np.ones((64, 128, 3), dtype=np.float32), name="constant")
    lights = halton_latlong(envmap, 256)
    rel_rms = np.sqrt(np.mean((lights.irradiance(NORMALS) - np.pi) ** 2)) / np.pi
    assert rel_rms < 0.05


def test_region_methods_beat_iid(city):
    truth = pixel_irradiance(city, NORMALS)
    err = {m: irradiance_error(METHOD_FUNCS[m](city, 64), truth, NORMALS) for m in ALL}
    assert err["median-cut"] < err["iid"] and err["variance-min"] < err["iid"]
    assert err["halton-latlong"] < err["iid"]
