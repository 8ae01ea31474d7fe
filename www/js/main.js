// The page: one owner loop (requestAnimationFrame) that steps the wasm session, draws the
// road with wgpu, and updates the camera, charts and tables. All simulation is in Rust.

import * as wasm from '../pkg/ecodrive_web.js';
import { drawChart, fitCanvas, PHASE_COLORS } from './charts.js';
import { Keyboard } from './keys.js';
import { showResults, hideResults } from './results.js';

const { Session, RoadView } = wasm;
const $ = (id) => document.getElementById(id);
const GRID_C = [0, 10, 20, 30, 40, 50];
const GRID_S = [10, 20, 30, 40, 50];
const PHASE_NAMES = { green: 0, yellow: 1, red: 2 };

// What the page test and a curious reader can look at: window.ecodrive.
const stats = { fps: 0, frames: 0, decisionMs: null, backend: '', policy: 'missing', done: false };
window.ecodrive = { stats };

let session = null;
let view = null;
let policy = null;
/** The loaded network's manifest facts (`describe()`), read once. */
let policyInfo = null;
let runs = [];
let traces = [];
let playing = false;
let acc = 0;
let last = performance.now();
let frameTimes = [];
let resultsShown = false;
let lastChart = 0;
let frameNo = 0;
const keys = new Keyboard();

function setStatus(text, kind = '') {
  const el = $('status');
  el.textContent = text;
  el.className = kind;
}

function fillScenarios() {
  const sel = $('scenario');
  for (const c of GRID_C) {
    for (const s of GRID_S) {
      const o = document.createElement('option');
      o.value = `C${c}S${s}`;
      o.textContent = `C${c}S${s}`;
      sel.append(o);
    }
  }
  const custom = document.createElement('option');
  custom.value = 'custom';
  custom.textContent = 'custom (C, S below)';
  sel.append(custom);
  sel.value = 'C30S20';
  sel.addEventListener('change', () => {
    const m = /^C(\d+)S(\d+)$/.exec(sel.value);
    if (m) {
      $('entry-c').value = m[1];
      $('entry-s').value = m[2];
    }
    restart();
  });
  for (const id of ['entry-c', 'entry-s']) {
    $(id).addEventListener('change', () => {
      // An empty field matches no grid scenario, so it goes to 'custom' and is refused there.
      const typed = (f) => ($(f).value.trim() === '' ? '' : String(Number($(f).value)));
      const name = `C${typed('entry-c')}S${typed('entry-s')}`;
      sel.value = [...sel.options].some((o) => o.value === name) ? name : 'custom';
      restart();
    });
  }
}

function fillLegend() {
  // The camera's palette, from Rust, so the legend always matches what is drawn.
  const colors = wasm.vehicleColors();
  const items = ['A', 'B', 'C', 'D', 'F'].map((t, i) => `<span><i style="background:${colors[i]}"></i>type ${t}</span>`);
  items.push('<span><i style="background:#eee;box-shadow:0 0 0 2px #aaa"></i>the ego (halo in its driver\'s colour)</span>');
  items.push('<span><i style="background:#ff2914"></i>brake lights</span>');
  $('legend').innerHTML = items.join('');
}

const SEED_MAX = 2 ** 32 - 1;

/**
 * The number typed in a number field, or an error naming what was typed: an empty field
 * (or one the browser cannot read) is refused, not run as 0.
 */
function fieldNumber(id, what) {
  const el = $(id);
  const text = el.value.trim();
  if (text === '' || el.validity.badInput) throw new Error(`invalid ${what} "${text}": the field is empty or not a number`);
  return { text, n: Number(text) };
}

function scenarioName() {
  const v = $('scenario').value;
  if (v !== 'custom') return v;
  // The range of C and S is checked by the scenario parser (core), with its own message.
  return `C${fieldNumber('entry-c', 'entry C').n}S${fieldNumber('entry-s', 'entry S').n}`;
}

/** The traffic seed as typed, refused unless a whole number the session takes (a u32). */
function seedValue() {
  const { text, n } = fieldNumber('seed', 'traffic seed');
  if (!Number.isInteger(n) || n < 0 || n > SEED_MAX) {
    throw new Error(`invalid traffic seed "${text}": it must be a whole number in [0, ${SEED_MAX}]`);
  }
  return n;
}

/** What the session actually runs, from the session itself. */
function describeRun(info) {
  return `${info.scenario} (the egos enter at cycle second ${info.cycleSecond} at ${info.speedKph} km/h), `
    + `traffic seed ${info.seed}, ${info.demand} veh/h per lane`;
}

function restart() {
  const drive = $('drive').checked;
  try {
    const options = {
      scenario: scenarioName(),
      seed: seedValue(),
      demand: Number($('demand').value),
      drive,
    };
    const next = policy ? Session.withPolicy(options, policy) : new Session(options);
    session?.free();
    session = next;
  } catch (e) {
    // The previous run (if any) goes on; the line below the status still names it.
    setStatus(`Cannot start: ${e.message ?? e}`, 'error');
    return;
  }
  $('running').textContent = `Running ${describeRun(session.info())}.`;
  runs = session.runs();
  traces = runs.map(() => ({ t: [], x: [], v: [], e: [], er: [] }));
  acc = 0;
  resultsShown = false;
  stats.done = false;
  hideResults();
  $('drive-help').hidden = !drive;
  $('road').style.height = `${104 * runs.length + 18}px`;
  buildLabels();
  buildLive();
  if (drive) {
    $('speed').value = '1';
  }
  describeStatus();
  draw(true);
}

/** The loaded network's decision interval as text, e.g. "0.24 s" (the paper's is 0.08 s). */
function decisionSeconds(info) {
  return `${Number(info.decisionSeconds.toFixed(3))} s`;
}

/** One sentence on the loaded network, naming any reward weight that is not the paper's. */
function describePolicy(info) {
  const paper = { velocity: 2, energy: 0.1, time: 0.002, lanechange: 3, danger: 1, gp: 0.1 };
  const changed = Object.keys(paper)
    .filter((k) => info.reward[k] !== paper[k])
    .map((k) => `${k} weight ${info.reward[k]} (paper ${paper[k]})`);
  if (info.reward.energy_unit === 'kw') {
    changed.push('energy counted as mean power in kW');
  }
  if (info.reward.exit_debt > 0) {
    const when = info.reward.debt_charge === 'decision' ? ' as it accrues, decision by decision' : ' at the exit';
    changed.push(`${info.reward.exit_debt * 100}% of the exit debt charged${when} (the energy to regain the limit)`);
  }
  if (info.reward.velocity_offset > 0) {
    changed.push('the velocity term paid as the shortfall from the limit (a price on time)');
  }
  if (info.reward.hold > 0) {
    changed.push(`a price of ${info.reward.hold} on each second held by the stop-in-red rule`);
  }
  if (info.reward.stand > 0) {
    changed.push(`a price of ${info.reward.stand} on each second stood still`);
  }
  const reward = changed.length ? `reward: ${changed.join(', ')}` : "the paper's reward";
  const steps = info.steps.toLocaleString('en');
  return `Trained policy loaded: ${describeNetworks(info)}${info.preset} preset, ${steps} decisions of ${decisionSeconds(info)}, ${reward}${describeLearning(info.learning, info.ensemble)}${info.recipe ? `; built from ${info.recipe}` : ''}.`;
}

/** An ensemble's size or a mean of snapshots, as the manifest records them. */
function describeNetworks(info) {
  const parts = [];
  if (info.members > 1) parts.push(`an ensemble of ${info.members} networks acting on their mean Q-values`);
  const each = info.ensemble?.map((m) => m.averaged?.length ?? 0) ?? [];
  if (each.length && each.every((k) => k === each[0] && k > 1)) parts.push(`each the mean of ${each[0]} snapshots' parameters`);
  if (info.averaged) parts.push(`the mean of ${info.averaged.length} snapshots' parameters`);
  return parts.length ? `${parts.join(', ')}, ` : '';
}

/** The discount, returns, demonstrations and training rules of the manifest's `learning` (absent before), and of an ensemble's members. */
function describeLearning(l, ensemble) {
  if (!l) return '';
  const parts = [`discount ${l.gamma} per decision`];
  if (l.n_step > 1) parts.push(`${l.n_step}-step returns`);
  if (l.demo > 0) {
    const planner = { graph: 'the Graph planner', oracle: 'the full-knowledge oracle' }[l.demo_driver];
    const price = l.demo_price != null ? ` at a time price of ${l.demo_price / 1000} kJ/s` : '';
    const who = planner ? `${planner}${price}` : l.demo_driver.toUpperCase();
    const margin = l.imitation > 0 ? `, imitated with a margin loss (weight ${l.imitation})` : '';
    parts.push(`${Math.round(l.demo * 100)}% of its training trips driven by ${who} as demonstrations${margin}`);
  }
  if (l.queue_start === false) parts.push('trained without the queue-start rule it now drives with');
  if (l.stop_rule === 'arrival') parts.push('driving with the arrival stop-in-red rule (in red it lets through an ego that, holding its speed, reaches the line after green)');
  const without = ensemble?.filter((m) => m.queue_start === false).length ?? 0;
  if (without > 0) parts.push(`${without} of its ${ensemble.length} networks trained without the queue-start rule it now drives with`);
  return `; ${parts.join(', ')}`;
}

function describeStatus() {
  const parts = [];
  parts.push(policy
    ? describePolicy(policyInfo)
    : 'No trained policy shipped yet (www/policy/): the page runs Graph and IDM only.');
  if (view) parts.push(`Graphics: ${stats.backend}.`);
  setStatus(parts.join(' '), policy ? '' : 'warn');
}

function buildLabels() {
  const box = $('road-labels');
  box.innerHTML = '';
  for (const r of runs) {
    const el = document.createElement('div');
    el.className = 'strip-label';
    el.style.setProperty('--c', r.color);
    el.innerHTML = `${r.label}<span></span>`;
    box.append(el);
  }
}

function buildLive() {
  const body = $('live').tBodies[0];
  body.innerHTML = '';
  for (const r of runs) {
    const tr = body.insertRow();
    tr.style.setProperty('--c', r.color);
    tr.innerHTML = `<td><span class="dot"></span>${r.label}</td><td></td><td></td><td></td><td></td>`;
  }
}

function pullTraces() {
  for (let i = 0; i < runs.length; i++) {
    const tr = traces[i];
    const flat = session.trace(i, tr.t.length);
    for (let k = 0; k < flat.length; k += 5) {
      tr.t.push(flat[k]);
      tr.x.push(flat[k + 1]);
      tr.v.push(flat[k + 2] * 3.6);
      tr.e.push(flat[k + 3]);
      tr.er.push(flat[k + 4]);
    }
  }
}

function drawCharts(state) {
  const tMax = Math.max(60, Math.ceil((state.t + 5) / 20) * 20);
  const bands = [];
  const flat = session.phases(tMax);
  for (let k = 0; k < flat.length; k += 3) bands.push([flat[k], flat[k + 1], flat[k + 2]]);
  const line = (key, i, extra = {}) => ({ color: runs[i].color, xs: traces[i].t, ys: traces[i][key], ...extra });
  drawChart($('chart-speed'), {
    title: 'Speed', yLabel: 'km/h', xLabel: 'time since entry (s)', xMax: tMax, yMax: 55,
    bands, series: runs.map((_, i) => line('v', i)),
  });
  drawChart($('chart-distance'), {
    title: 'Distance', yLabel: 'm from entry', xLabel: 'time since entry (s)', xMax: tMax, yMax: 560,
    bands, phaseBarAt: 510, hLines: [{ y: 550, label: 'exit 550 m' }],
    series: runs.map((_, i) => line('x', i)),
  });
  let eMax = 100;
  let eMin = 0;
  for (const tr of traces) {
    for (const e of tr.e) eMax = Math.max(eMax, e);
    for (const e of tr.er) eMin = Math.min(eMin, e);
  }
  drawChart($('chart-energy'), {
    title: 'Cumulative energy', yLabel: 'kJ', xLabel: 'time since entry (s)', xMax: tMax,
    yMax: Math.ceil(eMax / 50) * 50, yMin: Math.floor(eMin / 50) * 50,
    series: runs.flatMap((_, i) => [line('e', i), line('er', i, { dash: [5, 4], width: 1.5 })]),
  });
}

function drawCamera() {
  // The HRL ego's camera when the policy runs; otherwise your own, or the first run's.
  let i = runs.findIndex((r) => r.policy === 'hrl');
  const you = runs.findIndex((r) => r.policy === 'you');
  if (you >= 0) i = you;
  if (i < 0) i = 0;
  const rgba = session.cameraRgba(i);
  const canvas = $('camera');
  const ctx = canvas.getContext('2d');
  if (rgba.length === 320 * 160 * 4) {
    ctx.putImageData(new ImageData(new Uint8ClampedArray(rgba.buffer, rgba.byteOffset, rgba.length), 320, 160), 0, 0);
  }
  let who;
  if (runs[i].policy === 'hrl') {
    who = policyInfo.usesCamera
      ? `The HRL ego's front camera: the frames its network sees (320x160, one per decision every ${decisionSeconds(policyInfo)}, resized to 80x80, four stacked).`
      : "The HRL ego's front camera (320x160): the paper's network sees these frames; the loaded one reads only the 13-value sensor vector.";
  } else if (runs[i].policy === 'you') {
    who = 'Your front camera (the same renderer the HRL camera networks see through).';
  } else {
    who = `The ${runs[i].label} ego's front camera (the HRL camera networks' view; no policy loaded).`;
  }
  if ($('camera-caption').textContent !== who) $('camera-caption').textContent = who;
}

function updateLive(state) {
  const phase = PHASE_NAMES[state.phase] ?? 2;
  const lamp = document.querySelector('#signal-clock .lamp');
  lamp.style.background = PHASE_COLORS[phase];
  lamp.style.color = PHASE_COLORS[phase];
  $('signal-text').textContent = `${state.phase}, ${state.remaining.toFixed(1)} s left · t = ${state.t.toFixed(1)} s since entry`;
  const rows = $('live').tBodies[0].rows;
  const labels = $('road-labels').children;
  const dpr = window.devicePixelRatio || 1;
  state.runs.forEach((r, i) => {
    const cells = rows[i].cells;
    cells[1].textContent = (r.v * 3.6).toFixed(1);
    cells[2].textContent = Math.max(0, 550 - r.x).toFixed(0);
    cells[3].textContent = r.energyKj.toFixed(1);
    cells[4].textContent = r.status;
    if (view) {
      const [top] = view.stripLayout(i, runs.length);
      labels[i].style.top = `${top / dpr + 2}px`;
    }
    labels[i].lastChild.textContent = `${(r.v * 3.6).toFixed(0)} km/h · ${r.energyKj.toFixed(0)} kJ${r.done ? ` · ${r.status}` : ''}`;
  });
}

/** Mean milliseconds per frame of each part of the page's work (exponential average). */
const work = { step: 0, road: 0, camera: 0, charts: 0, total: 0 };
stats.workMs = work;
function timed(part, f) {
  const t0 = performance.now();
  const out = f();
  work[part] = 0.95 * work[part] + 0.05 * (performance.now() - t0);
  return out;
}

function draw(force = false) {
  fitCanvas($('road'));
  if (view) timed('road', () => view.render(session, Math.min(1, acc)));
  const state = session.state();
  updateLive(state);
  const now = performance.now();
  pullTraces();
  timed('charts', () => {
    if (force || now - lastChart > 100 || session.done()) {
      drawCharts(state);
      lastChart = now;
    }
  });
  const speed = $('speed').value;
  timed('camera', () => {
    if (force || speed === 'max' || Number(speed) <= 8 || frameNo % 3 === 0) drawCamera();
  });
  const d = session.decisionStats();
  stats.decisionMs = d ?? null;
}

function advance(dt) {
  if (runs.some((r) => r.policy === 'you')) {
    const { pedal, lane } = keys.read();
    session.setPedals(pedal, lane);
  }
  const speed = $('speed').value;
  if (speed === 'max') {
    const t0 = performance.now();
    do session.step(25); while (!session.done() && performance.now() - t0 < 12);
    acc = 1;
  } else {
    acc += dt * Number(speed) / Session.stepSeconds();
    const n = Math.floor(acc);
    acc -= n;
    if (n > 0) session.step(n);
  }
}

function frame(now) {
  const dt = Math.min(0.1, (now - last) / 1000);
  last = now;
  frameNo++;
  try {
    if (playing && session && !session.done()) {
      frameTimes.push(now);
      if (frameTimes.length > 61) frameTimes.shift();
      if (frameTimes.length > 1) {
        stats.fps = (frameTimes.length - 1) / ((frameTimes.at(-1) - frameTimes[0]) / 1000);
      }
      stats.frames++;
      timed('step', () => advance(dt));
    }
    const t0 = performance.now();
    if (session) draw();
    work.total = 0.95 * work.total + 0.05 * (performance.now() - t0 + work.step);
    if (session && session.done() && !resultsShown) {
      resultsShown = true;
      stats.done = true;
      setPlaying(false);
      showResults(session.metrics(), runs, describeRun(session.info()));
    }
    $('perf').textContent = `${stats.fps ? `${stats.fps.toFixed(0)} fps` : ''}${stats.decisionMs ? ` · policy decision ${stats.decisionMs.meanMs.toFixed(2)} ms mean, ${stats.decisionMs.maxMs.toFixed(2)} ms max over ${stats.decisionMs.count}` : ''}`;
  } catch (e) {
    setPlaying(false);
    setStatus(`Stopped: ${e.message ?? e}`, 'error');
  }
  requestAnimationFrame(frame);
}

function setPlaying(on) {
  playing = on;
  frameTimes = [];
  $('play').textContent = on ? 'Pause' : 'Play';
  $('play').classList.toggle('playing', on);
}

async function fetchPolicy() {
  // The trainer ships its policy as www/policy/manifest.json + policy.safetensors (ecodrive export).
  try {
    const res = await fetch('policy/manifest.json', { cache: 'no-cache' });
    if (!res.ok) return null;
    const manifest = await res.text();
    const file = 'policy.safetensors';
    const bin = await fetch(`policy/${file}`, { cache: 'no-cache' });
    if (!bin.ok) throw new Error(`policy/${file}: HTTP ${bin.status}`);
    const bytes = new Uint8Array(await bin.arrayBuffer());
    return wasm.loadPolicy(manifest, bytes);
  } catch (e) {
    setStatus(`The shipped policy could not be loaded: ${e.message ?? e}`, 'error');
    return null;
  }
}

async function main() {
  await wasm.default();
  fillScenarios();
  fillLegend();
  keys.attach(window);
  fitCanvas($('road'));
  try {
    view = await RoadView.create($('road'));
    stats.backend = view.backend();
  } catch (e) {
    view = null;
    setStatus(`No WebGPU or WebGL2 here (${e.message ?? e}); the road view is off.`, 'error');
  }
  policy = typeof wasm.loadPolicy === 'function' ? await fetchPolicy() : null;
  policyInfo = policy ? policy.describe() : null;
  stats.policy = policy ? 'loaded' : 'missing';
  $('play').addEventListener('click', () => {
    if (session?.done()) restart();
    setPlaying(!playing);
  });
  $('restart').addEventListener('click', () => { restart(); });
  $('seed').addEventListener('change', restart);
  $('demand').addEventListener('input', () => { $('demand-out').textContent = $('demand').value; });
  $('demand').addEventListener('change', restart);
  $('drive').addEventListener('change', restart);
  $('drive-link').addEventListener('click', (e) => {
    e.preventDefault();
    $('drive').checked = true;
    restart();
    setPlaying(true);
  });
  restart();
  requestAnimationFrame(frame);
}

main().catch((e) => setStatus(`The page failed to start: ${e.message ?? e}`, 'error'));
