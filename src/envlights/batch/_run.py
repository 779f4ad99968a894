"""``run_batch``: many maps and videos to light sets (and exports) on a Dask cluster."""
from __future__ import annotations

import json
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import EnvlightsError
from ..export import FORMATS, default_suffix, export_lights
from ..io import atomic_path, remove_stale_temporaries
from ..lights import LightSet
from ._inputs import chunks, scan
from ._manifest import Manifest
from ._tasks import chunk_task, map_task

#: Frames a video task covers by default (plus the filter's reach on each side).
DEFAULT_CHUNK = 64


def chunking(n: int, method: str, filter="fir", **options) -> tuple[bool, int, int]:
    """Whether a video may be cut into chunks whose light sets equal a run in one go, and the frames a chunk
    reads before and after its own.

    A chunk starts its tracker and filter afresh, so it gives the one-go result only when neither carries
    anything from frame to frame beyond the filter's taps: ``progressive`` with the ``cdf`` warp (light k is
    sequence point k through each frame's own CDF) and a filter of finite reach -- ``'none'`` (0, 0) or an FIR
    of ``L`` taps and delay ``D`` (``D`` frames before, ``L - 1 - D`` after; the seed's FIR: 4 and 4). A
    warm-started or matched method, the flow warp or the IIR filter carry the whole past: such a video is one
    task.
    """
    from ..temporal import FIRFilter, NoFilter, make_filter

    f = make_filter(filter)
    memoryless = method == "progressive" and options.get("warp", "flow") == "cdf"   # the stream's default: flow
    if memoryless and isinstance(f, NoFilter):
        return True, 0, 0
    if memoryless and isinstance(f, FIRFilter):
        return True, int(f.delay), len(f.taps) - 1 - int(f.delay)
    return False, 0, 0


@dataclass
class Summary:
    """What a batch run did: per input name, done / skipped / failed (with the one-line reason)."""

    outdir: Path
    done: dict = field(default_factory=dict)          # name -> outputs
    skipped: dict = field(default_factory=dict)       # name -> outputs (fresh in the manifest)
    failed: dict = field(default_factory=dict)        # name -> message
    task_seconds: list = field(default_factory=list)
    tasks: int = 0
    seconds: float = 0.0
    workers: int = 0
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    where: dict = field(default_factory=dict)         # name -> the workers ("host:pid") that ran its tasks

    def lines(self) -> list[str]:
        """The summary as lines for the terminal."""
        out = [f"{self.outdir}: {len(self.done)} done, {len(self.skipped)} skipped (unchanged), "
               f"{len(self.failed)} failed; {self.tasks} tasks on {self.workers} workers in {self.seconds:.2f} s"]
        out += [f"  note: {n}" for n in self.notes]
        out += [f"  failed: {name}: {msg}" for name, msg in self.failed.items()]
        return out


#: What a run on a cluster says where Dask is missing (the ``batch`` extra carries it).
NEED_DASK = ("dask.distributed: not installed, and a batch on a Dask cluster needs it: pip install "
             "'envlights[batch]' (or --workers 0 runs the batch in this process)")


def require_distributed(message: str = NEED_DASK):
    """The ``distributed`` module, or a one-line :class:`EnvlightsError` (``message``: which extra installs it)."""
    try:
        import distributed
    except ImportError:                  # missing, or dask beneath it missing or broken
        raise EnvlightsError(message) from None
    return distributed


def _client(scheduler, workers):
    """A dask.distributed Client: of the cluster at ``scheduler``, else of a new LocalCluster of ``workers``
    processes (one thread each) on the loopback address."""
    distributed = require_distributed()
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    if scheduler is not None:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise EnvlightsError(f"{scheduler}: cannot reach the Dask scheduler ({exc})") from None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def _assemble(item, results, outdir: Path, exports, scale) -> list[Path]:
    """Write a video's JSON Lines from its chunks' light sets (in frame order) and its exports."""
    sets = [d for r in sorted(results, key=lambda r: r["start"]) for d in r["sets"]]
    out = outdir / f"{item.name}.jsonl"
    with atomic_path(out) as tmp:
        tmp.write_text("".join(json.dumps(d) + "\n" for d in sets))
    files = [out]
    frames = [LightSet.from_dict(d, str(out)) for d in sets]
    for fmt in exports:
        written, _ = export_lights(frames, outdir / f"{item.name}{default_suffix(fmt)}", fmt, scale=scale)
        files += written
    return files


def run_batch(inputs, outdir, n: int, method: str = "accurate", *, options=None, video_method: str | None = None,
              video_options=None, exports=(), scheduler=None,
              workers: int | None = None, sequential: bool = False, projection=None, filter="default",
              chunk: int = DEFAULT_CHUNK, source_options=None, scale: float | None = None, unit: str | None = None,
              progress: bool = True, on_result=None, timeout: float | None = None) -> Summary:
    """Make ``n`` lights from every input (maps, and videos chunk by chunk) on a Dask cluster.

    Parameters
    ----------
    inputs : list of str
        HDR maps (.exr, .hdr, .pfm) and videos (a folder or glob of frames, a video file, ``synthetic:...``).
    outdir : path
        Output folder (made if missing): ``NAME.json`` per map, ``NAME.jsonl`` per video, exports beside them,
        and the manifest ``envlights-batch.json``.
    n, method, options :
        Lights per map or frame; the maps' method and its options.
    video_method, video_options :
        The videos' method (default :data:`envlights.temporal.DEFAULT_METHOD`, as ``envlights video``) and its
        options: a video's light sets are those ``envlights video`` writes for the same input and options.
    exports : list of str
        Formats of :data:`envlights.export.FORMATS` written beside each light set.
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``); its workers must reach ``outdir``.
    workers : int, optional
        Processes of the local cluster (default: one per core), on 127.0.0.1.
    sequential : bool
        Run every task in this process, in order (no cluster): the reference a distributed run equals.
    projection : dict, optional
        ``EnvMap.from_file`` keywords for the maps (projection, rotate, ...).
    filter : str
        The videos' temporal filter (:data:`envlights.temporal.FILTERS`; ``'default'``, the default: the method's
        own, :func:`envlights.temporal.default_filter`, as ``envlights video``).
    chunk : int
        Frames a video task makes (where the method and filter allow chunks, :func:`chunking`).
    source_options : dict, optional
        ``open_source`` keywords for the videos (``on_error`` is always ``'stop'``: a skipped frame would shift
        the chunks).
    scale, unit :
        The exports' ``--scale``; the light sets' ``radiance_unit`` (``'cd/m2'`` for calibrated inputs).
    progress : bool
        A progress bar (tqdm) on stderr.
    on_result : callable, optional
        Called as ``on_result(finished_tasks, total_tasks, result)`` after each task, ``result`` the task's dict
        (``status``, ``where`` = ``host:pid`` of the worker, ...); tests use it to kill a worker midway.
    timeout : float, optional
        Seconds the run may take before it stops (a one-line error); default no limit.

    Returns
    -------
    Summary
    """
    t0 = time.perf_counter()
    if not sequential:
        require_distributed()                # before anything is written
    exports = list(exports)
    for fmt in exports:
        if fmt not in FORMATS:
            raise EnvlightsError(f"--export: unknown export format '{fmt}' (expected {', '.join(FORMATS)})")
    outdir = Path(outdir)
    if not outdir.parent.resolve().is_dir():
        raise EnvlightsError(f"{outdir}: the folder {outdir.parent.resolve()} does not exist")
    try:
        outdir.mkdir(exist_ok=True)
    except OSError as exc:
        raise EnvlightsError(f"{outdir}: cannot make the output folder ({exc.strerror or exc})") from None
    if not os.access(outdir, os.W_OK):
        raise EnvlightsError(f"{outdir}: the output folder is not writable")
    manifest = Manifest(outdir)
    summary = Summary(outdir)
    options, video_options = dict(options or {}), dict(video_options or {})
    from ..temporal import DEFAULT_METHOD, default_filter

    video_method = DEFAULT_METHOD if video_method is None else video_method   # the stream envlights video makes
    if isinstance(filter, str) and filter == "default":
        filter = default_filter(video_method)
    can_chunk, pre, post = chunking(n, video_method, filter, **video_options)
    source = {**(source_options or {}), "on_error": "stop"}
    tasks = []                                                    # (item, key options, function, spec)
    for item in scan(inputs):
        is_map = item.kind == "map"
        base = {"kind": item.kind, "n": n, "method": method if is_map else video_method,
                "options": options if is_map else video_options, "exports": exports, "scale": scale, "unit": unit}
        key = {**base, "projection": projection or {}} if is_map else {**base, "filter": filter, "source": source}
        if item.error is not None:
            summary.failed[item.name] = item.error
            manifest.record(item.name, item.spec, item.checksum, key, status="failed", error=item.error)
            continue
        if manifest.fresh(item.name, item.checksum, key):
            summary.skipped[item.name] = sorted(manifest.entries[item.name]["outputs"])
            continue
        common = {"input": item.spec, "name": item.name, "outdir": str(outdir), "n": n,
                  "method": base["method"], "options": base["options"], "exports": exports, "scale": scale,
                  "unit": unit}
        if is_map:
            tasks.append((item, key, map_task, {**common, "projection": projection or {}}))
            continue
        try:
            from ..video import open_source

            with open_source(item.spec, **source) as src:
                item.length = src.length
        except EnvlightsError as exc:
            summary.failed[item.name] = str(exc)
            manifest.record(item.name, item.spec, item.checksum, key, status="failed", error=str(exc))
            continue
        if item.length is None:
            summary.failed[item.name] = f"{item.spec}: a batch needs a source of known length (not a live camera)"
            continue
        size = chunk if can_chunk else item.length
        if not can_chunk:
            summary.notes.append(f"{item.name}: one task for the whole video (method {video_method} / filter "
                                 f"{filter} carry state from frame to frame, so chunks would differ)")
        item.chunks = chunks(item.length, max(1, size), pre, post)
        for start, stop, lo, hi in item.chunks:
            tasks.append((item, key, chunk_task, {**common, "filter": filter, "source": source, "start": start,
                                                  "stop": stop, "read_from": lo, "read_to": hi}))
    summary.tasks = len(tasks)
    if tasks:
        _execute(tasks, summary, manifest, outdir, exports, scale, scheduler, workers, sequential, progress,
                 on_result, timeout)
    for item_outputs in summary.done.values():       # temporaries of tasks killed midway: no writer is left now
        for p in item_outputs:
            remove_stale_temporaries(p)

    summary.seconds = time.perf_counter() - t0
    return summary


def _execute(tasks, summary, manifest, outdir, exports, scale, scheduler, workers, sequential, progress,
             on_result, timeout) -> None:
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), unit="task", desc="envlights batch", dynamic_ncols=True)
    pending = {}                                                  # video name -> chunk results so far
    finished = [0]

    def settle(item, key, result) -> None:
        summary.task_seconds.append(result.get("seconds", 0.0))
        summary.warnings += result.get("warnings", [])
        if "where" in result:
            summary.where.setdefault(item.name, []).append(result["where"])
        if item.name in summary.failed:
            pass
        elif result["status"] != "done":
            summary.failed[item.name] = result["error"]
            manifest.record(item.name, item.spec, item.checksum, key, status="failed", error=result["error"])
        elif item.kind == "map":
            summary.done[item.name] = result["outputs"]
            manifest.record(item.name, item.spec, item.checksum, key, result["outputs"],
                            seconds=result.get("seconds"))
        else:
            got = pending.setdefault(item.name, [])
            got.append(result)
            if len(got) == len(item.chunks):
                try:
                    files = _assemble(item, got, outdir, exports, scale)
                except EnvlightsError as exc:
                    summary.failed[item.name] = str(exc)
                    manifest.record(item.name, item.spec, item.checksum, key, status="failed", error=str(exc))
                else:
                    summary.done[item.name] = [str(f) for f in files]
                    manifest.record(item.name, item.spec, item.checksum, key, files,
                                    seconds=sum(r.get("seconds", 0.0) for r in got))
        finished[0] += 1
        if bar is not None:
            bar.update(1)
        if on_result is not None:
            on_result(finished[0], len(tasks), result)

    try:
        if sequential:
            summary.workers = 1
            for item, key, func, spec in tasks:
                settle(item, key, func(spec))
            return
        _distributed(tasks, summary, settle, scheduler, workers, timeout)
    finally:
        if bar is not None:
            bar.close()


def _distributed(tasks, summary, settle, scheduler, workers, timeout) -> None:
    as_completed = require_distributed().as_completed
    client, cluster = _client(scheduler, workers)
    try:
        summary.workers = len(client.scheduler_info().get("workers", {}))
        run = uuid.uuid4().hex[:8]
        futures = {}
        for i, (item, key, func, spec) in enumerate(tasks):
            fut = client.submit(func, spec, key=f"envlights-{func.__name__}-{item.name}-{i}-{run}", pure=False)
            futures[fut] = (item, key)
        try:
            for fut in as_completed(list(futures), timeout=timeout):
                item, key = futures[fut]
                try:
                    result = fut.result()
                except Exception as exc:                          # a bug in a task, or a task killing workers
                    result = {"status": "failed", "error": f"{item.spec}: {type(exc).__name__}: {exc}"}
                settle(item, key, result)
        except TimeoutError:
            raise EnvlightsError(f"the batch did not finish in {timeout} s") from None
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
