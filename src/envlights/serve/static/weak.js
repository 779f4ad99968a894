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
        this.coefficients = Array.from({length: 9}, () => new THREE.Vector3());
        this.texels = texelDirections(WEAK_RES);
        this.table = new Float32Array(4 * (WEAK_RES + 2) * (WEAK_RES + 2));
        this.texture = new THREE.DataTexture(this.table, WEAK_RES + 2, WEAK_RES + 2, THREE.RGBAFormat,
                                             THREE.FloatType);
        this.texture.minFilter = this.texture.magFilter = floatLinear ? THREE.LinearFilter : THREE.NearestFilter;
    }

    update(lights) {
        // lights: [[unit direction, rgb], ...]
        this.n = lights.length;
        if (this.sh) this.updateSH(lights); else this.updateTable(lights);
    }

    updateTable(lights) {
        // the weak lights' irradiance at every texel of the octahedral table (its border included), summed
        // exactly over the lights; the shader interpolates between texels (as the native renderer's table)
        const table = this.table, dirs = this.texels, m = dirs.length / 3;
        table.fill(0);
        for (const [d, rgb] of lights) {
            const dx = d[0], dy = d[1], dz = d[2], r = rgb[0], g = rgb[1], b = rgb[2];
            for (let t = 0, o = 0; t < m; ++t, o += 4) {
                const c = dirs[3 * t] * dx + dirs[3 * t + 1] * dy + dirs[3 * t + 2] * dz;
                if (c > 0) { table[o] += c * r; table[o + 1] += c * g; table[o + 2] += c * b; }
            }
        }
        this.texture.needsUpdate = true;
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
        for (let i = 0; i < 9; ++i) this.coefficients[i].set(A[i] * c[i][0], A[i] * c[i][1], A[i] * c[i][2]);
    }
}
