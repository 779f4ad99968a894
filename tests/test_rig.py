"""A rig of cameras as one frame source: time sync, merge, fill, bad rig files."""
from __future__ import annotations

import json

import numpy as np
import pytest

from envlights.errors import EnvlightsError
from envlights.video import RigSource, brightness_offset

from video_helpers import _frames, _quiet

UP = "synthetic:crossfade?hold=10&fade=12&projection=fisheye&fov=185&width=96&frames=50"
DOWN = UP + "&camera_rotate=0,180,0"


def _rig(tmp_path, cameras, **extra):
    path = tmp_path / "rig.json"
    path.write_text(json.dumps({"cameras": cameras, **extra}))
    return path


def _run(args, capsys):
    from envlights.cli import main

    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_offset_from_brightness_changes_is_found_exactly_and_reported(tmp_path, capsys):
    """Two back-to-back 185-degree fish-eyes, the down camera started 7 frames late: the offset is found from the
    content (the cross-fade's brightness changes), the merged frames hold the whole sphere's energy, and the
    output's metadata states the offsets, the sync and the fill."""
    rig = _rig(tmp_path, [{"name": "up", "source": UP}, {"name": "down", "source": DOWN + "&start=7"}])
    src = _quiet(RigSource, rig, width=128)
    assert src.offsets == [0, 7] and src.metadata["rig"]["sync"] == "content"
    out = tmp_path / "lights.jsonl"
    code, text, err = _run(["video", "--rig", rig, "-n", 8, "-o", out, "--frames", 4, "--progress", "off"], capsys)
    assert code == 0, err
    assert "offsets {'up': 0, 'down': 7}" in text
    sets = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(sets) == 4 and sets[0]["rig"]["offsets"] == [0, 7] and sets[0]["rig"]["fill"] == "black"
    # the merged sphere against the scene's own lat-long at the same scene frame (frame 7 of the up camera)
    from envlights.video import SyntheticSource

    ref = _frames(SyntheticSource("crossfade", hold=10, fade=12, width=256, frames=8))[7].envmap
    assert abs(sets[0]["total_rgb"][1] / ref.total_rgb[1] - 1) < 0.02


def test_timestamps_give_the_offsets():
    offsets, scores = brightness_offset([[1, 1, 2, 2, 1, 1, 3, 3, 1, 1, 1], [2, 2, 1, 1, 3, 3, 1, 1, 1, 1, 1]], 4)
    assert offsets == [0, 2] and scores[1] > 0.99


def test_start_times_sync_the_cameras(tmp_path):
    rig = _rig(tmp_path, [{"name": "up", "source": UP, "start": 100.0},
                          {"name": "down", "source": DOWN + "&start=3", "start": 100.0 + 3 / 22}])
    src = _quiet(RigSource, rig, width=64)
    assert src.offsets == [0, 3] and src.metadata["rig"]["sync"] == "timestamps"


@pytest.mark.parametrize("fill", ["black", "mirror-ground", "constant"])
def test_fill_of_the_unseen_sphere(tmp_path, fill):
    """One 180-degree camera looking up: the lower hemisphere is unseen (half the sphere): black leaves it dark,
    mirror-ground gives it the upper hemisphere mirrored (twice the energy), constant the seen mean radiance."""
    cam = "synthetic:static?projection=fisheye&width=96&frames=1&noise=0&jitter=0"
    src = _quiet(RigSource, _rig(tmp_path, [{"name": "up", "source": cam}]), width=128, fill=fill)
    merged = _frames(src)[0].envmap
    assert abs(src.metadata["rig"]["unseen"] - 0.5) < 0.01 and src.metadata["rig"]["fill"] == fill
    upper = merged.rgb[:31].reshape(-1, 3)                      # a 128 x 64 map: rows 32.. below the horizon
    lower = merged.rgb[33:].reshape(-1, 3)
    if fill == "black":
        assert lower.max() == 0.0
    elif fill == "mirror-ground":
        assert np.array_equal(merged.rgb[33:], merged.rgb[:31][::-1])
    else:
        assert np.allclose(lower, lower[0]) and lower[0, 1] > 0
    assert upper.max() > 0


def test_the_rigs_rotation_turns_the_camera(tmp_path):
    cam = "synthetic:static?projection=fisheye&width=96&frames=1&noise=0&jitter=0"
    plain = _frames(_quiet(RigSource, _rig(tmp_path, [{"source": cam}]), width=128))[0].envmap
    turned = _frames(_quiet(RigSource, _rig(tmp_path, [{"source": cam, "rotate": [90]}]), width=128))[0].envmap
    # the turned rig shows in direction R d what the plain one shows in d: its irradiance at R n is the plain's at n
    # (to the resampling of a 96-pixel camera onto the 128 x 64 grid: a percent)
    from envlights.metrics import exact_irradiance
    from envlights.sphere import fibonacci_sphere, rotation_matrix

    n = fibonacci_sphere(50)
    r = rotation_matrix(90)
    a, b = exact_irradiance(plain, n), exact_irradiance(turned, n @ r.T)
    assert np.abs(b - a).max() < 0.01 * np.abs(a).max()
    assert np.abs(exact_irradiance(turned, n) - a).max() > 0.05 * np.abs(a).max()     # and it did turn


@pytest.mark.parametrize("cameras, message", [
    ([{"name": "a", "source": "missing.mp4"}], "no such file"),
    ([{"name": "a"}], "has no 'source'"),
    ([{"name": "a", "source": UP, "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}], "not a rotation matrix"),
    ([{"name": "a", "source": UP, "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}], "not a rotation matrix"),
    ([{"name": "a", "source": UP}, {"name": "b", "source": UP + "&fps=30"}], "share one frame rate"),
    ([], "non-empty list 'cameras'"),
])
def test_bad_rig_files_get_one_line_errors(tmp_path, capsys, cameras, message):
    rig = _rig(tmp_path, cameras)
    code, out, err = _run(["video", "--rig", rig, "-o", tmp_path / "o.jsonl"], capsys)
    assert code == 2 and err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "o.jsonl").exists()


def _timed_video(path, frames, fps, tags, stream_tags=None):
    """A small video file of ``frames`` (float RGB pictures, written as 8-bit sRGB codes) with metadata tags."""
    from fractions import Fraction

    from video_helpers import _av

    av = _av()
    c = av.open(str(path), "w")
    c.metadata.update(tags)
    s = c.add_stream("ffv1" if str(path).endswith(".mkv") else "mpeg4", rate=fps)
    s.width, s.height, s.pix_fmt = frames[0].shape[1], frames[0].shape[0], "yuv420p"
    s.codec_context.color_trc = 13                          # sRGB
    s.metadata.update(stream_tags or {})
    for i, rgb in enumerate(frames):
        codes = (np.clip(rgb, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)
        f = av.VideoFrame.from_ndarray(codes, format="rgb24").reformat(format="yuv420p")
        f.pts, f.time_base = i, Fraction(1, fps)
        for p in s.encode(f):
            c.mux(p)
    for p in s.encode():
        c.mux(p)
    c.close()


@pytest.mark.parametrize("ext, kind", [("mov", "timecode"), ("mkv", "timecode"), ("mkv", "creation_time")])
def test_capture_times_in_the_files_sync_the_cameras(tmp_path, capsys, ext, kind):
    """Two cameras whose files carry capture times -- a SMPTE timecode (MOV's tmcd track, Matroska's tag) or a
    creation time with microseconds -- 7 frames apart at 24 frames/s, and whose pictures never change (so the
    content cannot sync them): the offset comes from the files' metadata, and the output says which clock."""
    frames = [np.full((32, 64, 3), 0.4, np.float32)] * 12
    if kind == "timecode":
        tags = [({}, {"timecode": "10:20:30:05"}), ({}, {"timecode": "10:20:30:12"})]
    else:
        tags = [({"creation_time": "2026-12-22T04:00:01.125000Z"}, {}),
                ({"creation_time": "2026-12-22T04:00:01.416667Z"}, {})]        # 0.291667 s = 7 frames later
    for name, (ctags, stags) in zip(("a", "b"), tags):
        _timed_video(tmp_path / f"{name}.{ext}", frames, 24, ctags, stags)
    rig = _rig(tmp_path, [{"name": "a", "source": f"a.{ext}"}, {"name": "b", "source": f"b.{ext}"}])
    src = _quiet(RigSource, rig, width=64, transfer="srgb")
    assert src.offsets == [0, 7]
    assert src.metadata["rig"]["sync"] == "timestamps" and src.metadata["rig"]["clocks"] == [kind, kind]


def test_whole_second_creation_times_are_not_used_to_sync(tmp_path):
    """MOV keeps a creation time to the second: too coarse to sync frames, so the content is used instead."""
    frames = [np.full((32, 64, 3), 0.4, np.float32)] * 12
    for name in ("a", "b"):
        _timed_video(tmp_path / f"{name}.mov", frames, 24, {"creation_time": "2026-12-22T04:00:01.500000Z"})
    rig = _rig(tmp_path, [{"name": "a", "source": "a.mov"}, {"name": "b", "source": "b.mov"}])
    src = _quiet(RigSource, rig, width=64, transfer="srgb")
    assert src.metadata["rig"]["sync"] == "content" and src.metadata["rig"]["clocks"] == [None, None]
