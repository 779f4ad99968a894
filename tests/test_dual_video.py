"""360 cameras as frame sources: calibration files with lens models, synthetic dual fish-eye frames, exposure
matching of the lenses, and ``envlights video --projection dual-fisheye`` on a file such a camera writes."""
from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest

from envlights.errors import EnvlightsError
from envlights.maps import DualFisheye, LatLongMerge, Lens, LensBalance, LensFisheye, fit_vignetting
from envlights.video import load_calibration, parse_calibration, parse_synthetic, save_calibration

from video_helpers import _av, _frames, _quiet


def _run(args, capsys):
    from envlights.cli import main

    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


DUAL = {"projection": "dual-fisheye", "feather": 8.0, "scale": 2.0,
        "lenses": {"front": {"cx": 120.0, "cy": 120.0, "radius": 118.0, "fov": 195.0, "lens": "opencv",
                             "k": [0.02, -0.003, 0.0, 0.0], "vignetting": [-0.1]},
                   "back": {"cx": 360.0, "cy": 121.0, "radius": 117.0, "fov": 193.0, "lens": "double-sphere",
                            "xi": -0.1, "alpha": 0.55, "f": 75.0, "rotate": [0.5, -1.0, 0.25]}}}


# ------------------------------------------------------------------------------------------ calibration files
def test_dual_calibration_round_trips_and_makes_the_projection(tmp_path):
    from envlights.maps import make_projection

    c = parse_calibration(DUAL, "cal.json")
    path = tmp_path / "cal.json"
    save_calibration(path, c)
    again = load_calibration(path)
    for a, b in zip(again.lenses, c.lenses):             # the same lenses; the rotation to float rounding
        assert a.cx == b.cx and a.model == b.model and a.coefficients == b.coefficients and a.focal == b.focal
        assert np.allclose(a.matrix, b.matrix, atol=1e-15, rtol=0) and a.vignetting == b.vignetting
    assert again.feather == 8.0 and again.scale == 2.0
    p = make_projection("dual-fisheye", **again.projection_options())
    front, back = p.lenses(240, 480)
    assert front.model == "opencv" and front.coefficients == (0.02, -0.003, 0.0, 0.0) and front.vignetting == (-0.1,)
    assert back.model == "double-sphere" and back.focal == (75.0, 75.0)
    from envlights.sphere import rotation_matrix

    assert np.allclose(back.matrix, rotation_matrix(0.5, -1.0, 0.25))
    p.check(240, 480, "cal.json")


def test_single_fisheye_calibration_with_a_lens_model(tmp_path):
    c = parse_calibration({"projection": "fisheye", "lens": "opencv", "k": [0.01, 0, 0, 0], "f": [60.0, 61.0],
                           "fov": 185}, "c.json")
    from envlights.maps import make_projection

    p = make_projection("fisheye", **c.projection_options())
    assert isinstance(p, LensFisheye) and p.focal == (60.0, 61.0) and p.coefficients == (0.01, 0, 0, 0)
    assert parse_calibration(c.to_dict(), "again").to_dict() == c.to_dict()


@pytest.mark.parametrize("change, message", [
    ({"lens": "opencv"}, "needs field"),
    ({"k": [1, 2, 3, 4]}, "does not go with lens"),
    ({"lens": "fancy"}, "field 'lens' must be equidistant or equisolid .ideal lenses., opencv or double-sphere"),
    ({"lenses": {"front": {"cx": 1, "cy": 1, "radius": 1}}}, "'front' and 'back'"),
    ({"lenses": {"front": {"cx": 1, "cy": 1}, "back": {"cx": 3, "cy": 1, "radius": 1}}}, "field 'radius' is missing"),
    ({"lenses": {"front": {"cx": 1, "cy": 1, "radius": 1, "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]},
                 "back": {"cx": 3, "cy": 1, "radius": 1}}}, "not a rotation matrix"),
    ({"lenses": {"front": {"cx": 1, "cy": 1, "radius": 1, "zoom": 2}, "back": {"cx": 3, "cy": 1, "radius": 1}}},
     "unknown field 'zoom'"),
    ({"projection": "fisheye", "feather": 3}, "dual-fisheye projection only"),
    ({"cx": 3}, "in 'lenses'"),
])
def test_bad_lens_fields_get_one_line_errors(change, message):
    obj = {"projection": "dual-fisheye", **change}
    with pytest.raises(EnvlightsError, match=message) as err:
        parse_calibration(obj, "cal.json")
    assert "\n" not in str(err.value) and str(err.value).startswith("cal.json")


# ------------------------------------------------------------------------------------------ exposure and vignetting
def _dual_frames(n=1, **options):
    query = "&".join(f"{k}={v}" for k, v in {"projection": "dual-fisheye", "width": 480, "frames": n, "noise": 0,
                                              "jitter": 0, **options}.items())
    return _frames(_quiet(parse_synthetic, f"synthetic:static?{query}"))


def test_half_ev_gain_between_the_lenses_is_measured_and_removed():
    """The back lens reads 0.5 EV brighter: the overlap says so (to 0.02 EV with 1 % noise), and the corrected
    frame's merged map is the uniform-gain frame's (the seam gone)."""
    frame = _dual_frames(gain=0.5, noise=0.01)[0].envmap
    balance = LensBalance(frame.projection, *frame.shape)
    measured = balance.measure(frame.rgb)
    assert abs(measured - (-0.5)) < 0.02
    fixed = frame.with_rgb(balance(frame.rgb))
    ref = _dual_frames(noise=0.01)[0].envmap
    assert abs(fixed.total_luminance / ref.total_luminance - 1) < 0.01


def test_uniform_sky_with_a_gain_merges_to_uniform():
    """A uniform sky seen by both lenses with 0.5 EV between them: after matching, the merged map is uniform to
    float rounding everywhere (overlap ring included) and the gain is exact."""
    proj = DualFisheye()
    rgb = np.full((240, 480, 3), 3.0, np.float32)
    rgb[:, 240:] *= np.float32(2 ** 0.5)
    from envlights import EnvMap

    balance = LensBalance(proj, 240, 480)
    fixed = EnvMap(balance(rgb), proj)
    assert abs(balance.gain_ev + 0.5) < 1e-6
    merged = LatLongMerge(fixed, 128)(fixed)
    assert np.abs(merged.rgb / 3.0 - 1).max() < 1e-5


def test_exposure_step_is_followed_at_once_and_noise_is_smoothed():
    proj = DualFisheye()
    balance = LensBalance(proj, 240, 480, smoothing=0.3, step_ev=0.05)
    for measured in (0.0, 0.01, -0.01, 0.5, 0.5):
        balance.update(measured)
    assert balance.gain_ev == 0.5                                  # the 0.5 EV step taken in one frame
    balance.update(0.52)
    assert abs(balance.gain_ev - 0.506) < 1e-9                     # a small change smoothed


def test_vignetting_is_divided_out_and_fitted_from_a_flat_field():
    """A camera with vignetting 1 - 0.3 q^2 on the front lens: its frames, corrected with the calibration, are
    the frames without vignetting; a flat-field frame gives back the law."""
    lens = Lens(120.0, 120.0, 120.0, vignetting=(-0.3,))
    proj = DualFisheye(front=lens)
    flat = np.ones((240, 480, 3), np.float32)
    flat *= LensBalance(proj, 240, 480, match=False)._vignetting[..., None] ** -1
    fitted = fit_vignetting(flat, proj, degree=2)
    assert np.allclose(fitted[0], (-0.3, 0.0), atol=1e-4) and np.allclose(fitted[1], 0.0, atol=1e-6)
    corrected = LensBalance(proj, 240, 480, match=False)(flat)
    inside = proj.lens_pixels(240, 480) >= 0
    assert np.abs(corrected[inside] - 1).max() < 1e-5


# ------------------------------------------------------------------------------------------ video files
def _write_rgb_video(path, frames, fps=22):
    """Linear frames (cd/m2) as a lossless PQ 16-bit RGB FFV1 stream, as a camera's HDR recording."""
    from envlights.video._transfer import encode_pq

    av = _av()
    c = av.open(str(path), "w")
    s = c.add_stream("ffv1", rate=fps)
    h, w = frames[0].shape[:2]
    s.width, s.height, s.pix_fmt = w, h, "gbrp16le"
    s.codec_context.color_trc, s.codec_context.color_primaries = 16, 1
    for i, rgb in enumerate(frames):
        codes = np.round(encode_pq(rgb) * 65535).astype(np.uint16)
        f = av.VideoFrame.from_ndarray(np.ascontiguousarray(codes), format="gbrp16le")
        f.pts, f.time_base, f.color_trc, f.color_primaries = i, Fraction(1, fps), 16, 1
        for p in s.encode(f):
            c.mux(p)
    for p in s.encode():
        c.mux(p)
    c.close()


def test_video_command_reads_a_dual_fisheye_file(tmp_path, capsys):
    """A file such a camera writes (two circles, the back lens 0.5 EV brighter, an exposure step of the back lens
    at frame 3): ``envlights video --projection dual-fisheye`` writes a light set a frame whose total is the
    true sphere's (the no-gain frame's), in every frame, the step included."""
    frames = _dual_frames(n=6, gain=0.5, gain_step=0.3, step_frame=3)
    ref = _dual_frames(n=1)[0].envmap
    scale = 2.0                                 # map units to cd/m2: the sun (2346 x 2^0.8) inside PQ's 10000
    video = tmp_path / "theta.mkv"
    _write_rgb_video(video, [f.envmap.rgb * np.float32(scale) for f in frames])
    out = tmp_path / "lights.jsonl"
    code, text, err = _run(["video", video, "--projection", "dual-fisheye", "-n", 16, "-o", out,
                            "--progress", "off"], capsys)
    assert code == 0, err
    sets = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(sets) == 6 and all(len(s["lights"]) == 16 for s in sets)
    truth = ref.total_rgb * scale
    for s in sets:
        assert np.allclose(np.array(s["total_rgb"]) / truth, 1.0, atol=0.01)
        assert np.allclose(np.sum([light["rgb"] for light in s["lights"]], axis=0) / truth, 1.0, atol=0.01)


# ------------------------------------------------------------------------------------------ calibrate
def _perturbed_frame(width, back_rotate, gain=0.5, noise=0.01):
    src = _quiet(parse_synthetic, f"synthetic:static?projection=dual-fisheye&width={width}&frames=1&noise={noise}"
                                  f"&jitter=0&gain={gain}&back_rotate={back_rotate}")
    truth = src.projection.lenses(width // 2, width)[1].matrix
    return src.render(0, np.random.default_rng(0)), truth


def _angle(a, b):
    return float(np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1))))


def test_calibrate_dual_fisheye_finds_both_circles_and_the_relative_rotation(tmp_path, capsys):
    """A 1920 x 960 frame whose back lens is turned 2.7 degrees from back-to-back (and reads 0.5 EV brighter, 1 %
    noise): the command finds both circles (within 0.3 px) and the rotation within the issue's 0.1 degrees."""
    from envlights.io import write_exr

    rgb, truth = _perturbed_frame(1920, "2,-1.5,1")
    frame = tmp_path / "frame.exr"
    write_exr(frame, rgb)
    out = tmp_path / "cal.json"
    code, text, err = _run(["calibrate", "--projection", "dual-fisheye", frame, "-o", out], capsys)
    assert code == 0, err
    assert "back lens turned" in text
    cal = load_calibration(out)
    front, back = cal.lenses
    assert abs(front.cx - 480) < 0.3 and abs(front.cy - 480) < 0.3 and abs(front.radius - 480) < 0.3
    assert abs(back.cx - 1440) < 0.3 and abs(back.cy - 480) < 0.3 and abs(back.radius - 480) < 0.3
    assert _angle(back.matrix, truth) < 0.1 and _angle(front.matrix, np.eye(3)) == 0.0


def test_calibrate_dual_recovers_the_gain_and_refuses_a_frame_without_two_circles(tmp_path, capsys):
    from envlights.video import calibrate_dual

    rgb, truth = _perturbed_frame(1920, "-1,0.5,-2.5")
    found = calibrate_dual(rgb)
    assert abs(found.gain_ev + 0.5) < 0.02 and _angle(found.calibration.lenses[1].matrix, truth) < 0.1
    half = rgb.copy()
    half[:, 960:] = 0
    with pytest.raises(EnvlightsError, match="back"):
        calibrate_dual(half)


def test_an_exposure_step_in_one_lens_does_not_move_a_light():
    """Frames of a camera whose back lens is 0.5 EV brighter and steps by 0.3 EV at frame 2, through the frame
    maker (exposure matching) to progressive lights: every light is where the lights of the matched camera's
    frames are (the residual gain error, ~1e-4 EV, moves the CDF by far less than a degree)."""
    from envlights.lights import generate_lights
    from envlights.video import FrameMaker

    stepped = _dual_frames(n=4, gain=0.5, gain_step=0.3, step_frame=2)
    plain = _dual_frames(n=4)
    maker = FrameMaker("cam", projection="dual-fisheye")
    for a, b in zip(stepped, plain):
        got = generate_lights(maker.make(a.envmap.rgb, "cam"), 32, method="progressive")
        ref = generate_lights(b.envmap, 32, method="progressive")
        cos = np.sum(got.directions * ref.directions, axis=1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.1
        assert np.allclose(got.rgb.sum(axis=0), ref.rgb.sum(axis=0), rtol=1e-3)


def test_sample_reads_a_dual_fisheye_still_with_its_calibration(tmp_path, capsys):
    """A still of a 360 camera (back lens 0.5 EV brighter) through ``sample --calibration``: the lights sum to the
    true sphere's total (the lenses matched on reading)."""
    from envlights.io import write_exr

    frame = _dual_frames(gain=0.5)[0].envmap
    ref = _dual_frames()[0].envmap
    still = tmp_path / "still.exr"
    write_exr(still, frame.rgb)
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"projection": "dual-fisheye", "fov": 190}))
    out = tmp_path / "lights.json"
    code, text, err = _run(["sample", still, "-n", 16, "--calibration", cal, "-o", out], capsys)
    assert code == 0, err
    total = np.array(json.loads(out.read_text())["total_rgb"])
    assert np.allclose(total / ref.total_rgb, 1.0, atol=0.005)


def test_find_circles_keeps_a_dark_ground(tmp_path):
    """A scene whose ground is 3e-3 of its sky (courtyard's dark floor: 14 % of each circle, the lower rim) is
    still two whole circles: the threshold comes from each half's dark surround, not from the sky's brightness
    (0.5 % of the 95th percentile cut the lower rim off, and the lit region was a half disc)."""
    from envlights.io import write_exr
    from envlights.sphere import latlong_to_direction
    from envlights.video import SyntheticSource, find_circles

    y, x = np.meshgrid((np.arange(128) + 0.5) / 128, (np.arange(256) + 0.5) / 256, indexing="ij")
    d = latlong_to_direction(x, y)
    sky = np.where(d[..., 1] > 0, 1.0 + 0.5 * d[..., 0], 3e-3)
    write_exr(tmp_path / "dark-ground.exr", np.repeat(sky[..., None], 3, axis=2).astype(np.float32))
    src = SyntheticSource("static", projection="dual-fisheye", width=480, noise=0.01, jitter=0, frames=1,
                          map=str(tmp_path / "dark-ground.exr"))
    (fx, fy, fr), (bx, by, br) = find_circles(src.render(0, np.random.default_rng(0)))
    for (cx, cy, r), x0 in (((fx, fy, fr), 120.0), ((bx, by, br), 360.0)):
        assert abs(cx - x0) < 0.5 and abs(cy - 120.0) < 0.5 and abs(r - 120.0) < 0.5
