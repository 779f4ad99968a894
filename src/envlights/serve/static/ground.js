// envlights serve: the ground as a shadow catcher (differential rendering, as `envlights composite` does).
//
// The ground is not shaded: the page keeps the frame's plate there and darkens it by the fraction of the ground's
// light the objects take away, ratio = clamp(E_with / E_without, 0, 1) per channel (envlights/render/gl/
// _composite.py), E_without = sum_k max(0, d_k.y) rgb_k over the strong and the weak lights (the bare ground, no
// shadow), E_with the same with each strong light's visibility from the shadow atlas (weak lights cast none on
// the page). What the page draws into its linear target on the ground is the deficit
//     D = 1 - ratio = sum_k w_k (1 - vis_k),   w_k = max(0, d_k.y) rgb_k / E_without,
// added up light by light (blending ONE, ONE) over the only ground pixels where light k can be shadowed: the
// ellipse where the cylinder of light k's direction around an object's bounding sphere (widened by the PCF filter's
// reach) meets the ground. Each pixel of an ellipse is counted once per light: an object's ellipse skips the pixels
// an earlier object's ellipse of the same light holds, and every shadow of light k lies in the union of its
// ellipses (a caster is inside its sphere), so the sum is the one the per-pixel loop over all lights gives, but its
// work is the shadows' area, not every ground pixel times every light.
import * as THREE from './three.module.js';

//: Objects tested one by one in the shader; a scene with more bounded casters uses one sphere around them all.
export const MAX_SPHERES = 16;

const FOOTPRINT_VS = `
in vec4 row0;
in vec4 row1;
in vec4 row2;
in vec4 info;                        // tile column, tile row, object index, 0
in vec4 weight;                      // w_k (rgb), d_k.y
flat out vec4 r0;
flat out vec4 r1;
flat out vec4 r2;
flat out vec4 vInfo;
flat out vec4 vWeight;
void main() {
    r0 = row0; r1 = row1; r2 = row2; vInfo = info; vWeight = weight;
    gl_Position = projectionMatrix * viewMatrix * vec4(position, 1.0);
}`;

const FOOTPRINT_FS = `
precision highp float;
precision highp sampler2DShadow;
uniform sampler2DShadow atlas;
uniform vec2 grid;
uniform vec2 bias;
uniform float tileSize;
uniform vec4 spheres[${MAX_SPHERES}];   // centre, radius (the PCF margin included)
uniform vec4 rect;                   // the ground's extent: x0, z0, x1, z1
uniform float floorY;
uniform vec3 eye, camRight, camUp, camForward;
uniform vec2 tanHalf;
uniform vec2 size;
uniform highp sampler2D gPos;        // the page's G-buffer points: w = 1 where an object hides the ground
flat in vec4 r0;
flat in vec4 r1;
flat in vec4 r2;
flat in vec4 vInfo;
flat in vec4 vWeight;
out vec4 colour;

bool shaded(int j, vec3 p, vec3 d) {  // the line from p towards the light passes through sphere j
    vec3 v = spheres[j].xyz - p;
    float t = dot(v, d);
    vec3 q = v - t * d;
    return t > -spheres[j].w && dot(q, q) <= spheres[j].w * spheres[j].w;
}

void main() {
    if (texelFetch(gPos, ivec2(gl_FragCoord.xy), 0).w > 0.0) discard;
    // the exact point of the plane under the pixel centre (interpolating over a huge quad drifts by texels)
    vec2 ndc = 2.0 * gl_FragCoord.xy / size - 1.0;
    vec3 ray = camForward + ndc.x * tanHalf.x * camRight + ndc.y * tanHalf.y * camUp;
    vec3 p = eye + ray * ((floorY - eye.y) / ray.y);
    if (p.x < rect.x || p.z < rect.y || p.x > rect.z || p.z > rect.w) discard;
    // the light's direction from its map's third row (-d / 2R): the rows are those of the lit pass
    vec3 d = normalize(-r2.xyz);
    int own = int(vInfo.z + 0.5);
    if (!shaded(own, p, d)) discard;
    for (int j = 0; j < own; ++j) if (shaded(j, p, d)) discard;
    vec4 P = vec4(p, 1.0);
    vec3 a = vec3(dot(r0, P), dot(r1, P), dot(r2, P));
    if (a.x < 0.0 || a.x > 1.0 || a.y < 0.0 || a.y > 1.0) discard;
    float c = vWeight.w;
    float tan_theta = min(sqrt(max(1.0 - c * c, 0.0)) / max(c, 1e-4), 10.0);
    float vis = texture(atlas, vec3((vInfo.xy + a.xy) / grid,
                                    min(a.z - (bias.x + bias.y * tan_theta) / tileSize, 1.0)));
    colour = vec4(vWeight.rgb * (1.0 - vis), 0.0);
}`;

function boundingSphere(v) {
    let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < v.length; i += 3)
        for (let a = 0; a < 3; ++a) { lo[a] = Math.min(lo[a], v[i + a]); hi[a] = Math.max(hi[a], v[i + a]); }
    const c = [0, 1, 2].map((a) => 0.5 * (lo[a] + hi[a]));
    let r = 0;
    for (let i = 0; i < v.length; i += 3) r = Math.max(r, Math.hypot(v[i] - c[0], v[i + 1] - c[1], v[i + 2] - c[2]));
    return [c, r];
}

// The spheres of the shadow casters (their shadow proxies, what the atlas holds), each widened by `margin`
// (world units: the PCF filter's reach); more than MAX_SPHERES: one sphere, the scene's bounds.
export function casterSpheres(scene, margin) {
    const casters = scene.objects.filter((o) => o.casts);
    let out = casters.map((o) => boundingSphere(o.shadowVertexData));
    if (out.length > MAX_SPHERES) out = [[scene.bounds.centre, scene.bounds.radius]];
    return out.map(([c, r]) => [c, r + margin]);
}

export class Footprints {
    // The deficit pass of the ground `floor` (an object of the scene header) for the casters' `spheres`.
    constructor(floor, spheres, bias) {
        const v = floor.vertexData;
        let x0 = Infinity, x1 = -Infinity, z0 = Infinity, z1 = -Infinity;
        for (let i = 0; i < v.length; i += 3) {
            x0 = Math.min(x0, v[i]); x1 = Math.max(x1, v[i]); z0 = Math.min(z0, v[i + 2]); z1 = Math.max(z1, v[i + 2]);
        }
        this.floorY = v[1];
        this.spheres = spheres;
        const sph = Array.from({length: MAX_SPHERES}, (_, j) => new THREE.Vector4(...(spheres[j] ?
            [...spheres[j][0], spheres[j][1]] : [0, -1e30, 0, 0])));
        this.material = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: FOOTPRINT_VS,
            fragmentShader: FOOTPRINT_FS, side: THREE.DoubleSide, depthWrite: false, depthTest: false, blending: THREE.CustomBlending, blendEquation: THREE.AddEquation,
            blendSrc: THREE.OneFactor, blendDst: THREE.OneFactor, blendSrcAlpha: THREE.ZeroFactor,
            blendDstAlpha: THREE.OneFactor,
            uniforms: {atlas: {value: null}, grid: {value: new THREE.Vector2(1, 1)},
                       bias: {value: new THREE.Vector2(...bias)}, tileSize: {value: 256}, spheres: {value: sph},
                       rect: {value: new THREE.Vector4(x0, z0, x1, z1)}, floorY: {value: this.floorY},
                       eye: {value: new THREE.Vector3()}, camRight: {value: new THREE.Vector3()},
                       camUp: {value: new THREE.Vector3()}, camForward: {value: new THREE.Vector3()},
                       tanHalf: {value: new THREE.Vector2()}, size: {value: new THREE.Vector2()}, gPos: {value: null}}});
        this.geometry = new THREE.BufferGeometry();
        this.mesh = new THREE.Mesh(this.geometry, this.material);
        this.mesh.frustumCulled = false;
        this.scene = new THREE.Scene();
        this.scene.add(this.mesh);
        this.capacity = 0;
        this.quads = 0;
        this.skipped = 0;
        this.keepAll = false;            // true: every light's ellipses, the negligible ones too (to measure)
    }

    // One quad per (strong light, object): the bounding rectangle on the ground of the ellipse where the cylinder
    // of radius r about the sphere's centre c along d meets the plane (centre c - d (c.y - h) / d.y, half-axes
    // r / d.y along d's horizontal part and r across). rows: the lit pass's light rows (20 floats a light);
    // weights: w_k (3 a light); cols: the atlas's columns.
    update(n, rows, weights, cols) {
        const S = this.spheres.length, quads = [];
        const skip = this.keepAll ? new Set() : negligible(n, weights);
        this.skipped = skip.size;
        for (let k = 0; k < n; ++k) {
            const o = 20 * k, d = [rows[o + 12], rows[o + 13], rows[o + 14]];
            const w = [weights[3 * k], weights[3 * k + 1], weights[3 * k + 2]];
            if (!(d[1] > 0) || !(w[0] > 0 || w[1] > 0 || w[2] > 0) || skip.has(k)) continue;
            let ex = d[0], ez = d[2];
            const l = Math.hypot(ex, ez);
            if (l > 1e-9) { ex /= l; ez /= l; } else { ex = 1; ez = 0; }
            for (let j = 0; j < S; ++j) {
                const [c, r] = this.spheres[j];
                const t = (c[1] - this.floorY) / d[1];
                const qx = c[0] - d[0] * t, qz = c[2] - d[2] * t, along = r / d[1];
                quads.push([k, j, qx, qz, ex * along, ez * along, -ez * r, ex * r, w, d[1]]);
            }
        }
        const m = quads.length;
        if (m > this.capacity) {
            this.capacity = Math.max(m, 2 * this.capacity, 64);
            const g = this.geometry, cap = 4 * this.capacity;
            g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * cap), 3));
            for (const name of ['row0', 'row1', 'row2', 'info', 'weight'])
                g.setAttribute(name, new THREE.BufferAttribute(new Float32Array(4 * cap), 4));
            const index = new Uint32Array(6 * this.capacity);
            for (let i = 0; i < this.capacity; ++i) index.set([4 * i, 4 * i + 1, 4 * i + 2, 4 * i, 4 * i + 2, 4 * i + 3], 6 * i);
            g.setIndex(new THREE.BufferAttribute(index, 1));
        }
        const g = this.geometry, a = g.attributes;
        const pos = a.position.array, r0 = a.row0.array, r1 = a.row1.array, r2 = a.row2.array;
        const info = a.info.array, wt = a.weight.array;
        for (let i = 0; i < m; ++i) {
            const [k, j, qx, qz, ax, az, bx, bz, w, dy] = quads[i], o = 20 * k;
            const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]];
            for (let v = 0; v < 4; ++v) {
                const [s, u] = corners[v], x = 4 * i + v;
                pos.set([qx + s * ax + u * bx, this.floorY, qz + s * az + u * bz], 3 * x);
                r0.set(rows.subarray(o, o + 4), 4 * x);
                r1.set(rows.subarray(o + 4, o + 8), 4 * x);
                r2.set(rows.subarray(o + 8, o + 12), 4 * x);
                info.set([k % cols, Math.floor(k / cols), j, 0], 4 * x);
                wt.set([w[0], w[1], w[2], dy], 4 * x);
            }
        }
        for (const name of ['position', 'row0', 'row1', 'row2', 'info', 'weight']) a[name].needsUpdate = true;
        g.setDrawRange(0, 6 * m);
        this.quads = m;
    }
}

// The lights whose shadows together darken the ground by at most NEGLIGIBLE (in the ratio E_with / E_without, every
// channel): the deficit is sum_k w_k (1 - vis_k) <= sum_k w_k, so leaving out the lights of smallest w_k while
// their w add up to at most NEGLIGIBLE changes the ratio by at most that -- one step of the 8-bit plate it darkens.
// They are the low lights, whose long shadows are most of the pass's pixels.
export const NEGLIGIBLE = 1 / 255;

export function negligible(n, weights) {
    const order = Array.from({length: n}, (_, k) => k);
    const big = (k) => Math.max(weights[3 * k], weights[3 * k + 1], weights[3 * k + 2]);
    order.sort((a, b) => big(a) - big(b));
    const out = new Set(), sum = [0, 0, 0];
    for (const k of order) {
        for (let i = 0; i < 3; ++i) sum[i] += Math.max(weights[3 * k + i], 0);
        if (Math.max(sum[0], sum[1], sum[2]) > NEGLIGIBLE) break;
        out.add(k);
    }
    return out;
}

// The ground's irradiance without shadows, sum_k max(0, d_k.y) rgb_k, of [[d, rgb], ...].
export function groundIrradiance(lights) {
    const e = [0, 0, 0];
    for (const [d, rgb] of lights) for (let i = 0; i < 3; ++i) e[i] += Math.max(d[1], 0) * rgb[i];
    return e;
}

// GLSL: the inverse of the page's tone curve (sRGB OETF, then Narkowicz's ACES fit), display value -> exposed
// linear value; aces(x) = y solved for x: (2.51 - 2.43 y) x^2 + (0.03 - 0.59 y) x - 0.14 y = 0 (y <= 1: the fit
// reaches 1 at x = 7.24, so every display value has its linear value).
export const UNTONEMAP = `
vec3 srgb_decode(vec3 y) {
    return mix(y / 12.92, pow((y + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), y));
}
vec3 aces_inverse(vec3 y) {
    y = clamp(y, 0.0, 1.0);
    vec3 a = 2.51 - 2.43 * y, b = 0.03 - 0.59 * y, c = -0.14 * y;
    return (-b + sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a);
}`;
