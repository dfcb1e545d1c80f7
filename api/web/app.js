// The UrbanFlow viewer: recordings, their trajectories over the background, a timeline
// that plays the vehicles as oriented boxes, filters, the site's sections and lanes, a
// vehicle's speed and acceleration, and the interacting pairs. Everything comes from the
// public JSON API (/api/v1); uPlot draws the plots.
//
// Frames: the API gives world metres (x east, y north, origin at the intersection
// centre); the background is in reference-frame pixels: px = cx + x / m, py = cy - y / m
// with (cx, cy) = center_ref_px and m = m_per_px.

export const COLORS = { GS: '#1f77b4', TL: '#d62728', TR: '#2ca02c', none: '#9e9e9e' };
const MANEUVER_NAMES = { GS: 'going straight', TL: 'turning left', TR: 'turning right', none: 'no maneuver' };
const PAIR_COLOR = '#ff00ff';
const SELECT_COLOR = '#ffd400';

// The state the page is in, also what the browser tests read.
const viewer = (window.viewer = {
  ready: false,
  recording: null,
  tracks: [],
  frame: 0,
  playing: false,
  filter: { maneuvers: new Set(['GS', 'TL', 'TR', 'none']), section: '', lane: '', cls: '' },
  selected: null,
  pair: null,
  // The prediction model's version (null without one) and its latest answer for the
  // selected pair: {pair, frame, predictions: [...]} from /api/v1/pairs/{id}/prediction.
  model: null,
  prediction: null,
  errors: [],
  colors: COLORS,
  toPx: null,
});

// ---------------------------------------------------------------------------------------
// The API

async function getJSON(url) {
  const r = await fetch(url);
  if (!r.ok) {
    let msg = `${r.status}`;
    try { msg += ` ${(await r.json()).error.message}`; } catch (_) { /* not JSON */ }
    throw new Error(`GET ${url}: ${msg}`);
  }
  return r.json();
}

// Every item of a keyset-paged list (the API's `next` links).
async function allPages(url, key) {
  const out = [];
  while (url) {
    const page = await getJSON(url);
    out.push(...page[key]);
    url = page.next;
  }
  return out;
}

// Runs `job` over `items`, `n` at a time.
async function pool(items, n, job) {
  let next = 0;
  const worker = async () => {
    while (next < items.length) {
      const i = next++;
      await job(items[i], i);
    }
  };
  await Promise.all(Array.from({ length: Math.min(n, items.length) }, worker));
}

// ---------------------------------------------------------------------------------------
// Small DOM helpers

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function fmt(x, digits = 1) {
  return x === null || x === undefined || Number.isNaN(x) ? '–' : Number(x).toFixed(digits);
}

function swatch(m) {
  const s = el('span', { class: 'swatch' });
  s.style.background = COLORS[m] || COLORS.none;
  return s;
}

function showError(e) {
  console.error(e);
  viewer.errors.push(String(e));
  document.getElementById('main').append(el('p', { class: 'error' }, String(e.message || e)));
}

// ---------------------------------------------------------------------------------------
// The recordings list

async function showList() {
  document.getElementById('title').textContent = 'recordings';
  const main = document.getElementById('main');
  const { recordings } = await getJSON('/api/v1/recordings');
  if (recordings.length === 0) {
    main.replaceChildren(el('p', { class: 'note' }, 'No recordings yet: ingest a video first.'));
    return;
  }
  const details = [];
  await pool(recordings, 6, async (r, i) => { details[i] = await getJSON(`/api/v1/recordings/${r.id}`); });
  const head = el('tr', {}, ...['id', 'site', 'name', 'duration s', 'vehicles', 'GS', 'TL', 'TR', 'pairs', 'GS-TL', 'TL-TR', 'other']
    .map((h, i) => el('th', { class: i >= 3 ? 'num' : '' }, h)));
  const rows = recordings.map((r, i) => {
    const d = details[i];
    const m = d.maneuvers || {};
    const p = d.pairs || {};
    const tr = el('tr', { class: 'clickable', 'data-id': r.id, onclick: () => { location.hash = `#/recording/${r.id}`; } },
      el('td', {}, r.id), el('td', {}, r.site || '–'), el('td', {}, r.name),
      el('td', { class: 'num' }, fmt(r.duration_s, 1)), el('td', { class: 'num' }, r.n_tracks),
      el('td', { class: 'num' }, m.GS || 0), el('td', { class: 'num' }, m.TL || 0), el('td', { class: 'num' }, m.TR || 0),
      el('td', { class: 'num' }, r.n_pairs), el('td', { class: 'num' }, p['GS-TL'] || 0),
      el('td', { class: 'num' }, p['TL-TR'] || 0), el('td', { class: 'num' }, p.OTHER || 0));
    return tr;
  });
  main.replaceChildren(el('table', { id: 'recordings' }, el('thead', {}, head), el('tbody', {}, ...rows)));
  viewer.ready = true;
}

// ---------------------------------------------------------------------------------------
// A recording: data

// A track's points as typed arrays in pixels, with its speed and along-track acceleration.
function prepareTrack(t, toPx) {
  const p = t.points;
  const n = p.n_points;
  const px = new Float32Array(n), py = new Float32Array(n), heading = new Float32Array(n);
  const speed = new Float32Array(n), accel = new Float32Array(n);
  const sections = new Set(), lanes = new Set();
  for (let i = 0; i < n; i++) {
    const [x, y] = toPx(p.x_m[i], p.y_m[i]);
    px[i] = x; py[i] = y;
    heading[i] = p.heading_rad[i] ?? 0;
    const vx = p.vx_mps[i] ?? 0, vy = p.vy_mps[i] ?? 0;
    const v = Math.hypot(vx, vy);
    speed[i] = v;
    accel[i] = v > 0.05 ? ((p.ax_mps2[i] ?? 0) * vx + (p.ay_mps2[i] ?? 0) * vy) / v : 0;
    if (p.section_id[i] !== null) {
      sections.add(p.section_id[i]);
      if (p.lane_id[i] !== null) lanes.add(`${p.section_id[i]}:${p.lane_id[i]}`);
    }
  }
  let extentPx = 0;
  for (let i = 1; i < n; i++) extentPx = Math.max(extentPx, Math.abs(px[i] - px[0]), Math.abs(py[i] - py[0]));
  return { ...t, m: t.maneuver || 'none', n, extentPx, frames: p.frame, px, py, heading, speed, accel, sections, lanes, section: p.section_id, lane: p.lane_id };
}

// The index of `frame` in a track, or -1.
function indexAt(t, frame) {
  if (frame < t.first_frame || frame > t.last_frame) return -1;
  const f = t.frames;
  let lo = 0, hi = t.n - 1;
  const guess = frame - t.first_frame;
  if (guess <= hi && f[guess] === frame) return guess;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (f[mid] === frame) return mid;
    if (f[mid] < frame) lo = mid + 1; else hi = mid - 1;
  }
  return -1;
}

function passes(t) {
  const f = viewer.filter;
  if (viewer.pair) return viewer.pair.vehicles.includes(t.id);
  if (!f.maneuvers.has(t.m)) return false;
  if (f.cls && t.class !== f.cls) return false;
  if (f.section !== '' && !t.sections.has(Number(f.section))) return false;
  if (f.lane !== '') {
    const [s, l] = f.lane.split(':').map(Number);
    if (!t.lanes.has(`${s}:${l}`)) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------
// A recording: drawing

// The site's lane lines in pixels: for each arm, the centre line, the lane boundaries
// and the stop line, from the stop line out to `reach` metres beyond it.
function siteLines(site, toPx, reach) {
  const lines = [];
  for (const arm of site.arms || []) {
    const h = arm.heading_deg * Math.PI / 180;
    const u = [Math.cos(h), Math.sin(h)], n = [-Math.sin(h), Math.cos(h)];
    const off = arm.center_line_offset_m || 0;
    const at = (r, d) => toPx(u[0] * r + n[0] * (d + off), u[1] * r + n[1] * (d + off));
    const r0 = arm.stop_line_m, r1 = arm.stop_line_m + reach;
    const w = arm.lane_width_m;
    lines.push({ kind: 'center', a: at(r0, 0), b: at(r1, 0) });
    for (let k = 1; k <= arm.lanes_in; k++) lines.push({ kind: k === arm.lanes_in ? 'edge' : 'lane', a: at(r0, k * w), b: at(r1, k * w) });
    for (let k = 1; k <= arm.lanes_out; k++) lines.push({ kind: k === arm.lanes_out ? 'edge' : 'lane', a: at(r0, -k * w), b: at(r1, -k * w) });
    lines.push({ kind: 'stop', a: at(r0, 0), b: at(r0, arm.lanes_in * w) });
    lines.push({ kind: 'label', text: `section ${arm.id}`, a: at(r0 + 12, (arm.lanes_in + 0.8) * w) });
  }
  return lines;
}

function drawSite(ctx, lines, scale) {
  ctx.save();
  ctx.lineWidth = Math.max(1, 1.5 * scale);
  for (const l of lines) {
    if (l.kind === 'label') {
      ctx.fillStyle = 'rgba(255,255,255,0.9)';
      ctx.font = `${Math.round(13 * scale)}px system-ui, sans-serif`;
      ctx.fillText(l.text, l.a[0], l.a[1]);
      continue;
    }
    ctx.strokeStyle = l.kind === 'stop' ? 'rgba(255,255,255,0.95)' : l.kind === 'center' ? 'rgba(255,220,0,0.8)' : 'rgba(255,255,255,0.55)';
    ctx.setLineDash(l.kind === 'lane' ? [8 * scale, 8 * scale] : []);
    ctx.beginPath();
    ctx.moveTo(l.a[0], l.a[1]);
    ctx.lineTo(l.b[0], l.b[1]);
    ctx.stroke();
  }
  ctx.restore();
}

function drawPaths(ctx, tracks, scale) {
  ctx.clearRect(0, 0, ctx.canvas.width, ctx.canvas.height);
  ctx.save();
  ctx.lineWidth = Math.max(2.5, 2.5 * scale);
  ctx.lineJoin = 'round';
  ctx.lineCap = 'round';
  for (const t of tracks) {
    if (!passes(t) || t.n < 1) continue;
    const color = COLORS[t.m] || COLORS.none;
    if (t.extentPx < 1) {
      // A vehicle that never moves (parked, or waiting the whole recording): a dot.
      ctx.fillStyle = color;
      ctx.beginPath();
      ctx.arc(t.px[0], t.py[0], ctx.lineWidth, 0, 2 * Math.PI);
      ctx.fill();
      continue;
    }
    ctx.strokeStyle = color;
    ctx.beginPath();
    ctx.moveTo(t.px[0], t.py[0]);
    for (let i = 1; i < t.n; i++) ctx.lineTo(t.px[i], t.py[i]);
    ctx.stroke();
  }
  ctx.restore();
}

// Above this many vehicles on screen only the selected one is labelled (text is the
// dearest thing a canvas draws).
const MAX_LABELS = 150;

// Every vehicle present at `frame` as an oriented box with its id. The boxes go into one
// path per colour (filled once), one path of outlines and one of fronts, so a frame costs
// a few canvas calls whatever the number of vehicles.
function drawVehicles(ctx, rec, tracks, frame, scale) {
  ctx.clearRect(0, 0, ctx.canvas.width, ctx.canvas.height);
  const k = 1 / rec.m_per_px;
  const bodies = new Map();
  const outlines = new Path2D(), fronts = new Path2D();
  const shown = [];
  const labels = [];
  let selectedBox = null;
  const quad = (path, pts) => {
    path.moveTo(pts[0], pts[1]);
    path.lineTo(pts[2], pts[3]);
    path.lineTo(pts[4], pts[5]);
    path.lineTo(pts[6], pts[7]);
    path.closePath();
  };
  for (const t of tracks) {
    if (!passes(t)) continue;
    const i = indexAt(t, frame);
    if (i < 0) continue;
    shown.push(t.id);
    const x = t.px[i], y = t.py[i];
    // Image y points down: the world heading turns the other way.
    const c = Math.cos(-t.heading[i]), s = Math.sin(-t.heading[i]);
    const hl = (t.length_m * k) / 2, hw = (t.width_m * k) / 2;
    const corner = (a, b) => [x + a * c - b * s, y + a * s + b * c];
    const box = [...corner(hl, -hw), ...corner(hl, hw), ...corner(-hl, hw), ...corner(-hl, -hw)];
    const color = COLORS[t.m] || COLORS.none;
    if (!bodies.has(color)) bodies.set(color, new Path2D());
    quad(bodies.get(color), box);
    quad(outlines, box);
    const f = Math.max(1, 0.24 * hl); // the front strip: 12 % of the length, at least 1 px
    quad(fronts, [...corner(hl, -hw), ...corner(hl, hw), ...corner(hl - f, hw), ...corner(hl - f, -hw)]);
    if (viewer.selected === t.id) selectedBox = box;
    labels.push([t, x + 0.6 * hw * 2, y - 0.6 * hw * 2]);
  }
  ctx.save();
  ctx.globalAlpha = 0.85;
  for (const [color, path] of bodies) {
    ctx.fillStyle = color;
    ctx.fill(path);
  }
  ctx.globalAlpha = 1;
  ctx.fillStyle = '#fff';
  ctx.fill(fronts);
  ctx.lineWidth = 1;
  ctx.strokeStyle = '#111';
  ctx.stroke(outlines);
  if (selectedBox) {
    const p = new Path2D();
    quad(p, selectedBox);
    ctx.lineWidth = 3 * scale;
    ctx.strokeStyle = SELECT_COLOR;
    ctx.stroke(p);
  }
  ctx.font = `${Math.round(11 * scale)}px system-ui, sans-serif`;
  ctx.textBaseline = 'bottom';
  ctx.fillStyle = '#fff';
  for (const [t, lx, ly] of labels) {
    if (labels.length <= MAX_LABELS || viewer.selected === t.id) ctx.fillText(String(t.track_id), lx, ly);
  }
  if (viewer.pair && viewer.prediction && viewer.prediction.pair === viewer.pair.id) {
    // Each vehicle's predicted path (dashed) against where it went (solid), from the
    // frame the prediction was made at.
    const line = (pts, dash, width) => {
      if (!pts.length) return;
      ctx.setLineDash(dash);
      ctx.lineWidth = width;
      ctx.beginPath();
      pts.forEach((p, i) => {
        const [x, y] = viewer.toPx(p.x_m, p.y_m);
        if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      });
      ctx.stroke();
    };
    for (const p of viewer.prediction.predictions) {
      ctx.strokeStyle = '#ffffff';
      line(p.actual, [], 2 * scale);
      ctx.strokeStyle = PAIR_COLOR;
      line(p.trajectory, [8 * scale, 5 * scale], 3 * scale);
    }
    ctx.setLineDash([]);
  }
  if (viewer.pair) {
    const [cx, cy] = viewer.pair.conflictPx;
    ctx.strokeStyle = PAIR_COLOR;
    ctx.lineWidth = 3 * scale;
    ctx.beginPath();
    ctx.arc(cx, cy, 9 * scale, 0, 2 * Math.PI);
    ctx.moveTo(cx - 14 * scale, cy); ctx.lineTo(cx + 14 * scale, cy);
    ctx.moveTo(cx, cy - 14 * scale); ctx.lineTo(cx, cy + 14 * scale);
    ctx.stroke();
  }
  ctx.restore();
  viewer.shown = shown;
}

// ---------------------------------------------------------------------------------------
// A recording: the page

async function showRecording(id) {
  const main = document.getElementById('main');
  main.replaceChildren(el('p', { class: 'note' }, 'Loading the recording…'));
  const rec = await getJSON(`/api/v1/recordings/${id}`);
  const health = await getJSON('/api/v1/health');
  viewer.model = health.prediction_model || null;
  document.getElementById('title').textContent = `recording ${rec.id}: ${rec.site || ''} ${rec.name || ''}`;
  const [cx, cy] = rec.center_ref_px;
  const toPx = (x, y) => [cx + x / rec.m_per_px, cy - y / rec.m_per_px];
  viewer.toPx = toPx;
  viewer.recording = rec;

  const image = new Image();
  const imageLoaded = new Promise((resolve) => {
    image.onload = () => resolve(true);
    image.onerror = () => resolve(false);
  });
  image.src = `/api/v1/recordings/${id}/background.png`;

  const summaries = await allPages(`/api/v1/recordings/${id}/tracks?limit=1000`, 'tracks');
  main.replaceChildren(el('p', { class: 'note' }, `Loading ${summaries.length} trajectories…`));
  const tracks = [];
  await pool(summaries, 8, async (s, i) => {
    const t = await getJSON(`/api/v1/tracks/${s.id}?points=true`);
    tracks[i] = prepareTrack(t, toPx);
  });
  viewer.tracks = tracks;
  const pairs = await allPages(`/api/v1/pairs?recording=${id}&limit=1000`, 'pairs');
  const hasImage = await imageLoaded;

  const W = rec.width_px, H = rec.height_px;
  const scale = Math.max(1, W / 1600);
  const canvas = (cid) => { const c = el('canvas', { id: cid, width: W, height: H }); return c; };
  const bg = canvas('bg'), paths = canvas('paths'), vehicles = canvas('vehicles');
  const tooltip = el('div', { class: 'tooltip', id: 'tooltip' });
  const stage = el('div', { class: 'stage' }, bg, paths, vehicles, tooltip);
  const bctx = bg.getContext('2d');
  if (hasImage) bctx.drawImage(image, 0, 0, W, H);
  else { bctx.fillStyle = '#333'; bctx.fillRect(0, 0, W, H); }
  const site = rec.config && rec.config.site_model;
  if (site) drawSite(bctx, siteLines(site, toPx, 60), scale);
  const pctx = paths.getContext('2d');
  const vctx = vehicles.getContext('2d');

  // Timeline
  const first = 0, last = Math.max(0, rec.n_frames - 1);
  const play = el('button', { id: 'play', type: 'button' }, 'Play');
  const scrub = el('input', { id: 'scrub', type: 'range', min: first, max: last, step: 1, value: 0 });
  const clock = el('span', { class: 'clock', id: 'clock' });
  const timeline = el('div', { class: 'timeline' }, play, scrub, clock);

  // Filters
  const maneuverBoxes = ['GS', 'TL', 'TR', 'none'].map((m) => {
    const box = el('input', { type: 'checkbox', 'data-maneuver': m, checked: '' });
    box.addEventListener('change', () => {
      if (box.checked) viewer.filter.maneuvers.add(m); else viewer.filter.maneuvers.delete(m);
      redraw(true);
    });
    return el('label', {}, box, ' ', swatch(m), ` ${m === 'none' ? 'none' : m}`);
  });
  const allSections = [...new Set(tracks.flatMap((t) => [...t.sections]))].sort((a, b) => a - b);
  const allLanes = [...new Set(tracks.flatMap((t) => [...t.lanes]))].sort();
  const allClasses = [...new Set(tracks.map((t) => t.class))].sort();
  const select = (sid, label, values, text) => {
    const s = el('select', { id: sid }, el('option', { value: '' }, `any ${label}`), ...values.map((v) => el('option', { value: v }, text(v))));
    return s;
  };
  const sectionSel = select('f-section', 'section', allSections, (v) => (v === 0 ? 'box (0)' : `section ${v}`));
  const laneSel = select('f-lane', 'lane', allLanes, (v) => { const [s, l] = v.split(':'); return `section ${s} lane ${l}`; });
  const classSel = select('f-class', 'class', allClasses, (v) => v);
  sectionSel.addEventListener('change', () => { viewer.filter.section = sectionSel.value; redraw(true); });
  laneSel.addEventListener('change', () => { viewer.filter.lane = laneSel.value; redraw(true); });
  classSel.addEventListener('change', () => { viewer.filter.cls = classSel.value; redraw(true); });
  const counts = el('p', { class: 'note', id: 'counts' });
  const filters = el('section', { class: 'filters' }, el('h3', {}, 'Filters'), el('div', {}, ...maneuverBoxes), sectionSel, laneSel, classSel, counts);

  // Vehicle info
  const info = el('section', { class: 'info', id: 'info' }, el('h3', {}, 'Vehicle'), el('p', { class: 'note' }, 'Click a vehicle.'));
  // Pairs
  const pairRows = pairs.map((p) => el('tr', { class: 'clickable', 'data-pair': p.id, onclick: () => selectPair(p.id) },
    el('td', {}, p.id), el('td', {}, p.kind), el('td', {}, `${p.track_a} × ${p.track_b}`), el('td', {}, p.first_through), el('td', { class: 'num' }, fmt(p.pet_s, 2))));
  const clearPair = el('button', { type: 'button', id: 'clear-pair', onclick: () => selectPair(null) }, 'All vehicles');
  const predictionNote = el('p', { class: 'note', id: 'prediction' }, '');
  const pairsBox = el('section', {}, el('h3', {}, `Interacting pairs (${pairs.length})`),
    pairs.length ? el('div', { class: 'pairs' }, el('table', { id: 'pairs' },
      el('thead', {}, el('tr', {}, el('th', {}, 'pair'), el('th', {}, 'kind'), el('th', {}, 'tracks'), el('th', {}, 'first'), el('th', { class: 'num' }, 'PET s'))),
      el('tbody', {}, ...pairRows))) : el('p', { class: 'note' }, 'No pairs.'),
    clearPair, predictionNote);
  const legend = el('section', {}, el('h3', {}, 'Maneuvers'), ...['GS', 'TL', 'TR', 'none'].map((m) => el('div', {}, swatch(m), ` ${m}: ${MANEUVER_NAMES[m]}`)));
  const aside = el('aside', {}, legend, filters, info, pairsBox);
  main.replaceChildren(el('div', { class: 'view' }, el('div', {}, stage, timeline), aside));

  // Drawing and playing
  let plots = [];
  function redraw(pathsToo) {
    if (pathsToo) {
      drawPaths(pctx, tracks, scale);
      counts.textContent = `${tracks.filter(passes).length} of ${tracks.length} vehicles shown`;
    }
    drawVehicles(vctx, rec, tracks, viewer.frame, scale);
    if (viewer.pair) askPrediction();
    scrub.value = String(viewer.frame);
    clock.textContent = `frame ${viewer.frame} / ${last} · ${fmt(viewer.frame / rec.fps, 2)} s`;
    if (viewer.selected !== null) updateInfo(false);
  }
  function setFrame(f) {
    viewer.frame = Math.max(first, Math.min(last, Math.round(f)));
    redraw(false);
  }
  let lastTick = null, carry = 0;
  function tick(now) {
    if (!viewer.playing) { lastTick = null; return; }
    if (lastTick !== null) {
      carry += ((now - lastTick) / 1000) * rec.fps;
      const step = Math.floor(carry);
      carry -= step;
      const end = viewer.pair ? viewer.pair.to : last;
      if (step > 0) {
        if (viewer.frame + step >= end) { setFrame(end); setPlaying(false); return; }
        setFrame(viewer.frame + step);
      }
    }
    lastTick = now;
    requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    viewer.playing = on;
    play.textContent = on ? 'Pause' : 'Play';
    if (on) {
      const end = viewer.pair ? viewer.pair.to : last;
      if (viewer.frame >= end) setFrame(viewer.pair ? viewer.pair.from : first);
      carry = 0;
      requestAnimationFrame(tick);
    }
  }
  play.addEventListener('click', () => setPlaying(!viewer.playing));
  scrub.addEventListener('input', () => setFrame(Number(scrub.value)));

  // Vehicle under the pointer: the nearest shown box centre within 4 m.
  function vehicleAt(ev) {
    const r = vehicles.getBoundingClientRect();
    const x = ((ev.clientX - r.left) / r.width) * W, y = ((ev.clientY - r.top) / r.height) * H;
    let best = null, bestD = 4 / rec.m_per_px;
    for (const t of tracks) {
      if (!passes(t)) continue;
      const i = indexAt(t, viewer.frame);
      if (i < 0) continue;
      const d = Math.hypot(t.px[i] - x, t.py[i] - y);
      if (d < bestD) { best = t; bestD = d; }
    }
    return best;
  }
  vehicles.addEventListener('mousemove', (ev) => {
    const t = vehicleAt(ev);
    if (!t) { tooltip.style.display = 'none'; return; }
    const r = vehicles.getBoundingClientRect();
    tooltip.style.display = 'block';
    tooltip.style.left = `${ev.clientX - r.left + 12}px`;
    tooltip.style.top = `${ev.clientY - r.top + 12}px`;
    const i = indexAt(t, viewer.frame);
    tooltip.textContent = `#${t.track_id} ${t.class} ${t.m} · ${fmt(t.speed[i], 1)} m/s`;
  });
  vehicles.addEventListener('mouseleave', () => { tooltip.style.display = 'none'; });
  vehicles.addEventListener('click', (ev) => {
    const t = vehicleAt(ev);
    selectVehicle(t ? t.id : null);
  });

  function selectVehicle(id) {
    viewer.selected = id;
    updateInfo(true);
    redraw(false);
  }
  viewer.selectVehicle = selectVehicle;

  function updateInfo(rebuild) {
    const t = tracks.find((x) => x.id === viewer.selected);
    if (!t) {
      plots.forEach((p) => p.destroy());
      plots = [];
      info.replaceChildren(el('h3', {}, 'Vehicle'), el('p', { class: 'note' }, 'Click a vehicle.'));
      return;
    }
    const i = indexAt(t, viewer.frame);
    const here = i >= 0 ? `section ${t.section[i] ?? '–'}, lane ${t.lane[i] ?? '–'}` : 'not in this frame';
    const dl = el('dl', { id: 'vehicle-facts' },
      el('dt', {}, 'id'), el('dd', {}, `${t.id} (track ${t.track_id})`),
      el('dt', {}, 'class'), el('dd', {}, `${t.class}, ${fmt(t.length_m, 1)} × ${fmt(t.width_m, 1)} m`),
      el('dt', {}, 'maneuver'), el('dd', {}, `${t.m} (section ${t.entry_section ?? '–'} → ${t.exit_section ?? '–'})`),
      el('dt', {}, 'now'), el('dd', {}, i >= 0 ? `${here}, ${fmt(t.speed[i], 1)} m/s` : here),
      el('dt', {}, 'frames'), el('dd', {}, `${t.first_frame}–${t.last_frame}`));
    if (!rebuild && plots.length) {
      info.querySelector('dl').replaceWith(dl);
      const s = viewer.frame / rec.fps;
      plots.forEach((p) => p.setCursor({ left: p.valToPos(s, 'x'), top: -1 }));
      return;
    }
    plots.forEach((p) => p.destroy());
    const time = Array.from(t.frames, (f) => f / rec.fps);
    const speedBox = el('div', { id: 'plot-speed' }), accelBox = el('div', { id: 'plot-accel' });
    info.replaceChildren(el('h3', {}, `Vehicle ${t.track_id}`), dl, speedBox, accelBox);
    const opts = (title, label, color) => ({
      title, width: 310, height: 140, legend: { show: false },
      scales: { x: { time: false } },
      axes: [{ label: 's' }, { label }],
      series: [{}, { stroke: color, width: 1.5 }],
    });
    const color = COLORS[t.m] || COLORS.none;
    plots = [
      new uPlot(opts('speed', 'm/s', color), [time, Array.from(t.speed)], speedBox),
      new uPlot(opts('acceleration', 'm/s²', color), [time, Array.from(t.accel)], accelBox),
    ];
  }

  // The model's prediction for the selected pair, at most every half second of the
  // recording and one request at a time, once both vehicles have the model's history.
  let asking = false;
  async function askPrediction() {
    const pair = viewer.pair;
    if (!viewer.model || asking || !pair || viewer.frame < pair.from + Math.ceil(viewer.model.history_s * rec.fps) + 1) return;
    const last = viewer.prediction && viewer.prediction.pair === pair.id ? viewer.prediction.frame : null;
    if (last !== null && Math.abs(viewer.frame - last) < rec.fps / 2) return;
    asking = true;
    const frame = viewer.frame;
    try {
      const r = await fetch(`/api/v1/pairs/${pair.id}/prediction?frame=${frame}`);
      if (r.ok && viewer.pair === pair) {
        const body = await r.json();
        viewer.prediction = { pair: pair.id, frame, predictions: body.predictions };
        redraw(false);
        const pct = (x) => `${Math.round(100 * x)}%`;
        predictionNote.textContent = `Prediction at frame ${frame} (dashed; solid: what happened): ` + body.predictions.map((p) =>
          `vehicle ${p.target_vehicle % 1000000}: ${p.directions.map((d) => `${d.direction} ${pct(d.probability)}`).join(' ')}, first ${pct(p.target_first_probability)} (did ${p.actual_direction || '?'}, ${p.actual_first ? 'first' : 'second'})`).join('; ');
      }
    } finally {
      asking = false;
    }
  }

  async function selectPair(pid) {
    viewer.prediction = null;
    predictionNote.textContent = '';
    for (const row of document.querySelectorAll('#pairs tr.selected')) row.classList.remove('selected');
    if (pid === null) {
      viewer.pair = null;
      setPlaying(false);
      redraw(true);
      return;
    }
    const p = await getJSON(`/api/v1/pairs/${pid}`);
    document.querySelector(`#pairs tr[data-pair="${pid}"]`)?.classList.add('selected');
    viewer.pair = {
      id: p.id,
      vehicles: [p.vehicle_a, p.vehicle_b],
      from: p.window.from_frame,
      to: p.window.to_frame,
      conflictPx: toPx(p.conflict_x_m, p.conflict_y_m),
    };
    viewer.frame = p.window.from_frame;
    redraw(true);
    setPlaying(true);
  }
  viewer.selectPair = selectPair;

  redraw(true);
  viewer.ready = true;
}

// ---------------------------------------------------------------------------------------
// Routing

async function route() {
  viewer.ready = false;
  viewer.playing = false;
  viewer.pair = null;
  viewer.prediction = null;
  viewer.selected = null;
  const m = location.hash.match(/^#\/recording\/(\d+)$/);
  try {
    if (m) await showRecording(Number(m[1]));
    else await showList();
  } catch (e) {
    showError(e);
  }
}

window.addEventListener('hashchange', route);
route();
