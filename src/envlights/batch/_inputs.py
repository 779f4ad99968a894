"""The inputs of a batch run: maps and videos, their output names, checksums and the chunks of a video."""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import EnvlightsError
from ..io import FORMATS

#: Suffixes of the video files a batch reads as videos (through PyAV).
VIDEO_SUFFIXES = (".mp4", ".mov", ".mkv", ".avi", ".webm", ".m4v", ".mxf", ".ts", ".y4m")


@dataclass
class Input:
    """One input of a batch: a map (one task) or a video (one task per chunk of frames).

    Attributes
    ----------
    spec : str
        The path (or ``synthetic:...`` spec) as given.
    kind : {'map', 'video'}
    name : str
        The stem of its outputs in the output folder (unique in the run).
    checksum : str
        sha256 of what it reads (a map's bytes; a folder's file names and bytes; a spec's text).
    length : int or None
        Frames of a video.
    error : str or None
        Why it cannot be run (reported as a failure, the others go on).
    """

    spec: str
    kind: str
    name: str = ""
    checksum: str = ""
    length: int | None = None
    error: str | None = None
    chunks: list = field(default_factory=list)


def kind_of(spec: str) -> str:
    """'map' for an HDR image file, 'video' for a folder of frames, a glob, a video file or ``synthetic:``."""
    path = Path(spec)
    if spec.startswith("synthetic:") or path.is_dir() or set("*?[") & set(spec):
        return "video"
    if path.suffix.lower() in VIDEO_SUFFIXES:
        return "video"
    return "map"


def file_sha256(path, h=None) -> str:
    """sha256 of a file's bytes (read in 1 MiB blocks)."""
    h = h or hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def checksum(spec: str, kind: str) -> str:
    """What a rerun compares: the input's content (for frames: every name and byte, in order)."""
    if spec.startswith("synthetic:"):
        return "spec:" + hashlib.sha256(spec.encode()).hexdigest()
    if kind == "video" and not Path(spec).is_file():
        from ..video import list_frames

        h = hashlib.sha256()
        for p in list_frames(spec):
            h.update(p.name.encode() + b"\0")
            file_sha256(p, h)
        return h.hexdigest()
    return file_sha256(spec)


def _stem(spec: str) -> str:
    if spec.startswith("synthetic:"):
        return re.sub(r"[^A-Za-z0-9._-]+", "-", spec[len("synthetic:"):]).strip("-") or "synthetic"
    path = Path(spec)
    name = path.name if path.is_dir() else path.stem
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-") or "input"


def unique_names(specs) -> list[str]:
    """Output stems, one per input, in input order: the file's stem, ``-2``, ``-3`` ... where stems repeat."""
    seen, out = {}, []
    for spec in specs:
        stem = _stem(spec)
        count = seen.get(stem, 0) + 1
        seen[stem] = count
        out.append(stem if count == 1 else f"{stem}-{count}")
    return out


def scan(specs) -> list[Input]:
    """The batch's inputs, each with its kind, name, checksum and (videos) length; unreadable ones keep an error."""
    items = []
    for spec, name in zip(specs, unique_names(specs)):
        spec = str(spec)
        item = Input(spec, kind_of(spec), name)
        try:
            if not spec.startswith("synthetic:") and not Path(spec).exists() and not set("*?[") & set(spec):
                raise EnvlightsError(f"{spec}: no such file or folder")
            if item.kind == "map" and Path(spec).suffix.lower() not in FORMATS:
                raise EnvlightsError(f"{spec}: not a map ({', '.join(FORMATS)}) or a video "
                                     f"({', '.join(VIDEO_SUFFIXES)}, a folder of frames, synthetic:NAME)")
            item.checksum = checksum(spec, item.kind)
        except EnvlightsError as exc:
            item.error = str(exc)
        except OSError as exc:
            item.error = f"{spec}: cannot read ({exc.strerror or exc})"
        items.append(item)
    return items


def chunks(length: int, size: int, pre: int, post: int) -> list[tuple[int, int, int, int]]:
    """Chunks of a video of ``length`` frames: ``(start, stop, read_from, read_to)`` for each ``size`` frames,
    read with ``pre`` frames before and ``post`` after (the temporal filter's reach), clipped to the video."""
    out = []
    for start in range(0, length, size):
        stop = min(start + size, length)
        out.append((start, stop, max(0, start - pre), min(length, stop + post)))
    return out
