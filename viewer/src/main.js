// The viewer page: loads what `mocap view` opened (/api/scene, /api/item/N), builds the
// 3D view, and drives it from the timeline and the keyboard. Exposes its state on
// window.mocapViewer for the browser test.
import { View3D } from './view3d.js';
import { CameraView } from './camview.js';
import { STATE_COLORS, cssColor } from './colors.js';

const $ = (id) => document.getElementById(id);

const state = {
  frame: 0,
  numFrames: 0,
  fps: 120,
  playing: false,
  speed: 1,
  playTime: 0,
  mode: 'label',
  trail: 30,
  show: { markers: true, labels: false, skeleton: true, cameras: true, floor: true },
  session: null,  // {id, data} of the first session opened
  camera: 0,
  stats: null,
};

let view = null;
let camView = null;
const layers = [];  // {item, data, fps, layer, kind}

async function getJson(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
  return r.json();
}

function itemFrame(fps) {
  if (!fps || !state.fps) return state.frame;
  return Math.round((state.frame / state.fps) * fps);
}

function fmt(v, digits = 2) {
  return Number.isFinite(v) ? v.toFixed(digits) : '–';
}

function describe(kind, d) {
  if (kind === 'markers') return `${d.labels.length} markers, ${d.num_frames} frames at ${fmt(d.fps, 0)} Hz`;
  if (kind === 'motion') return `${d.joints.length} joints, ${d.num_frames} frames at ${fmt(d.fps, 0)} Hz`;
  if (kind === 'rig') return `${d.cameras.length} cameras`;
  if (kind === 'session') return `${d.cameras.length} cameras, ${d.frame_count} frames at ${fmt(d.fps, 0)} Hz`;
  return '';
}

function updateLegend() {
  const el = $('legend');
  const resLayer = layers.find((l) => l.kind === 'markers' && l.data.residual);
  if (state.mode === 'label') {
    el.innerHTML = '<span class="sw" style="background:rgb(235,90,60)"></span>left' +
      '<span class="sw" style="background:rgb(80,220,140)"></span>right' +
      '<span class="sw" style="background:rgb(110,120,240)"></span>centre' +
      '<span class="sw" style="background:rgb(153,153,153)"></span>unlabelled';
  } else if (state.mode === 'residual') {
    const unit = resLayer ? resLayer.data.residual_unit : '';
    const max = unit === 'px' ? 2 : unit === 'mm' ? 4 : 1;
    el.innerHTML = resLayer
      ? `0<span class="ramp"></span>${max} ${unit}` + (resLayer.data.residual_source ? ` (${resLayer.data.residual_source})` : '')
      : 'the marker files carry no residuals: open the session with them to get reprojection residuals';
  } else {
    const s = (k, t) => `<span class="sw" style="background:${cssColor(STATE_COLORS[k])}"></span>${t}`;
    el.innerHTML = resLayer
      ? s('measured', 'measured') + s('filled', 'gap-filled / not seen') + s('unlabelled', 'unlabelled')
      : s('unknown', 'no residuals in the file') + s('unlabelled', 'unlabelled');
  }
}

function updateInfo(stats, joints) {
  const t = state.frame / (state.fps || 1);
  $('info-time').textContent = `${t.toFixed(3)} s`;
  $('info-markers').textContent = stats.total ? `${stats.seen} / ${stats.total}` : '–';
  $('info-markers').dataset.seen = String(stats.seen);
  $('info-residual').textContent = stats.resN
    ? `${fmt(stats.resSum / stats.resN)} / ${fmt(stats.resMax)} ${stats.unit}`
    : '–';
  $('info-filled').textContent = stats.total && stats.hasResidual ? String(stats.filled) : '–';
  $('info-joints').textContent = joints ? String(joints) : '–';
  const s = state.session;
  if (s && s.data.detections_per_frame) {
    const f = itemFrame(s.data.fps);
    const n = s.data.detections_per_frame[f];
    $('info-detections').textContent = n === undefined ? '–' : String(n);
  }
}

function setFrame(f) {
  const n = Math.max(1, state.numFrames);
  state.frame = Math.max(0, Math.min(n - 1, Math.round(f)));
  const stats = { seen: 0, total: 0, resSum: 0, resN: 0, resMax: 0, filled: 0, unit: '', hasResidual: false };
  let joints = 0;
  for (const l of layers) {
    if (l.kind === 'markers') {
      const s = l.layer.update(itemFrame(l.fps), state.mode, state.trail, state.show.markers);
      stats.seen += s.seen;
      stats.total += s.total;
      stats.resSum += s.resSum;
      stats.resN += s.resN;
      stats.resMax = Math.max(stats.resMax, s.resMax);
      stats.filled += s.filled;
      if (l.data.residual) stats.hasResidual = true, stats.unit = s.unit;
    } else if (l.kind === 'motion') {
      joints += l.layer.update(itemFrame(l.fps), state.show.skeleton);
    }
  }
  state.stats = stats;
  view.render();
  const counter = $('frame-counter');
  counter.textContent = `frame ${state.frame + 1} / ${state.numFrames}`;
  counter.dataset.frame = String(state.frame);
  $('scrub').value = String(state.frame);
  updateInfo(stats, joints);
  if (state.session) camView.request(state.session.id, state.camera, itemFrame(state.session.data.fps));
}

function setPlaying(on) {
  state.playing = on && state.numFrames > 1;
  state.playTime = state.frame / state.fps;
  const b = $('play');
  b.querySelector('.i-play').hidden = state.playing;
  b.querySelector('.i-pause').hidden = !state.playing;
  b.setAttribute('aria-label', state.playing ? 'Pause' : 'Play');
  b.setAttribute('aria-pressed', String(state.playing));
}

let lastTick = null;
function tick(now) {
  if (state.playing && lastTick !== null) {
    state.playTime += ((now - lastTick) / 1000) * state.speed;
    const f = Math.floor(state.playTime * state.fps);
    if (f >= state.numFrames) {
      state.playTime = 0;  // loops, as the other tools' timelines do
      setFrame(0);
    } else if (f !== state.frame) {
      setFrame(f);
    }
  }
  lastTick = now;
  requestAnimationFrame(tick);
}

function step(d) {
  setPlaying(false);
  setFrame(state.frame + d);
}

function setSpeed(delta) {
  const sel = $('speed');
  const i = Math.max(0, Math.min(sel.options.length - 1, sel.selectedIndex + delta));
  sel.selectedIndex = i;
  state.speed = Number(sel.value);
}

function selectCamera(d) {
  const sel = $('cam-select');
  if (!state.session || sel.options.length === 0) return;
  sel.selectedIndex = (sel.selectedIndex + d + sel.options.length) % sel.options.length;
  state.camera = Number(sel.value);
  setFrame(state.frame);
}

function toggleHelp(on) {
  const h = $('help');
  const show = on ?? h.hidden;
  h.hidden = !show;
  $('help-button').setAttribute('aria-expanded', String(show));
  if (show) $('help-close').focus();
}

function bindControls() {
  $('play').addEventListener('click', () => setPlaying(!state.playing));
  $('back').addEventListener('click', () => step(-1));
  $('fwd').addEventListener('click', () => step(1));
  $('first').addEventListener('click', () => step(-state.frame));
  $('last').addEventListener('click', () => step(state.numFrames));
  $('speed').addEventListener('change', (e) => (state.speed = Number(e.target.value)));
  $('scrub').addEventListener('input', (e) => {
    setPlaying(false);
    setFrame(Number(e.target.value));
  });
  $('color-mode').addEventListener('change', (e) => {
    state.mode = e.target.value;
    updateLegend();
    setFrame(state.frame);
  });
  $('trail').addEventListener('input', (e) => {
    const v = Number(e.target.value);
    state.trail = Number.isFinite(v) ? Math.max(0, Math.min(600, v)) : 0;
    setFrame(state.frame);
  });
  for (const k of Object.keys(state.show)) {
    $(`show-${k}`).addEventListener('change', (e) => applyShow(k, e.target.checked));
  }
  $('cam-select').addEventListener('change', (e) => {
    state.camera = Number(e.target.value);
    setFrame(state.frame);
  });
  $('cam-large').addEventListener('change', (e) => document.body.classList.toggle('cam-large', e.target.checked));
  $('help-button').addEventListener('click', () => toggleHelp());
  $('help-close').addEventListener('click', () => {
    toggleHelp(false);
    $('help-button').focus();
  });
  document.addEventListener('keydown', onKey);
}

function applyShow(k, on) {
  state.show[k] = on;
  $(`show-${k}`).checked = on;
  if (k === 'labels') {
    for (const l of layers) if (l.kind === 'markers') l.layer.showLabels(on);
    camView.showLabels = on;
    camView.draw();
  }
  if (k === 'cameras') view.cameras.visible = on;
  if (k === 'floor') view.floor.visible = on;
  setFrame(state.frame);
}

function onKey(e) {
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  const t = e.target;
  const tag = t && t.tagName;
  // Native controls keep their own keys: typing in a number box, arrows in a select or
  // on the slider, Space and Enter on a button.
  if (tag === 'INPUT' && t.type === 'number') return;
  if (tag === 'SELECT' && /^Arrow|^Home$|^End$| /.test(e.key)) return;
  if (tag === 'INPUT' && t.type === 'range' && /^Arrow|^Home$|^End$|^Page/.test(e.key)) return;
  if (tag === 'BUTTON' && (e.key === ' ' || e.key === 'Enter')) return;
  const k = e.key;
  let handled = true;
  if (k === ' ') setPlaying(!state.playing);
  else if (k === 'ArrowRight') step(e.shiftKey ? 10 : 1);
  else if (k === 'ArrowLeft') step(e.shiftKey ? -10 : -1);
  else if (k === 'Home') step(-state.frame);
  else if (k === 'End') step(state.numFrames);
  else if (k === '-' || k === '_') setSpeed(-1);
  else if (k === '+' || k === '=') setSpeed(1);
  else if (k === 'a' || k === 'A') view.orbit(-0.08, 0);
  else if (k === 'd' || k === 'D') view.orbit(0.08, 0);
  else if (k === 'w' || k === 'W') view.orbit(0, 0.06);
  else if (k === 's' || k === 'S') view.orbit(0, -0.06);
  else if (k === 'q' || k === 'Q') view.zoom(0.9);
  else if (k === 'e' || k === 'E') view.zoom(1 / 0.9);
  else if (k === 'r' || k === 'R') view.frameAll();
  else if (k === 'f' || k === 'F') view.frameAll('performer');
  else if (k === 'v' || k === 'V') view.frameAll('volume');
  else if (k === 'c' || k === 'C') {
    const sel = $('color-mode');
    sel.selectedIndex = (sel.selectedIndex + 1) % sel.options.length;
    sel.dispatchEvent(new Event('change'));
  } else if (k === 't' || k === 'T') {
    const tr = $('trail');
    tr.value = state.trail > 0 ? '0' : '30';
    tr.dispatchEvent(new Event('input'));
  } else if (k === 'l' || k === 'L') applyShow('labels', !state.show.labels);
  else if (k === '[') selectCamera(-1);
  else if (k === ']') selectCamera(1);
  else if (k === '?') toggleHelp();
  else if (k === 'Escape' && !$('help').hidden) {
    toggleHelp(false);
    $('help-button').focus();
  } else handled = false;
  if (handled) e.preventDefault();
}

async function init() {
  const status = $('status');
  view = new View3D($('view3d'));
  camView = new CameraView($('cam-canvas'), $('cam-info'));
  const scene = await getJson('/api/scene');
  const datas = await Promise.all(scene.items.map((it) => getJson(`/api/item/${it.id}`)));
  state.numFrames = Math.max(1, scene.num_frames);
  state.fps = scene.fps || 120;
  const list = $('item-list');
  scene.items.forEach((it, i) => {
    const d = datas[i];
    const li = document.createElement('li');
    li.innerHTML = `<span class="kind"></span><span class="name"></span><div class="small"></div>`;
    li.querySelector('.kind').textContent = it.kind;
    li.querySelector('.name').textContent = it.name;
    li.querySelector('.small').textContent = describe(it.kind, d);
    li.title = it.path;
    list.appendChild(li);
    if (it.kind === 'markers') {
      layers.push({ item: it, data: d, kind: 'markers', fps: d.fps, layer: view.addMarkers(it, d) });
    } else if (it.kind === 'motion') {
      layers.push({ item: it, data: d, kind: 'motion', fps: d.fps, layer: view.addSkeleton(it, d) });
    } else if (it.kind === 'rig') {
      view.addRig(d);
    } else if (it.kind === 'session') {
      if (d.rig) view.addRig(d.rig);
      if (!state.session) state.session = { id: it.id, data: d };
    }
  });
  if (state.session) {
    const sel = $('cam-select');
    state.session.data.cameras.forEach((name, i) => {
      const o = document.createElement('option');
      o.value = String(i);
      o.textContent = name;
      sel.appendChild(o);
    });
    $('camview-section').hidden = false;
  }
  $('scrub').max = String(state.numFrames - 1);
  bindControls();
  updateLegend();
  setFrame(0);
  view.frameAll();
  status.textContent = scene.items.map((it) => it.name).join(' · ');
  document.title = `mocap view: ${scene.items.map((it) => it.name).join(', ')}`;
  requestAnimationFrame(tick);
  window.mocapViewer.ready = true;
}

// The state a test (or a curious user in the console) can read.
window.mocapViewer = {
  ready: false,
  get frame() { return state.frame; },
  get numFrames() { return state.numFrames; },
  get playing() { return state.playing; },
  get drawnMarkers() {
    return layers.filter((l) => l.kind === 'markers').reduce((n, l) => n + l.layer.visible.length, 0);
  },
  get drawnJoints() {
    return layers.filter((l) => l.kind === 'motion').reduce((n, l) => n + l.layer.visible.length, 0);
  },
  cameraScreenPoints() {
    return view.screenPoints(view.cameraPoints());
  },
  markerScreenPoints() {
    return layers.filter((l) => l.kind === 'markers').flatMap((l) => view.screenPoints(l.layer.visible));
  },
  jointScreenPoints() {
    return layers.filter((l) => l.kind === 'motion').flatMap((l) => view.screenPoints(l.layer.visible));
  },
  setFrame: (f) => { setPlaying(false); setFrame(f); },
};

init().catch((e) => {
  $('status').textContent = `could not load: ${e.message}`;
  console.error(e);
});
