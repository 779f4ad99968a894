"""The command line: sample end to end, help texts, one-line errors with a non-zero exit, nothing half-written."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from envlights.cli import main
from envlights.io import write_exr

from conftest import require_mitsuba


def run(*args):
    """Run the CLI as a user does (a fresh process)."""
    r = subprocess.run([sys.executable, "-m", "envlights.cli", *map(str, args)], capture_output=True, text=True,
                       env={**os.environ, "PYTHONWARNINGS": "default"}, timeout=300)
    return r.returncode, r.stdout, r.stderr


def test_sample_writes_conventions_json_and_plot(tmp_path, small_exr):
    out, png = tmp_path / "l.json", tmp_path / "l.png"
    rc, so, se = run("sample", small_exr, "-n", 32, "--method", "progressive", "-o", out, "--plot", png)
    assert rc == 0, se
    obj = json.loads(out.read_text())
    assert obj["format"] == "envlights.lights/1" and obj["method"] == "progressive" and len(obj["lights"]) == 32
    assert obj["source"] == "studio256.exr"
    rgb = np.array([l["rgb"] for l in obj["lights"]])
    # progressive lights are balanced to sum to total_rgb (float64 rounding of 32 terms) and JSON keeps every digit
    np.testing.assert_allclose(rgb.sum(0), obj["total_rgb"], rtol=1e-12)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "32 lights" in so


def test_sample_accurate_warm_start_and_every_method(tmp_path, small_exr):
    first = tmp_path / "a.json"
    assert main(["sample", str(small_exr), "-n", "8", "-o", str(first)]) == 0
    assert main(["sample", str(small_exr), "-n", "8", "--init", str(first), "--iterations", "2",
                 "-o", str(tmp_path / "b.json")]) == 0
    assert json.loads((tmp_path / "b.json").read_text())["warm_start"] is True
    for method in ("iid", "halton-latlong", "median-cut", "variance-min"):
        assert main(["sample", str(small_exr), "-n", "5", "--method", method, "-o", str(tmp_path / f"{method}.json")]) == 0
        assert len(json.loads((tmp_path / f"{method}.json").read_text())["lights"]) == 5


def test_fisheye_projection_from_the_cli(tmp_path):
    p = tmp_path / "fish.exr"
    rgb = np.full((100, 100, 3), 0.5, np.float32)
    rgb[50, 80] = 1e4                                   # a sun towards +x, 36 degrees above the horizon
    write_exr(p, rgb)
    out = tmp_path / "f.json"
    assert main(["sample", str(p), "-n", "4", "--projection", "fisheye", "--fov", "180", "--lens", "equidistant",
                 "-o", str(out)]) == 0
    d = np.array([l["direction"] for l in json.loads(out.read_text())["lights"]])
    assert d[:, 1].min() >= 0
    brightest = d[np.argmax([np.sum(l["rgb"]) for l in json.loads(out.read_text())["lights"]])]
    assert brightest[0] > 0.5 and abs(brightest[2]) < 0.1


@pytest.mark.parametrize("args,message", [
    (["sample", "nope.exr", "-n", "4", "-o", "{tmp}/x.json"], "envlights: error: nope.exr: no such file"),
    (["sample", "{map}", "-n", "4", "-o", "{tmp}/nodir/x.json"], "does not exist"),
    (["sample", "{map}", "-n", "4", "--fov", "90", "-o", "{tmp}/x.json"], "--fov and --lens apply to --projection fisheye only"),
    (["sample", "{map}", "-n", "4", "--projection", "fisheye", "--fov", "-3", "-o", "{tmp}/x.json"], "field of view"),
    (["sample", "{map}", "-n", "4", "--init", "{tmp}/none.json", "-o", "{tmp}/x.json"], "none.json: no such file"),
    (["sample", "{square}", "-n", "4", "-o", "{tmp}/x.json"], "a lat-long map must be 2:1"),
    (["sample", "{black}", "-n", "4", "-o", "{tmp}/x.json"], "the map is black"),
    (["sample", "{map}", "-n", "4", "--method", "progressive", "--sequence", "bluenoise", "-o", "{tmp}/x.json",
      "--iterations", "3"], "--iterations applies to --method accurate only"),
])
def test_errors_are_one_line_with_nonzero_exit_and_nothing_written(tmp_path, small_exr, args, message):
    square = tmp_path / "square.exr"
    write_exr(square, np.ones((8, 8, 3), np.float32))
    black = tmp_path / "black.exr"
    write_exr(black, np.zeros((8, 16, 3), np.float32))
    args = [a.format(tmp=tmp_path, map=small_exr, square=square, black=black) for a in args]
    rc, so, se = run(*args)
    assert rc == 2
    lines = [l for l in se.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("envlights: error:") and message in lines[0], se
    assert "Traceback" not in se
    assert not (tmp_path / "x.json").exists()


def test_bad_option_values_are_usage_errors(tmp_path, small_exr):
    rc, so, se = run("sample", small_exr, "-n", "zero", "-o", tmp_path / "x.json")
    assert rc == 2 and "expected a positive integer, got 'zero'" in se and "Traceback" not in se
    rc, so, se = run("sample", small_exr, "-n", "4", "--method", "nope", "-o", tmp_path / "x.json")
    assert rc == 2 and "invalid choice: 'nope'" in se


def test_clamped_pixels_are_a_warning_not_an_error(tmp_path):
    p = tmp_path / "neg.exr"
    rgb = np.ones((16, 32, 3), np.float32)
    rgb[3, 4, 1] = -1
    rgb[5, 6, 0] = np.nan
    write_exr(p, rgb)
    rc, so, se = run("sample", p, "-n", "4", "-o", tmp_path / "x.json")
    assert rc == 0
    assert se.startswith("envlights: warning: ") and "neg.exr: clamped 2 pixel value(s) to 0 (1 NaN or infinite, 1 negative)" in se


def test_help_texts(capsys):
    rc, so, se = run("--help")                          # one fresh process, as a user runs it
    assert rc == 0 and "sample" in so and "bench" in so
    for sub in (["sample"], ["bench"], ["bench", "speed"], ["bench", "quality"], ["bench", "motion"],
                ["bench", "render"]):                  # the same parser in-process (a process start each is 1-2 s)
        assert main([*sub, "--help"]) == 0
        so = capsys.readouterr().out
        assert "usage: envlights " + " ".join(sub) in so and len(so) > 200


def test_bench_quality_command(tmp_path, small_exr):
    js, png = tmp_path / "q.json", tmp_path / "q.png"
    rc, so, se = run("bench", "quality", small_exr, "-n", "4,16", "--methods",
                     "progressive,accurate,iid,median-cut,halton-latlong", "--json", js, "--plot", png, "--quiet")
    assert rc == 0, se
    assert "studio256.exr" in so and "geometric mean" in so and "progressive / iid" in so
    assert "| map | progressive / halton-latlong, n=4 | progressive / halton-latlong, n=16 |" in so
    res = json.loads(js.read_text())
    assert res["ns"] == [4, 16] and set(res["per_map"]["studio256.exr"]) == {"progressive", "accurate", "iid",
                                                                             "median-cut", "halton-latlong"}
    per = res["per_map"]["studio256.exr"]
    assert res["ratios"]["progressive / halton-latlong"]["studio256.exr"]["16"] == pytest.approx(
        per["progressive"]["16"]["E"] / per["halton-latlong"]["16"]["E"])
    assert "accurate / variance-min" not in res["ratios"]               # variance-min did not run
    m = res["per_map"]["studio256.exr"]["accurate"]["16"]
    assert 0 < m["E"] < 1 and m["energy_error"] < 1e-5 and len(m["E_rgb"]) == 3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rc, so, se = run("bench", "quality", small_exr, "--methods", "nope")
    assert rc == 2 and "unknown method(s) nope" in se and se.count("\n") == 1
    rc, so, se = run("bench", "quality", tmp_path / "none.exr")
    assert rc == 2 and "none.exr: no such file" in se


@pytest.mark.parametrize("command", [["sample", "{map}", "-n", "4", "-o", "{tmp}/x.json", "--plot", "{tmp}/x.png"],
                                     ["bench", "quality", "{map}", "-n", "4", "--plot", "{tmp}/x.png"]])
def test_plot_without_matplotlib_is_one_line_saying_what_to_install(tmp_path, small_exr, monkeypatch, capsys,
                                                                    command):
    monkeypatch.setitem(sys.modules, "matplotlib", None)        # makes `import matplotlib` fail
    args = [a.format(map=small_exr, tmp=tmp_path) for a in command]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["envlights: error: --plot needs matplotlib: pip install 'envlights[plot]'"]
    assert not any(tmp_path.iterdir())                          # refused before any work: nothing written


def test_bench_speed_command(tmp_path, small_exr):
    js = tmp_path / "s.json"
    rc, so, se = run("bench", "speed", "--map", small_exr, "--repeat", "3", "--json", js, "--no-big")
    assert rc == 0, se
    rows = json.loads(js.read_text())["rows"]
    assert [r["unit"] for r in rows][:4] == ["M points/s", "ms", "ms", "ms/frame"]
    assert any(r["what"].startswith("new 512x256 map -> pool of 5000 + 128 cuts") for r in rows)   # lights rows
    assert all(r["value"] > 0 and r["best"] > 0 for r in rows)
    assert "| warp, 512x256 map" in so


def test_bench_render_command(tmp_path, small_exr):
    require_mitsuba()
    png = tmp_path / "r.png"
    rc, so, se = run("bench", "render", small_exr, "-n", "8", "--methods", "accurate,median-cut", "--spp", "16",
                     "-o", png)
    assert rc == 0, se
    errors = dict(line.strip("|").replace(" ", "").split("|") for line in so.splitlines()
                  if line.startswith("| accurate") or line.startswith("| median-cut"))
    assert set(errors) == {"accurate", "median-cut"} and all(0 < float(e) < 1 for e in errors.values())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rotate_turns_the_lights(tmp_path):
    p = tmp_path / "sun.exr"
    rgb = np.full((32, 64, 3), 0.01, np.float32)
    rgb[16, 0] = 1e5                                    # a sun on the horizon towards -z
    write_exr(p, rgb)
    dirs = {}
    for rot in ("0", "90"):
        out = tmp_path / f"r{rot}.json"
        assert main(["sample", str(p), "-n", "1", "--method", "accurate", "--rotate", rot, "-o", str(out)]) == 0
        dirs[rot] = np.array(json.loads(out.read_text())["lights"][0]["direction"])
    from envlights.sphere import rotation_matrix
    assert np.allclose(dirs["90"], rotation_matrix(90) @ dirs["0"], atol=0.02)
    assert dirs["0"][2] < -0.9 and dirs["90"][0] < -0.9      # yaw +90 about +y turns -z to -x
    rc, so, se = run("sample", p, "-n", "1", "--rotate", "a,b", "-o", tmp_path / "x.json")
    assert rc == 2 and "expected YAW[,PITCH[,ROLL]] in degrees, got 'a,b'" in se
