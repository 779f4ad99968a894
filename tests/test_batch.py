"""Batch runs on a Dask cluster the test starts on 127.0.0.1 (a scheduler and two worker processes): 12 maps with a
worker killed midway, every output identical to a sequential run; a corrupt map listed as failed and the other
eleven done; a rerun skipping what is unchanged; a chunked video identical, light for light, to one run.

Every process the test starts is its own (ids kept) and stopped at the end; every wait is bounded."""
import json
import os
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

from envlights.batch import chunking, chunks, run_batch, unique_names
from envlights.cli import main
from envlights.io import write_exr

N, METHOD = 16, "accurate"


def _maps(folder, count=12, width=128):
    import cv2

    from envlights.io import read_hdr
    from envlights.maps import shipped_maps

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bases = [cv2.resize(read_hdr(p), (width, width // 2), interpolation=cv2.INTER_AREA) for p in shipped_maps()]
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k in range(count):
        path = folder / f"map{k:02d}.exr"
        write_exr(path, np.roll(bases[k % 3], 7 * k, axis=1))
        out.append(path)
    return out


class Cluster:
    """A dask scheduler and worker processes on 127.0.0.1, each a subprocess of this test (stopped by ``close``)."""

    def __init__(self, tmp: Path, workers: int = 2):
        self.tmp, self.procs, self.workers = tmp, [], []
        self.file = tmp / "scheduler.json"
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[1] / "src"),
                                                            os.environ.get("PYTHONPATH", "")]),
               "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
        self.env = env
        # the scheduler's log line "Scheduler at: tcp://..." is the event that it listens: read its output as it
        # comes (a thread copies it to the log), no polling of the scheduler file
        self.scheduler = self._start([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                      "--port", "0", "--no-dashboard", "--scheduler-file", str(self.file)],
                                     "scheduler", announce="Scheduler at:")
        self.address = self._announced.pop()
        assert self.address.startswith("tcp://127.0.0.1:"), self.address
        for _ in range(workers):
            self.add_worker()
        self.wait_for(workers)

    def _start(self, cmd, name, announce=None):
        log = open(self.tmp / f"{name}-{len(self.procs)}.log", "w")
        if announce is None:
            p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=self.env)
            self.procs.append(p)
            return p
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=self.env, text=True)
        self.procs.append(p)
        seen, self._announced = threading.Event(), []

        def copy():
            for line in p.stdout:
                log.write(line)
                log.flush()
                if announce in line and not seen.is_set():
                    self._announced.append(line.split(announce, 1)[1].strip())
                    seen.set()
            seen.set()                                   # end of output: the process exited

        threading.Thread(target=copy, daemon=True).start()
        seen.wait()
        assert self._announced, f"{name} exited before saying '{announce}': see {log.name}"
        return p

    def add_worker(self):
        p = self._start([sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                         "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                         "--death-timeout", "60"], "worker")
        self.workers.append(p)
        return p

    def wait_for(self, count, seconds=90):
        from distributed import Client

        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(count, timeout=seconds)

    def kill(self, proc):
        os.kill(proc.pid, signal.SIGKILL)                   # a worker dies: no goodbye to the scheduler
        proc.wait(timeout=30)

    def close(self):
        """Workers first (each told to stop, killed after 10 s), then the scheduler."""
        for group in (self.workers, [self.scheduler]):
            for p in group:
                if p.poll() is None:
                    p.terminate()
            for p in group:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=10)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"), workers=2)
    yield c
    c.close()


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    return _maps(tmp_path_factory.mktemp("maps"))


@pytest.fixture(scope="module")
def sequential(tmp_path_factory, maps):
    out = tmp_path_factory.mktemp("sequential")
    s = run_batch([str(m) for m in maps], out, N, METHOD, exports=["gltf", "usd"], sequential=True, progress=False)
    assert len(s.done) == 12 and not s.failed
    return out


def _outputs(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir()) if p.name != "envlights-batch.json"}


def test_twelve_maps_with_a_worker_killed_midway_equal_a_sequential_run(cluster, maps, sequential, tmp_path):
    killed = []

    def on_result(done, total, result):
        if done == 3 and not killed:       # the middle of the run, 9 of 12 to come: kill the worker that just
            pid = int(result["where"].split(":")[-1])         # gave a result (so it is alive and has work)
            victim = next(w for w in cluster.workers if w.pid == pid)
            cluster.kill(victim)
            killed.append(victim)

    s = run_batch([str(m) for m in maps], tmp_path / "out", N, METHOD, exports=["gltf", "usd"],
                  scheduler=cluster.address, progress=False, on_result=on_result, timeout=300)
    assert killed and s.workers == 2
    assert not s.failed and len(s.done) == 12
    got, want = _outputs(tmp_path / "out"), _outputs(sequential)
    assert sorted(got) == sorted(want) and len(got) == 36
    assert all(got[k] == want[k] for k in want), [k for k in want if got[k] != want[k]]
    pids = {w.split(":")[-1] for names in s.where.values() for w in names}
    assert str(killed[0].pid) in pids and len(pids) == 2           # both workers ran tasks, one died midway
    assert not list((tmp_path / "out").glob(".*.tmp*"))           # nothing half-written left behind
    cluster.add_worker()                                           # two workers again for the next tests
    cluster.wait_for(2)


def test_a_corrupt_map_is_listed_failed_and_the_other_eleven_done(cluster, maps, sequential, tmp_path):
    bad = tmp_path / "map05.exr"
    data = maps[5].read_bytes()
    bad.write_bytes(data[:len(data) // 3])                          # a truncated OpenEXR file
    inputs = [str(m) for m in maps]
    inputs[5] = str(bad)
    s = run_batch(inputs, tmp_path / "out", N, METHOD, scheduler=cluster.address, progress=False, timeout=300)
    assert list(s.failed) == ["map05"] and "map05.exr" in s.failed["map05"]
    assert len(s.done) == 11 and "map05" not in s.done
    for name in s.done:
        assert (tmp_path / "out" / f"{name}.json").read_bytes() == (sequential / f"{name}.json").read_bytes()
    assert not (tmp_path / "out" / "map05.json").exists()
    manifest = json.loads((tmp_path / "out" / "envlights-batch.json").read_text())
    assert manifest["entries"]["map05"]["status"] == "failed"


def test_a_rerun_skips_unchanged_inputs_and_redoes_changed_ones(maps, tmp_path):
    inputs = [str(m) for m in maps[:4]]
    out = tmp_path / "out"
    first = run_batch(inputs, out, N, METHOD, exports=["gltf"], sequential=True, progress=False)
    assert len(first.done) == 4
    again = run_batch(inputs, out, N, METHOD, exports=["gltf"], sequential=True, progress=False)
    assert len(again.skipped) == 4 and not again.done and again.tasks == 0
    changed = tmp_path / "map01.exr"                                 # same name, new content
    import shutil

    shutil.copyfile(maps[1], changed)
    (out / "map02.gltf").write_text("{}")                            # an output damaged since
    third = run_batch([inputs[0], str(maps[1]), inputs[2], inputs[3]], out, N, METHOD, exports=["gltf"],
                      sequential=True, progress=False)
    assert sorted(third.done) == ["map02"] and len(third.skipped) == 3
    fourth = run_batch(inputs, out, N + 1, METHOD, exports=["gltf"], sequential=True, progress=False)
    assert len(fourth.done) == 4                                     # other options: everything again


def _one_go(spec, n, **source):
    from envlights.temporal import LightStream
    from envlights.video import open_source

    stream, sets = LightStream(n, "progressive", filter="fir", warp="cdf"), []   # the chunkable stream
    with open_source(spec, on_error="stop", **source) as src:
        for frame in src:
            sets += [s.to_dict() for s in stream.push(frame)]
    return sets + [s.to_dict() for s in stream.flush()]


def test_a_chunked_video_equals_one_run_light_for_light(cluster, tmp_path):
    from envlights.video import open_source

    spec = "synthetic:moving-light?frames=23&width=64"
    folder = tmp_path / "frames"                                     # the same video as a folder of EXR frames
    folder.mkdir()
    with open_source(spec) as src:
        for frame in src:
            write_exr(folder / f"f{frame.index}.exr", frame.envmap.rgb)
    ok, pre, post = chunking(8, "progressive", warp="cdf")
    assert ok and (pre, post) == (4, 4)
    s = run_batch([spec, str(folder)], tmp_path / "out", 8, video_method="progressive", filter="fir",
                  video_options={"warp": "cdf"}, chunk=5, exports=["usd"], scheduler=cluster.address, progress=False, timeout=300)
    assert not s.failed and s.tasks == 10                            # 5 chunks of each video
    assert len({w for names in s.where.values() for w in names}) == 2
    for name, source in (("moving-light-frames-23-width-64", spec), ("frames", str(folder))):
        got = [json.loads(l) for l in (tmp_path / "out" / f"{name}.jsonl").read_text().splitlines()]
        want = _one_go(source, 8)
        assert len(got) == 23 and [g["frame"] for g in got] == list(range(23))
        assert got == want                                           # every number of every light
    from envlights.export import read_usd

    back = read_usd(tmp_path / "out" / "frames.usda", time=11)
    assert np.allclose(back["directions"], [l["direction"] for l in want[11]["lights"]], atol=1e-6)


def test_a_stateful_method_is_one_task_and_still_equals_one_run(tmp_path):
    spec = "synthetic:turn?frames=9&width=64"
    assert chunking(8, "progressive", "iir") == (False, 0, 0)
    assert chunking(8, "accurate")[0] is False
    s = run_batch([spec], tmp_path / "out", 8, video_method="progressive", filter="iir", chunk=3,
                  sequential=True, progress=False)
    assert s.tasks == 1 and any("one task" in n for n in s.notes)
    from envlights.temporal import LightStream
    from envlights.video import open_source

    stream, want = LightStream(8, "progressive", filter="iir"), []          # as envlights video: the flow warp
    with open_source(spec, on_error="stop") as src:
        for frame in src:
            want += [x.to_dict() for x in stream.push(frame)]
    want += [x.to_dict() for x in stream.flush()]
    got = [json.loads(l) for l in (tmp_path / "out" / "turn-frames-9-width-64.jsonl").read_text().splitlines()]
    assert got == want


def test_chunks_and_names():
    assert chunks(10, 4, 2, 3) == [(0, 4, 0, 7), (4, 8, 2, 10), (8, 10, 6, 10)]
    assert unique_names(["a/x.exr", "b/x.exr", "c/y.hdr", "synthetic:turn?frames=3"]) == \
        ["x", "x-2", "y", "turn-frames-3"]


def test_batch_cli_in_process_and_its_one_line_errors(maps, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["batch", str(maps[0]), str(maps[1]), str(tmp_path / "missing.exr"), "-n", "4", "--method",
               "progressive", "--export", "threejs", "-o", str(out), "--workers", "0", "--progress", "off"])
    text = capsys.readouterr().out
    assert rc == 1 and "2 done" in text and "1 failed" in text and "missing.exr: no such file" in text
    assert (out / "map00.json").exists() and (out / "map01.js").exists()
    assert main(["batch", str(maps[0]), "-n", "4", "--export", "fbx", "-o", str(out)]) == 2
    assert "unknown export format 'fbx'" in capsys.readouterr().err
    assert main(["batch", str(maps[0]), "-n", "4", "-o", str(tmp_path / "no" / "out")]) == 2
    assert "does not exist" in capsys.readouterr().err



def test_a_video_in_a_batch_is_what_envlights_video_writes(tmp_path):
    """The batch's video output equals ``envlights video`` for the same input and options: the default stream
    (steady lights, no filter) by default, and the same method and filter where they are given (issue 15: the
    batch used to make progressive / cdf / FIR lights of a video unless told otherwise)."""
    spec = "synthetic:turn?frames=12&width=64"
    for extra in ([], ["--method", "progressive", "--filter", "fir"]):
        out = tmp_path / f"out{len(extra)}"
        assert main(["batch", spec, "-n", "8", "-o", str(out), "--workers", "0", "--progress", "off", *extra]) == 0
        lines = tmp_path / f"video{len(extra)}.jsonl"
        assert main(["video", spec, "-n", "8", "-o", str(lines), "--progress", "off", *extra]) == 0
        got = [json.loads(l) for l in (out / "turn-frames-12-width-64.jsonl").read_text().splitlines()]
        want = [json.loads(l) for l in lines.read_text().splitlines()]
        assert len(got) == len(want) == 12
        for g, w in zip(got, want):
            assert g["method"] == w["method"] == ("progressive" if extra else "steady")
            assert g["frame"] == w["frame"] and g["lights"] == w["lights"] and g["total_rgb"] == w["total_rgb"]
