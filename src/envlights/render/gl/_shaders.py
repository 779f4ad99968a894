"""GLSL sources of the real-time renderer (OpenGL 3.3 core).

Every strong light k is five vec4 (:func:`._shadows.light_rows`): three rows of the affine map world point ->
(tile u, tile v, depth in [0, 1], 0 nearest the light) of its orthographic shadow map, then (direction towards the
light, tile column) and (rgb irradiance, tile row). The shadow pass reads them from a texture (one row of five
texels per light); the shading passes from a uniform block holding one *chunk* of ``CHUNK`` lights, bound at the
chunk's offset of one buffer.

Why chunks: the shading loop over a chunk is unrolled with constant indices, so each light's data are uniform
scalars. Mesa's llvmpipe gathers a uniform-block element per SIMD lane whenever the index is a loop variable
(a third of the shading time measured here), and it executes both sides of every branch under masks, so the
loop cannot skip lights either; with constant indices it loads each value once per 8 pixels. On a GPU the chunked
passes cost little more than one loop (``ceil(n / CHUNK)`` full-screen passes reading the G-buffer).
"""
from ._background import BACKGROUND_GLSL

#: Lights per shading pass on a software renderer (unrolled in the shader; a power of two keeps the uniform
#: ranges aligned).
CHUNK = 16
#: Lights per shading pass on a GPU (a loop over the uniform block: 512 x 80 bytes = 40 KiB), where uniform loads
#: in a loop cost nothing extra and every pass re-reads the G-buffer.
GPU_CHUNK = 512
#: Most strong (shadowed) lights one frame takes.
MAX_STRONG = 1024

#: Shadow pass: every strong light's map in one instanced draw into a depth atlas; ``in_light`` (per instance) is
#: the light's index. Clip distances cut each instance to its tile; depth clamping keeps occluders nearer than the
#: near plane (a ground plane under a low light) at depth 0 instead of clipping them away.
SHADOW_VS = """
#version 330
in vec3 in_pos;
in int in_light;
uniform sampler2D rows;          // (5, n) RGBA32F: row k = light k
uniform vec2 grid;
out float gl_ClipDistance[4];
void main() {
    vec4 p = vec4(in_pos, 1.0);
    int k = in_light;
    vec3 a = vec3(dot(texelFetch(rows, ivec2(0, k), 0), p), dot(texelFetch(rows, ivec2(1, k), 0), p),
                  dot(texelFetch(rows, ivec2(2, k), 0), p));
    vec2 tile = vec2(texelFetch(rows, ivec2(3, k), 0).w, texelFetch(rows, ivec2(4, k), 0).w);
    gl_ClipDistance[0] = a.x;
    gl_ClipDistance[1] = 1.0 - a.x;
    gl_ClipDistance[2] = a.y;
    gl_ClipDistance[3] = 1.0 - a.y;
    gl_Position = vec4((tile + a.xy) / grid * 2.0 - 1.0, a.z * 2.0 - 1.0, 1.0);
}
"""

#: The shadow passes write depth only.
DEPTH_FS = """
#version 330
void main() {}
"""

#: Clears the tiles of the lights that moved (depth 1 = no occluder), one instanced quad per tile.
CLEAR_VS = """
#version 330
in int in_light;
uniform sampler2D rows;
uniform vec2 grid;
void main() {
    vec2 corner = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1));
    vec2 tile = vec2(texelFetch(rows, ivec2(3, in_light), 0).w, texelFetch(rows, ivec2(4, in_light), 0).w);
    gl_Position = vec4((tile + corner) / grid * 2.0 - 1.0, 1.0, 1.0);
}
"""

#: The octahedral map of directions onto [0, 1]^2, +y at the centre, the lower hemisphere folded over the corners.
OCTAHEDRAL = """
vec2 signnz(vec2 v) { return vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0); }
vec2 oct_encode(vec3 d) {
    d /= (abs(d.x) + abs(d.y) + abs(d.z));
    vec2 p = d.xz;
    if (d.y < 0.0) p = (1.0 - abs(p.yx)) * signnz(p);
    return p * 0.5 + 0.5;
}
vec3 oct_decode(vec2 uv) {
    vec2 p = uv * 2.0 - 1.0;
    vec3 d = vec3(p.x, 1.0 - abs(p.x) - abs(p.y), p.y);
    if (d.y < 0.0) d.xz = (1.0 - abs(d.zx)) * signnz(d.xz);
    return normalize(d);
}
"""

#: A full-screen triangle.
QUAD_VS = """
#version 330
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""

#: The light passes' full-screen triangle, at the depth that culls the pixels the chunk cannot light.
LIGHTS_VS = """
#version 330
uniform float quad_depth;
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, quad_depth * 2.0 - 1.0, 1.0);
}
"""

#: Weak-light tables: rows [k (R + 2), (k + 1) (R + 2)) of one texture hold layer k (R^2 texels over the
#: octahedral square of directions and a one-texel border of the directions across its folded edges)
#: (layer 0: irradiance sum_j max(0, n.d_j) rgb_j; layer k > 0: the Phong lobe of exponent s_k,
#: (s + 1) / (2 pi) sum_j max(0, r.d_j)^s rgb_j). One fragment per texel loops over the weak lights.
WEAK_FS = """
#version 330
uniform sampler2D weak;          // (n, 2): row 0 directions, row 1 rgb
uniform int n_weak;
uniform int res;
uniform float exponents[16];     // layer k: 0 = irradiance, else the Phong exponent
out vec4 colour;
""" + OCTAHEDRAL + """
void main() {
    int layer = int(gl_FragCoord.y) / (res + 2);      // tables of res^2 texels and a one-texel border
    vec2 uv = (vec2(gl_FragCoord.x, gl_FragCoord.y - float(layer * (res + 2))) - 1.0) / float(res);
    vec3 n = oct_decode(uv);
    float s = exponents[layer];
    vec3 sum = vec3(0.0);
    for (int j = 0; j < n_weak; ++j) {
        float c = max(dot(n, texelFetch(weak, ivec2(j, 0), 0).xyz), 0.0);
        sum += (s == 0.0 ? c : pow(c, s)) * texelFetch(weak, ivec2(j, 1), 0).rgb;
    }
    if (s != 0.0) sum *= (s + 1.0) / (2.0 * 3.14159265358979);
    colour = vec4(sum, 1.0);
}
"""

#: G-buffer: world position + object id, two-sided normal + specular weight, albedo + Phong exponent.
GBUFFER_VS = """
#version 330
in vec3 in_pos;
in vec3 in_normal;
uniform mat4 view_proj;
out vec3 v_pos;
out vec3 v_normal;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    gl_Position = view_proj * vec4(in_pos, 1.0);
}
"""

GBUFFER_FS = """
#version 330
in vec3 v_pos;
in vec3 v_normal;
uniform vec3 eye;
uniform vec3 albedo;
uniform float specular;
uniform float glossiness;
uniform float object_id;
layout(location = 0) out vec4 g_pos;
layout(location = 1) out vec4 g_normal;
layout(location = 2) out vec4 g_material;
void main() {
    vec3 n = normalize(v_normal);
    if (dot(n, eye - v_pos) < 0.0) n = -n;          // two-sided
    g_pos = vec4(v_pos, object_id);
    g_normal = vec4(n, specular);
    g_material = vec4(albedo, glossiness);
}
"""

#: Base pass: the map where the ray hits nothing (:mod:`._background`: bilinear, seamless, trilinear minification),
#: the weak lights' table lookups elsewhere. Alpha carries the object id (0: background); the depth written is the
#: light passes' culling key, ``0.25 + 0.25 (n.y + 1)`` (0 for the background), see :func:`chunk_culling`.
BASE_FS = """
#version 330
uniform sampler2D env;
uniform sampler2D g_pos;
uniform sampler2D g_normal;
uniform sampler2D g_material;
uniform sampler2D weak_table;
uniform vec3 cam_right, cam_up, cam_forward, eye;
uniform vec2 tan_half;           // tan of half the horizontal, vertical field of view
uniform vec2 size;               // image width, height in pixels
uniform int weak_layers;         // layers in the weak table texture (0: no weak lights)
uniform float weak_res;
uniform float exponents[16];
out vec4 colour;
""" + OCTAHEDRAL + BACKGROUND_GLSL + """
vec3 weak_lookup(vec3 d, int layer) {
    vec2 uv = (oct_encode(d) * weak_res + 1.0) / (weak_res + 2.0);     // inside the one-texel border
    return textureLod(weak_table, vec2(uv.x, (uv.y + float(layer)) / float(weak_layers)), 0.0).rgb;
}
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 pos = texelFetch(g_pos, px, 0);
    if (pos.w == 0.0) {
        vec2 ndc = vec2(2.0 * gl_FragCoord.x / size.x - 1.0, 2.0 * gl_FragCoord.y / size.y - 1.0);
        vec3 d = normalize(cam_forward + ndc.x * tan_half.x * cam_right + ndc.y * tan_half.y * cam_up);
        colour = vec4(background(d, 2.0 * tan_half.x / size.x * dot(d, cam_forward)), 0.0);
        gl_FragDepth = 0.0;
        return;
    }
    vec4 nrm = texelFetch(g_normal, px, 0);
    gl_FragDepth = 0.25 + 0.25 * (nrm.y + 1.0);    // the culling key of the light passes (elevation of n)
    vec3 radiance = vec3(0.0);
    if (weak_layers > 0) {
        vec4 mat = texelFetch(g_material, px, 0);
        radiance = mat.rgb * (1.0 / 3.14159265358979) * weak_lookup(nrm.xyz, 0);
        if (nrm.w > 0.0) {
            vec3 r = reflect(normalize(pos.xyz - eye), nrm.xyz);
            for (int k = 1; k < weak_layers; ++k)
                if (exponents[k] == mat.w) radiance += nrm.w * weak_lookup(r, k);
        }
    }
    colour = vec4(radiance, pos.w);
}
"""

#: Soft shadows of a strong light's cluster of weak lights (percentage-closer soft shadows, Fernando 2005): the
#: cluster is taken as a disk of lights of angular radius r around the strong light (``tan r`` = ``tan_r``); a
#: blocker search over the disk of radius ``z_receiver tan r`` (tile units: the orthographic map's depth and
#: lateral units are the same world length) gives the mean blocker depth, the penumbra radius is
#: ``(z_receiver - z_blocker) tan r``, and the visibility the mean of SOFT_TAPS hardware-PCF lookups over that disk.
#: Each tap compares against the receiver's plane at the tap (receiver-plane depth bias), not its centre depth.
SOFT_GLSL = """
#define SOFT_TAPS 8
const vec2 DISK[SOFT_TAPS] = vec2[](vec2(0.2500, 0.0000), vec2(-0.3193, 0.2925), vec2(0.0489, -0.5569),
    vec2(0.4024, 0.5249), vec2(-0.7385, -0.1306), vec2(0.6996, -0.4450), vec2(-0.2340, 0.8705),
    vec2(-0.4463, -0.8593));          // a Vogel (golden-angle) disk, radius sqrt((i + 1/2) / 8)
float soft_visibility(vec2 tile, vec3 a, float tan_r, vec3 n, vec3 ru, vec3 rv, vec3 d, float bias_z) {
    // receiver plane: depth change per unit of tile u, v (depth and tile units are one world length / 2R')
    float c = max(dot(n, d), 0.2);
    vec2 slope = clamp(vec2(dot(n, ru), dot(n, rv)) / (length(ru) * c), -4.0, 4.0);
    vec2 atlas_size = vec2(textureSize(atlas_depth, 0));
    float search = min(a.z * tan_r, 0.25);
    float zsum = 0.0;
    float blockers = 0.0;
    for (int i = 0; i < SOFT_TAPS; ++i) {
        vec2 o = search * DISK[i];
        vec2 q = a.xy + o;
        if (q != clamp(q, 0.0, 1.0)) continue;
        float z = texelFetch(atlas_depth, ivec2((tile + q) / grid * atlas_size), 0).r;
        float zr = a.z + dot(slope, o) - bias_z;
        if (z < zr) { zsum += z; blockers += 1.0; }
    }
    if (blockers == 0.0) return texture(atlas, vec3((tile + clamp(a.xy, 0.0, 1.0)) / grid, min(a.z - bias_z, 1.0)));
    float radius = clamp((a.z - zsum / blockers) * tan_r, 1.0 / tile_size, 0.25);
    float v = 0.0;
    for (int i = 0; i < SOFT_TAPS; ++i) {
        vec2 o = radius * DISK[i];
        vec2 q = a.xy + o;
        v += (q == clamp(q, 0.0, 1.0))
             ? texture(atlas, vec3((tile + q) / grid, min(a.z + dot(slope, o) - bias_z, 1.0))) : 1.0;
    }
    return v / float(SOFT_TAPS);
}
"""


#: One chunk of strong lights, added to the base pass (blending ONE, ONE): Lambertian plus the normalised Phong
#: lobe (compiled in with GLOSSY = 1), each light's visibility from its shadow map (hardware PCF, slope-scaled
#: bias). ``%(BODY)s`` is the per-light code, repeated for k = 0 .. CHUNK - 1 with constant k.
LIGHTS_FS = """
#version 330
#define CHUNK %(CHUNK)d
#define GLOSSY %(GLOSSY)d
#define CLUSTERS %(CLUSTERS)d
#define SOFT %(SOFT)d
layout(std140) uniform Chunk { vec4 L[5 * CHUNK]; };
uniform sampler2DShadow atlas;
uniform sampler2D atlas_depth;   // the same atlas, read without comparison (soft shadows' blocker search)
uniform sampler2D soft_tan;      // (n, 1) RG: tan of the disk radius of strong light k's cluster, of its own light
                                 // (0: hard)
uniform sampler2DArray clusters; // weak lights sharing strong light k's shadow: W_k(n), layer base + k
uniform int base;                // index of the pass's first light
uniform int n_total;             // strong lights in all (the last pass's padding has no cluster)
uniform float weak_res;
uniform sampler2D g_pos;
uniform sampler2D g_normal;
uniform sampler2D g_material;
uniform vec2 grid;
uniform vec2 bias;               // (constant, slope) in shadow-map texels
uniform float tile_size;         // texels per tile side
uniform vec3 eye;
uniform int n_chunk;             // lights in this pass (the looped variant)
uniform float exponents[16];     // the weak tables' Phong exponents (group g of the cluster array: exponents[g])
uniform int glossy_groups;       // glossy layer groups of the cluster array (0: none)
out vec4 colour;
""" + OCTAHEDRAL + SOFT_GLSL + """
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(g_pos, px, 0);
    if (p.w == 0.0) discard;
    p.w = 1.0;
    vec4 nrm = texelFetch(g_normal, px, 0);
    vec3 n = nrm.xyz;
#if CLUSTERS
    vec2 cuv = (oct_encode(n) * weak_res + 1.0) / (weak_res + 2.0);
#endif
    vec4 mat = texelFetch(g_material, px, 0);
    vec3 r = reflect(normalize(p.xyz - eye), n);
#if CLUSTERS && GLOSSY
    // weak lights' Phong lobes sharing strong light k's shadow: G_k(r), layer base + k + group * n_total
    vec2 ruv = (oct_encode(r) * weak_res + 1.0) / (weak_res + 2.0);
    int group = 0;
    for (int g = 1; g <= glossy_groups; ++g) if (exponents[g] == mat.w) group = g;
    vec3 weak_spec = vec3(0.0);
#endif
    vec3 diffuse = vec3(0.0);
    vec3 spec = vec3(0.0);
    float c, vis, wvis, tan_theta;
    vec2 soft;
    vec3 a;
%(BODY)s
    vec3 radiance = mat.rgb * (1.0 / 3.14159265358979) * diffuse;
#if GLOSSY
    radiance += nrm.w * (mat.w + 1.0) / (2.0 * 3.14159265358979) * spec;
#endif
#if CLUSTERS && GLOSSY
    radiance += nrm.w * weak_spec;
#endif
    colour = vec4(radiance, 0.0);
}
"""

_LIGHT_BODY = """
    c = dot(n, L[%(B)d + 3].xyz);
    a = vec3(dot(L[%(B)d], p), dot(L[%(B)d + 1], p), dot(L[%(B)d + 2], p));
    tan_theta = min(sqrt(max(1.0 - c * c, 0.0)) / max(c, 1e-4), 10.0);
    vis = texture(atlas, vec3((vec2(L[%(B)d + 3].w, L[%(B)d + 4].w) + clamp(a.xy, 0.0, 1.0)) / grid,
                              min(a.z - (bias.x + bias.y * tan_theta) / tile_size, 1.0)));
    // outside the map's footprint no bounded occluder can be in the way
    vis = (a.x == clamp(a.x, 0.0, 1.0) && a.y == clamp(a.y, 0.0, 1.0)) ? vis : 1.0;
    wvis = vis;
#if CLUSTERS && SOFT
    soft = texelFetch(soft_tan, ivec2(min(base + %(K)s, n_total - 1), 0), 0).rg;
    if (soft.x > 0.0)                // the same for every pixel: no divergence
        wvis = soft_visibility(vec2(L[%(B)d + 3].w, L[%(B)d + 4].w), a, soft.x, n, L[%(B)d].xyz, L[%(B)d + 1].xyz,
                               L[%(B)d + 3].xyz, (bias.x + bias.y * tan_theta) / tile_size);
    // the light's own shadow: that of the disk it stands for (its solid angle), inside the map's footprint
    if (soft.y > 0.0 && a.xy == clamp(a.xy, 0.0, 1.0))
        vis = soft_visibility(vec2(L[%(B)d + 3].w, L[%(B)d + 4].w), a, soft.y, n, L[%(B)d].xyz, L[%(B)d + 1].xyz,
                              L[%(B)d + 3].xyz, (bias.x + bias.y * tan_theta) / tile_size);
#endif
#if CLUSTERS
    if (base + %(K)s < n_total) diffuse += wvis * textureLod(clusters, vec3(cuv, float(base + %(K)s)), 0.0).rgb;
#endif
#if CLUSTERS && GLOSSY
    if (group > 0 && base + %(K)s < n_total)
        weak_spec += wvis * textureLod(clusters, vec3(ruv, float(base + %(K)s + group * n_total)), 0.0).rgb;
#endif
    vis = (c > 0.0) ? vis : 0.0;
    diffuse += (max(c, 0.0) * vis) * L[%(B)d + 4].rgb;
#if GLOSSY
    spec += (pow(max(dot(r, L[%(B)d + 3].xyz), 0.0), mat.w) * vis) * L[%(B)d + 4].rgb;
#endif
"""


def source(text: str, glossy: bool = False, chunk: int = CHUNK, unroll: bool = True, clusters: bool = False,
           soft: bool = False) -> str:
    """A shader source with the chunk size, the per-light code and the glossy switch filled in (llvmpipe runs
    both sides of a branch, so the Phong lobe's ``pow`` is compiled in only where an object is glossy).

    ``unroll``: the per-light code repeated ``chunk`` times with constant indices (software renderers); otherwise
    one loop over the pass's ``n_chunk`` lights (GPUs).
    """
    if unroll:
        body = "".join(_LIGHT_BODY % {"B": 5 * k, "K": str(k)} for k in range(chunk))
    else:
        body = ("    for (int k = 0; k < n_chunk; ++k) {\n        int B = 5 * k;"
                + _LIGHT_BODY.replace("%(B)d", "B").replace("%(K)s", "k").replace("\n", "\n    ") + "}\n")
    return (text.replace("%(CHUNK)d", str(chunk)).replace("%(BODY)s", body)
            .replace("%(GLOSSY)d", "1" if glossy else "0").replace("%(CLUSTERS)d", "1" if clusters else "0")
            .replace("%(SOFT)d", "1" if soft and clusters else "0"))


def key(y):
    """The culling key the base pass writes for a normal of height ``y`` (background: 0)."""
    return 0.25 + 0.25 * (y + 1.0)


def chunk_culling(heights, margin: float = 0.0) -> tuple[str, float]:
    """Depth function and quad depth of a light pass whose lights have direction heights ``d.y`` = ``heights``.

    A normal of elevation e is lit by a light of elevation a only if ``|e - a| < 90 deg``. Lights all below the
    horizon (highest elevation ``a_hi < 0``) cannot light normals with ``n.y >= cos(a_hi)`` (the floor, the tops of
    things); lights all above (lowest ``a_lo > 0``) cannot light normals with ``n.y <= -cos(a_lo)`` nor the
    background. The depth test rejects those pixels before the fragment shader runs (conservative by 1e-4).
    ``margin`` (rad) widens the band: the weak lights sharing these lights' shadows lie within it.
    """
    import math

    h = [max(-1.0, min(1.0, float(v))) for v in heights]
    lo, hi = math.asin(min(h)) - float(margin), math.asin(max(h)) + float(margin)
    if hi < 0:
        return ">", key(math.cos(hi)) + 1e-4
    if lo > 0:
        return "<", key(-math.cos(lo)) - 1e-4
    return "<", key(-1.0) - 1e-4
