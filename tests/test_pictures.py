"""Pictures for looking at: the one exposure (EV from the map's median luminance) and the ACES filmic tone curve
(envlights.colour), used alike by render, composite and their MP4s."""
import numpy as np
import pytest

from envlights import EnvMap
from envlights.colour import MID_GREY, aces_filmic, default_exposure, tonemap, weighted_median

from gl_helpers import require_gl


def test_aces_curve_is_narkowicz_fit_clamped_and_monotone():
    x = np.concatenate([[0.0], np.geomspace(1e-4, 1e3, 400)])
    f = aces_filmic(x)
    assert f[0] == 0.0 and np.all(np.diff(f) >= 0) and f.max() == 1.0 and f.min() >= 0.0
    # the fit's value at 1 (2.54 / 3.16) and its asymptote 2.51 / 2.43 > 1, hence the clamp
    assert aces_filmic(1.0) == pytest.approx(2.54 / 3.16, rel=1e-15)
    assert aces_filmic(-3.0) == 0.0
    # tonemap('aces') = sRGB OETF of the curve of the exposed value
    v = tonemap([[0.09, 0.09, 0.09]], exposure=2.0, curve="aces")[0, 0]
    a = aces_filmic(0.18)
    assert v == pytest.approx(1.055 * a ** (1 / 2.4) - 0.055, rel=1e-12)


def test_default_exposure_is_log2_of_mid_grey_over_the_solid_angle_weighted_median():
    assert default_exposure(np.full((8, 16, 3), 2.0)) == pytest.approx(np.log2(MID_GREY / 2.0), abs=1e-12)
    # two polar caps of 5 rows each at 10 over a band of 6 rows at 1: most pixels (10 of 16 rows) are bright, but
    # the caps hold 2 (1 - cos(5 pi / 16)) / 2 = 0.44 of the sphere, so the median by solid angle is 1
    h = 16
    rgb = np.ones((h, 2 * h, 3))
    rgb[:5], rgb[-5:] = 10.0, 10.0
    assert np.median(rgb[..., 1]) == 10.0 and 1.0 - np.cos(5 * np.pi / 16) < 0.5
    assert default_exposure(rgb) == pytest.approx(np.log2(MID_GREY / 1.0), abs=1e-12)
    rgb[5], rgb[-6] = 10.0, 10.0                      # 6 rows a cap: 1 - cos(6 pi / 16) = 0.62 > 0.5
    assert default_exposure(rgb) == pytest.approx(np.log2(MID_GREY / 10.0), abs=1e-12)
    # an EnvMap gives the same as its lat-long array (its own solid angles)
    rng = np.random.default_rng(3)
    img = rng.lognormal(0.0, 2.0, (12, 24, 3)).astype(np.float32)
    assert default_exposure(EnvMap(img)) == pytest.approx(default_exposure(img), abs=1e-6)
    # a mostly black map: the median of the lit part; an all-black one: 0
    dark = np.zeros((8, 16, 3))
    dark[3, 2] = 0.36
    assert default_exposure(dark) == pytest.approx(-1.0, abs=1e-12)
    assert default_exposure(np.zeros((8, 16, 3))) == 0.0


def test_weighted_median_counts_weights_not_samples():
    assert weighted_median([1.0, 2.0, 3.0], [1.0, 1.0, 1.0]) == 2.0
    assert weighted_median([1.0, 2.0, 3.0], [0.1, 0.1, 5.0]) == 3.0
    assert weighted_median([1.0, np.nan, 3.0], [3.0, 9.0, 1.0]) == 1.0
    assert np.isnan(weighted_median([], []))


def _ball(tmp_path):
    import trimesh
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(subdivisions=2, radius=0.5).apply_translation((0, 0.5, 0)).export(path)
    return path


def test_plate_render_and_composite_share_one_exposure(tmp_path):
    """The composite PNG shows the plate's untouched pixels exactly as the plate tone-mapped at the map's EV, and a
    bright patch added to the plate changes no other pixel (no per-image auto exposure)."""
    require_gl()
    import cv2

    from envlights.cli import main
    from envlights.io import write_exr

    rng = np.random.default_rng(5)
    env_rgb = rng.uniform(0.2, 3.0, (16, 32, 3)).astype(np.float32)
    env = tmp_path / "env.exr"
    write_exr(env, env_rgb)
    plate_rgb = rng.uniform(0.0, 2.0, (24, 32, 3)).astype(np.float32)
    ev = default_exposure(env_rgb)
    expected = np.round(tonemap(plate_rgb, exposure=2.0 ** ev, curve="aces") * 255).astype(np.uint8)
    outs = []
    for k, patch in enumerate((0.0, 500.0)):
        p = plate_rgb.copy()
        p[0:3, 0:3] += patch                        # a sun in the plate's corner, away from the object
        plate = tmp_path / f"plate{k}.exr"
        write_exr(plate, p)
        out = tmp_path / f"comp{k}.png"
        assert main(["composite", "--background", str(plate), "--env", str(env), "-n", "8", "--mesh",
                     str(_ball(tmp_path)), "--camera-origin", "0,1.5,3", "--camera-target", "0,0.3,0",
                     "-o", str(out)]) == 0
        outs.append(cv2.imread(str(out))[..., ::-1])
    same = np.all(outs[0] == expected, axis=-1)
    assert same.mean() > 0.3 and (~same).sum() > 20    # the object and its shadow changed pixels, the rest is the plate
    # the plate's region: equal in both composites, and equal to the plate at the same EV
    region = same.copy()
    region[0:3, 0:3] = False
    np.testing.assert_array_equal(outs[1][region], expected[region])
    # a render of the map at the same default EV: its background pixels are the map at 2**EV as well
    png = tmp_path / "render.png"
    assert main(["render", "--env", str(env), "-n", "8", "--scene", "plane", "--size", "16x12", "-o",
                 str(png)]) == 0
    exr = tmp_path / "render.exr"
    assert main(["render", "--env", str(env), "-n", "8", "--scene", "plane", "--size", "16x12", "-o",
                 str(exr)]) == 0
    from envlights.io import read_hdr
    lin = read_hdr(exr)
    want = np.round(tonemap(lin, exposure=2.0 ** ev, curve="aces") * 255).astype(np.uint8)
    np.testing.assert_array_equal(cv2.imread(str(png))[..., ::-1], want)
    assert main(["render", "--env", str(env), "-n", "8", "--scene", "plane", "--size", "16x12", "--exposure", "1",
                 "-o", str(png)]) == 0
    want = np.round(tonemap(lin, exposure=2.0, curve="aces") * 255).astype(np.uint8)
    np.testing.assert_array_equal(cv2.imread(str(png))[..., ::-1], want)
