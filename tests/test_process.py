"""Process hygiene: SIGINT/SIGTERM at any moment end in one line and leave nothing; numba's cache falls back."""
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from envlights.io import atomic_path
from envlights.lights import LightSet

from hardening_helpers import ENV, PNG, SRC, one_error_line, run, snapshot, work  # noqa: F401


# ------------------------------------------------------------------------------------------ signals
#: Runs ``envlights ARGS`` as the console script does (``sys.argv[0]`` 'envlights', so the package installs its
#: handlers first), with an import hook that sends the process the signal when module TARGET is first imported:
#: a moment of the run chosen deterministically, not by a delay. It records that it fired in MARKER.
TRIP = """
import os, runpy, sys
target, signum, marker = sys.argv[1], int(sys.argv[2]), sys.argv[3]

class Trip:
    fired = False

    @classmethod
    def find_spec(cls, name, path=None, target_module=None):
        if name == target and not cls.fired:
            cls.fired = True
            open(marker, "w").close()
            os.kill(os.getpid(), signum)
        return None

sys.meta_path.insert(0, Trip)
sys.argv = ["envlights", *sys.argv[4:]]
runpy.run_module("envlights", run_name="__main__", alter_sys=True)
"""

#: The moments: numpy's import while the program starts (nothing done yet), the map's reader being imported (the
#: command running, nothing written), pyplot's import (the lights made, the outputs about to be written).
MOMENTS = ["numpy", "OpenEXR", "matplotlib.pyplot"]


@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("moment", MOMENTS)
def test_a_signal_at_any_moment_ends_in_one_line_and_leaves_nothing(work, tmp_path_factory, signum, status, moment):
    """The signal comes while the program starts, while the command reads its input and just before it writes
    (each moment an import hook's, so the test waits on no clock): status 130 / 143, the one line, no file."""
    run_dir, marker = tmp_path_factory.mktemp("run"), tmp_path_factory.mktemp("hook") / "fired"
    r = subprocess.run([sys.executable, "-c", TRIP, moment, str(int(signum)), str(marker), "sample",
                        str(work / "m.exr"), "-n", "4", "--method", "progressive", "-o", "x.json", "--plot", "x.png"],
                       cwd=run_dir, env=ENV, capture_output=True, text=True, timeout=300)
    assert marker.exists(), f"the run never imported {moment}: {r.stderr}"
    assert r.returncode == status, r.stderr
    assert [line for line in r.stderr.splitlines() if not line.startswith("envlights: warning: ")] == \
        ["envlights: interrupted"], r.stderr
    assert os.listdir(run_dir) == []


@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_outputs_are_written_removes_them(work, tmp_path, monkeypatch, capfd, signum, status):
    """The signal comes while the plot is half written (the light set's JSON already written to its temporary):
    the command ends with 130 / 143 and the one line, and neither file nor any temporary is left."""
    from envlights.cli import main

    def plot_then_signal(envmap, lights, path):
        with atomic_path(path) as tmp:
            Path(tmp).write_bytes(PNG)
            assert len(os.listdir(tmp_path)) == 2             # the JSON's temporary and the plot's
            os.kill(os.getpid(), signum)      # the handler raises before the next line runs
            raise AssertionError("the signal did not interrupt the plot")

    monkeypatch.setattr("envlights.render.plot_lights", plot_then_signal)     # sample imports it when it runs
    monkeypatch.chdir(tmp_path)
    capfd.readouterr()
    assert main(["sample", str(work / "m.exr"), "-n", "4", "--method", "progressive", "-o", "x.json",
                 "--plot", "x.png"]) == status
    assert capfd.readouterr().err == "envlights: interrupted\n"
    assert os.listdir(tmp_path) == []
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL      # main() put the handlers back


# ------------------------------------------------------------------------------------------ numba's cache
def test_read_only_package_and_home_fall_back_to_a_private_cache(work):
    """An unprivileged user, a copy of the package it cannot write and a home that does not exist (and cannot be
    made: it would be in the read-only folder; '/nonexistent' could be made by a root without capabilities, which
    owns '/'): the command works, without a traceback, numba caching in a private folder of the temporary folder."""
    base = Path(tempfile.mkdtemp(prefix="envlights-ro-"))
    try:
        shutil.copytree(SRC / "envlights", base / "pkg" / "envlights",
                        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
        (base / "tmp").mkdir()
        (base / "run").mkdir()
        shutil.copy(work / "m.exr", base / "run" / "m.exr")
        for p in (base / "pkg").rglob("*"):
            p.chmod(0o555 if p.is_dir() else 0o444)
        base.chmod(0o755)
        (base / "pkg").chmod(0o555)
        (base / "tmp").chmod(0o1777)
        (base / "run").chmod(0o777)
        env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(base / "pkg" / "home"), "TMPDIR": str(base / "tmp"),
               "PYTHONPATH": str(base / "pkg")}
        cmd = [sys.executable, "-m", "envlights", "sample", "m.exr", "-n", "4", "--method", "progressive", "-o",
               "x.json", "--plot", "x.png"]
        if os.geteuid() == 0:
            # Root writes anywhere through its capabilities (CAP_DAC_OVERRIDE and friends), not through its uid:
            # without any capability, uid 0 is held to the permission bits like any user, so it can neither write
            # the 0444 / 0555 copy nor create a home. Dropping them (bounding set too, and the securebits that
            # would give them back on exec) keeps the uid, so the interpreter and the venv stay reachable wherever
            # the clone lives -- switching to another user (nobody) cannot enter a clone in a 0700 folder, nor a
            # pyenv Python under /root.
            setpriv = shutil.which("setpriv")
            if setpriv is None:
                pytest.fail("running as root, this test needs setpriv (util-linux: apt-get install util-linux) to "
                            "drop root's capabilities")
            drop = [setpriv, "--inh-caps=-all", "--bounding-set=-all",
                    "--securebits=+noroot,+noroot_locked,+no_setuid_fixup,+no_setuid_fixup_locked"]
            cmd = drop + cmd
            probe = subprocess.run(drop + ["sh", "-c", f"! touch {base / 'pkg' / 'x'} 2>/dev/null && grep CapEff "
                                                          "/proc/self/status"], capture_output=True, text=True)
            assert probe.returncode == 0 and probe.stdout.split()[-1] == "0" * 16, (probe.stdout, probe.stderr)
        r = subprocess.run(cmd, cwd=base / "run", env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0 and r.stderr == "", r.stderr
        assert len(LightSet.load(base / "run" / "x.json")) == 4
        private = [p for p in (base / "tmp").iterdir() if p.name.startswith("envlights-")]
        assert len(private) == 1 and stat.S_IMODE(private[0].stat().st_mode) == 0o700
        assert any((private[0] / "numba").rglob("*.nbi"))        # the kernels were cached there
    finally:
        for p in base.rglob("*"):
            if not p.is_symlink():
                p.chmod(0o755 if p.is_dir() else 0o644)
        shutil.rmtree(base, ignore_errors=True)
