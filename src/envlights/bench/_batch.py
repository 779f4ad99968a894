"""``envlights bench batch``: throughput of a batch of maps on 1 and 2 local Dask workers, and the scheduler's
overhead per task.

The maps are made from the shipped maps (turned by a different yaw each, area-resampled to ``width x width / 2``)
and written to a temporary folder; every task is the batch's own :func:`~envlights.batch.map_task` (read the map,
make ``n`` lights, write the JSON atomically). For each worker count a LocalCluster on 127.0.0.1 (one process per
worker, one thread each) is started and warmed (one task per worker, so imports and numba's cached kernels are
loaded) before the timed run; throughput is maps per second of wall time from the first submit to the last
result. The overhead per task is measured with no-op tasks: the wall time of ``overhead_tasks`` no-op tasks
submitted together and gathered, per task -- the whole cost a task adds when it does no work. The machine's load
average is printed with the figures, since other processes on the cores change them.

The machine's own ceiling is measured in the same run: the same tasks on the same maps in K plain processes (a
``multiprocessing`` pool, spawned as Dask spawns its workers, each warmed by one task before the clock starts; no
Dask). What two plain processes gain over one is what the cores, the memory and the other processes on the
machine allow (on a 2-vCPU machine shared with other work, far less than 2); the floor is that Dask's K workers
reach :data:`CEILING_SHARE` of it. On a machine of at least :data:`REAL_CORES` real cores, the absolute floor
:data:`ABSOLUTE_FLOOR` (2 workers >= 1.6 x one) holds as well. The plain and the Dask run of each K are made one
after the other, so that both see about the same load.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np


#: The floor: Dask's speed-up on K workers over one >= this share of the plain processes' (the ceiling).
CEILING_SHARE = 0.85
#: On a machine of at least REAL_CORES real (physical) cores, K = 2 workers also reach ABSOLUTE_FLOOR x one.
REAL_CORES, ABSOLUTE_FLOOR = 4, 1.6


def _noop(x):
    return x


def real_cores() -> int:
    """Physical cores this process may run on (psutil, which Dask needs; the logical count bounds it)."""
    logical = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        import psutil

        physical = psutil.cpu_count(logical=False) or logical
    except ImportError:
        physical = logical
    return int(min(physical, logical))


def _plain_worker(warm_spec, tasks, results, ready, go):
    """One plain process: warmed by one task (imports, numba's cached kernels) as a Dask worker is, then the
    specs of ``tasks`` until a None, each result onto ``results``."""
    from ..batch import map_task

    map_task({**warm_spec, "name": f"{warm_spec['name']}-warm-{os.getpid()}"})
    ready.put(os.getpid())
    go.wait()
    for spec in iter(tasks.get, None):
        results.put(map_task(spec))


def _plain_run(k: int, specs, warm_spec) -> tuple[float, list]:
    """Wall time of ``specs`` in ``k`` plain processes (spawned, warmed, no Dask), and the results: the clock
    starts when all ``k`` are warm and stops at the last result."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    tasks, results, ready, go = ctx.Queue(), ctx.Queue(), ctx.Queue(), ctx.Event()
    procs = [ctx.Process(target=_plain_worker, args=(warm_spec, tasks, results, ready, go), daemon=True)
             for _ in range(k)]
    for p in procs:
        p.start()
    try:
        for _ in range(k):
            ready.get(timeout=600)
        for spec in specs:
            tasks.put(spec)
        for _ in range(k):
            tasks.put(None)
        t = time.perf_counter()
        go.set()
        out = [results.get(timeout=600) for _ in specs]
        seconds = time.perf_counter() - t
    finally:
        for p in procs:
            p.join(timeout=60)
            if p.is_alive():
                p.terminate()
    return seconds, out


def _row(kind, k, count, seconds, results) -> dict:
    failed = [r for r in results if r["status"] != "done"]
    if failed:
        raise RuntimeError(f"bench batch: a task failed: {failed[0]['error']}")
    return {"kind": kind, "workers": k, "maps": count, "seconds": seconds, "maps_per_s": count / seconds,
            "task_seconds": float(np.mean([r["seconds"] for r in results])),
            "where": sorted({r["where"] for r in results})}


def make_maps(folder, count: int = 16, width: int = 512) -> list[Path]:
    """``count`` lat-long maps of ``width x width / 2`` made from the shipped maps, each turned differently."""
    import warnings

    import cv2

    from ..io import read_hdr, write_exr
    from ..maps import shipped_maps

    folder = Path(folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sources = [cv2.resize(read_hdr(p), (width, width // 2), interpolation=cv2.INTER_AREA)
                   for p in shipped_maps()]
    out = []
    for k in range(count):
        rgb = np.roll(sources[k % len(sources)], (k * width) // count, axis=1)
        path = folder / f"bench{k:02d}.exr"
        write_exr(path, rgb)
        out.append(path)
    return out


def _specs(maps, outdir, n, method) -> list[dict]:
    return [{"input": str(p), "name": p.stem, "outdir": str(outdir), "n": n, "method": method, "options": {},
             "exports": [], "projection": {}} for p in maps]


def _timed_run(client, specs) -> tuple[float, list]:
    from ..batch import map_task

    t = time.perf_counter()
    futures = [client.submit(map_task, s, pure=False) for s in specs]
    results = client.gather(futures)
    return time.perf_counter() - t, results


def batch_throughput(count: int = 16, n: int = 64, workers=(1, 2), method: str = "accurate", width: int = 512,
                     overhead_tasks: int = 200, progress: bool = False) -> dict:
    """Throughput of ``count`` maps on each number of ``workers``, in plain processes and on Dask, and the
    overhead of a no-op task.

    Returns a dict of ``rows`` (Dask: workers, seconds, maps/s, mean task seconds, speed-up over the first row),
    ``ceiling`` (the same for the plain processes), ``verdict`` (:func:`batch_verdict`), the overhead (seconds
    per no-op task on the last cluster), the load average before and after, the real cores and the machine.
    """
    from ..batch import require_distributed
    from ._common import machine

    distributed = require_distributed("dask.distributed: not installed, and bench batch needs it: "
                                      "pip install 'envlights[batch]'")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    rows, ceiling, overhead = [], [], None
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="envlights-bench-batch-") as tmp:
        maps = make_maps(Path(tmp), count, width)
        for k in workers:
            plain_dir, outdir = Path(tmp) / f"plain{k}", Path(tmp) / f"out{k}"
            plain_dir.mkdir()
            outdir.mkdir()
            seconds, results = _plain_run(k, _specs(maps, plain_dir, n, method), _specs(maps[:1], plain_dir, n,
                                                                                         method)[0])
            ceiling.append(_row("plain", k, count, seconds, results))
            if progress:
                print(f"  {k} plain process(es): {count} maps in {seconds:.2f} s", flush=True)
            with LocalCluster(n_workers=k, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None, silence_logs=40) as cluster, Client(cluster) as client:
                _timed_run(client, _specs(maps[:k], outdir, n, method))           # warm every worker
                seconds, results = _timed_run(client, _specs(maps, outdir, n, method))
                rows.append(_row("dask", k, count, seconds, results))
                if progress:
                    print(f"  {k} Dask worker(s): {count} maps in {seconds:.2f} s", flush=True)
                if k == workers[-1]:
                    client.gather([client.submit(_noop, i, pure=False) for i in range(k * 4)])       # warm
                    t = time.perf_counter()
                    client.gather([client.submit(_noop, i, pure=False) for i in range(overhead_tasks)])
                    overhead = (time.perf_counter() - t) / overhead_tasks
    for table in (rows, ceiling):
        for r in table:
            r["speedup"] = r["maps_per_s"] / table[0]["maps_per_s"]
    out = {"machine": machine(), "real_cores": real_cores(), "n": n, "method": method, "width": width,
           "rows": rows, "ceiling": ceiling, "overhead_per_task_s": overhead, "overhead_tasks": overhead_tasks,
           "load_before": list(load_before), "load_after": list(os.getloadavg())}
    out["verdict"] = batch_verdict(out)
    return out


def batch_verdict(result: dict) -> dict:
    """The floors on the last row against the first: Dask's speed-up >= :data:`CEILING_SHARE` x the plain
    processes' (the ceiling), and, on :data:`REAL_CORES` or more real cores with 2 workers, >= :data:`ABSOLUTE_FLOOR`.

    Returns ``{"workers", "dask", "ceiling", "share", "ceiling_met", "absolute_applies", "absolute_met", "met"}``
    (``absolute_met`` None where it does not apply); None with fewer than two worker counts.
    """
    rows, ceiling = result["rows"], result["ceiling"]
    if len(rows) < 2:
        return None
    dask, top = rows[-1]["speedup"], ceiling[-1]["speedup"]
    applies = result["real_cores"] >= REAL_CORES and rows[-1]["workers"] == 2 and rows[0]["workers"] == 1
    ceiling_met = bool(dask >= CEILING_SHARE * top)
    absolute_met = bool(dask >= ABSOLUTE_FLOOR) if applies else None
    return {"workers": rows[-1]["workers"], "dask": dask, "ceiling": top, "share": dask / top,
            "ceiling_met": ceiling_met, "absolute_applies": applies, "absolute_met": absolute_met,
            "met": ceiling_met and absolute_met is not False}


def format_batch(result: dict) -> str:
    """The rows (Dask, then the plain processes' ceiling) as a Markdown table, the floors, the overhead, the load."""
    lines = ["| run | workers | maps | wall s | maps/s | mean task s | speed-up |", "|---|---|---|---|---|---|---|"]
    for r in result["rows"] + result["ceiling"]:
        what = "Dask" if r.get("kind", "dask") == "dask" else "plain processes (ceiling)"
        lines.append(f"| {what} | {r['workers']} | {r['maps']} | {r['seconds']:.2f} | {r['maps_per_s']:.2f} | "
                     f"{r['task_seconds']:.3f} | {r['speedup']:.2f} |")
    lines.append("")
    v = result.get("verdict")
    if v is not None:
        k = v["workers"]
        lines.append(f"ceiling: {k} plain processes (no Dask) run {v['ceiling']:.2f} x one on this machine now")
        lines.append(f"floor: Dask {k} workers >= {CEILING_SHARE:g} x the ceiling = "
                     f"{CEILING_SHARE * v['ceiling']:.2f} x: {v['dask']:.2f} x ({v['share']:.2f} of the ceiling; {'met' if v['ceiling_met'] else 'NOT met'})")
        cores = result["real_cores"]
        if v["absolute_applies"]:
            lines.append(f"floor on {cores} real cores: Dask 2 workers >= {ABSOLUTE_FLOOR:g} x one: {v['dask']:.2f} x "
                         f"({'met' if v['absolute_met'] else 'NOT met'})")
        else:
            lines.append(f"floor of {ABSOLUTE_FLOOR:g} x (2 workers over one, on >= {REAL_CORES} real cores): not "
                         f"applied, this machine has {cores} real core(s)")
    lines.append(f"scheduler overhead: {result['overhead_per_task_s'] * 1e3:.2f} ms per no-op task "
                 f"({result['overhead_tasks']} tasks, {result['rows'][-1]['workers']} workers)")
    lb, la = result["load_before"], result["load_after"]
    lines.append(f"load average (1, 5, 15 min): before {lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f}, "
                 f"after {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    return "\n".join(lines)
