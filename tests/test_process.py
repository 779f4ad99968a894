"""Process hygiene: SIGINT/SIGTERM at any moment end in one line and leave nothing; numba's cache falls back."""
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from envlights.io import atomic_path
from envlights.lights import LightSet

from hardening_helpers import ENV, PNG, SRC, one_error_line, run, snapshot, work  # noqa: F401


# ------------------------------------------------------------------------------------------ signals
def _handlers_in_place(pid) -> bool:
    """Whether the process catches SIGTERM, which only envlights' handlers do (Python leaves it to the default)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    except OSError:
        pass
    return False


@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_at_any_moment_ends_in_one_line_and_leaves_nothing(work, tmp_path, signum, status):
    """The signal comes 0.05 s, 0.3 s and 1 s after envlights' first line ran (imports still under way for the
    first two): status 130 / 143, the one line, no file. The work (200000 lights) outlasts every delay."""
    if not Path("/proc/self/status").exists():
        pytest.fail("this test reads /proc/PID/status (Linux) to know when the process has started")
    for delay in (0.05, 0.3, 1.0):
        p = subprocess.Popen([sys.executable, "-m", "envlights", "sample", str(work / "m.exr"), "-n", "200000",
                              "-o", "x.json", "--plot", "x.png"], cwd=tmp_path, env=ENV, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        t = time.perf_counter()
        while not _handlers_in_place(p.pid) and p.poll() is None and time.perf_counter() - t < 30:
            time.sleep(0.002)
        time.sleep(delay)
        assert p.poll() is None, "the command ended before the signal"
        p.send_signal(signum)
        so, se = p.communicate(timeout=60)
        assert p.returncode == status, (delay, se)
        assert [line for line in se.splitlines() if not line.startswith("envlights: warning: ")] == \
            ["envlights: interrupted"], (delay, se)
        assert os.listdir(tmp_path) == [], delay


@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_outputs_are_written_removes_them(work, tmp_path, monkeypatch, capfd, signum, status):
    """The signal comes while the plot is half written (the light set's JSON already written to its temporary):
    the command ends with 130 / 143 and the one line, and neither file nor any temporary is left."""
    from envlights.cli import main

    def plot_then_signal(envmap, lights, path):
        with atomic_path(path) as tmp:
            Path(tmp).write_bytes(PNG)
            assert len(os.listdir(tmp_path)) == 2             # the JSON's temporary and the plot's
            os.kill(os.getpid(), signum)
            time.sleep(2)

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
    """An unprivileged user, a copy of the package it cannot write and a home that does not exist: the command
    works, without a traceback, numba caching in a private folder of the temporary folder."""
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
        env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": "/nonexistent", "TMPDIR": str(base / "tmp"),
               "PYTHONPATH": str(base / "pkg")}
        cmd = [sys.executable, "-m", "envlights", "sample", "m.exr", "-n", "4", "--method", "progressive", "-o",
               "x.json", "--plot", "x.png"]
        if os.geteuid() == 0:                  # root writes anywhere: become nobody
            setpriv = shutil.which("setpriv")
            if setpriv is None:
                pytest.fail("running as root, this test needs setpriv (util-linux) to become an unprivileged user")
            cmd = [setpriv, "--reuid=65534", "--regid=65534", "--clear-groups", *cmd]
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
