"""JSON Schemas (draft 2020-12) of the files envlights writes, shipped with the package.

The formats themselves are specified in docs/formats.md; each schema says there what it cannot check (a unit
direction, the same lights in every line of a video). The names:

- ``lights`` -- a light set (``envlights.lights/1``: ``sample -o``, a batch's ``NAME.json``);
- ``lights-frame`` -- one line of a video's light sets (``video -o FILE.jsonl``, a batch's ``NAME.jsonl``);
- ``cuts`` -- the JSON form of angular cuts (``envlights.cuts/1``: ``cuts -o cuts.json``);
- ``calibration`` -- a camera calibration (``calibrate -o``, read by ``--calibration``);
- ``batch-manifest`` -- a batch's ``OUTDIR/envlights-batch.json`` (``envlights.batch/1``).

:func:`load` returns a schema as a dict (standard library only); :func:`validator` and :func:`validate_file` need
``jsonschema`` (the ``test`` extra), which resolves the schemas' references to each other.

Examples
--------
>>> from envlights import schemas
>>> schemas.load("lights")["properties"]["format"]
{'const': 'envlights.lights/1'}
>>> sorted(schemas.NAMES)
['batch-manifest', 'calibration', 'cuts', 'lights', 'lights-frame']
"""
from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from ..errors import EnvlightsError

#: Every schema's name (its file is ``NAME.schema.json`` in this package).
NAMES = ("lights", "lights-frame", "cuts", "calibration", "batch-manifest")

__all__ = ["NAMES", "load", "validator", "validate", "validate_file", "schema_for"]


def load(name: str) -> dict:
    """The JSON Schema ``name`` (one of :data:`NAMES`) as a dict."""
    if name not in NAMES:
        raise EnvlightsError(f"{name}: no such schema (expected one of {', '.join(NAMES)})")
    return json.loads(resources.files(__name__).joinpath(f"{name}.schema.json").read_text(encoding="utf-8"))


def _registry():
    from referencing import Registry, Resource

    return Registry().with_resources((s["$id"], Resource.from_contents(s)) for s in map(load, NAMES))


def validator(name: str):
    """A ``jsonschema`` validator of schema ``name``, its references to the other schemas resolved."""
    try:
        from jsonschema import Draft202012Validator
    except ImportError:
        raise EnvlightsError("validating needs jsonschema: pip install 'envlights[test]' (or jsonschema)") from None
    schema = load(name)
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema, registry=_registry())


def validate(obj, name: str, where: str = "object") -> None:
    """Raise :class:`~envlights.errors.EnvlightsError` (one line: ``where``, the path in the object, the reason)
    unless ``obj`` is valid against schema ``name``."""
    errors = sorted(validator(name).iter_errors(obj), key=lambda e: list(e.absolute_path))
    if errors:
        e = errors[0]
        at = "/".join(str(p) for p in e.absolute_path) or "(top)"
        text = " ".join(str(e.message).split())
        if len(text) > 160:                    # the message quotes the whole instance: name the rule instead
            rule = "/".join(str(p) for p in e.absolute_schema_path)
            text = f"not valid under the schema's rule {rule}"
        raise EnvlightsError(f"{where}: {at}: {text} (schema {name}; {len(errors)} error(s))")


def schema_for(path) -> str:
    """The schema of a file by what it is: ``.jsonl`` lines, else the JSON's ``format`` key, else calibration."""
    path = Path(path)
    if path.suffix.lower() == ".jsonl":
        return "lights-frame"
    obj = json.loads(path.read_text(encoding="utf-8"))
    fmt = obj.get("format") if isinstance(obj, dict) else None
    return {"envlights.lights/1": "lights", "envlights.cuts/1": "cuts",
            "envlights.batch/1": "batch-manifest"}.get(fmt, "calibration")


def validate_file(path, name: str | None = None) -> int:
    """Validate a file that envlights wrote against its schema (``name``, default :func:`schema_for`); returns the
    number of objects checked. A JSON Lines file is checked line by line, and across its lines for what one line's
    schema cannot say: the same number of lights in every line and increasing frame numbers."""
    path = Path(path)
    name = name or schema_for(path)
    if name != "lights-frame":
        try:
            obj = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise EnvlightsError(f"{path}: not a JSON file ({exc})") from None
        validate(obj, name, str(path))
        return 1
    count, lights, frame = 0, None, None
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except ValueError as exc:
            raise EnvlightsError(f"{path}: line {k}: not JSON ({exc})") from None
        validate(obj, name, f"{path}: line {k}")
        if lights is not None and len(obj["lights"]) != lights:
            raise EnvlightsError(f"{path}: line {k}: {len(obj['lights'])} lights, the lines before {lights}")
        if frame is not None and obj["frame"] <= frame:
            raise EnvlightsError(f"{path}: line {k}: frame {obj['frame']} after frame {frame}")
        lights, frame, count = len(obj["lights"]), obj["frame"], count + 1
    return count
