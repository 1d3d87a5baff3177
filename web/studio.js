// The studio's page: the normal image (painted with brushes) beside a three.js view of its
// relief. Every edit goes to the server (app/studio/), which re-solves the relief with the
// library's ReliefSession; the page only draws what the server sends.
import * as THREE from 'three';
import { OrbitControls } from '/three/OrbitControls.js';

const $ = (id) => document.getElementById(id);

// What the browser test reads (tests/browser/studio_test.mjs): the session, the last figures,
// how many reliefs were shown, and the time from the end of each stroke to its relief on screen.
const studio = {
  id: null,
  figures: null,
  reliefVersion: 0,
  latencies: [],
  phases: [],
  busy: 0,
  errors: [],
};
window.studio = studio;

function setStatus(text) {
  $('status').textContent = text;
}

class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

async function api(method, path, body, type = 'application/json') {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.body = type === 'application/json' ? JSON.stringify(body) : body;
    init.headers['Content-Type'] = type;
  }
  const res = await fetch(path, init);
  if (!res.ok) {
    let message = res.statusText;
    try {
      message = (await res.json()).error ?? message;
    } catch (_) {
      // not JSON
    }
    throw new ApiError(res.status, message);
  }
  return res;
}

// One request at a time per tab, in order: strokes, undos and parameter changes queue up.
let chain = Promise.resolve();
function queue(work) {
  studio.busy++;
  const run = chain.then(work).catch((e) => {
    studio.errors.push(String(e.message ?? e));
    setStatus(e.message ?? String(e));
  });
  chain = run.finally(() => studio.busy--);
  return run;
}

// ---------------------------------------------------------------- the relief view
const viewCanvas = $('view');
const renderer = new THREE.WebGLRenderer({ canvas: viewCanvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x30343a);
const camera = new THREE.PerspectiveCamera(30, 1, 0.1, 1e5);
camera.up.set(0, 1, 0);
const controls = new OrbitControls(camera, viewCanvas);
scene.add(new THREE.AmbientLight(0xffffff, 0.25));
const light = new THREE.DirectionalLight(0xffffff, 2.2);
scene.add(light);
scene.add(light.target);
const material = new THREE.MeshStandardMaterial({ color: 0xd8cfc4, roughness: 0.85, metalness: 0, side: THREE.DoubleSide });
let mesh = null;
let bounds = null;  // centre and size of the relief, for the presets and the light

function resize() {
  const w = viewCanvas.clientWidth, h = viewCanvas.clientHeight;
  if (w > 0 && h > 0 && (viewCanvas.width !== Math.floor(w * renderer.getPixelRatio()) || viewCanvas.height !== Math.floor(h * renderer.getPixelRatio()))) {
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  }
}

function placeLight() {
  if (!bounds) return;
  const az = THREE.MathUtils.degToRad(+$('light-azimuth').value);
  const el = THREE.MathUtils.degToRad(+$('light-elevation').value);
  const d = bounds.size * 2;
  light.position.set(bounds.centre.x + d * Math.cos(el) * Math.cos(az), bounds.centre.y + d * Math.cos(el) * Math.sin(az), bounds.centre.z + d * Math.sin(el));
  light.target.position.copy(bounds.centre);
}

function preset(kind) {
  if (!bounds) return;
  const c = bounds.centre, d = bounds.size * 3.4;
  if (kind === 'front') camera.position.set(c.x, c.y, c.z + d);
  else camera.position.set(c.x - 0.35 * d, c.y - 0.75 * d, c.z + 0.55 * d);
  camera.up.set(0, kind === 'front' ? 1 : 0, kind === 'front' ? 0 : 1);
  controls.target.copy(c);
  controls.update();
}

function draw() {
  resize();
  renderer.render(scene, camera);
}
controls.addEventListener('change', draw);
window.addEventListener('resize', draw);

// The server's "BRR1" relief: counts, float32 vertices, uint32 triangles.
function showRelief(buffer) {
  const head = new Uint32Array(buffer, 4, 2);
  const nv = head[0], nf = head[1];
  const positions = new Float32Array(buffer, 12, 3 * nv);
  const indices = new Uint32Array(buffer, 12 + 12 * nv, 3 * nf);
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  geometry.setIndex(new THREE.BufferAttribute(indices, 1));
  geometry.computeVertexNormals();
  geometry.computeBoundingBox();
  const first = !mesh;
  if (mesh) {
    mesh.geometry.dispose();
    mesh.geometry = geometry;
  } else {
    mesh = new THREE.Mesh(geometry, material);
    scene.add(mesh);
  }
  const box = geometry.boundingBox;
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3());
  const newSize = Math.max(size.x, size.y);
  const moved = !bounds || Math.abs(bounds.size - newSize) > 1e-6 * newSize;
  bounds = { centre, size: newSize };
  camera.near = newSize / 1000;
  camera.far = newSize * 100;
  camera.updateProjectionMatrix();
  placeLight();
  if (first || moved) preset('oblique');
  draw();
}

// The server's "BRZ1" heights of the vertices already shown.
function showHeights(buffer) {
  const nv = new Uint32Array(buffer, 4, 1)[0];
  const z = new Float32Array(buffer, 12, nv);
  const positions = mesh.geometry.getAttribute('position');
  for (let v = 0; v < nv; v++) positions.array[3 * v + 2] = z[v];
  positions.needsUpdate = true;
  mesh.geometry.computeVertexNormals();
  mesh.geometry.computeBoundingBox();
  draw();
}

// ---------------------------------------------------------------- the normal image
const imageCanvas = $('image');
const overlay = $('overlay');
const imageContext = imageCanvas.getContext('2d');
const overlayContext = overlay.getContext('2d');
let heat = null;  // ImageData of the appearance heat map, or null

function showImage(buffer, width, height) {
  if (imageCanvas.width !== width || imageCanvas.height !== height) {
    imageCanvas.width = overlay.width = width;
    imageCanvas.height = overlay.height = height;
  }
  imageContext.putImageData(new ImageData(new Uint8ClampedArray(buffer), width, height), 0, 0);
}

// Turbo-like ramp: blue (0) through green to red (1).
function ramp(t) {
  t = Math.min(1, Math.max(0, t));
  const r = Math.round(255 * Math.min(1, Math.max(0, 1.5 - Math.abs(4 * t - 3))));
  const g = Math.round(255 * Math.min(1, Math.max(0, 1.5 - Math.abs(4 * t - 2))));
  const b = Math.round(255 * Math.min(1, Math.max(0, 1.5 - Math.abs(4 * t - 1))));
  return [r, g, b];
}

function drawOverlay(stroke) {
  overlayContext.clearRect(0, 0, overlay.width, overlay.height);
  if (heat) overlayContext.putImageData(heat, 0, 0);
  if (stroke && stroke.points.length) {
    overlayContext.strokeStyle = 'rgba(255, 220, 80, 0.45)';
    overlayContext.lineCap = overlayContext.lineJoin = 'round';
    overlayContext.lineWidth = 2 * stroke.radius;
    overlayContext.beginPath();
    stroke.points.forEach(([x, y], i) => (i ? overlayContext.lineTo(x, y) : overlayContext.moveTo(x, y)));
    if (stroke.points.length === 1) overlayContext.lineTo(stroke.points[0][0] + 0.01, stroke.points[0][1]);
    overlayContext.stroke();
  }
}

async function loadHeat() {
  if (!$('heatmap').checked || !studio.id) {
    heat = null;
    drawOverlay();
    return;
  }
  const res = await api('GET', `/api/session/${studio.id}/appearance`);
  const figures = JSON.parse(res.headers.get('X-Basrelief-Appearance'));
  const degrees = new Float32Array(await res.arrayBuffer());
  const top = Math.max(1, figures.p95_deg * 1.5);
  const w = imageCanvas.width, h = imageCanvas.height;
  heat = new ImageData(w, h);
  for (let i = 0; i < w * h; i++) {
    const v = degrees[i];
    if (Number.isNaN(v)) continue;
    const [r, g, b] = ramp(v / top);
    heat.data.set([r, g, b, 170], 4 * i);
  }
  studio.appearance = figures;
  showFigures(studio.figures);
  drawOverlay();
}

// ---------------------------------------------------------------- figures
const number = (v, digits = 3) => (v === undefined || v === null ? '–' : Number(v).toPrecision(digits));
function showFigures(f) {
  if (!f) return;
  studio.figures = f;
  const rows = [
    ['image', `${f.width} × ${f.height}`],
    ['facets', f.facets.toLocaleString()],
    ['STL size', `${(f.stl_bytes / 1048576).toFixed(2)} MB`],
    ['update', `${(1000 * f.seconds).toFixed(0)} ms${f.remeshed ? ' (remeshed)' : f.refactored ? ' (refactored)' : ''}`],
    ['relief height', `${number(f.z_max - f.z_min)} ${f.units}`],
    ['max error', f.max_error_fraction !== undefined ? `${number(f.max_error)} ${f.units} (${number(100 * f.max_error_fraction, 2)}%)` : 'tick “error vs full”'],
    ['appearance', studio.appearance ? `${number(studio.appearance.mean_deg)}° mean, ${number(studio.appearance.p95_deg)}° p95` : 'tick the heat map'],
    ['edit → relief', studio.latencies.length ? `${studio.latencies[studio.latencies.length - 1].toFixed(0)} ms` : '–'],
  ];
  $('figures').replaceChildren(...rows.flatMap(([k, v]) => {
    const dt = document.createElement('dt');
    dt.textContent = k;
    const dd = document.createElement('dd');
    dd.textContent = v;
    return [dt, dd];
  }));
  $('undo').disabled = !f.undo;
  $('redo').disabled = !f.redo;
  if (f.warnings?.length) setStatus(f.warnings.join('; '));
  for (const [key, value] of Object.entries(f.params ?? {})) {
    const input = $(`p-${key}`);
    if (!input || document.activeElement === input) continue;
    if (input.type === 'checkbox') input.checked = value;
    else input.value = value;
  }
  outputs();
}

function outputs() {
  for (const out of document.querySelectorAll('output[for]')) out.textContent = $(out.htmlFor).value;
}

// ---------------------------------------------------------------- session
function setDownloads() {
  const base = `/api/session/${studio.id}`;
  $('dl-stl').href = `${base}/mesh?format=stl`;
  $('dl-3mf').href = `${base}/mesh?format=3mf`;
  $('dl-ply').href = `${base}/mesh?format=ply`;
  $('dl-heightmap').href = `${base}/heightmap`;
  $('dl-normals').href = `${base}/normals`;
  for (const a of document.querySelectorAll('.downloads a')) a.removeAttribute('aria-disabled');
}

// After any change: the figures, then the image and the relief (drawn), then the heat map.
async function refresh(figures, { image = true, started } = {}) {
  const answered = performance.now();
  showFigures(figures);
  const base = `/api/session/${studio.id}`;
  // Only the heights when the triangles are those already shown; only the edited pixels of the
  // image when the edit says which.
  const heightsOnly = mesh && figures.topology === studio.topology;
  const [c0, r0, c1, r1] = figures.box ?? [0, 0, 0, 0];
  const boxed = c1 > c0 && r1 > r0 && imageCanvas.width === figures.width && imageCanvas.height === figures.height;
  const [relief, pixels] = await Promise.all([
    api('GET', `${base}/relief${heightsOnly ? '?z=1' : ''}`).then((r) => r.arrayBuffer()),
    image ? api('GET', `${base}/image${boxed ? `?box=${c0},${r0},${c1},${r1}` : ''}`).then((r) => r.arrayBuffer()) : null,
  ]);
  const fetched = performance.now();
  if (pixels && boxed) imageContext.putImageData(new ImageData(new Uint8ClampedArray(pixels), c1 - c0, r1 - r0), c0, r0);
  else if (pixels) showImage(pixels, figures.width, figures.height);
  if (heightsOnly) showHeights(relief);
  else showRelief(relief);
  studio.topology = figures.topology;
  studio.reliefVersion++;
  if (started !== undefined) {
    // On screen once the browser has painted the frame the relief was drawn in.
    await new Promise((resolve) => requestAnimationFrame(() => resolve()));
    const shown = performance.now();
    studio.latencies.push(shown - started);
    // Where the time went: the server's update (its own figure), the rest of the request, the
    // downloads, and drawing.
    studio.phases.push({ update: 1000 * figures.seconds, request: answered - started - 1000 * figures.seconds, fetch: fetched - answered, draw: shown - fetched });
    showFigures(studio.figures);
  }
  if ($('heatmap').checked) await loadHeat();
}

async function openSession(bytes, query = '') {
  setStatus('building the relief…');
  if (studio.id) closeSession();
  const params = encodeURIComponent(JSON.stringify(currentParams()));
  const sep = query ? '&' : '?';
  const res = await api('POST', `/api/session${query}${sep}params=${params}`, bytes, 'application/octet-stream');
  const f = await res.json();
  studio.id = f.id;
  studio.appearance = null;
  setDownloads();
  await refresh(f);
  setStatus('');
}

function closeSession() {
  if (!studio.id) return;
  fetch(`/api/session/${studio.id}`, { method: 'DELETE', keepalive: true }).catch(() => {});
  studio.id = null;
}
window.addEventListener('pagehide', closeSession);
// Requests keep a session alive; an idle tab still says it is open.
setInterval(() => studio.id && fetch(`/api/session/${studio.id}/figures`).catch(() => {}), 60000);

function currentParams() {
  const p = {};
  for (const input of document.querySelectorAll('[data-param]')) {
    const key = input.dataset.param;
    if (input.type === 'checkbox') p[key] = input.checked;
    else if (input.type === 'number' || input.type === 'range') p[key] = Number(input.value);
    else p[key] = input.value;
  }
  return p;
}

for (const input of document.querySelectorAll('[data-param]')) {
  input.addEventListener('input', outputs);
  input.addEventListener('change', () =>
    queue(async () => {
      if (!studio.id) return;
      const started = performance.now();
      const res = await api('POST', `/api/session/${studio.id}/params`, { [input.dataset.param]: input.type === 'checkbox' ? input.checked : input.type === 'number' || input.type === 'range' ? Number(input.value) : input.value });
      await refresh(await res.json(), { image: false, started });
    }));
}

// ---------------------------------------------------------------- brushes
let stroke = null;
function imagePoint(event) {
  const rect = overlay.getBoundingClientRect();
  return [((event.clientX - rect.left) * overlay.width) / rect.width, ((event.clientY - rect.top) * overlay.height) / rect.height];
}
overlay.addEventListener('pointerdown', (event) => {
  if (!studio.id || event.button !== 0) return;
  overlay.setPointerCapture(event.pointerId);
  stroke = {
    brush: document.querySelector('input[name=brush]:checked').value,
    radius: Number($('brush-radius').value),
    strength: Number($('brush-strength').value),
    points: [imagePoint(event)],
  };
  drawOverlay(stroke);
});
overlay.addEventListener('pointermove', (event) => {
  if (!stroke) return;
  const p = imagePoint(event);
  const q = stroke.points[stroke.points.length - 1];
  if (Math.hypot(p[0] - q[0], p[1] - q[1]) >= 1) stroke.points.push(p);
  drawOverlay(stroke);
});
function endStroke() {
  if (!stroke) return;
  const done = stroke;
  stroke = null;
  const started = performance.now();
  queue(async () => {
    const res = await api('POST', `/api/session/${studio.id}/stroke`, done);
    await refresh(await res.json(), { started });
    drawOverlay();
  });
}
overlay.addEventListener('pointerup', endStroke);
overlay.addEventListener('pointercancel', endStroke);

function undo(redo) {
  queue(async () => {
    if (!studio.id) return;
    const started = performance.now();
    const res = await api('POST', `/api/session/${studio.id}/${redo ? 'redo' : 'undo'}`);
    await refresh(await res.json(), { started });
  });
}
$('undo').addEventListener('click', () => undo(false));
$('remesh').addEventListener('click', () =>
  queue(async () => {
    if (!studio.id) return;
    const res = await api('POST', `/api/session/${studio.id}/remesh`);
    await refresh(await res.json(), { image: false });
  }));
$('redo').addEventListener('click', () => undo(true));
window.addEventListener('keydown', (event) => {
  if (!(event.ctrlKey || event.metaKey) || event.target.tagName === 'INPUT') return;
  const key = event.key.toLowerCase();
  if (key === 'z') undo(event.shiftKey);
  else if (key === 'y') undo(true);
  else return;
  event.preventDefault();
});

// ---------------------------------------------------------------- loading
$('load-example').addEventListener('click', () =>
  queue(async () => openSession(await (await api('GET', '/examples/medallion.png')).arrayBuffer())));
$('load-image').addEventListener('change', (event) => {
  const file = event.target.files[0];
  if (file) queue(async () => openSession(await file.arrayBuffer()));
  event.target.value = '';
});
$('load-model').addEventListener('change', (event) => {
  const file = event.target.files[0];
  if (!file) return;
  const ext = file.name.split('.').pop().toLowerCase();
  const query = `?kind=model&ext=${encodeURIComponent(ext)}&view=${encodeURIComponent($('model-view').value)}&size=${Number($('model-size').value)}`;
  queue(async () => openSession(await file.arrayBuffer(), query));
  event.target.value = '';
});
$('view-front').addEventListener('click', () => preset('front'));
$('view-oblique').addEventListener('click', () => preset('oblique'));
for (const id of ['light-azimuth', 'light-elevation'])
  $(id).addEventListener('input', () => {
    placeLight();
    draw();
  });
$('heatmap').addEventListener('change', () => queue(loadHeat));
for (const id of ['brush-radius', 'brush-strength']) $(id).addEventListener('input', outputs);
for (const a of document.querySelectorAll('.downloads a')) a.setAttribute('aria-disabled', 'true');
outputs();
draw();

// The studio's INPUT, when it was started with one.
queue(async () => {
  const res = await fetch('/api/input');
  if (res.ok) await openSession(await res.arrayBuffer());
});
studio.ready = true;
