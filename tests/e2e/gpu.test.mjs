// A GPU that goes away for good: with ANGLE on Vulkan (over SwiftShader) this Chromium loses
// every WebGPU device right after it is made ("Device was destroyed"), and right after a
// loss may answer with no adapter ("A valid external Instance reference no longer exists").
// The race must go on without a picture, the page must tell the player, and the display
// must end up drawing the race with WebGL2 on a fresh canvas.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launch, decodePng, waitFor } from './harness.mjs';

/** Where the old page stopped for good (issue 11): the race must get well beyond it. */
const STUCK_TICK = 143;

let server, browser, page;
const consoleLines = [];

before(async () => {
  server = await startServer();
  browser = await launch({ args: ['--use-angle=vulkan'] });
  page = await browser.newPage({ viewport: { width: 800, height: 450 } });
  page.on('pageerror', (e) => console.log('page error:', e.message));
  page.on('console', (m) => {
    consoleLines.push(m.text());
    if (/GPU|Instance|WebGL|lost/i.test(m.text()) && !m.text().includes('GPU stall')) console.log(`console.${m.type()}:`, m.text().slice(0, 300));
  });
  await page.goto(`${server.url}/?play=local&ai=1&laps=1`);
  await page.evaluate(() => window.hempster.ready);
});

after(async () => {
  await browser?.close();
  server?.stop();
});

/** The state, and the text of the page's GPU status line when it can be seen. */
const sample = () => page.evaluate(() => {
  const s = window.hempster.state();
  const el = document.getElementById('gpu-status');
  s.shown = el && !el.hidden && el.checkVisibility() ? el.textContent : null;
  return s;
});

test('without WebGPU the race goes on, the page says what is happening, and WebGL2 draws it again', async () => {
  const t0 = Date.now();
  const samples = [];
  // Until WebGL2 has drawn a few frames, the race well past where it used to stop. The
  // limit only turns a hang into a failure: the race's clock is what is waited on.
  for (let fallbackFrames = null; ;) {
    const s = await sample();
    samples.push(s);
    if (s.gpu_status === 'webgl2-fallback' && fallbackFrames === null) fallbackFrames = s.gpu_frames;
    if (fallbackFrames !== null && s.gpu_frames >= fallbackFrames + 10 && s.tick > 4 * STUCK_TICK) break;
    if (Date.now() - t0 > 180000) assert.fail(`no WebGL2 picture; last ${JSON.stringify(s).slice(0, 800)}`);
    await page.waitForTimeout(100);
  }
  const last = samples.at(-1);
  const dark = samples.filter((s) => s.gpu_status === 'recovering' || s.gpu_status === 'failed');
  console.log(`${samples.length} samples in ${Date.now() - t0} ms, ${dark.length} without a picture; ` +
    `ticks ${samples[0].tick} to ${last.tick}; recoveries ${last.gpu_recoveries}, try ${last.gpu_try}, last error ${last.gpu_error}`);
  console.log(`shown: ${JSON.stringify([...new Set(samples.map((s) => s.shown).filter(Boolean))])}`);

  // It really lost the device (else this test proves nothing).
  assert.ok(consoleLines.some((l) => l.includes('Device was destroyed')), 'no device was lost');
  // The race went on while there was no picture: the tick rose from one sample without
  // one to the next, and the race is well past where it used to stop.
  assert.ok(dark.length >= 2, `seen without a picture ${dark.length} times`);
  for (let k = 1; k < dark.length; k++) {
    assert.ok(dark[k].tick >= dark[k - 1].tick, `the tick went back: ${dark[k - 1].tick} then ${dark[k].tick}`);
  }
  assert.ok(dark.at(-1).tick > dark[0].tick, `the tick stood at ${dark[0].tick} while recovering`);
  assert.ok(last.tick > 4 * STUCK_TICK, `tick ${last.tick}`);
  assert.notEqual(last.phase, 'countdown', 'the race started');
  assert.equal(last.cars.length, 2);
  // The HUD kept up with the race.
  const lapTime = await page.evaluate(() => document.getElementById('lap-time').textContent);
  assert.match(lapTime, /^\d+:\d\d\.\d{3}$/);
  assert.notEqual(lapTime, '0:00.000');
  // The page told the player, in words, while it happened.
  const shown = samples.map((s) => s.shown).filter(Boolean);
  assert.ok(shown.some((t) => /The graphics device was lost: restarting it \(try \d+\)/.test(t)), JSON.stringify(shown));
  assert.ok(shown.some((t) => /Drawing with WebGL2 now/.test(t)), JSON.stringify(shown));
  for (const s of dark) assert.ok(s.shown, `nothing shown at tick ${s.tick} (${s.gpu_status})`);
  // WebGL2 draws now, on one canvas the page keeps at the window's size (besides the
  // HUD's minimap, a 2D canvas of its own).
  assert.equal(last.gpu, 'webgl2');
  assert.equal(last.gpu_status, 'webgl2-fallback');
  assert.ok(last.gpu_recoveries > 0);
  const canvases = await page.evaluate(() => [...document.querySelectorAll('canvas:not(#minimap)')].map((c) => [c.id, c.width, c.height]));
  assert.deepEqual(canvases, [['view', 800, 450]]);
  const png = await page.screenshot();
  if (process.env.E2E_SHOTS) (await import('node:fs')).writeFileSync(`${process.env.E2E_SHOTS}/gpu-fallback.png`, png);
  const picture = decodePng(png);
  for (const x of [0.2, 0.5, 0.8]) {
    const [r, g, b] = picture.at(x, 0.04);
    assert.ok(b > r + 20, `the sky at ${x}: ${[r, g, b]}`);
  }
  // Drawing again: once said, the line goes (the race still running).
  const quiet = await waitFor(page, 'the status line gone', (s) => s.gpu_message === '', 60000);
  assert.equal(await page.evaluate(() => document.getElementById('gpu-status').hidden), true);
  assert.ok(quiet.tick > last.tick);
});
