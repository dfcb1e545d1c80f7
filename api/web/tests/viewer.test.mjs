// Browser tests of the viewer, in Debian's headless Chromium driven by playwright-core.
//
// A synthetic recording is stored from its truth (`urbanflow-ingest synth-db`: the points
// in the database are the simulator's), served by `urbanflow-api` on a free port, and the
// page is checked the way a researcher would look at it: trajectories drawn where the
// vehicles drove in their maneuver's colour, play moving the vehicles, a filter hiding
// the other maneuvers, a pair played with its conflict point, no console errors.
// Screenshots go to target/viewer-screenshots/.
//
// Needs the workspace built (target/debug) and /usr/bin/chromium (scripts/setup.sh).

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn, execFileSync } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync, existsSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import net from 'node:net';
import { chromium } from 'playwright-core';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '../../..');
const BIN = join(ROOT, 'target', process.env.URBANFLOW_PROFILE || 'debug');
const SHOTS = join(ROOT, 'target', 'viewer-screenshots');
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

let dir, server, browser, base;
const consoleErrors = [];

function freePort() {
  return new Promise((res, rej) => {
    const s = net.createServer();
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => res(port));
    });
    s.on('error', rej);
  });
}

async function waitUp(url, ms) {
  const t0 = Date.now();
  for (;;) {
    try {
      const r = await fetch(url);
      if (r.ok) return;
    } catch (_) { /* not yet */ }
    if (Date.now() - t0 > ms) throw new Error(`${url} did not answer within ${ms} ms`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

before(async () => {
  for (const b of ['urbanflow-ingest', 'urbanflow-api', 'urbanflow']) {
    assert.ok(existsSync(join(BIN, b)), `${join(BIN, b)} is missing: build the workspace first`);
  }
  assert.ok(existsSync(CHROMIUM), `${CHROMIUM} is missing: run scripts/setup.sh`);
  dir = mkdtempSync(join(tmpdir(), 'urbanflow-viewer-'));
  execFileSync(join(BIN, 'urbanflow-ingest'), [
    'synth-db', '--scenario', 'four_way', '--first-seed', '7', '--recordings', '1', '--seconds', '20',
    '--db', join(dir, 'v.db'), '--data-dir', join(dir, 'data'),
  ], { stdio: ['ignore', 'ignore', 'inherit'] });
  // A small prediction model (one epoch) so that a selected pair shows its prediction.
  execFileSync(join(BIN, 'urbanflow'), [
    'train', '--db', join(dir, 'v.db'), '--out', join(dir, 'models'), '--epochs', '1',
  ], { stdio: ['ignore', 'ignore', 'inherit'], env: { ...process.env, RUST_LOG: 'warn' } });
  const port = await freePort();
  base = `http://127.0.0.1:${port}`;
  server = spawn(join(BIN, 'urbanflow-api'), ['--db', join(dir, 'v.db'), '--data-dir', join(dir, 'data'), '--listen', `127.0.0.1:${port}`], { stdio: ['ignore', 'ignore', 'inherit'] });
  await waitUp(`${base}/api/v1/health`, 30000);
  browser = await chromium.launch({ executablePath: CHROMIUM, args: ['--no-sandbox', '--disable-gpu'] });
  mkdirSync(SHOTS, { recursive: true });
});

after(async () => {
  await browser?.close();
  server?.kill();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

async function open(path) {
  const page = await browser.newPage({ viewport: { width: 1600, height: 1000 } });
  page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(`${path}: ${m.text()}`); });
  page.on('pageerror', (e) => consoleErrors.push(`${path}: ${e.message}`));
  await page.goto(`${base}/${path}`);
  await page.waitForFunction(() => window.viewer && window.viewer.ready, null, { timeout: 60000 });
  return page;
}

// The colours of a canvas at points, as [r, g, b, a], read in the page.
function pixels(page, canvasId, points) {
  return page.evaluate(([id, pts]) => {
    const c = document.getElementById(id);
    const ctx = c.getContext('2d');
    return pts.map(([x, y]) => Array.from(ctx.getImageData(Math.round(x), Math.round(y), 1, 1).data));
  }, [canvasId, points]);
}

function hex(color) {
  return [1, 3, 5].map((i) => parseInt(color.slice(i, i + 2), 16));
}

function near(px, rgb, tol = 40) {
  return px[3] > 128 && px.slice(0, 3).every((v, i) => Math.abs(v - rgb[i]) <= tol);
}

// How many pixels of the canvas have each colour (every 4th pixel each way).
function colourCounts(page, canvasId, colors) {
  return page.evaluate(([id, cols]) => {
    const c = document.getElementById(id);
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const out = Object.fromEntries(Object.keys(cols).map((k) => [k, 0]));
    for (let y = 0; y < c.height; y += 4) {
      for (let x = 0; x < c.width; x += 4) {
        const i = (y * c.width + x) * 4;
        if (d[i + 3] < 200) continue;
        for (const [k, [r, g, b]] of Object.entries(cols)) {
          if (Math.abs(d[i] - r) < 12 && Math.abs(d[i + 1] - g) < 12 && Math.abs(d[i + 2] - b) < 12) out[k]++;
        }
      }
    }
    return out;
  }, [canvasId, colors]);
}

test('the list shows the recording with its maneuver and pair counts', async () => {
  const page = await open('');
  const rows = await page.$$eval('#recordings tbody tr', (trs) => trs.map((tr) => [...tr.children].map((td) => td.textContent)));
  assert.equal(rows.length, 1);
  const api = await (await fetch(`${base}/api/v1/recordings/1`)).json();
  assert.equal(rows[0][0], '1');
  assert.equal(Number(rows[0][4]), api.n_tracks);
  assert.equal(Number(rows[0][5]), api.maneuvers.GS || 0);
  assert.equal(Number(rows[0][6]), api.maneuvers.TL || 0);
  await page.screenshot({ path: join(SHOTS, 'list.png') });
  await page.close();
});

test('trajectories are drawn in their maneuver colour where the vehicles drove', async () => {
  const page = await open('#/recording/1');
  await page.screenshot({ path: join(SHOTS, 'recording.png') });
  const tracks = await page.evaluate(() => window.viewer.tracks.map((t) => ({ id: t.id, m: t.m, n: t.n })));
  assert.ok(tracks.length >= 10, `${tracks.length} tracks`);
  const colors = await page.evaluate(() => window.viewer.colors);
  const maneuvers = [...new Set(tracks.map((t) => t.m))];
  assert.ok(maneuvers.includes('GS') && maneuvers.includes('TL'), JSON.stringify(maneuvers));
  // One maneuver at a time (vehicles of different maneuvers share the approach lanes, so
  // with all shown one colour covers another there).
  for (const m of maneuvers) {
    for (const other of ['GS', 'TL', 'TR', 'none']) {
      await page.setChecked(`input[data-maneuver="${other}"]`, other === m);
    }
    let checked = 0, hits = 0;
    for (const t of tracks.filter((x) => x.m === m)) {
      // The stored points (the truth's) along the track, in pixels.
      const body = await (await fetch(`${base}/api/v1/tracks/${t.id}?points=true`)).json();
      const p = body.points;
      const pts = [];
      for (const f of [0.1, 0.3, 0.5, 0.7, 0.9]) {
        const i = Math.floor(f * (p.n_points - 1));
        pts.push(await page.evaluate(([x, y]) => window.viewer.toPx(x, y), [p.x_m[i], p.y_m[i]]));
      }
      // Vehicles enter and leave beyond the image's edges: only points on the image count.
      const [w, h] = await page.evaluate(() => [window.viewer.recording.width_px, window.viewer.recording.height_px]);
      const onImage = pts.filter(([x, y]) => x >= 1 && y >= 1 && x < w - 1 && y < h - 1);
      const px = await pixels(page, 'paths', onImage);
      checked += px.length;
      hits += px.filter((c) => near(c, hex(colors[m]))).length;
      if (process.env.DEBUG_VIEWER) px.forEach((c, j) => { if (!near(c, hex(colors[m]))) console.log(m, t.id, onImage[j], c); });
    }
    assert.ok(checked >= 10, `${m}: only ${checked} points on the image`);
    assert.ok(hits / checked >= 0.95, `${m}: ${hits} of ${checked} sampled points show the colour`);
  }
  for (const m of ['GS', 'TL', 'TR', 'none']) await page.setChecked(`input[data-maneuver="${m}"]`, true);
  const counts = await colourCounts(page, 'paths', { GS: hex(colors.GS), TL: hex(colors.TL), TR: hex(colors.TR) });
  for (const m of maneuvers) {
    if (m !== 'none') assert.ok(counts[m] > 20, `${m} drawn: ${JSON.stringify(counts)}`);
  }
  await page.close();
});

test('play moves the vehicles and the timeline', async () => {
  const page = await open('#/recording/1');
  await page.evaluate(() => { document.getElementById('scrub').value = '90'; document.getElementById('scrub').dispatchEvent(new Event('input')); });
  const before = await page.evaluate(() => ({ frame: window.viewer.frame, img: document.getElementById('vehicles').toDataURL() }));
  assert.equal(before.frame, 90);
  const shown = await page.evaluate(() => window.viewer.shown.length);
  assert.ok(shown > 0, 'vehicles are on screen at frame 90');
  await page.click('#play');
  await page.waitForFunction(() => window.viewer.frame >= 105, null, { timeout: 10000 });
  await page.click('#play');
  const afterPlay = await page.evaluate(() => ({ frame: window.viewer.frame, playing: window.viewer.playing, img: document.getElementById('vehicles').toDataURL(), clock: document.getElementById('clock').textContent }));
  assert.equal(afterPlay.playing, false);
  assert.ok(afterPlay.frame > before.frame);
  assert.notEqual(afterPlay.img, before.img, 'the vehicles moved');
  assert.match(afterPlay.clock, new RegExp(`frame ${afterPlay.frame} `));
  await page.screenshot({ path: join(SHOTS, 'playing.png') });
  await page.close();
});

test('a maneuver filter hides the other maneuvers', async () => {
  const page = await open('#/recording/1');
  const colors = await page.evaluate(() => window.viewer.colors);
  const cols = { GS: hex(colors.GS), TL: hex(colors.TL), TR: hex(colors.TR) };
  const all = await colourCounts(page, 'paths', cols);
  assert.ok(all.GS > 0 && all.TL > 0, JSON.stringify(all));
  for (const m of ['GS', 'TR', 'none']) await page.uncheck(`input[data-maneuver="${m}"]`);
  const onlyTl = await colourCounts(page, 'paths', cols);
  assert.equal(onlyTl.GS, 0, JSON.stringify(onlyTl));
  assert.equal(onlyTl.TR, 0, JSON.stringify(onlyTl));
  assert.ok(onlyTl.TL > 0, JSON.stringify(onlyTl));
  const shownManeuvers = await page.evaluate(() => [...new Set(window.viewer.tracks.filter((t) => window.viewer.shown.includes(t.id)).map((t) => t.m))]);
  assert.ok(shownManeuvers.every((m) => m === 'TL'), JSON.stringify(shownManeuvers));
  await page.screenshot({ path: join(SHOTS, 'filter-tl.png') });
  await page.close();
});

test('selecting a vehicle shows its facts and plots', async () => {
  const page = await open('#/recording/1');
  const id = await page.evaluate(() => {
    const v = window.viewer;
    const t = v.tracks.find((x) => x.n > 100);
    document.getElementById('scrub').value = String(t.first_frame + 50);
    document.getElementById('scrub').dispatchEvent(new Event('input'));
    v.selectVehicle(t.id);
    return t.id;
  });
  const facts = await page.textContent('#vehicle-facts');
  assert.match(facts, new RegExp(String(id)));
  assert.match(facts, /m\/s/);
  assert.equal(await page.locator('#info .uplot').count(), 2, 'speed and acceleration plots');
  await page.screenshot({ path: join(SHOTS, 'vehicle.png') });
  await page.close();
});

test('selecting a pair plays just that interaction and marks the conflict point', async () => {
  const page = await open('#/recording/1');
  const n = await page.locator('#pairs tbody tr').count();
  assert.ok(n > 0, 'the recording has pairs');
  const pid = Number(await page.getAttribute('#pairs tbody tr >> nth=0', 'data-pair'));
  await page.click('#pairs tbody tr >> nth=0');
  await page.waitForFunction(() => window.viewer.pair !== null, null, { timeout: 10000 });
  const detail = await (await fetch(`${base}/api/v1/pairs/${pid}`)).json();
  const state = await page.evaluate(() => ({ pair: window.viewer.pair, frame: window.viewer.frame, playing: window.viewer.playing }));
  assert.equal(state.pair.id, pid);
  assert.deepEqual(state.pair.vehicles, [detail.vehicle_a, detail.vehicle_b]);
  assert.ok(state.frame >= detail.window.from_frame && state.frame <= detail.window.to_frame);
  assert.ok(state.playing);
  await page.evaluate(() => document.getElementById('play').click()); // pause
  const shown = await page.evaluate(() => window.viewer.shown);
  assert.ok(shown.every((v) => v === detail.vehicle_a || v === detail.vehicle_b), JSON.stringify(shown));
  const c = await page.evaluate(([x, y]) => window.viewer.toPx(x, y), [detail.conflict_x_m, detail.conflict_y_m]);
  // The marker's cross runs through the conflict point, 6 px off its centre.
  const px = await pixels(page, 'vehicles', [[c[0] + 6, c[1]], [c[0], c[1] + 6]]);
  assert.ok(px.some((p) => near(p, [255, 0, 255])), `conflict marker at ${c}: ${JSON.stringify(px)}`);
  const rowSelected = await page.getAttribute(`#pairs tr[data-pair="${pid}"]`, 'class');
  assert.match(rowSelected, /selected/);
  await page.screenshot({ path: join(SHOTS, 'pair.png') });
  await page.click('#clear-pair');
  assert.equal(await page.evaluate(() => window.viewer.pair), null);
  await page.close();
});

test('a selected pair shows each vehicle\'s predicted path against what happened', async () => {
  const health = await (await fetch(`${base}/api/v1/health`)).json();
  assert.ok(health.prediction_model, 'the test database has a model');
  // A pair whose vehicles share more than 3 s: past the 2 s history there is a moment
  // to predict from.
  const { pairs } = await (await fetch(`${base}/api/v1/pairs?recording=1&limit=1000`)).json();
  let chosen = null;
  for (const p of pairs) {
    const d = await (await fetch(`${base}/api/v1/pairs/${p.id}`)).json();
    if (d.window.to_frame - d.window.from_frame > 3.5 * 30) { chosen = d; break; }
  }
  assert.ok(chosen, 'a pair with a long enough shared window');
  const page = await open('#/recording/1');
  await page.click(`#pairs tr[data-pair="${chosen.id}"]`);
  await page.waitForFunction(() => window.viewer.pair !== null, null, { timeout: 10000 });
  await page.waitForFunction(() => window.viewer.prediction !== null, null, { timeout: 20000 });
  await page.evaluate(() => document.getElementById('play').click()); // pause
  const pred = await page.evaluate(() => window.viewer.prediction);
  assert.equal(pred.pair, chosen.id);
  assert.equal(pred.predictions.length, 2);
  for (const p of pred.predictions) {
    assert.equal(p.trajectory.length, 30);
    assert.ok(p.actual.length > 0);
    const total = p.directions.reduce((a, d) => a + d.probability, 0);
    assert.ok(Math.abs(total - 1) < 1e-3);
  }
  const note = await page.textContent('#prediction');
  assert.match(note, /Prediction at frame \d+/);
  // The dashed path is drawn: magenta pixels along the predicted points.
  const pts = await page.evaluate(() => window.viewer.prediction.predictions.flatMap((p) => p.trajectory.slice(2, 28).map((q) => window.viewer.toPx(q.x_m, q.y_m))));
  const px = await pixels(page, 'vehicles', pts);
  assert.ok(px.some((c) => near(c, [255, 0, 255], 60)), 'magenta along the predicted path');
  await page.screenshot({ path: join(SHOTS, 'prediction.png') });
  await page.close();
});

test('the console had no errors', () => {
  assert.deepEqual(consoleErrors, []);
});
