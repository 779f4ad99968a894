// envlights serve: the weak (unshadowed) lights' irradiance for the page's light loop, either as order-2 spherical
// harmonics (default) or as the octahedral table the native renderer uses (envlights/render/gl/_weak.py).
import * as THREE from './three.module.js';

export const WEAK_RES = 32;        // texels per side of the weak table
const PI = Math.PI;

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

export class WeakLights {
    // sh: true for the harmonics (the light loop's uniform sh), false for the table (texture, filtered linearly
    // where float textures filter: floatLinear)
    constructor(sh, floatLinear) {
        this.sh = sh;
        this.n = 0;
        this.ground = [0, 0, 0];
        this.coefficients = Array.from({length: 9}, () => new THREE.Vector3());
        this.texels = texelDirections(WEAK_RES);
        this.table = new Float32Array(4 * (WEAK_RES + 2) * (WEAK_RES + 2));
        this.texture = new THREE.DataTexture(this.table, WEAK_RES + 2, WEAK_RES + 2, THREE.RGBAFormat,
                                             THREE.FloatType);
        this.texture.minFilter = this.texture.magFilter = floatLinear ? THREE.LinearFilter : THREE.NearestFilter;
    }

    update(dirs, rgb, n) {
        // the first n lights of dirs (unit directions) and rgb, 3 floats each; also their irradiance of the bare
        // ground (normal +y): ground = sum_j max(0, d_j.y) rgb_j
        this.n = n;
        const e = [0, 0, 0];
        for (let j = 0; j < n; ++j) {
            const y = dirs[3 * j + 1];
            if (y > 0) { e[0] += y * rgb[3 * j]; e[1] += y * rgb[3 * j + 1]; e[2] += y * rgb[3 * j + 2]; }
        }
        this.ground = e;
        if (this.sh) this.updateSH(dirs, rgb, n); else this.updateTable(dirs, rgb, n);
    }

    updateTable(dirs, rgb, n) {
        // the weak lights' irradiance at every texel of the octahedral table (its border included), summed
        // exactly over the lights; the shader interpolates between texels (as the native renderer's table)
        const table = this.table, tex = this.texels, m = tex.length / 3;
        table.fill(0);
        for (let j = 0; j < n; ++j) {
            const dx = dirs[3 * j], dy = dirs[3 * j + 1], dz = dirs[3 * j + 2];
            const r = rgb[3 * j], g = rgb[3 * j + 1], b = rgb[3 * j + 2];
            for (let t = 0, o = 0; t < m; ++t, o += 4) {
                const c = tex[3 * t] * dx + tex[3 * t + 1] * dy + tex[3 * t + 2] * dz;
                if (c > 0) { table[o] += c * r; table[o + 1] += c * g; table[o + 2] += c * b; }
            }
        }
        this.texture.needsUpdate = true;
    }

    updateSH(dirs, rgb, n) {
        // E(n) = sum_j max(0, n.d_j) rgb_j ~ sum_{l <= 2} A_l sum_m L_lm Y_lm(n), L_lm = sum_j rgb_j Y_lm(d_j),
        // A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4 (Ramamoorthi and Hanrahan 2001)
        const c = new Float64Array(27), Y = new Float64Array(9);
        for (let j = 0; j < n; ++j) {
            const x = dirs[3 * j], y = dirs[3 * j + 1], z = dirs[3 * j + 2];
            Y[0] = 0.282095; Y[1] = 0.488603 * y; Y[2] = 0.488603 * z; Y[3] = 0.488603 * x;
            Y[4] = 1.092548 * x * y; Y[5] = 1.092548 * y * z; Y[6] = 0.315392 * (3 * z * z - 1);
            Y[7] = 1.092548 * x * z; Y[8] = 0.546274 * (x * x - y * y);
            const r = rgb[3 * j], g = rgb[3 * j + 1], b = rgb[3 * j + 2];
            for (let i = 0; i < 9; ++i) { c[3 * i] += r * Y[i]; c[3 * i + 1] += g * Y[i]; c[3 * i + 2] += b * Y[i]; }
        }
        const A = [PI, 2 * PI / 3, 2 * PI / 3, 2 * PI / 3, PI / 4, PI / 4, PI / 4, PI / 4, PI / 4];
        for (let i = 0; i < 9; ++i) this.coefficients[i].set(A[i] * c[3 * i], A[i] * c[3 * i + 1], A[i] * c[3 * i + 2]);
    }
}
