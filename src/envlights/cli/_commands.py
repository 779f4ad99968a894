"""The commands' names, modules and one-line helps, without importing any command module.

``envlights --help`` lists every command with its help line from here; ``envlights CMD ...`` imports only the
module that registers CMD (:func:`envlights.cli.build_parser`), so a command's start-up does not pay for the other
commands' modules. Each module's ``add_parser`` takes its help line from :data:`HELP` (one text, one place).
"""
from __future__ import annotations

#: Every benchmark and its one-line help (``envlights --help`` and ``envlights bench --help`` list them all).
BENCHES = {
    "speed": "time the sampling on one core and print a table",
    "quality": "accuracy against the exact ground truth, per map and geometric mean",
    "motion": "how far light k moves when the map changes a little (exposure, noise, turn)",
    "render": "reference renders with Mitsuba 3 (needs envlights[reference]); --renderer gl: the real-time renderer",
    "video": "light streams on synthetic video: flicker, error, delay, motion, speed, memory",
    "batch": "batch throughput on 1 and 2 local Dask workers against plain processes (the ceiling), scheduler overhead",
    "cameras": "360 dual fish-eye and fish-eye frames against their lat-long: irradiance, seam, rotation, sun on the "
               "seam, rig, speed (issue 19's floors)",
    "serve": "the page of 'envlights serve' in headless Chromium beside the native renderer: fps, latency, 8 pages",
    "start": "start-up time of envlights --help and every CMD --help in a fresh process, wall and CPU (floor 0.3 s)",
}

#: Each command's module in ``envlights.cli``, in the order ``envlights --help`` lists the commands.
MODULES = {"sample": "sample", "cuts": "cuts", "video": "video", "calibrate": "calibrate", "export": "export",
           "batch": "batch", "bench": "bench", "render": "render", "composite": "render", "view": "view",
           "serve": "serve"}

#: Each command's one-line help.
HELP = {
    "sample": "make n lights from a map and write them as JSON",
    "cuts": "angular cuts: a light list per normal from one progressive pool",
    "video": "make n lights for every frame of an HDR video and write them as JSON Lines",
    "calibrate": "write a fish-eye camera's calibration file from its frames",
    "export": "write light sets as glTF, USD, Mitsuba, Blender or three.js lights",
    "batch": "many maps and videos to light sets (and exports) on a Dask cluster",
    "bench": f"benchmarks: {', '.join(BENCHES)} (default speed)",
    "render": "render meshes lit by a light set with shadows (OpenGL, headless)",
    "composite": "put synthetic objects into a photograph (differential rendering)",
    "view": "the renderer in a window: drag to orbit, scroll to zoom, L: light markers, Esc to quit",
    "serve": "serve a live page of an object lit by a video's lights (WebGL2, shadows)",
}


def command_of(argv) -> str | None:
    """The command ``argv`` names: its first word that is a command (the top-level options take no command name
    as a value), or None (``envlights --help``, no command, a misspelt one)."""
    return next((a for a in argv if a in MODULES), None)
