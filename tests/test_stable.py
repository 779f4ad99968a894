"""Stable lights for video (``method='stable'``): fixed reference directions, per-frame powers, key lights."""
import numpy as np
import pytest

from envlights.errors import EnvlightsError
from envlights.maps import EnvMap
from envlights.sphere import rotation_matrix
from envlights.temporal import LightStream, StableLights
from envlights.video import Frame

from video_helpers import run_stream as _run


@pytest.fixture(scope="module")
def city64(city256):
    import cv2

    return EnvMap(cv2.resize(city256.rgb, (128, 64), interpolation=cv2.INTER_AREA), name="city")


def _video(base, count, step_deg=0.0, gain=None):
    out = []
    for t in range(count):
        m = base.rotated(rotation_matrix(step_deg * t, 0, 0)) if step_deg else base
        if gain is not None:
            m = m.with_rgb(m.rgb * np.float32(gain[t]))
        out.append(Frame(t, t / 22.0, m, f"test#{t}"))
    return out


def test_reference_lights_never_move_and_each_set_keeps_the_maps_energy(city64):
    frames = _video(city64, 8, step_deg=1.0)
    out = _run(LightStream(24, "stable", "none", keys=4), frames)
    assert [len(o) for o in out] == [24] * 8
    for o, f in zip(out, frames):
        np.testing.assert_allclose(o.rgb.sum(axis=0), f.envmap.total_rgb, rtol=1e-6)
        assert np.all(o.rgb >= 0)
        np.testing.assert_array_equal(o.directions[4:], out[0].directions[4:])   # the reference set: fixed
    # the key lights follow the turn: light k of one frame is light k of the next, moved about a degree
    d = np.array([o.directions[:4] for o in out])
    moves = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=2), -1, 1)))
    assert moves.max() < 3.0 and moves.mean() > 0.2


def test_static_video_gives_identical_lights_and_powers_follow_the_exposure(city64):
    out = _run(LightStream(16, "stable", "none"), _video(city64, 5))
    for o in out[1:]:
        np.testing.assert_array_equal(o.directions, out[0].directions)
        np.testing.assert_allclose(o.rgb, out[0].rgb, rtol=1e-12)
    gain = [1.0, 2.0, 0.5, 1.0]
    scaled = _run(LightStream(16, "stable", "none"), _video(city64, 4, gain=gain))
    for o, g in zip(scaled, gain):                     # a brighter frame: the same lights, g times the power
        np.testing.assert_allclose(o.rgb, g * scaled[0].rgb, rtol=2e-5)


def test_a_lamp_switching_on_reaches_the_nearest_lights_at_once(city64):
    rgb = city64.rgb.copy()
    lamp = rgb.copy()
    lamp[10:12, 30:32] += 50.0 * rgb.max()                 # a bright patch
    frames = [Frame(0, 0.0, city64, "off"), Frame(1, 1 / 22, city64.with_rgb(lamp), "on")]
    a, b = _run(LightStream(16, "stable", "none", keys=3), frames)
    direction = city64.directions[10:12, 30:32].reshape(-1, 3).mean(axis=0)
    direction /= np.linalg.norm(direction)
    lum = np.array([0.2126, 0.7152, 0.0722])
    gain = (b.rgb - a.rgb) @ lum
    added = float(np.sum(((lamp - rgb) @ lum) * city64.solid_angles))
    # the lamp's energy went to the lights about it (a key light moved onto it, or their cells hold it)
    near = b.directions @ direction > np.cos(np.radians(15))
    assert near.any() and gain[near].sum() > 0.9 * added
    np.testing.assert_allclose(b.rgb.sum(axis=0), frames[1].envmap.total_rgb, rtol=1e-6)


def _lobe_map(direction, height=32, kappa=300.0, ambient=0.05):
    grid = EnvMap(np.ones((height, 2 * height, 3), np.float32))
    lum = ambient + 20.0 * np.exp(kappa * (grid.directions @ np.asarray(direction, float) - 1.0))
    return EnvMap((lum[..., None] * np.ones(3)).astype(np.float32), name="lobe")


@pytest.mark.parametrize("make", ["StableLights", "LightStream"])
def test_powers_are_refit_to_every_frame(make):
    """The directions are the first frame's, the powers each frame's own: a bright lobe that moves 90 degrees
    between two frames of equal energy takes its power with it -- the fixed lights near its new place carry at
    least 90 % of its energy (a light's soft cell reaches 20 degrees past its bisector), those near the old place
    lose it, and the set lights frame 2 as the pixels do (relative RMS irradiance error under 5 %, where the first
    frame's powers are off by more than 50 %)."""
    from conftest import irradiance_error, pixel_irradiance
    from envlights.lights import LightSet
    from envlights.sphere import fibonacci_sphere

    a_dir, b_dir = np.array([1.0, 0.3, 0.0]), np.array([0.0, 0.3, 1.0])
    a_dir, b_dir = a_dir / np.linalg.norm(a_dir), b_dir / np.linalg.norm(b_dir)
    first, second = _lobe_map(a_dir), _lobe_map(b_dir)
    np.testing.assert_allclose(first.total_rgb, second.total_rgb, rtol=1e-3)     # the lobe moved, not dimmed
    if make == "StableLights":
        stable = StableLights(32)
        a, b = stable(first), stable(second)
    else:
        a, b = _run(LightStream(32, "stable", "none"), [Frame(0, 0.0, first, "a"), Frame(1, 1 / 22, second, "b")])
    np.testing.assert_array_equal(a.directions, b.directions)
    lum = np.array([0.2126, 0.7152, 0.0722])
    lobe = float(np.sum((second.luminance - 0.05) * second.solid_angles))
    near_b = b.directions @ b_dir > np.cos(np.radians(40))
    near_a = b.directions @ a_dir > np.cos(np.radians(40))
    assert (b.rgb[near_b] @ lum).sum() > 0.9 * lobe
    assert (b.rgb[near_a] @ lum).sum() < 0.25 * (a.rgb[near_a] @ lum).sum()       # only their ambient left
    normals = fibonacci_sphere(256)
    truth = pixel_irradiance(second, normals)
    assert irradiance_error(b, truth, normals) < 0.05
    stale = LightSet(a.directions, a.rgb, a.solid_angle, second.total_rgb)
    assert irradiance_error(stale, truth, normals) > 0.5


@pytest.mark.parametrize("keys", [-1, 16, 2.5, "x"])
def test_bad_key_counts_get_one_line_errors(keys):
    with pytest.raises(EnvlightsError, match="--keys"):
        StableLights(16, keys=keys)


def test_unknown_stable_option_is_a_one_line_error():
    with pytest.raises(EnvlightsError, match="stable lights"):
        LightStream(16, "stable", "none", warp="flow")


def test_cli_video_stable_with_keys(tmp_path, capsys):
    from envlights.cli import main
    from envlights.io import read_jsonl

    out = tmp_path / "stable.jsonl"
    code = main(["video", "synthetic:turn?frames=4&width=64", "-n", "12", "--method", "stable", "--keys", "2",
                 "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    objs = read_jsonl(out)
    assert len(objs) == 4 and all(len(o["lights"]) == 12 for o in objs)
    code = main(["video", "synthetic:turn?frames=4&width=64", "-n", "12", "--method", "stable", "--keys", "12",
                 "-o", str(tmp_path / "bad.jsonl")])
    err = capsys.readouterr().err
    assert code == 2 and err.strip().startswith("envlights: error: --keys 12") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad.jsonl").exists()
    code = main(["video", "synthetic:turn?frames=4&width=64", "-n", "12", "--method", "progressive", "--keys", "2",
                 "-o", str(tmp_path / "b.jsonl")])
    assert code == 2 and "--keys does not apply" in capsys.readouterr().err


def test_stable_lights_stream_without_a_filter():
    from envlights.temporal import default_filter

    stream = LightStream(8, "stable")          # the default is steady lights (tests/test_steady.py)
    assert stream.method == "stable" and stream.filter.name == default_filter("stable") == "none"
    assert stream.power == "method" and stream.delay == 0
    assert LightStream(8).power == "method" and LightStream(8).delay == 0
    assert LightStream(8, "progressive").filter.name == "one-euro"
