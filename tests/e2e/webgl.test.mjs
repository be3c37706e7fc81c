// A browser without WebGPU: the page falls back to wgpu's WebGL2 backend and draws the
// same scene (sky, the car's shadow on the road) and the race runs.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launch, openPage, measureShadow, waitTicks } from './harness.mjs';

let server, browser, page, ready;

before(async () => {
  server = await startServer();
  browser = await launch({ webgpu: false });
  page = await openPage(browser);
  await page.goto(`${server.url}/?play=local&ai=1&laps=1`);
  ready = await page.evaluate(() => window.hempster.ready);
});

after(async () => {
  await browser?.close();
  server?.stop();
});

test('without WebGPU the page draws with WebGL2', async () => {
  const adapter = await page.evaluate(async () => !!(navigator.gpu && await navigator.gpu.requestAdapter()));
  assert.equal(adapter, false, 'this browser was meant to have no WebGPU adapter');
  assert.equal(ready.backend, 'webgl2');
  const s = await page.evaluate(() => window.hempster.state());
  assert.equal(s.gpu, 'webgl2');
  assert.equal(s.cars.length, 2);
});

test('with WebGL2 the sky is at the top, the road shows its texture and the car\'s shadow is darker than the lit road', async () => {
  for (;;) {
    const s = await page.evaluate(() => window.hempster.state());
    if (s.phase === 'racing') break;
    await page.waitForTimeout(100);
  }
  await waitTicks(page, 300);
  const m = await measureShadow(page, 'webgl-shadow');
  console.log(`webgl2 luminance: ${JSON.stringify(m)}`);
  for (const [r, g, b] of m.sky) assert.ok(b > r + 20 && b > 80, `sky: ${[r, g, b]}`);
  assert.equal((await page.evaluate(() => window.hempster.state())).textures, 6);
  assert.ok(m.grain > 1.5, `road grain ${m.grain.toFixed(2)}`);
  assert.ok(m.shadow < 0.8 * m.unshadowed, `shadow ${m.shadow.toFixed(1)} vs unshadowed ${m.unshadowed.toFixed(1)}`);
  assert.ok(m.shadow < 0.8 * m.lit, `shadow ${m.shadow.toFixed(1)} vs lit ${m.lit.toFixed(1)}`);
});
