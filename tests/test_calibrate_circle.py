"""``envlights calibrate`` on frames without a fish-eye circle: a lat-long map, an ordinary photo, a lit window.

A fish-eye frame is a lit disc on a dark surround; the image circle fitted to anything else is nonsense, so the
command refuses it in one line, exit status 2, and writes nothing. A fish-eye frame (whole or cropped by the
sensor, 8-bit or HDR) still calibrates.
"""
import cv2
import numpy as np
import pytest

from conftest import small_map, small_rgb
from envlights.cli import main
from envlights.errors import EnvlightsError
from envlights.video import find_image_circle
from test_video_cli import _fisheye_of


def _tone_mapped(rgb) -> np.ndarray:
    """8-bit sRGB-ish picture of linear radiance (Reinhard then gamma 2.2), as a camera or a viewer writes it."""
    return np.clip(255.0 * (rgb / (1.0 + rgb)) ** (1 / 2.2) + 0.5, 0, 255).astype(np.uint8)


def _write_png(path, rgb8):
    assert cv2.imwrite(str(path), np.ascontiguousarray(rgb8[:, :, ::-1]))
    return path


def _pinhole(name, width=160, height=120, fov_deg=70.0) -> np.ndarray:
    """An ordinary photo: a perspective view (looking along -z, level) of a shipped map, linear radiance."""
    m = small_map(name, 512)
    f = 0.5 * width / np.tan(np.radians(fov_deg) / 2)
    ys, xs = np.mgrid[0:height, 0:width] + 0.5
    d = np.stack([(xs - width / 2) / f, -(ys - height / 2) / f, -np.ones_like(xs)], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return m.lookup(d.reshape(-1, 3)).reshape(height, width, 3).astype(np.float32)


def _calibrate(path, out, capsys):
    code = main(["calibrate", str(path), "-o", str(out)])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("name", ["city", "studio", "forest"])
def test_a_latlong_map_is_refused_in_one_line(tmp_path, capsys, name):
    """A shipped lat-long map, 8-bit tone-mapped (as a user would feed a JPEG/PNG) and as HDR: exit 2, one line."""
    rgb = small_rgb(name, 512)
    png = _write_png(tmp_path / f"{name}.png", _tone_mapped(rgb))
    from envlights.io import write_exr

    exr = tmp_path / f"{name}.exr"
    write_exr(exr, np.maximum(rgb, 0.0))
    for frame in (png, exr):
        out = tmp_path / "cam.json"
        code, err = _calibrate(frame, out, capsys)
        assert code == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"envlights: error: {frame}: ")
        assert "no fish-eye image circle" in lines[0] and "Traceback" not in err
        assert not out.exists()


def test_an_ordinary_photo_is_refused(tmp_path, capsys):
    """A perspective photo fills the frame: no circle edge; a lit window on black: a rectangle, not round."""
    photo = _write_png(tmp_path / "photo.png", _tone_mapped(_pinhole("city")))
    code, err = _calibrate(photo, tmp_path / "a.json", capsys)
    assert code == 2 and "no fish-eye image circle" in err and len(err.strip().splitlines()) == 1
    window = np.zeros((120, 160, 3), np.float32)
    window[20:100, 30:140] = _pinhole("studio", 110, 80)
    with pytest.raises(EnvlightsError, match="not round"):
        find_image_circle(window)


@pytest.mark.parametrize("kw", [dict(size=96, width=128, cx=61.3, cy=47.8, radius=40.6),
                                dict(size=80, width=128, cx=64.0, cy=40.0, radius=50.0),       # cropped
                                dict(size=60, width=80, cx=40.2, cy=29.9, radius=25.1, model="equisolid")])
@pytest.mark.parametrize("name", ["city", "forest"])
def test_a_fisheye_frame_still_calibrates(tmp_path, capsys, name, kw):
    """Synthetic fish-eye frames of two shipped maps (HDR and 8-bit): the circle within 0.3 px, exit 0."""
    from envlights.io import write_exr
    from envlights.video import load_calibration

    img = _fisheye_of(small_map(name, 128), **kw)
    want = (kw["cx"], kw["cy"], kw["radius"])
    assert find_image_circle(img) == pytest.approx(want, abs=0.3)
    write_exr(tmp_path / "f.exr", img)
    code, err = _calibrate(tmp_path / "f.exr", tmp_path / "cam.json", capsys)
    assert code == 0, err
    cal = load_calibration(tmp_path / "cam.json")
    assert (cal.cx, cal.cy, cal.radius) == pytest.approx(want, abs=0.3)
    # the same frame as an 8-bit picture: only the lit region's outline matters, so the same circle
    assert find_image_circle(_tone_mapped(img).astype(np.float32)) == pytest.approx(want, abs=0.3)
