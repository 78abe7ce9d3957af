// The cell view's page: the arm in 3-D (three.js), live plots (uPlot), the program, the
// status and the teach pendant. Everything comes from the JSON API and the WebSocket stream
// of upsrun --serve (docs/cell-view.md); nothing is computed here that the server knows.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import uPlot from 'uplot';

const $ = (id) => document.getElementById(id);
const token = new URLSearchParams(location.search).get('token') || '';
const view = { robot: null, meta: null, client: null, status: {}, state: null, live: true };
window.ups = view;   // for tests and the curious: the last state, the status, the commands

// ---- the API -------------------------------------------------------------------------
const getJSON = (path) => fetch(path).then((r) => r.json());
let ws = null, nextId = 1;
const pending = new Map();
function send(cmd, args = {}) {
  return new Promise((resolve) => {
    if (!ws || ws.readyState !== 1) return resolve({ ok: false, error: 'not connected' });
    const id = nextId++;
    pending.set(id, resolve);
    ws.send(JSON.stringify({ cmd, token, id, ...args }));
  });
}
view.command = (cmd, args) => command(cmd, args);
async function command(cmd, args) {
  const r = await send(cmd, args);
  const el = $('reply');
  el.textContent = r.ok ? `${cmd}: ok` : `${cmd}: ${r.error}`;
  el.className = r.ok ? '' : 'bad';
  return r;
}

// ---- the scene -----------------------------------------------------------------------
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf9fafb);
const camera = new THREE.PerspectiveCamera(45, 1, 1, 5000);
camera.up.set(0, 0, 1);
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
$('scene').appendChild(renderer.domElement);
const controls = new OrbitControls(camera, renderer.domElement);
scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.4);
sun.position.set(100, -150, 250);
scene.add(sun);
const grid = new THREE.GridHelper(240, 24, 0xbbc3cc, 0xdde2e7);
grid.rotation.x = Math.PI / 2;
scene.add(grid);
scene.add(new THREE.AxesHelper(24));

const mat = (color, opacity = 1) => new THREE.MeshStandardMaterial({ color, roughness: 0.55, metalness: 0.1,
  transparent: opacity < 1, opacity, depthWrite: opacity >= 1 });
const unitCyl = new THREE.CylinderGeometry(1, 1, 1, 20);
const unitBox = new THREE.BoxGeometry(1, 1, 1);
const sphere = new THREE.SphereGeometry(1, 16, 12);
const Y = new THREE.Vector3(0, 1, 0);

// A body stretched between two points: a cylinder (a link, a rod) or a box (a slide).
function stretch(mesh, a, b, r) {
  const d = new THREE.Vector3().subVectors(b, a);
  const len = d.length();
  mesh.visible = len > 1e-6;
  if (!mesh.visible) return;
  mesh.position.copy(a).addScaledVector(d, 0.5);
  mesh.quaternion.setFromUnitVectors(Y, d.divideScalar(len));
  mesh.scale.set(r, len, r);
}

class Arm {
  constructor(nFrames, prismatic, nRods) {
    this.group = new THREE.Group();
    this.links = [];
    for (let i = 0; i + 1 < nFrames; i++) {
      const slide = i >= 1 && prismatic[i - 1];   // the link that ends at a prismatic joint's frame: a slide
      const m = new THREE.Mesh(slide ? unitBox : unitCyl, mat(slide ? 0x6aa3e8 : 0x2f6db5));
      m.userData.r = slide ? 3.2 : 2.2;
      this.links.push(m);
      this.group.add(m);
    }
    this.joints = [];
    for (let i = 0; i < nFrames; i++) {
      const s = new THREE.Mesh(sphere, mat(0x334155));
      s.scale.setScalar(i === nFrames - 1 ? 1.6 : 2.6);
      this.joints.push(s);
      this.group.add(s);
    }
    this.rods = [];
    for (let i = 0; i < nRods; i++) {
      const m = new THREE.Mesh(unitCyl, mat(0xd9a21b));
      m.userData.r = 0.8;
      this.rods.push(m);
      this.group.add(m);
    }
    this.tool = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 12, 0xc8241b, 3, 2);
    this.group.add(this.tool);
  }
  update(frames, rods, toolAxis) {
    if (!frames) return;
    const p = frames.map((f) => new THREE.Vector3(f[0], f[1], f[2]));
    this.links.forEach((m, i) => stretch(m, p[i], p[i + 1], m.userData.r));
    this.joints.forEach((s, i) => s.position.copy(p[i]));
    (rods || []).forEach((r, i) => this.rods[i] && stretch(this.rods[i], new THREE.Vector3(r[0], r[1], r[2]),
      new THREE.Vector3(r[3], r[4], r[5]), this.rods[i].userData.r));
    if (toolAxis) {
      this.tool.position.copy(p[p.length - 1]);
      this.tool.setDirection(new THREE.Vector3(...toolAxis));
    }
  }
}

// The arm where the driver measured it: a thin line through its frames and its rods.
class Ghost {
  constructor(nFrames, nRods) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array((nFrames - 1 + nRods) * 6), 3));
    this.n = nFrames;
    this.line = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0xe08a1e, depthTest: false }));
    this.line.renderOrder = 2;
    this.line.frustumCulled = false;
    this.group = this.line;
  }
  update(frames, rods) {
    if (!frames) return;
    const a = this.line.geometry.attributes.position;
    let k = 0;
    for (let i = 0; i + 1 < frames.length && i + 1 < this.n; i++) {
      a.setXYZ(k++, ...frames[i]);
      a.setXYZ(k++, ...frames[i + 1]);
    }
    for (const r of rods || []) { a.setXYZ(k++, r[0], r[1], r[2]); a.setXYZ(k++, r[3], r[4], r[5]); }
    a.needsUpdate = true;
  }
}

// The carriage (a robot with [carriage], Eq. 23's b_z): a platform under the arm's base, which
// the server's frames already raise by the carriage's height.
class Carriage {
  constructor() {
    this.mesh = new THREE.Mesh(unitBox, mat(0x8b6b3d));
    this.mesh.scale.set(28, 28, 3);
    this.group = this.mesh;
  }
  update(base) {
    if (base) this.mesh.position.set(base[0], base[1], base[2] - 1.5 - 2.6);   // its top under the base's joint
  }
}

let arm = null, ghost = null, carriage = null;
const pathMax = 20000;
const pathGeom = new THREE.BufferGeometry();
pathGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(pathMax * 3), 3));
pathGeom.setDrawRange(0, 0);
const path = new THREE.Line(pathGeom, new THREE.LineBasicMaterial({ color: 0x17a34a }));
path.frustumCulled = false;
scene.add(path);
let pathN = 0, pathRun = -1;
function pathAdd(v) {
  if (pathN >= pathMax) return;
  pathGeom.attributes.position.setXYZ(pathN++, v[0], v[1], v[2]);
  pathGeom.attributes.position.needsUpdate = true;
  pathGeom.setDrawRange(0, pathN);
}
function pathReset() { pathN = 0; pathGeom.setDrawRange(0, 0); }

function boxMesh(b, color, opacity, wire) {
  const size = b.max.map((v, i) => v - b.min[i]);
  const center = b.max.map((v, i) => (v + b.min[i]) / 2);
  const m = wire
    ? new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.BoxGeometry(...size)), new THREE.LineBasicMaterial({ color }))
    : new THREE.Mesh(new THREE.BoxGeometry(...size), mat(color, opacity));
  m.position.set(...center);
  m.name = b.name;
  return m;
}

function resize() {
  const el = $('scene');
  renderer.setSize(el.clientWidth, el.clientHeight, false);
  renderer.domElement.style.width = '100%';
  renderer.domElement.style.height = '100%';
  camera.aspect = el.clientWidth / Math.max(1, el.clientHeight);
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
let frameCount = 0;
function render() {
  controls.update();
  renderer.render(scene, camera);
  frameCount++;
  view.frames = frameCount;
  requestAnimationFrame(render);
}

// ---- plots ---------------------------------------------------------------------------
const plotKinds = [
  { key: 'q', title: 'position', unit: (u) => u },
  { key: 'qd', title: 'velocity', unit: (u) => `${u}/s` },
  { key: 'qdd', title: 'acceleration', unit: (u) => `${u}/s²` },
  { key: 'fe', title: 'following error', unit: (u) => u },
];
const rec = { tick: [], q: [], qd: [], qdd: [], m: [], seg: [], blend: [] };   // per tick; q etc. per actuator
let plots = [], marks = [], plotDirty = false;
function recReset() {
  for (const k of Object.keys(rec)) rec[k] = [];
  marks = [];
  plotDirty = true;
}
function recAdd(tick, seg, blend, q, qd, qdd, m) {
  const n = rec.tick.length;
  if (n && seg !== rec.seg[n - 1]) marks.push({ tick, kind: 'segment', seg });
  if (n && blend !== rec.blend[n - 1]) marks.push({ tick, kind: 'blend', on: blend });
  rec.tick.push(tick); rec.seg.push(seg); rec.blend.push(blend);
  rec.q.push(q); rec.qd.push(qd); rec.qdd.push(qdd); rec.m.push(m);
  plotDirty = true;
}
view.marks = () => marks;
// What the scene draws now, for tests: the arm's base (its first joint's position), its TCP
// (the last joint's), and the carriage's platform (null without one), world frame, inches.
view.scene = () => {
  const xyz = (o) => (o ? [o.position.x, o.position.y, o.position.z] : null);
  return { base: xyz(arm && arm.joints[0]), tcp: xyz(arm && arm.joints[arm.joints.length - 1]), carriage: xyz(carriage && carriage.mesh) };
};
view.plots = () => plots;

function markHook(u) {
  const ctx = u.ctx;
  ctx.save();
  for (const mk of marks) {
    const x = u.valToPos(mk.tick, 'x', true);
    if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) continue;
    ctx.strokeStyle = mk.kind === 'segment' ? '#6a3fb5' : '#b5543f';
    ctx.setLineDash(mk.kind === 'segment' ? [] : [5, 4]);
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(x, u.bbox.top);
    ctx.lineTo(x, u.bbox.top + u.bbox.height);
    ctx.stroke();
  }
  ctx.restore();
}

function makePlots() {
  const grid = $('plot-grid');
  grid.innerHTML = '';
  plots = [];
  const axis = +$('plot-axis').value;
  const unit = view.robot.actuators[axis].unit;
  for (const k of plotKinds) {
    const div = document.createElement('div');
    grid.appendChild(div);
    const series = [{ label: 'tick' }, { label: k.key === 'fe' ? 'measured − set point' : 'set point', stroke: '#2f6db5', width: 1.5 }];
    if (k.key === 'q') series.push({ label: 'measured', stroke: '#e08a1e', width: 1, dash: [4, 3] });
    const u = new uPlot({
      title: `${view.robot.actuators[axis].name} ${k.title} (${k.unit(unit)})`,
      width: Math.max(300, (grid.clientWidth - 8) / 2), height: 170,
      scales: { x: { time: false } }, series, legend: { show: true },
      hooks: { draw: [markHook] },
    }, [[], [], ...(k.key === 'q' ? [[]] : [])], div);
    u.kind = k.key;
    plots.push(u);
  }
  plotDirty = true;
}
function updatePlots() {
  if (!plotDirty || !plots.length) return;
  plotDirty = false;
  const a = +$('plot-axis').value;
  for (const u of plots) {
    const col = (arr) => arr.map((v) => v[a]);
    let data;
    if (u.kind === 'q') data = [rec.tick, col(rec.q), col(rec.m)];
    else if (u.kind === 'fe') data = [rec.tick, rec.m.map((v, i) => v[a] - rec.q[i][a])];
    else data = [rec.tick, col(rec[u.kind])];
    u.setData(data);
  }
}
setInterval(updatePlots, 150);

// ---- state ---------------------------------------------------------------------------
const fmt = (v) => (v === null || v === undefined ? '–' : (Math.abs(v) < 5e-7 ? 0 : v).toFixed(3));
function showState(s) {
  view.state = s;
  $('st-tick').textContent = s.tick;
  $('st-seg').textContent = s.segment || '–';
  $('st-line').textContent = s.line || '–';
  if (arm) arm.update(s.frames, s.rods, s.tool_axis);
  if (ghost) ghost.update(s.m_frames, s.m_rods);
  if (carriage && s.frames) carriage.update(s.frames[0]);
  // (a line of its own: the status line's length changes, the layout below it must not)
  $('st-carriage').textContent = s.carriage === undefined ? '' : `carriage ${fmt(s.carriage)} in`;
  document.querySelectorAll('#program li.current').forEach((li) => li.classList.remove('current'));
  if (s.line && view.status.job === 'run') {
    const li = $('program').children[s.line - 1];
    if (li) li.classList.add('current');
  }
  showAxes(s);
  $('mode').textContent = [s.blending ? 'continuous path: blending' : '', view.status.paused ? 'feed hold' : ''].filter(Boolean).join(' · ');
}

function onState(s) {
  if (!view.live) return;
  if (s.running && s.run !== pathRun) {
    pathRun = s.run;
    pathReset();
    recReset();
  }
  if (s.running || s.segment) {
    if (s.tcp) pathAdd(s.tcp.vect);
    recAdd(s.tick, s.segment, s.blending, s.q, s.qd, s.qdd, s.m);
  }
  showState(s);
}

function onStatus(st) {
  const was = view.status;
  view.status = st;
  const job = $('job');
  job.textContent = st.busy ? `${st.job} #${st.run}` : st.faulted ? 'faulted' : 'idle';
  job.className = 'badge ' + (st.busy ? 'ok' : st.faulted ? 'bad' : '');
  const mine = st.holder && st.holder === view.client;
  const h = $('holder');
  h.textContent = st.holder ? `pendant: ${mine ? 'this page' : st.holder}` : 'pendant: free';
  h.className = 'badge ' + (st.holder ? (mine ? 'ok' : 'warn') : '');
  $('pendant-who').textContent = !token ? '(watching: open the URL with the token to move the arm)'
    : mine ? '(held by this page)' : st.holder ? `(held by ${st.holder}: taking it over is explicit)` : '(free)';
  $('take').textContent = st.holder && !mine ? 'take over the pendant' : 'take the pendant';
  const oc = $('st-outcome');
  oc.textContent = st.busy ? '' : st.outcome ? `${st.outcome}${st.stop ? ` (${st.stop})` : ''}` : '';
  oc.className = st.exit ? 'bad' : '';
  $('st-output').textContent = st.output || '';
  $('st-output').scrollTop = 1e9;
  for (const id of ['take', 'run', 'pause', 'resume', 'teach']) $(id).disabled = !token;
  document.querySelectorAll('#axes button').forEach((b) => { b.disabled = !token || (st.busy && st.job !== 'jog'); });
  if (was.busy && !st.busy) loadReplay();
  if (was.holder && was.holder === view.client && st.holder !== view.client) {
    $('reply').textContent = st.holder ? `the pendant was taken over by ${st.holder}` : 'the pendant was released';
    $('reply').className = 'bad';
  }
}

// ---- the pendant ---------------------------------------------------------------------
const space = () => document.querySelector('input[name=space]:checked').value;
const continuous = () => document.querySelector('input[name=jogmode]:checked').value === 'continuous';
const cartNames = ['x', 'y', 'z', 'rx', 'ry', 'rz'];
function axesOf(sp) {
  const r = view.robot;
  if (sp === 'actuator') return r.actuators.map((a) => ({ name: a.name, unit: a.unit }));
  if (sp === 'joint') return r.joints.map((j) => ({ name: j.name, unit: j.unit }));
  return cartNames.map((n, i) => ({ name: n, unit: i < 3 ? 'in' : 'deg' }));
}
function valuesOf(sp, s) {
  if (!s) return [];
  if (sp === 'actuator') return s.q;
  if (sp === 'joint') return s.phi || [];
  return s.tcp ? [...s.tcp.vect, ...s.tcp.rxyz] : [];
}
let alive = null;
function jogStart(axis, dir) {
  const args = { space: space(), axis, dir, continuous: continuous(), step: +$('step').value, fraction: $('fraction').value / 100 };
  command('jog', args);
  if (args.continuous) {
    clearInterval(alive);
    alive = setInterval(() => send('jog_alive'), 300);
  }
}
function jogEnd() {
  if (!continuous()) return;
  clearInterval(alive);
  alive = null;
  send('jog_stop');
}
function buildAxes() {
  const t = $('axes');
  t.innerHTML = '';
  axesOf(space()).forEach((a, i) => {
    const tr = document.createElement('tr');
    tr.innerHTML = `<td>${a.name}</td><td class="v" id="ax-${i}">–</td><td>${a.unit}</td>`;
    for (const dir of [-1, 1]) {
      const td = document.createElement('td');
      const b = document.createElement('button');
      b.textContent = dir < 0 ? '−' : '+';
      b.dataset.axis = i; b.dataset.dir = dir;
      b.className = `jog jog-${i}-${dir < 0 ? 'minus' : 'plus'}`;
      b.addEventListener('pointerdown', (e) => { e.preventDefault(); b.setPointerCapture(e.pointerId); jogStart(i, dir); });
      b.addEventListener('pointerup', jogEnd);
      b.addEventListener('pointercancel', jogEnd);
      b.addEventListener('lostpointercapture', jogEnd);
      td.appendChild(b);
      tr.appendChild(td);
    }
    t.appendChild(tr);
  });
  showAxes(view.state);
  onStatus(view.status);
}
function showAxes(s) {
  const v = valuesOf(space(), s);
  v.forEach((x, i) => { const el = $(`ax-${i}`); if (el) el.textContent = fmt(x); });
  const here = $('here');
  if (s && here) {
    here.innerHTML = `<div><b>actuator</b> (${s.q.map(fmt).join(', ')})</div>` +
      `<div><b>joint</b> (${(s.phi || []).map(fmt).join(', ')})</div>` +
      (s.tcp ? `<div><b>trans</b> rxyz(${s.tcp.rxyz.map(fmt).join(', ')}) vect(${s.tcp.vect.map(fmt).join(', ')})</div>` : '');
  }
}
window.addEventListener('blur', () => { if (alive) jogEnd(); });
document.addEventListener('visibilitychange', () => { if (document.hidden && alive) jogEnd(); });

// ---- replay --------------------------------------------------------------------------
let replayRows = [], replayTimer = null;
let replayFile = null;   // the rows of a trace file ({q, m} each), when one is replayed
async function loadReplay() {
  replayFile = null;
  const t = await getJSON('/api/trace');
  replayRows = t.rows || [];
  const sl = $('replay-slider');
  sl.max = Math.max(0, replayRows.length - 1);
  sl.disabled = $('replay-play').disabled = replayRows.length === 0;
  $('replay-at').textContent = replayRows.length ? `run #${t.run}: ${replayRows.length} ticks` : 'no finished run';
  view.replayRows = replayRows.length;
  view.replaySource = replayRows.length ? `run #${t.run}` : null;
}
async function replayTo(i) {
  const row = replayRows[i];
  if (!row) return;
  view.live = false;
  $('replay-live').disabled = false;
  const s = replayFile
    ? await fetch('/api/pose', { method: 'POST', body: JSON.stringify({ tick: row[0], ...replayFile[i] }) }).then((r) => r.json())
    : await getJSON(`/api/frames?index=${i}`);
  showState(s);
  $('replay-at').textContent = `tick ${row[0]} (${(row[0] * view.meta.tick_ms / 1000).toFixed(2)} s)`;
}
$('replay-slider').addEventListener('input', (e) => replayTo(+e.target.value));
// A trace written by upsrun --trace (tick,t,q1..,qd1..,qdd1..,m1..,x,y,z,rx,ry,rz): its rows
// replayed on this robot, its TCP path drawn, its plots shown.
$('replay-file').addEventListener('change', async (e) => {
  const f = e.target.files[0];
  if (!f) return;
  const lines = (await f.text()).trim().split('\n');
  const head = lines[0].split(',');
  const n = view.robot.actuators.length;
  const col = (name) => head.indexOf(name);
  const iq = col('q1'), iqd = col('qd1'), iqdd = col('qdd1'), im = col('m1'), ix = col('x'), ic = col('c'), imc = col('mc');
  if (iq < 0 || im < 0) { $('replay-at').textContent = 'not a trace of upsrun --trace'; return; }
  replayFile = [];
  replayRows = [];
  recReset();
  pathReset();
  for (const line of lines.slice(1)) {
    const v = line.split(',').map(Number);
    const q = v.slice(iq, iq + n), m = v.slice(im, im + n);
    replayFile.push({ q, m, ...(ic >= 0 ? { c: v[ic], mc: imc >= 0 ? v[imc] : v[ic] } : {}) });
    replayRows.push([v[0]]);
    recAdd(v[0], 0, false, q, v.slice(iqd, iqd + n), v.slice(iqdd, iqdd + n), m);
    if (ix >= 0 && Number.isFinite(v[ix])) pathAdd([v[ix], v[ix + 1], v[ix + 2] + (ic >= 0 ? v[ic] : 0)]);   // raised by the carriage
  }
  const sl = $('replay-slider');
  sl.max = Math.max(0, replayRows.length - 1);
  sl.disabled = $('replay-play').disabled = replayRows.length === 0;
  $('replay-at').textContent = `${f.name}: ${replayRows.length} ticks`;
  view.replayRows = replayRows.length;
  view.replaySource = f.name;   // what the slider replays (tests wait on it)
  replayTo(0);
});
$('replay-play').addEventListener('click', () => {
  clearInterval(replayTimer);
  const sl = $('replay-slider');
  let i = 0;
  replayTimer = setInterval(() => {
    if (i >= replayRows.length) return clearInterval(replayTimer);
    sl.value = i;
    replayTo(i);
    i += Math.max(1, Math.round(replayRows.length / 300));
  }, 33);
});
$('replay-live').addEventListener('click', () => {
  clearInterval(replayTimer);
  if (replayFile) loadReplay();
  view.live = true;
  $('replay-live').disabled = true;
  getJSON('/api/state').then(showState);
});

// ---- start ---------------------------------------------------------------------------
function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => { $('conn').textContent = token ? 'connected (token)' : 'connected (watching)'; $('conn').className = 'badge ok'; };
  ws.onclose = () => {
    $('conn').textContent = 'disconnected'; $('conn').className = 'badge bad';
    view.connected = false;
    setTimeout(connect, 1000);
  };
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.type === 'state') onState(m);
    else if (m.type === 'status') onStatus(m);
    else if (m.type === 'hello') { view.client = m.client; view.connected = true; }
    else if (m.type === 'reply' && pending.has(m.id)) { pending.get(m.id)(m); pending.delete(m.id); }
  };
}

async function main() {
  const [robot, meta, program] = await Promise.all([getJSON('/api/robot'), getJSON('/api/view'), getJSON('/api/program')]);
  view.robot = robot; view.meta = meta;
  $('robot-name').textContent = `${robot.name} · ${meta.version}`;
  $('script').textContent = program.script || '(none: upsrun --serve PORT SCRIPT)';
  $('positions').textContent = program.positions ? `→ ${program.positions}` : '';
  $('program').innerHTML = '';
  for (const line of (program.text || '').replace(/\n$/, '').split('\n')) {
    const li = document.createElement('li');
    li.textContent = line || ' ';
    $('program').appendChild(li);
  }
  const herediv = document.createElement('div');
  herediv.id = 'here';
  $('axes').after(herediv);
  robot.actuators.forEach((a, i) => { const o = document.createElement('option'); o.value = i; o.textContent = a.name; $('plot-axis').appendChild(o); });
  $('plot-axis').value = Math.min(2, robot.actuators.length - 1);
  $('plot-axis').addEventListener('change', makePlots);

  const first = await getJSON('/api/state');
  const nFrames = first.frames ? first.frames.length : 2;
  arm = new Arm(nFrames, meta.prismatic, meta.rods.length);
  ghost = new Ghost(nFrames, meta.rods.length);
  scene.add(arm.group, ghost.group);
  if (robot.carriage) {
    carriage = new Carriage();
    scene.add(carriage.group);
  }
  const boxes = new THREE.Group();
  if (robot.workspace) boxes.add(boxMesh(robot.workspace, 0x4b5563, 1, true));
  for (const o of robot.obstacles || []) boxes.add(boxMesh(o, 0xc8241b, 0.25, false));
  scene.add(boxes);
  // Frame the cell: the workspace, or the arm.
  const bb = new THREE.Box3().setFromObject(robot.workspace ? boxes : arm.group);
  arm.update(first.frames, first.rods, first.tool_axis);
  bb.expandByObject(arm.group);
  const c = bb.getCenter(new THREE.Vector3()), size = bb.getSize(new THREE.Vector3()).length();
  controls.target.copy(c);
  camera.position.set(c.x - size * 0.55, c.y - size * 0.95, c.z + size * 0.55);
  resize();
  render();
  showState(first);
  makePlots();

  document.querySelectorAll('input[name=space]').forEach((r) => r.addEventListener('change', buildAxes));
  $('fraction').addEventListener('input', () => { $('fraction-v').textContent = `${$('fraction').value} %`; });
  $('stop').addEventListener('click', () => command('stop'));
  $('take').addEventListener('click', () => command('take', { force: !!view.status.holder && view.status.holder !== view.client }));
  $('run').addEventListener('click', () => command('run'));
  $('pause').addEventListener('click', () => command('pause'));
  $('resume').addEventListener('click', () => command('resume'));
  $('teach').addEventListener('click', () => command('teach', { name: $('teach-name').value.trim() }));
  connect();
  buildAxes();
  loadReplay();
  view.ready = true;
}
main().catch((e) => { console.error(e); $('reply').textContent = String(e); });
