// envlights serve: the strong lights' shadow maps, one orthographic depth map per light in one atlas texture (tile k
// of a cols x rows grid), as the native renderer draws them (envlights/render/gl/_shadows.py), with the lights'
// rows the page's light loop reads (five vec4 a light: the affine map world point -> (tile u, tile v, depth), then
// (direction, tile column), (rgb, tile row); light_rows there). Only the maps of the lights that turned by more than
// TOLERANCE / tile rad since their map was drawn are redrawn, all in one instanced draw.
import * as THREE from './three.module.js';
import {CLEAR_VS, NO_COLOUR_FS, SHADOW_VS} from './shaders.js';

export const TOLERANCE = 0.05;     // a light that turned by less than TOLERANCE / tile rad keeps its map
export const MARGIN = 2;           // texels of margin in each tile
export const MAX_LIGHTS = 1024;    // strong lights at most (the server sends at most 180: serve/_scene.py)

const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

// Two unit vectors completing the unit direction d to an orthonormal basis (u, v, d).
export function lightBasis(d) {
    const helper = Math.abs(d[1]) < 0.9 ? [0, 1, 0] : [1, 0, 0];
    const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let u = cross(helper, d);
    const l = Math.hypot(u[0], u[1], u[2]);
    u = u.map((x) => x / l);
    return [u, cross(d, u)];
}

export class ShadowAtlas {
    // renderer: the page's THREE.WebGLRenderer; casters: the scene's objects that cast (their shadow proxies);
    // bounds: the scene's sphere {centre, radius}; tile: texels per map side; nmax: lights room is made for
    constructor(renderer, casters, bounds, tile, nmax, redrawAll = false, cull = true) {
        this.renderer = renderer;
        this.bounds = bounds;
        this.tile = tile;
        this.nmax = nmax;
        this.redrawAll = redrawAll;          // every map every frame (to measure what the redraw test saves)
        this.rowsData = new Float32Array(20 * nmax);
        this.rowsTexture = this.makeRowsTexture();
        this.target = null;                  // the atlas render target (its depthTexture: the maps)
        this.cols = this.rows = 0;
        this.mapDirs = [];                   // per tile: the direction its map was drawn for
        this.count = 0;
        this.n = 0;                          // strong lights of the last update
        this.drawn = 0;                      // maps drawn by the last update
        const uniforms = {rows: {value: this.rowsTexture}, grid: {value: new THREE.Vector2(1, 1)}};
        // the depth a map keeps is the nearest surface to the light: of a closed, outward-wound mesh a face towards
        // the light (front-facing in the light's view: (u, v, d) is right-handed), so such casters are drawn with
        // their back faces culled -- the same map, half the triangles (a software rasteriser's cost is per triangle)
        this.culled = cull && casters.length > 0 && casters.every((o) => o.shadow_closed);
        this.shadowMaterial = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: SHADOW_VS,
            fragmentShader: NO_COLOUR_FS, uniforms, side: this.culled ? THREE.FrontSide : THREE.DoubleSide,
            colorWrite: false});
        this.clearMaterial = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: CLEAR_VS,
            fragmentShader: NO_COLOUR_FS, uniforms, side: THREE.DoubleSide, colorWrite: false,
            depthFunc: THREE.AlwaysDepth});
        this.camera = new THREE.OrthographicCamera();      // unused by the shaders (they place every vertex)
        this.casterMesh = this.instanced(...mergedProxies(casters), this.shadowMaterial);
        this.clearMesh = this.instanced(new Float32Array([0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0]),
                                        new Uint32Array([0, 1, 2, 0, 2, 3]), this.clearMaterial);
        this.casters = new THREE.Scene();
        this.casters.add(this.casterMesh);
        this.tileClear = new THREE.Scene();
        this.tileClear.add(this.clearMesh);
    }

    makeRowsTexture() {
        // the lights' rows (rowsData: 5 RGBA texels a light, row k of the texture = light k)
        const t = new THREE.DataTexture(this.rowsData, 5, this.nmax, THREE.RGBAFormat, THREE.FloatType);
        t.minFilter = t.magFilter = THREE.NearestFilter;
        t.needsUpdate = true;
        return t;
    }

    instanced(positions, index, material) {
        // a mesh drawn once per light of the redraw list (per instance: the light's index)
        const g = new THREE.InstancedBufferGeometry();
        g.setAttribute('position', new THREE.BufferAttribute(positions, 3));
        g.setIndex(new THREE.BufferAttribute(index, 1));
        // room for every light the page takes, from the start: three.js fixes an instanced geometry's largest
        // instance count at its first draw, so a longer attribute set later would draw only the first maps
        g.setAttribute('light', new THREE.InstancedBufferAttribute(new Float32Array(MAX_LIGHTS), 1));
        g.instanceCount = 0;
        const m = new THREE.Mesh(g, material);
        m.frustumCulled = false;
        return m;
    }

    get depthTexture() { return this.target ? this.target.depthTexture : null; }

    compile() {
        this.renderer.compile(this.casters, this.camera);
        this.renderer.compile(this.tileClear, this.camera);
    }

    layout(n) {
        const cols = Math.max(1, Math.ceil(Math.sqrt(n))), rows = Math.max(1, Math.ceil(n / cols));
        if (this.target && cols === this.cols && rows === this.rows) return;
        if (this.target) this.target.dispose();
        const depth = new THREE.DepthTexture(cols * this.tile, rows * this.tile, THREE.UnsignedIntType);
        depth.compareFunction = THREE.LessEqualCompare;
        depth.minFilter = depth.magFilter = THREE.LinearFilter;     // hardware PCF, as the native renderer
        this.target = new THREE.WebGLRenderTarget(cols * this.tile, rows * this.tile, {depthTexture: depth,
            depthBuffer: true, type: THREE.UnsignedByteType, minFilter: THREE.NearestFilter,
            magFilter: THREE.NearestFilter});
        this.cols = cols; this.rows = rows;
        this.mapDirs = [];
    }

    grow(n) {
        // room for n lights (a multiple of 8); true when it had to grow (the light loop is recompiled for nmax)
        if (n <= this.nmax) return false;
        this.nmax = 8 * Math.ceil(n / 8);
        const rows = new Float32Array(20 * this.nmax);
        rows.set(this.rowsData);
        this.rowsData = rows;
        this.rowsTexture.dispose();
        this.rowsTexture = this.shadowMaterial.uniforms.rows.value = this.makeRowsTexture();
        return true;
    }

    // The rows of `lights` ([[unit direction, rgb], ...]) and the maps of those that moved; returns true when the
    // light loop must be recompiled (more lights than it was made for).
    update(lights) {
        const n = lights.length, r = this.renderer;
        if (n === 0) { this.n = 0; this.drawn = 0; this.rowsData.fill(0); this.count = 0; return false; }
        this.layout(n);
        const grew = this.grow(n);
        const c = this.bounds.centre, R = this.bounds.radius * this.tile / (this.tile - 2 * MARGIN);
        if (this.count !== n) { this.rowsData.fill(0); this.mapDirs = []; this.count = n; }
        const all = this.mapDirs.length !== n || this.redrawAll;
        const cosTol = Math.cos(TOLERANCE / this.tile);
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
        this.n = n;
        this.rowsTexture.needsUpdate = true;
        if (redraw.length) {
            r.setRenderTarget(this.target);
            this.shadowMaterial.uniforms.grid.value.set(this.cols, this.rows);
            for (const mesh of [this.clearMesh, this.casterMesh]) {
                const a = mesh.geometry.attributes.light;
                a.array.set(redraw);
                a.needsUpdate = true;
                mesh.geometry.instanceCount = redraw.length;
            }
            r.render(this.tileClear, this.camera);
            r.render(this.casters, this.camera);
        }
        this.drawn = redraw.length;
        return grew;
    }
}

// Every caster's shadow proxy in one vertex and index array.
function mergedProxies(casters) {
    let nv = 0, nf = 0;
    for (const o of casters) { nv += o.shadowVertexData.length / 3; nf += o.shadowFaceData.length; }
    const pos = new Float32Array(3 * nv), idx = new Uint32Array(nf);
    let v = 0, f = 0;
    for (const o of casters) {
        pos.set(o.shadowVertexData, 3 * v);
        for (let i = 0; i < o.shadowFaceData.length; ++i) idx[f + i] = o.shadowFaceData[i] + v;
        v += o.shadowVertexData.length / 3; f += o.shadowFaceData.length;
    }
    return [pos, idx];
}
