// fdtools view: lists the stores' datasets, splits and sequences; plays a sequence (mesh with three.js,
// or rig channels as curves, posed on a blendshape head when the server has one) against its audio, with
// other sources (predictions) side by side.
// Frames are fetched in windows of WINDOW frames around the playhead, never a whole sequence.
import * as THREE from 'three';
import { OrbitControls } from '/static/vendor/OrbitControls.js';

const WINDOW = 128;           // frames per /api/frames request
const HEAD_WINDOW = 32;       // frames per /api/head/frames request (a head frame is ~100k floats)
const KEEP_WINDOWS = 8;       // cached windows per source
const CURVE_SPAN_S = 4;       // seconds of curves shown around the playhead
const $ = (id) => document.getElementById(id);
const api = (path, params) => `/api/${path}?` + new URLSearchParams(params);

async function fetchBinary(url) {
  const answer = await fetch(url);
  if (!answer.ok) throw new Error(`${url}: ${(await answer.json()).error || answer.status}`);
  return { buffer: await answer.arrayBuffer(), headers: answer.headers };
}

function message(text) { $('message').textContent = text || ''; }

// One source of frames (a sequence of some store), read window by window.
class FrameSource {
  constructor(store, dataset, seq, channels, label, path = 'frames', window = WINDOW) {
    Object.assign(this, { store, dataset, name: seq.name, nFrames: seq.frames, channels, label, path, window });
    this.windows = new Map();   // window index -> Float32Array | 'pending'
    this.onData = () => {};
  }
  get(frame) {
    const block = this.windows.get(Math.floor(frame / this.window));
    if (!(block instanceof Float32Array)) { this.request(frame); return null; }
    const offset = (frame % this.window) * this.channels;
    return block.subarray(offset, offset + this.channels);
  }
  request(frame) {
    const w = Math.floor(frame / this.window);
    if (frame < 0 || frame >= this.nFrames || this.windows.has(w)) return;
    this.windows.set(w, 'pending');
    const params = { store: this.store, dataset: this.dataset, sequence: this.name, start: w * this.window, stop: (w + 1) * this.window };
    fetchBinary(api(this.path, params)).then(({ buffer }) => {
      this.windows.set(w, new Float32Array(buffer));
      for (const key of [...this.windows.keys()]) {  // keep the windows nearest the playhead
        if (this.windows.size <= KEEP_WINDOWS) break;
        if (Math.abs(key - w) > KEEP_WINDOWS / 2) this.windows.delete(key);
      }
      this.onData();
    }).catch((err) => { this.windows.delete(w); message(err.message); });
  }
  prefetch(frame) { this.request(frame + this.window / 2); }
  get loadedWindows() { return [...this.windows.values()].filter((v) => v instanceof Float32Array).length; }
}

// Mesh panels drawn with three.js.
class MeshView {
  constructor(element) {
    this.element = element;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(0xffffff);
    element.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(25, 1, 0.001, 1e6);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 1.2));
    this.light = new THREE.DirectionalLight(0xffffff, 1.6);
    this.camera.add(this.light);
    this.light.position.set(0.3, 0.4, 1);
    this.scene.add(this.camera);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener('change', () => this.draw());
    this.meshes = [];
    new ResizeObserver(() => this.resize()).observe(element);
  }
  resize() {
    const { clientWidth: w, clientHeight: h } = this.element;
    if (!w || !h) return;
    this.renderer.setSize(w, h, false);
    this.renderer.domElement.style.width = '100%'; this.renderer.domElement.style.height = '100%';
    this.camera.aspect = w / h; this.camera.updateProjectionMatrix();
    this.draw();
  }
  setup(faces, templates, flat) {
    for (const m of this.meshes) { this.scene.remove(m); m.geometry.dispose(); m.material.dispose(); }
    this.meshes = [];
    const box = new THREE.Box3().setFromArray(templates[0]);
    const size = box.getSize(new THREE.Vector3()), center = box.getCenter(new THREE.Vector3());
    const step = size.x * 1.15;
    templates.forEach((template, i) => {
      const geometry = new THREE.BufferGeometry();
      geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(template), 3).setUsage(THREE.DynamicDrawUsage));
      geometry.setIndex(new THREE.BufferAttribute(faces, 1));
      geometry.computeVertexNormals();
      const material = new THREE.MeshStandardMaterial({ color: 0xc8c2bc, roughness: 0.65, metalness: 0, side: THREE.DoubleSide, flatShading: flat });
      const mesh = new THREE.Mesh(geometry, material);
      mesh.position.x = (i - (templates.length - 1) / 2) * step - center.x;
      mesh.position.y = -center.y; mesh.position.z = -center.z;
      mesh.frustumCulled = false;
      this.scene.add(mesh); this.meshes.push(mesh);
    });
    const radius = 0.5 * Math.hypot(size.x + step * (templates.length - 1), size.y, size.z);
    const distance = radius / Math.sin((this.camera.fov * Math.PI / 180) / 2) / Math.min(1, this.camera.aspect);
    this.camera.position.set(0, 0, distance); this.camera.near = distance / 100; this.camera.far = distance * 10;
    this.camera.updateProjectionMatrix();
    this.controls.target.set(0, 0, 0); this.controls.update();
    this.draw();
  }
  setFlat(flat) { for (const m of this.meshes) { m.material.flatShading = flat; m.material.needsUpdate = true; } this.draw(); }
  show(frames) {
    frames.forEach((data, i) => {
      if (!data || !this.meshes[i]) return;
      const geometry = this.meshes[i].geometry;
      geometry.attributes.position.array.set(data);
      geometry.attributes.position.needsUpdate = true;
      geometry.computeVertexNormals();
    });
    this.draw();
  }
  draw() { this.renderer.render(this.scene, this.camera); }
}

// Rig channels as curves: one row per channel group, one column per source, the playhead in the middle.
class CurveView {
  constructor(canvas) { this.canvas = canvas; this.ctx = canvas.getContext('2d'); this.ranges = {}; }
  setup(groups, channelNames, fps) {
    this.groups = Object.entries(groups).map(([name, chans]) => [name, chans.map((c) => channelNames.indexOf(c))]);
    this.fps = fps; this.ranges = {};
    const has = (n) => channelNames.includes(n);
    this.proxy = has('jawOpen') && has('eyeBlinkLeft') && has('eyeBlinkRight')
      ? Object.fromEntries(channelNames.map((n, i) => [n, i])) : null;   // ARKit names: draw the schematic face
  }
  // The same schematic face as `fdtools render` (fdtools/render/rig.py FaceProxy), posed from ARKit weights.
  drawFace(data, cx, cy, size) {
    const { ctx } = this;
    const w = (n) => (data && this.proxy[n] !== undefined ? Math.min(1, Math.max(0, data[this.proxy[n]])) : 0);
    const ellipse = (x, y, rx, ry, fill) => { ctx.fillStyle = fill; ctx.beginPath(); ctx.ellipse(cx + (x - 0.5) * size, cy + (y - 0.5) * size, Math.max(rx * size, 0.5), Math.max(ry * size, 0.5), 0, 0, 2 * Math.PI); ctx.fill(); };
    ellipse(0.5, 0.52, 0.36, 0.45, 'rgb(120,90,70)'); ellipse(0.5, 0.52, 0.35, 0.44, 'rgb(238,208,180)');
    for (const [side, x] of [['Left', 0.65], ['Right', 0.35]]) {   // the subject's left is the viewer's right
      const open = Math.max(0, 1 - w(`eyeBlink${side}`)) * (1 + 0.5 * w(`eyeWide${side}`));
      ellipse(x, 0.42, 0.07, 0.045 * open + 0.004, '#fff');
      if (open > 0.3) ellipse(x, 0.42, 0.025, Math.min(0.025, 0.045 * open), 'rgb(60,40,30)');
      const lift = 0.05 * w('browInnerUp') + 0.04 * w(`browOuterUp${side}`) - 0.04 * w(`browDown${side}`);
      ctx.fillStyle = 'rgb(80,55,40)'; ctx.fillRect(cx + (x - 0.58) * size, cy + (0.33 - lift - 0.512) * size, 0.16 * size, 0.024 * size);
    }
    const smile = 0.5 * (w('mouthSmileLeft') + w('mouthSmileRight')), narrow = 0.5 * w('mouthPucker') + 0.35 * w('mouthFunnel');
    const opening = w('jawOpen') * (1 - 0.8 * w('mouthClose')), mw = 0.13 * (1 + 0.45 * smile - narrow);
    ellipse(0.5, 0.72 - 0.01 * smile, mw, 0.012 + 0.085 * opening, 'rgb(150,40,50)');
    if (opening > 0.05) ellipse(0.5, 0.72, mw * 0.8, 0.07 * opening, 'rgb(70,15,25)');
  }
  draw(sources, frame) {
    const { canvas, ctx } = this;
    const dpr = window.devicePixelRatio || 1;
    canvas.width = canvas.clientWidth * dpr; canvas.height = canvas.clientHeight * dpr;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const W = canvas.clientWidth, H = canvas.clientHeight;
    ctx.fillStyle = '#fff'; ctx.fillRect(0, 0, W, H);
    if (!this.groups || !this.groups.length) return;
    const half = Math.round(CURVE_SPAN_S * this.fps / 2);
    const colW = W / sources.length, rowH = (H - 30) / this.groups.length;
    const face = this.proxy ? Math.min(150, colW * 0.3, H * 0.4) : 0;
    sources.forEach((src, col) => {
      if (face) this.drawFace(src.get(Math.min(frame, src.nFrames - 1)), (col + 1) * colW - face / 2 - 8, 30 + face / 2, face);
      this.groups.forEach(([group, idx], row) => {
        const x0 = col * colW + 40, y0 = 30 + row * rowH + 18, w = colW - 55 - (face ? face + 8 : 0), h = rowH - 34;
        const range = this.ranges[group] || (this.ranges[group] = [Infinity, -Infinity]);
        const rows = [];
        for (let f = frame - half; f <= frame + half; f++) {
          const data = f >= 0 && f < src.nFrames ? src.get(f) : null;
          rows.push(data);
          if (data) for (const k of idx) { range[0] = Math.min(range[0], data[k]); range[1] = Math.max(range[1], data[k]); }
        }
        const [lo, hi] = range[0] <= range[1] ? range : [0, 1];
        const span = Math.max(hi - lo, 1e-6);
        ctx.strokeStyle = '#bbb'; ctx.lineWidth = 1; ctx.strokeRect(x0, y0, w, h);
        ctx.fillStyle = '#333'; ctx.font = '12px system-ui'; ctx.fillText(`${src.label} - ${group}`, x0, y0 - 5);
        ctx.fillText(hi.toFixed(2), x0 - 36, y0 + 10); ctx.fillText(lo.toFixed(2), x0 - 36, y0 + h);
        idx.forEach((k, n) => {
          ctx.strokeStyle = `hsl(${(n * 47) % 360} 65% 45%)`; ctx.lineWidth = 1.2; ctx.beginPath();
          let pen = false;
          rows.forEach((data, i) => {
            if (!data) { pen = false; return; }
            const x = x0 + (i / (rows.length - 1)) * w, y = y0 + h - ((data[k] - lo) / span) * h;
            if (pen) ctx.lineTo(x, y); else ctx.moveTo(x, y);
            pen = true;
          });
          ctx.stroke();
        });
        ctx.strokeStyle = '#d22'; ctx.lineWidth = 2; ctx.beginPath();
        ctx.moveTo(x0 + w / 2, y0); ctx.lineTo(x0 + w / 2, y0 + h); ctx.stroke();
      });
    });
  }
}

const app = {
  catalog: null, dataset: null, sequence: null, sources: [], frame: -1, shown: -1,
  playing: false, wallOrigin: 0, meshView: null, curveView: new CurveView($('curve-view')), faces: new Map(), ready: false,
  heads: [],   // rig data posed on the head: one vertex FrameSource per source (empty without a head)
};
const audio = $('audio');

function datasetOf(store, name) { return app.catalog.stores[store].datasets.find((d) => d.name === name); }

function fillDatasets() {
  const select = $('dataset');
  select.innerHTML = '';
  app.catalog.stores[0].datasets.forEach((d) => select.add(new Option(`${d.name} (${d.kind}, ${d.sequences.length})`, d.name)));
  select.onchange = () => chooseDataset(select.value);
  if (app.catalog.stores[0].datasets.length) chooseDataset(select.value);
}

function chooseDataset(name) {
  app.dataset = datasetOf(0, name);
  const split = $('split');
  split.innerHTML = '<option value="">all sequences</option>';
  for (const [scheme, parts] of Object.entries(app.dataset.splits)) {
    for (const part of Object.keys(parts)) split.add(new Option(`${scheme}: ${part} (${parts[part].length})`, `${scheme}\u0000${part}`));
  }
  split.onchange = listSequences; $('filter').oninput = listSequences;
  listSequences();
}

function listSequences() {
  const ds = app.dataset, [scheme, part] = $('split').value.split('\u0000');
  let members = null;
  if (scheme) members = new Set(ds.splits[scheme][part].flatMap((m) => [m, m.split('@')[0]]));
  const needle = $('filter').value.toLowerCase();
  const list = $('sequences');
  list.innerHTML = '';
  for (const seq of ds.sequences) {
    if (members && !members.has(seq.name)) continue;
    if (needle && !seq.name.toLowerCase().includes(needle)) continue;
    const item = document.createElement('li');
    item.dataset.name = seq.name;
    item.innerHTML = `${seq.name}<small>${(seq.frames / ds.fps).toFixed(1)} s</small>`;
    item.onclick = () => chooseSequence(seq.name);
    if (app.sequence && app.sequence.name === seq.name) item.classList.add('active');
    list.appendChild(item);
  }
}

// Sources that can stand beside the selected sequence: other stores' sequences first (predictions), best match first.
function compareCandidates(seq) {
  const out = [];
  app.catalog.stores.forEach((store) => {
    const ds = store.datasets.find((d) => d.name === app.dataset.name) || (store.id > 0 && store.datasets.length === 1 ? store.datasets[0] : null);
    if (!ds || ds.kind !== app.dataset.kind) return;
    for (const other of ds.sequences) {
      if (store.id === 0 && other.name === seq.name) continue;
      // `fdtools sample` names its predictions <clip>@<condition>#<k>; the clip's own subject ranks first
      // (a clip named after its audio file matches too: F1_e01_cut stands for F1_e01)
      const [clip, condition = ''] = other.name.split('@');
      const clipMatches = clip === seq.name || (clip.startsWith(seq.name) && !/[A-Za-z0-9]/.test(clip[seq.name.length]));
      const match = other.name === seq.name ? 2 : !clipMatches || !other.name.includes('@') ? 0 : condition.startsWith(`${seq.subject}#`) ? 3 : 1;
      out.push({ store: store.id, dataset: ds.name, seq: other, label: store.id ? `${store.label}:${other.name}` : other.name, match });
    }
  });
  out.sort((a, b) => ((b.store > 0) - (a.store > 0)) || (b.match - a.match));
  return out.slice(0, 500);
}

async function chooseSequence(name, compareValue) {
  const ds = app.dataset, seq = ds.sequences.find((s) => s.name === name);
  if (!seq) throw new Error(`no sequence ${name}`);
  pause();
  app.ready = false; app.sequence = seq; app.frame = 0; app.shown = -1;
  for (const li of $('sequences').children) li.classList.toggle('active', li.dataset.name === name);
  $('title').textContent = `${ds.name} / ${name}`;
  const candidates = compareCandidates(seq);
  const select = $('compare');
  select.innerHTML = '<option value="">nothing</option>';
  candidates.forEach((c, i) => select.add(new Option(c.label, String(i))));
  if (compareValue !== undefined) select.value = compareValue;
  else if (candidates.length && candidates[0].match > 0 && candidates[0].store > 0) select.value = '0';
  select.onchange = () => setSources(candidates);
  $('scrub').max = String(seq.frames - 1); $('scrub').value = '0';
  audio.removeAttribute('src');
  if (seq.audio > 0) { audio.src = api('audio', { store: 0, dataset: ds.name, sequence: name }); audio.load(); }
  await setSources(candidates);
}

async function setSources(candidates) {
  const ds = app.dataset, seq = app.sequence;
  const chosen = $('compare').value === '' ? null : candidates[Number($('compare').value)];
  const sources = [new FrameSource(0, ds.name, seq, ds.n_channels, seq.name)];
  if (chosen) sources.push(new FrameSource(chosen.store, chosen.dataset, chosen.seq, datasetOf(chosen.store, chosen.dataset).n_channels, chosen.label));
  app.sources = sources;
  const isMesh = ds.kind === 'vertex' && ds.has_faces;
  const head = ds.kind === 'rig' ? ds.head : null;
  app.heads = head ? sources.map((s) => new FrameSource(s.store, s.dataset, { name: s.name, frames: s.nFrames }, 3 * head.n_vertices, s.label, 'head/frames', HEAD_WINDOW)) : [];
  for (const s of [...sources, ...app.heads]) s.onData = () => { app.shown = -1; };
  $('labels').innerHTML = isMesh ? sources.map((s) => `<span>${s.label}</span>`).join('') : '';  // curves carry their own titles
  $('stage').classList.toggle('with-head', Boolean(head));
  $('mesh-view').style.display = isMesh || head ? '' : 'none';
  $('curve-view').style.display = isMesh ? 'none' : '';
  try {
    if (head) {
      if (!app.meshView) app.meshView = new MeshView($('mesh-view'));
      const key = `head:${ds.name}`;
      if (!app.faces.has(key)) app.faces.set(key, new Uint32Array((await fetchBinary(api('head/faces', { store: 0, dataset: ds.name }))).buffer));
      const neutral = new Float32Array((await fetchBinary(api('head/template', { store: 0, dataset: ds.name }))).buffer);
      app.meshView.resize();
      app.meshView.setup(app.faces.get(key), app.heads.map(() => neutral), $('flat').checked);
      app.curveView.setup(ds.preview_groups, ds.channel_names || [], ds.fps);
    } else if (isMesh) {
      if (!app.meshView) app.meshView = new MeshView($('mesh-view'));
      const key = `${ds.name}`;
      if (!app.faces.has(key)) app.faces.set(key, new Uint32Array((await fetchBinary(api('faces', { store: 0, dataset: ds.name }))).buffer));
      const templates = await Promise.all(sources.map(async (s) => new Float32Array((await fetchBinary(api('template', { store: s.store, dataset: s.dataset, sequence: s.name }))).buffer)));
      app.meshView.resize();
      app.meshView.setup(app.faces.get(key), templates, $('flat').checked);
    } else {
      app.curveView.setup(ds.preview_groups, ds.channel_names || [], ds.fps);
    }
    message('');
  } catch (err) { message(err.message); }
  for (const s of [...sources, ...app.heads]) s.request(app.frame);
  app.shown = -1; app.ready = true;
}

function currentTime() {
  if (!app.playing) return app.frame / app.dataset.fps;
  if (app.useAudio && !audio.paused) return audio.currentTime;
  return (performance.now() - app.wallOrigin) / 1000;
}

function play() {
  if (!app.sequence || app.playing) return;
  if (app.frame >= app.sequence.frames - 1) seek(0);
  app.playing = true; $('play').textContent = 'pause';
  app.wallOrigin = performance.now() - (app.frame / app.dataset.fps) * 1000;
  app.useAudio = app.sequence.audio > 0;
  if (app.useAudio) {
    audio.currentTime = app.frame / app.dataset.fps;
    audio.play().catch(() => { app.useAudio = false; app.wallOrigin = performance.now() - (app.frame / app.dataset.fps) * 1000; });
  }
}

function pause() {
  if (app.playing && app.sequence) {  // stop on the frame the clock reached, not the last one drawn
    const frame = Math.floor(currentTime() * app.dataset.fps + 1e-6);
    app.frame = Math.max(0, Math.min(app.sequence.frames - 1, frame));
  }
  audio.pause();
  app.playing = false; $('play').textContent = 'play';
}

function seek(frame) {
  const last = app.sequence ? app.sequence.frames - 1 : 0;
  app.frame = Math.max(0, Math.min(last, Math.round(frame)));
  app.wallOrigin = performance.now() - (app.frame / app.dataset.fps) * 1000;
  if (app.sequence && app.sequence.audio > 0) audio.currentTime = app.frame / app.dataset.fps;
}

function tick() {
  requestAnimationFrame(tick);
  if (!app.sequence || !app.ready) return;
  if (app.playing) {
    const frame = Math.floor(currentTime() * app.dataset.fps + 1e-6);
    if (frame >= app.sequence.frames) { app.frame = app.sequence.frames - 1; pause(); } else app.frame = Math.max(0, frame);
  }
  $('scrub').value = String(app.frame);
  $('clock').textContent = `frame ${app.frame} / ${app.sequence.frames}  ${(app.frame / app.dataset.fps).toFixed(2)} s`;
  for (const s of [...app.sources, ...app.heads]) s.prefetch(app.frame);
  if (app.shown === app.frame) return;
  if (app.meshView && app.dataset.kind === 'vertex' && app.dataset.has_faces) {
    const frames = app.sources.map((s) => (app.frame < s.nFrames ? s.get(app.frame) : s.get(s.nFrames - 1)));
    if (frames.every((f) => f)) { app.meshView.show(frames); app.shown = app.frame; }
  } else {
    app.curveView.draw(app.sources, app.frame);
    const heads = app.heads.map((s) => s.get(Math.min(app.frame, s.nFrames - 1)));
    if (app.meshView && heads.length && heads.every((f) => f)) app.meshView.show(heads);
    if (app.sources.every((s) => s.get(Math.min(app.frame, s.nFrames - 1))) && heads.every((f) => f)) app.shown = app.frame;
  }
}

$('play').onclick = () => (app.playing ? pause() : play());
$('scrub').oninput = () => { seek(Number($('scrub').value)); app.shown = -1; };
$('flat').onchange = () => app.meshView && app.meshView.setFlat($('flat').checked);
window.addEventListener('keydown', (e) => {
  if (e.target.tagName === 'INPUT' && e.target.type !== 'range') return;
  if (e.code === 'Space') { e.preventDefault(); app.playing ? pause() : play(); }
  if (e.code === 'ArrowRight') seek(app.frame + 1);
  if (e.code === 'ArrowLeft') seek(app.frame - 1);
});

// A small handle for scripts and tests.
window.fdview = {
  state: () => ({
    ready: app.ready, sequence: app.sequence && app.sequence.name, frame: app.frame, shownFrame: app.shown,
    nFrames: app.sequence ? app.sequence.frames : 0, playing: app.playing, audioTime: audio.currentTime,
    audioPaused: audio.paused, usingAudioClock: Boolean(app.playing && app.useAudio && !audio.paused),
    sources: app.sources.map((s) => ({ label: s.label, loadedWindows: s.loadedWindows })),
    heads: app.heads.map((s) => ({ label: s.label, loadedWindows: s.loadedWindows })),
  }),
  select: chooseSequence, play, pause, seek,
};

fetch('/api/catalog').then((r) => r.json()).then((catalog) => {
  app.catalog = catalog;
  fillDatasets();
  document.body.dataset.loaded = 'true';
  requestAnimationFrame(tick);
}).catch((err) => message(`cannot load the catalogue: ${err.message}`));
