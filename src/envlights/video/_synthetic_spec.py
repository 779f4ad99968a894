"""``synthetic:NAME[?key=value&...]``: the spec of a synthetic source, parsed to a :class:`SyntheticSource`."""
from __future__ import annotations

from urllib.parse import parse_qsl

from ..errors import EnvlightsError
from ._changes import CHANGE_SCENES
from ._synthetic import SyntheticSource


def parse_synthetic(spec: str, **defaults) -> SyntheticSource:
    """``synthetic:NAME[?key=value&...]`` to a :class:`SyntheticSource` (query values as numbers where they parse).

    ``defaults`` (from the command line: ``projection``, ``fps``, fish-eye options) apply where the query does not
    set the same key.
    """
    body = spec.split(":", 1)[1] if spec.startswith("synthetic:") else spec
    scene, _, query = body.partition("?")
    options = dict(defaults)
    for key, value in parse_qsl(query, keep_blank_values=True, strict_parsing=False):
        key = key.replace("-", "_")
        if key == "lens":
            key = "model"
        options[key] = _number(value)
    if "size" in options and isinstance(options["size"], str) and "x" in options["size"]:
        w, _, h = options.pop("size").partition("x")
        options["width"], options["height"] = _number(w), _number(h)
    try:
        if scene in CHANGE_SCENES:                 # the lasting changes (sun-crossing, hand-held, ...)
            from ._changes import ChangeSource

            return ChangeSource(scene, **options)
        return SyntheticSource(scene, **options)
    except TypeError as exc:
        raise EnvlightsError(f"synthetic:{scene}: {str(exc).split('() ')[-1]}") from None


def _number(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
