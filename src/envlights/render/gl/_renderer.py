"""The real-time renderer: synthetic objects lit by hundreds of shadowed directional lights, on OpenGL 3.3.

One code path for a GPU and for Mesa's llvmpipe (headless EGL, :mod:`._context`). A frame is

1. the **shadow pass** (:class:`._shadows.ShadowAtlas`): one orthographic depth map per strong light, all in one
   instanced draw, redrawn only for the lights that moved or when the geometry moved;
2. the **weak-light tables** (:class:`._weak.WeakTables`), rebuilt when the weak lights change;
3. the **shading pass** (:class:`._passes.FramePasses`): the map as background (bilinear in the pixel's ray direction, seamless at the lat-long
   seam and the poles, trilinear where a pixel spans several texels: :mod:`._background`), then every object, each fragment looping over the strong lights (hardware PCF
   lookup of the light's shadow map) and adding the weak lights' table lookups;
4. with angular cuts set (:meth:`Renderer.set_cuts`), the **cuts pass** (:mod:`._cutpass`): each fragment loops
   over the (unshadowed) lights of its normal's cut.

Reflectance (the lobes of :mod:`envlights.metrics` and :meth:`envlights.LightSet.glossy`): outgoing radiance

    L_o = albedo / pi * sum_i V_i max(0, n . d_i) rgb_i
          + specular * (s + 1) / (2 pi) * sum_i V_i [n . d_i > 0] max(0, r . d_i)^s rgb_i

with ``d_i`` the direction towards light i, ``rgb_i`` its irradiance on a facing surface, ``V_i`` its shadow-map
visibility (1 for weak lights), ``r`` the mirror direction of the view about the normal and ``s`` the object's
glossiness. The glossy term is the normalised Phong lobe ``(s + 1) / (2 pi) cos^s`` of the metrics (its integral
over the hemisphere around ``r`` is 1), so a constant map ``L`` gives ``albedo L + specular L`` on an open surface.

Output is linear HDR radiance in a float32 framebuffer (map pixel units), read back as ``(height, width, 3)``;
``supersample = k`` renders ``k x k`` samples per pixel and averages them (a box filter, as the Mitsuba reference).
"""
from __future__ import annotations

import time

import numpy as np

from ...errors import EnvlightsError
from .._camera import Camera, _camera
from ._context import is_software, shared_context
from ._background import MAX_LEVELS, pole_values, pyramid, stacked
from ._cutpass import CutLights
from ._frame import FrameTimes, _view_proj, own_radius, split_lights
from ._scene import SceneObject, scene_bounds
from ._passes import FramePasses
from ._shaders import CHUNK, GPU_CHUNK, MAX_STRONG
from ._shadows import ShadowAtlas
from ._weak import WeakTables, shadow_groups

#: Default slope-scaled shadow bias ``(constant, slope)`` in shadow-map texels (see :mod:`._shadows`).
DEFAULT_BIAS = (1.0, 1.0)


class Renderer:
    """Renders a list of :class:`SceneObject` under a map and a light set.

    Parameters
    ----------
    objects : list of SceneObject
        The scene (e.g. :func:`builtin_scene` or :func:`load_mesh` results), world coordinates.
    camera : Camera, optional
        CONVENTIONS.md camera (horizontal fov); default :class:`Camera()`.
    shadow_size : int
        Texels per shadow-map side (default 128).
    bias : (float, float)
        Slope-scaled shadow bias ``(constant, slope)`` in shadow-map texels.
    supersample : int
        Samples per pixel side (1: one sample at the pixel centre).
    weak_res : int
        Texels per side of the weak lights' tables.
    unroll : bool, optional
        Shading passes of :data:`CHUNK` lights with the per-light code unrolled (the fast form on llvmpipe), or of
        :data:`GPU_CHUNK` lights in a loop (GPUs). Default: unrolled on a software renderer.
    weak_shadows : {'nearest', 'soft', 'none'}
        'soft': the weak lights are grouped (:func:`._weak.shadow_groups`, ``soft_groups`` groups) and each group
        gets a shadow map of its own (no light of its own: rgb 0); every weak light shares the shadow of its
        nearest strong light or group, softened as an area light of the cluster's angular spread (PCSS, see
        :data:`._shaders.SOFT_GLSL`) -- no hard borders of the clusters on the ground; each strong light's own
        light casts the shadow of the disk of its solid angle (:attr:`LightSet.solid_angle`; a sun's penumbra,
        wider with the distance from the occluder; hard where the set has no solid angles);
        'nearest' (default, the fast form): each weak light shares the shadow of its nearest strong light (its diffuse part;
        see :mod:`._weak`), and so does each cut light (:meth:`set_cuts`); 'none': weak and cut lights are
        unshadowed.
    soft_groups : int
        With ``weak_shadows='soft'``: shadow maps for the weak lights' groups (default 128).
    chunk : int, optional
        Lights a shading pass (default as ``unroll`` says; 1 = one pass per light, the brute-force baseline).
    ctx : moderngl.Context, optional
        Default: one shared headless EGL context.

    Examples
    --------
    Needs a GL device (tests/test_gl.py runs the same on llvmpipe):

    .. code-block:: python

        from envlights.render.gl import Renderer, builtin_scene
        r = Renderer(builtin_scene("spheres"))
        r.set_envmap(env); r.set_lights(lights, strong=72)
        image = r.render()          # (120, 160, 3) float32 linear radiance
    """

    def __init__(self, objects, camera: Camera | None = None, *, shadow_size: int = 128, bias=DEFAULT_BIAS,
                 supersample: int = 1, weak_res: int = 32, unroll: bool | None = None, chunk: int | None = None,
                 weak_shadows: str = "nearest", soft_groups: int = 128, ctx=None):
        self.ctx = shared_context() if ctx is None else ctx
        if weak_shadows not in ("nearest", "soft", "none"):
            raise EnvlightsError(f"weak_shadows must be 'nearest', 'soft' or 'none', got {weak_shadows!r}")
        if isinstance(soft_groups, bool) or int(soft_groups) != soft_groups or not 0 <= soft_groups <= MAX_STRONG:
            raise EnvlightsError(f"soft_groups must be an integer in [0, {MAX_STRONG}], got {soft_groups!r}")
        self.weak_shadows = weak_shadows
        self.soft_groups = int(soft_groups)
        self._groups = np.zeros((0, 3))
        self.soft_texture = None
        self.unroll = is_software(self.ctx) if unroll is None else bool(unroll)
        self.chunk = (CHUNK if self.unroll else GPU_CHUNK) if chunk is None else int(chunk)
        if not 1 <= self.chunk <= GPU_CHUNK:
            raise EnvlightsError(f"lights a pass must be in [1, {GPU_CHUNK}], got {chunk!r}")
        if isinstance(supersample, bool) or int(supersample) != supersample or not 1 <= supersample <= 8:
            raise EnvlightsError(f"supersample must be an integer in [1, 8], got {supersample!r}")
        self.supersample = int(supersample)
        self.bias = tuple(float(b) for b in bias)
        ctx = self.ctx
        self.passes = FramePasses(ctx)
        self.shadows = ShadowAtlas(ctx, shadow_size)
        self.weak = WeakTables(ctx, weak_res)
        self.cuts = CutLights(ctx)
        self.env_texture = None
        self._env_levels = 0
        self._env_size = (1, 1)
        self._env_poles = (b"", b"")
        self.objects: list[SceneObject] = []
        self.vaos: list = []
        self.times = FrameTimes()
        self._strong_dirs = np.zeros((0, 3))
        self._strong_rgb = np.zeros((0, 3))
        self._weak_lights = (np.zeros((0, 3)), np.zeros((0, 3)))
        self._strong_all = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
        self._strong_own = np.zeros(0)     # each shadow map's own light's disk radius (rad; soft shadows)
        self.ids = self.samples = None
        self.times_cuts = 0.0
        self.set_objects(objects)
        self.set_camera(camera)

    # the shading pass's GL objects, as attributes of the renderer (the frame's textures: ``colour``, ``gtex``)
    fbo = property(lambda self: self.passes.fbo)
    gfbo = property(lambda self: self.passes.gfbo)
    colour = property(lambda self: self.passes.colour)
    depth = property(lambda self: self.passes.depth)
    key_depth = property(lambda self: self.passes.key_depth)
    gtex = property(lambda self: self.passes.gtex)
    gbuffer_prog = property(lambda self: self.passes.gbuffer_prog)
    base_prog = property(lambda self: self.passes.base_prog)
    base_vao = property(lambda self: self.passes.base_vao)
    depth_sampler = property(lambda self: self.passes.depth_sampler)

    # ------------------------------------------------------------------------------------------ scene
    def set_objects(self, objects) -> None:
        """Replace the geometry (every shadow map is redrawn on the next frame)."""
        objects = list(objects)
        if not all(isinstance(o, SceneObject) for o in objects):
            raise EnvlightsError("the scene must be a list of SceneObject")
        for vao in self.vaos:
            vao.release()
        self.objects = objects
        self.vaos = []
        for o in objects:
            data = np.hstack([o.vertices, o.normals]).astype("f4")
            vbo, ibo = self.ctx.buffer(data.tobytes()), self.ctx.buffer(o.faces.astype("u4").tobytes())
            self.vaos.append(self.passes.object_vao(vbo, ibo))
        self.bounds = scene_bounds(objects) if objects else (np.zeros(3), 1.0)
        low = min((float(o.vertices[:, 1].min()) for o in objects if o.bounded), default=np.inf)
        floors = [k for k, o in enumerate(objects) if not o.bounded and np.all(o.normals[:, 1] > 0.999)
                  and float(o.vertices[:, 1].max()) <= low + 1e-6]
        self._ground = bool(floors)
        self.shadows.set_geometry(objects, self.bounds, floor=floors[0] if floors else None)
        self.weak.set_exponents([o.glossiness for o in objects if o.specular > 0])
        self._weak_dirty = True
        self._shadows_dirty = True

    def set_camera(self, camera: Camera | None = None) -> None:
        cam = _camera(camera)
        self.camera = cam
        size = (cam.width * self.supersample, cam.height * self.supersample)
        self.passes.resize(size)
        origin = np.asarray(cam.origin, np.float64)
        pts = np.concatenate([o.vertices for o in self.objects]) if self.objects else np.zeros((1, 3))
        dist = np.linalg.norm(pts - origin, axis=1)
        far = float(dist.max()) * 1.01 + 1e-3
        c, r = self.bounds
        near = float(np.clip(np.linalg.norm(c - origin) - r, far * 1e-5, None)) * 0.5
        self.view_proj = _view_proj(cam, near, far)

    def set_envmap(self, envmap) -> None:
        """The map shown as background (its lat-long form, float32; filtered as :mod:`._background` says); None:
        black."""
        rgb = (np.zeros((2, 2, 3), np.float32) if envmap is None
               else np.ascontiguousarray(np.asarray(envmap.to_latlong().rgb, dtype=np.float32)))
        h, w = rgb.shape[:2]
        limit = int(self.ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
        if max(h, w) > limit:
            raise EnvlightsError(f"the map is {w} x {h}, over this GL's texture limit of {limit}")
        levels = pyramid(rgb)
        image = stacked(levels)
        if max(image.shape[:2]) > limit:
            levels, image = levels[:1], rgb
        size = (image.shape[1], image.shape[0])
        if self.env_texture is None or self.env_texture.size != size:
            if self.env_texture is not None:
                self.env_texture.release()
            from moderngl import NEAREST
            self.env_texture = self.ctx.texture(size, 3, dtype="f4")
            self.env_texture.filter = (NEAREST, NEAREST)
        self.env_texture.write(image.tobytes())    # row 0 = the map's top row (texelFetch by row index)
        self._env_levels = len(levels)
        self._env_size = (w, h)
        top, bottom = pole_values(levels)
        self._env_poles = tuple(np.vstack([p, np.zeros((MAX_LEVELS - len(p), 3), np.float32)]).tobytes()
                                for p in (top, bottom))

    def set_lights(self, lightset, strong: int | None = None) -> None:
        """Strong lights get shadow maps (redrawn for those that moved), weak ones go into the tables.

        ``strong``: the first ``strong`` lights are strong; default see :func:`split_lights`.
        """
        dirs = np.asarray(lightset.directions, np.float64).reshape(-1, 3)
        rgb = np.asarray(lightset.rgb, np.float64).reshape(-1, 3)
        if not (np.all(np.isfinite(dirs)) and np.all(np.isfinite(rgb))):
            raise EnvlightsError("the light set has non-finite directions or rgb values")
        norms = np.linalg.norm(dirs, axis=1)
        if np.any(norms == 0):
            raise EnvlightsError("the light set has a zero direction")
        dirs = dirs / norms[:, None]
        s_idx, w_idx = split_lights(lightset, strong)
        if len(s_idx) > MAX_STRONG:
            raise EnvlightsError(f"{len(s_idx)} strong lights: at most {MAX_STRONG} get shadow maps "
                                 f"(use --strong to make the rest weak)")
        # sorted by height, so that each pass's lights span a narrow band of elevations (see chunk_culling)
        s_idx = s_idx[np.argsort(-dirs[s_idx, 1], kind="stable")]
        self._strong_all = (dirs[s_idx], rgb[s_idx], own_radius(lightset, s_idx))
        self._weak_lights = (dirs[w_idx], rgb[w_idx])
        self._weak_dirty = True

    def set_cuts(self, cuts) -> None:
        """Angular cuts (:class:`envlights.lights.CutSet`, e.g. :func:`~envlights.lights.angular_cuts` or
        :func:`~envlights.lights.load_cuts`): each fragment adds the lights of its normal's cut (:mod:`._cutpass`),
        on top of the strong and weak lights of :meth:`set_lights`, each sharing its nearest strong light's shadow
        (``weak_shadows='nearest'``; unshadowed without strong lights or with 'none'). None: no cuts.

        The cut lists carry the map's energy in their caps: give strong lights beside them only when the cuts were
        made from what the strong lights leave (``envlights render --cuts auto --strong K``).
        """
        self.cuts.update(cuts)

    @property
    def groups(self) -> np.ndarray:
        """Directions of the weak lights' group shadow maps of the last frame (``weak_shadows='soft'``), ``(g, 3)``."""
        return self._groups if self.weak_shadows == "soft" else np.zeros((0, 3))

    # ------------------------------------------------------------------------------------------ frame
    def render(self, read: bool = True, force_shadows: bool = False):
        """Draw one frame; returns the linear radiance ``(height, width, 3)`` float32 (None with ``read=False``).

        :attr:`times` holds the milliseconds of each pass; :attr:`ids` the object index + 1 of every sample
        (0: background), ``(height * k, width * k)``.
        """
        if self.env_texture is None:
            raise EnvlightsError("no environment map set (Renderer.set_envmap)")
        ctx = self.ctx
        times = FrameTimes()
        t0 = time.perf_counter()
        d, c, own = self._strong_all
        if self._ground:            # below the horizon: hidden by the floor from everything above it (exact)
            d, c, own = d[d[:, 1] > 0], c[d[:, 1] > 0], own[d[:, 1] > 0]
        if self.weak_shadows == "soft":
            if self._weak_dirty:
                wd, wc = self._weak_lights
                if self._ground:
                    wd, wc = wd[wd[:, 1] > 0], wc[wd[:, 1] > 0]
                self._groups = shadow_groups(wd, wc, min(self.soft_groups, MAX_STRONG - len(d)))
            if len(self._groups):   # shadow casters of the weak lights' groups, no light of their own
                d = np.vstack([d, self._groups])
                c = np.vstack([c, np.zeros((len(self._groups), 3))])
                own = np.concatenate([own, np.zeros(len(self._groups))])
                order = np.argsort(-d[:, 1], kind="stable")
                d, c, own = d[order], c[order], own[order]
        self._strong_dirs, self._strong_rgb = d, c
        if not np.array_equal(own, self._strong_own):
            self._strong_own, self._weak_dirty = own, True
        drawn = self.shadows.update(self._strong_dirs, self._strong_rgb,
                                    force=force_shadows or self._shadows_dirty)
        self._shadows_dirty = False
        ctx.finish()
        t1 = time.perf_counter()
        if self._weak_dirty:
            d, c = self._weak_lights
            if self._ground:        # an unbounded floor hides the lower hemisphere from everything above it
                d, c = d[d[:, 1] > 0], c[d[:, 1] > 0]
            strong = self._strong_dirs if self.weak_shadows != "none" else None
            self.weak.update(d, c, strong=strong)
            if self.weak_shadows == "soft":
                self._upload_soft()
            self._weak_dirty = False
            ctx.finish()
        self.cuts.prepare(self._strong_dirs if self.weak_shadows != "none" else None)   # uploads if changed
        t2 = time.perf_counter()
        cuts_ms = self.passes.draw(
            camera=self.camera, view_proj=self.view_proj, objects=self.objects, vaos=self.vaos,
            env=(self.env_texture, self._env_levels, self._env_size, self._env_poles), weak=self.weak,
            cuts=self.cuts, shadows=self.shadows, n_strong=len(self._strong_dirs), ground=self._ground,
            bias=self.bias, soft=self.weak_shadows == "soft", soft_texture=self.soft_texture, chunk=self.chunk,
            unroll=self.unroll)
        if cuts_ms is not None:
            self.times_cuts = cuts_ms
        ctx.finish()
        t3 = time.perf_counter()
        times.shadow, times.weak, times.shading = (t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3
        times.shadow_maps_drawn = drawn
        if self.cuts.count:
            times.extra["cuts_ms"] = self.times_cuts        # part of the shading time
        out = None
        if read:
            out = self.read()
            times.readback = (time.perf_counter() - t3) * 1e3
        self.times = times
        return out

    def _upload_soft(self) -> None:
        """One RG32F texel per shadow map: ``tan`` of its cluster's disk radius (0 without weak lights) and of its
        own light's disk, the cap of the light's solid angle (:func:`._frame.own_radius`; a uniform disk's
        penumbra, at most 60 degrees)."""
        tan = np.zeros((max(len(self._strong_dirs), 1), 2), np.float32)
        if self.weak.cluster_count == len(self._strong_dirs):
            tan[:len(self.weak.cluster_tan), 0] = self.weak.cluster_tan
        if len(self._strong_own) == len(self._strong_dirs):
            tan[:len(self._strong_own), 1] = np.tan(np.minimum(self._strong_own, np.radians(60.0)))
        if self.soft_texture is None or self.soft_texture.width != len(tan):
            if self.soft_texture is not None:
                self.soft_texture.release()
            from moderngl import NEAREST
            self.soft_texture = self.ctx.texture((len(tan), 1), 2, dtype="f4")
            self.soft_texture.filter = (NEAREST, NEAREST)
        self.soft_texture.write(tan.tobytes())

    def read(self) -> np.ndarray:
        """Read the last frame back: ``(height, width, 3)`` float32, row 0 at the top, box-filtered samples."""
        raw = self.passes.read()
        h, w = raw.shape[:2]
        self.ids = np.rint(raw[..., 3]).astype(np.int32)
        rgb = raw[..., :3]
        self.samples = np.ascontiguousarray(rgb)
        k = self.supersample
        if k > 1:
            rgb = rgb.reshape(h // k, k, w // k, k, 3).mean(axis=(1, 3))
        return np.ascontiguousarray(rgb, dtype=np.float32)

    def coverage(self, objects=None) -> np.ndarray:
        """Fraction of each pixel's samples that show one of ``objects`` (indices; default: any object),
        ``(height, width)`` float32, for the last frame read."""
        if self.ids is None:
            raise EnvlightsError("no frame read yet")
        hit = self.ids > 0 if objects is None else np.isin(self.ids, np.asarray(list(objects)) + 1)
        k = self.supersample
        h, w = hit.shape
        return hit.reshape(h // k, k, w // k, k).mean(axis=(1, 3)).astype(np.float32)

    def release(self) -> None:
        """Free the GL objects (the context stays)."""
        self.shadows.release()
        self.weak.release()
        self.cuts.release()
        for obj in [*self.vaos, self.env_texture, self.soft_texture]:
            if obj is not None:
                obj.release()
        self.passes.release()
        self.vaos = []
        self.soft_texture = None

