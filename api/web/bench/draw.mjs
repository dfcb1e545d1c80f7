// How long the viewer takes to draw one frame of the timeline with many vehicles on
// screen, in headless Chromium: the recording's tracks are cloned (shifted in time so
// that every clone is present at the measured frames) up to N vehicles, and the
// timeline is scrubbed over 120 frames; each scrub redraws every box synchronously.
// Prints a table. Usage (after scripts/setup.sh): node api/web/bench/draw.mjs
//
// Uses the same server set-up as the browser tests: a synth-db recording on a free port.

import { spawn, execFileSync } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import net from 'node:net';
import { chromium } from 'playwright-core';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '../../..');
const BIN = join(ROOT, 'target', process.env.URBANFLOW_PROFILE || 'debug');
const dir = mkdtempSync(join(tmpdir(), 'urbanflow-draw-'));
const port = await new Promise((res) => { const s = net.createServer(); s.listen(0, '127.0.0.1', () => { const p = s.address().port; s.close(() => res(p)); }); });
execFileSync(join(BIN, 'urbanflow-ingest'), ['synth-db', '--scenario', 'four_way', '--first-seed', '7', '--recordings', '1', '--seconds', '20', '--db', join(dir, 'v.db'), '--data-dir', join(dir, 'data')], { stdio: 'ignore' });
const server = spawn(join(BIN, 'urbanflow-api'), ['--db', join(dir, 'v.db'), '--data-dir', join(dir, 'data'), '--listen', `127.0.0.1:${port}`], { stdio: 'ignore' });
let browser;
try {
  for (let i = 0; ; i++) {
    try { if ((await fetch(`http://127.0.0.1:${port}/api/v1/health`)).ok) break; } catch (_) { /* not yet */ }
    if (i > 300) throw new Error('the server did not start');
    await new Promise((r) => setTimeout(r, 100));
  }
  browser = await chromium.launch({ executablePath: process.env.CHROMIUM || '/usr/bin/chromium', args: ['--no-sandbox'] });
  const page = await browser.newPage({ viewport: { width: 1600, height: 1000 } });
  await page.goto(`http://127.0.0.1:${port}/#/recording/1`);
  await page.waitForFunction(() => window.viewer && window.viewer.ready, null, { timeout: 60000 });
  const rows = [];
  for (const n of [50, 100, 250, 500, 1000]) {
    const r = await page.evaluate((n) => {
      const v = window.viewer;
      const base = v.tracks.filter((t) => !t.clone && t.n >= 240);
      v.tracks.splice(0, v.tracks.length, ...base);
      // Clones: a track shifted so that frames 240..359 of the timeline fall inside it.
      for (let k = 0; v.tracks.length < n; k++) {
        const t = base[k % base.length];
        const shift = 240 - t.first_frame - (k % Math.max(1, t.n - 240));
        const frames = Int32Array.from(t.frames, (f) => f + shift);
        v.tracks.push({ ...t, clone: true, id: -1 - k, frames, first_frame: t.first_frame + shift, last_frame: t.last_frame + shift });
      }
      const scrub = document.getElementById('scrub');
      const times = [];
      for (let f = 240; f < 360; f++) {
        const t0 = performance.now();
        scrub.value = String(f);
        scrub.dispatchEvent(new Event('input'));
        times.push(performance.now() - t0);
      }
      times.sort((a, b) => a - b);
      return { n, shown: v.shown.length, mean: times.reduce((a, b) => a + b, 0) / times.length, p95: times[Math.floor(0.95 * times.length)] };
    }, n);
    // Playing: the animation frames the page gets per second (drawing and painting).
    r.fps = await page.evaluate(() => new Promise((done) => {
      const scrub = document.getElementById('scrub');
      scrub.value = '240';
      scrub.dispatchEvent(new Event('input'));
      document.getElementById('play').click();
      let frames = 0;
      const t0 = performance.now();
      const count = (now) => {
        frames++;
        if (now - t0 < 2000) requestAnimationFrame(count);
        else { document.getElementById('play').click(); done(frames / ((now - t0) / 1000)); }
      };
      requestAnimationFrame(count);
    }));
    rows.push(r);
  }
  console.log('vehicles  on screen  draw ms/frame mean  p95  | playing: animation frames/s');
  for (const r of rows) {
    console.log(`${String(r.n).padStart(8)}  ${String(r.shown).padStart(9)}  ${r.mean.toFixed(2).padStart(18)}  ${r.p95.toFixed(1).padStart(4)}  | ${r.fps.toFixed(1).padStart(6)}`);
  }
} finally {
  await browser?.close();
  server.kill();
  rmSync(dir, { recursive: true, force: true });
}
