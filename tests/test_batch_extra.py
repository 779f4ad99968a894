"""The ``batch`` extra: Dask comes with ``pip install 'envlights[batch]'``; without it ``envlights batch`` says so
in one line (exit 2, nothing written). ``bench batch``'s ceiling: the same tasks in plain processes, and the floors
it is held to."""
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Runs the command line with ``distributed`` made unimportable, as where the extra is not installed.
NO_DASK = "import sys; sys.modules['distributed'] = None; from envlights.cli import main; sys.exit(main(sys.argv[1:]))"


def _without_dask(*args, cwd):
    return subprocess.run([sys.executable, "-c", NO_DASK, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_the_batch_extra_carries_dask_and_the_makefile_installs_it():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(d.replace(" ", "").startswith("dask[distributed]") for d in extras["batch"])
    assert {"pygltflib", "usd-core"} <= {d.split(">")[0].split("=")[0].strip() for d in extras["export"]}
    install = [line for line in (ROOT / "Makefile").read_text().splitlines() if "pip install -q -e \".[test" in line]
    assert install and all("batch" in line for line in install)


@pytest.mark.parametrize("extra", [[], ["--workers", "2"], ["--scheduler", "tcp://127.0.0.1:1"]])
def test_batch_without_dask_names_the_extra_in_one_line(tmp_path, small_exr, extra):
    out = tmp_path / "out"
    r = _without_dask("batch", small_exr, "-n", "4", "-o", out, *extra, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("envlights: error: dask.distributed: not installed")
    assert "pip install 'envlights[batch]'" in lines[0] and "internal error" not in r.stderr
    assert not out.exists()                                          # nothing half-written
    r = _without_dask("bench", "batch", "--maps", "1", cwd=tmp_path)
    assert r.returncode == 2 and "pip install 'envlights[batch]'" in r.stderr and len(r.stderr.splitlines()) == 1


def test_batch_in_this_process_needs_no_dask(tmp_path, small_exr):
    """``--workers 0`` runs the tasks here: no cluster, so no Dask."""
    r = _without_dask("batch", small_exr, "-n", "4", "-o", tmp_path / "out", "--workers", "0", "--progress", "off",
                      cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lights = json.loads(next((tmp_path / "out").glob("*.json")).read_text())
    assert len(lights["lights"]) == 4


def test_the_ceiling_runs_the_same_tasks_in_plain_processes(tmp_path):
    """The plain processes of ``bench batch``'s ceiling write, for every map, what the batch's task writes."""
    from envlights.batch import map_task
    from envlights.bench._batch import _plain_run, _specs, make_maps

    maps = make_maps(tmp_path, 3, 64)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    seconds, results = _plain_run(2, _specs(maps, tmp_path / "a", 8, "accurate"),
                                  _specs(maps[:1], tmp_path / "a", 8, "accurate")[0])
    assert seconds > 0 and [r["status"] for r in results] == ["done"] * 3
    assert len({r["where"] for r in results}) <= 2
    for spec in _specs(maps, tmp_path / "b", 8, "accurate"):
        assert map_task(spec)["status"] == "done"
    for m in maps:
        a = json.loads((tmp_path / "a" / f"{m.stem}.json").read_text())
        b = json.loads((tmp_path / "b" / f"{m.stem}.json").read_text())
        assert np.array_equal([x["rgb"] for x in a["lights"]], [x["rgb"] for x in b["lights"]])


def _result(dask, plain, cores):
    rows = [{"workers": 1, "speedup": 1.0}, {"workers": 2, "speedup": dask}]
    ceiling = [{"workers": 1, "speedup": 1.0}, {"workers": 2, "speedup": plain}]
    return {"rows": rows, "ceiling": ceiling, "real_cores": cores}


def test_the_floors_of_bench_batch():
    """Dask >= 0.85 x the plain ceiling; the absolute 1.6 x only on >= 4 real cores."""
    from envlights.bench._batch import batch_verdict

    v = batch_verdict(_result(1.10, 1.25, 2))                       # 0.88 of the ceiling on 2 cores
    assert v["ceiling_met"] and v["absolute_met"] is None and v["met"]
    assert v["share"] == pytest.approx(1.10 / 1.25, rel=1e-15)
    v = batch_verdict(_result(1.00, 1.25, 2))                       # 0.80 of the ceiling
    assert not v["ceiling_met"] and not v["met"]
    v = batch_verdict(_result(1.70, 1.95, 8))                       # 0.87 of it and 1.7 x on 8 cores
    assert v["ceiling_met"] and v["absolute_met"] and v["met"]
    v = batch_verdict(_result(1.50, 1.60, 4))                       # 0.94 of it but under 1.6 x on 4 cores
    assert v["ceiling_met"] and v["absolute_applies"] and v["absolute_met"] is False and not v["met"]
    assert batch_verdict({"rows": [{"workers": 1, "speedup": 1.0}], "ceiling": [{"workers": 1, "speedup": 1.0}],
                          "real_cores": 2}) is None
