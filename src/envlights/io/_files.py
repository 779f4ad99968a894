"""The one output path: every file envlights writes is checked first, then written whole or not at all.

:class:`OutputPlan` takes all the outputs of one command (and its inputs) and checks them before any work starts:
a name that is not empty and not too long, a folder that exists and takes a new file, a regular file or a new name
(never a device, FIFO, socket or directory), never one of the command's inputs (the same file by
:func:`os.path.samefile`, also through symbolic or hard links), never two outputs naming one file. While the plan is
active (``with plan:``) every writer that goes through :func:`atomic_path` writes to a unique temporary file in the
target's folder (:func:`tempfile.mkstemp`, so no two processes and no file of the user's ever share it); when the
block ends without an error each temporary is flushed to disk (``fsync``) and all of them are put in place by
:func:`os.replace`, one after another with SIGINT/SIGTERM held (should one replacement fail, those already made
are undone); when the block raises, or the process is interrupted, every temporary is removed and no target is
touched.

A symbolic link as an output is followed: the file it points to is replaced and the link stays. A replaced file
keeps its permission bits; a new one gets ``0o666`` less the umask.
"""
from __future__ import annotations

import contextvars
import errno
import os
from pathlib import Path
import stat
import tempfile
from contextlib import contextmanager

from ..errors import EnvlightsError
from ._signals import held, is_temporary, register_temporary, signal_pending, unregister_temporary

_active: contextvars.ContextVar = contextvars.ContextVar("envlights_output_plan", default=None)

_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory"))


def _short(name: str, limit: int = 80) -> str:
    """A file name as messages show it: long names cut in the middle."""
    return name if len(name) <= limit else f"{name[:40]}...{name[-24:]}"


def _kind(mode: int) -> str | None:
    for test, what in _KINDS:
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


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


def _name_max(folder: str) -> tuple[int, int]:
    try:
        return os.pathconf(folder, "PC_NAME_MAX"), os.pathconf(folder, "PC_PATH_MAX")
    except (OSError, ValueError):
        return 255, 4096


def _temp_affixes(target: str, given: str) -> tuple[str, str]:
    """mkstemp's prefix and suffix for ``target``: short (so any legal name has a legal temporary), hidden, and
    ending in the suffix of the name the user gave (writers such as OpenCV choose the format by it)."""
    base = os.path.basename(target)
    ext = os.path.splitext(given)[1]
    if len(ext) > 16:
        ext = ""
    return f".{base[:24]}.", f".tmp{ext}"


def remove_stale_temporaries(path) -> int:
    """Remove the temporaries that writers of ``path`` killed midway (SIGKILL, a lost worker) left beside it, by the
    names :func:`atomic_path` gives them (``.NAME.XXXXXXXX.tmp.EXT``); returns how many. Only for a caller that
    knows no writer of ``path`` is still running."""
    path = os.fspath(path)
    prefix, suffix = _temp_affixes(path, path)
    folder = os.path.dirname(path) or "."
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    removed = 0
    for name in names:
        if name.startswith(prefix) and name.endswith(suffix) and len(name) > len(prefix) + len(suffix):
            try:
                os.unlink(os.path.join(folder, name))
                removed += 1
            except OSError:
                pass
    return removed


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
    except OSError:
        return
    unregister_temporary(path)


def _new_temporary(target: str, given: str | None = None) -> str:
    """A new, empty, unique file in ``target``'s folder; its name is recorded before any signal can intervene."""
    prefix, suffix = _temp_affixes(target, target if given is None else given)
    with held():
        fd, path = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=os.path.dirname(target))
        register_temporary(path)
        os.close(fd)
    return path


class _Output:
    """One output: the option that named it (or the name itself), the name as given, the absolute path written
    (symbolic links followed), its stat before the command (None: a new name) and its temporary file."""

    __slots__ = ("label", "given", "target", "existing", "temp")

    def __init__(self, label: str, given: str, target: str, existing):
        self.label, self.given, self.target, self.existing, self.temp = label, given, target, existing, None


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
        self._outputs: list[_Output] = []
        self._token = None
        for label, path in outputs.items():
            if path is not None:
                self._outputs.append(self._check(label, os.fspath(path), (suffixes or {}).get(label)))
        self._check_distinct()

    # ------------------------------------------------------------------------------------------------ checks
    def _check(self, label: str, given: str, suffixes) -> _Output:
        if given == "":
            raise EnvlightsError(f"{label}: the file name is empty")
        name = _short(given)
        if "\0" in given:
            raise EnvlightsError(f"{name}: a file name cannot hold a NUL character")
        folder = os.path.dirname(os.path.abspath(given)) or os.sep
        probe = folder
        while not os.path.isdir(probe) and os.path.dirname(probe) != probe:
            probe = os.path.dirname(probe)
        name_max, path_max = _name_max(probe)
        parts = [p for p in os.fsencode(given).split(b"/") if p]
        longest = max((len(p) for p in parts), default=0)
        if longest > name_max:
            raise EnvlightsError(f"{name}: file name too long ({longest} bytes in one name; at most {name_max} here)")
        if len(os.fsencode(os.path.abspath(given))) >= path_max:
            raise EnvlightsError(f"{name}: path too long (at most {path_max - 1} bytes here)")
        try:
            target = os.path.realpath(given)
            existing = os.stat(target)
        except FileNotFoundError:
            existing = None
        except OSError as exc:
            if exc.errno == errno.ENOTDIR:
                raise EnvlightsError(f"{name}: a part of the path is not a folder") from None
            if exc.errno == errno.ELOOP:
                raise EnvlightsError(f"{name}: too many levels of symbolic links") from None
            raise EnvlightsError(f"{name}: cannot look at the file ({exc.strerror or exc})") from None
        if existing is None and given.endswith(os.sep):
            raise EnvlightsError(f"{name}: names a folder, not a file")
        if existing is not None:
            kind = _kind(existing.st_mode)
            if kind == "a directory":
                raise EnvlightsError(f"{name}: is a directory, not a file")
            if kind is not None:
                raise EnvlightsError(f"{name}: is {kind}, not a regular file; envlights writes only regular files "
                                     "or new names")
        parent = os.path.dirname(target)
        if not os.path.isdir(parent):
            raise EnvlightsError(f"{name}: the folder {_short(parent)} does not exist")
        if existing is not None:
            for in_label, in_path in self._inputs.items():
                try:
                    same = os.path.samefile(target, in_path)
                except OSError:
                    continue
                if same:
                    what = "" if in_label == in_path else f" ({in_label})"
                    raise EnvlightsError(f"{name}: is also an input of this command{what}; refusing to overwrite it")
        if suffixes is not None:
            ext = os.path.splitext(given)[1].lower()
            if ext not in suffixes:
                raise EnvlightsError(f"{name}: unsupported file type '{ext or '(none)'}' for {label} (expected "
                                     f"{', '.join(sorted(suffixes))})")
        try:                                  # the folder takes a new file (permissions, read-only, quota, ...)
            with held():
                _remove(_new_temporary(target, given))
        except OSError as exc:
            raise EnvlightsError(f"{name}: cannot write in the folder {_short(parent)} "
                                 f"({exc.strerror or exc})") from None
        return _Output(label, given, target, existing)

    def _check_distinct(self) -> None:
        seen = {}
        for out in self._outputs:
            key = (out.existing.st_dev, out.existing.st_ino) if out.existing is not None else out.target
            if key in seen:
                first = seen[key]
                raise EnvlightsError(f"{_short(out.given)}: names the same file as {first.label} "
                                     f"({_short(first.given)}); each output needs a file of its own")
            seen[key] = out

    # ------------------------------------------------------------------------------------------------ writing
    def _find(self, path) -> _Output | None:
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
                _remove(out.temp)
            out.temp = _new_temporary(out.target, out.given)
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
                    _remove(out.temp)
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
            raise EnvlightsError(f"{_short(out.given)}: cannot write the file ({exc.strerror or exc})") from None
        except BaseException:
            self.abort()
            raise
        with held():
            if signal_pending():              # interrupted before anything was replaced: replace nothing
                self.abort()
                return                        # held() raises Interrupted on the way out
            self._replace_all(written)

    @staticmethod
    def _finish(out: _Output, mask: int) -> None:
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

    def _replace_all(self, written: list[_Output]) -> None:
        done = []                             # (output, backup of the file it replaced, or None)
        try:
            for out in written:
                backup = None
                if os.path.exists(out.target):
                    backup = _new_temporary(out.target)
                    try:                      # a second name for the old file, to undo a half-done set
                        os.unlink(backup)
                        os.link(out.target, backup)
                    except OSError:
                        _remove(backup)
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
                    _remove(backup)
            self.abort()
            raise EnvlightsError(f"{_short(out.given)}: cannot write the file ({exc.strerror or exc}); "
                                 "no output was changed") from None
        for _, backup in done:
            if backup is not None:
                _remove(backup)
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
            raise EnvlightsError(f"{_short(text)}: cannot write the file ({exc.strerror or exc})") from None
        return
    with OutputPlan({text: text}) as own:
        tmp = own.temporary(text)
        try:
            yield Path(tmp)
        except OSError as exc:
            raise EnvlightsError(f"{_short(text)}: cannot write the file ({exc.strerror or exc})") from None


def check_outputs(outputs, inputs=(), suffixes=None) -> None:
    """Check outputs as :class:`OutputPlan` does, writing nothing (for a command that plans later)."""
    OutputPlan(outputs, inputs, suffixes)
