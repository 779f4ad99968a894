"""Live light sources for ``envlights view``: a JSON Lines file followed as ``envlights video`` writes it, or a
frame source run through :class:`envlights.temporal.LightStream` in the viewer's process.

Both are polled once a displayed frame and never block the window for long: :meth:`JsonlFollower.poll` reads
what was appended since the last call, :meth:`VideoFollower.poll` reads one frame of the source. They need no
display (tests run them headless); the window lives in :mod:`envlights.cli.view`.
"""
from __future__ import annotations

import json
import os
from collections import deque
from pathlib import Path

from ...errors import EnvlightsError
from ...io import stat_regular, temporaries_of
from ._lightfiles import light_set_of


class JsonlFollower:
    """The light sets appended to a JSON Lines file (one light set of CONVENTIONS.md a line), as they arrive.

    ``envlights video SOURCE -o lights.jsonl`` writes and flushes one line a frame, to a temporary file beside
    the output (``.lights.jsonl.XXXXXXXX.tmp.jsonl``, :func:`envlights.io.temporaries_of`) that replaces the
    output when the run ends; each :meth:`poll` returns the sets of the lines completed since the last one. The
    file followed is the newest of the output and its temporaries when following starts: while a run writes, its
    temporary, and after the replace the same file under the output's name (followed on without a break). A last
    line without its newline is not read until the newline comes (a line being written). A file that does not
    exist yet is waited for (``envlights video`` creates its temporary at its first light set).

    Parameters
    ----------
    path : str or path
    from_end : bool
        Start at the file's end (only sets written from now on) instead of its beginning (default).

    Raises
    ------
    EnvlightsError
        From :meth:`poll`: ``<path>: line <k> ...`` for a complete line that is not a light set, and
        ``<path>: the file was truncated or replaced while it was followed`` when it shrinks or another file
        takes its name (``envlights video`` started again on it).
    """

    def __init__(self, path, from_end: bool = False):
        self.path = Path(path)
        self.offset = 0
        self.line = 0               # complete lines read
        self.sets = 0               # light sets returned
        self._partial = b""
        self._inode = None
        self._from_end = bool(from_end)
        self._started = False
        self._tail = None           # (position, bytes) of the end of the last line read: rewritten -> replaced
        self._file = self.path      # the file followed: the output, or the temporary a writer fills

    def _stat(self, path=None):
        path = self.path if path is None else path
        return stat_regular(path, "a JSON Lines file", missing_ok=True)     # a FIFO would block the window

    def _current(self):
        """The file to follow now and its stat (None: no file): the output where it is the file followed (or
        nothing is followed yet and it is the newest), else the writer's temporary that is."""
        st = self._stat()
        if st is not None and (st.st_dev, st.st_ino) == self._inode:
            return self.path, st
        temps = []
        for name in temporaries_of(self.path):
            try:
                t = self._stat(name)
            except EnvlightsError:
                continue
            if t is not None:
                temps.append((Path(name), t))
        if self._inode is not None:
            for name, t in temps:
                if (t.st_dev, t.st_ino) == self._inode:
                    return name, t
            return self.path, st            # the followed file is gone: removed, or another one took its name
        candidates = ([(self.path, st)] if st is not None else []) + temps
        if not candidates:
            return self.path, None
        return max(candidates, key=lambda c: c[1].st_mtime_ns)

    def poll(self) -> list:
        """The light sets of the lines completed since the last call (``[]`` when none, or no file yet)."""
        self._file, st = self._current()
        if st is None:
            if self._inode is not None:
                raise EnvlightsError(f"{self.path}: the file was removed while it was followed")
            return []
        inode = (st.st_dev, st.st_ino)
        if not self._started:
            self._started, self._inode = True, inode
            if self._from_end:
                self.offset = st.st_size
        elif inode != self._inode or st.st_size < self.offset + len(self._partial):
            raise EnvlightsError(f"{self.path}: the file was truncated or replaced while it was followed")
        same = True if self._tail is None else self._same_tail()
        if same is None:                    # the writer's temporary was just put in place: read on next time
            return []
        if not same:
            raise EnvlightsError(f"{self.path}: the file was truncated or replaced while it was followed")
        if st.st_size <= self.offset + len(self._partial):
            return []
        try:
            with open(self._file, "rb") as f:
                f.seek(self.offset + len(self._partial))
                data = f.read(st.st_size - self.offset - len(self._partial))
        except FileNotFoundError as exc:
            if self._file != self.path:     # put in place meanwhile: under the output's name next time
                return []
            raise EnvlightsError(f"{self.path}: cannot read the file ({exc.strerror or exc})") from None
        except OSError as exc:
            raise EnvlightsError(f"{self.path}: cannot read the file ({exc.strerror or exc})") from None
        data = self._partial + data
        cut = data.rfind(b"\n") + 1          # up to the last complete line
        self._partial = data[cut:]
        out = []
        for raw in data[:cut].split(b"\n")[:-1]:
            self.line += 1
            self.offset += len(raw) + 1
            if not raw.strip():
                continue
            try:
                obj = json.loads(raw.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
                raise EnvlightsError(f"{self.path}: line {self.line} is not valid JSON ({exc})") from None
            out.append(light_set_of(obj, f"{self.path} (line {self.line})"))
        if cut:
            end = data[:cut][-64:]
            self._tail = (self.offset - len(end), end)
        self.sets += len(out)
        return out

    def _same_tail(self) -> bool | None:
        """Whether the end of the last line read is still there (None: the temporary followed was just put in
        place, so it cannot be told now)."""
        pos, end = self._tail
        try:
            with open(self._file, "rb") as f:
                f.seek(pos)
                return f.read(len(end)) == end
        except FileNotFoundError:
            return None if self._file != self.path else False
        except OSError:
            return False


class VideoFollower:
    """Light sets of a frame source made in this process: each :meth:`poll` reads one frame, pushes it through
    a :class:`~envlights.temporal.LightStream` and returns the ``(LightSet, EnvMap)`` pairs now ready, each set
    with the map of the frame it belongs to (the stream's output lags its input by ``stream.delay`` frames).

    Parameters
    ----------
    source : str or FrameSource
        What :func:`envlights.video.open_source` opens (a video file, a folder of frames, ``synthetic:turn``,
        ``camera:0``), or an open source.
    n : int
        Lights a frame.
    loop : bool
        Open the source again when it ends (files, synthetic sequences) instead of stopping.
    **stream_options
        :class:`~envlights.temporal.LightStream` options (``method=``, ``filter=``, ...).
    """

    def __init__(self, source, n: int = 72, loop: bool = False, open_options=None, **stream_options):
        from ...temporal import LightStream

        self._spec, self._open_options = source, dict(open_options or {})
        self._stream_options = {"n": int(n), **stream_options}
        self.stream = LightStream(**self._stream_options)
        self.loop = bool(loop)
        self.done = False
        self.frames = 0
        self._maps: deque = deque()
        self._iter = self._open()

    def _open(self):
        from ...video import open_source

        src = open_source(self._spec, **self._open_options) if isinstance(self._spec, (str, os.PathLike)) \
            else self._spec
        return iter(src)

    def _pair(self, lights):
        while self._maps and self._maps[0][0] != lights.frame:
            self._maps.popleft()
        env = self._maps[0][1] if self._maps else None
        return lights, env

    def poll(self) -> list:
        """One more frame's worth: ``[(LightSet, EnvMap)]`` (0 or 1 pairs; the rest of the stream at its end)."""
        if self.done:
            return []
        try:
            frame = next(self._iter)
        except StopIteration:
            out = [self._pair(ls) for ls in self.stream.flush()]
            if self.loop and isinstance(self._spec, (str, os.PathLike)) and self.frames:
                from ...temporal import LightStream

                self.stream = LightStream(**self._stream_options)
                self._maps.clear()
                self._iter = self._open()
            else:
                self.done = True
            return out
        envmap = getattr(frame, "envmap", frame)
        index = getattr(frame, "index", self.frames)
        self.frames += 1
        self._maps.append((index, envmap))
        return [self._pair(ls) for ls in self.stream.push(frame)]
