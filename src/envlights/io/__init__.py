"""Files in and out: HDR images (OpenEXR, Radiance, PFM), JSON and JSON Lines, and the one output path.

The bottom layer of envlights with :mod:`envlights.sphere`. Pixel values read are linear radiance, float32
``(H, W, 3)`` RGB, row 0 at the top; negative, NaN and infinite values are clamped to 0 with a counted warning
(../shared/CONVENTIONS.md). Every file envlights writes goes through :func:`atomic_path`, inside an
:class:`OutputPlan` that checks all of a command's outputs first and writes them all or none; :mod:`._signals`
ends a command on SIGINT/SIGTERM without leaving a temporary file.

Every name is imported on first use, so that the program can install its signal handlers
(:mod:`envlights.io._signals`) before anything heavy loads.
"""
#: Public names and the private module each lives in (imported on first use: ``import envlights.io._signals``,
#: the first thing the program does, then costs nothing more).
_WHERE = {"read_hdr": "_hdr", "write_exr": "_hdr", "write_hdr": "_hdr", "clamp_invalid": "_hdr", "FORMATS": "_hdr",
          "atomic_path": "_files", "OutputPlan": "_files", "check_outputs": "_files", "active_plan": "_files", "remove_stale_temporaries": "_temporaries",
          "temporaries_of": "_temporaries", "stat_regular": "_json",
          "read_json": "_json", "write_json": "_json", "read_jsonl": "_json", "write_jsonl": "_json",
          "Interrupted": "_signals", "held": "_signals", "closing": "_signals", "install_handlers": "_signals",
          "is_program": "_signals", "remove_temporaries": "_signals", "restore_handlers": "_signals"}

__all__ = ["read_hdr", "write_exr", "write_hdr", "clamp_invalid", "FORMATS", "atomic_path", "OutputPlan",
           "check_outputs", "active_plan", "remove_stale_temporaries", "temporaries_of", "stat_regular", "Interrupted", "held", "closing",
           "install_handlers", "is_program", "remove_temporaries", "restore_handlers", "read_json", "write_json", "read_jsonl",
           "write_jsonl"]


def __getattr__(name):
    if name in _WHERE:
        import importlib

        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
