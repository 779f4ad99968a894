"""Temporal coherence: light streams, their filters, correspondence across frames, the flicker metric."""
import numpy as np
import pytest
from scipy.signal import lfilter

from envlights.maps import EnvMap
from envlights.sphere import rotation_matrix
from envlights.temporal import (FIR_TAPS, FILTERS, IIR_A, IIR_B, FIRFilter, IIRFilter, LightStream, make_filter,
                                match_to, reorder)
from envlights.video import Frame

from video_helpers import run_stream as _run


@pytest.fixture(scope="module")
def city64(city256):
    import cv2

    return EnvMap(cv2.resize(city256.rgb, (128, 64), interpolation=cv2.INTER_AREA), name="city")


def _frames(base, count, step_deg=0.0, noise=0.0, seed=0):
    """A small synthetic video: the map turned ``step_deg`` a frame about +y, optional multiplicative noise."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(count):
        m = base.rotated(rotation_matrix(step_deg * t, 0, 0)) if step_deg else base
        if noise:
            m = m.with_rgb(m.rgb * (1 + noise * rng.standard_normal(m.rgb.shape)).astype(np.float32))
        out.append(Frame(t, t / 22.0, m, f"test#{t}"))
    return out


@pytest.mark.parametrize("filt", FILTERS)
def test_static_video_gives_identical_lights_after_warm_up(city64, filt):
    frames = _frames(city64, 12)
    stream = LightStream(16, "progressive", filt)
    out = _run(stream, frames)
    assert [o.frame for o in out] == list(range(12))
    for o in out[stream.delay + 1:]:
        np.testing.assert_array_equal(o.directions, out[stream.delay].directions)
        np.testing.assert_array_equal(o.rgb, out[stream.delay].rgb)


def test_fir_impulse_response_equals_the_taps():
    f = FIRFilter()
    assert f.delay == 4
    x = np.zeros((30, 1, 7))
    x[10] = 1.0
    ys = [f.push(xi) for xi in x]
    ys = np.array([y[0, 0] for y in ys if y is not None] + [y[0, 0] for y in f.flush()])
    assert len(ys) == 30
    # output for frame t is sum_k b_k x_{t + delay - k}: the impulse at 10 shows up at frames 6 .. 14
    np.testing.assert_allclose(ys[6:15], FIR_TAPS[::-1], atol=1e-15)
    assert np.all(ys[:6] == 0) and np.all(ys[15:] == 0)


@pytest.mark.parametrize("count", [4, 20])
def test_fir_equals_the_convolution_of_the_edge_padded_sequence(count):
    """Every output, the flush's included, is ``y_t = sum_k b_k x_{t + delay - k}`` over the sequence padded by
    repeating its first state into the past and its newest (last) state into the future: exact up to the
    rounding of a 9-term sum (1e-15). Random states make every frame differ, so repeating any other frame at
    the end shows; ``count = 4`` is a stream no longer than the delay (every output comes from the flush)."""
    taps = FIR_TAPS
    x = np.random.default_rng(2).normal(size=(count, 4, 7))
    f = FIRFilter()
    got = [y for y in (f.push(xi) for xi in x) if y is not None] + f.flush()
    assert len(got) == count
    pad = np.concatenate([np.repeat(x[:1], len(taps), 0), x, np.repeat(x[-1:], len(taps), 0)])
    want = [sum(b * pad[len(taps) + t + f.delay - k] for k, b in enumerate(taps)) for t in range(count)]
    np.testing.assert_allclose(np.array(got), np.array(want), rtol=0, atol=1e-14)


def test_iir_state_carried_equals_batch_filter():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 5, 7))
    f = IIRFilter()
    ys = np.array([f.push(xi) for xi in x])
    from scipy.signal import lfilter_zi

    zi = lfilter_zi(IIR_B, IIR_A)[:, None, None] * x[0][None]
    ref, _ = lfilter(IIR_B, IIR_A, x, axis=0, zi=zi)
    np.testing.assert_allclose(ys, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("filt", FILTERS)
def test_filtered_sets_keep_the_maps_energy(city64, filt):
    frames = _frames(city64, 10, step_deg=3.0, noise=0.05)
    frames = [Frame(f.index, f.time, f.envmap.with_rgb(f.envmap.rgb * np.float32(1 + 0.3 * (f.index % 3))), f.name)
              for f in frames]
    out = _run(LightStream(16, "progressive", filt), frames)
    for o, f in zip(out, frames):
        assert o.frame == f.index
        np.testing.assert_allclose(o.rgb.sum(axis=0), f.envmap.total_rgb, rtol=1e-6)   # total_rgb: a float32 sum
        np.testing.assert_allclose(np.linalg.norm(o.directions, axis=1), 1.0, rtol=1e-12)
        assert np.all(o.rgb >= 0)


def test_unknown_filter_is_a_one_line_error():
    from envlights.errors import EnvlightsError

    with pytest.raises(EnvlightsError, match="unknown filter 'wobble'"):
        make_filter("wobble")


def test_matching_restores_a_permuted_set(city64):
    from envlights.lights.baselines import median_cut

    a = median_cut(city64, 16)
    perm = np.random.default_rng(2).permutation(16)
    b = reorder(a, perm)
    order = match_to(a, b)
    np.testing.assert_array_equal(b.directions[order], a.directions)


def _moves(sets):
    d = np.array([s.directions for s in sets])
    return np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=2), -1, 1)))


def test_warm_started_accurate_follows_a_small_turn(city64):
    frames = _frames(city64, 6, step_deg=1.0)
    out = _run(LightStream(16, "accurate", "none"), frames)
    assert all(len(o) == 16 for o in out)
    assert _moves(out).max() < 3.0


def test_matched_median_cut_moves_less_than_unmatched(city64):
    from envlights.lights.baselines import median_cut

    frames = _frames(city64, 6, step_deg=1.0)
    out = _run(LightStream(16, "median-cut", "none"), frames)
    raw = [median_cut(f.envmap, 16) for f in frames]
    assert all(len(o) == 16 for o in out)
    assert _moves(out).mean() < 0.5 * _moves(raw).mean()


# --------------------------------------------------------------------------------------------- adaptive filters
def _one_euro_reference(x, dt, min_cutoff, beta, d_cutoff):
    """The 1-euro filter of Casiez et al. (CHI 2012) on a scalar signal, written out as in the paper."""
    def alpha(fc):
        tau = 1.0 / (2 * np.pi * fc)
        return 1.0 / (1.0 + tau / dt)

    out = [x[0]]
    dx_hat = 0.0
    for v in x[1:]:
        dx = (v - out[-1]) / dt
        dx_hat += alpha(d_cutoff) * (dx - dx_hat)
        out.append(out[-1] + alpha(min_cutoff + beta * abs(dx_hat)) * (v - out[-1]))
    return np.array(out)


def test_one_euro_state_carried_equals_the_papers_filter():
    from envlights.temporal import OneEuroFilter

    rng = np.random.default_rng(3)
    t = np.arange(80)
    red = 2.0 + np.where(t > 40, 1.5, 0.0) + 0.05 * rng.standard_normal(80)      # a step in noise
    x = np.zeros((80, 1, 7))
    x[:, 0, 1] = 1.0
    x[:, 0, 3] = red
    f = OneEuroFilter(min_cutoff=0.3, beta_rgb=2.0, d_cutoff=1.0)
    got = np.array([f.push(xi)[0, 3] for xi in x])
    scale = red[0]                                  # the filter measures speed relative to the first mean light
    ref = _one_euro_reference(red, 1 / 22.0, 0.3, 2.0 / scale, 1.0)
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def _kalman_reference(z, dt, q, r):
    """A textbook constant-velocity Kalman filter (matrices), started at the first measurement."""
    F = np.array([[1.0, dt], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    x = np.array([z[0], 0.0])
    P = np.diag([r, r / dt ** 2])
    out = [z[0]]
    for v in z[1:]:
        x = F @ x
        P = F @ P @ F.T + Q
        S = H @ P @ H.T + r
        K = P @ H.T / S
        x = x + (K * (v - H @ x)).ravel()
        P = (np.eye(2) - K @ H) @ P
        out.append(x[0])
    return np.array(out)


def test_kalman_state_carried_equals_the_textbook_filter():
    from envlights.temporal import KalmanFilter

    rng = np.random.default_rng(4)
    red = 3.0 + 0.01 * np.arange(60) + 0.02 * rng.standard_normal(60)
    x = np.zeros((60, 1, 7))
    x[:, 0, 1] = 1.0
    x[:, 0, 3] = red
    f = KalmanFilter(sigma_rgb=0.02, accel_rgb=0.5, gate=1e9)
    got = np.array([f.push(xi)[0, 3] for xi in x])
    scale = red[0]
    ref = _kalman_reference(red, 1 / 22.0, 0.5 ** 2 * scale ** 2, 0.02 ** 2 * scale ** 2)
    np.testing.assert_allclose(got, ref, rtol=1e-10)


def test_adaptive_filters_hold_a_still_light_and_follow_a_moving_one():
    from envlights.temporal import KalmanFilter, OneEuroFilter

    rng = np.random.default_rng(5)
    for f in (OneEuroFilter(), KalmanFilter()):
        # a light still for 40 frames with 0.1-degree jitter, then turning 1 degree a frame
        a = np.radians(np.r_[np.zeros(40), np.arange(1, 41)] + 0.1 * rng.standard_normal(80))
        d = np.stack([np.sin(a), np.cos(a), np.zeros(80)], axis=1)
        x = np.zeros((80, 1, 7))
        x[:, 0, :3] = d
        x[:, 0, 3:6] = 1.0
        out = np.array([f.push(xi)[0, :3] for xi in x])
        ang = np.degrees(np.arctan2(out[:, 0], out[:, 1]))
        assert np.ptp(ang[10:40]) < 0.3, f.name                    # still: held (jitter 0.1 deg rms)
        lag = np.mean(np.degrees(a[60:]) - ang[60:])
        assert abs(lag) < 3.0, (f.name, lag)                       # moving: follows within a few frames' motion


# --------------------------------------------------------------------------------------------- the flow warp
def test_flow_warp_distributes_points_by_the_map_and_keeps_the_prefix(city64):
    from envlights.sampling import FlowSampler, sequence

    fs = FlowSampler(city64, floor=1e-3)
    pts = sequence("halton", 4096)
    d = fs.directions(pts)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(fs.directions(pts[:100]), d[:100])           # the prefix property
    # share of points in the upper hemisphere and in the brightest pixels' cap against the map's energy shares
    e = city64.luminance * city64.solid_angles
    dirs = city64.directions
    up = float(e[dirs[..., 1] > 0].sum() / e.sum())
    assert abs(np.mean(d[:, 1] > 0) - up) < 0.03
    peak = dirs.reshape(-1, 3)[np.argmax(e)]
    near = dirs.reshape(-1, 3) @ peak > np.cos(np.radians(20))
    share = float(e.ravel()[near].sum() / e.sum())
    assert abs(np.mean(d @ peak > np.cos(np.radians(20))) - share) < 0.05


def _turning(count, **options):
    """A synthetic turning video (the map resampled frame by frame in one geometry, 0.5 degrees a frame)."""
    import warnings

    from envlights.video import SyntheticSource

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return list(SyntheticSource("turn", frames=count, **options))


@pytest.mark.parametrize("projection", ["latlong", "fisheye"])
def test_flow_warp_lights_turn_with_the_map(projection):
    from envlights.sampling import FlowSampler, sequence

    frames = _turning(12, width=128, projection=projection) if projection == "latlong" else \
        _turning(12, width=96, height=96, projection=projection)
    fs = FlowSampler(frames[0].envmap)
    frame0 = fs.frame.copy()
    sets = []
    for f in frames:
        fs.update(f.envmap)
        sets.append(fs.directions(sequence("halton", 48)))
    d = np.array(sets)
    moves = np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=2), -1, 1)))
    assert np.percentile(moves, 99) < 1.0 and moves.max() < 3.0
    # the locked frame turned as the map did: 0.5 degrees a frame about +y
    turn = fs.frame @ frame0.T
    expected = rotation_matrix(0.5 * 11, 0, 0)
    angle = np.degrees(np.arccos(np.clip((np.trace(turn @ expected.T) - 1) / 2, -1, 1)))
    assert angle < 0.5


def test_default_stream_is_smooth_under_a_small_turn():
    frames = _turning(10, width=128)
    out = _run(LightStream(32), frames)
    assert all(len(o) == 32 for o in out) and [o.frame for o in out] == list(range(10))
    assert _moves(out).max() < 3.0


def test_stream_memory_is_bounded(city64):
    frames = _frames(city64, 3)
    for filt in ("fir", "default"):
        stream = LightStream(8, filter=filt)
        for t in range(60):
            f = frames[t % 3]
            stream.push(Frame(t, t / 22.0, f.envmap, f.name))
            assert len(stream._meta) <= stream.delay + 1 and len(stream._maps) <= stream.delay + 1
        assert len(stream.flush()) == stream.delay


# --------------------------------------------------------------------------------------------- flicker metric
def test_flicker_is_zero_for_lights_that_are_the_pixels_and_grows_with_jitter(city64):
    from envlights.lights import LightSet
    from envlights.metrics import flicker, shadow_probes, video_scores, video_truth

    import cv2

    small = EnvMap(cv2.resize(city64.rgb, (32, 16), interpolation=cv2.INTER_AREA), name="tiny")
    frames = _frames(small, 8, noise=0.05)
    truth = video_truth(frames)
    d = small.directions.reshape(-1, 3)
    sa = small.solid_angles.ravel()
    exact = [LightSet(d, f.envmap.rgb.reshape(-1, 3) * sa[:, None], sa, f.envmap.total_rgb, frame=f.index)
             for f in frames]
    r = video_scores(exact, truth)
    assert r["flicker"] < 1e-5 and r["mean_error"] < 1e-5 and r["move_max"] == 0.0
    rng = np.random.default_rng(6)
    jittered = [LightSet(s.directions + 0.05 * rng.standard_normal(s.directions.shape), s.rgb, s.solid_angle,
                         s.total_rgb, frame=s.frame) for s in exact]
    for s in jittered:
        s.directions /= np.linalg.norm(s.directions, axis=1, keepdims=True)
    assert video_scores(jittered, truth)["flicker"] > 100 * max(r["flicker"], 1e-7)
    # the metric itself: identical changes score 0, a doubled change scores its size relative to the mean
    x = np.array([[1.0, 2.0], [1.5, 2.5]])
    assert flicker(x, x) == 0.0
    assert flicker(2 * x - x[0], x) == pytest.approx(0.5 / x.mean())
    probes = shadow_probes(64)
    cap = np.degrees(np.arccos(probes.cap_cos))
    assert cap.min() >= 10.0 and cap.max() <= 40.0


def test_flicker_compares_each_set_with_its_own_frame(city64):
    """The sets are aligned with the truth by their frame number: a delayed stream (its first sets missing, as a
    filter with a delay gives) of exact lights still scores 0, while the same exact lights labelled one frame
    late score the map's own frame-to-frame change (its noise), far from 0."""
    from envlights.lights import LightSet
    from envlights.metrics import video_scores, video_truth

    import cv2

    small = EnvMap(cv2.resize(city64.rgb, (32, 16), interpolation=cv2.INTER_AREA), name="tiny")
    frames = _frames(small, 8, noise=0.05)
    truth = video_truth(frames)
    d = small.directions.reshape(-1, 3)
    sa = small.solid_angles.ravel()

    def exact(f, label):
        return LightSet(d, f.envmap.rgb.reshape(-1, 3) * sa[:, None], sa, f.envmap.total_rgb, frame=label)

    delayed = [exact(f, f.index) for f in frames[2:]]
    r = video_scores(delayed, truth)
    assert r["frames"] == 6 and r["flicker"] < 1e-5 and r["mean_error"] < 1e-5
    late = [exact(f, f.index + 1) for f in frames[:-1]]              # set of frame t presented as frame t + 1
    assert video_scores(late, truth)["flicker"] > 1e-2


def test_bench_video_rejects_an_unknown_sequence(capsys):
    from envlights.cli import main

    assert main(["bench", "video", "--sequences", "static,wobble"]) == 2
    assert "wobble: unknown sequence" in capsys.readouterr().err
