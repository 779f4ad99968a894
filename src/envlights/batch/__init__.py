"""Batch runs on a Dask cluster: libraries of HDR maps and hours of HDR video to light sets and exports (issue 11).

- :func:`run_batch` -- every input to ``n`` lights: one task per map, one per chunk of a video's frames
  (chunks overlap by the temporal filter's reach, so they give what one run over the video gives:
  :func:`chunking`), on a ``dask.distributed`` LocalCluster on 127.0.0.1 or an existing cluster; outputs written
  atomically, a manifest of checksums (:class:`Manifest`) so a rerun skips what is unchanged, a failing input
  reported in the :class:`Summary` while the others go on;
- :func:`require_distributed` -- ``dask.distributed``, or one line saying to install the ``batch`` extra;
- :func:`map_task`, :func:`chunk_task` -- the work of one task (pure functions of their spec);
- :func:`scan`, :func:`chunks` -- the inputs, their names and checksums, the chunks of a video.
"""
from ._inputs import VIDEO_SUFFIXES, Input, chunks, kind_of, scan, unique_names
from ._manifest import Manifest
from ._run import DEFAULT_CHUNK, NEED_DASK, Summary, chunking, require_distributed, run_batch
from ._tasks import chunk_task, map_outputs, map_task

__all__ = ["run_batch", "require_distributed", "NEED_DASK", "Summary", "chunking", "DEFAULT_CHUNK", "Manifest", "map_task", "chunk_task",
           "map_outputs", "scan", "chunks", "Input", "kind_of", "unique_names", "VIDEO_SUFFIXES"]
