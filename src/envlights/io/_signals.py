"""SIGINT and SIGTERM: end a command cleanly, and hold them while files are put in place.

When ``envlights`` is imported to run the program (``envlights ...``, ``python -m envlights``), the package's
first lines call :func:`start_program`, before numpy or anything heavy is imported: from then on SIGINT and
SIGTERM end the process with ``envlights: interrupted`` and status 128 + the signal number (130, 143). While the
program is starting up (imports, nothing written yet) and after the command has returned, a signal ends the
process at once. While the command runs (:func:`install_handlers`, called by ``envlights.cli.main``) the first
signal raises :class:`Interrupted` in the main thread (a :class:`KeyboardInterrupt`, so ``finally`` blocks and
:class:`~envlights.io.OutputPlan` remove their temporary files on the way out). A second signal while the first is
being handled does not raise inside that cleanup: it removes the registered temporary files itself and ends the
process at once, so two Ctrl-C always stop it.

:func:`held` defers both signals for a few lines that must not be cut in two (creating a temporary file and
recording its name; putting all of a command's outputs in place); a signal that came meanwhile is raised when the
outermost :func:`held` block ends. Standard library only: this module is imported before numpy.
"""
from __future__ import annotations

import os
import signal
import sys
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """The process got SIGINT or SIGTERM; :attr:`status` is the exit status the command line ends with."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def status(self) -> int:
        """128 + the signal number: 130 for SIGINT, 143 for SIGTERM (as a shell reports a killed process)."""
        return 128 + self.signum


class _State:
    installed = False     # our handler is installed (the command line)
    depth = 0             # nesting of held()
    pending = None        # a signal that came while held
    fired = None          # the signal already raised as Interrupted
    hard = False          # the program is starting up or has finished: a signal just ends the process
    program = False       # start_program() ran: this process is the envlights program


_state = _State()
#: Temporary files that exist right now (absolute paths); removed by a hard exit.
_temporaries: set[str] = set()


def register_temporary(path: str) -> None:
    _temporaries.add(path)


def unregister_temporary(path: str) -> None:
    _temporaries.discard(path)


def is_temporary(path: str) -> bool:
    return path in _temporaries


def remove_temporaries() -> None:
    """Remove every registered temporary file still there (the command line's last safety net)."""
    for path in list(_temporaries):
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass
        except OSError:
            continue
        _temporaries.discard(path)


def _hard_exit(signum: int) -> None:
    """Remove the temporaries, say so in one line and end the process now (a second signal, or one at exit)."""
    for path in list(_temporaries):
        try:
            os.unlink(path)
        except OSError:
            pass
    try:
        sys.stdout.flush()
    except Exception:   # noqa: BLE001 -- the signal may have come inside a write to stdout
        pass
    try:
        os.write(2, b"envlights: interrupted\n")
    except OSError:
        pass
    os._exit(128 + int(signum))


def _handler(signum, frame):
    if _state.hard or _state.fired is not None:
        _hard_exit(signum)
    if _state.depth:
        if _state.pending is None:
            _state.pending = signum
        return
    _state.fired = signum
    raise Interrupted(signum)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def running_as_program() -> bool:
    """Whether ``envlights`` is being imported to run the program, not as a library: ``python -m envlights...``
    (``sys.argv[0]`` is ``-m`` while the module is being found) or the ``envlights`` console script."""
    argv0 = sys.argv[0] if sys.argv else ""
    return argv0 == "-m" or os.path.basename(argv0) == "envlights"


def start_program() -> None:
    """The program is starting: from now on SIGINT and SIGTERM end it at once with ``envlights: interrupted``."""
    install_handlers()
    _state.hard = _state.program = True


def is_program() -> bool:
    """Whether :func:`start_program` ran in this process."""
    return _state.program


def install_handlers() -> dict:
    """Make SIGINT and SIGTERM raise :class:`Interrupted` while a command runs (``envlights.cli.main``).

    A signal the parent process set to be ignored stays ignored (``nohup``, a shell's background job). Returns the
    handlers it replaced, for :func:`restore_handlers`.
    """
    previous = {}
    if not _main_thread():
        return previous
    for sig in SIGNALS:
        current = signal.getsignal(sig)
        if current is signal.SIG_IGN or current is _handler:
            continue
        previous[sig] = current
        signal.signal(sig, _handler)
    _state.installed = True
    _state.fired = _state.pending = None
    _state.hard = False
    return previous


def restore_handlers(previous: dict) -> None:
    """Put back the handlers :func:`install_handlers` replaced (the command line called as a library function)."""
    if not _main_thread():
        return
    for sig, handler in previous.items():
        signal.signal(sig, handler)
    if previous:
        _state.installed = False
    _state.fired = _state.pending = None


def closing() -> None:
    """The command has finished: from now on a signal ends the process at once, without a traceback."""
    _state.hard = True


@contextmanager
def held():
    """Defer SIGINT and SIGTERM inside the block; one that came meanwhile is raised when the outermost block ends.

    Where the command line's handlers are not installed (envlights used as a library), Python's own SIGINT
    handler is swapped for the deferring one for the duration of the block, in the main thread only.
    """
    if not _main_thread():            # signals are handled in the main thread only: nothing to hold here
        yield
        return
    swapped = None
    if _state.depth == 0 and not _state.installed:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            swapped = signal.signal(signal.SIGINT, _handler)
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1
        if _state.depth == 0:
            if swapped is not None:
                signal.signal(signal.SIGINT, swapped)
            signum, _state.pending = _state.pending, None
            if signum is not None:
                _state.fired = signum if _state.installed else None
                raise Interrupted(signum)


def signal_pending() -> bool:
    """Whether a signal came during the current :func:`held` block (it will be raised when the block ends)."""
    return _state.pending is not None
