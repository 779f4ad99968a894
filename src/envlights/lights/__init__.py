"""Light sources from a map: the methods, their one table :data:`METHODS`, and :class:`LightSet`.

A light is a directional light (../shared/CONVENTIONS.md): a unit ``direction`` towards the light and an ``rgb``
that is the irradiance it gives a surface facing it (map pixel units x sr).

- :func:`progressive` -- the seed system's equal-power, progressive lights (Havran et al., EGSR 2005);
- :func:`accurate` -- weighted Lloyd relaxation on the sphere from four starts, powers fitted to the irradiance
  (a smooth, energy-exact correction), warm-startable frame to frame;
- :mod:`envlights.lights.baselines` -- ``iid``, ``halton-latlong``, ``median-cut``, ``variance-min``;
- :func:`angular_cuts` -- the light list of every normal from one progressive pool (:class:`CutSet`, GPU layout);
- :func:`strong_weak` -- shadow-mapped strong lights for the concentrated lighting, many weak ones for the rest;
- :func:`cluster_lights` -- lights closer than a radius merged (a sun's many samples into one).
"""
from ._fit import fit_powers, fitting_normals
from ._accurate import accurate
from ._assign import nearest
from ._cluster import check_radius, cluster_lights
from ._colour import balance_colour
from ._cuts import CutSet, angular_cuts, check_cut_options, cut_geometry, lut_lookup
from ._cuts_io import load_cuts
from ._lightset import FORMAT, LightSet
from ._mapint import map_irradiance
from ._methods import METHODS, generate_lights
from ._progressive import COLOURS, progressive
from ._split import SPREAD_DEG, split_map, split_threshold, strong_lights, strong_weak
from ._voronoi import lloyd_points, voronoi_cells

__all__ = ["fit_powers", "fitting_normals", "map_irradiance", "LightSet", "FORMAT", "METHODS", "generate_lights", "progressive", "accurate", "COLOURS",
           "balance_colour", "voronoi_cells", "lloyd_points", "nearest", "CutSet", "angular_cuts", "cut_geometry",
           "lut_lookup", "load_cuts", "cluster_lights", "strong_weak", "strong_lights", "split_map",
           "split_threshold", "SPREAD_DEG", "check_radius", "check_cut_options"]
