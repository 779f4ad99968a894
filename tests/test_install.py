"""Installed, not only checked out: a wheel built from the sources, installed into a fresh virtual environment,
run from another folder, finds its shipped maps and blue noise and reports the version of pyproject.toml.

Offline by construction: the wheel is built without build isolation (the build backend, setuptools, is in this
environment), installed with ``--no-deps --no-index``, and the fresh environment sees this one's packages
(numpy, scipy, ...) through a ``.pth`` file -- a plain path, so this environment's own (editable) envlights is not
on it. The sources are copied first, so the build writes nothing into the checkout.
"""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _run(args, **kwargs):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PIP_REQUIRE_VIRTUALENV")}
    r = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=300, env=env, **kwargs)
    assert r.returncode == 0, f"{args}: exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    import setuptools

    if int(setuptools.__version__.split(".")[0]) < 77:      # PEP 639: `license = "MIT"` needs setuptools 77
        pytest.fail(f"building the wheel needs setuptools>=77, found {setuptools.__version__}: "
                    "pip install 'envlights[test]'", pytrace=False)
    tmp = tmp_path_factory.mktemp("wheel")
    project = tmp / "project"
    project.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, project / name)
    shutil.copytree(ROOT / "src", project / "src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
          "-w", tmp / "dist", project])
    wheels = list((tmp / "dist").glob("envlights-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory):
    """A fresh virtual environment with the wheel installed; this environment's site-packages on a .pth path."""
    root = tmp_path_factory.mktemp("venv") / "env"
    _run([sys.executable, "-m", "venv", "--without-pip", root])
    python = root / "bin" / "python"
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    (site / "shared-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index", "-q", wheel])
    return root


def test_wheel_holds_the_package_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in ("city.exr", "forest.exr", "studio.exr", "LICENSE.txt"):
        assert f"envlights/data/hdri/{name}" in names
    assert "envlights/data/bluenoise.npy" in names
    from envlights.schemas import NAMES

    for name in NAMES:                                  # the JSON Schemas of docs/formats.md
        assert f"envlights/schemas/{name}.schema.json" in names
    assert not any(n.startswith("tests/") for n in names)


def test_installed_package_version_and_imports(venv, tmp_path):
    code = "\n".join([
        "import json, sys, importlib.metadata as md, envlights",
        "heavy = sorted({'matplotlib', 'tqdm', 'cv2', 'mitsuba'} & set(sys.modules))",
        "from envlights.sampling import sequence",
        "print(json.dumps({'file': envlights.__file__, 'version': envlights.__version__, 'heavy': heavy,",
        "                  'metadata': md.version('envlights'), 'bluenoise': sequence('bluenoise', 3).tolist()}))"])
    info = json.loads(_run([venv / "bin" / "python", "-c", code], cwd=tmp_path).stdout)
    assert Path(info["file"]).is_relative_to(venv)               # the wheel's copy, not the checkout's
    assert info["version"] == info["metadata"] == PYPROJECT["project"]["version"]
    assert info["heavy"] == []                                    # `import envlights` loads none of them
    assert len(info["bluenoise"]) == 3                            # the shipped blue noise (package data) loads


def test_installed_commands_run_from_another_folder(venv, tmp_path):
    """`envlights bench quality` finds the shipped maps (package data) and `envlights sample` reads one."""
    exe = venv / "bin" / "envlights"
    # --no-lights: the shipped maps are what is tested here, not the bench's rows of cuts and clusters (a third
    # of the CPU time)
    r = _run([exe, "bench", "quality", "-n", "2", "--methods", "median-cut", "--quiet", "--no-lights"], cwd=tmp_path)
    for name in ("city.exr", "forest.exr", "studio.exr", "geometric mean"):
        assert name in r.stdout
    city = _run([venv / "bin" / "python", "-c", "from envlights.maps import shipped_maps; print(shipped_maps()[0])"],
                cwd=tmp_path).stdout.strip()
    assert Path(city).is_relative_to(venv) and Path(city).name == "city.exr"
    _run([exe, "sample", city, "-n", "16", "--method", "median-cut", "-o", "l.json"], cwd=tmp_path)
    lights = json.loads((tmp_path / "l.json").read_text())
    assert len(lights["lights"]) == 16 and lights["source"] == "city.exr"
    assert _run([exe, "--version"], cwd=tmp_path).stdout.strip() == f"envlights {PYPROJECT['project']['version']}"
    # the installed schemas load and the light set written above is valid against its schema
    code = ("from envlights import schemas; import envlights.schemas as s, sys; "
            "print(s.__file__); print(schemas.validate_file('l.json'))")
    where, count = _run([venv / "bin" / "python", "-c", code], cwd=tmp_path).stdout.split()
    assert Path(where).is_relative_to(venv) and count == "1"
    # the installed command's --help loads none of the numerics (tests/test_cli_start.py, from the wheel)
    code = ("import sys, contextlib, io; from envlights.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()): main(['sample', '--help'])\n"
            "print(sorted({'numpy', 'scipy', 'numba', 'cv2', 'dask'} & set(sys.modules)))")
    assert _run([venv / "bin" / "python", "-c", code], cwd=tmp_path).stdout.strip() == "[]"
