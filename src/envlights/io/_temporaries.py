"""Temporary files beside a target: the names the one output path (:mod:`._files`) writes to before a replace.

A temporary of ``NAME`` is ``.NAME.XXXXXXXX.tmp.EXT`` in the target's folder (:func:`tempfile.mkstemp`: unique, so
no two processes and no file of the user's ever share it; hidden; ending in the suffix of the name given, so
writers that choose the format by the name still work). Each is recorded (:mod:`._signals`) the moment it exists,
so an interrupt removes it.
"""
from __future__ import annotations

import os
import tempfile

from ._signals import held, register_temporary, unregister_temporary


def _temp_affixes(target: str, given: str) -> tuple[str, str]:
    """mkstemp's prefix and suffix for ``target``: short (so any legal name has a legal temporary), hidden, and
    ending in the suffix of the name the user gave (writers such as OpenCV choose the format by it)."""
    base = os.path.basename(target)
    ext = os.path.splitext(given)[1]
    if len(ext) > 16:
        ext = ""
    return f".{base[:24]}.", f".tmp{ext}"


def temporaries_of(path) -> list[str]:
    """The temporaries beside ``path`` by the names :func:`._files.atomic_path` gives them
    (``.NAME.XXXXXXXX.tmp.EXT``): a writer's file not yet put in place, or one a killed writer left; paths, in
    name order."""
    path = os.fspath(path)
    prefix, suffix = _temp_affixes(path, path)
    folder = os.path.dirname(path) or "."
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    return [os.path.join(folder, name) for name in sorted(names)
            if name.startswith(prefix) and name.endswith(suffix) and len(name) > len(prefix) + len(suffix)]


def remove_stale_temporaries(path) -> int:
    """Remove the temporaries that writers of ``path`` killed midway (SIGKILL, a lost worker) left beside it
    (:func:`temporaries_of`); returns how many. Only for a caller that knows no writer of ``path`` is still
    running."""
    removed = 0
    for name in temporaries_of(path):
        try:
            os.unlink(name)
            removed += 1
        except OSError:
            pass
    return removed


def remove_temporary(path: str) -> None:
    """Remove a temporary file (gone already: fine) and forget its name; an undeletable one stays recorded."""
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
    except OSError:
        return
    unregister_temporary(path)


def new_temporary(target: str, given: str | None = None) -> str:
    """A new, empty, unique file in ``target``'s folder; its name is recorded before any signal can intervene."""
    prefix, suffix = _temp_affixes(target, target if given is None else given)
    with held():
        fd, path = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=os.path.dirname(target))
        register_temporary(path)
        os.close(fd)
    return path
