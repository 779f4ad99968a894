"""What the tests share: the shipped maps shrunk, the normals, a brute-force irradiance, angles, Mitsuba.

Normals are :func:`envlights.sphere.fibonacci_sphere` (import it where needed); the maps the package ships
(``src/envlights/data/hdri``) are read once and shrunk by area averaging (``small_map``).
"""
import functools
import signal
import warnings
from pathlib import Path

import numpy as np
import pytest

from envlights.colour import luminance
from envlights.io import read_hdr, write_exr
from envlights.maps import EnvMap

# A runner may start the suite with SIGINT ignored (a background job of a non-interactive shell keeps it so, and
# envlights, like any program, leaves an ignored signal ignored). The signal tests need it delivered as at a terminal:
# the suite and the commands it starts get Python's default handling.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

#: Scripts run by another Python (bpy_probe.py: Blender's, in .venv-bpy), not test modules: pytest must not import them.
collect_ignore = ["bpy_probe.py"]

ROOT = Path(__file__).resolve().parents[1]
MAPS = ROOT / "src" / "envlights" / "data" / "hdri"

#: What a missing Mitsuba says: the test fails with it (one policy for every external tool -- Mitsuba, GL, node,
#: bpy: a missing tool is a failure that says how to install it, never a skip).
NEED_MITSUBA = "reference renders need Mitsuba 3: pip install 'envlights[reference]'"


@pytest.fixture(autouse=True)
def _numpy_print_options():
    """Keep numpy's print options as they were: importing colour-science (colour-hdri) sets ``legacy="1.13"``
    globally, which would change how the docstring examples of ``src`` print their arrays."""
    options = np.get_printoptions()
    yield
    np.set_printoptions(**options)


# --------------------------------------------------------------------------------------------- maps
@functools.lru_cache(maxsize=None)
def _shipped_rgb(name: str) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # the shipped maps carry a few clamped negative pixels
        return read_hdr(MAPS / name)


def small_rgb(name: str, width: int = 256) -> np.ndarray:
    """A shipped map (``"city"`` or ``"city.exr"``) shrunk to ``width x width / 2`` by area averaging."""
    import cv2

    name = name if name.endswith(".exr") else f"{name}.exr"
    return cv2.resize(_shipped_rgb(name), (width, width // 2), interpolation=cv2.INTER_AREA)


def small_map(name: str, width: int = 256) -> EnvMap:
    """A shipped map shrunk by area averaging (energy-preserving enough for tests), named ``<name>.exr``."""
    name = name if name.endswith(".exr") else f"{name}.exr"
    return EnvMap(small_rgb(name, width), name=name)


@pytest.fixture(scope="session")
def city256():
    return small_map("city", 256)


@pytest.fixture(scope="session")
def city512():
    return small_map("city", 512)


@pytest.fixture(scope="session")
def small_map_city():
    """The shipped city map at 128 x 64."""
    return small_map("city", 128)


@pytest.fixture(scope="session", params=["city", "forest", "studio"])
def real_map(request):
    """Each shipped map at 256 x 128."""
    return small_map(request.param, 256)


@pytest.fixture(scope="session")
def small_exr(tmp_path_factory):
    """The shipped studio map at 256 x 128, written as an EXR file (for the command line)."""
    p = tmp_path_factory.mktemp("maps") / "studio256.exr"
    write_exr(p, small_rgb("studio", 256))
    return p


# --------------------------------------------------------------------------------------------- measures
def pixel_irradiance(envmap: EnvMap, normals: np.ndarray) -> np.ndarray:
    """Irradiance of the map itself by the pixel-centre rule, ``sum_p L_p dw_p max(0, n . d_p)``, ``(m, 3)``."""
    d = envmap.directions.reshape(-1, 3)
    e = envmap.rgb.reshape(-1, 3).astype(np.float64) * envmap.solid_angles.reshape(-1, 1)
    return np.maximum(np.asarray(normals) @ d.T, 0.0) @ e


def irradiance_error(lights, truth: np.ndarray, normals: np.ndarray) -> float:
    """Relative RMS error of the lights' irradiance luminance against ``truth`` ``(m, 3)`` at ``normals``."""
    a = luminance(lights.irradiance(normals))
    b = luminance(truth)
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)))


def angle_deg(a, b) -> np.ndarray:
    """Angles in degrees between unit vectors ``a`` and ``b`` (broadcast over the last axis)."""
    return np.degrees(np.arccos(np.clip(np.sum(np.asarray(a) * np.asarray(b), axis=-1), -1.0, 1.0)))


# --------------------------------------------------------------------------------------------- Mitsuba
def require_mitsuba():
    """The ``mitsuba`` module; without it the test fails with the install line (whatever ``CI`` says)."""
    try:
        import mitsuba
    except ImportError:
        pytest.fail(NEED_MITSUBA, pytrace=False)
    return mitsuba


# --------------------------------------------------------------------------------------------- no skips
@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """The skip policy, enforced: a test that skips (a ``pytest.skip``, an ``importorskip``, a skip mark) is
    reported as failed with its reason -- a missing tool must fail and say how to install it."""
    outcome = yield
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped, which this suite does not allow (docs/guide/testing.md): {reason}"
