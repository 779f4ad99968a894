"""Big maps in bounded memory (issue 7, item 4): the energy-exact working reduction and what reads it.

Moderate sizes with a lowered ``EnvMap.WORKING_PIXELS`` exercise the path that 8192 x 4096 and 16384 x 8192 maps
take by default; the figures themselves (time, peak memory) are measured by ``envlights bench speed``.
"""
from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest

from envlights.bench import big_map
from envlights.bench._bigmaps import _run_case
from envlights.io import clamp_invalid
from envlights.lights import generate_lights
from envlights.maps import Angular, EnvMap, Fisheye, LatLong
from envlights.maps._reduce import reduce_latlong
from envlights.metrics import evaluate, ground_truth
from envlights.sphere import rotation_matrix

from conftest import MAPS

GEOMETRY = ("directions", "solid_angles", "_subsample_cache", "_lloyd_cache", "luminance")


def _exact_total(rgb, projection=None):
    """The map's integral in float64 from the full-resolution solid angles (the reference)."""
    m = EnvMap(rgb, projection)
    return (rgb.astype(np.float64) * m.solid_angles[..., None]).sum(axis=(0, 1))


def _energy(m):
    return (m.rgb.astype(np.float64) * m.solid_angles[..., None]).sum(axis=(0, 1))


@pytest.fixture(scope="module")
def city():
    from envlights.io import read_hdr

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_hdr(MAPS / "city.exr")          # 1024 x 512, with its sun


@pytest.fixture(scope="module")
def city2k(city):
    rgb = cv2.resize(city, (2048, 1024), interpolation=cv2.INTER_LINEAR)
    rgb[300, 1500] = (4e5, 3e5, 2e5)               # a one-pixel sun, off any 4 x 4 block's centre
    return rgb


@pytest.fixture
def low(monkeypatch):
    """Maps made in the test have a working size of 512 x 256."""
    monkeypatch.setattr(EnvMap, "WORKING_PIXELS", 512 * 256)


# ------------------------------------------------------------------------------------------------ the reduction
def test_block_reduction_keeps_every_blocks_energy(city2k, low):
    big = EnvMap(city2k, name="c")
    w = big.working
    assert w.shape == (256, 512) and w.source_shape == (1024, 2048) and w.is_latlong
    assert w.rgb.dtype == np.float32 and w.rotation is big.rotation
    # each reduced pixel holds exactly the energy of its 4 x 4 source block
    e_full = city2k.astype(np.float64) * big.projection.pixel_solid_angles(1024, 2048)[..., None]
    blocks = e_full.reshape(256, 4, 512, 4, 3).sum(axis=(1, 3))
    e_red = w.rgb.astype(np.float64) * w.solid_angles[..., None]
    np.testing.assert_allclose(e_red, blocks, rtol=2e-7, atol=1e-12 * blocks.max())
    # the sun's block has the sun's energy
    assert e_red[300 // 4, 1500 // 4].sum() >= e_full[300, 1500].sum()
    ref = _exact_total(city2k)
    np.testing.assert_allclose(_energy(w), ref, rtol=1e-7)
    np.testing.assert_allclose(w.total_rgb, ref, rtol=1e-5)        # float32 BLAS sums, as for any map
    np.testing.assert_allclose(big.total_rgb, ref, rtol=1e-5)


@pytest.mark.parametrize("size, height", [((1500, 750), 256), ((2048, 1024), 300), ((1000, 500), 333)])
def test_fractional_reduction_keeps_energy(city, size, height):
    """Sizes that are no multiple of the working size split source pixels between reduced pixels."""
    rgb = cv2.resize(city, size, interpolation=cv2.INTER_LINEAR)
    red = reduce_latlong(rgb, height)
    assert red.shape == (height, 2 * height, 3)
    sa = LatLong().pixel_solid_angles(height, 2 * height)
    np.testing.assert_allclose((red.astype(np.float64) * sa[..., None]).sum(axis=(0, 1)), _exact_total(rgb),
                               rtol=1e-7)
    # and locally: the upper third of the reduced map holds the energy of the same band of the sphere
    k = height // 3                   # reduced rows [0, k) cover theta in [0, pi k / height)
    band = (red[:k].astype(np.float64) * sa[:k, :, None]).sum(axis=(0, 1))
    h_in = size[1]
    x = k * h_in / height                                  # the band's edge in source rows
    i = int(np.floor(x))
    src = LatLong().pixel_solid_angles(h_in, size[0])[..., None] * rgb.astype(np.float64)
    edge_row = src[i].sum(axis=0)
    # source row i is split at x: its part inside the band, by solid angle (cos theta)
    th = np.pi * np.array([i, x, i + 1]) / h_in
    frac = (np.cos(th[0]) - np.cos(th[1])) / (np.cos(th[0]) - np.cos(th[2]))
    np.testing.assert_allclose(band, src[:i].sum(axis=(0, 1)) + frac * edge_row, rtol=1e-7)


@pytest.mark.parametrize("projection", [Fisheye(), Fisheye(cx=500.3, cy=505.0, radius=480.0, model="equisolid"),
                                        Angular(), Fisheye(fov=200.0, radius=400.0)])
def test_fisheye_and_probe_reduction_keep_energy(city, projection, monkeypatch):
    rgb = np.ascontiguousarray(city[:, 100:612])
    ref = _exact_total(rgb, projection)
    monkeypatch.setattr(EnvMap, "WORKING_PIXELS", 100 * 100)
    big = EnvMap(rgb, projection)
    w = big.working
    b = 6                                          # 512 x 512 -> ceil(512 / 6)^2 = 86^2 pixels
    assert w.shape == (86, 86) and w.projection.kind == projection.kind
    cx, cy, r = projection.geometry(512, 512)
    assert w.projection.geometry(86, 86) == pytest.approx((cx / b, cy / b, r / b))
    np.testing.assert_allclose(_energy(w), ref, rtol=1e-7)
    np.testing.assert_allclose(big.total_rgb, ref, rtol=1e-5)
    # the reduced solid angles are the source's, block by block: the covered part of the sphere is kept
    full_sa = EnvMap(rgb, projection).solid_angles
    assert w.solid_angles.sum() == pytest.approx(full_sa.sum(), rel=1e-12)
    assert not any(k in big.__dict__ for k in GEOMETRY)


# ------------------------------------------------------------------------------------------------ the samplers
@pytest.mark.parametrize("method", ["progressive", "accurate", "median-cut"])
def test_lights_of_a_big_map_are_those_of_its_reduction(city2k, low, method):
    big = EnvMap(city2k, name="c")
    plain = EnvMap(big.working.rgb, name="c")        # the reduced pixels as an ordinary map
    opts = {"iterations": 10} if method == "accurate" else {}     # the same iterations both ways, fewer
    a = generate_lights(big, 64, method, **opts)
    b = generate_lights(plain, 64, method, **opts)
    np.testing.assert_allclose(a.directions, b.directions, atol=1e-12)
    np.testing.assert_allclose(a.rgb.sum(axis=0), big.total_rgb, rtol=1e-5)    # energy of the full map
    if method != "progressive":                      # 'simple' colours are read in the full-resolution pixels
        # accurate's power fit keeps each map's own total_rgb (float32 sums of the full and of the reduced pixels,
        # 1e-7 apart), so the powers agree to that rounding, not to float64's
        np.testing.assert_allclose(a.rgb, b.rgb, rtol=1e-6 if method == "accurate" else 1e-9, atol=1e-12)
    assert not any(k in big.__dict__ for k in GEOMETRY), sorted(big.__dict__)


def test_simple_colour_is_read_at_full_resolution(city2k, low):
    """'simple' colours are the full-resolution pixel in the light's direction, not the working map's block
    average. A bright patch of 64 x 64 pixels is a checkerboard of single red and blue pixels of one luminance:
    each 4 x 4 block of the working map averages it to purple (blue:red 3:1 and red:blue 1:3 both far from
    pure), while every light on the patch must be red or blue (the other of the two under 15 % of its own: what
    the set's zero-luminance colour balance may add)."""
    rgb = city2k.copy()
    y = 20.0 * float(rgb.max())
    checker = (np.add.outer(np.arange(64), np.arange(64)) % 2).astype(bool)
    patch = np.where(checker[..., None], [y / 0.2126, 0.0, 0.0], [0.0, 0.0, y / 0.0722]).astype(np.float32)
    rgb[200:264, 1200:1264] = patch
    big = EnvMap(rgb, name="c")
    assert big.working.shape == (256, 512)
    lights = generate_lights(big, 64, "progressive")
    full = big.lookup(lights.directions)
    on = (full[:, 1] == 0) & ((full[:, 0] == np.float32(y / 0.2126)) | (full[:, 2] == np.float32(y / 0.0722)))
    assert on.sum() >= 16
    assert {bool(x) for x in full[on, 0] > 0} == {True, False}             # red and blue lights both
    red_blue = lights.rgb[on][:, [0, 2]]
    purity = red_blue.min(axis=1) / red_blue.max(axis=1)
    assert purity.max() < 0.15, purity
    np.testing.assert_array_equal(full, EnvMap(rgb).lookup(lights.directions))


def test_rotated_and_new_frames_of_a_big_map(city2k, low):
    big = EnvMap(city2k, name="c")
    big.working
    rot = rotation_matrix(30.0, 10.0, 0.0)
    turned = big.rotated(rot)
    assert turned.working.shape == (256, 512)
    np.testing.assert_allclose(turned.working.rotation, rot)
    a = generate_lights(turned, 32, "accurate", iterations=10)
    b = generate_lights(EnvMap(big.working.rgb, rotation=rot), 32, "accurate", iterations=10)
    np.testing.assert_allclose(a.directions, b.directions, atol=1e-12)
    # a video frame: the new frame's working map is its own pixels, reduced
    frame = big.with_rgb(city2k * np.float32(2.0))
    np.testing.assert_allclose(frame.working.rgb, 2.0 * big.working.rgb, rtol=1e-6)
    np.testing.assert_allclose(frame.total_rgb, 2.0 * big.total_rgb, rtol=1e-6)


def test_to_latlong_of_a_big_map_is_its_working_map(city2k, low):
    big = EnvMap(city2k, name="c")
    assert big.to_latlong() is big.working
    assert big.to_latlong(2048) is big                       # asked for the full width: the map itself


def test_reduced_path_is_as_accurate_as_the_full_path(city, monkeypatch):
    """Against the exact ground truth of the full map, lights from the reduced map err as the full path's do."""
    full = EnvMap(city, name="city")
    truth = ground_truth(full, exponents=(8,))
    monkeypatch.setattr(EnvMap, "WORKING_PIXELS", 512 * 256)
    reduced = EnvMap(city, name="city")
    assert reduced.working.shape == (256, 512)
    for method in ("progressive", "accurate"):
        e_full = evaluate(generate_lights(full, 64, method), truth)
        e_red = evaluate(generate_lights(reduced, 64, method), truth)
        for key in ("E", "G8"):
            assert abs(e_red[key] - e_full[key]) <= 0.1 * e_full[key] + 2e-4, (method, key, e_full[key], e_red[key])


# ------------------------------------------------------------------------------------------------ memory
def test_clamp_invalid_in_place_and_copy():
    rgb = np.ones((40, 30, 3), np.float32)
    rgb[3, 4] = (np.nan, -1.0, np.inf)
    keep = rgb.copy()
    with pytest.warns(Warning, match="clamped 3 pixel value"):
        out = clamp_invalid(rgb, "x")
    assert out is not rgb and np.array_equal(rgb, keep, equal_nan=True)       # the caller's array untouched
    assert np.all(out[3, 4] == 0) and out.sum() == 40 * 30 * 3 - 3
    with pytest.warns(Warning, match="1 NaN or infinite"):
        own = clamp_invalid(keep[:, :, :1].copy(), "y", copy=False)
    assert np.isfinite(own).all()
    with pytest.warns(Warning):
        same = clamp_invalid(keep, "z", copy=False)
    assert same is keep and np.all(keep[3, 4] == 0)


def test_peak_memory_of_sample_on_a_4096_map(tmp_path):
    """``envlights sample`` on a 4096 x 2048 EXR stays within 4 x its float32 pixels + 1 GiB (issue 7).

    Before the working reduction the peak was about 28 x the float32 pixels (2.6 GiB here)."""
    path = big_map(4096, tmp_path)
    f32 = 4096 * 2048 * 3 * 4
    res = _run_case(path, "accurate", 64, tmp_path / "lights.json", extra=("--iterations", "10"))
    assert res["peak"] is not None and res["peak"] > f32          # it did read the map
    assert res["peak"] <= 4 * f32 + (1 << 30), res["peak"] / 2 ** 30
    lights = __import__("json").loads((tmp_path / "lights.json").read_text())
    assert len(lights["lights"]) == 64


def test_exr_reads_every_channel_layout_to_float32_rgb(tmp_path):
    """RGB, RGBA, half, a default layer beside another, a single named layer, mixed pixel types: the right pixels."""
    import OpenEXR

    from envlights.io import read_hdr

    rng = np.random.default_rng(1)
    a = rng.random((5, 8, 4)).astype(np.float32)
    hdr = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    planes = {c: np.ascontiguousarray(a[..., k]) for k, c in enumerate("RGBA")}
    files = {
        "rgb": {"RGB": np.ascontiguousarray(a[..., :3])},
        "rgba": {"RGBA": a},
        "half": {"RGB": a[..., :3].astype(np.float16)},
        "layers": {**{c: planes[c] for c in "RGB"}, **{f"diffuse.{c}": planes[c] * 2 for c in "RGB"}, "Z": planes["A"]},
        "only_layer": {f"diffuse.{c}": planes[c] for c in "RGB"},
        "mixed": {"R": planes["R"], "G": planes["G"].astype(np.float16), "B": planes["B"]},
    }
    for name, channels in files.items():
        with OpenEXR.File(hdr, channels) as f:
            f.write(str(tmp_path / f"{name}.exr"))
        got = read_hdr(tmp_path / f"{name}.exr")
        want = a[..., :3].copy()
        if name == "half":
            want = want.astype(np.float16).astype(np.float32)
        elif name == "mixed":
            want[..., 1] = want[..., 1].astype(np.float16)
        assert got.dtype == np.float32 and got.shape == (5, 8, 3) and got.flags.c_contiguous
        np.testing.assert_array_equal(got, want, err_msg=name)
