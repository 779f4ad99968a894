"""What every command says while it works: ``-q``, ``-v``, ``--progress`` and the progress bars (tqdm, stderr).

Every parser of the command line gets the same three options (:func:`add_output_options`, called by the
parser class of :mod:`envlights.cli`, so a new command has them without a line of its own):

- ``-q`` / ``--quiet``: no progress bar, no step lines, and no summary line of the files a command wrote (what a
  command prints as its result -- a benchmark's tables, a batch's list of failed inputs -- stays);
- ``-v`` / ``--verbose``: one line on stderr as each step ends, with its time, and other libraries' warnings;
- ``--progress auto|on|off``: the bars; ``auto`` (the default) draws them when stderr is a terminal.

:func:`progress_enabled` is the one place that decides whether bars are drawn; :class:`Steps` is the bar of a
command's steps (read the map, make the lights, write ...), made for every command by :func:`envlights.cli.main`
as ``args.steps``; a command marks each step with one line, ``args.steps.step("make the lights")``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

#: How often the bar of a long step is redrawn (seconds), so that its elapsed time moves while the step runs.
REFRESH_S = 0.5


def add_output_options(p: argparse.ArgumentParser) -> None:
    """``-q``, ``-v`` and ``--progress`` on the parser ``p``.

    Their defaults are left out of the namespace (``argparse.SUPPRESS``), so that the option given to
    ``envlights -q bench quality`` is not reset by a sub-command's default; read them with :func:`quiet`,
    :func:`verbosity` and :func:`progress_enabled`.
    """
    g = p.add_argument_group("output")
    g.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="no progress bar and no summary line (errors and warnings still show)")
    g.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                   help="a line on stderr as each step ends, with its time; other libraries' warnings too")
    g.add_argument("--progress", choices=("auto", "on", "off"), default=argparse.SUPPRESS,
                   help="progress bars on stderr (default auto: when stderr is a terminal and without -q)")


def quiet(args) -> bool:
    """Whether ``-q`` was given."""
    return bool(getattr(args, "quiet", False))


def verbosity(args) -> int:
    """How many times ``-v`` was given."""
    return 0 if quiet(args) else int(getattr(args, "verbose", 0) or 0)


def progress_enabled(args, stream=None) -> bool:
    """Whether progress bars are drawn: ``--progress on``, or ``auto`` (default) with ``stream`` (default
    ``sys.stderr``) a terminal; never with ``-q`` or ``--progress off``."""
    if quiet(args):
        return False
    when = getattr(args, "progress", "auto")
    if when in ("on", "off"):
        return when == "on"
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):     # closed or not a file
        return False


def _fd_identity(fd: int):
    """What descriptor ``fd`` points at (device, inode), or None where it cannot be told."""
    try:
        st = os.fstat(fd)
    except OSError:
        return None
    return st.st_dev, st.st_ino


class Steps:
    """The steps of one command as a progress bar (tqdm, on stderr), and with ``-v`` a line as each ends.

    ``steps.plan(*names)`` says which steps come (the bar's total); ``steps.step(name)`` ends the step before and
    starts ``name``; :meth:`close` (called by :func:`envlights.cli.main` whatever happens) ends the last one. The
    bar appears at the first step, and is redrawn every :data:`REFRESH_S` seconds while a step runs, so a long one
    shows its time going by. Without bars and without ``-v`` every method does nothing.
    """

    def __init__(self, args, desc: str):
        import threading

        self.desc, self.enabled, self.verbose = desc, progress_enabled(args), verbosity(args) > 0
        self.total, self.bar, self.current, self.started = None, None, None, None
        self._stop, self._ticker = threading.Event(), None

    def plan(self, *names: str) -> None:
        """The steps that will come (their number is the bar's total; a step not named still counts)."""
        self.total = len([n for n in names if n])

    def _open(self) -> None:
        import threading

        from tqdm import tqdm

        self.bar = tqdm(total=self.total, desc=self.desc, unit="step", file=sys.stderr, dynamic_ncols=True,
                        leave=False, bar_format="{desc} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}]"
                        if self.total else "{desc} {n_fmt} [{elapsed}]")
        self._ticker = threading.Thread(target=self._tick, name="envlights-progress", daemon=True)
        self._ticker.start()

    def _tick(self) -> None:
        terminal = _fd_identity(2)
        while not self._stop.wait(REFRESH_S):
            bar = self.bar
            # not while a reader has pointed descriptor 2 at its capture file (envlights.io's quiet_output):
            # the redraw would land in the library's diagnostics that an error message may quote
            if bar is not None and _fd_identity(2) == terminal:
                bar.refresh()

    def _end_current(self) -> None:
        if self.current is None:
            return
        seconds = time.perf_counter() - self.started
        if self.bar is not None:
            self.bar.update(1)
        if self.verbose:
            self.write(f"{self.desc}: {self.current}: {seconds:.2f} s")
        self.current = None

    def step(self, name: str) -> None:
        """End the running step (if any) and start ``name``."""
        self._end_current()
        if self.enabled and self.bar is None:
            self._open()
        if self.total is not None and self.bar is not None and self.bar.n >= self.total:
            self.bar.total = self.total = self.bar.n + 1          # more steps than planned: grow, never lie
        self.current, self.started = name, time.perf_counter()
        if self.bar is not None:
            self.bar.set_description_str(f"{self.desc}: {name}")

    def write(self, text: str) -> None:
        """A line on stderr that does not break the bar."""
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self, ok: bool = True) -> None:
        """End the last step (its line with ``-v`` where ``ok``) and take the bar off the terminal."""
        if ok:
            self._end_current()
        self.current = None
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
            self._ticker = None
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def frames_bar(args, total=None, unit: str = "frame", desc: str | None = None):
    """A tqdm bar for a loop over frames (``update(1)`` each), or None where bars are off."""
    if not progress_enabled(args):
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, desc=desc or f"envlights {getattr(args, 'command', '')}".strip(),
                file=sys.stderr, dynamic_ncols=True, leave=False)


class BarSafeStream:
    """A text stream (stdout) that writes whole lines only, each with the progress bars taken off the terminal
    first and put back after (``tqdm.external_write_mode``), so a line a command prints while a bar is drawn on the
    same terminal gets a line of its own. Everything else is the wrapped stream's."""

    def __init__(self, stream):
        self._stream, self._pending = stream, ""

    def _emit(self, text: str) -> None:
        from tqdm import tqdm

        with tqdm.external_write_mode(file=sys.stderr):      # the bars are on stderr
            self._stream.write(text)
            self._stream.flush()

    def write(self, text: str) -> int:
        self._pending += text
        if "\n" in self._pending:
            done, self._pending = self._pending.rsplit("\n", 1)
            self._emit(done + "\n")
        return len(text)

    def flush(self) -> None:
        if self._pending:
            text, self._pending = self._pending, ""
            self._emit(text)
        self._stream.flush()

    def __getattr__(self, name):
        return getattr(self._stream, name)
