"""The angular cuts' pass: each fragment loops over the lights of its normal's cut (Havran et al. 2005).

:func:`envlights.lights.angular_cuts` gives every surface normal a short light list -- the first ``m`` lights of
one progressive pool inside a cap that covers the hemisphere of every normal the cut serves -- and a look-up
table over the equal-area octahedral square (Clarberg 2008, :func:`envlights.sphere.sphere_to_square`) of the cut
serving each normal. Here the table and the lists live in three textures (OpenGL 3.3, no SSBO):

- ``lut``: ``R x R`` RGBA32F, texel ``(j, i)`` = ``(offset, count, cut, 0)`` of the cut in the table's row i,
  column j (offsets and counts are exact in float32 below 2^24);
- ``cut_lights``: RGBA32F, :data:`ROW` lights a row, two texels a light: ``(direction, 0)``, ``(rgb, 0)``; light
  i at texels ``(2 (i % ROW), i // ROW)`` and the next one, whose alpha is the index of the strong light whose
  shadow it shares (-1: none);

and one full-screen pass (added to the frame, blend ONE, ONE) where each geometry fragment encodes its normal with
the same equal-area map as the table, fetches its cut with ``texelFetch`` (nearest texel, as
:func:`envlights.lights.lut_lookup`) and loops over the cut's lights:

    L_o += albedo / pi * sum_{i in cut(n)} max(0, n . d_i) rgb_i
           + specular * (s + 1) / (2 pi) * sum_{i in cut(n)} [n . d_i > 0] max(0, r . d_i)^s rgb_i

with ``V_i`` the visibility of cut light i. Beside strong lights (``weak_shadows='nearest'``, the renderer's
default) each cut light **shares the shadow of its nearest strong light** as the weak lights do (:mod:`._weak`):
``V_i`` is strong light k(i)'s shadow-map lookup at the pixel (its rows read from the shadow pass's row texture,
the same slope-scaled bias and hardware PCF), an approximation exact only for a cut light at its strong light;
each cut's lights are uploaded sorted by k(i) and the loop runs over the runs of equal k, one shadow lookup a
run. Without
strong lights, or with ``weak_shadows='none'``, cut lights are unshadowed (``V_i = 1``). The glossy sum uses n's
cut too: the lobe's lights must have ``n . d > 0``, i.e. lie in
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
#define SHARED %(SHARED)d
uniform sampler2D lut;
uniform sampler2D cut_lights;
uniform sampler2D g_pos;
uniform sampler2D g_normal;
uniform sampler2D g_material;
uniform vec3 eye;
uniform int drop_below;          // 1: skip lights below the horizon (an unbounded floor hides them)
out vec4 colour;
#if SHARED
uniform sampler2D rows;          // the shadow pass's light rows: row k = strong light k (five texels)
uniform sampler2DShadow atlas;
uniform vec2 grid;
uniform vec2 bias;
uniform float tile_size;
float strong_visibility(int k, vec4 p, vec3 n) {     // as the light passes' per-light code (_shaders.py)
    vec4 r3 = texelFetch(rows, ivec2(3, k), 0);
    float c = dot(n, r3.xyz);
    vec3 a = vec3(dot(texelFetch(rows, ivec2(0, k), 0), p), dot(texelFetch(rows, ivec2(1, k), 0), p),
                  dot(texelFetch(rows, ivec2(2, k), 0), p));
    float tan_theta = min(sqrt(max(1.0 - c * c, 0.0)) / max(c, 1e-4), 10.0);
    float vis = texture(atlas, vec3((vec2(r3.w, texelFetch(rows, ivec2(4, k), 0).w) + clamp(a.xy, 0.0, 1.0)) / grid,
                                    min(a.z - (bias.x + bias.y * tan_theta) / tile_size, 1.0)));
    return (a.x == clamp(a.x, 0.0, 1.0) && a.y == clamp(a.y, 0.0, 1.0)) ? vis : 1.0;
}
#endif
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
    int i = first;
    int end = first + count;
#if SHARED
    vec4 p1 = vec4(p.xyz, 1.0);
    while (i < end) {              // runs of lights sharing one strong light: one shadow lookup a run
        int k = int(texelFetch(cut_lights, ivec2(2 * (i % %(ROW)d) + 1, i / %(ROW)d), 0).w);
        float vis = strong_visibility(k, p1, n);
#else
    {
        float vis = 1.0;
#endif
        for (; i < end; ++i) {
            ivec2 at = ivec2(2 * (i % %(ROW)d), i / %(ROW)d);
            vec4 rgbk = texelFetch(cut_lights, at + ivec2(1, 0), 0);
#if SHARED
            if (int(rgbk.w) != k) break;
#endif
            vec3 d = texelFetch(cut_lights, at, 0).xyz;
            vec3 rgb = vis * rgbk.rgb;
            float c = dot(n, d);
            if (drop_below == 1 && d.y <= 0.0) c = 0.0;
            diffuse += max(c, 0.0) * rgb;
#if GLOSSY
            spec += (c > 0.0 ? pow(max(dot(r, d), 0.0), mat.w) : 0.0) * rgb;
#endif
        }
    }
    vec3 radiance = mat.rgb * (1.0 / 3.14159265358979) * diffuse;
#if GLOSSY
    radiance += nrm.w * (mat.w + 1.0) / (2.0 * 3.14159265358979) * spec;
#endif
    colour = vec4(radiance, 0.0);
}
""".replace("%(ROW)d", str(ROW))


def check_cuts(cuts):
    """The arrays of a cut set, checked (one-line :class:`EnvlightsError`): ``lut, offsets, counts, directions,
    rgb``."""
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
    return lut, offsets, counts, dirs, rgb


def cut_textures_data(cuts, strong=None):
    """``(lut, lights)`` float32 arrays of the two textures (module doc): ``(R, R, 4)`` and ``(rows, 2 ROW, 4)``.

    ``strong`` (``(K, 3)`` unit directions of the strong lights, in the shadow atlas's order): each cut light
    shares its nearest one's shadow, and each cut's lights are sorted by that index.
    """
    lut, offsets, counts, dirs, rgb = check_cuts(cuts)
    table = np.zeros(lut.shape + (4,), np.float32)
    table[..., 0] = offsets[lut]
    table[..., 1] = counts[lut]
    table[..., 2] = lut
    rows = max(1, -(-len(dirs) // ROW))
    lights = np.zeros((rows * ROW, 2, 4), np.float32)
    norm = np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs = dirs / np.where(norm > 0, norm, 1.0)
    nearest = np.full(len(dirs), -1, np.int64)
    if strong is not None and len(strong) and len(dirs):
        nearest = np.argmax(dirs @ np.asarray(strong, np.float64).reshape(-1, 3).T, axis=1)
        owner = np.repeat(np.arange(len(offsets)), counts)          # the cut of each light, when contiguous
        contiguous = counts.sum() == len(dirs) and np.array_equal(offsets, np.cumsum(counts) - counts)
        order = np.lexsort((nearest, owner)) if contiguous else np.arange(len(dirs))
        dirs, rgb, nearest = dirs[order], rgb[order], nearest[order]
    lights[:len(dirs), 0, :3] = dirs
    lights[:len(dirs), 1, :3] = rgb
    lights[:len(dirs), 1, 3] = nearest
    return table, lights.reshape(rows, 2 * ROW, 4)


class CutLights:
    """The cuts' textures and pass (module doc): :meth:`update` takes a :class:`~envlights.lights.CutSet`,
    :meth:`prepare` uploads it for the frame's strong lights, :meth:`draw` adds the cut lights' radiance."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.lut = self.lights = None
        self.cuts = None
        self.count = 0
        self.shared = False
        self._uploaded = None       # (cuts object, strong directions) of the textures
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
        """Take the cuts (None: no cut pass); checked now, uploaded by :meth:`prepare`."""
        if cuts is not None:
            check_cuts(cuts)                                 # one-line errors now, not at the next frame
        self.cuts = cuts
        self.count = 0 if cuts is None else len(cuts.directions)
        self._uploaded = None

    def prepare(self, strong=None) -> None:
        """Upload the cuts, each light sharing the shadow of its nearest of ``strong`` (``(K, 3)``, the atlas's
        order; None or empty: unshadowed). Nothing is uploaded while the cuts and the strong lights stay."""
        if self.cuts is None:
            return
        strong = None if strong is None or len(strong) == 0 else np.asarray(strong, np.float64).reshape(-1, 3)
        up = self._uploaded
        if up is not None and up[0] is self.cuts and ((up[1] is None and strong is None) or (
                up[1] is not None and strong is not None and np.array_equal(up[1], strong))):
            return
        table, lights = cut_textures_data(self.cuts, strong)
        self.lut = self._texture(self.lut, table)
        self.lights = self._texture(self.lights, lights)
        self.shared = strong is not None
        self._uploaded = (self.cuts, None if strong is None else strong.copy())

    def program(self, glossy: bool, shared: bool):
        key = (glossy, shared)
        if key not in self._progs:
            from ._shaders import QUAD_VS

            fs = CUTS_FS.replace("%(GLOSSY)d", "1" if glossy else "0").replace("%(SHARED)d", "1" if shared else "0")
            prog = self.ctx.program(vertex_shader=QUAD_VS, fragment_shader=fs)
            self._progs[key] = (prog, self.ctx.vertex_array(prog, []))
        return self._progs[key]

    def draw(self, glossy: bool, eye, drop_below: bool, shadows=None, bias=(1.0, 1.0)) -> None:
        """Add the cut lights' radiance to the bound framebuffer (the G-buffer bound at units 2-4); ``shadows``:
        the :class:`._shadows.ShadowAtlas` whose lights the cut lights share (after :meth:`prepare`)."""
        if self.count == 0:
            return
        ctx = self.ctx
        shared = self.shared and shadows is not None and shadows.rows_texture is not None
        prog, vao = self.program(glossy, shared)
        self.lut.use(location=7)
        self.lights.use(location=8)
        values = {"lut": 7, "cut_lights": 8, "g_pos": 2, "g_normal": 3, "g_material": 4, "eye": tuple(eye),
                  "drop_below": int(bool(drop_below))}
        if shared:
            shadows.rows_texture.use(location=9)
            shadows.texture.use(location=1)
            values.update({"rows": 9, "atlas": 1, "grid": (float(shadows.cols), float(shadows.rows)),
                           "bias": tuple(float(b) for b in bias), "tile_size": float(shadows.tile)})
        for name, value in values.items():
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
        self._uploaded = None
        self._progs = {}
