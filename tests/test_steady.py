"""Steady lights, the default stream (issue 15): still while the sources stay, following a lasting change,
never a jump -- the behaviour itself, on small lasting-change sequences (envlights.video.ChangeSource)."""
import numpy as np
import pytest

from envlights.metrics import lasting_scores, lasting_truth
from envlights.temporal import DEFAULT_METHOD, LightStream, SteadyLights, default_filter, moved_share
from envlights.temporal._steady import ENERGETIC, SPEED
from envlights.video import ChangeSource

N = 16


def _run(video, method=DEFAULT_METHOD, **kw):
    stream, sets = LightStream(N, method, "none", **kw), []
    for f in video:
        sets += stream.push(f)
    return sets + stream.flush()


def _angles(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


@pytest.fixture(scope="module")
def sun():
    """A bright sun (8 x the sky) crossing 60 degrees of sky in 150 frames (0.4 degrees a frame) over city."""
    return list(ChangeSource("sun-crossing", frames=150, arc=60.0, power=8.0, width=64))


def test_the_default_stream_is_steady_and_unfiltered():
    assert DEFAULT_METHOD == "steady" and default_filter(DEFAULT_METHOD) == "none"
    assert LightStream(4).tracker.method == "steady"


def test_moved_share_sees_motion_not_gain_or_dimming():
    rng = np.random.default_rng(1)
    a = rng.uniform(0.5, 1.0, 400)
    assert moved_share(a, 3.0 * a) == pytest.approx(0.0, abs=1e-12)             # exposure: no motion
    dim = a.copy()
    dim[:40] *= 0.1                                                              # an occluder: a loss alone
    assert moved_share(a, dim) == pytest.approx(0.0, abs=1e-12)
    sky = np.ones(400)
    sky[10] = 50.0
    moved = np.roll(sky, 1)                                            # a sun moved to the next block: 49 moved
    assert moved_share(sky, moved) == pytest.approx(49.0 / sky.sum(), rel=1e-12)
    assert moved_share(sky, 2.0 * moved) == pytest.approx(49.0 / sky.sum(), rel=1e-12)   # and a gain besides


def test_a_sun_crossing_the_sky_is_followed_within_a_few_frames(sun):
    """The lights start to follow within 3 frames (the moved share passes its threshold once the sun has crossed
    part of a block) and from frame 10 on a light stays within 5.6 degrees of the sun (one pixel of the 64 x 32
    frame: the sun's energy is resolved no finer); the error stays within 1.5 x that of warm-started accurate, as
    the issue's floor says."""
    sets = _run(sun)
    d = np.array([s.directions for s in sets])
    moving = np.flatnonzero(_angles(d[1:], d[:-1]).max(axis=1) > 0)
    assert moving.size and moving[0] <= 3
    src = ChangeSource("sun-crossing", frames=150, arc=60.0, power=8.0, width=64)
    dist = np.array([_angles(s.directions, src.light_direction(s.frame)).min() for s in sets])
    assert dist[10:].max() < 360.0 / 64, dist[10:].max()
    truth = lasting_truth(sun)
    steady, acc = lasting_scores(sets, truth), lasting_scores(_run(sun, "accurate"), truth)
    stable = lasting_scores(_run(sun, "stable"), truth)
    assert steady["error"] <= 1.5 * acc["error"] and stable["error"] > 3 * acc["error"]


def test_no_light_jumps(sun):
    """Every light's move is at most SPEED degrees a frame (rounding aside), those that carry energy (at least
    ENERGETIC of the set's luminance) included; the lamp moves no light at all."""
    for video in (sun, list(ChangeSource("pan", frames=80, duration=40, width=64)),
                  list(ChangeSource("lamp-switch", frames=60, period=20, power=4.0, width=64))):
        sets = _run(video)
        d = np.array([s.directions for s in sets])
        y = np.array([np.maximum(s.luminance, 0.0) for s in sets])
        share = y / y.sum(axis=1, keepdims=True)
        step = _angles(d[1:], d[:-1])
        assert step.max() <= SPEED + 1e-6
        assert np.where(share[:-1] >= ENERGETIC, step, 0.0).max() > 0 or video is not sun
    assert step.max() == 0.0                                                     # the lamp moved no light


def test_a_sixty_frame_occluder_moves_no_light():
    """A person passing in front of the brightest region for 60 frames: the directions do not change at all
    (warm-started accurate moves its lights there), while the powers follow the frame (each set sums to it)."""
    video = list(ChangeSource("person", frames=100, start=20, duration=60, width=64))
    sets = _run(video)
    d = np.array([s.directions for s in sets])
    assert np.array_equal(d, np.broadcast_to(d[0], d.shape))
    for s, f in zip(sets, video):
        np.testing.assert_allclose(s.rgb.sum(axis=0), f.envmap.total_rgb, rtol=1e-9)
    y = np.array([s.luminance.sum() for s in sets])
    assert y[50] < y[0]                                                          # the powers saw the occluder
    acc = np.array([s.directions for s in _run(video, "accurate")])
    assert _angles(acc[1:], acc[:-1]).max() > 0.1


def test_a_lamp_switching_moves_no_light_and_its_power_follows_at_once():
    video = list(ChangeSource("lamp-switch", frames=40, period=20, power=4.0, width=64))
    sets = _run(video)
    d = np.array([s.directions for s in sets])
    assert np.array_equal(d, np.broadcast_to(d[0], d.shape))
    total = np.array([s.luminance.sum() for s in sets])
    exact = np.array([f.envmap.total_luminance for f in video])
    np.testing.assert_allclose(total, exact, rtol=1e-9)                          # the step reaches the powers


def test_steady_lights_options_and_first_frame():
    video = list(ChangeSource("hand-held", frames=3, width=32))
    first = SteadyLights(8)(video[0].envmap)
    assert len(first) == 8 and first.method == "steady" and first.extra == {"following": False}


def test_bench_lasting_rows_floors_and_bad_parts(capsys):
    """The bench's lasting part on two short sequences: every row scored, the floors judged from the rows (a
    floor PASSes exactly when its inequality holds), and a bad --parts value is one line, status 2."""
    from envlights.bench import lasting_floors, lasting_table
    from envlights.cli import main

    table = lasting_table(8, None, scenes=["person", "pan"], projections=["latlong"], frames=12, progress=False)
    assert set(table) == {"person, latlong", "pan, latlong"}
    for res in table.values():
        assert set(res["rows"]) == {"steady (default)", "stable", "accurate, warm-started"}
        assert all(r["frames"] == 12 for r in res["rows"].values())
    floors = lasting_floors(table)
    assert len(floors) == 4 + 3                                  # person has the still-source floor too
    d, a = table["pan, latlong"]["rows"]["steady (default)"], table["pan, latlong"]["rows"]["accurate, warm-started"]
    assert floors[4]["ok"] == (d["error"] <= 1.5 * a["error"])
    assert main(["bench", "video", "--parts", "nope"]) == 2
    assert capsys.readouterr().err.strip() == "envlights: error: --parts nope: expected classic, lasting or both"


def test_lights_that_are_the_pixels_have_no_excess_flicker_and_no_error():
    """The excess flicker compares the lights' luminance share beyond each cut with the *pixels'* share (weights
    Y_p omega_p): a light set that is the frame's pixels themselves (one light a pixel, rgb = L_p omega_p) has
    V = V* and E = E* on every frame, so its excess flicker and its error are 0 up to float32 rounding (a share's
    error is then ~1e-7, far below the 1e-2 a noisy frame's share changes by)."""
    from envlights import LightSet
    from envlights.colour import LUMINANCE
    from envlights.metrics import soft_cut
    from envlights.metrics._flicker import lit_pixels

    video = list(ChangeSource("sun-crossing", frames=4, arc=20.0, power=4.0, width=32, noise=0.05))
    sets = []
    for f in video:
        lit, d, sa = lit_pixels(f.envmap)
        rgb = f.envmap.rgb.reshape(-1, 3)[lit].astype(np.float64) * sa[:, None]
        s = LightSet(d, rgb, sa, f.envmap.total_rgb)
        s.frame = f.index
        sets.append(s)
    truth = lasting_truth(video)
    for s, v_star in zip(sets, truth.V):
        y = s.rgb @ LUMINANCE
        v = soft_cut(truth.axes, s.directions).astype(np.float64) @ (y / y.sum())
        assert np.abs(v - v_star).max() < 1e-5 and 0.1 < v.mean() < 0.6          # a cap of cosine 0.3: 0.35
    scores = lasting_scores(sets, truth)
    assert scores["excess_flicker"] < 1e-6 and scores["error"] < 1e-5, scores


def test_a_frame_of_more_pixels_than_the_power_points_gets_block_powers(monkeypatch):
    """Beyond POWER_POINTS lit pixels the powers come from b x b pixel blocks (bounded memory for any frame size):
    the energy is still the frame's exactly, and the irradiance of the same lights differs from the per-pixel
    powers' only where a block straddles a normal's horizon (2 x 2 blocks of 5.6 degrees here: well under 2 %)."""
    import envlights.temporal._steady as steady
    from envlights.metrics import relative_rms
    from envlights.sphere import fibonacci_sphere

    video = list(ChangeSource("person", frames=2, width=64))
    exact = SteadyLights(16)(video[0].envmap)
    monkeypatch.setattr(steady, "POWER_POINTS", 512)
    blocks = SteadyLights(16)
    got = blocks(video[0].envmap)
    assert blocks._geometry.cosine is None                                      # the block path ran
    np.testing.assert_allclose(got.directions, exact.directions)
    np.testing.assert_allclose(got.rgb.sum(axis=0), video[0].envmap.total_rgb, rtol=1e-9)
    normals = fibonacci_sphere(200)
    assert relative_rms(got.irradiance(normals)[:, 1], exact.irradiance(normals)[:, 1]) < 0.02
