"""`envlights view` following a light source live, headless: the JSON Lines follower (a writer thread appends
lines as `envlights video` does) and the in-process video follower (LightStream on a synthetic source)."""
import json
import os

import numpy as np
import pytest

from envlights import LightSet
from envlights.errors import EnvlightsError


def _line(frame, n=3):
    rng = np.random.default_rng(frame)
    d = rng.normal(size=(n, 3))
    ls = LightSet(d / np.linalg.norm(d, axis=1, keepdims=True), rng.uniform(0, 1, (n, 3)), frame=frame)
    return json.dumps(ls.to_dict()) + "\n", ls


def test_follower_picks_up_lines_as_a_writer_appends_them(tmp_path):
    from envlights.render.gl import JsonlFollower

    path = tmp_path / "lights.jsonl"
    follower = JsonlFollower(path)
    assert follower.poll() == []                  # no file yet: waited for
    expected = [_line(k)[1] for k in range(12)]

    # the writer (as envlights video: one line a frame, flushed) and the follower take turns, deterministically:
    # after each flushed line the follower has exactly that line; half a line is held until its newline
    got = []
    with open(path, "w") as f:
        for k in range(12):
            text = _line(k)[0]
            if k % 3 == 2:                        # a frame written in two pieces
                f.write(text[:25])
                f.flush()
                assert follower.poll() == []
                text = text[25:]
            f.write(text)
            f.flush()
            new = follower.poll()
            assert [ls.frame for ls in new] == [k]
            got += new
    assert [ls.frame for ls in got] == list(range(12))
    for a, b in zip(got, expected):
        np.testing.assert_allclose(a.directions, b.directions, rtol=1e-12)
        np.testing.assert_allclose(a.rgb, b.rgb, rtol=1e-12)
    assert follower.poll() == [] and follower.line == 12


def test_a_partial_last_line_waits_for_its_newline(tmp_path):
    from envlights.render.gl import JsonlFollower

    path = tmp_path / "lights.jsonl"
    first, _ = _line(0)
    second, ls2 = _line(1)
    path.write_text(first + second[:40])
    follower = JsonlFollower(path)
    assert [ls.frame for ls in follower.poll()] == [0]
    assert follower.poll() == []
    with open(path, "a") as f:
        f.write(second[40:-1])                    # still no newline
    assert follower.poll() == []
    with open(path, "a") as f:
        f.write("\n")
    (got,) = follower.poll()
    assert got.frame == 1
    np.testing.assert_allclose(got.rgb, ls2.rgb)


def test_from_end_skips_what_is_there(tmp_path):
    from envlights.render.gl import JsonlFollower

    path = tmp_path / "lights.jsonl"
    path.write_text(_line(0)[0] + _line(1)[0])
    follower = JsonlFollower(path, from_end=True)
    assert follower.poll() == []
    with open(path, "a") as f:
        f.write(_line(2)[0])
    assert [ls.frame for ls in follower.poll()] == [2]


@pytest.mark.parametrize("how", ["truncated", "rewritten longer", "replaced", "removed"])
def test_a_truncated_or_replaced_file_is_a_one_line_error(tmp_path, how):
    from envlights.render.gl import JsonlFollower

    path = tmp_path / "lights.jsonl"
    path.write_text(_line(0)[0] + _line(1)[0])
    follower = JsonlFollower(path)
    assert len(follower.poll()) == 2
    if how == "truncated":
        path.write_text(_line(5)[0])              # envlights video started again: "w" truncates
    elif how == "rewritten longer":               # restarted and already past the old end when polled
        path.write_text(_line(5)[0] + _line(6)[0] + _line(7)[0])
    elif how == "replaced":
        other = tmp_path / "other.jsonl"
        other.write_text(_line(5)[0] + _line(6)[0] + _line(7)[0])
        os.replace(other, path)
    else:
        path.unlink()
    with pytest.raises(EnvlightsError) as exc:
        follower.poll()
    msg = str(exc.value)
    assert msg.startswith(str(path)) and "\n" not in msg
    assert ("removed" if how == "removed" else "truncated or replaced") in msg


def test_a_bad_complete_line_names_its_line(tmp_path):
    from envlights.render.gl import JsonlFollower

    path = tmp_path / "lights.jsonl"
    path.write_text(_line(0)[0] + "{not json\n")
    with pytest.raises(EnvlightsError, match=r"lights.jsonl: line 2 is not valid JSON"):
        JsonlFollower(path).poll()
    path.write_text(_line(0)[0] + '{"lights": 3}\n')
    with pytest.raises(EnvlightsError, match=r"line 2"):
        JsonlFollower(path).poll()


def test_video_follower_gives_each_set_the_map_of_its_frame():
    """LightStream in-process on synthetic:turn: every set comes with its own frame's map (the stream lags by
    its delay), the sets carry the map's energy, and the source's end flushes the rest."""
    from envlights.render.gl import VideoFollower
    from envlights.video import open_source

    spec = "synthetic:turn?frames=6&size=32x16"
    frames = [f.envmap for f in open_source(spec)]
    follower = VideoFollower(spec, n=8)
    pairs = []
    for _ in range(20):
        pairs += follower.poll()
        if follower.done:
            break
    assert follower.done and [ls.frame for ls, _ in pairs] == list(range(6))
    for ls, env in pairs:
        np.testing.assert_array_equal(env.rgb, frames[ls.frame].rgb)
        np.testing.assert_allclose(ls.rgb.sum(axis=0), env.total_rgb, rtol=1e-5)
    assert follower.poll() == []


@pytest.mark.parametrize("argv, message", [
    (["--follow", "--lights", "sets.json"], "--follow needs --lights FILE.jsonl"),
    (["--follow"], "--follow needs --lights FILE.jsonl"),
    (["--video", "synthetic:turn", "--lights", "x.jsonl"], "--video makes the lights"),
    (["--video", "synthetic:turn", "--follow", "--lights", "x.jsonl"], "exclude each other"),
    (["--video", "synthetic:turn", "--cuts", "auto"], "--cuts with --video"),
])
def test_view_live_options_are_checked_before_any_window(argv, message, capsys):
    from envlights.cli import main

    assert main(["view", "--scene", "spheres", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("envlights: error: ") and message in err and "\n" not in err


def test_follower_refuses_a_fifo_or_a_folder_without_blocking(tmp_path):
    from envlights.render.gl import JsonlFollower

    fifo = tmp_path / "lights.jsonl"
    os.mkfifo(fifo)                          # opening it for reading would wait for a writer
    with pytest.raises(EnvlightsError, match="not a regular file"):
        JsonlFollower(fifo).poll()
    with pytest.raises(EnvlightsError, match="is a directory"):
        JsonlFollower(tmp_path).poll()


@pytest.mark.parametrize("earlier", [False, True])
def test_follower_follows_envlights_video_while_it_writes_and_after_the_replace(tmp_path, capsys, monkeypatch,
                                                                               earlier):
    """envlights video writes its lines to a temporary beside the output and replaces the output at the end: the
    follower, polled before each frame is read, has every line written so far (from the temporary), and goes on
    under the output's name after the replace without an error or a repeated set. With an earlier run's file at
    the output's name (older), the run's temporary is the newer file and is the one followed."""
    from envlights.cli import main
    from envlights.render.gl import JsonlFollower
    from envlights.video import FrameSource, open_source as real_open

    path = tmp_path / "lights.jsonl"
    if earlier:
        path.write_text(_line(0)[0] * 3)
        os.utime(path, (1.0e9, 1.0e9))          # an earlier run's lines, written long before
    follower = JsonlFollower(path)
    got = []

    class Watched(FrameSource):
        def __init__(self, inner):
            self.inner, self.fps, self.name, self.length = inner, inner.fps, inner.name, None

        def __iter__(self):
            for k, f in enumerate(self.inner):
                if k:                              # the sets of frames 0 .. k-1 are written and flushed
                    got.extend(follower.poll())
                    assert [ls.frame for ls in got] == list(range(k))
                yield f

    monkeypatch.setattr("envlights.video.open_source", lambda spec, **kw: Watched(real_open(spec, **kw)))
    code = main(["video", "synthetic:static?frames=5&width=32", "-n", "4", "--filter", "none", "-o", str(path),
                 "--progress", "off"])
    assert code == 0, capsys.readouterr().err
    got.extend(follower.poll())                   # the last line, now under the output's name
    assert [ls.frame for ls in got] == list(range(5))
    assert follower.poll() == [] and follower.line == 5
    assert len(path.read_text().splitlines()) == 5
