"""The one output path: every file envlights writes is checked first, then written whole or not at all.

:class:`OutputPlan` takes all the outputs of one command (and its inputs) and checks them before any work starts
(:mod:`._checks`): a name that is not empty and not too long, a folder that exists and takes a new file, a regular
file or a new name (never a device, FIFO, socket or directory), never one of the command's inputs (the same file
by :func:`os.path.samefile`, also through symbolic or hard links), never two outputs naming one file. While the
plan is active (``with plan:``) every writer that goes through :func:`atomic_path` writes to a unique temporary
file in the target's folder (:mod:`._temporaries`: :func:`tempfile.mkstemp`, so no two processes and no file of
the user's ever share it); when the block ends without an error each temporary is flushed to disk (``fsync``) and
all of them are put in place by :func:`os.replace`, one after another with SIGINT/SIGTERM held (should one
replacement fail, those already made are undone); when the block raises, or the process is interrupted, every
temporary is removed and no target is touched.

A symbolic link as an output is followed: the file it points to is replaced and the link stays. A replaced file
keeps its permission bits; a new one gets ``0o666`` less the umask.
"""
from __future__ import annotations

import contextvars
import os
from pathlib import Path
import stat
from contextlib import contextmanager

from ..errors import EnvlightsError
from ._checks import Output, check_distinct, check_output, short_name
from ._signals import held, is_temporary, signal_pending, unregister_temporary
from ._temporaries import new_temporary, remove_temporary

_active: contextvars.ContextVar = contextvars.ContextVar("envlights_output_plan", default=None)

def _umask() -> int:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class OutputPlan:
    """All the files one command writes: checked together before any work, then written all or none.

    Parameters
    ----------
    outputs : mapping of label to path, or iterable of paths
        The command's outputs, by the option that named them (``{"-o": "lights.json", "--plot": None}``); ``None``
        means the option was not given. Labels appear in messages.
    inputs : mapping of label to path, or iterable of paths
        The command's inputs; an output that is the same file as one of them is refused.
    suffixes : mapping of label to iterable of str, optional
        For outputs whose format goes by the file name, the suffixes accepted (lower case, with the dot).

    Raises
    ------
    EnvlightsError
        One line naming the first output that cannot be written and why.

    Examples
    --------
    What ``envlights sample`` does (tests/test_hardening.py checks every part of it):

    .. code-block:: python

        with OutputPlan({"-o": "lights.json", "--plot": "lights.png"}, inputs={"map": "city.exr"}):
            lights = generate_lights(env, 64)      # the work, after every check
            lights.save("lights.json")             # written to temporaries ...
            plot_lights(env, lights, "lights.png")
        # ... and both put in place here, or neither if anything above raised
    """

    def __init__(self, outputs, inputs=(), suffixes=None):
        outputs = dict(outputs) if hasattr(outputs, "items") else {os.fspath(p): p for p in outputs if p is not None}
        inputs = dict(inputs) if hasattr(inputs, "items") else {os.fspath(p): p for p in inputs if p is not None}
        self._inputs = {label: os.fspath(p) for label, p in inputs.items() if p is not None}
        self._outputs: list[Output] = []
        self._token = None
        for label, path in outputs.items():
            if path is not None:
                self._outputs.append(check_output(label, os.fspath(path), (suffixes or {}).get(label),
                                                  self._inputs))
        check_distinct(self._outputs)

    # ------------------------------------------------------------------------------------------------ writing
    def _find(self, path) -> Output | None:
        path = os.fspath(path)
        target = os.path.realpath(path)
        for out in self._outputs:
            if out.given == path or out.target == target:
                return out
        return None

    def covers(self, path) -> bool:
        """Whether ``path`` is one of the plan's outputs."""
        return self._find(path) is not None

    def temporary(self, path) -> str:
        """The temporary file the writer of output ``path`` writes to (a new one each call: the last one counts)."""
        out = self._find(path)
        if out is None:
            raise RuntimeError(f"{path}: not among the outputs this command declared")
        with held():
            if out.temp is not None:
                remove_temporary(out.temp)
            out.temp = new_temporary(out.target, out.given)
        return out.temp

    def __enter__(self) -> "OutputPlan":
        self._token = _active.set(self)
        return self

    def __exit__(self, exc_type, exc, tb):
        _active.reset(self._token)
        if exc_type is None:
            self.commit()
        else:
            self.abort()
        return False

    def abort(self) -> None:
        """Remove every temporary file; no output is touched."""
        with held():
            for out in self._outputs:
                if out.temp is not None:
                    remove_temporary(out.temp)
                    out.temp = None

    def commit(self) -> None:
        """Put every written output in place: flushed to disk, then replaced one after another, signals held."""
        written = [out for out in self._outputs if out.temp is not None]
        missing = [out.given for out in self._outputs if out.temp is None]
        try:
            if missing:
                raise RuntimeError(f"outputs declared but never written: {', '.join(missing)}")
            mask = _umask()
            for out in written:
                self._finish(out, mask)
        except OSError as exc:
            self.abort()
            raise EnvlightsError(f"{short_name(out.given)}: cannot write the file ({exc.strerror or exc})") from None
        except BaseException:
            self.abort()
            raise
        with held():
            if signal_pending():              # interrupted before anything was replaced: replace nothing
                self.abort()
                return                        # held() raises Interrupted on the way out
            self._replace_all(written)

    @staticmethod
    def _finish(out: Output, mask: int) -> None:
        fd = os.open(out.temp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        if out.existing is not None:
            os.chmod(out.temp, stat.S_IMODE(out.existing.st_mode))
            if os.geteuid() == 0 and (out.existing.st_uid, out.existing.st_gid) != (0, 0):
                try:
                    os.chown(out.temp, out.existing.st_uid, out.existing.st_gid)
                except OSError:
                    pass
        else:
            os.chmod(out.temp, 0o666 & ~mask)

    def _replace_all(self, written: list[Output]) -> None:
        done = []                             # (output, backup of the file it replaced, or None)
        try:
            for out in written:
                backup = None
                if os.path.exists(out.target):
                    backup = new_temporary(out.target)
                    try:                      # a second name for the old file, to undo a half-done set
                        os.unlink(backup)
                        os.link(out.target, backup)
                    except OSError:
                        remove_temporary(backup)
                        backup = None
                os.replace(out.temp, out.target)
                unregister_temporary(out.temp)
                out.temp = None
                done.append((out, backup))
        except OSError as exc:
            for prev, backup in reversed(done):
                try:
                    if backup is not None:
                        os.replace(backup, prev.target)
                        unregister_temporary(backup)
                    else:
                        os.unlink(prev.target)
                except OSError:
                    pass
            for _, backup in done:
                if backup is not None:
                    remove_temporary(backup)
            self.abort()
            raise EnvlightsError(f"{short_name(out.given)}: cannot write the file ({exc.strerror or exc}); "
                                 "no output was changed") from None
        for _, backup in done:
            if backup is not None:
                remove_temporary(backup)
        for folder in {os.path.dirname(out.target) for out in written}:
            try:
                fd = os.open(folder, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            except OSError:
                pass


def active_plan() -> OutputPlan | None:
    """The :class:`OutputPlan` of the running command, if any."""
    return _active.get()


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield the temporary path (a :class:`pathlib.Path`) a writer writes ``path`` to; the file is put in place whole or not at all.

    Inside an active :class:`OutputPlan` that declared ``path``, the temporary belongs to the plan and is put in
    place with the plan's other outputs when it ends. Elsewhere ``path`` is checked as a plan of its own (a regular
    file or a new name in an existing, writable folder) and replaced when the block ends without an error. A
    path that already is one of these temporaries is yielded as it is. The temporary ends in ``path``'s suffix,
    so writers that choose the format by the name still work. An OS error becomes a one-line
    :class:`EnvlightsError`.
    """
    text = os.fspath(path)
    if is_temporary(os.path.abspath(text)):
        yield Path(text)
        return
    plan = _active.get()
    if plan is not None:
        if not plan.covers(text):
            raise RuntimeError(f"{text}: not among the outputs this command declared")
        tmp = plan.temporary(text)
        try:
            yield Path(tmp)
        except OSError as exc:
            raise EnvlightsError(f"{short_name(text)}: cannot write the file ({exc.strerror or exc})") from None
        return
    with OutputPlan({text: text}) as own:
        tmp = own.temporary(text)
        try:
            yield Path(tmp)
        except OSError as exc:
            raise EnvlightsError(f"{short_name(text)}: cannot write the file ({exc.strerror or exc})") from None


def check_outputs(outputs, inputs=(), suffixes=None) -> None:
    """Check outputs as :class:`OutputPlan` does, writing nothing (for a command that plans later)."""
    OutputPlan(outputs, inputs, suffixes)
