"""Every file the commands write validates against its JSON Schema (src/envlights/schemas, docs/formats.md).

The files are made by the commands themselves (``main([...])``); each schema is also shown to refuse what the
format forbids (a missing required key, an unknown calibration field, ...), so a schema that accepted anything
would fail here.
"""
import copy
import json

import numpy as np
import pytest

from envlights import schemas
from envlights.cli import main
from envlights.errors import EnvlightsError


def _ok(path, name=None):
    assert schemas.validate_file(path, name) >= 1


def _refused(obj, name, match):
    with pytest.raises(EnvlightsError, match=match):
        schemas.validate(obj, name)


def test_every_schema_is_a_valid_draft_2020_12_schema():
    from jsonschema import Draft202012Validator

    for name in schemas.NAMES:
        s = schemas.load(name)
        assert s["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        Draft202012Validator.check_schema(s)
    with pytest.raises(EnvlightsError, match="no such schema"):
        schemas.load("nope")


def test_the_schemas_ship_in_the_wheel():
    """pyproject's package-data names the schema files, so an installed package has them (read through
    importlib.resources, not a path into the source tree)."""
    import tomllib
    from pathlib import Path

    data = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert "schemas/*.schema.json" in data["tool"]["setuptools"]["package-data"]["envlights"]
    folder = Path(schemas.__file__).parent
    assert sorted(p.name for p in folder.glob("*.schema.json")) == sorted(f"{n}.schema.json" for n in schemas.NAMES)


@pytest.mark.parametrize("options", [["-n", "12"], ["-n", "12", "--method", "progressive"],
                                     ["--strong", "3", "--weak", "20", "--cluster-radius", "5"]],
                         ids=["accurate", "progressive", "strong-weak-cluster"])
def test_sample_writes_a_valid_light_set(small_exr, tmp_path, options):
    out = tmp_path / "l.json"
    assert main(["sample", str(small_exr), *options, "-o", str(out), "-q"]) == 0
    _ok(out, "lights")
    assert schemas.schema_for(out) == "lights"
    obj = json.loads(out.read_text())
    for key in ("total_rgb", "lights", "format", "frame", "source", "method"):
        bad = {k: v for k, v in obj.items() if k != key}
        _refused(bad, "lights", f"'{key}' is a required property")
    bad = copy.deepcopy(obj)
    bad["lights"][0]["rgb"] = [1.0, 2.0]
    _refused(bad, "lights", "lights/0/rgb")
    bad["lights"][0]["rgb"] = [1.0, -2.0, 0.0]
    _refused(bad, "lights", "lights/0/rgb/1")
    bad = copy.deepcopy(obj)
    bad["lights"][0]["strong"] = "yes"
    _refused(bad, "lights", "lights/0/strong")
    bad = dict(obj, frame=-1)
    _refused(bad, "lights", "frame")


def test_cuts_json_is_valid(small_exr, tmp_path):
    out = tmp_path / "cuts.json"
    assert main(["cuts", str(small_exr), "--pool", "300", "--cuts", "6", "--per-cut", "20", "--lut-size", "8",
                 "-o", str(out), "-q"]) == 0
    _ok(out)
    obj = json.loads(out.read_text())
    assert schemas.schema_for(out) == "cuts" and len(obj["cuts"]) == 6
    # what the schema's description says it cannot check, the file keeps too
    assert len(obj["offsets"]) == len(obj["counts"]) == len(obj["cuts"])
    assert obj["counts"] == [len(c["lights"]) for c in obj["cuts"]]
    assert np.all(np.diff(obj["offsets"]) == obj["counts"][:-1])
    assert np.max(obj["lut"]["rows"]) < len(obj["cuts"]) and np.shape(obj["lut"]["rows"]) == (8, 8)
    bad = copy.deepcopy(obj)
    del bad["cuts"][2]["cut_rgb"]
    _refused(bad, "cuts", "cuts/2")
    bad = copy.deepcopy(obj)
    bad["cuts"][0]["lights"][0]["direction"] = [0, 2, 0]
    _refused(bad, "cuts", "cuts/0/lights/0/direction")


def test_video_json_lines_are_valid(tmp_path):
    out = tmp_path / "v.jsonl"
    assert main(["video", "synthetic:turn?frames=5&width=32", "-n", "4", "--filter", "none", "-o", str(out),
                 "-q"]) == 0
    assert schemas.validate_file(out) == 5
    lines = out.read_text().splitlines()
    first = json.loads(lines[0])
    _refused(dict(first, frame=None), "lights-frame", "frame")           # a video's line has a frame number
    schemas.validate(dict(first, frame=None), "lights")                  # which a single set need not have
    (tmp_path / "swapped.jsonl").write_text("\n".join([lines[1], lines[0]] + lines[2:]) + "\n")
    with pytest.raises(EnvlightsError, match="frame 0 after frame 1"):
        schemas.validate_file(tmp_path / "swapped.jsonl")
    short = dict(first, frame=7, lights=first["lights"][:2])
    (tmp_path / "short.jsonl").write_text("\n".join(lines + [json.dumps(short)]) + "\n")
    with pytest.raises(EnvlightsError, match="2 lights, the lines before 4"):
        schemas.validate_file(tmp_path / "short.jsonl")


def _fisheye_frame(path):
    from envlights.io import write_exr

    y, x = np.mgrid[0:64, 0:80] + 0.5
    inside = (x - 41.0) ** 2 + (y - 30.0) ** 2 < 26.0 ** 2
    img = np.where(inside[..., None], 1.0 + 0.5 * np.cos(x / 7.0)[..., None], 0.0) * np.ones(3)
    write_exr(path, img.astype(np.float32))


def _bracket(folder):
    import cv2

    radiance = np.exp(np.linspace(np.log(0.05), np.log(20.0), 24 * 32)).reshape(24, 32, 1) * np.ones(3)
    paths = []
    for k, t in enumerate((1 / 16, 1 / 4, 1.0, 4.0)):
        img = np.clip(255 * (radiance * t / (1 + radiance * t)) ** (1 / 2.2), 0, 255).astype(np.uint8)
        cv2.imwrite(str(folder / f"b{k}.png"), img)
        paths.append(str(folder / f"b{k}.png"))
    return paths


def test_calibration_file_is_valid(tmp_path):
    _fisheye_frame(tmp_path / "frame.exr")
    out = tmp_path / "cam.json"
    assert main(["calibrate", str(tmp_path / "frame.exr"), "--lens", "equisolid", "--rotate", "10,2",
                 "--scale", "3.5", "--bracket", *_bracket(tmp_path), "--times", "0.0625,0.25,1,4",
                 "-o", str(out), "-q"]) == 0
    _ok(out, "calibration")
    obj = json.loads(out.read_text())
    assert {"cx", "cy", "radius", "fov", "lens", "rotate", "scale", "response", "projection"} <= set(obj)
    _refused(dict(obj, focal=3), "calibration", "focal")                            # unknown field
    # fov, lens, cx, cy and radius do not apply to a lat-long map
    _refused(dict(obj, projection="latlong"), "calibration", "not valid under the schema's rule allOf/")
    _refused(dict(obj, radius=0), "calibration", "radius")
    _refused(dict(obj, response=obj["response"][:10]), "calibration", "response")
    # the loader refuses what the schema refuses
    from envlights.video import parse_calibration

    for bad in (dict(obj, focal=3), dict(obj, projection="latlong"), dict(obj, radius=0)):
        with pytest.raises(EnvlightsError):
            parse_calibration(bad)


def test_batch_outputs_are_valid(small_exr, tmp_path):
    out = tmp_path / "out"
    rc = main(["batch", str(small_exr), "synthetic:static?frames=4&width=32", str(tmp_path / "missing.exr"),
               "-n", "4", "--method", "progressive", "--workers", "0", "-o", str(out), "-q"])
    assert rc == 1                                                   # the missing input failed, the rest went on
    written = sorted(p.name for p in out.iterdir())
    assert "envlights-batch.json" in written
    manifest = json.loads((out / "envlights-batch.json").read_text())
    assert {e["status"] for e in manifest["entries"].values()} == {"done", "failed"}
    _ok(out / "envlights-batch.json")
    jsons = [p for p in out.iterdir() if p.suffix == ".json" and p.name != "envlights-batch.json"]
    jsonls = [p for p in out.iterdir() if p.suffix == ".jsonl"]
    assert len(jsons) == 1 and len(jsonls) == 1
    _ok(jsons[0], "lights")
    assert schemas.validate_file(jsonls[0]) == 4
    bad = copy.deepcopy(manifest)
    entry = next(e for e in bad["entries"].values() if e["status"] == "done")
    del entry["outputs"]
    _refused(bad, "batch-manifest", "outputs")


def test_dual_fisheye_and_lens_model_calibrations_are_valid(tmp_path):
    """What calibrate --projection dual-fisheye writes, and calibrations with the calibrated lens models, are valid;
    what the loader refuses (a dual calibration's circle outside 'lenses', a lens model's wrong coefficients,
    'lenses' on a single fish-eye) the schema refuses too."""
    from envlights.video import SyntheticSource, calibrate_dual, parse_calibration, save_calibration

    rgb = SyntheticSource("static", projection="dual-fisheye", width=480, noise=0.01, jitter=0, frames=1).render(0)
    save_calibration(tmp_path / "dual.json", calibrate_dual(rgb).calibration)
    _ok(tmp_path / "dual.json", "calibration")
    dual = json.loads((tmp_path / "dual.json").read_text())
    assert set(dual["lenses"]) == {"front", "back"} and "rotation" in dual["lenses"]["back"]
    lens = {"projection": "fisheye", "cx": 48, "cy": 48, "radius": 47, "fov": 190, "lens": "opencv",
            "k": [0.02, -0.003, 0.0, 0.0], "f": [30.0, 30.5], "vignetting": [-0.12, 0.01]}
    (tmp_path / "lens.json").write_text(json.dumps(lens))
    _ok(tmp_path / "lens.json", "calibration")
    bad = [(dict(dual, cx=3), "allOf/2/then"), (dict(lens, k=[0.1]), "k"),
           ({"projection": "fisheye", "lenses": dual["lenses"]}, "allOf/2/else"),
           (dict(dual, lenses={"front": dual["lenses"]["front"]}), "back")]
    for obj, match in bad:
        _refused(obj, "calibration", match)
        with pytest.raises(EnvlightsError):
            parse_calibration(obj)
