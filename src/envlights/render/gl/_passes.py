"""The shading pass of a frame (:class:`._renderer.Renderer` step 3 and 4): its programs, its framebuffers, its draws.

The pass, given the shadow atlas and the weak-light tables the renderer keeps up to date:

1. a **G-buffer** of the objects' points, normals and materials (near objects first);
2. the **base pass**: the map as background (:mod:`._background`) and the weak lights' table lookups, one
   screen-filling triangle; it writes each pixel's culling key as depth;
3. with angular cuts, the **cuts pass** (:mod:`._cutpass`), added without a depth test;
4. the **strong lights**, :data:`._shaders.CHUNK` (or :data:`._shaders.GPU_CHUNK`) lights a screen pass, added;
   the depth test against the key culls the pixels a chunk cannot light (:func:`._shaders.chunk_culling`).

The framebuffer is float32 RGBA: linear radiance and, in alpha, the object index + 1 (0: background), ``k x k``
samples a pixel with ``supersample = k``. The reflectance model is the one :mod:`._renderer` states.
"""
from __future__ import annotations

import time

import numpy as np

from ._shaders import BASE_FS, GBUFFER_FS, GBUFFER_VS, LIGHTS_FS, LIGHTS_VS, QUAD_VS, chunk_culling, source


def set_uniforms(prog, values: dict) -> None:
    """Set the uniforms of ``values`` that ``prog`` has (bytes written as arrays, other values as they are)."""
    for name, value in values.items():
        if name in prog:
            if isinstance(value, bytes):
                prog[name].write(value)
            else:
                prog[name].value = value


class FramePasses:
    """The programs and framebuffers of the shading pass (see the module doc).

    Parameters
    ----------
    ctx : moderngl.Context

    Attributes
    ----------
    colour : moderngl.Texture
        The frame, RGBA float32 (radiance, object index + 1), samples of :meth:`resize`'s size.
    gtex : list of moderngl.Texture
        The G-buffer: points, normals, materials (RGBA float32 each).
    fbo, gfbo : moderngl.Framebuffer
        The frame's and the G-buffer's framebuffers.
    """

    def __init__(self, ctx):
        self.ctx = ctx
        self.gbuffer_prog = ctx.program(vertex_shader=GBUFFER_VS, fragment_shader=GBUFFER_FS)
        self.base_prog = ctx.program(vertex_shader=QUAD_VS, fragment_shader=BASE_FS)
        self.lights_progs: dict = {}
        self.base_vao = ctx.vertex_array(self.base_prog, [])
        self.depth_sampler = None
        self.fbo = self.colour = self.depth = self.gfbo = self.key_depth = None
        self.gtex: list = []

    def resize(self, size) -> None:
        """Framebuffers of ``size = (width, height)`` samples (kept where they already have it)."""
        if self.colour is not None and self.colour.size == size:
            return
        for obj in (self.fbo, self.gfbo, self.colour, self.depth, self.key_depth, *self.gtex):
            if obj is not None:
                obj.release()
        from moderngl import NEAREST
        self.colour = self.ctx.texture(size, 4, dtype="f4")
        self.gtex = [self.ctx.texture(size, 4, dtype="f4") for _ in range(3)]
        for t in self.gtex:
            t.filter = (NEAREST, NEAREST)
        self.depth = self.ctx.depth_renderbuffer(size)
        self.key_depth = self.ctx.depth_renderbuffer(size)
        self.fbo = self.ctx.framebuffer(color_attachments=[self.colour], depth_attachment=self.key_depth)
        self.gfbo = self.ctx.framebuffer(color_attachments=self.gtex, depth_attachment=self.depth)

    def object_vao(self, vbo, ibo):
        """The G-buffer vertex array of one object: ``vbo`` of positions and normals (``3f 3f``), ``ibo`` u4."""
        return self.ctx.vertex_array(self.gbuffer_prog, [(vbo, "3f 3f", "in_pos", "in_normal")],
                                     index_buffer=ibo, index_element_size=4)

    def lights_program(self, glossy: bool, clusters: bool, soft: bool, chunk: int, unroll: bool):
        """The strong lights' program and vertex array (made once a ``(glossy, clusters, soft)``)."""
        soft = clusters and soft
        key = (glossy, clusters, soft)
        if key not in self.lights_progs:
            prog = self.ctx.program(vertex_shader=LIGHTS_VS,
                                    fragment_shader=source(LIGHTS_FS, glossy, chunk, unroll and not soft,
                                                           clusters, soft))   # unrolled soft taps: too big for llvmpipe
            self.lights_progs[key] = (prog, self.ctx.vertex_array(prog, []))
        return self.lights_progs[key]

    def draw(self, *, camera, view_proj, objects, vaos, env, weak, cuts, shadows, n_strong: int, ground: bool,
             bias, soft: bool, soft_texture, chunk: int, unroll: bool) -> float | None:
        """Draw the frame into :attr:`fbo` (see the module doc); returns the cuts pass's milliseconds (None
        without cuts).

        ``env`` is ``(texture, levels, (width, height), (top pole rows, bottom pole rows))`` of the map
        (:mod:`._background`); ``weak``, ``cuts`` and ``shadows`` the renderer's :class:`._weak.WeakTables`,
        :class:`._cutpass.CutLights` and :class:`._shadows.ShadowAtlas`; the first ``n_strong`` of the atlas's
        maps have lights; ``soft``: ``weak_shadows='soft'`` with ``soft_texture`` its shadow maps' disk tangents.
        """
        ctx, cam = self.ctx, camera
        env_texture, env_levels, env_size, env_poles = env
        w, h = self.colour.size
        eye = tuple(float(v) for v in cam.origin)
        # G-buffer
        self.gfbo.use()
        ctx.viewport = (0, 0, w, h)
        ctx.disable(ctx.BLEND | ctx.CULL_FACE)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        self.gfbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        set_uniforms(self.gbuffer_prog, {"view_proj": view_proj.T.astype("f4").tobytes(), "eye": eye})
        order = sorted(range(len(objects)), key=lambda k: not objects[k].bounded)   # near objects first
        for k in order:
            o = objects[k]
            set_uniforms(self.gbuffer_prog, {"albedo": tuple(float(a) for a in o.albedo),
                                             "specular": float(o.specular), "glossiness": float(o.glossiness),
                                             "object_id": float(k + 1)})
            vaos[k].render()
        # base pass: background and weak lights; writes the culling key as depth
        self.fbo.use()
        self.fbo.depth_mask = True
        ctx.viewport = (0, 0, w, h)
        ctx.depth_func = "1"
        for i, t in enumerate(self.gtex):
            t.use(location=2 + i)
        env_texture.use(location=0)
        if weak.texture is not None:
            weak.texture.use(location=5)
        right, up, forward = cam.basis()
        tan_x = float(np.tan(np.radians(cam.fov) / 2.0))
        exps = np.zeros(16, np.float32)
        exps[1:1 + len(weak.exponents)] = weak.exponents
        set_uniforms(self.base_prog, {
            "env": 0, "g_pos": 2, "g_normal": 3, "g_material": 4, "weak_table": 5,
            "cam_right": tuple(right), "cam_up": tuple(up), "cam_forward": tuple(forward), "eye": eye,
            "tan_half": (tan_x, tan_x * cam.height / cam.width), "size": (float(w), float(h)),
            "weak_layers": weak.layers, "weak_res": float(weak.res), "exponents": exps.tobytes(),
            "pole_top": env_poles[0], "pole_bottom": env_poles[1], "env_levels": env_levels,
            "env_size": env_size})
        self.base_vao.render(vertices=3)
        glossy = any(o.specular > 0 for o in objects)
        cuts_ms = None
        if cuts.count:              # added, no depth test (so no depth write: the base pass's key stays)
            t = time.perf_counter()
            cuts.draw(glossy, eye, ground, shadows=shadows, bias=bias)
            ctx.finish()
            cuts_ms = (time.perf_counter() - t) * 1e3
            ctx.enable(ctx.DEPTH_TEST)
        # strong lights, one chunk a pass, added; the depth test culls the pixels a chunk cannot light
        n = n_strong
        if n == 0:
            ctx.disable(ctx.DEPTH_TEST)
            return cuts_ms
        sh = shadows
        sh.texture.use(location=1)
        clusters = weak.cluster_count == n and n > 0
        prog, vao = self.lights_program(glossy, clusters, soft, chunk, unroll)
        if clusters:
            weak.clusters.use(location=6)
        if clusters and soft:
            if self.depth_sampler is None:
                from moderngl import NEAREST
                self.depth_sampler = ctx.sampler(repeat_x=False, repeat_y=False, filter=(NEAREST, NEAREST),
                                                 compare_func="")
            self.depth_sampler.texture = sh.texture
            self.depth_sampler.use(location=8)
            soft_texture.use(location=9)
        set_uniforms(prog, {
            "atlas": 1, "g_pos": 2, "g_normal": 3, "g_material": 4, "eye": eye, "clusters": 6, "n_total": n,
            "atlas_depth": 8, "soft_tan": 9,
            "exponents": exps.tobytes(), "glossy_groups": weak.cluster_groups - 1 if clusters else 0,
            "weak_res": float(weak.res),
            "grid": (float(sh.cols), float(sh.rows)), "bias": bias, "tile_size": float(sh.tile)})
        if "Chunk" in prog:
            prog["Chunk"].binding = 0
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.ONE, ctx.ONE
        ctx.blend_equation = ctx.FUNC_ADD
        self.fbo.depth_mask = False
        heights = sh.data[:, 3, 1]
        size = chunk
        radius = weak.cluster_radius if clusters else np.zeros(n)
        for k in range(-(-n // size)):
            part = heights[k * size:(k + 1) * size]
            func, depth = chunk_culling(part, float(radius[k * size:(k + 1) * size].max()))
            if "base" in prog:
                prog["base"].value = k * size
            ctx.depth_func = func
            prog["quad_depth"].value = depth
            if "n_chunk" in prog:
                prog["n_chunk"].value = len(part)
            sh.bind_chunk(k, 0, size)
            vao.render(vertices=3)
        self.fbo.depth_mask = True
        ctx.disable(ctx.BLEND | ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        if clusters and soft:
            self.depth_sampler.clear(location=8)
        return cuts_ms

    def read(self) -> np.ndarray:
        """The frame's samples, ``(height, width, 4)`` float32, row 0 at the top."""
        w, h = self.colour.size
        return np.frombuffer(self.fbo.read(components=4, dtype="f4"), np.float32).reshape(h, w, 4)[::-1]

    def release(self) -> None:
        """Free the GL objects of the pass."""
        progs = [x for pair in self.lights_progs.values() for x in pair]
        for obj in [*progs, self.base_vao, self.gbuffer_prog, self.base_prog,
                    self.fbo, self.gfbo, self.colour, self.depth, self.key_depth, *self.gtex]:
            if obj is not None:
                obj.release()
        if self.depth_sampler is not None:
            self.depth_sampler.release()
        self.depth_sampler = None
