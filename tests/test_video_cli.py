"""HDR video in: the ``video`` and ``calibrate`` commands, and fish-eye camera calibration."""
from __future__ import annotations


import numpy as np
import pytest

from envlights.errors import EnvlightsError
from envlights.maps import EnvMap
from envlights.video import FrameSource, SyntheticSource

from video_helpers import _av, _frames, _quiet, _write_frames, _write_yuv_video


# ------------------------------------------------------------------------------------------------ the CLI
def _run(args, capsys):
    from envlights.cli import main

    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def _check_jsonl(path, n):
    """Every line a CONVENTIONS light set: format, frame, n lights indexed 0..n-1, unit directions."""
    import json

    lines = path.read_text().splitlines()
    objs = [json.loads(line) for line in lines]
    for o in objs:
        assert o["format"] == "envlights.lights/1" and isinstance(o["frame"], int)
        assert len(o["total_rgb"]) == 3 and len(o["lights"]) == n
        assert [light["index"] for light in o["lights"]] == list(range(n))
        d = np.array([light["direction"] for light in o["lights"]])
        assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
        assert all(len(light["rgb"]) == 3 for light in o["lights"])
    return objs


def test_corrupt_frame_is_skipped_by_name_and_the_lines_stay_valid(tmp_path, capsys):
    paths = _write_frames(tmp_path / "seq", n=5)
    paths[2].write_bytes(paths[2].read_bytes()[:300])            # truncated
    out = tmp_path / "lights.jsonl"
    code, _, err = _run(["video", tmp_path / "seq", "-n", 8, "--filter", "none", "-o", out], capsys)
    assert code == 0, err
    assert f"{paths[2]}: skipped:" in err
    objs = _check_jsonl(out, 8)
    assert [o["frame"] for o in objs] == [0, 1, 3, 4]


def test_corrupt_frame_stops_the_run_by_option_and_the_lines_so_far_stay_valid(tmp_path, capsys):
    paths = _write_frames(tmp_path / "seq", n=5)
    paths[3].write_bytes(b"not an exr at all" * 20)
    out = tmp_path / "lights.jsonl"
    code, _, err = _run(["video", tmp_path / "seq", "-n", 8, "--filter", "none", "--on-error", "stop", "-o", out],
                        capsys)
    assert code == 2
    assert err.startswith(f"envlights: error: {paths[3]}: ") and err.count("\n") == 1
    assert [o["frame"] for o in _check_jsonl(out, 8)] == [0, 1, 2]


def test_interrupted_run_leaves_valid_lines(tmp_path, capsys, monkeypatch):
    import envlights.cli.video as cli_video
    from envlights.video import open_source as real_open

    class Interrupted(FrameSource):
        def __init__(self, inner):
            self.inner, self.fps, self.name, self.length = inner, inner.fps, inner.name, None

        def __iter__(self):
            for k, f in enumerate(self.inner):
                if k == 3:
                    raise KeyboardInterrupt
                yield f

    monkeypatch.setattr("envlights.video.open_source", lambda spec, **kw: Interrupted(real_open(spec, **kw)))
    out = tmp_path / "lights.jsonl"
    code, _, err = _run(["video", "synthetic:static?frames=10&width=32", "-n", 4, "--filter", "none", "-o", out,
                         "--preview", tmp_path / "p.mp4"], capsys)
    assert code == 130 and "interrupted" in err
    assert [o["frame"] for o in _check_jsonl(out, 4)] == [0, 1, 2]
    assert not (tmp_path / "p.mp4").exists() and not list(tmp_path.glob(".*tmp*"))


class _Watched(FrameSource):
    """A source that calls ``at(k)`` before it yields frame k (to look at the files while the command runs)."""

    def __init__(self, inner, at):
        self.inner, self.at, self.fps, self.name, self.length = inner, at, inner.fps, inner.name, None

    def __iter__(self):
        for k, f in enumerate(self.inner):
            self.at(k)
            yield f


def test_the_output_is_written_beside_the_target_and_replaces_it_at_the_end(tmp_path, capsys, monkeypatch):
    """An existing -o file keeps its bytes while the command runs: the lines so far are in a temporary file beside
    it (complete lines, flushed one by one), which replaces the file when the command ends."""
    from envlights.video import open_source as real_open

    out = tmp_path / "lights.jsonl"
    out.write_text("an earlier run's lines\n")
    seen = []

    def at(k):
        assert out.read_text() == "an earlier run's lines\n"
        temps = list(tmp_path.glob(".lights.jsonl.*.tmp.jsonl"))
        assert len(temps) == (1 if k else 0)        # made at the first light set
        if temps:
            text = temps[0].read_text()
            assert text.endswith("\n")
            seen.append(text.count("\n"))

    monkeypatch.setattr("envlights.video.open_source", lambda spec, **kw: _Watched(real_open(spec, **kw), at))
    code, _, err = _run(["video", "synthetic:static?frames=6&width=32", "-n", 4, "--filter", "none", "-o", out],
                        capsys)
    assert code == 0, err
    assert seen == [1, 2, 3, 4, 5]                  # each frame's line flushed before the next frame is read
    assert [o["frame"] for o in _check_jsonl(out, 4)] == list(range(6))
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize("when", ["first frame", "midway", "write fails"])
def test_a_failed_run_keeps_the_complete_light_sets_or_leaves_the_target(tmp_path, capsys, monkeypatch, when):
    """An error before the first light set leaves an existing -o file as it was; after some, the complete light
    sets so far replace it (a write that fails midway through a line keeps the lines before it); no temporary
    stays."""
    import builtins
    import errno

    from envlights.video import open_source as real_open

    out = tmp_path / "lights.jsonl"
    out.write_text("an earlier run's lines\n")
    stop = 0 if when == "first frame" else 3

    def at(k):
        if k == stop and when != "write fails":
            raise EnvlightsError(f"frame {k}: unreadable")

    monkeypatch.setattr("envlights.video.open_source", lambda spec, **kw: _Watched(real_open(spec, **kw), at))
    if when == "write fails":                       # the disk fills up halfway through the fourth line
        class Full:
            def __init__(self, f):
                self.f, self.name, self.lines = f, f.name, 0

            def write(self, data):
                self.lines += 1
                if self.lines == 4:
                    self.f.write(data[:len(data) // 2])
                    self.f.flush()
                    raise OSError(errno.ENOSPC, "No space left on device")
                return self.f.write(data)

            def __getattr__(self, name):
                return getattr(self.f, name)

        monkeypatch.setattr("envlights.cli.video.open", lambda *a, **kw: Full(builtins.open(*a, **kw)),
                            raising=False)
    code, _, err = _run(["video", "synthetic:static?frames=6&width=32", "-n", 4, "--filter", "none", "-o", out],
                        capsys)
    assert code == 2 and err.count("\n") == 1, err
    if when == "first frame":
        assert out.read_text() == "an earlier run's lines\n"
    else:
        assert ("No space left" in err) == (when == "write fails")
        assert [o["frame"] for o in _check_jsonl(out, 4)] == [0, 1, 2]
    assert not list(tmp_path.glob(".*tmp*"))


def test_the_output_is_never_one_of_the_inputs(tmp_path, capsys):
    """-o naming the one frame the command reads, or a hard or symbolic link to it: refused before any work, the
    frame's bytes unchanged."""
    import os

    frame = tmp_path / "one.exr"
    _write_frames(tmp_path / "seq", n=1)[0].replace(frame)
    before = frame.read_bytes()
    os.link(frame, tmp_path / "hard.jsonl")
    os.symlink(frame, tmp_path / "soft.jsonl")
    for target in (frame, tmp_path / "hard.jsonl", tmp_path / "soft.jsonl"):
        code, _, err = _run(["video", frame, "-n", 4, "-o", target], capsys)
        assert code == 2 and err.count("\n") == 1, err
        # the path as the command names it (a long one is shortened in the middle, its file name kept)
        assert err.startswith("envlights: error: ") and f"{target.name}: " in err and "input" in err, err
        assert frame.read_bytes() == before
    assert not list(tmp_path.glob(".*tmp*"))


def test_video_without_frames_unknown_camera_and_bad_calibration_get_one_line_errors(tmp_path, capsys):
    import json

    av = _av()
    empty = tmp_path / "empty.mkv"
    c = av.open(str(empty), "w")
    s = c.add_stream("ffv1", rate=22)
    s.width, s.height, s.pix_fmt = 32, 16, "yuv420p10le"
    c.start_encoding()                                         # the header, then no frame
    c.close()
    bad = tmp_path / "calib.json"
    out = tmp_path / "x.jsonl"
    cases = [(["video", empty], f"{empty}: the video has no frames"),
             (["video", "camera:7"], "camera:7: no camera found")]
    for field, value, text in (("radius", -3, "field 'radius' must be positive"),
                               ("lens", "pinhole", "field 'lens' must be equidistant or equisolid"),
                               ("rotate", "left", "field 'rotate'"), ("colour", 1, "unknown field 'colour'"),
                               ("projection", "cube", "field 'projection'"), ("fov", 400, "field 'fov'"),
                               ("response", [1, 2, 3], "field 'response'")):
        path = tmp_path / f"calib-{field}.json"
        path.write_text(json.dumps({"projection": "fisheye", field: value}))
        cases.append((["video", "synthetic:static?frames=2&width=32", "--calibration", path],
                      f"{path}: {text}"))
    bad.write_text("{not json")
    cases.append((["video", "synthetic:static?frames=2&width=32", "--calibration", bad], f"{bad}: not valid JSON"))
    for args, text in cases:
        code, _, err = _run(args + ["-n", 4, "-o", out], capsys)
        assert code == 2, (args, err)
        assert err.startswith(f"envlights: error: {text}") and err.count("\n") == 1, (args, err)
        assert not out.exists()


def test_static_video_gives_identical_lights_every_frame(tmp_path, capsys):
    from envlights.io import read_jsonl

    rng = np.random.default_rng(3)
    y = rng.integers(200, 600, (16, 32))
    y[2:4, 4:8] = 900                                          # a bright patch
    frame = (y, np.full((8, 16), 512), np.full((8, 16), 512))
    path = tmp_path / "static.mkv"
    _write_yuv_video(path, [frame] * 6, trc=16)
    for method in ("progressive", "accurate", "stable"):
        out = tmp_path / f"{method}.jsonl"
        code, stdout, err = _run(["video", path, "-n", 12, "--method", method, "--filter", "none", "-o", out], capsys)
        assert code == 0, err
        objs = read_jsonl(out)
        assert [o["frame"] for o in objs] == list(range(6))
        first = objs[0]["lights"]
        for o in objs[1:]:
            for a, b in zip(first, o["lights"]):
                assert np.allclose(a["direction"], b["direction"], atol=1e-9)
                assert np.allclose(a["rgb"], b["rgb"], rtol=1e-9)


def test_video_synthetic_turn_end_to_end_with_preview(tmp_path, capsys):
    av = _av()
    out, preview = tmp_path / "x.jsonl", tmp_path / "x.mp4"
    code, stdout, err = _run(["video", "synthetic:turn?frames=24&width=128", "-n", 16, "-o", out, "--preview",
                              preview], capsys)
    assert code == 0, err
    assert "24 light sets of 16 lights" in stdout
    objs = _check_jsonl(out, 16)
    assert [o["frame"] for o in objs] == list(range(24))
    assert all(o["source"] == "synthetic:turn" for o in objs)
    # light k is the same light: under a 0.5-degree turn a frame it moves little from frame to frame
    d = np.array([[light["direction"] for light in o["lights"]] for o in objs])
    step = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=2), -1, 1)))
    assert np.median(step) < 2.0
    # the total follows the map: energy of every line within 0.1 % of its total_rgb
    for o in objs:
        assert np.allclose(np.sum([light["rgb"] for light in o["lights"]], axis=0), o["total_rgb"], rtol=1e-3)
    with av.open(str(preview)) as c:
        n = sum(1 for _ in c.decode(c.streams.video[0]))
    assert n == 24


# ------------------------------------------------------------------------------------------------ calibration
def _fisheye_of(latlong: EnvMap, size: int, cx=None, cy=None, radius=None, fov=180.0, model="equidistant",
                width=None):
    """A fish-eye image of a lat-long map made with CONVENTIONS.md's formulas (written out here, not the core's):
    r = R theta / (fov / 2) or R sin(theta / 2) / sin(fov / 4); d = (sin t dx / r, cos t, sin t dy / r)."""
    h, w = size, width or size
    cx = w / 2 if cx is None else cx
    cy = h / 2 if cy is None else cy
    radius = min(h, w) / 2 if radius is None else radius
    k = 4                                                        # 4 x 4 sub-pixels, averaged
    ys, xs = np.meshgrid((np.arange(h * k) + 0.5) / k, (np.arange(w * k) + 0.5) / k, indexing="ij")
    dx, dy = xs - cx, ys - cy
    r = np.hypot(dx, dy)
    q = r / radius
    half = np.radians(fov) / 2
    theta = q * half if model == "equidistant" else 2 * np.arcsin(np.clip(q * np.sin(half / 2), -1, 1))
    safe = np.where(r > 0, r, 1)
    d = np.stack([np.sin(theta) * dx / safe, np.cos(theta), np.sin(theta) * dy / safe], axis=-1)
    rgb = latlong.lookup(d) * (q <= 1)[..., None]
    return rgb.reshape(h, k, w, k, 3).mean(axis=(1, 3)).astype(np.float32)


def test_image_circle_is_found_from_a_fisheye_frame(small_map_city):
    from envlights.video import find_image_circle

    img = _fisheye_of(small_map_city, 96, width=128, cx=61.3, cy=47.8, radius=40.6)
    img[40:50, 55:60] = 0.0                                      # a dark part of the scene inside the circle
    img[5, 5] = 10.0                                             # a hot pixel outside
    assert find_image_circle(img) == pytest.approx((61.3, 47.8, 40.6), abs=0.3)
    img = _fisheye_of(small_map_city, 60, width=80, cx=40.2, cy=29.9, radius=25.1, model="equisolid")
    assert find_image_circle(img) == pytest.approx((40.2, 29.9, 25.1), abs=0.3)
    # a circle cropped by the sensor (a full-frame fish-eye) is still found from its visible edge
    img = _fisheye_of(small_map_city, 80, width=128, cx=64.0, cy=40.0, radius=50.0)
    assert find_image_circle(img) == pytest.approx((64.0, 40.0, 50.0), abs=0.3)
    with pytest.raises(EnvlightsError, match="black"):
        find_image_circle(np.zeros((20, 20, 3)))


def test_fisheye_image_of_a_latlong_map_gives_its_upper_hemisphere_lights(tmp_path, small_map_city):
    from envlights.io import write_exr
    from envlights.lights import generate_lights
    from envlights.sphere import fibonacci_sphere
    from envlights.video import open_source

    up = small_map_city.rgb * (small_map_city.directions[..., 1] > 0)[..., None]
    upper = EnvMap(up, name="upper")                             # what a camera looking up sees of the map
    normals = fibonacci_sphere(400)
    normals = normals[normals[:, 1] > 0.2]
    for model in ("equidistant", "equisolid"):
        write_exr(tmp_path / f"{model}.exr", _fisheye_of(small_map_city, 160, model=model))
        fish = _frames(open_source(tmp_path / f"{model}.exr", projection="fisheye", model=model))[0].envmap
        assert fish.total_luminance == pytest.approx(upper.total_luminance, rel=0.01)
        a = generate_lights(fish, 24, method="accurate")
        b = generate_lights(upper, 24, method="accurate")
        ea, eb = a.irradiance(normals), b.irradiance(normals)
        rel = np.sqrt(np.mean((ea - eb) ** 2)) / np.mean(eb)
        assert rel < 0.02, (model, rel)                          # measured 0.4-0.6 %
        # the brightest light (the sun) in about the same direction from both
        da, db = a.directions[np.argmax(a.luminance)], b.directions[np.argmax(b.luminance)]
        assert np.degrees(np.arccos(np.clip(da @ db, -1, 1))) < 6.0


def test_calibration_file_round_trip_and_its_use_by_sources_and_sample(tmp_path, capsys, small_map_city):
    import json

    from envlights.io import write_exr
    from envlights.video import Calibration, load_calibration, open_source, save_calibration

    cal = Calibration(projection="fisheye", cx=40.0, cy=41.0, radius=38.0, fov=180.0, lens="equisolid",
                      rotate=(30.0, 0.0, 0.0), scale=2.0, response=np.linspace(0.01, 1, 256))
    path = tmp_path / "cam.json"
    save_calibration(path, cal)
    again = load_calibration(path)
    assert again.to_dict() == json.loads(path.read_text()) and again.cx == 40.0 and again.rotate == (30, 0, 0)
    assert again.response.shape == (256, 1, 3)
    img = _fisheye_of(small_map_city, 82, cx=40.0, cy=41.0, radius=38.0, model="equisolid")
    write_exr(tmp_path / "f.exr", img)
    env = _frames(open_source(tmp_path / "f.exr", calibration=path))[0].envmap
    p = env.projection
    assert (p.kind, p.cx, p.cy, p.radius, p.model) == ("fisheye", 40.0, 41.0, 38.0, "equisolid")
    assert np.allclose(env.rgb, 2.0 * img) and np.allclose(env.rotation[0, 2], np.sin(np.radians(30)))
    # an option given wins over the file
    assert _frames(open_source(tmp_path / "f.exr", calibration=path, radius=30.0))[0].envmap.projection.radius == 30
    # the core's map options accept the file too: sample with --calibration = sample with the options
    from envlights.cli import main

    args = ["sample", tmp_path / "f.exr", "-n", 8, "--method", "progressive"]
    assert main([str(a) for a in args + ["--calibration", path, "-o", tmp_path / "a.json"]]) == 0
    assert main([str(a) for a in args + ["--projection", "fisheye", "--cx", 40, "--cy", 41, "--radius", 38,
                                        "--lens", "equisolid", "--rotate", "30", "-o", tmp_path / "b.json"]]) == 0
    capsys.readouterr()
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert np.allclose([x["direction"] for x in a["lights"]], [x["direction"] for x in b["lights"]])
    assert np.allclose(a["total_rgb"], 2.0 * np.array(b["total_rgb"]))


def _bracket(radiance, times, gamma=1 / 2.2, seed=0):
    """8-bit pictures of a radiance field at exposure times through a gamma response, with a little noise."""
    rng = np.random.default_rng(seed)
    out = []
    for t in times:
        v = np.clip(radiance * t, 0, 1) ** gamma * 255 + rng.normal(0, 0.3, radiance.shape)
        out.append(np.clip(np.rint(v), 0, 255).astype(np.uint8))
    return out


def test_response_from_a_bracket_and_the_merge_recover_relative_radiance():
    from envlights.video import calibrate_response, merge_exposures

    rng = np.random.default_rng(1)
    radiance = np.exp(rng.uniform(np.log(0.02), np.log(50.0), (48, 64, 1))) * np.array([1.0, 0.8, 0.6])
    times = [1 / 64, 1 / 16, 1 / 4, 1.0, 4.0]
    images = _bracket(radiance, times)
    response = calibrate_response(images, times)
    assert response.shape == (256, 1, 3) and np.all(np.diff(response[20:240, 0, :], axis=0) >= 0)
    hdr = merge_exposures(images, times, response)
    ratio = np.log(hdr / radiance)
    ratio -= np.median(ratio)                                  # Debevec's curve is known up to a factor
    assert np.percentile(np.abs(ratio), 90) < 0.1             # within 10 % over 3.4 decades for 90 % of pixels
    assert merge_exposures(images, times).shape == radiance.shape


def test_camera_source_merges_brackets_and_says_when_no_camera_is_there():
    import cv2

    from envlights.video import CameraSource, open_source

    with pytest.raises(EnvlightsError, match=r"^camera:9: no camera found$"):
        open_source("camera:9")
    with pytest.raises(EnvlightsError, match="camera:N"):
        open_source("camera:front")

    rng = np.random.default_rng(2)
    radiance = np.exp(rng.uniform(np.log(0.05), np.log(20.0), (16, 32, 1))) * np.ones(3)
    exposures = [-4.0, -2.0, 0.0, 2.0]                          # log2 seconds

    class FakeCapture:                                          # what cv2.VideoCapture offers, with known pictures
        def __init__(self):
            self.exposure, self.reads = 0.0, 0

        def isOpened(self):
            return True

        def get(self, prop):
            return 30.0 if prop == cv2.CAP_PROP_FPS else 0.0

        def set(self, prop, value):
            assert prop == cv2.CAP_PROP_EXPOSURE
            self.exposure = value

        def grab(self):
            return True

        def read(self):
            self.reads += 1
            if self.reads > 3 * len(exposures):
                return False, None                              # the camera stops after 3 frames
            rgb = _bracket(radiance, [2.0 ** self.exposure], seed=self.reads)[0]
            return True, rgb[:, :, ::-1].copy()                 # OpenCV gives BGR

        def release(self):
            pass

    src = CameraSource(0, exposures=exposures, capture=FakeCapture())
    assert src.fps == 30.0 and src.length is None
    frames = _frames(src)
    assert len(frames) == 3 and frames[0].name == "camera:0#0"
    ratio = np.log(frames[1].envmap.rgb / radiance)
    assert np.percentile(np.abs(ratio - np.median(ratio)), 90) < 0.1


def test_absolute_scale_from_a_known_luminance():
    from envlights.video import scale_from_luminance

    img = np.full((20, 30, 3), 0.5, np.float32)
    img[5:10, 10:20] = [2.0, 1.0, 0.5]
    factor = scale_from_luminance(img, (10, 5, 10, 5), 300.0)
    y = 0.2126 * 2.0 + 0.7152 * 1.0 + 0.0722 * 0.5
    assert factor == pytest.approx(300.0 / y)
    with pytest.raises(EnvlightsError, match="not inside"):
        scale_from_luminance(img, (25, 5, 10, 5), 300.0)


def test_calibrate_command_writes_a_file_that_video_reads(tmp_path, capsys, small_map_city):
    import cv2

    from envlights.io import write_exr
    from envlights.video import load_calibration

    img = _fisheye_of(small_map_city, 96, width=128, cx=61.3, cy=47.8, radius=40.6, model="equisolid")
    write_exr(tmp_path / "frame.exr", img)
    rng = np.random.default_rng(4)
    radiance = np.exp(rng.uniform(np.log(0.05), np.log(20.0), (24, 32, 1))) * np.ones(3)
    times = [1 / 16, 1 / 4, 1.0, 4.0]
    bracket = []
    for k, im in enumerate(_bracket(radiance, times)):
        cv2.imwrite(str(tmp_path / f"b{k}.png"), im[:, :, ::-1])
        bracket.append(tmp_path / f"b{k}.png")
    out = tmp_path / "cam.json"
    y = float((img[40:50, 55:65] @ np.array([0.2126, 0.7152, 0.0722])).mean())
    code, stdout, err = _run(["calibrate", tmp_path / "frame.exr", "--lens", "equisolid", "--rotate", "10",
                              "--known-luminance", "55,40,10,10,500", "--bracket", *bracket,
                              "--times", ",".join(map(str, times)), "-o", out], capsys)
    assert code == 0, err
    cal = load_calibration(out)
    assert (cal.cx, cal.cy, cal.radius) == pytest.approx((61.3, 47.8, 40.6), abs=0.3)
    assert cal.lens == "equisolid" and cal.rotate == (10, 0, 0) and cal.response.shape == (256, 1, 3)
    assert cal.scale == pytest.approx(500.0 / y, rel=1e-4)
    code, stdout, err = _run(["video", tmp_path / "frame.exr", "--calibration", out, "-n", 8, "--filter", "none",
                              "-o", tmp_path / "l.jsonl"], capsys)
    assert code == 0, err
    assert _check_jsonl(tmp_path / "l.jsonl", 8)[0]["total_rgb"][1] > 0


def test_synthetic_fisheye_turn_keeps_the_hemisphere_energy():
    src = _quiet(SyntheticSource, "turn", frames=30, projection="fisheye", width=96, degrees_per_frame=6.0)
    y = np.array([f.envmap.total_luminance for f in _frames(src)])
    assert np.std(y) / np.mean(y) < 0.005                      # a turn about +y keeps the upper hemisphere
