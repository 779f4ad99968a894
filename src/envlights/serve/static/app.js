// envlights serve: the page. WebGL2 through three.js (shipped beside this file, no CDN).
//
// Per frame (a binary WebSocket message, see envlights/serve/_protocol.py):
//  1. shadow atlas: one orthographic depth map per strong light, tile k of a cols x rows atlas (as the native
//     renderer, envlights/render/gl/_shadows.py), redrawn only for the lights that moved;
//  2. weak lights: their irradiance as order-2 spherical harmonics (or ?weak=table: the octahedral table of the
//     native renderer);
//  3. objects: a depth pre-pass, then one ShaderMaterial per object, a loop over the strong lights (hardware PCF
//     lookup of the atlas, slope-scaled bias) plus the weak lights, into a linear float target (alpha 1);
//  4. ground: a shadow catcher (ground.js): the deficit 1 - E_with / E_without added up light by light over each
//     light's shadow ellipses only, into the same target (alpha 0);
//  5. output: objects as linear radiance times 2^EV, the ACES fit (Narkowicz 2015) clamped, the sRGB OETF -- the
//     tone map of `envlights render` -- elsewhere the frame's plate (sent tone-mapped as JPEG), on the ground
//     darkened by the ratio in linear radiance (the plate through the inverse tone map), as `envlights composite`.
import * as THREE from './three.module.js';
import {Footprints, UNTONEMAP, casterSpheres, groundIrradiance} from './ground.js';

const PI = Math.PI;
const TOLERANCE = 0.05;            // a light that turned by less than TOLERANCE / tile rad keeps its map
const BIAS = [1.0, 1.0];           // slope-scaled shadow bias (constant, slope) in texels, as the native default
const MARGIN = 2;                  // texels of margin in each tile
const WEAK_RES = 32;               // texels per side of the weak table

const OCT = `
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

const TONEMAP = `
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
const SHADOW_VS = `
precision highp float;
uniform highp sampler2D rows;
uniform vec2 grid;
in float light;
void main() {
    int k = int(light + 0.5);
    vec4 p = vec4(position, 1.0);
    vec3 a = vec3(dot(texelFetch(rows, ivec2(0, k), 0), p), dot(texelFetch(rows, ivec2(1, k), 0), p),
                  dot(texelFetch(rows, ivec2(2, k), 0), p));
    vec2 tile = vec2(texelFetch(rows, ivec2(3, k), 0).w, texelFetch(rows, ivec2(4, k), 0).w);
    gl_Position = vec4((tile + a.xy) / grid * 2.0 - 1.0, a.z * 2.0 - 1.0, 1.0);
}`;

const CLEAR_VS = `
precision highp float;
uniform highp sampler2D rows;
uniform vec2 grid;
in float light;
void main() {
    int k = int(light + 0.5);
    vec2 tile = vec2(texelFetch(rows, ivec2(3, k), 0).w, texelFetch(rows, ivec2(4, k), 0).w);
    gl_Position = vec4((tile + position.xy) / grid * 2.0 - 1.0, 1.0, 1.0);
}`;

const NO_COLOUR_FS = 'out vec4 c; void main() { c = vec4(1.0); }';

const QUAD_VS = `
void main() { gl_Position = vec4(position.xy, 0.0, 1.0); }`;

const LIT_VS = `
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
const LIGHT_BODY = `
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
const LIGHT_LOOP = `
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
const GBUF_FS = `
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

function lightShader(nmax, unroll) {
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

const OUT_FS = `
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

const $ = (id) => document.getElementById(id);

function parseScene(buf) {
    const n = new DataView(buf).getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
    const base = 4 + n;
    const f32 = (e) => new Float32Array(buf.slice(base + e.offset, base + e.offset + 4 * e.count));
    const u32 = (e) => new Uint32Array(buf.slice(base + e.offset, base + e.offset + 4 * e.count));
    for (const o of header.objects) {
        o.vertexData = f32(o.vertices); o.normalData = f32(o.normals); o.faceData = u32(o.faces);
        if (o.casts) { o.shadowVertexData = f32(o.shadow_vertices); o.shadowFaceData = u32(o.shadow_faces); }
    }
    return header;
}

function decodeFrame(buf) {
    const v = new DataView(buf);
    const magic = String.fromCharCode(v.getUint8(0), v.getUint8(1), v.getUint8(2), v.getUint8(3));
    if (magic !== 'ENVL' || v.getUint16(4, true) !== 1) return null;
    const n = v.getUint32(24, true);
    const floats = new Float32Array(buf, 44, 7 * n);
    const plateBytes = v.getUint32(36, true);
    return {
        flags: v.getUint16(6, true), frame: v.getUint32(8, true), captureTime: v.getFloat64(12, true),
        ev: v.getFloat32(20, true), n, nStrong: v.getUint32(28, true), fps: v.getFloat32(32, true),
        directions: floats.subarray(0, 3 * n), rgb: floats.subarray(3 * n, 6 * n), strong: floats.subarray(6 * n),
        plate: plateBytes ? new Blob([new Uint8Array(buf, 44 + 28 * n, plateBytes)], {type: 'image/jpeg'}) : null,
    };
}

function geometry(vertices, normals, faces) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(vertices, 3));
    if (normals) g.setAttribute('normal', new THREE.BufferAttribute(normals, 3));
    g.setIndex(new THREE.BufferAttribute(faces, 1));
    return g;
}

function quadScene(material) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array([-1, -1, 0, 3, -1, 0, -1, 3, 0]), 3));
    const mesh = new THREE.Mesh(g, material);
    mesh.frustumCulled = false;
    const s = new THREE.Scene();
    s.add(mesh);
    return s;
}

function octDecode(u, v) {
    const px = u * 2 - 1, pz = v * 2 - 1;
    let x = px, y = 1 - Math.abs(px) - Math.abs(pz), z = pz;
    if (y < 0) { x = (1 - Math.abs(pz)) * (px >= 0 ? 1 : -1); z = (1 - Math.abs(px)) * (pz >= 0 ? 1 : -1); }
    const l = Math.hypot(x, y, z);
    return [x / l, y / l, z / l];
}

function texelDirections(res) {
    // texel centres of a res x res octahedral table with a one-texel border, row = v (as the native table)
    const out = new Float32Array(3 * (res + 2) * (res + 2));
    for (let i = 0; i < res + 2; ++i)
        for (let j = 0; j < res + 2; ++j)
            out.set(octDecode((j - 0.5) / res, (i - 0.5) / res), 3 * (i * (res + 2) + j));
    return out;
}

function lightBasis(d) {
    const helper = Math.abs(d[1]) < 0.9 ? [0, 1, 0] : [1, 0, 0];
    const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let u = cross(helper, d);
    const l = Math.hypot(u[0], u[1], u[2]);
    u = u.map((x) => x / l);
    return [u, cross(d, u)];
}

class Page {
    constructor(scene, canvas) {
        this.scene = scene;
        const q = new URLSearchParams(location.search);
        const size = (q.get('size') || '').match(/^(\d+)x(\d+)$/);
        this.width = size ? +size[1] : scene.camera.width;
        this.height = size ? +size[2] : scene.camera.height;
        this.tile = +(q.get('shadow') || scene.shadow_size);
        this.unroll = q.get('unroll') === '1';
        this.redrawAll = q.get('redraw') === 'all';        // every shadow map every frame (to measure the saving)
        // weak lights as order-2 SH (default: measured 2.7 x cheaper than the table for 5000 lights, 0.3 % relative
        // RMS from it on the demo scene), or ?weak=table: the octahedral table the native renderer uses
        this.weakSH = q.get('weak') !== 'table';
        // the ground, a shadow catcher (ground.js): its deficit added up over each light's shadow ellipses
        // (default), or ?ground=loop: the light loop at every ground pixel (the same sum, to measure the saving)
        this.groundLoop = q.get('ground') === 'loop';
        this.shCoeffs = Array.from({length: 9}, () => new THREE.Vector3());
        canvas.width = this.width; canvas.height = this.height;
        const r = this.renderer = new THREE.WebGLRenderer({canvas, antialias: false, preserveDrawingBuffer: true,
                                                            alpha: false, powerPreference: 'high-performance'});
        r.setPixelRatio(1);
        r.setSize(this.width, this.height, false);
        r.autoClear = false;
        r.outputColorSpace = THREE.LinearSRGBColorSpace;
        this.floatLinear = r.extensions.has('OES_texture_float_linear');
        this.hdr = new THREE.WebGLRenderTarget(this.width, this.height, {type: THREE.FloatType,
            minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter, depthBuffer: false});
        this.weakTexels = texelDirections(WEAK_RES);
        this.weakTable = new Float32Array(4 * (WEAK_RES + 2) * (WEAK_RES + 2));
        this.weakTexture = new THREE.DataTexture(this.weakTable, WEAK_RES + 2, WEAK_RES + 2, THREE.RGBAFormat,
                                                 THREE.FloatType);
        this.weakTexture.minFilter = this.weakTexture.magFilter =
            this.floatLinear ? THREE.LinearFilter : THREE.NearestFilter;
        // the deficit pass adds into the float target: without float blending the light loop does the ground
        if (!r.extensions.has('EXT_float_blend')) this.groundLoop = true;
        this.atlas = null;
        this.cols = this.rows = 0;
        this.mapDirs = [];                // per tile: the direction its map was drawn for
        // the strong lights the shader is compiled for (a multiple of 8): the server's -n from the start, so that the
        // shaders compile before the first frame (precompile) and not again when it comes
        this.nmax = 8 * Math.ceil(Math.max(1, Math.min(scene.n_strong || 8, 1024)) / 8);
        this.rowsData = new Float32Array(20 * this.nmax);
        this.nWeak = 0;
        this.camera = new THREE.PerspectiveCamera(50, this.width / this.height, 0.1, 1000);
        this.orbit = null;
        this.setCamera(scene.camera.origin, scene.camera.target, scene.camera.fov);
        this.rowsTexture = this.lightRowsTexture();
        const shadowUniforms = {rows: {value: this.rowsTexture}, grid: {value: new THREE.Vector2(1, 1)}};
        this.shadowMaterial = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: SHADOW_VS,
            fragmentShader: NO_COLOUR_FS, uniforms: shadowUniforms, side: THREE.DoubleSide, colorWrite: false});
        this.clearMaterial = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: CLEAR_VS,
            fragmentShader: NO_COLOUR_FS, uniforms: shadowUniforms, side: THREE.DoubleSide, colorWrite: false,
            depthFunc: THREE.AlwaysDepth});
        this.casters = new THREE.Scene();
        this.objects = new THREE.Scene();
        // the G-buffer (GBUF_FS): the objects' points, normals and albedos, and the depth that keeps the nearest
        this.gbuf = new THREE.WebGLRenderTarget(this.width, this.height, {type: THREE.FloatType, count: 3,
            minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter, depthBuffer: true});
        this.gbufMaterials = [];
        for (const o of scene.objects) {
            const m = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: LIT_VS, fragmentShader: GBUF_FS,
                side: THREE.DoubleSide, uniforms: {albedo: {value: new THREE.Vector3(...o.albedo)},
                    eye: {value: new THREE.Vector3()}, isFloor: {value: o.floor ? 1 : 0},
                    floorY: {value: o.floor ? o.vertexData[1] : 0}, camRight: {value: new THREE.Vector3()},
                    camUp: {value: new THREE.Vector3()}, camForward: {value: new THREE.Vector3()},
                    tanHalf: {value: new THREE.Vector2()}, size: {value: new THREE.Vector2(this.width, this.height)}}});
            this.gbufMaterials.push(m);
            const mesh = new THREE.Mesh(geometry(o.vertexData, o.normalData, o.faceData), m);
            mesh.frustumCulled = false;
            mesh.renderOrder = o.bounded ? 0 : 1;
            mesh.userData = {floor: !!o.floor};
            this.objects.add(mesh);
        }
        this.casterMesh = this.instancedCasters(scene.objects.filter((o) => o.casts));
        this.casters.add(this.casterMesh);
        // the light loop over the G-buffer's pixels, into the linear target
        this.lightMaterial = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: QUAD_VS,
            fragmentShader: lightShader(this.nmax, this.unroll), depthTest: false, depthWrite: false, uniforms: {
                atlas: {value: null}, L: {value: this.rowsData}, nStrong: {value: 0},
                grid: {value: new THREE.Vector2(1, 1)}, bias: {value: new THREE.Vector2(...BIAS)},
                tileSize: {value: this.tile}, weakTable: {value: this.weakTexture}, weakRes: {value: WEAK_RES},
                hasWeak: {value: 0}, flatE: {value: new THREE.Vector3()}, invGround: {value: new THREE.Vector3()},
                weakSH: {value: this.weakSH ? 1 : 0}, sh: {value: this.shCoeffs},
                gPos: {value: this.gbuf.textures[0]}, gNormal: {value: this.gbuf.textures[1]},
                gAlbedo: {value: this.gbuf.textures[2]}}});
        this.lightScene = quadScene(this.lightMaterial);
        this.floor = scene.objects.find((o) => o.floor) || null;
        this.footprints = null;
        if (this.floor) {
            const R = scene.bounds.radius * this.tile / (this.tile - 2 * MARGIN);
            this.footprints = new Footprints(this.floor, casterSpheres(scene, 2 * (2 * R / this.tile)), BIAS);
        }
        this.groundE = [0, 0, 0];
        this.dummy = new THREE.OrthographicCamera();
        this.outMaterial = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: QUAD_VS,
            fragmentShader: OUT_FS, depthTest: false, depthWrite: false, uniforms: {
                hdr: {value: this.hdr.texture}, plate: {value: null}, hasPlate: {value: 0}, exposure: {value: 1},
                linearOut: {value: 0},
                camRight: {value: new THREE.Vector3()}, camUp: {value: new THREE.Vector3()},
                camForward: {value: new THREE.Vector3()}, tanHalf: {value: new THREE.Vector2()},
                size: {value: new THREE.Vector2(this.width, this.height)}}});
        this.outScene = quadScene(this.outMaterial);
        this.plateTexture = null;
        this.frame = null;
        this.shadowMapsDrawn = 0;
    }

    lightRowsTexture() {
        // the strong lights' rows (rowsData: 5 RGBA texels a light, row k of the texture = light k)
        const t = new THREE.DataTexture(this.rowsData, 5, this.nmax, THREE.RGBAFormat, THREE.FloatType);
        t.minFilter = t.magFilter = THREE.NearestFilter;
        t.needsUpdate = true;
        return t;
    }

    instancedCasters(casters) {
        // every caster's shadow proxy in one geometry, drawn once per light that moved (per instance: its index);
        // beside it the unit quad that clears those lights' tiles
        let nv = 0, nf = 0;
        for (const o of casters) { nv += o.shadowVertexData.length / 3; nf += o.shadowFaceData.length; }
        const pos = new Float32Array(3 * nv), idx = new Uint32Array(nf);
        let v = 0, f = 0;
        for (const o of casters) {
            pos.set(o.shadowVertexData, 3 * v);
            for (let i = 0; i < o.shadowFaceData.length; ++i) idx[f + i] = o.shadowFaceData[i] + v;
            v += o.shadowVertexData.length / 3; f += o.shadowFaceData.length;
        }
        const make = (positions, index, material) => {
            const g = new THREE.InstancedBufferGeometry();
            g.setAttribute('position', new THREE.BufferAttribute(positions, 3));
            g.setIndex(new THREE.BufferAttribute(index, 1));
            g.setAttribute('light', new THREE.InstancedBufferAttribute(new Float32Array(this.nmax), 1));
            g.instanceCount = 0;
            const m = new THREE.Mesh(g, material);
            m.frustumCulled = false;
            return m;
        };
        const quad = make(new Float32Array([0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0]), new Uint32Array([0, 1, 2, 0, 2, 3]),
                          this.clearMaterial);
        this.tileClear = new THREE.Scene();
        this.tileClear.add(quad);
        this.clearMesh = quad;
        return make(pos, idx, this.shadowMaterial);
    }

    setCamera(origin, target, fov) {
        // CONVENTIONS.md camera: horizontal field of view; near and far as the native renderer fits them
        const c = this.camera;
        c.fov = 2 * Math.atan(Math.tan(fov * PI / 360) * this.height / this.width) * 180 / PI;
        c.position.set(...origin);
        c.up.set(0, 1, 0);
        c.lookAt(new THREE.Vector3(...target));
        let far = 0;
        for (const o of this.scene.objects) {
            const v = o.vertexData;
            for (let i = 0; i < v.length; i += 3)
                far = Math.max(far, Math.hypot(v[i] - origin[0], v[i + 1] - origin[1], v[i + 2] - origin[2]));
        }
        far = far * 1.01 + 1e-3;
        const b = this.scene.bounds;
        const dc = Math.hypot(b.centre[0] - origin[0], b.centre[1] - origin[1], b.centre[2] - origin[2]);
        c.near = Math.max(dc - b.radius, far * 1e-5) * 0.5;
        c.far = far;
        c.updateProjectionMatrix();
        c.updateMatrixWorld();
        this.hfov = fov;
        this.origin = origin.slice();
        this.target = target.slice();
    }

    setLights(f) {
        // strong lights (below the horizon dropped where a ground hides them, as the native renderer does)
        const ground = this.scene.ground;
        const strong = [], weak = [];
        for (let k = 0; k < f.n; ++k) {
            const d = [f.directions[3 * k], f.directions[3 * k + 1], f.directions[3 * k + 2]];
            const l = Math.hypot(d[0], d[1], d[2]);
            if (!(l > 0)) continue;
            const dn = d.map((x) => x / l);
            if (ground && !(dn[1] > 0)) continue;
            (f.strong[k] > 0 ? strong : weak).push([dn, [f.rgb[3 * k], f.rgb[3 * k + 1], f.rgb[3 * k + 2]]]);
        }
        this.strongLights = strong;
        this.updateShadows(strong);
        this.updateWeak(weak);
        // the bare ground's irradiance E_without (strong + weak, no shadow) and each strong light's share of it
        const eu = groundIrradiance(strong), ew = groundIrradiance(weak);
        this.flatE = eu;
        this.invGround = [0, 1, 2].map((i) => (eu[i] + ew[i] > 0 ? 1 / (eu[i] + ew[i]) : 0));
        if (this.footprints && !this.groundLoop) {
            const w = new Float32Array(3 * strong.length);
            strong.forEach(([d, rgb], k) => {
                for (let i = 0; i < 3; ++i) w[3 * k + i] = Math.max(d[1], 0) * rgb[i] * this.invGround[i];
            });
            this.footprints.update(strong.length, this.rowsData, w, this.cols);
        }
    }

    layout(n) {
        const cols = Math.max(1, Math.ceil(Math.sqrt(n))), rows = Math.max(1, Math.ceil(n / cols));
        if (this.atlas && cols === this.cols && rows === this.rows) return;
        if (this.atlas) this.atlas.dispose();
        const depth = new THREE.DepthTexture(cols * this.tile, rows * this.tile, THREE.UnsignedIntType);
        depth.compareFunction = THREE.LessEqualCompare;
        depth.minFilter = depth.magFilter = THREE.LinearFilter;     // hardware PCF, as the native renderer
        this.atlas = new THREE.WebGLRenderTarget(cols * this.tile, rows * this.tile, {depthTexture: depth,
            depthBuffer: true, type: THREE.UnsignedByteType, minFilter: THREE.NearestFilter,
            magFilter: THREE.NearestFilter});
        this.cols = cols; this.rows = rows;
        this.mapDirs = [];
    }

    updateShadows(lights) {
        const n = lights.length;
        const r = this.renderer;
        if (n === 0) { this.nStrong = 0; this.shadowMapsDrawn = 0; this.rowsData.fill(0); this.count = 0; return; }
        this.layout(n);
        const c = this.scene.bounds.centre, R = this.scene.bounds.radius * this.tile / (this.tile - 2 * MARGIN);
        if (n > this.nmax) {                       // a longer unrolled shader (lights a multiple of 8)
            this.nmax = 8 * Math.ceil(n / 8);
            const rows = new Float32Array(20 * this.nmax);
            rows.set(this.rowsData);
            this.rowsData = rows;
            const m = this.lightMaterial;
            m.fragmentShader = lightShader(this.nmax, this.unroll);
            m.uniforms.L.value = this.rowsData;
            m.needsUpdate = true;
            this.rowsTexture.dispose();
            this.rowsTexture = this.shadowMaterial.uniforms.rows.value = this.lightRowsTexture();
            for (const mesh of [this.casterMesh, this.clearMesh])
                mesh.geometry.setAttribute('light', new THREE.InstancedBufferAttribute(new Float32Array(this.nmax), 1));
        }
        if (this.count !== n) { this.rowsData.fill(0); this.mapDirs = []; this.count = n; }
        const all = this.mapDirs.length !== n || this.redrawAll;
        const cosTol = Math.cos(TOLERANCE / this.tile);
        const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        const redraw = [];
        for (let k = 0; k < n; ++k) {
            const [d, rgb] = lights[k];
            const o = 20 * k;
            if (all || dot(d, this.mapDirs[k]) < cosTol) {
                const [u, v] = lightBasis(d);
                this.rowsData.set([u[0] / (2 * R), u[1] / (2 * R), u[2] / (2 * R), 0.5 - dot(u, c) / (2 * R),
                                   v[0] / (2 * R), v[1] / (2 * R), v[2] / (2 * R), 0.5 - dot(v, c) / (2 * R),
                                   -d[0] / (2 * R), -d[1] / (2 * R), -d[2] / (2 * R), 0.5 + dot(d, c) / (2 * R)], o);
                this.mapDirs[k] = d;
                redraw.push(k);
            }
            this.rowsData.set([d[0], d[1], d[2], k % this.cols, rgb[0], rgb[1], rgb[2], Math.floor(k / this.cols)],
                              o + 12);
        }
        this.nStrong = n;
        this.rowsTexture.needsUpdate = true;
        if (redraw.length) {
            const t = this.atlas;
            r.setRenderTarget(t);
            if (all) r.clear(false, true, false);
            this.shadowMaterial.uniforms.grid.value.set(this.cols, this.rows);
            for (const mesh of all ? [this.casterMesh] : [this.clearMesh, this.casterMesh]) {
                const a = mesh.geometry.attributes.light;
                a.array.set(redraw);
                a.needsUpdate = true;
                mesh.geometry.instanceCount = redraw.length;
            }
            if (!all) r.render(this.tileClear, this.dummy);
            r.render(this.casters, this.dummy);
        }
        this.shadowMapsDrawn = redraw.length;
    }

    updateWeak(lights) {
        // the weak lights' irradiance at every texel of the octahedral table (its border included), summed
        // exactly over the lights; the shader interpolates between texels (as the native renderer's table)
        const n = lights.length;
        this.nWeak = n;
        if (this.weakSH) { this.updateSH(lights); return; }
        const table = this.weakTable, dirs = this.weakTexels, m = dirs.length / 3;
        table.fill(0);
        for (let j = 0; j < n; ++j) {
            const [d, rgb] = lights[j];
            const dx = d[0], dy = d[1], dz = d[2], r = rgb[0], g = rgb[1], b = rgb[2];
            for (let t = 0, o = 0; t < m; ++t, o += 4) {
                const c = dirs[3 * t] * dx + dirs[3 * t + 1] * dy + dirs[3 * t + 2] * dz;
                if (c > 0) { table[o] += c * r; table[o + 1] += c * g; table[o + 2] += c * b; }
            }
        }
        this.weakTexture.needsUpdate = true;
    }

    updateSH(lights) {
        // E(n) = sum_j max(0, n.d_j) rgb_j ~ sum_{l <= 2} A_l sum_m L_lm Y_lm(n), L_lm = sum_j rgb_j Y_lm(d_j),
        // A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4 (Ramamoorthi and Hanrahan 2001)
        const c = Array.from({length: 9}, () => [0, 0, 0]);
        for (const [d, rgb] of lights) {
            const [x, y, z] = d;
            const Y = [0.282095, 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y, 1.092548 * y * z,
                       0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y)];
            for (let i = 0; i < 9; ++i) { c[i][0] += rgb[0] * Y[i]; c[i][1] += rgb[1] * Y[i]; c[i][2] += rgb[2] * Y[i]; }
        }
        const A = [PI, 2 * PI / 3, 2 * PI / 3, 2 * PI / 3, PI / 4, PI / 4, PI / 4, PI / 4, PI / 4];
        for (let i = 0; i < 9; ++i) this.shCoeffs[i].set(A[i] * c[i][0], A[i] * c[i][1], A[i] * c[i][2]);
    }

    async setPlate(blob) {
        if (!blob) return;
        const bitmap = await createImageBitmap(blob);
        if (this.plateTexture) this.plateTexture.dispose();
        const t = new THREE.Texture(bitmap);
        t.flipY = false;
        t.colorSpace = THREE.NoColorSpace;
        t.minFilter = THREE.LinearFilter;
        t.generateMipmaps = false;
        t.wrapS = THREE.RepeatWrapping;
        t.needsUpdate = true;
        this.plateTexture = t;
    }

    drawLinear() {
        // the G-buffer of the objects (and of the ground where the light loop does it), then the light loop over its
        // pixels into the linear target (objects alpha 1), then the ground's shadow-catcher deficit (alpha 0) over
        // the ground pixels the objects leave
        const r = this.renderer;
        for (const m of this.gbufMaterials) {
            m.uniforms.eye.value.copy(this.camera.position);
            m.uniforms.size.value.set(this.width, this.height);
            this.cameraBasis(m.uniforms);
        }
        const loop = this.groundLoop || !this.footprints;
        for (const m of this.objects.children) m.visible = loop || !m.userData.floor;
        r.setRenderTarget(this.gbuf);
        r.setClearColor(0x000000, 0);
        r.clear(true, true, false);
        r.render(this.objects, this.camera);
        for (const m of this.objects.children) m.visible = true;
        const u = this.lightMaterial.uniforms;
        u.atlas.value = this.atlas ? this.atlas.depthTexture : null;
        u.grid.value.set(this.cols || 1, this.rows || 1);
        u.hasWeak.value = this.nWeak > 0 ? 1 : 0;
        u.nStrong.value = this.nStrong || 0;
        u.flatE.value.set(...(this.flatE || [0, 0, 0]));
        u.invGround.value.set(...(this.invGround || [0, 0, 0]));
        r.setRenderTarget(this.hdr);
        r.clear(true, false, false);
        r.render(this.lightScene, this.dummy);
        if (this.profile) this.lapObjects = this.syncTime(this.hdr);
        if (loop || !this.atlas || !this.footprints.quads) return;
        const f = this.footprints.material.uniforms;
        f.atlas.value = this.atlas.depthTexture;
        f.gPos.value = this.gbuf.textures[0];
        f.grid.value.set(this.cols, this.rows);
        f.tileSize.value = this.tile;
        f.eye.value.copy(this.camera.position);
        f.size.value.set(this.width, this.height);
        this.cameraBasis(f);
        r.render(this.footprints.scene, this.camera);
    }

    cameraBasis(u) {
        const e = this.camera.matrixWorld.elements;
        u.camRight.value.set(e[0], e[1], e[2]);
        u.camUp.value.set(e[4], e[5], e[6]);
        u.camForward.value.set(-e[8], -e[9], -e[10]);
        const tx = Math.tan(this.hfov * PI / 360);
        u.tanHalf.value.set(tx, tx * this.height / this.width);
    }

    drawOutput(ev) {
        const r = this.renderer, u = this.outMaterial.uniforms;
        this.cameraBasis(u);
        u.exposure.value = Math.pow(2, ev);
        u.plate.value = this.plateTexture;
        u.hasPlate.value = this.plateTexture ? 1 : 0;
        r.setRenderTarget(null);
        r.render(this.outScene, this.dummy);
    }

    sync(target) {
        // wait until the GPU has drawn: read one pixel back (WebGL has no fence one can wait on synchronously)
        const r = this.renderer, gl = r.getContext();
        r.setRenderTarget(target || null);
        if (target && target.texture.type === THREE.FloatType)
            gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.FLOAT, new Float32Array(4));
        else
            gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
    }

    precompile() {
        // every program of the page, compiled while the first frame is on its way
        const r = this.renderer;
        r.compile(this.objects, this.camera);
        r.compile(this.lightScene, this.dummy);
        r.compile(this.casters, this.dummy);
        r.compile(this.tileClear, this.dummy);
        if (this.footprints) r.compile(this.footprints.scene, this.camera);
        r.compile(this.outScene, this.dummy);
    }

    syncTime(target) {
        this.sync(target);
        return performance.now();
    }

    draw(f) {
        // with profile set, the milliseconds of each pass (each ended by a read-back) go to this.times
        const t0 = performance.now();
        this.setLights(f);
        const t1 = this.profile ? this.syncTime(this.atlas) : 0;
        this.drawLinear();
        const t2 = this.profile ? this.syncTime(this.hdr) : 0;
        this.drawOutput(f.ev);
        this.sync(null);
        const t3 = performance.now(), quads = this.footprints ? this.footprints.quads : 0;
        this.times = this.profile ? {lights: t1 - t0, objects: this.lapObjects - t1, ground: t2 - this.lapObjects,
                                     output: t3 - t2, maps: this.shadowMapsDrawn, quads}
            : {total: t3 - t0, maps: this.shadowMapsDrawn, quads};
    }

    readComposite() {
        // the output pass's linear radiance (objects, the plate darkened by the shadow catcher), float32 RGBA
        if (!this.compositeTarget)
            this.compositeTarget = new THREE.WebGLRenderTarget(this.width, this.height, {type: THREE.FloatType,
                minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter, depthBuffer: false});
        const u = this.outMaterial.uniforms;
        u.linearOut.value = 1;
        this.renderer.setRenderTarget(this.compositeTarget);
        this.renderer.render(this.outScene, this.dummy);
        u.linearOut.value = 0;
        const px = new Float32Array(this.width * this.height * 4);
        this.renderer.readRenderTargetPixels(this.compositeTarget, 0, 0, this.width, this.height, px);
        this.renderer.setRenderTarget(null);
        return px;
    }

    readLinear() {
        const px = new Float32Array(this.width * this.height * 4);
        this.renderer.readRenderTargetPixels(this.hdr, 0, 0, this.width, this.height, px);
        return px;
    }
}

function drawMap(canvas, bitmap, f) {
    const g = canvas.getContext('2d');
    const w = canvas.width, h = canvas.height;
    if (bitmap) g.drawImage(bitmap, 0, 0, w, h); else { g.fillStyle = '#000'; g.fillRect(0, 0, w, h); }
    for (let k = 0; k < f.n; ++k) {
        const x = f.directions[3 * k], y = f.directions[3 * k + 1], z = f.directions[3 * k + 2];
        let u = Math.atan2(x, -z) / (2 * PI);
        u -= Math.floor(u);
        const v = Math.acos(Math.max(-1, Math.min(1, y))) / PI;
        const s = f.strong[k] > 0;
        g.fillStyle = s ? '#ff3030' : 'rgba(80,200,255,0.5)';
        g.fillRect(u * w - (s ? 1.5 : 0.5), v * h - (s ? 1.5 : 0.5), s ? 3 : 1, s ? 3 : 1);
    }
}

function base64(bytes) {
    let s = '';
    for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
    return btoa(s);
}

async function main() {
    const api = window.envlights = {drawn: [], reports: [], steps: [], status: 'connecting', message: '', waiting: [], frames: 0,
                                    received: 0};
    const notify = () => { const w = api.waiting; api.waiting = []; for (const fn of w) fn(); };
    api.nextDrawn = () => new Promise((resolve) => api.waiting.push(resolve));
    api.waitDrawn = async (k) => {                   // resolves when k more frames are drawn (or the source ends)
        const target = api.drawn.length + k;
        while (api.drawn.length < target && (api.status === 'running' || api.status === 'connecting'))
            await api.nextDrawn();
        return api.drawn.length;
    };
    api.whenEnded = async () => {
        while (!(api.status !== 'running' && api.status !== 'connecting' && !api.pending && !api.busy))
            await api.nextDrawn();
        return api.status;
    };
    performance.mark('main');
    const scene = parseScene(await (await fetch('scene.bin')).arrayBuffer());
    performance.mark('scene');
    const page = new Page(scene, $('canvas'));
    performance.mark('page');
    api.page = page;
    page.profile = new URLSearchParams(location.search).has('profile');
    api.readLinear = () => base64(new Uint8Array(page.readLinear().buffer));
    api.readComposite = () => base64(new Uint8Array(page.readComposite().buffer));
    api.size = () => [page.width, page.height];
    api.setCamera = (origin, target, fov) => { page.setCamera(origin, target, fov); };
    api.lastFrame = () => page.frame && {frame: page.frame.frame, n: page.frame.n,
        directions: Array.from(page.frame.directions), rgb: Array.from(page.frame.rgb),
        strong: Array.from(page.frame.strong), ev: page.frame.ev};
    // draw a given light set (tests, the bench): {directions: [x, y, z, ...], rgb: [...], strong: [1, 0, ...]}
    api.drawSet = (set) => {
        const n = set.strong.length;
        const f = {frame: -1, n, nStrong: set.strong.filter((s) => s > 0).length, ev: set.ev || 0, fps: 0,
                   directions: new Float32Array(set.directions), rgb: new Float32Array(set.rgb),
                   strong: new Float32Array(set.strong), captureTime: 0, plate: null, flags: 0};
        page.draw(f);
        return page.times;
    };
    api.redraw = () => { if (page.frame) { page.draw(page.frame); } return api.drawn.length; };
    installOrbit(page, api);
    if (new URLSearchParams(location.search).has('nows')) { setReady(); return; }   // drawSet only
    const ws = new WebSocket(`ws://${location.host}/ws`);
    ws.binaryType = 'arraybuffer';
    api.socket = ws;
    page.precompile();
    let bitmap = null;
    const times = [];
    const drawPending = async () => {
        if (api.busy) return;
        api.busy = true;
        try {
            while (api.pending) {
                const f = api.pending;
                api.pending = null;
                if (page.frame && f.frame <= page.frame.frame) {                         // never out of order
                    if (ws.readyState === 1) ws.send(JSON.stringify({type: 'skipped', frame: f.frame}));
                    continue;
                }
                const tp = performance.now();
                await page.setPlate(f.plate);
                if (f.plate) bitmap = page.plateTexture.image;
                const t0 = performance.now();
                page.draw(f);
                if (api.drawn.length === 0) performance.mark('first-drawn');
                const ms = performance.now() - t0;
                const now = (performance.timeOrigin + performance.now()) / 1000;
                page.frame = f;
                api.drawn.push(f.frame);
                api.reports.push([f.frame, f.captureTime, now, ms]);
                if (api.reports.length > 4096) api.reports.shift();
                times.push(performance.now());
                while (times.length > 30) times.shift();
                const fps = times.length > 1 ? 1000 * (times.length - 1) / (times[times.length - 1] - times[0]) : 0;
                const latency = 1000 * (now - f.captureTime);
                api.last = {frame: f.frame, ms, latency, fps, times: page.times};
                $('info').textContent = `frame ${f.frame} · ${f.nStrong} shadowed + ${f.n - f.nStrong} weak lights · ` +
                    `stream ${f.fps.toFixed(1)} fps · page ${fps.toFixed(1)} fps · latency ${latency.toFixed(0)} ms`;
                const tm = performance.now();
                drawMap($('map'), bitmap, f);
                api.steps.push([t0 - tp, ms, performance.now() - tm]);   // plate decode, draw, lights' map (ms)
                if (api.steps.length > 4096) api.steps.shift();
                if (ws.readyState === 1)
                    ws.send(JSON.stringify({type: 'drawn', frame: f.frame, capture_time: f.captureTime,
                                            drawn_time: now, ms}));
                notify();
            }
        } finally {
            api.busy = false;
            notify();
        }
    };
    ws.onmessage = (event) => {
        if (typeof event.data === 'string') {
            let msg;
            try { msg = JSON.parse(event.data); } catch (e) { return; }
            if (msg.type === 'hello') { api.status = 'running'; $('info').textContent = 'waiting for the first frame'; }
            if (msg.type === 'status') {
                api.status = msg.state; api.message = msg.message;
                $('status').textContent = `source ${msg.state}: ${msg.message}`;
                $('status').className = msg.state;
                notify();
            }
            return;
        }
        const f = decodeFrame(event.data);
        if (!f) return;
        api.received += 1;
        api.pending = f;                      // newest frame wins
        drawPending();
    };
    ws.onclose = () => {
        if (api.status === 'running' || api.status === 'connecting') {
            api.status = 'closed';
            $('status').textContent = 'the server closed the connection';
            $('status').className = 'failed';
        }
        notify();
    };
    setReady();
}

// the page's script has set up (or failed): window.envlights.ready, and the event 'envlights-ready' for whoever
// waits on it (whenReady below: tests and the bench wait on the event, not by polling)
function setReady() {
    if (window.envlights) window.envlights.ready = true;
    window.dispatchEvent(new Event('envlights-ready'));
}

function installOrbit(page, api) {
    const canvas = page.renderer.domElement;
    let drag = null;
    const sph = () => {
        const o = page.origin, t = page.target;
        const v = [o[0] - t[0], o[1] - t[1], o[2] - t[2]];
        const r = Math.hypot(v[0], v[1], v[2]);
        return {r, az: Math.atan2(v[0], v[2]), el: Math.asin(v[1] / r)};
    };
    const apply = (s) => {
        const t = page.target;
        const el = Math.max(-1.5, Math.min(1.5, s.el));
        page.setCamera([t[0] + s.r * Math.cos(el) * Math.sin(s.az), t[1] + s.r * Math.sin(el),
                        t[2] + s.r * Math.cos(el) * Math.cos(s.az)], t, page.hfov);
        if (page.frame && !api.busy) { page.drawLinear(); page.drawOutput(page.frame.ev); }
    };
    canvas.addEventListener('pointerdown', (e) => { drag = {x: e.clientX, y: e.clientY, s: sph()}; });
    window.addEventListener('pointerup', () => { drag = null; });
    window.addEventListener('pointermove', (e) => {
        if (!drag) return;
        const s = drag.s;
        apply({r: s.r, az: s.az - (e.clientX - drag.x) * 0.01, el: s.el + (e.clientY - drag.y) * 0.01});
    });
    canvas.addEventListener('wheel', (e) => {
        e.preventDefault();
        const s = sph();
        s.r *= Math.exp(e.deltaY * 0.001);
        apply(s);
    }, {passive: false});
}

main().catch((e) => {
    if (window.envlights) { window.envlights.status = 'error'; window.envlights.message = String(e); }
    document.getElementById('status').textContent = 'error: ' + e;
    console.error(e);
    window.dispatchEvent(new Event('envlights-ready'));
});
