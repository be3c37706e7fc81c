// Driving settings a person chooses in the menu: the driver aids, kept by the browser and on
// the car in the race; and the keyboard's throttle eased in tick by tick, as the telemetry
// file the panel saves shows it.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFile } from 'node:fs/promises';
import { serverAndBrowser, state, waitFor, waitFrames, waitTicks } from './harness.mjs';

const env = serverAndBrowser();

test('the driving aids are chosen in the settings, kept by the browser and on the car, and the keys ease the throttle in', async () => {
  const context = await env.browser.newContext({ viewport: { width: 480, height: 270 }, acceptDownloads: true });
  const page = await context.newPage();
  page.on('pageerror', (e) => console.log('page error:', e.message));
  await page.goto(env.server.url);
  // All on at first; traction control turned off by its box.
  for (const aid of ['abs', 'traction', 'automatic']) {
    assert.equal(await page.isChecked(`#driving-${aid}`), true, aid);
  }
  assert.match(await page.textContent('#driving-settings'), /Traction control/);
  await page.uncheck('#driving-traction');
  // Kept: the menu after a reload shows it so.
  await page.reload();
  await page.locator('#driving-traction').waitFor({ state: 'visible' });
  assert.equal(await page.isChecked('#driving-traction'), false);
  assert.equal(await page.isChecked('#driving-abs'), true);

  // A race: the player's car drives with ABS and the automatic, without traction control.
  await page.goto(`${env.server.url}/?play=local&ai=0&laps=1`);
  await page.evaluate(() => window.hempster.ready);
  const s = await waitFor(page, 'the start', (x) => x.phase === 'racing', 120000);
  assert.deepEqual(s.aids, { abs: true, traction: false, automatic: true });
  // Full throttle on the key from Go: the car's throttle comes in over 0.2 s (24 ticks).
  await page.keyboard.down('ArrowUp');
  const pressed = (await state(page)).tick;
  await waitTicks(page, 120);
  const held = await state(page);
  assert.equal(held.input.throttle, 1);
  assert.equal(held.input.keys, true);
  await page.keyboard.press('KeyT');
  await page.locator('#tm-csv').waitFor({ state: 'visible' });
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#tm-csv')]);
  const [head, ...rows] = (await readFile(await download.path(), 'utf8')).trim().split('\n');
  const column = head.split(',').indexOf('throttle');
  const throttle = rows.map((r) => Number(r.split(',')[column]));
  const on = throttle.findIndex((t) => t > 0);
  assert.ok(on >= 0 && on >= pressed - 40, `throttle from sample ${on} (the key at tick ${pressed})`);
  // A 24th a tick, quantized as the network's frames are (to 1/255): 0.04 then 0.08...
  assert.ok(throttle[on] < 0.06, `the first tick's throttle ${throttle[on]}`);
  const full = throttle.findIndex((t, k) => k > on && t >= 0.999);
  assert.ok(full - on >= 22 && full - on <= 25, `full after ${full - on} ticks`);
  for (let k = on; k < full; k++) assert.ok(throttle[k + 1] >= throttle[k], `eased, never back: ${throttle.slice(on, full + 1)}`);
  await context.close();
});

test('Esc pauses a local race behind its panel, Esc or Resume goes on, Restart starts it again from the grid', async () => {
  const page = await env.browser.newPage({ viewport: { width: 480, height: 270 } });
  page.on('pageerror', (e) => console.log('page error:', e.message));
  await page.goto(`${env.server.url}/?play=local&ai=1&laps=1`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the start', (x) => x.phase === 'racing' && x.tick > 400, 120000);
  await page.keyboard.press('Escape');
  await page.locator('#pause').waitFor({ state: 'visible' });
  assert.match(await page.textContent('#pause'), /Paused/);
  const held = await waitFor(page, 'paused', (x) => x.paused);
  // Held: frames go on being drawn, the race clock does not.
  const later = await waitFrames(page, 6);
  assert.equal(later.tick, held.tick);
  assert.equal(await page.isVisible('#hud'), false);
  await page.keyboard.press('Escape');
  await page.locator('#pause').waitFor({ state: 'hidden' });
  await waitFor(page, 'the race going on', (x) => !x.paused && x.tick > held.tick + 60);
  assert.equal(await page.isVisible('#hud'), true);
  // Paused again, Resume goes on; Restart is the same race from its countdown.
  await page.keyboard.press('Escape');
  await page.click('#pause-resume');
  await page.locator('#pause').waitFor({ state: 'hidden' });
  await page.keyboard.press('Escape');
  const before = await waitFor(page, 'paused', (x) => x.paused);
  await page.click('#pause-restart');
  await page.waitForURL(/play=local/);
  await page.evaluate(() => window.hempster.ready);
  const again = await state(page);
  assert.equal(again.phase, 'countdown');
  assert.ok(again.tick < before.tick && !again.paused, `${again.tick} vs ${before.tick}`);
  await page.close();
});

test('the game settings are kept: speed in mph on the HUD, the field of view, the volume', async () => {
  const context = await env.browser.newContext({ viewport: { width: 480, height: 270 } });
  const page = await context.newPage();
  page.on('pageerror', (e) => console.log('page error:', e.message));
  await page.goto(env.server.url);
  await page.selectOption('#game-units', 'mph');
  await page.fill('#game-fov', '80');
  await page.dispatchEvent('#game-fov', 'change');
  await page.fill('#game-volume', '20');
  await page.dispatchEvent('#game-volume', 'change');
  await page.fill('#paint', '#3366ff');
  await page.dispatchEvent('#paint', 'change');
  await page.reload();
  await page.locator('#game-units').waitFor({ state: 'visible' });
  assert.equal(await page.inputValue('#game-units'), 'mph');
  assert.equal(await page.inputValue('#game-fov'), '80');
  assert.equal(await page.inputValue('#game-volume'), '20');
  assert.equal(await page.inputValue('#paint'), '#3366ff');
  await page.goto(`${env.server.url}/?play=local&ai=0&laps=1`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the start', (x) => x.phase === 'racing', 120000);
  // Standing on the grid the view is the chosen 80 degrees; driving, it widens. The car is
  // in the menu's colour: sRGB #3366ff is linear (0.033, 0.133, 1).
  const standing = await state(page);
  const [r, g, b] = standing.models[standing.player].paint;
  assert.ok(Math.abs(r - 0.0331) < 0.002 && Math.abs(g - 0.1329) < 0.002 && Math.abs(b - 1) < 1e-6, `${[r, g, b]}`);
  assert.equal(Math.round(standing.base_fov_deg), 80);
  assert.ok(Math.abs(standing.fov_deg - 80) < 0.5, `${standing.fov_deg}`);
  await page.keyboard.down('ArrowUp');
  const moving = await waitFor(page, '60 km/h', (x) => x.cars[x.player].speed_kmh > 60, 120000);
  await page.keyboard.up('ArrowUp');
  assert.ok(moving.fov_deg > 81, `at ${moving.cars[moving.player].speed_kmh} km/h: ${moving.fov_deg} degrees`);
  // The HUD's speed in mph, as the frame drew it.
  const { text, unit, s } = await page.evaluate(() => ({
    text: document.getElementById('speed').textContent,
    unit: document.getElementById('speed-unit').textContent,
    s: window.hempster.drawn(),
  }));
  assert.equal(unit, 'mph');
  assert.equal(Number(text), Math.round(s.cars[s.player].speed_kmh / 1.609344));
  // The sound (started by the key) plays at a fifth of full volume.
  assert.equal((await page.evaluate(() => window.hempster.audio())).volume, 0.2);
  await context.close();
});

test('the cockpit camera has a dashboard whose needles read the revs and speed and whose wheel turns', async () => {
  const page = await env.browser.newPage({ viewport: { width: 800, height: 450 } });
  page.on('pageerror', (e) => console.log('page error:', e.message));
  await page.goto(`${env.server.url}/?play=local&ai=0&laps=1&car=p917`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the start', (x) => x.phase === 'racing', 120000);
  // The chase camera has no dashboard; the cockpit's does (C: chase, then cockpit).
  assert.equal(await page.isVisible('#dash'), false);
  await page.keyboard.press('KeyC');
  await waitFor(page, 'the cockpit camera', (x) => x.camera === 'cockpit');
  await page.locator('#dash').waitFor({ state: 'visible' });
  // What one drawn frame shows: the needles' and the wheel's angles, and its state.
  const read = () => page.evaluate(() => {
    const angle = (id) => Number(/rotate\((-?[\d.]+)\)/.exec(document.getElementById(id).getAttribute('transform'))[1]);
    return { rev: angle('rev-needle'), speed: angle('speed-needle'), wheel: angle('wheel'), gear: document.getElementById('dash-gear').textContent, s: window.hempster.drawn() };
  });
  const needle = (value, max) => -135 + 270 * Math.min(1, value / max);
  await page.keyboard.down('ArrowUp');
  await waitTicks(page, 360);
  const d = await read();
  const car = d.s.cars[d.s.player];
  // The 917's limiter: the rev counter reads to the next thousand above it.
  assert.ok(d.s.redline_rpm > 6000, JSON.stringify(d.s.redline_rpm));
  const revMax = Math.ceil(d.s.redline_rpm / 1000) * 1000;
  assert.ok(car.speed_kmh > 40 && car.rpm > 1500, JSON.stringify(car));
  assert.ok(Math.abs(d.rev - needle(car.rpm, revMax)) < 0.2, `${d.rev} for ${car.rpm} rpm of ${revMax}`);
  assert.ok(Math.abs(d.speed - needle(car.speed_kmh, 320)) < 0.2, `${d.speed} for ${car.speed_kmh} km/h`);
  assert.equal(d.gear, String(car.gear));
  assert.ok(Math.abs(d.wheel) < 5, `wheel ${d.wheel} driving straight`);
  // Steering left turns the wheel anticlockwise, by the front wheels' angle times 14.
  await page.keyboard.down('ArrowLeft');
  await waitTicks(page, 60);
  const left = await read();
  const steer = left.s.cars[left.s.player].steer;
  assert.ok(steer > 0.1, `${steer} rad`);
  assert.ok(left.wheel < -80 && Math.abs(left.wheel + steer * 180 / Math.PI * 14) < 0.2, `wheel ${left.wheel} for ${steer} rad`);
  await page.keyboard.up('ArrowLeft');
  await page.keyboard.up('ArrowUp');
  if (process.env.E2E_SHOTS) await page.screenshot({ path: `${process.env.E2E_SHOTS}/cockpit.png` });
  await page.close();
});
