// envlights serve: the page's script. It fetches the scene (scene.bin: meshes, camera, shadow settings), opens the
// WebSocket and draws each frame message it gets (see envlights/serve/_protocol.py) with the renderer of page.js
// (newest frame wins: a frame that comes while one is drawn replaces the one waiting), answers each with 'drawn'
// (or 'skipped'), and shows the lights on a small lat-long, the frame number, the fps and the latency. The tests and
// the bench drive it through window.envlights.
import {Page} from './page.js';

const PI = Math.PI;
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

function drawMap(canvas, bitmap, f) {
    // a canvas drawn by the CPU (willReadFrequently): its 5000 dots on the GPU, in a software GL, cost the
    // browser's GPU process more than the whole picture's ground pass
    const g = canvas.getContext('2d', {willReadFrequently: true});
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
