"""Benchmarks: every figure the README states is printed by one of these, never asserted by a timed test.

- :func:`speed` -- ``envlights bench speed``: the sampling timed on one core, and (:func:`big_maps`) 8192 x 4096
  and 16384 x 8192 maps to lights, reading included, time and peak memory;
- :func:`quality` -- ``envlights bench quality``: accuracy against the exact ground truth of :mod:`envlights.metrics`,
  and each method's error ratio to the strongest baseline of its kind (:func:`baseline_ratios`);
- :func:`motion` -- ``envlights bench motion``: how far light k moves when the map changes a little;
- :func:`video_bench` -- ``envlights bench video``: flicker, error, delay, light motion, speed and memory of light
  streams on synthetic video;
- :func:`lights_quality`, :func:`lights_speed` -- the rows of angular cuts, strong + weak lights and clustering
  that ``bench quality`` and ``bench speed`` print after their own;
- :func:`batch_throughput` -- ``envlights bench batch``: maps a second on 1 and 2 local Dask workers, the
  scheduler's overhead per task;
- :func:`cameras_bench` -- ``envlights bench cameras``: dual fish-eye and fish-eye frames against their lat-long
  (irradiance, seam, lens rotation, a sun on the seam, speed);
- ``envlights bench render`` runs :func:`envlights.render.bench_render` (Mitsuba 3 references);
  ``--renderer gl``: :func:`gl_speed`, :func:`gl_baseline` and :func:`gl_accuracy` (the real-time renderer,
  :mod:`envlights.render.gl`).
"""
from ._batch import batch_throughput, format_batch, make_maps
from ._bigmaps import BIG_CASES, big_map, big_maps, format_big
from ._cameras import cameras_bench, format_cameras
from ._common import default_maps, machine, parse_method, resized
from ._gl import (SPEED_COUNTS, SPEED_SIZES, format_gl_accuracy, format_gl_speed, gl_accuracy, gl_baseline,
                  gl_cuts_speed, gl_floors, gl_speed, load_average, upper_hemisphere, gl_weak_shadows,
                  format_gl_weak_shadows, ground_edges, ground_mask)
from ._pictures import demo_specks, exposure_clipping, format_exposure_clipping, silhouette_specks, speck_counts
from ._motion import CORRESPONDENCE, MOTION_METHODS, changes, format_motion, light_moves, motion
from ._lights import (accurate_steps, format_accurate_steps, format_accurate_vs_variance_min, format_lights,
                      lights_quality, lights_speed)
from ._plot import plot_quality
from ._quality import (BASELINE_OF, IID_SEEDS, QUALITY_METHODS, baseline_ratios, format_quality, format_ratios,
                       format_targets, quality)
from ._lasting import format_lasting, lasting_bench, lasting_floors, lasting_table
from ._serve import format_serve, serve_bench
from ._speed import format_speed, speed
from ._video import SEQUENCES as VIDEO_SEQUENCES, video_bench
from ._video import format_floors as format_video_floors, format_speed as format_video_speed
from ._video import format_table as format_video_table

__all__ = ["lasting_bench", "lasting_table", "lasting_floors", "format_lasting", "serve_bench", "format_serve", "speed", "format_speed", "quality", "format_quality", "format_targets", "format_ratios", "baseline_ratios",
           "parse_method", "BASELINE_OF", "QUALITY_METHODS", "IID_SEEDS", "plot_quality", "default_maps", "machine",
           "resized", "motion", "format_motion", "changes", "light_moves", "MOTION_METHODS", "CORRESPONDENCE",
           "big_maps", "big_map", "format_big", "BIG_CASES", "video_bench", "VIDEO_SEQUENCES", "format_video_floors", "format_video_speed",
           "format_video_table",
           "lights_quality", "lights_speed", "format_lights", "format_accurate_vs_variance_min", "accurate_steps",
           "format_accurate_steps", "batch_throughput", "format_batch", "make_maps", "gl_speed", "gl_accuracy",
           "gl_baseline", "format_gl_speed", "format_gl_accuracy", "gl_floors", "load_average", "gl_cuts_speed",
           "upper_hemisphere", "SPEED_SIZES", "SPEED_COUNTS", "cameras_bench", "format_cameras",
           "gl_weak_shadows", "format_gl_weak_shadows", "ground_edges", "ground_mask",
           "exposure_clipping", "format_exposure_clipping",
           "silhouette_specks", "demo_specks", "speck_counts"]
