"""The checks of the one output path: every output of a command looked at before any work starts.

An output is a name that is not empty and not too long, in a folder that exists and takes a new file, a regular
file or a new name (never a device, FIFO, socket or directory), never one of the command's inputs (the same file by
:func:`os.path.samefile`, also through symbolic or hard links); no two outputs name one file. A symbolic link as an
output is followed (the file it points to is what gets replaced). :class:`._files.OutputPlan` runs these checks.
"""
from __future__ import annotations

import errno
import os
import stat

from ..errors import EnvlightsError
from ._signals import held
from ._temporaries import new_temporary, remove_temporary

_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory"))


def short_name(name: str, limit: int = 80) -> str:
    """A file name as messages show it: long names cut in the middle."""
    return name if len(name) <= limit else f"{name[:40]}...{name[-24:]}"


def _kind(mode: int) -> str | None:
    for test, what in _KINDS:
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def _name_max(folder: str) -> tuple[int, int]:
    try:
        return os.pathconf(folder, "PC_NAME_MAX"), os.pathconf(folder, "PC_PATH_MAX")
    except (OSError, ValueError):
        return 255, 4096


class Output:
    """One output: the option that named it (or the name itself), the name as given, the absolute path written
    (symbolic links followed), its stat before the command (None: a new name) and its temporary file."""

    __slots__ = ("label", "given", "target", "existing", "temp")

    def __init__(self, label: str, given: str, target: str, existing):
        self.label, self.given, self.target, self.existing, self.temp = label, given, target, existing, None


def check_output(label: str, given: str, suffixes, inputs: dict) -> Output:
    """One output checked (see the module doc): its :class:`Output`, or the one-line :class:`EnvlightsError`
    naming what is wrong. ``inputs``: label to path of the command's inputs; ``suffixes``: those accepted, or None."""
    if given == "":
        raise EnvlightsError(f"{label}: the file name is empty")
    name = short_name(given)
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
        raise EnvlightsError(f"{name}: the folder {short_name(parent)} does not exist")
    if existing is not None:
        for in_label, in_path in inputs.items():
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
            remove_temporary(new_temporary(target, given))
    except OSError as exc:
        raise EnvlightsError(f"{name}: cannot write in the folder {short_name(parent)} "
                             f"({exc.strerror or exc})") from None
    return Output(label, given, target, existing)


def check_distinct(outputs) -> None:
    """Refuse two outputs that name one file (the same inode, or the same new path)."""
    seen = {}
    for out in outputs:
        key = (out.existing.st_dev, out.existing.st_ino) if out.existing is not None else out.target
        if key in seen:
            first = seen[key]
            raise EnvlightsError(f"{short_name(out.given)}: names the same file as {first.label} "
                                 f"({short_name(first.given)}); each output needs a file of its own")
        seen[key] = out
