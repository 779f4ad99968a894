"""The angular cuts' pass: each fragment loops over the lights of its normal's cut (Havran et al. 2005).

:func:`envlights.lights.angular_cuts` gives every surface normal a short light list -- the first ``m`` lights of
one progressive pool inside a cap that covers the hemisphere of every normal the cut serves -- and a look-up
table over the equal-area octahedral square (Clarberg 2008, :func:`envlights.sphere.sphere_to_square`) of the cut
serving each normal. Here the table and the lists live in three textures (OpenGL 3.3, no SSBO):

- ``lut``: ``R x R`` RGBA32F, texel ``(j, i)`` = ``(offset, count, cut, 0)`` of the cut in the table's row i,
  column j (offsets and counts are exact in float32 below 2^24);
- ``cut_lights``: RGBA32F, :data:`ROW` lights a row, two texels a light: ``(direction, 0)``, ``(rgb, 0)``; light
  i at texels ``(2 (i % ROW), i // ROW)`` and the next one;

and one full-screen pass (added to the frame, blend ONE, ONE) where each geometry fragment encodes its normal with
the same equal-area map as the table, fetches its cut with ``texelFetch`` (nearest texel, as
:func:`envlights.lights.lut_lookup`) and loops over the cut's lights:

    L_o += albedo / pi * sum_{i in cut(n)} max(0, n . d_i) rgb_i
           + specular * (s + 1) / (2 pi) * sum_{i in cut(n)} [n . d_i > 0] max(0, r . d_i)^s rgb_i

the reflectance of :mod:`._renderer` with ``V_i = 1``: **cut lights are unshadowed** (like weak lights with
``weak_shadows='none'``). The glossy sum uses n's cut too: the lobe's lights must have ``n . d > 0``, i.e. lie in
n's hemisphere, which the cut covers. With an unbounded floor under the scene the lights below the horizon are
skipped (the floor hides them from everything above it, as for strong and weak lights).

On llvmpipe a loop whose trip count and light index vary per pixel gathers each light's data per SIMD lane
(8 pixels) and runs the longest count of the lanes; ``envlights bench render --renderer gl`` times it.
"""
from __future__ import annotations

import numpy as np

from ...errors import EnvlightsError

#: Lights a row of the light texture (two texels each).
ROW = 1024

#: GLSL of :func:`envlights.sphere.sphere_to_square` (pbrt-v4 ``EqualAreaSphereToSquare``), ``[0, 1]^2``.
EQUAL_AREA = """
vec2 ea_encode(vec3 d) {
    vec3 a = abs(d);
    float r = sqrt(max(0.0, 1.0 - a.y));
    float hi = max(a.x, a.z);
    float b = hi == 0.0 ? 0.0 : min(a.x, a.z) / hi;
    float phi = atan(b) * (2.0 / 3.14159265358979);
    if (a.x < a.z) phi = 1.0 - phi;
    float v = phi * r;
    float u = r - v;
    if (d.y < 0.0) { float t = u; u = 1.0 - v; v = 1.0 - t; }
    u = d.x < 0.0 ? -u : u;
    v = d.z < 0.0 ? -v : v;
    return 0.5 * vec2(u + 1.0, v + 1.0);
}
"""

CUTS_FS = """
#version 330
#define GLOSSY %(GLOSSY)d
uniform sampler2D lut;
uniform sampler2D cut_lights;
uniform sampler2D g_pos;
uniform sampler2D g_normal;
uniform sampler2D g_material;
uniform vec3 eye;
uniform int drop_below;          // 1: skip lights below the horizon (an unbounded floor hides them)
out vec4 colour;
""" + EQUAL_AREA + """
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(g_pos, px, 0);
    if (p.w == 0.0) discard;
    vec4 nrm = texelFetch(g_normal, px, 0);
    vec3 n = nrm.xyz;
    vec4 mat = texelFetch(g_material, px, 0);
    vec3 r = reflect(normalize(p.xyz - eye), n);
    int res = textureSize(lut, 0).x;
    ivec2 t = clamp(ivec2(ea_encode(n) * float(res)), ivec2(0), ivec2(res - 1));
    vec4 cut = texelFetch(lut, t, 0);
    int first = int(cut.x);
    int count = int(cut.y);
    vec3 diffuse = vec3(0.0);
    vec3 spec = vec3(0.0);
    for (int i = first; i < first + count; ++i) {
        ivec2 at = ivec2(2 * (i % %(ROW)d), i / %(ROW)d);
        vec3 d = texelFetch(cut_lights, at, 0).xyz;
        vec3 rgb = texelFetch(cut_lights, at + ivec2(1, 0), 0).rgb;
        float c = dot(n, d);
        if (drop_below == 1 && d.y <= 0.0) c = 0.0;
        diffuse += max(c, 0.0) * rgb;
#if GLOSSY
        spec += (c > 0.0 ? pow(max(dot(r, d), 0.0), mat.w) : 0.0) * rgb;
#endif
    }
    vec3 radiance = mat.rgb * (1.0 / 3.14159265358979) * diffuse;
#if GLOSSY
    radiance += nrm.w * (mat.w + 1.0) / (2.0 * 3.14159265358979) * spec;
#endif
    colour = vec4(radiance, 0.0);
}
""".replace("%(ROW)d", str(ROW))


def cut_textures_data(cuts):
    """``(lut, lights)`` float32 arrays of the two textures (module doc): ``(R, R, 4)`` and ``(rows, 2 ROW, 4)``."""
    lut = np.asarray(cuts.lut)
    offsets = np.asarray(cuts.offsets, np.int64)
    counts = np.asarray(cuts.counts, np.int64)
    dirs = np.asarray(cuts.directions, np.float64).reshape(-1, 3)
    rgb = np.asarray(cuts.rgb, np.float64).reshape(-1, 3)
    if lut.ndim != 2 or lut.shape[0] != lut.shape[1] or lut.size == 0:
        raise EnvlightsError(f"the cuts' look-up table must be square, got shape {lut.shape}")
    if len(offsets) != len(counts) or lut.min() < 0 or lut.max() >= len(offsets):
        raise EnvlightsError("the cuts' look-up table names a cut that does not exist")
    if len(dirs) != len(rgb) or np.any(offsets < 0) or np.any(counts < 0) or np.any(offsets + counts > len(dirs)):
        raise EnvlightsError("the cuts' offsets and counts do not fit their light array")
    if len(dirs) >= 1 << 24:
        raise EnvlightsError(f"{len(dirs)} cut lights: at most {1 << 24}")
    if not (np.all(np.isfinite(dirs)) and np.all(np.isfinite(rgb))):
        raise EnvlightsError("the cuts have non-finite directions or rgb values")
    table = np.zeros(lut.shape + (4,), np.float32)
    table[..., 0] = offsets[lut]
    table[..., 1] = counts[lut]
    table[..., 2] = lut
    rows = max(1, -(-len(dirs) // ROW))
    lights = np.zeros((rows * ROW, 2, 4), np.float32)
    norm = np.linalg.norm(dirs, axis=1, keepdims=True)
    lights[:len(dirs), 0, :3] = dirs / np.where(norm > 0, norm, 1.0)
    lights[:len(dirs), 1, :3] = rgb
    return table, lights.reshape(rows, 2 * ROW, 4)


class CutLights:
    """The cuts' textures and pass (module doc); :meth:`update` uploads a :class:`~envlights.lights.CutSet`."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.lut = self.lights = None
        self.count = 0
        self._progs: dict = {}

    def _texture(self, old, data):
        from moderngl import NEAREST

        h, w = data.shape[:2]
        if old is None or old.size != (w, h):
            if old is not None:
                old.release()
            old = self.ctx.texture((w, h), 4, dtype="f4")
            old.filter = (NEAREST, NEAREST)
        old.write(np.ascontiguousarray(data).tobytes())      # row 0 = table row 0 (texelFetch by index)
        return old

    def update(self, cuts) -> None:
        """Upload the cuts (None: no cut pass)."""
        if cuts is None:
            self.count = 0
            return
        table, lights = cut_textures_data(cuts)
        self.lut = self._texture(self.lut, table)
        self.lights = self._texture(self.lights, lights)
        self.count = len(cuts.directions)

    def program(self, glossy: bool):
        if glossy not in self._progs:
            from ._shaders import QUAD_VS

            prog = self.ctx.program(vertex_shader=QUAD_VS,
                                    fragment_shader=CUTS_FS.replace("%(GLOSSY)d", "1" if glossy else "0"))
            self._progs[glossy] = (prog, self.ctx.vertex_array(prog, []))
        return self._progs[glossy]

    def draw(self, glossy: bool, eye, drop_below: bool) -> None:
        """Add the cut lights' radiance to the bound framebuffer (the G-buffer bound at units 2-4)."""
        if self.count == 0:
            return
        ctx = self.ctx
        prog, vao = self.program(glossy)
        self.lut.use(location=7)
        self.lights.use(location=8)
        for name, value in (("lut", 7), ("cut_lights", 8), ("g_pos", 2), ("g_normal", 3), ("g_material", 4),
                            ("eye", tuple(eye)), ("drop_below", int(bool(drop_below)))):
            if name in prog:
                prog[name].value = value
        ctx.disable(ctx.DEPTH_TEST)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.ONE, ctx.ONE
        ctx.blend_equation = ctx.FUNC_ADD
        vao.render(vertices=3)
        ctx.disable(ctx.BLEND)

    def release(self) -> None:
        for obj in [self.lut, self.lights, *(x for pair in self._progs.values() for x in pair)]:
            if obj is not None:
                obj.release()
        self.lut = self.lights = None
        self._progs = {}
