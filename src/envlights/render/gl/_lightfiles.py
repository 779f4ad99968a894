"""Light-set files for the renderer: a light-set JSON or JSON Lines file read whole (:func:`read_light_sets`)."""
from __future__ import annotations

from ...errors import EnvlightsError


def read_light_sets(path) -> list:
    """The light sets of a light-set JSON (one) or JSON Lines file (one a frame), as :class:`~envlights.LightSet`,
    with their per-light ``"strong": true/false`` keys (CONVENTIONS.md): :attr:`LightSet.strong` where the light set
    type keeps them, else ``extra['strong']``.

    Raises
    ------
    EnvlightsError
        ``<path>: <what is wrong>`` for a missing, unreadable or malformed file.
    """
    from pathlib import Path

    from ...io import read_json, read_jsonl

    p = Path(path)
    if not p.exists():
        raise EnvlightsError(f"{path}: no such file")
    objs = read_jsonl(p) if p.suffix.lower() == ".jsonl" else [read_json(p)]
    if not objs:
        raise EnvlightsError(f"{path}: no light sets in the file")
    return [light_set_of(obj, f"{path} (set {k})" if len(objs) > 1 else str(path)) for k, obj in enumerate(objs)]


def light_set_of(obj, label: str):
    """One light set of CONVENTIONS.md (a parsed JSON value) as a :class:`~envlights.LightSet` with its per-light
    ``"strong"`` flags (see :func:`read_light_sets`); ``label`` names it in errors."""
    from ...lights import LightSet

    ls = LightSet.from_dict(obj, label)
    lights = obj.get("lights") if isinstance(obj, dict) else None
    if getattr(ls, "strong", None) is None and lights and \
            all(isinstance(item, dict) and "strong" in item for item in lights):
        ls.extra["strong"] = [bool(item["strong"]) for item in sorted(lights, key=lambda i: i.get("index", 0))]
    return ls
