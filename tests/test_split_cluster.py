"""Strong and weak lights, and clustering lights closer than a radius."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from envlights.colour import luminance
from envlights.errors import EnvlightsError
from envlights.lights._cluster import demote_strong
from envlights.lights import LightSet, accurate, cluster_lights, progressive, split_map, split_threshold, strong_weak
from envlights.metrics import ground_truth, evaluate
from envlights.sphere import fibonacci_sphere

from conftest import small_map


@pytest.fixture(scope="module")
def city():
    return small_map("city.exr", 256)


@pytest.fixture(scope="module")
def split(city):
    return strong_weak(city, 24, 1500)


def _min_angle_deg(d):
    dots = d @ d.T
    np.fill_diagonal(dots, -1.0)
    return np.degrees(np.arccos(np.clip(dots.max(), -1, 1)))


def test_strong_and_weak_conserve_energy_strong_first(city, split):
    assert len(split) == 1524 and split.strong.dtype == bool
    assert split.strong[:24].all() and not split.strong[24:].any()
    assert np.allclose(split.rgb.sum(0), city.total_rgb, rtol=1e-6, atol=0)
    info = split.extra["split"]
    assert 0 < info["strong_share"] < 1 and info["strong"] == 24 and info["weak"] == 1500
    # the strong lights carry the part above the threshold, the weak ones (equal power) the rest
    strong_map, weak_map = split_map(city, info["tau"])
    assert np.allclose(split.rgb[:24].sum(0), strong_map.total_rgb, rtol=1e-6)
    assert np.allclose(luminance(split.rgb[24:]), weak_map.total_luminance / 1500, rtol=1e-9)


def test_split_map_sums_to_the_map_and_caps_the_weak_part(city):
    tau = split_threshold(city, 24)
    s, w = split_map(city, tau)
    assert np.allclose(s.rgb + w.rgb, city.rgb, rtol=1e-6, atol=1e-7)
    assert w.luminance.max() <= tau * (1 + 1e-5)
    assert np.all(s.rgb >= 0) and np.all(w.rgb >= 0)
    # above tau lie about 24 cones of 3 degrees of solid angle
    above = city.solid_angles[city.luminance > tau].sum()
    assert above <= 24 * 2 * np.pi * (1 - np.cos(np.radians(3.0))) + city.solid_angles.max()


def test_weak_lights_sharpen_glossy_lobes(city, split):
    truth = ground_truth(city, fibonacci_sphere(300), exponents=(128,))
    alone = evaluate(accurate(city, 24), truth)["G128"]
    both = evaluate(split, truth)["G128"]
    assert both < 0.5 * alone


def test_strong_flags_in_the_json_only_with_a_split(tmp_path, split):
    split.save(tmp_path / "s.json")
    obj = json.loads((tmp_path / "s.json").read_text())
    assert [light["strong"] for light in obj["lights"]] == [True] * 24 + [False] * 1500
    back = LightSet.load(tmp_path / "s.json")
    assert np.array_equal(back.strong, split.strong)
    plain = progressive(small_map("studio.exr", 64), 8)
    plain.save(tmp_path / "p.json")
    assert all("strong" not in light for light in json.loads((tmp_path / "p.json").read_text())["lights"])
    assert LightSet.load(tmp_path / "p.json").strong is None


def test_clustering_conserves_energy_and_leaves_no_close_pair(city):
    lights = progressive(city, 3000)
    for r in (0.5, 2.0, 7.0):
        c = cluster_lights(lights, r)
        assert len(c) < len(lights)
        assert np.allclose(c.rgb.sum(0), lights.rgb.sum(0), rtol=1e-12)
        assert np.isclose(c.solid_angle.sum(), lights.solid_angle.sum(), rtol=1e-12)
        assert np.allclose(np.linalg.norm(c.directions, axis=1), 1.0)
        assert _min_angle_deg(c.directions) >= r * (1 - 1e-9)
        info = c.extra["clustered"]
        assert info["lights_before"] == 3000 and info["lights_after"] == len(c)
        assert info["shadow_maps_saved"] == 3000 - len(c)


def test_clustering_merges_what_is_close_and_only_that():
    d = np.array([[0.0, 1.0, 0.0]] * 2 + [[0.0, 0.0, 1.0]])
    tilt = np.radians(1.0)
    d[1] = [np.sin(tilt), np.cos(tilt), 0.0]                  # 1 degree from the first
    rgb = np.array([[3.0, 3, 3], [1.0, 1, 1], [5.0, 5, 5]])
    ls = LightSet(d, rgb, np.array([0.1, 0.2, 0.3]))
    c = cluster_lights(ls, 2.0)
    assert len(c) == 2
    assert np.allclose(c.rgb, [[4, 4, 4], [5, 5, 5]]) and np.allclose(c.solid_angle, [0.3, 0.3])
    mean = 3 * d[0] + 1 * d[1]
    assert np.allclose(c.directions[0], mean / np.linalg.norm(mean))       # power-weighted mean
    assert np.allclose(c.directions[1], d[2])
    assert len(cluster_lights(ls, 0.9)) == 3                               # 1 degree apart: not closer than 0.9
    # a chain of lights 1.5 degrees apart: merging goes on until no pair is closer than the radius
    a = np.radians(np.arange(12) * 1.5)
    chain = LightSet(np.stack([np.sin(a), np.cos(a), 0 * a], 1), np.ones((12, 3)))
    c = cluster_lights(chain, 2.0)
    assert _min_angle_deg(c.directions) >= 2.0 and np.allclose(c.rgb.sum(0), 12)


def test_radius_zero_changes_nothing_and_bad_radii_are_errors(city):
    lights = progressive(city, 200)
    assert cluster_lights(lights, 0) is lights
    for bad in (-1.0, float("nan"), float("inf"), "x"):
        with pytest.raises(EnvlightsError, match="--cluster-radius"):
            cluster_lights(lights, bad)


def test_split_clustering_conserves_energy_and_separates_strong_and_weak(city, split):
    for r in (3.0, 8.0):
        c = cluster_lights(split, r)
        assert c.strong[: c.strong.sum()].all() and not c.strong[c.strong.sum():].any()       # strong first
        assert np.allclose(c.rgb.sum(0), split.rgb.sum(0), rtol=1e-12)
        assert np.isclose(c.solid_angle.sum(), split.solid_angle.sum(), rtol=1e-12)
        assert _min_angle_deg(c.directions[c.strong]) >= r and _min_angle_deg(c.directions[~c.strong]) >= r
        info = c.extra["clustered"]
        assert info["shadow_maps_saved"] == info["demoted"] == 24 - int(c.strong.sum())
        assert info["lights_before"] == 1524 and info["lights_after"] == len(c)
        # the strong lights kept are the input's own, unmerged
        s_in = split.directions[split.strong]
        for d, rgb in zip(c.directions[c.strong], c.rgb[c.strong]):
            k = np.argmax(s_in @ d)
            assert np.array_equal(s_in[k], d) and np.array_equal(split.rgb[split.strong][k], rgb)
    assert cluster_lights(split, 8.0).extra["clustered"]["demoted"] > 0          # the rule was exercised
    assert cluster_lights(split, 0) is split


def _tilted(deg, azimuth_deg=0.0):
    """The unit vector ``deg`` degrees from +y, towards azimuth ``azimuth_deg`` (from +x towards +z)."""
    t, a = np.radians(deg), np.radians(azimuth_deg)
    return np.array([np.sin(t) * np.cos(a), np.cos(t), np.sin(t) * np.sin(a)])


def test_a_strong_light_near_a_stronger_one_is_made_weak_unchanged():
    # three strong lights: A (strongest) at +y, B 1 degree from A (demoted), C 10 degrees away (kept);
    # two weak lights far from all of them and from each other
    d = np.stack([_tilted(0), _tilted(1.0), _tilted(10.0, 90), _tilted(60, 0), _tilted(60, 180)])
    rgb = np.array([[10.0, 9, 8], [5, 4, 3], [3, 3, 3], [1, 1, 1], [0.5, 0.5, 0.5]])
    sa = np.array([0.01, 0.02, 0.03, 0.4, 0.5])
    ls = LightSet(d, rgb, sa, strong=np.array([True, True, True, False, False]))
    c = cluster_lights(ls, 2.0)
    assert list(c.strong) == [True, True, False, False, False]
    assert np.array_equal(c.directions[:2], d[[0, 2]]) and np.array_equal(c.rgb[:2], rgb[[0, 2]])
    # B is now a weak light with its own direction, rgb and solid angle (no weak light within 2 degrees of it)
    assert np.array_equal(c.directions[2], d[1]) and np.array_equal(c.rgb[2], rgb[1]) and c.solid_angle[2] == 0.02
    assert np.array_equal(c.directions[3:], d[3:]) and np.array_equal(c.rgb[3:], rgb[3:])
    assert c.extra["clustered"]["shadow_maps_saved"] == 1 and c.extra["clustered"]["demoted"] == 1
    # a weak light 1 degree from B: after the demotion the two merge like any weak lights
    d2 = d.copy()
    d2[3] = _tilted(2.0, 0)                                  # 1 degree from B, 2 from A (not closer than 2)
    c = cluster_lights(LightSet(d2, rgb, sa, strong=ls.strong), 2.0)
    assert list(c.strong) == [True, True, False, False]
    mean = luminance(rgb[1]) * d[1] + luminance(rgb[3]) * d2[3]                       # power-weighted mean
    assert np.allclose(c.directions[2], mean / np.linalg.norm(mean))
    assert np.allclose(c.rgb[2], rgb[1] + rgb[3]) and np.isclose(c.solid_angle[2], 0.42)
    assert np.allclose(c.rgb.sum(0), rgb.sum(0), rtol=1e-12)


def test_demotion_needs_a_kept_stronger_light():
    # a chain A - B - C, 1.5 degrees apart: B is demoted by A; C, 3 degrees from A, stays strong, although it is
    # closer than 2 degrees to the (demoted) B
    d = np.stack([_tilted(0), _tilted(1.5), _tilted(3.0)])
    rgb = np.array([[3.0, 3, 3], [2, 2, 2], [1, 1, 1]])
    assert list(demote_strong(d, rgb, np.radians(2.0))) == [True, False, True]
    assert list(demote_strong(d[::-1], rgb[::-1], np.radians(2.0))) == [True, False, True]     # by power, not order
    assert demote_strong(d, rgb, np.radians(1.4)).all()


def test_demotion_against_brute_force():
    rng = np.random.default_rng(3)
    d = rng.normal(size=(400, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rgb = rng.exponential(size=(400, 3))
    for r_deg in (3.0, 10.0):
        cos_r = np.cos(np.radians(r_deg))
        kept = demote_strong(d, rgb, np.radians(r_deg))
        ref = np.zeros(400, bool)
        for i in np.argsort(-luminance(rgb), kind="stable"):
            ref[i] = not np.any(d[ref] @ d[i] > cos_r)
        assert np.array_equal(kept, ref) and 0 < (~kept).sum() < 400
        assert _min_angle_deg(d[kept]) >= r_deg


@pytest.fixture(scope="module")
def small_exr(tmp_path_factory):
    from envlights.io import write_exr

    p = tmp_path_factory.mktemp("maps") / "city128.exr"
    write_exr(p, small_map("city.exr", 128).rgb)
    return p


def _run(*args):
    r = subprocess.run([sys.executable, "-m", "envlights.cli", *map(str, args)], capture_output=True, text=True,
                       env={**os.environ, "PYTHONWARNINGS": "ignore"}, timeout=300)
    return r.returncode, r.stdout, r.stderr


def test_cli_strong_weak_and_cluster(tmp_path, small_exr):
    out = tmp_path / "sw.json"
    rc, so, se = _run("sample", small_exr, "--strong", 8, "--weak", 400, "--cluster-radius", 2, "-o", out)
    assert rc == 0, se
    obj = json.loads(out.read_text())
    flags = [light["strong"] for light in obj["lights"]]
    assert flags == sorted(flags, reverse=True) and 0 < sum(flags) <= 8
    assert "shadow map(s) saved" in so and "strong +" in so
    assert np.allclose(np.sum([light["rgb"] for light in obj["lights"]], 0), obj["total_rgb"], rtol=1e-5)


@pytest.mark.parametrize("args,message", [
    (["-n", 8, "--cluster-radius", -1], "--cluster-radius -1.0: must be a non-negative angle"),
    (["--strong", 8], "--strong and --weak go together"),
    (["-n", 8, "--strong", 8, "--weak", 8], "give either -n or --strong and --weak"),
    ([], "the number of lights is required"),
])
def test_cli_bad_split_and_cluster_values(tmp_path, small_exr, args, message):
    out = tmp_path / "x.json"
    rc, so, se = _run("sample", small_exr, *args, "-o", out)
    lines = [line for line in se.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("envlights: error: ") and message in lines[0], se
    assert not out.exists()
