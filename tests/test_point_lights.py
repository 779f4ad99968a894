"""Point-light maps through every command (Hypothesis): one bright pixel over black, a few pixels of a sun up to
1e5 x a sky.

Random map size, position of the light, sun/sky ratio, number of lights, strong/weak split and method. Each
command gives a correct answer: the lights' rgb sum to the map's ``total_rgb`` and, on the one-pixel map, every
light that carries power lies where the map's light can be, a bound derived for each method:

* lights made from the map's pixels (accurate, median cut, variance minimisation) or sampled inside them (iid,
  Halton lat-long): inside the lit pixel, so within its circumradius of its centre;
* lights warped through the sampling domain (progressive, the cuts' pool): inside a cell of the equal-area
  domain that holds the pixel's energy or the half rows above and below it (the warp is linear in v between row
  centres, :mod:`envlights.sampling._warp`), so within the farthest point of those;
* a cluster of such lights: at their power-weighted mean direction, inside the same cap (its radius < 90 deg).

Energy: exact methods to float32 rounding of the map's pixels (1e-6 relative); the lat-long CDF baselines (iid,
Halton lat-long) integrate by the midpoint rule in theta, whose ratio to the exact pixel solid angle is
``x / sin(x)`` with ``x = pi / (2 H)`` for every row, so their luminance is off by exactly that (documented in
:func:`envlights.lights.baselines.iid`); the JSON files carry 10 significant digits (1e-9 more).
"""
import json
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from envlights.cli import main
from envlights.colour import LUMINANCE, luminance
from envlights.io import write_exr
from envlights.lights import METHODS, angular_cuts, cluster_lights, generate_lights, split_map, strong_weak
from envlights.lights import load_cuts
from envlights.maps import EnvMap
from envlights.sampling import Sampler

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                          HealthCheck.too_slow])
EXACT = 1e-6                        # float32 pixels summed in float64
EPS32 = float(np.finfo(np.float32).eps)


# ------------------------------------------------------------------------------------------------ the maps
@st.composite
def point_maps(draw, lo=6, hi=20):
    """One pixel of a random colour and brightness over black, at a random place of a random-size lat-long map."""
    h = draw(st.integers(lo, hi))
    i, j = draw(st.integers(0, h - 1)), draw(st.integers(0, 2 * h - 1))
    colour = np.array([draw(st.floats(0.2, 1.0)) for _ in range(3)], np.float32)
    rgb = np.zeros((h, 2 * h, 3), np.float32)
    rgb[i, j] = colour * np.float32(10.0 ** draw(st.floats(-2, 5)))
    return EnvMap(rgb, name=f"point{h}-{i}-{j}.exr"), (i, j)


@st.composite
def sun_maps(draw, lo=6, hi=20):
    """A grey sky of 1 with a sun of 1 to 4 equal pixels (a block at a random place) ``ratio`` x brighter."""
    h = draw(st.integers(lo, hi))
    i, j = draw(st.integers(0, h - 2)), draw(st.integers(0, 2 * h - 2))
    di, dj = draw(st.integers(1, 2)), draw(st.integers(1, 2))
    ratio = 10.0 ** draw(st.floats(0.3, 5.0))
    rgb = np.ones((h, 2 * h, 3), np.float32)
    rgb[i:i + di, j:j + dj] = np.float32(ratio)
    return EnvMap(rgb, name=f"sun{h}.exr"), [(a, b) for a in range(i, i + di) for b in range(j, j + dj)]


def _edges(x0, y0, x1, y1, k=33):
    t = np.linspace(0.0, 1.0, k)
    xs = np.concatenate([x0 + (x1 - x0) * t, np.full(k, x1), x1 - (x1 - x0) * t, np.full(k, x0)])
    ys = np.concatenate([np.full(k, y0), y0 + (y1 - y0) * t, np.full(k, y1), y1 - (y1 - y0) * t])
    return xs, ys


def _angle(d, centre):
    return np.arccos(np.clip(np.asarray(d) @ centre, -1.0, 1.0))


def _slack(bound):
    """The boundary is sampled at 33 points an edge: between two, the true farthest point is at most a chord's
    sagitta further, far below this."""
    return 1e-3 * bound + 1e-9


def pixel_bound(envmap, pixel) -> float:
    """Largest angle (rad) between the centre of lat-long pixel ``(i, j)`` and a point of the pixel."""
    h, w = envmap.shape
    i, j = pixel
    xs, ys = _edges(j, i, j + 1, i + 1)
    d, _ = envmap.projection.to_direction(xs, ys, h, w)
    b = float(_angle(d, envmap.directions[i, j]).max())
    return b + _slack(b)


def domain_bound(envmap, pixel) -> float:
    """Largest angle (rad) between the pixel's centre and a point of a sampling-domain cell that holds energy,
    or of the half rows above and below it (where a progressive light can land)."""
    sampler = Sampler(envmap)
    dom = sampler.domain
    n = dom.resolution
    lit = np.argwhere(sampler.cell_energy > 0)
    xs, ys = _edges(0.0, -0.5, 1.0, 1.5)           # the warp spreads a cell's mass half a row up and down
    u = (lit[:, 1:2] + xs[None]) / n
    v = np.clip((lit[:, 0:1] + ys[None]) / n, 0.0, 1.0)
    d = dom.to_direction(np.stack([u.ravel(), v.ravel()], axis=1))
    b = float(_angle(d, envmap.directions[pixel]).max())
    return b + _slack(b)


def midpoint_error(envmap) -> float:
    """Relative luminance error of the lat-long CDF baselines' midpoint rule in theta, the same for every row."""
    x = math.pi / (2 * envmap.shape[0])
    return x / math.sin(x) - 1.0


def check_energy(rgb, envmap, rel=EXACT, lum_abs=0.0):
    total = np.asarray(envmap.total_rgb, dtype=np.float64)
    err = np.abs(np.asarray(rgb, dtype=np.float64).sum(axis=0) - total)
    assert np.all(err <= rel * total + lum_abs), (err / total, rel)


def check_where(directions, rgb, envmap, pixel, bound):
    lit = luminance(np.asarray(rgb)) > 0
    assert lit.any()
    worst = float(_angle(np.asarray(directions)[lit], envmap.directions[pixel]).max())
    assert worst <= bound, (np.degrees(worst), np.degrees(bound))


def method_bound(method, envmap, pixel):
    return domain_bound(envmap, pixel) if method == "progressive" else pixel_bound(envmap, pixel)


def method_energy(method, envmap):
    """(relative, absolute) energy tolerance of a method's lights (module doc)."""
    if method in ("iid", "halton-latlong"):
        return EXACT, midpoint_error(envmap) * float(envmap.total_rgb @ LUMINANCE) * (1 + 1e-9)
    return EXACT, 0.0


def _write(tmp_path, envmap):
    path = tmp_path / envmap.name
    write_exr(path, envmap.rgb)
    return path


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*args, **kwargs)


def _lights_of(path):
    obj = json.loads(path.read_text())
    return (np.array([x["direction"] for x in obj["lights"]]), np.array([x["rgb"] for x in obj["lights"]]),
            [x.get("strong", False) for x in obj["lights"]])


# ------------------------------------------------------------------------------------------------ sample -n
def _options(draw, method):
    """The options a method takes on the command line: sequences, progressive's colour, iid's seed."""
    from envlights.sampling import SEQUENCES

    if method == "progressive":
        return {"sequence": draw(st.sampled_from(SEQUENCES)), "colour": draw(st.sampled_from(["simple",
                                                                                             "integration"]))}
    if method == "accurate":
        return {"sequence": draw(st.sampled_from(SEQUENCES))}
    if method == "iid":
        return {"seed": draw(st.integers(0, 2 ** 32))}
    return {}


@settings(max_examples=24, **SETTINGS)
@given(point_maps(), st.sampled_from(sorted(METHODS)), st.integers(1, 300), st.data())
def test_every_method_puts_a_point_light_where_it_is(case, method, n, data):
    envmap, pixel = case
    ls = _quiet(generate_lights, envmap, n, method=method, **_options(data.draw, method))
    assert len(ls) == n
    rel, lum = method_energy(method, envmap)
    check_energy(ls.rgb, envmap, rel, lum)
    check_where(ls.directions, ls.rgb, envmap, pixel, method_bound(method, envmap, pixel))


@settings(max_examples=12, **SETTINGS)
@given(sun_maps(), st.sampled_from(sorted(METHODS)), st.integers(1, 300))
def test_every_method_keeps_the_energy_of_a_sun_over_a_sky(case, method, n):
    envmap, _ = case
    ls = _quiet(generate_lights, envmap, n, method=method)
    rel, lum = method_energy(method, envmap)
    check_energy(ls.rgb, envmap, rel, lum)


@settings(max_examples=8, **SETTINGS)
@given(point_maps(6, 12), st.sampled_from(sorted(METHODS)), st.integers(1, 40),
       st.sampled_from([None, 1.0, 5.0, 30.0]))
def test_sample_command_on_a_point_map(case, method, n, radius):
    """The command: exit 0 and a light-set file that keeps the energy and the light's place (also clustered)."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        envmap, pixel = case
        path, out = _write(tmp_path, envmap), tmp_path / "l.json"
        args = ["sample", str(path), "-n", str(n), "--method", method, "-o", str(out)]
        if radius is not None:
            args += ["--cluster-radius", str(radius)]
        assert main(args) == 0
        d, rgb, _ = _lights_of(out)
        rel, lum = method_energy(method, envmap)
        check_energy(rgb, envmap, rel + 1e-9, lum)
        check_where(d, rgb, envmap, pixel, method_bound(method, envmap, pixel))


# ------------------------------------------------------------------------------------------------ strong / weak
@settings(max_examples=16, **SETTINGS)
@given(point_maps(), st.integers(1, 80), st.integers(1, 600))
def test_strong_weak_on_a_point_map_is_all_strong(case, n_strong, n_weak):
    """The point is the concentrated light: the strong lights carry all of it, the weak ones nothing."""
    envmap, pixel = case
    ls = _quiet(strong_weak, envmap, n_strong, n_weak)
    assert len(ls) == n_strong + n_weak and int(ls.strong.sum()) == n_strong
    check_energy(ls.rgb, envmap)
    check_energy(ls.rgb[ls.strong], envmap)
    check_where(ls.directions, ls.rgb, envmap, pixel, pixel_bound(envmap, pixel))


@settings(max_examples=16, **SETTINGS)
@given(sun_maps(), st.integers(1, 80), st.integers(1, 600))
def test_strong_weak_gives_the_sun_to_the_strong_lights(case, n_strong, n_weak):
    """A sun of equal pixels over a flat sky: the threshold is the sky's level, so the strong lights carry the sun
    above it (inside its pixels) whatever the split, and the weak part is nowhere above the threshold (to float32
    rounding of L tau / Y: a few ulps)."""
    envmap, sun = case
    ls = _quiet(strong_weak, envmap, n_strong, n_weak)
    check_energy(ls.rgb, envmap)
    tau = ls.extra["split"]["tau"]
    assert tau == pytest.approx(1.0, rel=1e-6)
    strong_map, weak_map = split_map(envmap, tau)
    assert weak_map.luminance.max() <= tau * (1 + 8 * EPS32)
    check_energy(ls.rgb[ls.strong], strong_map)
    lit = luminance(ls.rgb[ls.strong]) > 0
    d = ls.directions[ls.strong][lit]
    near = np.min([_angle(d, envmap.directions[p]) - pixel_bound(envmap, p) for p in sun], axis=0)
    assert np.all(near <= 0)


@settings(max_examples=6, **SETTINGS)
@given(st.one_of(point_maps(6, 12), sun_maps(6, 12)), st.integers(1, 30), st.integers(1, 200),
       st.sampled_from([None, 2.0, 20.0]))
def test_sample_strong_weak_command(case, n_strong, n_weak, radius):
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        envmap, _ = case
        path, out = _write(tmp_path, envmap), tmp_path / "l.json"
        args = ["sample", str(path), "--strong", str(n_strong), "--weak", str(n_weak), "-o", str(out)]
        if radius is not None:
            args += ["--cluster-radius", str(radius)]
        assert main(args) == 0
        _, rgb, strong = _lights_of(out)
        check_energy(rgb, envmap, EXACT + 1e-9)
        assert sum(strong) >= 1


# ------------------------------------------------------------------------------------------------ cluster
@settings(max_examples=12, **SETTINGS)
@given(point_maps(), st.sampled_from(["progressive", "accurate", "iid"]), st.integers(2, 400),
       st.floats(0.5, 40.0))
def test_clustering_keeps_a_point_light_in_place(case, method, n, radius):
    envmap, pixel = case
    ls = _quiet(generate_lights, envmap, n, method=method)
    c = cluster_lights(ls, radius)
    assert np.allclose(c.rgb.sum(axis=0), ls.rgb.sum(axis=0), rtol=1e-12, atol=0)
    check_where(c.directions, c.rgb, envmap, pixel, method_bound(method, envmap, pixel))


# ------------------------------------------------------------------------------------------------ cuts
@settings(max_examples=10, **SETTINGS)
@given(st.one_of(point_maps(), sun_maps()), st.integers(1, 400), st.integers(1, 64), st.integers(1, 24),
       st.integers(1, 8), st.integers(2, 32))
def test_cuts_of_a_point_map(case, pool, cuts, per_cut, rings, lut):
    """Every cut's list sums to the map's energy in its cap; on the one-pixel map its lights lie where the
    pool's can. (The empty cuts at the end of the list made np.add.reduceat index past its end.)"""
    envmap, where = case
    cuts = min(cuts, pool)
    c = angular_cuts(envmap, pool=pool, cuts=cuts, per_cut=per_cut, rings=rings, lut_size=lut)
    assert c.energy_error() <= 1e-12
    owner = np.repeat(np.arange(len(c)), c.counts)
    for k in range(len(c)):
        assert np.allclose(c.rgb[owner == k].sum(axis=0), c.cut_rgb[k], rtol=1e-12, atol=1e-300)
    assert np.all(c.cut_rgb <= np.asarray(envmap.total_rgb) * (1 + EXACT))      # total_rgb: float32 sums
    if isinstance(where, tuple):
        check_where(c.directions, c.rgb, envmap, where, domain_bound(envmap, where))


def test_a_lit_cap_without_pool_lights_gets_its_light_at_the_light():
    """A pool far from the point (all lights opposite it): a cap that holds the pixel but none of the pool
    carries its energy in one light at the lit pixels' centroid, here the pixel itself (was: the cap's axis)."""
    from envlights.lights import LightSet

    rgb = np.zeros((16, 32, 3), np.float32)
    rgb[5, 7] = 100.0
    envmap = EnvMap(rgb)
    d = envmap.directions[5, 7]
    pool = LightSet(np.tile(-d, (10, 1)), np.tile(envmap.total_rgb / 10, (10, 1)), np.full(10, 0.1))
    c = angular_cuts(envmap, pool=10, cuts=10, per_cut=2, pool_lights=pool)
    alone = c.pool_index < 0
    assert alone.any()
    assert np.all(_angle(c.directions[alone], d) <= 1e-6)
    assert c.energy_error() <= 1e-12


@settings(max_examples=4, **SETTINGS)
@given(point_maps(6, 12), st.integers(1, 300), st.integers(1, 40), st.integers(1, 16))
def test_cuts_command_on_a_point_map(case, pool, cuts, per_cut):
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        envmap, pixel = case
        path, out = _write(tmp_path, envmap), tmp_path / "c.npz"
        cuts = min(cuts, pool)
        assert main(["cuts", str(path), "--pool", str(pool), "--cuts", str(cuts), "--per-cut", str(per_cut),
                     "--lut-size", "16", "-o", str(out)]) == 0
        c = load_cuts(out)
        assert c.energy_error() <= 1e-6 and len(c) == cuts
        check_where(c.directions, c.rgb, envmap, pixel, domain_bound(envmap, pixel))


def test_cuts_command_on_a_point_map_at_the_defaults(tmp_path):
    """The issue's case: the defaults (pool 5000, 128 cuts) on a 64 x 128 map lit by one pixel."""
    rgb = np.zeros((64, 128, 3), np.float32)
    rgb[20, 37] = 1000.0
    envmap = EnvMap(rgb, name="point.exr")
    path, out = _write(tmp_path, envmap), tmp_path / "c.npz"
    assert main(["cuts", str(path), "-o", str(out)]) == 0
    c = load_cuts(out)
    assert c.counts[-1] == 0 and c.energy_error() <= 1e-6           # the last cuts hold no light
    check_where(c.directions, c.rgb, envmap, (20, 37), domain_bound(envmap, (20, 37)))


# ------------------------------------------------------------------------------------------------ video
def _sun6():
    rgb = np.ones((6, 12, 3), np.float32)
    rgb[0, 0] = 10.0
    return EnvMap(rgb, name="sun6.exr"), [(0, 0)]


@settings(max_examples=6, **SETTINGS)
@example(case=_sun6(), method="stable", filt="fir", n=1, exposure=[0.0, 2.0])      # found by this test
@example(case=_sun6(), method="progressive", filt="fir", n=3, exposure=[0.0, 0.0, 2.0, 0.0])
@given(st.one_of(point_maps(6, 12), sun_maps(6, 12)), st.sampled_from(["stable", "accurate", "progressive", "iid",
                                                                         "median-cut"]),
       st.sampled_from(["none", "fir", "one-euro", "kalman"]), st.integers(1, 24),
       st.lists(st.floats(0.0, 2.0), min_size=2, max_size=4))
def test_video_of_point_frames(case, method, filt, n, exposure):
    """A folder of frames of the map at several exposures (10^e): every line keeps its frame's energy and, on
    the one-pixel map, the light's place. (Found here: the FIR filter's negative taps drove a frame 100 x dimmer
    than the next one to zero power, and its flush centred a stream shorter than its delay on the wrong frames.)"""
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        envmap, where = case
        folder = tmp_path / "frames"
        folder.mkdir()
        totals = []
        for t, e in enumerate(exposure):
            frame = envmap.with_rgb(envmap.rgb * np.float32(10.0 ** e))
            write_exr(folder / f"f{t}.exr", frame.rgb)
            totals.append(frame)
        out = tmp_path / "v.jsonl"
        args = ["video", str(folder), "-n", str(n), "--method", method, "--filter", filt, "-o", str(out),
                "--progress", "off"]
        if method == "stable":
            args += ["--keys", str(min(2, n - 1))]
        assert main(args) == 0
        lines = out.read_text().splitlines()
        assert len(lines) == len(exposure)
        for line in lines:
            obj = json.loads(line)
            frame = totals[obj["frame"]]
            d = np.array([x["direction"] for x in obj["lights"]])
            rgb = np.array([x["rgb"] for x in obj["lights"]])
            rel, lum = (EXACT + 1e-9, 0.0)
            check_energy(rgb, frame, rel, lum)
            if isinstance(where, tuple):
                bound = pixel_bound(envmap, where) if method in ("accurate", "median-cut", "iid") else \
                    domain_bound(envmap, where) if method == "progressive" else np.pi / 2
                check_where(d, rgb, envmap, where, bound)


# ------------------------------------------------------------------------------------------------ bench quality
@settings(max_examples=3, **SETTINGS)
@given(st.one_of(point_maps(6, 10), sun_maps(6, 10)), st.sampled_from(sorted(METHODS)), st.integers(1, 16))
def test_bench_quality_on_point_maps(case, method, n):
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        envmap, _ = case
        path, out = _write(tmp_path, envmap), tmp_path / "q.json"
        assert main(["bench", "quality", str(path), "-n", str(n), "--methods", method, "--no-lights", "--quiet",
                     "--json", str(out)]) == 0
        res = json.loads(out.read_text())["per_map"][envmap.name][method][str(n)]
        rel = EXACT if method not in ("iid", "halton-latlong") else midpoint_error(envmap) + EXACT
        assert res["energy_error"] <= rel
        assert all(math.isfinite(res[k]) for k in ("E", "G8", "G32", "G128"))


def test_bench_quality_with_the_light_rows_on_a_point_map(tmp_path, capsys):
    """The issue's crash: the cuts, strong + weak and clustering rows on a map lit by one pixel."""
    rgb = np.zeros((16, 32, 3), np.float32)
    rgb[6, 11] = 500.0
    path = _write(tmp_path, EnvMap(rgb, name="point.exr"))
    assert main(["bench", "quality", str(path), "-n", "4", "--methods", "accurate,variance-min", "--quiet",
                 "--json", str(tmp_path / "q.json")]) == 0
    res = json.loads((tmp_path / "q.json").read_text())
    row = res["lights"]["point.exr"]
    assert row["cuts"]["energy_error"] <= 1e-12 and row["split"]["energy_error"] <= EXACT
    assert row["split"]["strong_share"] == pytest.approx(1.0, rel=1e-6)


def test_fir_flush_of_a_stream_shorter_than_its_delay_centres_each_output_on_its_frame():
    """Two frames through the 9-tap FIR (delay 4): each output is the taps over the frames with the first
    repeated into the past and the last into the future, centred on its own frame."""
    from envlights.temporal import FIRFilter

    f = FIRFilter()
    x = [np.array([1.0]), np.array([100.0])]
    assert f.push(x[0]) is None and f.push(x[1]) is None
    out = f.flush()
    assert len(out) == 2
    for t, y in enumerate(out):
        padded = [x[min(max(t + f.delay - k, 0), 1)] for k in range(len(f.taps))]
        assert y == pytest.approx(sum(b * v for b, v in zip(f.taps, padded)), rel=1e-12)


def test_cuts_of_a_map_without_light_are_empty():
    """The weak part of a point map holds nothing: its cuts are empty lists (they made Warp2D raise)."""
    rgb = np.zeros((8, 16, 3), np.float32)
    rgb[2, 3] = 50.0
    envmap = EnvMap(rgb)
    _, weak = split_map(envmap, 0.0)
    c = angular_cuts(weak, pool=100, cuts=16, per_cut=4)
    assert len(c) == 16 and c.counts.sum() == 0 and np.all(c.cut_rgb == 0) and c.energy_error() == 0.0


def test_render_strong_lights_and_cuts_of_a_point_map(tmp_path, capsys):
    """``render --cuts auto --strong K`` on a point map (the cuts of the empty weak part) and on a flat map (no
    strong part): an image, exit 0."""
    from gl_helpers import require_gl

    require_gl()                                             # missing GL: a failure with the install line
    for name, rgb in (("point.exr", np.zeros((16, 32, 3), np.float32)), ("flat.exr", np.ones((16, 32, 3), np.float32))):
        if name == "point.exr":
            rgb[5, 9] = 200.0
        path = _write(tmp_path, EnvMap(rgb, name=name))
        out = tmp_path / f"{name}.png"
        assert main(["render", "--env", str(path), "--strong", "2", "--cuts", "auto", "--size", "32x24",
                     "-o", str(out)]) == 0, capsys.readouterr().err
        assert out.stat().st_size > 0
