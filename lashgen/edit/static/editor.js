// lashgen edit: profile charts, 3D view (three.js), progressive Mitsuba preview.
// Every change goes to the server, which validates it; the page shows what the server
// answers (a refused change shows its message next to the field and the last good state).
import * as THREE from 'three';
import { OrbitControls } from '/static/vendor/OrbitControls.js';

const editor = { ready: false, busy: false, state: null, schema: null, timings: [], bench: false, drawn: 0, errors: [] };
window.lashEditor = editor;
editor.send = (path, body) => send(path, body); // for the benchmark (tools/bench_edit.py)

const $ = (sel) => document.querySelector(sel);
const SVG_NS = 'http://www.w3.org/2000/svg';
const LABELS = {
  density: 'density', length: 'length', curvature: 'curvature', v: 'root v', yaw: 'yaw', pitch: 'pitch',
  roll: 'roll', thickness: 'thickness (radius)', albedo_r: 'albedo R', albedo_g: 'albedo G', albedo_b: 'albedo B',
  eumelanin: 'eumelanin', pheomelanin: 'pheomelanin',
};

function fmt(x) {
  if (!Number.isFinite(x)) return '';
  const a = Math.abs(x);
  if (a !== 0 && (a < 0.01 || a >= 1000)) return x.toPrecision(3);
  return String(Number(x.toPrecision(4)));
}

function decode(b64, Type) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Type(bytes.buffer);
}

function message(text, isError = false) {
  const el = $('#message');
  el.textContent = text;
  el.classList.toggle('error', isError);
}

// -- requests: one at a time, a newer change of the same thing replaces a queued one -----
const queue = [];
let busy = false;

function toBase64(buffer) {
  const bytes = new Uint8Array(buffer);
  let text = '';
  for (let i = 0; i < bytes.length; i += 0x8000) text += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(text);
}

// every request carries the run's token as a same-site cookie, set when the page was opened
function send(path, body, { key = null } = {}) {
  const item = { path, body, key, t0: performance.now() };
  const last = queue[queue.length - 1];
  if (key !== null && last && last.key === key) queue[queue.length - 1] = item;
  else queue.push(item);
  pump();
}

async function pump() {
  if (busy) return;
  busy = editor.busy = true;
  while (queue.length) {
    const item = queue.shift();
    try {
      const res = await fetch(item.path, {
        method: 'POST', headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify(item.body ?? {}),
      });
      const data = await res.json();
      const t1 = performance.now();
      if (!res.ok) { refused(data); continue; }
      applyChange(data, item, t1);
    } catch (e) {
      message(`request failed: ${e}`, true);
    }
  }
  busy = editor.busy = false;
}

function refused(data) {
  message(data.error, true);
  showFieldError(data.field || '', data.error);
  updateUI(true); // back to the last good state, in the field being typed in too
}

function applyChange(data, item, t1) {
  const eyeChanged = data.state.eye_version !== editor.state.eye_version;
  editor.state = data.state;
  clearErrorsFor(item);
  updateUI();
  drawGeometry(data.geometry);
  const t2 = performance.now();
  editor.timings.push({ path: item.path, total_ms: t2 - item.t0, fetch_ms: t1 - item.t0, draw_ms: t2 - t1,
                        server_ms: data.server_ms, version: data.state.version });
  if (editor.timings.length > 2000) editor.timings.shift();
  $('#latency').textContent = `edit → drawn ${Math.round(t2 - item.t0)} ms`;
  message(`v${data.state.version}: ${describe(item)}`);
  if (eyeChanged) loadEye();
}

function describe(item) {
  const b = item.body || {};
  if (item.path === '/api/edit') return `${b.lid} ${b.name}${b.name === 'density' ? '' : ' ' + b.kind}`;
  return item.path.replace('/api/', '');
}

// -- field errors ------------------------------------------------------------------------
function errorSlot(field) {
  const parts = field.split('.');
  if (parts[0] === 'upper' || parts[0] === 'lower') {
    const key = parts[1] === 'density' ? `${parts[0]}.density` : parts.slice(0, 3).join('.');
    const chart = charts.get(key);
    if (chart) return { el: chart.error, chart, index: Number(parts[parts[1] === 'density' ? 2 : 3]) };
  }
  const el = document.querySelector(`.field-error[data-for="${parts[0]}"]`);
  return el ? { el } : null;
}

function showFieldError(field, text) {
  const slot = errorSlot(field);
  if (!slot) return;
  slot.el.textContent = text;
  if (slot.chart && Number.isInteger(slot.index) && slot.chart.inputs[slot.index]) {
    slot.chart.inputs[slot.index].classList.add('invalid');
  }
  if (field === 'seed') $('#seed').classList.add('invalid');
}

function clearErrorsFor(item) {
  const b = item.body || {};
  let key = null;
  if (item.path === '/api/edit') key = b.name === 'density' ? `${b.lid}.density` : `${b.lid}.${b.name}.${b.kind}`;
  if (key && charts.has(key)) {
    const c = charts.get(key);
    c.error.textContent = '';
    c.inputs.forEach((i) => i.classList.remove('invalid'));
  }
  const map = { '/api/seed': 'seed', '/api/resample': 'seed', '/api/morphology': 'morphology',
                '/api/transfer': 'eye', '/api/params': 'params' };
  const slot = map[item.path];
  if (slot) document.querySelector(`.field-error[data-for="${slot}"]`).textContent = '';
  if (slot === 'seed') $('#seed').classList.remove('invalid');
  if (item.path === '/api/undo' || item.path === '/api/redo') {
    document.querySelectorAll('.field-error').forEach((e) => { e.textContent = ''; });
    document.querySelectorAll('.invalid').forEach((e) => e.classList.remove('invalid'));
  }
}

// -- profile charts ----------------------------------------------------------------------
const charts = new Map();
const H = 74, PL = 30, PR = 8, PT = 6, PB = 13;
let gestureCounter = 0;

function profileValues(lid, name, kind) {
  const p = editor.state.params[lid];
  return name === 'density' ? p.density : p[name][kind];
}

function makeChart(parent, lid, name, kind, { wide = false, along = false } = {}) {
  const key = name === 'density' ? `${lid}.density` : `${lid}.${name}.${kind}`;
  const range = name === 'density' ? editor.schema.profiles[lid].density.range
    : editor.schema.profiles[lid][name][kind].range;
  const box = document.createElement('div');
  box.className = 'chart' + (wide ? ' wide' : '');
  box.dataset.key = key;
  if (wide) box.style.gridColumn = '1 / -1';
  const unit = editor.schema.units[name];
  const title = name === 'density' ? 'density (lashes per unit u)' : `${LABELS[name]} ${kind === 'std' ? 'spread' : 'mean'}`;
  box.innerHTML = `<div class="title"><span>${title}</span><span class="unit">${name === 'density' ? '' : unit.split(',')[0]}</span></div>`;
  const svg = document.createElementNS(SVG_NS, 'svg');
  const W = wide ? 500 : 240;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  svg.setAttribute('preserveAspectRatio', 'none');
  box.appendChild(svg);
  const inputs = document.createElement('div');
  inputs.className = 'inputs';
  box.appendChild(inputs);
  const error = document.createElement('div');
  error.className = 'field-error';
  box.appendChild(error);
  parent.appendChild(box);
  const chart = { W, key, lid, name, kind, svg, lo: range[0], hi: range[1], inputs: [], error, drag: null, domain: null,
                  along, values: null };
  const n = editor.schema.control_points;
  const band = document.createElementNS(SVG_NS, 'polygon');
  band.setAttribute('class', 'band');
  const curve = document.createElementNS(SVG_NS, 'polyline');
  curve.setAttribute('class', 'curve');
  const yTop = document.createElementNS(SVG_NS, 'text');
  const yBot = document.createElementNS(SVG_NS, 'text');
  const xLab = document.createElementNS(SVG_NS, 'text');
  for (const t of [yTop, yBot, xLab]) { t.setAttribute('class', 'axis'); svg.appendChild(t); }
  yTop.setAttribute('x', 2); yTop.setAttribute('y', PT + 7);
  yBot.setAttribute('x', 2); yBot.setAttribute('y', H - PB);
  xLab.setAttribute('x', PL); xLab.setAttribute('y', H - 2);
  xLab.textContent = along ? 'root → tip' : 'inner → outer corner';
  svg.append(band, curve);
  chart.band = band; chart.curve = curve; chart.yTop = yTop; chart.yBot = yBot; chart.points = [];
  for (let j = 0; j < n; j++) {
    const c = document.createElementNS(SVG_NS, 'circle');
    c.setAttribute('class', 'pt');
    c.setAttribute('r', 4.5);
    c.dataset.index = j;
    svg.appendChild(c);
    chart.points.push(c);
    const input = document.createElement('input');
    input.type = 'text';
    input.inputMode = 'decimal';
    input.dataset.index = j;
    input.title = `control point ${j + 1}: calibrated range [${fmt(chart.lo[j])}, ${fmt(chart.hi[j])}]`;
    input.addEventListener('change', () => {
      const text = input.value.trim();
      const value = text === '' ? null : Number(text);
      send('/api/edit', { lid, name, kind, index: j, value: Number.isFinite(value) ? value : text });
    });
    inputs.appendChild(input);
    chart.inputs.push(input);
  }
  svg.addEventListener('pointerdown', (ev) => startDrag(chart, ev));
  svg.addEventListener('pointermove', (ev) => moveDrag(chart, ev));
  svg.addEventListener('pointerup', (ev) => endDrag(chart, ev));
  svg.addEventListener('pointercancel', (ev) => endDrag(chart, ev));
  charts.set(key, chart);
  return chart;
}

function chartDomain(chart, values) {
  let lo = Math.min(...chart.lo, ...values), hi = Math.max(...chart.hi, ...values);
  if (chart.name === 'density' || chart.kind === 'std') lo = Math.min(lo, 0);
  if (hi - lo < 1e-9) { hi += 1; lo -= 1; }
  const pad = 0.08 * (hi - lo);
  // never below what a value can be: 0 for densities and spreads, the physical limit for means
  const limit = chart.name === 'density' || chart.kind === 'std' ? 0 : editor.schema.mean_limits[chart.name][0];
  const floor = lo >= limit ? limit : -Infinity;
  return [Math.max(lo - pad, floor), hi + pad];
}

const xOf = (j, n, W) => PL + (W - PL - PR) * j / (n - 1);
const yOf = (v, d) => PT + (H - PT - PB) * (1 - (v - d[0]) / (d[1] - d[0]));
const vOf = (y, d) => d[0] + (1 - (y - PT) / (H - PT - PB)) * (d[1] - d[0]);

function renderChart(chart, force = false) {
  const values = chart.drag ? chart.values : profileValues(chart.lid, chart.name, chart.kind).slice();
  chart.values = values;
  if (!chart.drag) chart.domain = chartDomain(chart, values);
  const d = chart.domain, n = values.length;
  const W = chart.W;
  const top = chart.hi.map((v, j) => `${xOf(j, n, W)},${yOf(v, d)}`);
  const bot = chart.lo.map((v, j) => `${xOf(j, n, W)},${yOf(v, d)}`).reverse();
  chart.band.setAttribute('points', top.concat(bot).join(' '));
  chart.curve.setAttribute('points', values.map((v, j) => `${xOf(j, n, W)},${yOf(v, d)}`).join(' '));
  chart.points.forEach((c, j) => { c.setAttribute('cx', xOf(j, n, W)); c.setAttribute('cy', yOf(values[j], d)); });
  chart.yTop.textContent = fmt(d[1]);
  chart.yBot.textContent = fmt(d[0]);
  chart.inputs.forEach((input, j) => {
    if (force || document.activeElement !== input || chart.drag) {
      input.value = fmt(values[j]);
      input.title = `control point ${j + 1}: ${values[j]} (calibrated range [${fmt(chart.lo[j])}, ${fmt(chart.hi[j])}])`;
    }
  });
}

function svgY(chart, ev) {
  const r = chart.svg.getBoundingClientRect();
  return (ev.clientY - r.top) / r.height * H;
}

function startDrag(chart, ev) {
  const t = ev.target;
  if (!t.classList || !t.classList.contains('pt')) return;
  ev.preventDefault();
  const j = Number(t.dataset.index);
  chart.drag = { index: j, gesture: `g${Date.now()}-${++gestureCounter}` };
  t.classList.add('drag');
  chart.svg.setPointerCapture(ev.pointerId);
}

function moveDrag(chart, ev) {
  if (!chart.drag) return;
  const j = chart.drag.index;
  let v = vOf(svgY(chart, ev), chart.domain);
  v = Math.min(Math.max(v, chart.lo[j]), chart.hi[j]); // the editor keeps values in the calibrated range
  v = Number(v.toPrecision(5));
  chart.values[j] = v;
  renderChart(chart);
  send('/api/edit', { lid: chart.lid, name: chart.name, kind: chart.kind, index: j, value: v,
                      gesture: chart.drag.gesture }, { key: `drag:${chart.key}:${j}` });
}

function endDrag(chart, ev) {
  if (!chart.drag) return;
  chart.points[chart.drag.index].classList.remove('drag');
  chart.drag = null;
  try { chart.svg.releasePointerCapture(ev.pointerId); } catch (e) { /* already released */ }
  renderChart(chart);
}

function buildCharts() {
  const root = $('#charts');
  for (const lid of editor.schema.lids) {
    const box = document.createElement('div');
    box.className = 'lid-charts' + (lid === 'upper' ? '' : ' hidden');
    box.dataset.lid = lid;
    root.appendChild(box);
    const group = (text) => { const g = document.createElement('div'); g.className = 'group-title'; g.textContent = text; box.appendChild(g); };
    group('along the lid');
    makeChart(box, lid, 'density', 'mean', { wide: true });
    for (const name of editor.schema.lid_params) {
      makeChart(box, lid, name, 'mean');
      makeChart(box, lid, name, 'std');
    }
    group('along the lash (thickness and colour)');
    for (const name of editor.schema.lash_params) {
      makeChart(box, lid, name, 'mean', { along: true });
      makeChart(box, lid, name, 'std', { along: true });
    }
  }
  document.querySelectorAll('.lid-tab').forEach((tab) => tab.addEventListener('click', () => {
    document.querySelectorAll('.lid-tab').forEach((t) => t.classList.toggle('active', t === tab));
    document.querySelectorAll('.lid-charts').forEach((b) => b.classList.toggle('hidden', b.dataset.lid !== tab.dataset.lid));
  }));
}

// -- side panel --------------------------------------------------------------------------
const sliders = {};

function buildSide() {
  const root = $('#morphology');
  const steps = { fissure_width: 0.1, fissure_height: 0.1, canthal_tilt: 0.1, aperture: 0.01 };
  const names = { fissure_width: 'Fissure width', fissure_height: 'Fissure height', canthal_tilt: 'Canthal tilt',
                  aperture: 'Aperture' };
  for (const [field, spec] of Object.entries(editor.schema.morphology)) {
    const row = document.createElement('div');
    row.className = 'row';
    row.innerHTML = `<label for="m-${field}" title="${spec.unit}">${names[field] || field}</label>
      <input type="range" id="m-${field}" min="${spec.min}" max="${spec.max}" step="${steps[field] || 0.1}">
      <span class="value"></span>`;
    root.appendChild(row);
    const input = row.querySelector('input');
    let gesture = null;
    input.addEventListener('input', () => {
      gesture = gesture || `m${Date.now()}-${++gestureCounter}`;
      row.querySelector('.value').textContent = fmt(Number(input.value));
      send('/api/morphology', { changes: { [field]: Number(input.value) }, gesture }, { key: `morph:${field}` });
    });
    input.addEventListener('change', () => { gesture = null; });
    sliders[field] = { input, value: row.querySelector('.value') };
  }
  $('#side').addEventListener('change', (ev) => {
    if (ev.target.id === 'side') send('/api/morphology', { changes: { side: ev.target.value } });
  });
  $('#seed').addEventListener('change', () => {
    const text = $('#seed').value.trim();
    const n = Number(text);
    send('/api/seed', { seed: text !== '' && Number.isInteger(n) ? n : text });
  });
  $('#resample').addEventListener('click', () => send('/api/resample', {}));
  $('#transfer').addEventListener('click', async () => {
    // the server opens no path a page names: the chosen files' contents go up instead
    const chosen = Array.from($('#eye-files').files);
    if (!chosen.length) { send('/api/transfer', { eye: null }); return; }
    const files = await Promise.all(chosen.map(async (file) => (file.name.toLowerCase().endsWith('.json')
      ? { name: file.name, text: await file.text() }
      : { name: file.name, base64: toBase64(await file.arrayBuffer()) })));
    $('#eye-files').value = '';
    send('/api/transfer', { files });
  });
  $('#undo').addEventListener('click', () => send('/api/undo', {}));
  $('#redo').addEventListener('click', () => send('/api/redo', {}));
  document.addEventListener('keydown', (ev) => {
    const typing = ['INPUT', 'SELECT', 'TEXTAREA'].includes(document.activeElement?.tagName);
    if (typing || !(ev.ctrlKey || ev.metaKey)) return;
    const k = ev.key.toLowerCase();
    if (k === 'z' && !ev.shiftKey) { ev.preventDefault(); send('/api/undo', {}); }
    if ((k === 'z' && ev.shiftKey) || k === 'y') { ev.preventDefault(); send('/api/redo', {}); }
  });
  $('#load-file').addEventListener('change', async (ev) => {
    const file = ev.target.files[0];
    if (!file) return;
    const text = await file.text();
    ev.target.value = '';
    send('/api/params', { name: file.name, text });
  });
  $('#export-format').addEventListener('change', () => {
    const f = $('#export-format').value;
    $('#export').href = `/api/export?format=${f}`;
    $('#export').setAttribute('download', `lashes.${f}`);
  });
}

function updateUI(force = false) {
  const s = editor.state;
  for (const chart of charts.values()) renderChart(chart, force);
  $('#undo').disabled = !s.can_undo;
  $('#redo').disabled = !s.can_redo;
  if (force || document.activeElement !== $('#seed')) $('#seed').value = s.seed;
  const m = s.morphology;
  for (const [field, sl] of Object.entries(sliders)) {
    sl.input.disabled = !m;
    if (m && document.activeElement !== sl.input) sl.input.value = m[field];
    sl.value.textContent = m ? fmt(m[field]) : '-';
  }
  $('#side').disabled = !m;
  if (m) $('#side').value = m.side;
  $('#eye-source').textContent = `eye: ${s.eye_source}`;
  const lc = $('#lash-count');
  lc.dataset.upper = s.counts.upper;
  lc.dataset.lower = s.counts.lower;
  lc.textContent = `lashes: upper ${s.counts.upper} · lower ${s.counts.lower}`;
  $('#counts').innerHTML = editor.schema.lids.map((lid) =>
    `${lid}: ${fmt(s.expected[lid])} expected, ${s.counts[lid]} sampled`).join('<br>');
}

// -- 3D view -----------------------------------------------------------------------------
const view = {};
const MATERIALS = {
  skin: { color: [0.45, 0.28, 0.20], roughness: 0.75 }, sclera: { color: [0.80, 0.76, 0.72], roughness: 0.3 },
  conjunctiva: { color: [0.60, 0.32, 0.30], roughness: 0.4 }, iris: { color: [0.20, 0.10, 0.05], roughness: 0.6 },
  pupil: { color: [0.01, 0.01, 0.01], roughness: 0.5 },
  cornea: { color: [0.9, 0.9, 0.9], roughness: 0.05, transparent: true, opacity: 0.12, depthWrite: false },
  tear: { color: [0.55, 0.30, 0.27], roughness: 0.1 },
};

function initView() {
  const host = $('#view3d');
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  host.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x23262c);
  const camera = new THREE.PerspectiveCamera(24, 1, 5, 2000);
  camera.position.set(8, 14, 120);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(0, 1.5, 11);
  controls.update();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x3a3230, 1.6));
  const key = new THREE.DirectionalLight(0xffffff, 2.2);
  key.position.set(-170, 150, 300);
  scene.add(key);
  const fill = new THREE.DirectionalLight(0xffffff, 0.7);
  fill.position.set(230, 20, 260);
  scene.add(fill);
  const eyeGroup = new THREE.Group();
  scene.add(eyeGroup);
  Object.assign(view, { renderer, scene, camera, controls, eyeGroup, lashes: {} });
  controls.addEventListener('change', render);
  new ResizeObserver(() => {
    const w = Math.max(host.clientWidth, 1), h = Math.max(host.clientHeight, 1);
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    render();
  }).observe(host);
}

function render() {
  view.renderer.render(view.scene, view.camera);
  if (editor.bench) view.renderer.getContext().finish();
  editor.drawn += 1;
}

async function loadEye() {
  const res = await fetch('/api/eye');
  const data = await res.json();
  for (const child of [...view.eyeGroup.children]) {
    view.eyeGroup.remove(child);
    child.geometry.dispose();
    child.material.dispose();
  }
  for (const [name, mesh] of Object.entries(data.meshes)) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(decode(mesh.positions, Float32Array), 3));
    g.setIndex(new THREE.BufferAttribute(decode(mesh.indices, Uint32Array), 1));
    g.computeVertexNormals();
    const spec = MATERIALS[mesh.material] || MATERIALS.skin;
    const mat = new THREE.MeshStandardMaterial({
      color: new THREE.Color().setRGB(...spec.color), roughness: spec.roughness, metalness: 0,
      side: THREE.DoubleSide, transparent: !!spec.transparent, opacity: spec.opacity ?? 1,
      depthWrite: spec.depthWrite ?? true,
    });
    const m = new THREE.Mesh(g, mat);
    m.name = name;
    view.eyeGroup.add(m);
  }
  editor.eyeVersion = data.eye_version;
  render();
}

function lashIndex(n, samples) {
  const idx = new Uint32Array(n * (samples - 1) * 2);
  let k = 0;
  for (let i = 0; i < n; i++) {
    for (let j = 0; j < samples - 1; j++) { idx[k++] = i * samples + j; idx[k++] = i * samples + j + 1; }
  }
  return idx;
}

function drawGeometry(geo) {
  for (const [lid, d] of Object.entries(geo.lids)) {
    const pts = decode(d.points, Float32Array);
    const col = decode(d.albedo, Float32Array);
    let obj = view.lashes[lid];
    if (!obj || obj.count !== d.count) {
      if (obj) { view.scene.remove(obj.lines); obj.lines.geometry.dispose(); }
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(pts, 3));
      g.setAttribute('color', new THREE.BufferAttribute(col, 3));
      g.setIndex(new THREE.BufferAttribute(lashIndex(d.count, geo.samples), 1));
      const mat = new THREE.LineBasicMaterial({ vertexColors: true });
      const lines = new THREE.LineSegments(g, mat);
      lines.frustumCulled = false;
      view.scene.add(lines);
      obj = view.lashes[lid] = { lines, count: d.count };
    } else {
      const g = obj.lines.geometry;
      g.attributes.position.array.set(pts);
      g.attributes.position.needsUpdate = true;
      g.attributes.color.array.set(col);
      g.attributes.color.needsUpdate = true;
    }
  }
  editor.geometryVersion = geo.version;
  render();
}

// -- preview -----------------------------------------------------------------------------
async function previewLoop() {
  let version = -1, spp = 0, url = null;
  const status = $('#preview-status');
  for (;;) {
    let res;
    try {
      res = await fetch(`/api/preview?version=${version}&spp=${spp}&timeout=10`);
    } catch (e) {
      status.textContent = 'preview: server unreachable';
      await new Promise((r) => setTimeout(r, 2000));
      continue;
    }
    if (res.status === 404) { status.textContent = 'preview: off'; return; }
    if (res.status === 204) {
      if (version < 0) status.textContent = `preview: ${res.headers.get('X-Preview-Status') || 'starting'}`;
      continue;
    }
    if (!res.ok) {
      const err = await res.json().catch(() => ({ error: res.statusText }));
      status.textContent = `preview: ${err.error}`;
      await new Promise((r) => setTimeout(r, 1000));
      continue;
    }
    const blob = await res.blob();
    version = Number(res.headers.get('X-Version'));
    spp = Number(res.headers.get('X-Spp'));
    const seconds = Number(res.headers.get('X-Seconds'));
    if (url) URL.revokeObjectURL(url);
    url = URL.createObjectURL(blob);
    $('#preview').src = url;
    editor.preview = { version, spp, seconds, t: performance.now() };
    const stale = version < editor.state.version ? ' (newer edit rendering)' : '';
    status.textContent = `Mitsuba preview: ${spp} spp, ${seconds.toFixed(2)} s${stale}`;
  }
}

// -- start -------------------------------------------------------------------------------
async function start() {
  const res = await fetch('/api/state');
  const data = await res.json();
  editor.schema = data.schema;
  editor.state = data.state;
  buildCharts();
  buildSide();
  initView();
  updateUI();
  const [geo] = await Promise.all([fetch('/api/geometry').then((r) => r.json()), loadEye()]);
  drawGeometry(geo);
  if (data.preview) {
    $('#preview').width = data.preview.width;
    $('#preview').height = data.preview.height;
    previewLoop();
  } else {
    $('#preview').hidden = true;
    $('#preview-status').textContent = 'preview: off (lashgen edit --no-preview)';
  }
  editor.ready = true;
  message('ready');
}

start().catch((e) => { message(`editor failed to start: ${e}`, true); throw e; });
