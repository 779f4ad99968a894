"""The real-time renderer (OpenGL 3.3 core via moderngl; headless EGL, Mesa llvmpipe where no GPU is).

- :class:`Renderer` -- objects lit by a light set: shadow maps per strong light, weak lights as tables, the map as
  background, linear HDR output (:mod:`._renderer` documents the reflectance model);
- :class:`SceneObject`, :func:`load_mesh` (trimesh: OBJ, PLY, glTF/GLB), :func:`builtin_scene` (the Mitsuba
  reference's scene as meshes), :func:`ground_plane`, :func:`sphere_object`;
- :func:`composite` -- differential rendering into a background plate (Debevec 1998);
- :func:`create_context`, :func:`gl_info` -- the GL context, and the one-line error where there is none.

Needs the extra ``envlights[gl]`` (moderngl, glcontext, trimesh) and a GL driver (``apt-get install libegl1
libgl1-mesa-dri`` on a machine without one).
"""
from ._background import lookup_bilinear
from ._composite import composite, differential
from ._cutpass import CutLights
from ._context import INSTALL_HINT, create_context, gl_info, is_software, shared_context
from ._follow import JsonlFollower, VideoFollower
from ._lightfiles import light_set_of, read_light_sets
from ._renderer import DEFAULT_BIAS, FrameTimes, Renderer, split_lights
from ._scene import (BUILTIN_SCENES, MESH_SUFFIXES, SceneObject, builtin_scene, ground_plane, load_mesh,
                     scene_bounds, sphere_object, uv_sphere)
from ._shaders import MAX_STRONG
from ._shadows import ShadowAtlas
from ._weak import WeakTables, oct_decode

__all__ = ["Renderer", "FrameTimes", "split_lights", "read_light_sets", "DEFAULT_BIAS", "SceneObject", "builtin_scene",
           "ground_plane", "sphere_object", "uv_sphere", "load_mesh", "scene_bounds", "BUILTIN_SCENES",
           "MESH_SUFFIXES", "composite", "differential", "create_context", "shared_context", "gl_info",
           "is_software", "INSTALL_HINT", "MAX_STRONG", "ShadowAtlas", "WeakTables", "oct_decode", "JsonlFollower",
           "VideoFollower", "light_set_of", "CutLights", "lookup_bilinear"]
