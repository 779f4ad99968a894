"""The names and defaults the parsers show, without importing the library (``envlights --help`` loads no numpy).

Each value here is the library's own constant, written out so that building the parser costs nothing:
``tests/test_cli_start.py`` checks every one against the constant it copies (``SOURCES`` names them), so a
change in the library that is not made here fails there. Commands import the library itself inside their run
functions, where it is used.
"""
from __future__ import annotations

#: envlights.lights.METHODS (its keys, in order)
METHODS = ("accurate", "progressive", "iid", "halton-latlong", "median-cut", "variance-min")
#: envlights.lights.COLOURS
COLOURS = ("simple", "integration")
#: envlights.sampling.DOMAINS, envlights.sampling.SEQUENCES
DOMAINS = ("auto", "sphere", "hemisphere")
SEQUENCES = ("halton", "sobol", "bluenoise")
#: envlights.maps.PROJECTIONS
PROJECTIONS = ("latlong", "fisheye", "angular", "dual-fisheye")
#: envlights.maps.LENS_MODELS (its keys, in order)
LENS_MODELS = ("equidistant", "equisolid", "opencv", "double-sphere")
#: defaults of envlights.lights.angular_cuts (envlights.lights._cuts)
CUTS, LUT_SIZE, MARGIN_DEG, PER_CUT, POOL, RINGS = 128, 64, 1.0, 64, 5000, 8
#: envlights.temporal: the stream's methods, default method, filters, stable key lights
STREAM_METHODS = METHODS + ("stable", "steady")
DEFAULT_METHOD = "steady"
FILTERS = ("none", "fir", "iir", "one-euro", "kalman")
STABLE_KEYS = 0
#: envlights.video: what a bad frame does, transfer functions, primaries (keys)
ON_ERROR = ("skip", "stop")
TRANSFERS = ("pq", "hlg", "hlg-display", "srgb", "bt709", "bt1886", "gamma22", "linear")
PRIMARIES = ("bt2020", "bt709", "p3", "dci-p3", "smpte170m", "bt470bg", "smpte240m")
#: envlights.export: formats, their suffixes, the animated ones
EXPORT_SUFFIXES = {"gltf": (".gltf", ".glb"), "usd": (".usda", ".usd", ".usdc"), "mitsuba": (".xml", ".py"),
                   "blender": (".py", ".blend"), "threejs": (".js", ".mjs", ".json")}
EXPORT_FORMATS = tuple(EXPORT_SUFFIXES)
ANIMATED = ("gltf", "usd", "blender")
#: envlights.bench: the methods of bench quality and bench motion
QUALITY_METHODS = ("progressive", "accurate", "iid", "halton-latlong", "median-cut", "variance-min")
MOTION_METHODS = ("progressive", "accurate", "halton-latlong", "iid", "median-cut", "variance-min")
#: envlights.bench._video.SEQUENCES (bench video's synthetic sequences)
VIDEO_SEQUENCES = ("static", "turn", "turn-fisheye", "moving-light", "lamp", "cross-fade")
#: envlights.batch.DEFAULT_CHUNK
DEFAULT_CHUNK = 64

#: Where each name above comes from: ``name -> (module, attribute)``; a dict's keys are compared.
SOURCES = {
    "METHODS": ("envlights.lights", "METHODS"), "COLOURS": ("envlights.lights", "COLOURS"),
    "DOMAINS": ("envlights.sampling", "DOMAINS"), "SEQUENCES": ("envlights.sampling", "SEQUENCES"),
    "PROJECTIONS": ("envlights.maps", "PROJECTIONS"),
    "LENS_MODELS": ("envlights.maps", "LENS_MODELS"),
    "CUTS": ("envlights.lights._cuts", "CUTS"), "LUT_SIZE": ("envlights.lights._cuts", "LUT_SIZE"),
    "MARGIN_DEG": ("envlights.lights._cuts", "MARGIN_DEG"), "PER_CUT": ("envlights.lights._cuts", "PER_CUT"),
    "POOL": ("envlights.lights._cuts", "POOL"), "RINGS": ("envlights.lights._cuts", "RINGS"),
    "STREAM_METHODS": ("envlights.temporal", "STREAM_METHODS"),
    "DEFAULT_METHOD": ("envlights.temporal", "DEFAULT_METHOD"), "FILTERS": ("envlights.temporal", "FILTERS"),
    "STABLE_KEYS": ("envlights.temporal", "STABLE_KEYS"),
    "ON_ERROR": ("envlights.video", "ON_ERROR"), "TRANSFERS": ("envlights.video", "TRANSFERS"),
    "PRIMARIES": ("envlights.video", "PRIMARIES"),
    "EXPORT_SUFFIXES": ("envlights.export", "SUFFIXES"), "EXPORT_FORMATS": ("envlights.export", "FORMATS"),
    "ANIMATED": ("envlights.export", "ANIMATED"),
    "QUALITY_METHODS": ("envlights.bench", "QUALITY_METHODS"), "MOTION_METHODS": ("envlights.bench", "MOTION_METHODS"),
    "VIDEO_SEQUENCES": ("envlights.bench._video", "SEQUENCES"),
    "DEFAULT_CHUNK": ("envlights.batch", "DEFAULT_CHUNK"),
}
