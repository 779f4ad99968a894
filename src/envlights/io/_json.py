"""JSON and JSON Lines files: read whole or refused with one line, written whole or not at all.

Light sets are written as the JSON objects of ../shared/CONVENTIONS.md (one object a file, or one a line for a
video); :class:`envlights.lights.LightSet` turns them into arrays and back.
"""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path

from ..errors import EnvlightsError
from ._files import atomic_path


def stat_regular(path, what: str, missing_ok: bool = False):
    """``os.stat`` of a file to read, which must be a regular file: a folder, FIFO, device or socket (opening a
    FIFO would block), or an unreadable path, is refused with one line; a missing file too, or ``None`` with
    ``missing_ok``."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if missing_ok:
            return None
        raise EnvlightsError(f"{path}: no such file") from None
    except OSError as exc:
        raise EnvlightsError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise EnvlightsError(f"{path}: is a directory, not {what}")
    if not stat.S_ISREG(st.st_mode):
        raise EnvlightsError(f"{path}: not a regular file (a device, FIFO or socket), not {what}")
    return st


def _read_text(path: Path, what: str) -> str:
    """The text of a regular file; anything else (missing, a folder, a FIFO or device, unreadable) is refused."""
    stat_regular(path, what)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise EnvlightsError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise EnvlightsError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None


def _dumps(path, obj, indent=None) -> str:
    try:
        return json.dumps(obj, indent=indent, allow_nan=False)
    except ValueError:
        raise EnvlightsError(f"{path}: refusing to write NaN or infinite numbers (they are not JSON); "
                             "nothing written") from None
    except TypeError as exc:
        raise EnvlightsError(f"{path}: cannot write the value as JSON ({exc})") from None


def read_json(path: str | os.PathLike):
    """The JSON value in ``path``; a missing, unreadable or invalid file raises a one-line :class:`EnvlightsError`."""
    path = Path(path)
    text = _read_text(path, "a JSON file")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise EnvlightsError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise EnvlightsError(f"{path}: not valid JSON (nested too deeply)") from None


def write_json(path: str | os.PathLike, obj, indent: int | None = 1) -> None:
    """Write ``obj`` as JSON through :func:`~envlights.io.atomic_path` (whole or not at all; NaN refused)."""
    text = _dumps(path, obj, indent) + "\n"
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)


def read_jsonl(path: str | os.PathLike) -> list:
    """The JSON values of a JSON Lines file, one a non-empty line."""
    path = Path(path)
    lines = _read_text(path, "a JSON Lines file").splitlines()
    out = []
    for k, line in enumerate(lines, 1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise EnvlightsError(f"{path}: line {k} is not valid JSON ({exc})") from None
            except RecursionError:
                raise EnvlightsError(f"{path}: line {k} is not valid JSON (nested too deeply)") from None
    return out


def write_jsonl(path: str | os.PathLike, objects) -> None:
    """Write an iterable of JSON values, one a line, whole or not at all (NaN refused)."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            for obj in objects:
                f.write(_dumps(path, obj) + "\n")
