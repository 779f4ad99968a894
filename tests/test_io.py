"""HDR input: formats, projections, and a clear one-line error for each kind of bad input."""
import warnings

import numpy as np
import OpenEXR
import pytest

from envlights.maps import EnvMap
from envlights.errors import EnvlightsError, EnvlightsWarning
from envlights.io import read_hdr, write_exr, write_hdr
from envlights.maps import Angular, Fisheye

from conftest import MAPS


def grad(h=16, w=32):
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([x + 1.0, y + 1.0, x + y + 1.0], -1).astype(np.float32)


@pytest.mark.parametrize("suffix,half,tol", [(".exr", False, 0), (".exr", True, 2e-3), (".pfm", False, 0),
                                             (".hdr", False, 0)])
def test_formats_roundtrip(tmp_path, suffix, half, tol):
    img = grad()
    p = tmp_path / f"m{suffix}"
    write_exr(p, img, half=half) if suffix == ".exr" else write_hdr(p, img)
    back = read_hdr(p)
    assert back.shape == img.shape and back.dtype == np.float32
    # RGBE keeps 8 mantissa bits of the pixel's largest channel: error within one step of it
    atol = img.max(-1, keepdims=True) / 128 if suffix == ".hdr" else 0
    assert np.allclose(back, img, rtol=tol, atol=atol)


def test_exr_rgba_and_separate_channels(tmp_path):
    img = grad()
    p = tmp_path / "rgba.exr"
    rgba = np.concatenate([img, np.ones_like(img[..., :1])], -1)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGBA": rgba}) as f:
        f.write(str(p))
    assert np.array_equal(read_hdr(p), img)
    p2 = tmp_path / "sep.exr"
    chans = {c: np.ascontiguousarray(img[..., k]).astype(np.float16) for k, c in enumerate("RGB")}
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, chans) as f:
        f.write(str(p2))
    assert np.allclose(read_hdr(p2), img, rtol=2e-3)


def test_real_map_reads_and_warns_about_negative_pixels():
    with pytest.warns(EnvlightsWarning, match=r"city.exr: clamped \d+ pixel value\(s\) to 0 \(0 NaN or infinite, \d+ negative\)"):
        rgb = read_hdr(MAPS / "city.exr")
    assert rgb.shape == (512, 1024, 3) and rgb.min() >= 0


def test_nan_inf_negative_are_clamped_and_counted(tmp_path):
    img = grad()
    img[0, 0] = [np.nan, 1, 1]
    img[1, 1, 2] = np.inf
    img[2, 2, 0] = -5
    p = tmp_path / "bad.exr"
    write_exr(p, img)
    with pytest.warns(EnvlightsWarning, match=r"clamped 3 pixel value\(s\) to 0 \(2 NaN or infinite, 1 negative\)"):
        back = read_hdr(p)
    assert back[0, 0, 0] == 0 and back[1, 1, 2] == 0 and back[2, 2, 0] == 0 and np.isfinite(back).all()


@pytest.mark.parametrize("make,message", [
    (lambda p: None, r"missing\.exr: no such file"),
    (lambda p: p.write_text("x"), r"unknown image format '\.png'"),
    (lambda p: p.write_bytes(b"not an exr at all"), r"not a readable OpenEXR file"),
    (lambda p: p.write_bytes(b"#?RADIANCE\ngarbage"), r"damaged Radiance header"),
])
def test_bad_files(tmp_path, make, message):
    name = {r"missing\.exr: no such file": "missing.exr", r"unknown image format '\.png'": "a.png",
            r"not a readable OpenEXR file": "broken.exr", r"damaged Radiance header": "broken.hdr"}[message]
    p = tmp_path / name
    make(p)
    with pytest.raises(EnvlightsError, match=message) as err:
        EnvMap.from_file(p)
    assert "\n" not in str(err.value) and name in str(err.value)


def test_wrong_channel_count(tmp_path):
    p = tmp_path / "depth.exr"
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"Z": np.ones((8, 16), np.float32)}) as f:
        f.write(str(p))
    with pytest.raises(EnvlightsError, match=r"depth.exr: expected RGB or RGBA channels, found 1 channel\(s\): Z"):
        read_hdr(p)
    import cv2                                  # a grey PFM (and OpenEXR Y) is grey light: replicated to RGB
    p2 = tmp_path / "grey.pfm"
    cv2.imwrite(str(p2), np.full((8, 16), 0.5, np.float32))
    assert np.array_equal(read_hdr(p2), np.full((8, 16, 3), 0.5, np.float32))


def test_latlong_must_be_two_to_one(tmp_path):
    p = tmp_path / "square.exr"
    write_exr(p, np.ones((16, 16, 3), np.float32))
    with pytest.raises(EnvlightsError, match=r"square.exr: a lat-long map must be 2:1 \(width = 2 x height\), got 16 x 16"):
        EnvMap.from_file(p)
    EnvMap.from_file(p, projection="fisheye")          # square is fine for a fisheye


def test_all_black_map(tmp_path):
    p = tmp_path / "black.exr"
    write_exr(p, np.zeros((16, 32, 3), np.float32))
    with pytest.raises(EnvlightsError, match=r"black.exr: the map is black"):
        EnvMap.from_file(p)


def test_total_rgb_of_constant_maps_is_the_covered_solid_angle():
    c = np.array([0.5, 1.0, 2.0])
    ll = EnvMap(np.ones((32, 64, 3), np.float32) * c.astype(np.float32))
    assert np.allclose(ll.total_rgb, 4 * np.pi * c, rtol=1e-6)
    for model in ("equidistant", "equisolid"):
        fe = EnvMap(np.ones((200, 200, 3), np.float32) * c.astype(np.float32), Fisheye(model=model))
        assert np.allclose(fe.total_rgb, 2 * np.pi * c, rtol=2e-3)
    an = EnvMap(np.ones((200, 200, 3), np.float32) * c.astype(np.float32), Angular())
    # the probe's pixels cover the whole sphere: their solid angles (float64) sum to 4 pi to rounding ...
    np.testing.assert_allclose(an.solid_angles.sum(), 4 * np.pi, rtol=1e-6)
    # ... and total_rgb is that sum times c, summed in float32 by BLAS: 40000 terms, each SIMD lane (>= 8 of them)
    # adding at most 5000 in sequence, so at most 5000 float32 roundings (5000 x 2^-24 = 3e-4) in the worst case
    np.testing.assert_allclose(an.total_rgb, 4 * np.pi * c, rtol=3e-4)


def test_fisheye_and_angular_follow_conventions():
    fe = Fisheye(cx=50, cy=50, radius=50, fov=180, model="equidistant")
    d, inside = fe.to_direction(np.array([50.0, 100.0, 50.0, 75.0]), np.array([50.0, 50.0, 0.0, 50.0]), 100, 100)
    assert np.allclose(d[0], [0, 1, 0]) and np.allclose(d[1], [1, 0, 0], atol=1e-12)
    assert np.allclose(d[2], [0, 0, -1], atol=1e-12)                  # image top edge is -z
    assert np.allclose(d[3], [np.sin(np.pi / 4), np.cos(np.pi / 4), 0])  # equidistant: half radius = 45 degrees
    es = Fisheye(cx=50, cy=50, radius=50, fov=180, model="equisolid")
    d, _ = es.to_direction(np.array([50 + 50 * np.sin(np.pi / 8) / np.sin(np.pi / 4)]), np.array([50.0]), 100, 100)
    assert np.allclose(d[0], [np.sin(np.pi / 4), np.cos(np.pi / 4), 0])
    an = Angular(cx=50, cy=50, radius=50)
    d, _ = an.to_direction(np.array([50.0, 75.0, 50.0]), np.array([50.0, 50.0, 25.0]), 100, 100)
    assert np.allclose(d, [[0, 0, -1], [1, 0, 0], [0, 1, 0]], atol=1e-12)   # centre -z, right +x, up +y
    for proj in (fe, es, an):
        x, y = np.meshgrid(np.linspace(5, 95, 30), np.linspace(5, 95, 30))
        dd, ok = proj.to_direction(x.ravel(), y.ravel(), 100, 100)
        bx, by, valid = proj.to_pixel(dd[ok], 100, 100)
        assert np.allclose(bx, x.ravel()[ok], atol=1e-6) and np.allclose(by, y.ravel()[ok], atol=1e-6)


def test_rotation_of_a_map_moves_its_light():
    rgb = np.full((32, 64, 3), 1e-3, np.float32)
    rgb[16, 0] = 1e3                                          # a bright texel near direction (0, 0, -1)
    m = EnvMap(rgb)
    r = m.rotated(np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float))   # turns -z to +x
    d0 = m.directions[16, 0]
    assert np.allclose(r.lookup([r.rotation @ d0])[0], 1e3)
    assert np.isclose(m.total_luminance, r.total_luminance)


def test_to_latlong_conserves_energy_for_fisheye():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rgb = np.random.default_rng(0).random((120, 120, 3)).astype(np.float32)
    fe = EnvMap(rgb, Fisheye())
    ll = fe.to_latlong(128)
    assert ll.shape == (64, 128)
    assert np.allclose(ll.total_rgb, fe.total_rgb, rtol=1e-3)
    assert ll.rgb[40:].max() == 0          # nothing below the horizon


def test_temporaries_of_killed_writers_are_removed_and_nothing_else(tmp_path):
    import os
    import tempfile

    from envlights.io import remove_stale_temporaries
    from envlights.io._temporaries import _temp_affixes

    out = tmp_path / "map05.json"
    out.write_text("{}")
    prefix, suffix = _temp_affixes(str(out), str(out))
    fd, stale = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=tmp_path)   # what a SIGKILLed writer leaves
    os.close(fd)
    keep = [tmp_path / ".other.json.abc.tmp.json", tmp_path / ".map05.json.notes", tmp_path / "map05.usda"]
    for k in keep:
        k.write_text("x")
    assert remove_stale_temporaries(out) == 1
    assert not os.path.exists(stale) and out.exists() and all(k.exists() for k in keep)
