"""Nothing lost, nothing overwritten (issue 7): the one output path, the options' checks, signals, numba's cache.

Every CLI run is a fresh process (``python -m envlights``), as a user runs it. The classes of the issue are checked
on every bad invocation of one table: exit status 2, exactly one line on stderr (``envlights: error: ...``), no
file left behind and no input changed (the folder hashed before and after).
"""
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from envlights.errors import EnvlightsError
from envlights.io import OutputPlan, atomic_path, write_json
from envlights.lights import LightSet

from hardening_helpers import ENV, PNG, SRC, one_error_line, run, snapshot, work  # noqa: F401

# ------------------------------------------------------------------------------------------ the output path
def test_output_onto_an_input_is_refused_by_name_symlink_and_hard_link(work):
    d = work / "onto"
    d.mkdir()
    shutil.copy(work / "m.exr", d / "m.exr")
    (d / "link.json").symlink_to("m.exr")
    os.link(d / "m.exr", d / "hard.json")
    before = snapshot(d)
    cases = [("sample", "m.exr", "-n", "4", "-o", "m.exr"),
             ("sample", "m.exr", "-n", "4", "-o", "link.json"),
             ("sample", "m.exr", "-n", "4", "-o", "hard.json"),
             ("sample", "m.exr", "-n", "4", "-o", "x.json", "--plot", "link.json"),
             ("bench", "quality", "m.exr", "--json", "m.exr"),
             ("bench", "speed", "--map", "m.exr", "--json", "hard.json")]
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda a: run(*a, cwd=d), cases))
    for args, (rc, so, se) in zip(cases, results):
        assert rc == 2, (args, se)
        assert "is also an input of this command" in one_error_line(se), (args, se)
    assert snapshot(d) == before


def test_users_tmp_files_untouched_and_no_temporary_left(work):
    d = work / "users"
    d.mkdir()
    for name in (".out.tmp.json", ".out.json.tmp", ".out.tmp"):
        (d / name).write_text("the user's own file\n")
    before = snapshot(d)
    rc, so, se = run("sample", work / "m.exr", "-n", "4", "--method", "progressive", "-o", "out.json", cwd=d)
    assert rc == 0, se
    after = snapshot(d)
    assert {k: v for k, v in after.items() if k != "out.json"} == before
    assert len(LightSet.load(d / "out.json")) == 4
    assert stat.S_IMODE(os.stat(d / "out.json").st_mode) == 0o666 & ~_umask()


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_special_files_are_not_outputs(work, tmp_path):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for target in ("/dev/null", fifo, tmp_path):
        rc, so, se = run("sample", work / "m.exr", "-n", "4", "-o", target, timeout=60)
        assert rc == 2 and ("not a regular file" in one_error_line(se) or "is a directory" in se), se
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)           # as root the device node must stay a device
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_two_outputs_naming_one_file_are_refused(work, tmp_path):
    (tmp_path / "alias.png").symlink_to("x.png")                 # a dangling link to the other output's new name
    for extra in (["-o", "x.png", "--plot", "x.png"], ["-o", "x.png", "--plot", "alias.png"]):
        rc, so, se = run("sample", work / "m.exr", "-n", "4", *extra, cwd=tmp_path)
        assert rc == 2 and "names the same file as -o" in one_error_line(se), se
    assert sorted(os.listdir(tmp_path)) == ["alias.png"]


def test_a_failed_plot_leaves_no_json(work, tmp_path):
    """--plot of an unknown type is refused before any work; a plot that fails while being written (the file-size
    limit standing in for a full disk) takes the light set's JSON with it."""
    rc, so, se = run("sample", work / "m.exr", "-n", "4", "-o", "x.json", "--plot", "a.xyz", cwd=tmp_path)
    assert rc == 2 and "unsupported file type '.xyz'" in one_error_line(se)
    rc, so, se = run("sample", work / "m.exr", "-n", "8", "-o", "warm.json", cwd=tmp_path)   # numba's cache warm
    assert rc == 0, se
    os.unlink(tmp_path / "warm.json")

    def small_files():
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    rc, so, se = run("sample", work / "m.exr", "-n", "8", "-o", "x.json", "--plot", "x.png", cwd=tmp_path,
                     preexec_fn=small_files)
    assert rc == 2 and "x.png: cannot write the file (File too large)" in one_error_line(se)
    assert os.listdir(tmp_path) == []


def test_output_plan_writes_all_or_none(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.txt"
    a.write_text("old a\n")
    with pytest.raises(EnvlightsError, match="disk full"):
        with OutputPlan({"--json": a, "--plot": b}):
            write_json(a, {"new": 1})
            with atomic_path(b) as tmp:
                Path(tmp).write_text("half")
                raise EnvlightsError("disk full")
    assert sorted(os.listdir(tmp_path)) == ["a.json"] and a.read_text() == "old a\n"
    # a replacement that fails at the end (the second target became a folder) undoes the first
    with pytest.raises(EnvlightsError, match="no output was changed"):
        with OutputPlan({"--json": a, "--plot": b}):
            write_json(a, {"new": 2})
            with atomic_path(b) as tmp:
                Path(tmp).write_text("b\n")
            b.mkdir()
    assert a.read_text() == "old a\n" and sorted(os.listdir(tmp_path)) == ["a.json", "b.txt"]
    b.rmdir()
    with OutputPlan({"--json": a, "--plot": b}):
        write_json(a, {"new": 3})
        with atomic_path(b) as tmp:
            Path(tmp).write_text("b\n")
        assert a.read_text() == "old a\n"                     # nothing is replaced before the plan ends
    assert json.loads(a.read_text()) == {"new": 3} and b.read_text() == "b\n"
    assert sorted(os.listdir(tmp_path)) == ["a.json", "b.txt"]
    with pytest.raises(EnvlightsError, match="NaN"):
        write_json(a, {"x": float("nan")})
    assert json.loads(a.read_text()) == {"new": 3}


def test_a_signal_while_held_comes_after_and_leaves_nothing(tmp_path):
    from envlights.io import Interrupted, held

    out = tmp_path / "o.json"
    with pytest.raises(KeyboardInterrupt):
        with OutputPlan([out]):
            write_json(out, {"a": 1})
            with held():
                os.kill(os.getpid(), signal.SIGINT)           # delivered to this thread before kill returns;
                reached = True                                # Python would run the handler here: held() defers it
    assert reached and not out.exists() and os.listdir(tmp_path) == []
    assert issubclass(Interrupted, KeyboardInterrupt)


# ------------------------------------------------------------------------------------------ concurrent writers
WRITER = """
import sys
from envlights.io import write_json
out, k = sys.argv[1], int(sys.argv[2])
for i in range(25):
    write_json(out, {"writer": k, "i": i, "data": list(range(k, k + 20000))})
"""


@pytest.mark.parametrize("writers", [2, 4])
def test_concurrent_writers_leave_a_whole_file_from_one_of_them(work, tmp_path, writers):
    """Several processes write one output at once: a reader never sees a partial file, the last file is whole and
    from one of the writers, and no temporary is left; then the same with the command line itself."""
    out = tmp_path / "out.json"
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, str(out), str(k)], env=ENV) for k in range(writers)]
    # a reader reads the file over and over while they write, until the writers have all exited (an event set by
    # waiting on them, no sleep, no poll interval); every read is a whole file of one writer
    done, seen = threading.Event(), []

    def wait_all():
        for p in procs:
            p.wait()
        done.set()

    threading.Thread(target=wait_all, daemon=True).start()
    while not done.is_set():
        try:
            text = out.read_text()
        except FileNotFoundError:                              # not written yet
            continue
        obj = json.loads(text)                                 # never a half-written file
        assert obj["data"] == list(range(obj["writer"], obj["writer"] + 20000))
        seen.append(obj["writer"])
    assert all(p.returncode == 0 for p in procs)
    obj = json.loads(out.read_text())
    assert obj["writer"] in range(writers) and obj["i"] == 24
    assert os.listdir(tmp_path) == ["out.json"]
    for trial in range(1):
        cli = tmp_path / "cli.json"
        procs = [subprocess.Popen([sys.executable, "-m", "envlights", "sample", str(work / "m.exr"), "-n", str(4 + k),
                                   "--method", "progressive", "-o", str(cli)], env=ENV, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE) for k in range(writers)]
        errs = [p.communicate(timeout=120)[1] for p in procs]
        assert all(p.returncode == 0 for p in procs), errs
        assert len(LightSet.load(cli)) in range(4, 4 + writers)
        assert sorted(os.listdir(tmp_path)) == ["cli.json", "out.json"]


# ------------------------------------------------------------------------------------------ bad input, every class
#: The issue's examples, run as a user runs them (a process each).
BAD = [
    (["sample", "m.exr", "-n", "4", "--rotate", "nan", "-o", "x.json"], "expected finite YAW"),
    (["sample", "m.exr", "-n", "4", "--rotate", "inf,0,0", "-o", "x.json"], "expected finite YAW"),
    (["sample", "m.exr", "-n", "4", "--seed", "-5", "--method", "iid", "-o", "x.json"], "non-negative integer seed"),
    (["sample", "m.exr", "-n", "4", "-o", ""], "-o: the file name is empty"),
    (["sample", "m.exr", "-n", "4", "-o", "a" * 300 + ".json"], "file name too long"),
    (["sample", "m.exr", "-n", "4", "-o", "nodir/x.json"], "does not exist"),
    (["sample", "m.exr", "-n", "4", "--init", ".", "-o", "x.json"], "is a directory"),
    (["sample", "m.exr", "-n", "4", "--init", "shape1.json", "-o", "x.json"], "'lights' must be a list"),
    (["sample", "m.exr", "-n", "2", "--init", "shape2.json", "-o", "x.json"], "direction must be a list of 3 numbers"),
    (["sample", "m.exr", "-n", "2", "--init", "shape3.json", "-o", "x.json"], "not a unit vector"),
    (["sample", "m.exr", "-n", "2", "--init", "shape4.json", "-o", "x.json"], "'index' values must be"),
    (["sample", "m.exr", "-n", "1000000000", "-o", "x.json"], "too many lights for the memory left: at most"),
    (["sample", "m.exr", "-o", "x.json"], "-n: the number of lights is required"),
    (["bench", "quality", "m.exr", "./m.exr"], "given twice"),
]
#: More of each class, run in this process through ``envlights.cli.main`` (stderr captured at the descriptor, so a
#: library's own diagnostics would show): the same checks, without a process start each.
BAD_IN_PROCESS = [
    (["sample", "m.exr", "-n", "3", "--init", "good2.json", "-o", "x.json"], "has 2 lights, but -n asks for 3"),
    (["sample", "m.exr", "-n", "4", "--projection", "fisheye", "--cx", "nan", "-o", "x.json"], "must be a finite"),
    (["sample", "m.exr", "-n", "4", "--projection", "fisheye", "--cx", "5000", "-o", "x.json"], "outside the"),
    (["sample", "m.exr", "-n", "4", "--projection", "angular", "--radius", "-1", "-o", "x.json"], "must be above 0"),
    (["sample", "m.exr", "-n", "4", "--iterations", "0", "-o", "x.json"], "--iterations"),
    (["sample", "m.exr", "-n", "4", "--seed", "1e3", "--method", "iid", "-o", "x.json"], "non-negative integer seed"),
    (["sample", "m.exr", "-n", "4", "-o", "x.svg", "--plot", "./x.svg"], "names the same file as -o"),
    (["sample", "m.exr", "-n", "4", "-o", "m.exr/x.json"], "not a folder"),
    (["sample", "m.exr", "-n", "4", "-o", "x.json", "--frobnicate"], "unrecognized arguments: --frobnicate"),
    (["sample", "m.exr", "-n", "4", "--method", "nope", "-o", "x.json"], "invalid choice: 'nope'"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["bench", "quality", "m.exr", "-n", "0"], "expected positive integers"),
    (["bench", "quality", "m.exr", "--methods", "accurate,,iid"], "expected comma-separated methods"),
    (["bench", "quality", "m.exr", "-n", "1000000000"], "too many lights"),
    (["bench", "quality", "m.exr", "--json", "m.exr"], "is also an input"),
    (["bench", "speed", "--repeat", "100000000"], "--repeat"),
    (["bench", "render", "m.exr", "--spp", "-3"], "--spp"),
    (["bench", "render", "m.exr", "-o", "sheet.exr"], "unsupported file type '.exr'"),
    (["bench", "render", "m.exr", "--renderer", "gl", "--gl-sizes", "320x240,640x0"],
     "expected WIDTHxHEIGHT in pixels"),
    (["bench", "render", "m.exr", "--renderer", "gl", "--gl-counts", "0:5000"], "strong >= 1, weak >= 0"),
    (["bench", "render", "m.exr", "--renderer", "gl", "--gl-cuts", "72,-1"], "non-negative strong counts"),
    (["video", "m.exr", "-n", "8", "--method", "stable", "--keys", "8", "-o", "x.jsonl"], "--keys 8: must be an integer from 0 to 7"),
]


def _init_files(d: Path) -> None:
    fmt = {"format": "envlights.lights/1", "total_rgb": [1, 1, 1]}
    (d / "shape1.json").write_text(json.dumps({**fmt, "lights": 5}))
    (d / "shape2.json").write_text(json.dumps({**fmt, "lights": [{"index": 0, "direction": [0, 1], "rgb": [1, 1, 1]},
                                                                 {"index": 1, "direction": [0, 1], "rgb": [1, 1, 1]}]}))
    (d / "shape3.json").write_text(json.dumps({**fmt, "lights": [{"index": k, "direction": [0, 0, 0], "rgb": [1, 1, 1]}
                                                                 for k in range(2)]}))
    (d / "shape4.json").write_text(json.dumps({**fmt, "lights": [{"index": 3, "direction": [0, 1, 0], "rgb": [1, 1, 1]}
                                                                 for k in range(2)]}))
    LightSet([[0, 1, 0], [1, 0, 0]], [[1, 1, 1], [1, 1, 1]]).save(d / "good2.json")


def test_every_bad_input_gets_status_2_one_line_and_changes_nothing(work, tmp_path):
    shutil.copy(work / "m.exr", tmp_path / "m.exr")
    _init_files(tmp_path)
    before = snapshot(tmp_path)
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda case: run(*case[0], cwd=tmp_path), BAD))
    for (args, message), (rc, so, se) in zip(BAD, results):
        assert rc == 2, (args, se)
        assert message in one_error_line(se), (args, se)
        assert snapshot(tmp_path) == before, args


def test_more_bad_input_in_process(work, tmp_path, monkeypatch, capfd):
    from envlights.cli import main

    shutil.copy(work / "m.exr", tmp_path / "m.exr")
    _init_files(tmp_path)
    before = snapshot(tmp_path)
    monkeypatch.chdir(tmp_path)
    capfd.readouterr()
    for args, message in BAD_IN_PROCESS:
        assert main(args) == 2, args
        so, se = capfd.readouterr()
        assert message in one_error_line(se), (args, se)
        assert snapshot(tmp_path) == before, args


def test_good_runs_exit_0_only_with_valid_outputs(work, tmp_path):
    rc, so, se = run("sample", work / "m.exr", "-n", "6", "--method", "accurate", "--rotate", "90,10,0", "-o", "l.json",
                     "--plot", "l.png", cwd=tmp_path)
    assert rc == 0, se
    lights = LightSet.load(tmp_path / "l.json")
    assert len(lights) == 6 and np.allclose(np.linalg.norm(lights.directions, axis=1), 1)
    assert np.isfinite(lights.rgb).all() and (lights.rgb >= 0).all()
    assert (tmp_path / "l.png").read_bytes()[:8] == PNG
    assert sorted(os.listdir(tmp_path)) == ["l.json", "l.png"]
    assert "RuntimeWarning" not in se and all(line.startswith("envlights: warning: ") for line in se.splitlines())


def test_bench_quality_keeps_two_maps_of_one_name_apart(work, tmp_path):
    for sub, name in (("a", "m.exr"), ("b", "turned.exr")):
        (tmp_path / sub).mkdir()
        shutil.copy(work / name, tmp_path / sub / "m.exr")
    rc, so, se = run("bench", "quality", "a/m.exr", "b/m.exr", "-n", "4", "--methods", "progressive", "--quiet",
                     "--json", "q.json", cwd=tmp_path)
    assert rc == 0, se
    res = json.loads((tmp_path / "q.json").read_text())
    assert res["maps"] == ["a/m.exr", "b/m.exr"] and set(res["per_map"]) == {"a/m.exr", "b/m.exr"}
    assert res["per_map"]["a/m.exr"] != res["per_map"]["b/m.exr"]
    assert "\na/m.exr\n" in so and "\nb/m.exr\n" in so


def test_light_count_bound_follows_from_memory(monkeypatch):
    from envlights.cli import _checks

    monkeypatch.setattr(_checks, "available_memory", lambda: _checks.BASE_BYTES + 3 * 1024 * 1000)
    _checks.check_light_count(1000)
    with pytest.raises(EnvlightsError, match=r"-n 1001: too many lights .* at most 1,000 here .* 3 KiB"):
        _checks.check_light_count(1001)
    monkeypatch.undo()
    assert 0 < _checks.available_memory() <= os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


# ------------------------------------------------------------------------------------------ property-based
def _hypothesis():
    try:
        import hypothesis
        import hypothesis.strategies as st
    except ImportError:
        pytest.fail("these tests need hypothesis: pip install 'envlights[test]' (or pip install hypothesis)")
    return hypothesis, st


def test_numeric_options_parse_to_finite_values_in_range_or_one_line_errors():
    hypothesis, st = _hypothesis()
    from envlights.cli import build_parser
    from envlights.cli._checks import MAX_SEED, check_map_options

    parser = build_parser()
    number = st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e400", "-0", "0", "1", "-5", "1e3", "0x10", " 7",
                                        "", "9" * 30, "1_000"]),
                       st.integers(-10 ** 20, 10 ** 20).map(str), st.floats().map(repr),
                       st.text("0123456789-+.eE,nafi", max_size=12))

    @hypothesis.settings(max_examples=300, deadline=None)
    @hypothesis.given(n=number, seed=number, rot=st.lists(number, min_size=1, max_size=4).map(",".join),
                      cx=number, fov=number)
    def check(n, seed, rot, cx, fov):
        argv = ["sample", "m.exr", "-n", n, "--seed", seed, "--rotate", rot, "--projection", "fisheye", "--cx", cx,
                "--fov", fov, "-o", "x.json"]
        try:
            args = parser.parse_args(argv)
            check_map_options(args)
        except EnvlightsError as exc:
            assert "\n" not in str(exc)
            return
        assert isinstance(args.n, int) and args.n >= 1
        assert 0 <= args.seed <= MAX_SEED
        assert len(args.rotate) == 3 and all(np.isfinite(args.rotate))
        assert np.isfinite(args.cx) and 0 < args.fov <= 360

    check()


def test_light_set_json_of_any_shape_loads_or_is_one_line_error():
    hypothesis, st = _hypothesis()
    scalars = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.integers(), st.floats(), st.text(max_size=4))
    anything = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                             st.dictionaries(st.text(max_size=4), inner, max_size=4)),
                            max_leaves=12)
    vec = st.lists(st.one_of(st.floats(-2, 2), st.integers(-1, 1), st.floats()), min_size=2, max_size=4)
    light = st.fixed_dictionaries({"index": st.one_of(st.integers(0, 3), anything),
                                   "direction": st.one_of(vec, anything), "rgb": st.one_of(vec, anything)},
                                  optional={"solid_angle": st.one_of(st.floats(), anything)})
    obj = st.one_of(anything, st.fixed_dictionaries(
        {"format": st.just("envlights.lights/1"), "lights": st.one_of(st.lists(light, max_size=4), anything),
         "total_rgb": st.one_of(vec, anything)}, optional={"frame": anything, "method": anything}))

    @hypothesis.settings(max_examples=400, deadline=None)
    @hypothesis.given(obj)
    def check(o):
        try:
            ls = LightSet.from_dict(o, "x.json")
        except EnvlightsError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("x.json: ")
            return
        assert np.isfinite(ls.directions).all() and np.allclose(np.linalg.norm(ls.directions, axis=1), 1, atol=1e-4)
        assert np.isfinite(ls.rgb).all() and np.isfinite(ls.total_rgb).all() and len(ls.total_rgb) == 3

    check()


def test_every_command_refuses_to_write_onto_its_input(work, tmp_path):
    """calibrate, video, cuts and render name their outputs: none of them may be the map or frame they read."""
    frames = tmp_path / "frames"
    frames.mkdir()
    shutil.copy(work / "m.exr", frames / "a.exr")
    m = tmp_path / "m.exr"
    shutil.copy(work / "m.exr", m)
    before = snapshot(tmp_path)
    for args in (["calibrate", m, "-o", m], ["video", frames, "-n", 4, "-o", frames / "a.exr"],
                 ["video", str(frames / "*.exr"), "-n", 4, "-o", frames / "a.exr"],
                 ["cuts", m, "--pool", 100, "--cuts", 4, "--per-cut", 8, "--json", m.with_suffix(".json"),
                  "-o", m.with_suffix(".npz"), "--calibration", m.with_suffix(".npz")],
                 ["render", "--env", m, "--scene", "plane", "-n", 4, "-o", m]):
        code, _, se = run(*args, cwd=tmp_path)
        assert code == 2, (args, se)
        line = one_error_line(se)
        assert "input of this command" in line or "refus" in line, (args, line)
        assert snapshot(tmp_path) == before, args
