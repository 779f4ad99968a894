// envlights serve: the page's renderer. Per frame (a light set and the frame's plate):
//  1. shadow atlas (atlas.js): the maps of the strong lights that moved;
//  2. weak lights (weak.js): their irradiance as order-2 spherical harmonics (or ?weak=table: the octahedral table of
//     the native renderer);
//  3. objects, deferred as the native renderer: a G-buffer of their points, normals and albedos (redrawn only when
//     the camera moved), then one screen pass of the light loop over its pixels (hardware PCF lookups of the atlas,
//     slope-scaled bias, plus the weak lights) into a linear float target (alpha 1);
//  4. ground: a shadow catcher (ground.js): the deficit 1 - E_with / E_without added up light by light over each
//     light's shadow ellipses only, into the same target (alpha 0);
//  5. output: objects as linear radiance times 2^EV, the ACES fit (Narkowicz 2015) clamped, the sRGB OETF -- the
//     tone map of `envlights render` -- elsewhere the frame's plate (sent tone-mapped as JPEG), on the ground
//     darkened by the ratio in linear radiance (the plate through the inverse tone map), as `envlights composite`.
import * as THREE from './three.module.js';
import {MARGIN, ShadowAtlas} from './atlas.js';
import {Footprints, casterSpheres, groundIrradiance} from './ground.js';
import {GBUF_FS, LIT_VS, OUT_FS, QUAD_VS, lightShader} from './shaders.js';
import {WEAK_RES, WeakLights} from './weak.js';

const PI = Math.PI;
const BIAS = [1.0, 1.0];           // slope-scaled shadow bias (constant, slope) in texels, as the native default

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

export class Page {
    constructor(scene, canvas) {
        this.scene = scene;
        const q = new URLSearchParams(location.search);
        const size = (q.get('size') || '').match(/^(\d+)x(\d+)$/);
        this.width = size ? +size[1] : scene.camera.width;
        this.height = size ? +size[2] : scene.camera.height;
        this.tile = +(q.get('shadow') || scene.shadow_size);
        this.unroll = q.get('unroll') === '1';
        this.redrawAll = q.get('redraw') === 'all';        // every shadow map every frame (to measure the saving)
        // the G-buffer is redrawn only when what it shows changed (the camera, the size: the meshes are fixed for
        // the page's life); ?gbuf=always redraws it every frame (to measure the saving)
        this.gbufAlways = q.get('gbuf') === 'always';
        this.gbufKey = null;
        this.gbufDrawn = false;
        // weak lights as order-2 SH (default: measured 2.7 x cheaper than the table for 5000 lights, 0.3 % relative
        // RMS from it on the demo scene), or ?weak=table: the octahedral table the native renderer uses
        this.weakSH = q.get('weak') !== 'table';
        // the ground, a shadow catcher (ground.js): its deficit added up over each light's shadow ellipses
        // (default), or ?ground=loop: the light loop at every ground pixel (the same sum, to measure the saving)
        this.groundLoop = q.get('ground') === 'loop';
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
        this.weak = new WeakLights(this.weakSH, this.floatLinear);
        // the deficit pass adds into the float target: without float blending the light loop does the ground
        if (!r.extensions.has('EXT_float_blend')) this.groundLoop = true;
        // the strong lights the shaders are compiled for (a multiple of 8): the server's -n from the start, so that
        // they compile before the first frame (precompile) and not again when it comes
        const nmax = 8 * Math.ceil(Math.max(1, Math.min(scene.n_strong || 8, 1024)) / 8);
        this.shadows = new ShadowAtlas(r, scene.objects.filter((o) => o.casts), scene.bounds, this.tile, nmax,
                                       this.redrawAll, q.get('cull') !== '0');
        this.camera = new THREE.PerspectiveCamera(50, this.width / this.height, 0.1, 1000);
        this.orbit = null;
        this.setCamera(scene.camera.origin, scene.camera.target, scene.camera.fov);
        this.objects = new THREE.Scene();
        // the G-buffer (GBUF_FS): the objects' points, normals and albedos, and the depth that keeps the nearest
        this.gbuf = new THREE.WebGLRenderTarget(this.width, this.height, {type: THREE.FloatType, count: 3,
            minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter, depthBuffer: true});
        this.gbufMaterials = [];
        for (const o of scene.objects) {
            // a closed, outward-wound mesh shows only its front faces (scene.bin's `closed`): its back faces culled
            const m = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: LIT_VS, fragmentShader: GBUF_FS,
                side: o.closed && q.get('cull') !== '0' ? THREE.FrontSide : THREE.DoubleSide, uniforms: {albedo: {value: new THREE.Vector3(...o.albedo)},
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
        // the light loop over the G-buffer's pixels, into the linear target
        this.lightMaterial = new THREE.ShaderMaterial({glslVersion: THREE.GLSL3, vertexShader: QUAD_VS,
            fragmentShader: lightShader(nmax, this.unroll), depthTest: false, depthWrite: false, uniforms: {
                atlas: {value: null}, L: {value: this.shadows.rowsData}, nStrong: {value: 0},
                grid: {value: new THREE.Vector2(1, 1)}, bias: {value: new THREE.Vector2(...BIAS)},
                tileSize: {value: this.tile}, weakTable: {value: this.weak.texture}, weakRes: {value: WEAK_RES},
                hasWeak: {value: 0}, flatE: {value: new THREE.Vector3()}, invGround: {value: new THREE.Vector3()},
                weakSH: {value: this.weakSH ? 1 : 0}, sh: {value: this.weak.coefficients},
                gPos: {value: this.gbuf.textures[0]}, gNormal: {value: this.gbuf.textures[1]},
                gAlbedo: {value: this.gbuf.textures[2]}}});
        this.lightScene = quadScene(this.lightMaterial);
        this.floor = scene.objects.find((o) => o.floor) || null;
        this.footprints = null;
        if (this.floor) {
            const R = scene.bounds.radius * this.tile / (this.tile - 2 * MARGIN);
            this.footprints = new Footprints(this.floor, casterSpheres(scene, 2 * (2 * R / this.tile)), BIAS);
            this.footprints.keepAll = q.get('skip') === '0';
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
        // strong lights as [[unit direction, rgb], ...]; the weak ones (thousands) in reused typed arrays, without
        // an object per light; below the horizon dropped where a ground hides them, as the native renderer does
        const ground = this.scene.ground;
        const strong = [];
        if (!this.weakDirs || this.weakDirs.length < 3 * f.n) {
            this.weakDirs = new Float32Array(3 * f.n);
            this.weakRgb = new Float32Array(3 * f.n);
        }
        const wd = this.weakDirs, wc = this.weakRgb;
        let m = 0;
        for (let k = 0; k < f.n; ++k) {
            const x = f.directions[3 * k], y = f.directions[3 * k + 1], z = f.directions[3 * k + 2];
            const l = Math.hypot(x, y, z);
            if (!(l > 0) || (ground && !(y > 0))) continue;
            if (f.strong[k] > 0) {
                strong.push([[x / l, y / l, z / l], [f.rgb[3 * k], f.rgb[3 * k + 1], f.rgb[3 * k + 2]]]);
                continue;
            }
            wd[3 * m] = x / l; wd[3 * m + 1] = y / l; wd[3 * m + 2] = z / l;
            wc[3 * m] = f.rgb[3 * k]; wc[3 * m + 1] = f.rgb[3 * k + 1]; wc[3 * m + 2] = f.rgb[3 * k + 2];
            ++m;
        }
        this.strongLights = strong;
        if (this.shadows.update(strong)) {          // more strong lights than the light loop was made for
            const m = this.lightMaterial;
            m.fragmentShader = lightShader(this.shadows.nmax, this.unroll);
            m.uniforms.L.value = this.shadows.rowsData;
            m.needsUpdate = true;
        }
        this.weak.update(wd, wc, m);
        // the bare ground's irradiance E_without (strong + weak, no shadow) and each strong light's share of it
        const eu = groundIrradiance(strong), ew = this.weak.ground;
        this.flatE = eu;
        this.invGround = [0, 1, 2].map((i) => (eu[i] + ew[i] > 0 ? 1 / (eu[i] + ew[i]) : 0));
        if (this.footprints && !this.groundLoop) {
            const w = new Float32Array(3 * strong.length);
            strong.forEach(([d, rgb], k) => {
                for (let i = 0; i < 3; ++i) w[3 * k + i] = Math.max(d[1], 0) * rgb[i] * this.invGround[i];
            });
            this.footprints.update(strong.length, this.shadows.rowsData, w, this.shadows.cols);
        }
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
        // the G-buffer of the objects (and of the ground where the light loop does it; kept while the camera and the
        // size stay), then the light loop over its pixels into the linear target (objects alpha 1), then the ground's
        // shadow-catcher deficit (alpha 0) over the ground pixels the objects leave
        const r = this.renderer;
        r.setClearColor(0x000000, 0);
        for (const m of this.gbufMaterials) {
            m.uniforms.eye.value.copy(this.camera.position);
            m.uniforms.size.value.set(this.width, this.height);
            this.cameraBasis(m.uniforms);
        }
        const loop = this.groundLoop || !this.footprints;
        const key = [...this.camera.matrixWorld.elements, ...this.camera.projectionMatrix.elements, this.width,
                     this.height, loop].join(',');
        this.gbufDrawn = this.gbufAlways || key !== this.gbufKey;
        if (this.gbufDrawn) {
            for (const m of this.objects.children) m.visible = loop || !m.userData.floor;
            r.setRenderTarget(this.gbuf);
            r.clear(true, true, false);
            r.render(this.objects, this.camera);
            for (const m of this.objects.children) m.visible = true;
            this.gbufKey = key;
        }
        const u = this.lightMaterial.uniforms;
        const s = this.shadows;
        u.atlas.value = s.depthTexture;
        u.grid.value.set(s.cols || 1, s.rows || 1);
        u.hasWeak.value = this.weak.n > 0 ? 1 : 0;
        u.nStrong.value = s.n;
        u.flatE.value.set(...(this.flatE || [0, 0, 0]));
        u.invGround.value.set(...(this.invGround || [0, 0, 0]));
        r.setRenderTarget(this.hdr);
        r.clear(true, false, false);
        r.render(this.lightScene, this.dummy);
        if (this.profile) this.lapObjects = this.syncTime(this.hdr);
        if (loop || !s.depthTexture || !this.footprints.quads) return;
        const f = this.footprints.material.uniforms;
        f.atlas.value = s.depthTexture;
        f.gPos.value = this.gbuf.textures[0];
        f.grid.value.set(s.cols, s.rows);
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
        this.shadows.compile();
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
        const t1 = this.profile ? this.syncTime(this.shadows.target) : 0;
        this.drawLinear();
        const t2 = this.profile ? this.syncTime(this.hdr) : 0;
        this.drawOutput(f.ev);
        this.sync(null);
        const t3 = performance.now(), quads = this.footprints ? this.footprints.quads : 0;
        this.times = this.profile ? {lights: t1 - t0, objects: this.lapObjects - t1, ground: t2 - this.lapObjects,
                                     output: t3 - t2, maps: this.shadows.drawn, quads, gbuf: this.gbufDrawn,
                                     skipped: this.footprints ? this.footprints.skipped : 0}
            : {total: t3 - t0, maps: this.shadows.drawn, quads, gbuf: this.gbufDrawn,
                                     skipped: this.footprints ? this.footprints.skipped : 0};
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
