"""HDR video in: frame sources (synthetic, folders, video files, cameras), calibration, the ``video`` command."""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from envlights.errors import EnvlightsError
from envlights.video import SCENES, Frame, FrameSource, SyntheticSource, parse_synthetic

from video_helpers import _frames, _quiet, _write_frames, _write_yuv_video


# ------------------------------------------------------------------------------------------------ synthetic
@pytest.mark.parametrize("scene", SCENES)
def test_synthetic_scenes_are_frame_sources_sharing_one_geometry(scene):
    src = _quiet(parse_synthetic, f"synthetic:{scene}?frames=5&width=64")
    assert isinstance(src, FrameSource) and src.length == 5 and src.fps == 22.0
    frames = _frames(src)
    assert [f.index for f in frames] == list(range(5))
    assert np.allclose([f.time for f in frames], np.arange(5) / 22.0)
    assert all(isinstance(f, Frame) and f.envmap.shape == (32, 64) for f in frames)
    assert all(f.envmap.solid_angles is frames[0].envmap.solid_angles for f in frames)
    assert frames[3].name == f"synthetic:{scene}#3"
    again = _frames(_quiet(parse_synthetic, f"synthetic:{scene}?frames=5&width=64"))
    assert all(np.array_equal(a.envmap.rgb, b.envmap.rgb) for a, b in zip(frames, again))   # reproducible


def test_synthetic_turn_about_y_moves_the_map_by_the_step():
    src = _quiet(SyntheticSource, "turn", frames=21, width=360, degrees_per_frame=2.0)
    frames = _frames(src)
    first, last = frames[0].envmap, frames[20].envmap
    # a turn of 40 degrees about +y: the map shifts by 40 columns of 360, energy conserved
    assert last.total_luminance == pytest.approx(first.total_luminance, rel=1e-5)
    assert np.allclose(np.roll(first.rgb, -40, axis=1), last.rgb, rtol=1e-4, atol=1e-6)
    # the shortcut for +y (a shift of u) is the general rotation's lookup
    general = src._lookup(src._maps[0], *src._turned_uv(src.rotation(20)))
    assert np.allclose(general, last.rgb, rtol=1e-3, atol=1e-5)
    # the map shows in direction R d what it showed in d: a bright pixel's direction turns by the rotation
    i, j = np.unravel_index(np.argmax(first.luminance), first.shape)
    d0 = first.directions[i, j]
    r = src.rotation(20)
    i2, j2 = np.unravel_index(np.argmax(last.luminance), last.shape)
    assert np.degrees(np.arccos(np.clip(last.directions[i2, j2] @ (r @ d0), -1, 1))) < 1.5


def test_synthetic_lamp_steps_and_crossfade_ramps():
    lamp = _frames(_quiet(SyntheticSource, "lamp", frames=8, width=64, period=2, power=1.5))
    y = np.array([f.envmap.total_luminance for f in lamp])
    on = y[[0, 1, 4, 5]]
    off = y[[2, 3, 6, 7]]
    assert np.allclose(on, on[0]) and np.allclose(off, off[0])
    assert on[0] / off[0] == pytest.approx(2.5, rel=0.02)          # the lamp adds 1.5 x the map's luminance
    fade = _quiet(SyntheticSource, "crossfade", frames=10, width=64, hold=2, fade=4)
    assert [fade.fade_weight(t) for t in range(13)] == pytest.approx(
        [0, 0, 0, 0.25, 0.5, 0.75, 1, 1, 1, 0.75, 0.5, 0.25, 0])


def test_synthetic_moving_light_keeps_its_power_and_moves_by_the_step():
    src = _quiet(SyntheticSource, "moving-light", frames=3, width=128, degrees_per_frame=5.0)
    d0, d1 = src.light_direction(0), src.light_direction(1)
    assert np.degrees(np.arccos(d0 @ d1)) == pytest.approx(5.0, abs=1e-6)
    y = [f.envmap.total_luminance for f in _frames(src)]
    assert np.allclose(y, y[0], rtol=2e-3)
    assert y[0] == pytest.approx(2 * src.map_luminance, rel=0.02)     # power 1: the light doubles the map


def test_synthetic_static_noise_has_the_stated_size():
    src = _quiet(SyntheticSource, "static", frames=2, width=128, noise=0.05, jitter=0.0)
    a, b = (f.envmap.rgb for f in _frames(src))
    ref = src.render(0)                                                # no rng: the noiseless frame
    rel = (a[ref > 1e-3] / ref[ref > 1e-3]) - 1
    assert np.std(rel) == pytest.approx(0.05, rel=0.05) and abs(np.mean(rel)) < 0.005
    assert not np.array_equal(a, b)


def test_synthetic_fisheye_is_the_upper_hemisphere_of_the_map():
    fish = _frames(_quiet(SyntheticSource, "static", frames=1, projection="fisheye", width=96, noise=0, jitter=0))[0]
    assert fish.envmap.projection.kind == "fisheye" and fish.envmap.shape == (96, 96)
    ll = _frames(_quiet(SyntheticSource, "static", frames=1, width=192, noise=0, jitter=0))[0].envmap
    up = ll.directions[..., 1] > 0
    upper = (ll.solid_angles * ll.luminance * up).sum()
    assert fish.envmap.total_luminance == pytest.approx(upper, rel=0.02)
    # the pixel looking at a direction shows what the lat-long map shows there (smooth part of the sky)
    d = np.array([0.3, 0.8, -0.2]) / np.linalg.norm([0.3, 0.8, -0.2])
    assert fish.envmap.lookup(d) == pytest.approx(ll.lookup(d), rel=0.1)


def test_synthetic_frames_are_made_lazily_in_constant_memory():
    src = _quiet(SyntheticSource, "static", frames=10_000, width=32)
    it = iter(src)
    _frames(it, 5)                                  # warm up: caches, first frame
    tracemalloc.start()
    for _ in range(300):
        next(it)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 20 * 32 * 16 * 3 * 4             # a few frames' worth, not 300


def test_synthetic_bad_options_get_one_line_errors():
    for spec, text in (("synthetic:nope", "unknown synthetic scene"), ("synthetic:turn?axis=w", "axis"),
                       ("synthetic:turn?frames=0", "frames"), ("synthetic:turn?bogus=1", "bogus"),
                       ("synthetic:static?projection=angular", "latlong or fisheye")):
        with pytest.raises(EnvlightsError, match=text) as exc:
            _quiet(parse_synthetic, spec)
        assert "\n" not in str(exc.value)


# ------------------------------------------------------------------------------------------------ video files
def _pq_signal(y):
    """SMPTE ST 2084 inverse EOTF, from the standard's constants (cd/m2 -> signal)."""
    m1, m2 = 2610 / 16384, 2523 / 4096 * 128
    c1, c2, c3 = 3424 / 4096, 2413 / 4096 * 32, 2392 / 4096 * 32
    p = (np.asarray(y, dtype=np.float64) / 10000.0) ** m1
    return ((c1 + c2 * p) / (1 + c3 * p)) ** m2


def _pq_linear(e):
    """SMPTE ST 2084 EOTF (signal -> cd/m2)."""
    m1, m2 = 2610 / 16384, 2523 / 4096 * 128
    c1, c2, c3 = 3424 / 4096, 2413 / 4096 * 32, 2392 / 4096 * 32
    p = np.asarray(e, dtype=np.float64) ** (1 / m2)
    return 10000.0 * (np.maximum(p - c1, 0) / (c2 - c3 * p)) ** (1 / m1)


def _hlg_scene(e):
    """ITU-R BT.2100 HLG inverse OETF (signal -> relative scene light in [0, 1])."""
    a = 0.17883277
    b = 1 - 4 * a
    c = 0.5 - a * np.log(4 * a)
    e = np.asarray(e, dtype=np.float64)
    return np.where(e <= 0.5, e * e / 3.0, (np.exp((e - c) / a) + b) / 12.0)


def _srgb_linear(v):
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _rgb_to_xyz(xy):
    """RGB -> XYZ matrix of primaries ``xy`` (r, g, b) and the D65 white (SMPTE RP 177)."""
    xy = np.asarray(xy, dtype=np.float64)
    prim = np.stack([xy[:, 0] / xy[:, 1], np.ones(3), (1 - xy[:, 0] - xy[:, 1]) / xy[:, 1]])
    w = np.array([0.3127 / 0.3290, 1.0, (1 - 0.3127 - 0.3290) / 0.3290])
    return prim * np.linalg.solve(prim, w)


BT709_XY = [(0.640, 0.330), (0.300, 0.600), (0.150, 0.060)]
BT2020_XY = [(0.708, 0.292), (0.170, 0.797), (0.131, 0.046)]
M2020_TO_709 = np.linalg.solve(_rgb_to_xyz(BT709_XY), _rgb_to_xyz(BT2020_XY))


def _grey_bands(codes, h=16, w=32, bits=10):
    """One frame of vertical bands of Y' codes, neutral chroma."""
    y = np.repeat(np.asarray(codes), w // len(codes))[None, :].repeat(h, axis=0)
    mid = 2 ** (bits - 1)
    cb = np.full((h // 2, w // 2), mid)
    return y, cb, cb.copy()


def _band_values(src):
    frames = _frames(src)
    assert frames, "no frames decoded"
    rgb = frames[0].envmap.rgb
    return frames, rgb[0, ::8]                     # one pixel of each 8-pixel band


def test_pq_video_decodes_code_values_to_st2084_light(tmp_path):
    from envlights.video import open_source

    codes = [64, 300, 502, 940]                     # 10-bit limited range: 64 is black, 940 is signal 1.0
    path = tmp_path / "pq.mkv"
    _write_yuv_video(path, [_grey_bands(codes)] * 2, trc=16)
    src = open_source(path)
    frames, bands = _band_values(src)
    expected = _pq_linear((np.array(codes) - 64) / 876.0)
    assert expected[2] == pytest.approx(92.246, abs=1e-3) and expected[3] == pytest.approx(10000.0)
    assert np.allclose(bands, expected[:, None], rtol=1e-4, atol=1e-4)       # grey: R = G = B in any primaries
    assert src.colour_info == {"transfer": "pq", "primaries": "bt2020"}
    assert len(frames) == 2 and frames[1].time == pytest.approx(1 / 22, abs=2e-3)


def test_hevc_hlg_video_decodes_to_bt2100_scene_light(tmp_path):
    from envlights.video import open_source

    codes = [64, 283, 502, 940]
    path = tmp_path / "hlg.mkv"      # Matroska, no B-frames: x265's reordered timestamps made the mp4 mux flaky
    _write_yuv_video(path, [_grey_bands(codes)], trc=18, codec="libx265",
                     options={"x265-params": "lossless=1:log-level=error:bframes=0"})
    _, bands = _band_values(open_source(path))
    expected = 1000.0 * _hlg_scene((np.array(codes) - 64) / 876.0)          # 1.0 -> the 1000 cd/m2 nominal peak
    assert expected[2] == pytest.approx(1000 / 12, rel=1e-9)
    assert np.allclose(bands, expected[:, None], rtol=1e-4, atol=1e-4)


def test_pq_colour_goes_through_the_bt2020_matrix_and_primaries(tmp_path):
    from envlights.video import open_source

    # a colour in linear BT.709 (inside both gamuts) encoded as a PQ BT.2020 Y'CbCr stream, by the standards
    rgb709 = np.array([40.0, 120.0, 15.0])
    rgb2020 = np.linalg.solve(M2020_TO_709, rgb709)
    e = _pq_signal(rgb2020)
    kr, kb = 0.2627, 0.0593
    y = kr * e[0] + (1 - kr - kb) * e[1] + kb * e[2]
    cb, cr = (e[2] - y) / (2 * (1 - kb)), (e[0] - y) / (2 * (1 - kr))
    codes = [np.rint((219 * y + 16) * 4), np.rint((224 * cb + 128) * 4), np.rint((224 * cr + 128) * 4)]
    h, w = 16, 32
    planes = (np.full((h, w), codes[0]), np.full((h // 2, w // 2), codes[1]), np.full((h // 2, w // 2), codes[2]))
    path = tmp_path / "colour.mkv"
    _write_yuv_video(path, [planes], trc=16)
    got = _frames(open_source(path))[0].envmap.rgb[5, 5]
    # the codes decoded by the standards' formulas: limited range, inverse NCL matrix, PQ EOTF, 2020 -> 709
    yq, cbq, crq = codes[0] / 4 / 219 - 16 / 219, (codes[1] / 4 - 128) / 224, (codes[2] / 4 - 128) / 224
    r, b = yq + 2 * (1 - kr) * crq, yq + 2 * (1 - kb) * cbq
    g = (yq - kr * r - kb * b) / (1 - kr - kb)
    expected = M2020_TO_709 @ _pq_linear(np.array([r, g, b]))
    assert got == pytest.approx(expected, rel=1e-3)
    assert got == pytest.approx(rgb709, rel=0.03)                             # 10-bit PQ steps: about 1 %


def _colour_direct(transfer, signal):
    """colour-science's function on float64 signals, as envlights.video.to_linear scales it (cd/m2; gamma22 and
    linear are plain powers there)."""
    import colour

    m = colour.models
    return {"pq": lambda v: m.eotf_ST2084(v), "hlg": lambda v: 1000.0 * m.oetf_inverse_BT2100_HLG(v),
            "srgb": lambda v: 100.0 * m.eotf_sRGB(v), "bt709": lambda v: 100.0 * m.oetf_inverse_BT709(v),
            "bt1886": lambda v: 100.0 * m.eotf_BT1886(v),
            "gamma22": lambda v: 100.0 * v ** float(np.float32(2.2)),          # to_linear's float32 exponent
            "linear": lambda v: 100.0 * v}[transfer](np.asarray(signal, dtype=np.float64))


@pytest.mark.parametrize("transfer", ["pq", "hlg", "srgb", "bt709", "bt1886", "gamma22", "linear"])
def test_code_tables_equal_colour_science_on_every_code(transfer):
    from envlights.video._transfer import codes_to_linear, to_linear

    for code_max in (255, 1023, 4095, 65535):
        codes = np.arange(code_max + 1, dtype=np.uint16 if code_max > 255 else np.uint8)
        table = codes_to_linear(codes, code_max, transfer)
        assert table.dtype == np.float32 and table.shape == codes.shape
        # the direct path on the same float32 signals, bit for bit ...
        assert np.array_equal(table, to_linear(codes.astype(np.float32) / np.float32(code_max), transfer))
        # ... and colour-science in float64 on code / code_max, to float32 rounding: of the signal (2^-24
        # relative, through the function's slope) and of the result (2^-24 relative)
        x = codes / code_max
        exact = _colour_direct(transfer, x)
        slope_err = np.abs(_colour_direct(transfer, np.minimum(x * (1 + 2.0 ** -24), 1.0)) - exact)
        assert np.all(np.abs(table - exact) <= 2 * (slope_err + 2.0 ** -24 * exact) + 1e-30)
    # a 2-D picture, codes above the maximum clipped
    pic = np.array([[0, 1023], [2000, 512]], dtype=np.uint16)
    assert np.array_equal(codes_to_linear(pic, 1023, transfer),
                          to_linear(np.minimum(pic, 1023).astype(np.float32) / np.float32(1023), transfer))


def test_codes_pq_and_hlg_known_values():
    from envlights.video._transfer import codes_to_linear

    assert codes_to_linear(np.array([1023], np.uint16), 1023, "pq")[0] == pytest.approx(10000.0, rel=1e-6)
    assert codes_to_linear(np.array([0], np.uint16), 1023, "pq")[0] == 0.0
    assert codes_to_linear(np.array([1023], np.uint16), 1023, "hlg")[0] == pytest.approx(1000.0, rel=1e-6)
    assert codes_to_linear(np.array([1023], np.uint16), 1023, "hlg", peak=203.0)[0] == pytest.approx(203.0, rel=1e-6)
    with pytest.raises(EnvlightsError, match="--peak does not apply"):
        codes_to_linear(np.array([1], np.uint16), 1023, "pq", peak=100.0)


@pytest.mark.parametrize("transfer", ["pq", "hlg", "srgb", "bt1886", "gamma22", "linear"])
def test_interpolated_table_is_within_1e6_of_colour_science(transfer):
    from envlights.video._transfer import to_linear, to_linear_table

    rng = np.random.default_rng(5)
    v = np.concatenate([rng.random(300_000), np.arange(1024) / 1023.0, (np.arange(876) + 0.37) / 876.0])
    v = v.astype(np.float32)
    got = to_linear_table(v, transfer).astype(np.float64)
    ref = to_linear(v, transfer).astype(np.float64)                      # colour-science on the same signals
    big = ref > 1e-3
    assert np.max(np.abs(got - ref)[big] / ref[big]) < 1e-6
    assert np.max(np.abs(got - ref)[~big]) < 1e-9
    # clipped like to_linear; NaN taken as 0
    odd = to_linear_table(np.array([-0.5, 1.5, np.nan, 0.0, 1.0], np.float32), transfer)
    assert np.array_equal(odd, to_linear(np.array([0.0, 1.0, 0.0, 0.0, 1.0], np.float32), transfer))


@pytest.mark.parametrize("bits,full", [(10, False), (10, True), (8, False)])
def test_one_pass_ycbcr_decode_equals_the_steps(bits, full):
    from envlights.video._transfer import (primaries_matrix, to_linear, to_linear_table, ycbcr_to_linear,
                                           ycbcr_to_rgb)

    rng = np.random.default_rng(bits + full)
    top = 2 ** bits
    y = np.repeat(np.arange(top), 16)                                     # every Y' code, 16 chroma pairs each
    planes = np.stack([y, rng.integers(0, top, y.size), rng.integers(0, top, y.size)], -1).reshape(-1, 64, 3)
    planes = (planes << (16 - bits)).astype(np.uint16)
    codes = planes.astype(np.float32) * np.float32(2.0 ** (bits - 16))
    kr, kb = 0.2627, 0.0593
    signal = ycbcr_to_rgb(codes[..., 0], codes[..., 1], codes[..., 2], bits, full, kr, kb)
    m = primaries_matrix("bt2020")
    for transfer in ("pq", "hlg"):
        assert np.array_equal(ycbcr_to_linear(planes, bits, full, kr, kb, transfer), to_linear_table(signal, transfer))
        got = ycbcr_to_linear(planes, bits, full, kr, kb, transfer, None, m)
        direct = to_linear(signal, transfer).astype(np.float64)
        ref = np.maximum(direct @ m.T, 0.0)
        # within the table's 1e-6 of each channel (and float32 rounding), through the matrix's absolute row sums
        tol = np.abs(direct) @ np.abs(m).T * 2e-6 + 1e-9
        assert np.all(np.abs(got - ref) <= tol)
    with pytest.raises(EnvlightsError, match="no interpolation table"):
        ycbcr_to_linear(planes, bits, full, kr, kb, "hlg-display")


def test_8bit_video_is_display_referred_with_the_stated_transfer(tmp_path):
    from envlights.video import open_source

    codes = [16, 60, 126, 235]                                                 # 8-bit limited range
    path = tmp_path / "sdr.mkv"
    _write_yuv_video(path, [_grey_bands(codes, bits=8)], trc=13, primaries=1, colorspace=1, bits=8)
    v = (np.array(codes) - 16) / 219.0
    _, bands = _band_values(open_source(path))
    assert np.allclose(bands, 100.0 * _srgb_linear(v)[:, None], rtol=1e-4, atol=1e-5)   # sRGB, 100 cd/m2 white
    _, bands = _band_values(open_source(path, transfer="bt709", peak=250.0))
    bt709_inverse = np.where(v < 0.081, v / 4.5, ((v + 0.099) / 1.099) ** (1 / 0.45))
    assert np.allclose(bands, 250.0 * bt709_inverse[:, None], rtol=1e-4, atol=1e-5)


def test_untagged_hdr_video_asks_for_a_transfer_function(tmp_path):
    from envlights.video import open_source

    path = tmp_path / "untagged.mkv"
    _write_yuv_video(path, [_grey_bands([300, 502])], trc=2, primaries=2, colorspace=2)
    with pytest.raises(EnvlightsError, match="--transfer"):
        _frames(open_source(path))
    _, bands = _band_values(open_source(path, transfer="pq"))
    assert bands[0, 0] == pytest.approx(_pq_linear((300 - 64) / 876.0), rel=1e-4)


# ------------------------------------------------------------------------------------------------ folders


def test_folder_frames_come_in_natural_order_sharing_the_first_geometry(tmp_path):
    from envlights.video import FolderSource, open_source

    paths = _write_frames(tmp_path / "seq", n=4)                 # f0, f5, f10, f15: natural order, not f0, f10...
    src = open_source(tmp_path / "seq", fps=10)
    assert isinstance(src, FolderSource) and src.length == 4 and src.fps == 10
    frames = _frames(src)
    assert [f.name for f in frames] == [str(p) for p in paths]
    assert [f.time for f in frames] == pytest.approx([0, 0.1, 0.2, 0.3])
    assert all(f.envmap.solid_angles is frames[0].envmap.solid_angles for f in frames)
    assert [round(float(f.envmap.rgb[0, 0, 0] / frames[0].envmap.rgb[0, 0, 0]), 4) for f in frames] == \
        [1.0, 1.01, 1.02, 1.03]
    glob_frames = _frames(open_source(str(tmp_path / "seq" / "f1*.exr")))
    assert [f.name for f in glob_frames] == [str(paths[2]), str(paths[3])]


def test_folder_of_fisheye_frames_reads_with_the_projection_options(tmp_path):
    from envlights.video import open_source

    _write_frames(tmp_path / "fish", n=2, h=32, w=32)
    frames = _frames(open_source(tmp_path / "fish", projection="fisheye", model="equisolid", radius=15))
    assert frames[0].envmap.projection.kind == "fisheye" and frames[0].envmap.projection.radius == 15


def test_frame_of_another_size_is_refused_by_name(tmp_path):
    from envlights.io import write_exr
    from envlights.video import open_source

    _write_frames(tmp_path / "seq", n=2)
    write_exr(tmp_path / "seq" / "f7.exr", np.ones((8, 16, 3), np.float32))
    with pytest.raises(EnvlightsError, match=r"f7\.exr: frame size 16 x 8 differs"):
        _frames(open_source(tmp_path / "seq"))


def test_empty_folder_and_missing_source_are_one_line_errors(tmp_path):
    from envlights.video import open_source

    (tmp_path / "empty").mkdir()
    for spec, text in ((tmp_path / "empty", "no HDR frames"), (tmp_path / "nope", "no such file, folder or source"),
                       (str(tmp_path / "*.exr"), "no files match")):
        with pytest.raises(EnvlightsError, match=text):
            _frames(open_source(spec))
