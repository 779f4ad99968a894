// envlights serve: the page's GLSL (WebGL2, GLSL ES 3.00 through three.js's ShaderMaterial): the octahedral
// encoding and tone curve shared with the native renderer, the shadow pass (atlas.js), the G-buffer, the deferred
// light loop and the output pass (page.js).
import {UNTONEMAP} from './ground.js';

export const OCT = `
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
}`;

export const TONEMAP = `
vec3 aces(vec3 x) {
    x = max(x, 0.0);
    return clamp(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}
vec3 srgb(vec3 x) {
    x = clamp(x, 0.0, 1.0);
    return mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), x));
}`;

// Shadow pass: the maps of every light that moved in one instanced draw into the depth atlas (as the native
// renderer, envlights/render/gl/_shadows.py). Instance i draws light k = light[i]: its rows (a data texture of the
// lights' 5 rows, the light loop's L) map a world point to (tile u, tile v, depth), every caster lying inside the
// scene's bounding sphere and so inside its tile's margin; CLEAR_VS first sets those tiles' depth to 1.
// What both passes read of instance i's light k: its tile's column and row (the rows' w of texels 3 and 4), the one
// place that says where a light's map lies in the atlas.
const LIGHT_TILE = `
precision highp float;
uniform highp sampler2D rows;
uniform vec2 grid;
in float light;
vec2 lightTile(int k) { return vec2(texelFetch(rows, ivec2(3, k), 0).w, texelFetch(rows, ivec2(4, k), 0).w); }`;

export const SHADOW_VS = LIGHT_TILE + `
void main() {
    int k = int(light + 0.5);
    vec4 p = vec4(position, 1.0);
    vec3 a = vec3(dot(texelFetch(rows, ivec2(0, k), 0), p), dot(texelFetch(rows, ivec2(1, k), 0), p),
                  dot(texelFetch(rows, ivec2(2, k), 0), p));
    gl_Position = vec4((lightTile(k) + a.xy) / grid * 2.0 - 1.0, a.z * 2.0 - 1.0, 1.0);
}`;

export const CLEAR_VS = LIGHT_TILE + `
void main() {
    gl_Position = vec4((lightTile(int(light + 0.5)) + position.xy) / grid * 2.0 - 1.0, 1.0, 1.0);
}`;

export const NO_COLOUR_FS = 'out vec4 c; void main() { c = vec4(1.0); }';

export const QUAD_VS = `
void main() { gl_Position = vec4(position.xy, 0.0, 1.0); }`;

export const LIT_VS = `
out vec3 vPos;
out vec3 vNormal;
void main() {
    vPos = position;
    vNormal = normal;
    gl_Position = projectionMatrix * viewMatrix * vec4(position, 1.0);
}`;

// One light's code, repeated with constant indices (%K%): the loop unrolled, so that each light's data are
// uniform loads of constant address (a software rasteriser -- SwiftShader, llvmpipe -- otherwise gathers them per
// pixel), and branch-free (it runs both sides of a branch anyway).
export const LIGHT_BODY = `
    r3 = L[5 * %K% + 3];
    c = dot(n, r3.xyz);
    a = vec3(dot(L[5 * %K%], p), dot(L[5 * %K% + 1], p), dot(L[5 * %K% + 2], p));
    tan_theta = min(sqrt(max(1.0 - c * c, 0.0)) / max(c, 1e-4), 10.0);
    vis = texture(atlas, vec3((vec2(r3.w, L[5 * %K% + 4].w) + clamp(a.xy, 0.0, 1.0)) / grid,
                              min(a.z - (bias.x + bias.y * tan_theta) / tileSize, 1.0)));
    vis = (a.x == clamp(a.x, 0.0, 1.0) && a.y == clamp(a.y, 0.0, 1.0)) ? vis : 1.0;
    diffuse += (max(c, 0.0) * vis) * L[5 * %K% + 4].rgb;
`;

// The looped form: skips the lights behind the surface (a branch every pixel of a SIMD group agrees on, on the
// ground, where the normal is the same).
export const LIGHT_LOOP = `
    for (int k = 0; k < nStrong; ++k) {
        r3 = L[5 * k + 3];
        c = dot(n, r3.xyz);
        if (c <= 0.0) continue;
        a = vec3(dot(L[5 * k], p), dot(L[5 * k + 1], p), dot(L[5 * k + 2], p));
        vis = 1.0;
        if (a.x >= 0.0 && a.x <= 1.0 && a.y >= 0.0 && a.y <= 1.0) {
            tan_theta = min(sqrt(max(1.0 - c * c, 0.0)) / max(c, 1e-4), 10.0);
            vis = texture(atlas, vec3((vec2(r3.w, L[5 * k + 4].w) + a.xy) / grid,
                                      min(a.z - (bias.x + bias.y * tan_theta) / tileSize, 1.0)));
        }
        diffuse += (c * vis) * L[5 * k + 4].rgb;
    }
`;

// G-buffer pass: every object's nearest surface point (or the ground's exact point under the pixel: a plane reaching
// to the horizon is two huge triangles whose interpolated position drifts by more than a shadow-map texel), its
// normal turned towards the eye, its albedo. The light loop then runs once per pixel in a screen pass
// (deferred shading, as the native renderer): a software rasteriser shades whole pixel blocks of every triangle
// it touches, so a loop in the objects' own pass would run several times per pixel on a finely tessellated mesh.
export const GBUF_FS = `
precision highp float;
uniform vec3 albedo;
uniform vec3 eye;
uniform int isFloor;
uniform float floorY;
uniform vec3 camRight, camUp, camForward;
uniform vec2 tanHalf;
uniform vec2 size;
in vec3 vPos;
in vec3 vNormal;
layout(location = 0) out vec4 gPos;
layout(location = 1) out vec4 gNormal;
layout(location = 2) out vec4 gAlbedo;
void main() {
    vec3 n = normalize(vNormal);
    if (dot(n, eye - vPos) < 0.0) n = -n;
    vec3 p = vPos;
    if (isFloor == 1) {
        vec2 ndc = 2.0 * gl_FragCoord.xy / size - 1.0;
        vec3 d = camForward + ndc.x * tanHalf.x * camRight + ndc.y * tanHalf.y * camUp;
        p = eye + d * ((floorY - eye.y) / d.y);
    }
    gPos = vec4(p, 1.0);
    gNormal = vec4(n, float(isFloor));
    gAlbedo = vec4(albedo, 1.0);
}`;

export function lightShader(nmax, unroll) {
    let body = LIGHT_LOOP;
    if (unroll) {
        body = '';
        for (let k = 0; k < nmax; ++k) body += LIGHT_BODY.replaceAll('%K%', String(k));
    }
    return `
precision highp float;
precision highp sampler2DShadow;
#define NMAX ${Math.max(nmax, 1)}
uniform sampler2DShadow atlas;
uniform vec4 L[5 * NMAX];            // strong light k: rows 5k..5k+4 (envlights/render/gl/_shadows.py light_rows)
uniform int nStrong;
uniform vec2 grid;
uniform vec2 bias;
uniform float tileSize;
uniform sampler2D weakTable;
uniform float weakRes;
uniform int hasWeak;
uniform vec3 flatE;                  // the ground: its irradiance from the strong lights without shadows
uniform vec3 invGround;              // the ground: 1 / its irradiance without shadows (0 where that is 0)
uniform int weakSH;                  // 1: the weak lights as order-2 spherical harmonics (sh), not the table
uniform vec3 sh[9];                  // irradiance SH coefficients, the clamped cosine's A_l folded in
uniform highp sampler2D gPos;        // the G-buffer (GBUF_FS): point (w: 1 where a surface is), normal (w: 1 on
uniform highp sampler2D gNormal;     // the ground: the shadow catcher's deficit 1 - E_with / E_without, alpha 0,
uniform highp sampler2D gAlbedo;     // ground.js), albedo
out vec4 colour;
` + OCT + `
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 P = texelFetch(gPos, px, 0);
    if (P.w == 0.0) discard;         // nothing drawn here (a block of such pixels skips the loop)
    vec4 N = texelFetch(gNormal, px, 0);
    vec3 n = N.xyz;
    vec4 p = vec4(P.xyz, 1.0);
    vec3 diffuse = vec3(0.0);
    vec4 r3;
    vec3 a;
    float c, vis, tan_theta;
` + body + `
    if (N.w > 0.5) { colour = vec4(max((flatE - diffuse) * invGround, 0.0), 0.0); return; }
    vec3 albedo = texelFetch(gAlbedo, px, 0).rgb;
    vec3 radiance = albedo * (1.0 / 3.14159265358979) * diffuse;
    if (hasWeak == 1 && weakSH == 0) {
        vec2 uv = (oct_encode(n) * weakRes + 1.0) / (weakRes + 2.0);
        radiance += albedo * (1.0 / 3.14159265358979) * textureLod(weakTable, uv, 0.0).rgb;
    }
    if (hasWeak == 1 && weakSH == 1) {
        vec3 e = sh[0] * 0.282095 + sh[1] * (0.488603 * n.y) + sh[2] * (0.488603 * n.z) + sh[3] * (0.488603 * n.x)
               + sh[4] * (1.092548 * n.x * n.y) + sh[5] * (1.092548 * n.y * n.z)
               + sh[6] * (0.315392 * (3.0 * n.z * n.z - 1.0)) + sh[7] * (1.092548 * n.x * n.z)
               + sh[8] * (0.546274 * (n.x * n.x - n.y * n.y));
        radiance += albedo * (1.0 / 3.14159265358979) * max(e, 0.0);
    }
    colour = vec4(radiance, 1.0);
}`;
}

export const OUT_FS = `
precision highp float;
uniform highp sampler2D hdr;
uniform sampler2D plate;
uniform int hasPlate;
uniform float exposure;
uniform int linearOut;               // 1: the composite's linear radiance (the tests' read-back), not display
uniform vec3 camRight, camUp, camForward;
uniform vec2 tanHalf;
uniform vec2 size;
out vec4 colour;
` + TONEMAP + UNTONEMAP + `
void main() {
    // objects (alpha 1): their radiance; elsewhere the plate, on the ground darkened by the shadow catcher's
    // ratio 1 - deficit (ground.js), in linear radiance: the plate's display value through the inverse tone map
    vec4 c = texelFetch(hdr, ivec2(gl_FragCoord.xy), 0);
    if (c.a > 0.0) {
        colour = linearOut == 1 ? vec4(c.rgb, 1.0) : vec4(srgb(aces(c.rgb * exposure)), 1.0);
        return;
    }
    vec2 ndc = 2.0 * gl_FragCoord.xy / size - 1.0;
    vec3 d = normalize(camForward + ndc.x * tanHalf.x * camRight + ndc.y * tanHalf.y * camUp);
    float u = atan(d.x, -d.z) / (2.0 * 3.14159265358979);
    u = u - floor(u);
    float v = acos(clamp(d.y, -1.0, 1.0)) / 3.14159265358979;
    vec3 p = hasPlate == 1 ? texture(plate, vec2(u, v)).rgb : vec3(0.0);
    vec3 ratio = clamp(1.0 - c.rgb, 0.0, 1.0);
    vec3 x = aces_inverse(srgb_decode(p));
    if (linearOut == 1) colour = vec4(ratio * x / exposure, 1.0);
    else colour = vec4(all(equal(ratio, vec3(1.0))) ? p : srgb(aces(ratio * x)), 1.0);
}`;
