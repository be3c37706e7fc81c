// The local game in a real browser: WebGPU, driving with the keyboard, the HUD, and what
// the picture shows (sky at the top, the car's shadow on the road).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launch, openPage, decodePng, measureShadow, state as pageState, waitFor as waitForPage, waitTicks, waitFrames } from './harness.mjs';

let server, browser, page;
const timings = {};

before(async () => {
  server = await startServer();
  browser = await launch();
  page = await openPage(browser);
  const t0 = Date.now();
  await page.goto(`${server.url}/?play=local&track=ring&car=p917&ai=3&laps=2`);
  const ready = await page.evaluate(() => window.hempster.ready);
  timings.firstFrameMs = Date.now() - t0;
  timings.ready = ready;
});

after(async () => {
  console.log(`timings: ${JSON.stringify(timings)}`);
  await browser?.close();
  server?.stop();
});

const state = () => pageState(page);
const waitFor = (what, check, ms = 20000) => waitForPage(page, what, check, ms);

test('the page loads and draws with WebGPU', async () => {
  assert.equal(timings.ready.backend, 'webgpu');
  assert.ok(await page.evaluate(() => !!navigator.gpu));
  const s = await state();
  assert.equal(s.mode, 'local');
  assert.equal(s.cars.length, 4);
  assert.equal(s.cars[s.player].name, 'You');
  // The view is culled: of the ring's 78 chunk meshes of track, its scenery's 10 (ground
  // and buildings), its props' 3 and the 4 cars' parts (a draw each) the chase camera on
  // the grid draws some, not all.
  const parts = s.models.reduce((n, m) => n + m.parts, 0);
  const all = 78 + 10 + 3 + parts;
  console.log(`draws after culling: ${s.draws} of ${all}`);
  assert.ok(s.draws > 10 && s.draws < all, `${s.draws} draws of ${all}`);
});

test('a screenshot has sky at the top and the car\'s shadow darker than the lit road beside it', async () => {
  // On the grid after the start, the autopilots gone: the car stands on the road.
  await waitFor('the start', (s) => s.phase === 'racing');
  await waitTicks(page, 300);
  const m = await measureShadow(page);
  timings.luminance = m;
  // Sky: blue above the horizon, brighter in blue than red.
  for (const [r, g, b] of m.sky) assert.ok(b > r + 20 && b > 80, `sky: ${[r, g, b]}`);
  const { shadow, lit, unshadowed } = m;
  // The ring's six images (asphalt colour, roughness and normals, kerb, grass colour and
  // normals) are on the GPU, and the lit road shows its grain: a plain colour there
  // varies by well under a level over 9x9 pixels.
  assert.equal((await state()).textures, 6);
  assert.ok(m.grain > 1.5, `road grain ${m.grain.toFixed(2)}`);
  assert.ok(shadow < 0.8 * unshadowed, `shadow ${shadow.toFixed(1)} vs the same spot unshadowed ${unshadowed.toFixed(1)}`);
  assert.ok(shadow < 0.8 * lit, `shadow ${shadow.toFixed(1)} vs the lit road beside ${lit.toFixed(1)}`);
});

test('the ring stands in its scenery (ground to hills on the horizon, trees, stands), left out when scenery is off', async () => {
  const s = await state();
  assert.equal(s.scenery, true);
  // The file's props, every copy read: the trees and the tyre stacks round the corners.
  const { Scenery_conifer: conifers, Scenery_broadleaf: broadleaf, Scenery_tyres: tyres } = s.props;
  assert.ok(conifers + broadleaf >= 1000, `${conifers} + ${broadleaf} trees`);
  assert.ok(tyres > 300, `${tyres} tyre stacks`);
  await page.evaluate(() => window.hempster.pause(true));
  await waitFrames(page, 3);
  const on = await state();
  const withScenery = decodePng(await page.screenshot({ path: process.env.E2E_SHOTS && `${process.env.E2E_SHOTS}/scenery.png` }));
  await page.evaluate(() => window.hempster.scenery(false));
  await waitFrames(page, 3);
  const off = await state();
  const without = decodePng(await page.screenshot({ path: process.env.E2E_SHOTS && `${process.env.E2E_SHOTS}/no-scenery.png` }));
  await page.evaluate(() => { window.hempster.scenery(true); window.hempster.pause(false); });
  // Copies of props drawn (culled and at their levels of detail: fewer than all), none
  // without; and fewer triangles without.
  assert.ok(on.instances > 50 && on.instances < conifers + broadleaf + tyres, `${on.instances} copies drawn`);
  assert.equal(off.instances, 0);
  assert.ok(off.triangles < on.triangles, `${off.triangles} vs ${on.triangles} triangles`);
  // The picture: a good part of it changes (the ground beyond the aprons, the hills, the
  // trees and buildings stand where the sky's plain ground was), the sky at the top not.
  let changed = 0;
  for (let i = 0; i < withScenery.data.length; i += 4) {
    const d = Math.abs(withScenery.data[i] - without.data[i]) + Math.abs(withScenery.data[i + 1] - without.data[i + 1])
      + Math.abs(withScenery.data[i + 2] - without.data[i + 2]);
    if (d > 40) changed += 1;
  }
  const share = changed / (withScenery.width * withScenery.height);
  assert.ok(share > 0.05, `${(100 * share).toFixed(1)} % of the picture changed`);
  for (const x of [0.2, 0.5, 0.8]) assert.deepEqual(withScenery.at(x, 0.03), without.at(x, 0.03));
});

test('the car accelerates under ArrowUp and turns under ArrowLeft, the HUD shows the speed, the engine and tyres are heard', async () => {
  await waitFor('the start', (s) => s.phase === 'racing');
  const me = (s) => s.cars[s.player];
  const start = me(await state());
  assert.ok(start.speed_kmh < 2, `standing at the start: ${start.speed_kmh}`);
  await page.keyboard.down('ArrowUp');
  const going = await waitFor('40 km/h', (s) => me(s).speed_kmh > 40, 15000);
  assert.ok(me(going).gear >= 1 && me(going).rpm > 1000, JSON.stringify(me(going)));
  // The HUD says the same speed the state does (within what a frame changes).
  const shown = Number(await page.textContent('#speed'));
  const now = me(await state()).speed_kmh;
  assert.ok(Math.abs(shown - now) < 8, `HUD ${shown} vs state ${now}`);
  // Straight on, then a second of ArrowLeft: the direction of travel turns left.
  const p0 = me(await state()).position;
  const p1 = me(await waitTicks(page, 60)).position;
  await page.keyboard.down('ArrowLeft');
  await waitTicks(page, 240);
  await page.keyboard.up('ArrowLeft');
  const p2 = me(await state()).position;
  // The engine sound follows the rpm: the firing frequency of a six at this speed.
  const heard = await page.evaluate(() => ({ audio: window.hempster.audio(), s: window.hempster.drawn() }));
  const rpm = heard.s.cars[heard.s.player].rpm;
  assert.ok(heard.audio.running, JSON.stringify(heard.audio));
  assert.ok(Math.abs(heard.audio.engine_hz - rpm / 60 * 3) < 0.15 * rpm / 60 * 3 + 5, `${heard.audio.engine_hz} Hz at ${rpm} rpm`);
  // Wind and the road's roar rise with the speed: at rest silent, under way heard, the
  // wind with the square of the speed (0.35 at 250 km/h), the road in proportion.
  const kmh = heard.s.cars[heard.s.player].speed_kmh;
  assert.ok(kmh > 30, `${kmh} km/h`);
  assert.ok(Math.abs(heard.audio.road_gain - 0.12 * kmh / 250) < 0.12 * 15 / 250, JSON.stringify(heard.audio));
  assert.ok(heard.audio.wind_gain > 0 && Math.abs(heard.audio.wind_gain - 0.35 * (kmh / 250) ** 2) < 0.35 * 2 * 15 * kmh / 250 ** 2, JSON.stringify(heard.audio));
  // The handbrake at speed locks the rear tyres: they squeal.
  await page.keyboard.down('Space');
  let squealed;
  for (let k = 0; k < 30; k++) {
    squealed = await page.evaluate(() => window.hempster.audio());
    if (squealed.squeal_gain > 0.05) break;
    await page.waitForTimeout(100);
  }
  await page.keyboard.up('Space');
  await page.keyboard.up('ArrowUp');
  assert.ok(squealed.squeal_gain > 0.05, JSON.stringify(squealed));
  const a = [p1[0] - p0[0], p1[1] - p0[1]];
  const b = [p2[0] - p1[0], p2[1] - p1[1]];
  const turn = Math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]) * 180 / Math.PI;
  assert.ok(turn > 8, `turned ${turn.toFixed(1)} degrees left`);
});

test('a lost GPU device is made again and the race goes on', async () => {
  const before = await state();
  await page.evaluate(() => window.hempster.loseDevice());
  const after = await waitFor('a new renderer', (s) => s.gpu_recoveries === 1, 20000);
  assert.ok(after.tick > before.tick, 'the race went on');
  assert.equal(after.cars.length, before.cars.length);
  await page.waitForTimeout(500);
  const [r, g, b] = decodePng(await page.screenshot()).at(0.5, 0.04);
  assert.ok(b > r + 20, `the sky again: ${[r, g, b]}`);
});

test('a key remapped in the settings drives the car', async () => {
  const menu = await browser.newPage({ viewport: { width: 800, height: 450 } });
  await menu.goto(server.url);
  await menu.click('#bind-throttle');
  await menu.keyboard.press('KeyT');
  assert.match(await menu.textContent('#bind-throttle'), /Throttle: KeyT/);
  // The same browser remembers it: a race started now answers to T.
  await menu.goto(`${server.url}/?play=local&ai=0&laps=1`);
  await menu.evaluate(() => window.hempster.ready);
  const s0 = await menu.evaluate(() => new Promise((ok) => {
    const poll = () => { const s = window.hempster.state(); if (s.phase === 'racing') ok(s); else setTimeout(poll, 100); };
    poll();
  }));
  // Regression: 3 s of wall time got 16 km/h on a page simulating at half speed; 3 s of
  // the race's time flat out from rest is well over 20 km/h (the native game test has
  // over 30 after 3 s).
  await menu.keyboard.down('KeyT');
  const s1 = await waitTicks(menu, 3 * 120);
  await menu.keyboard.up('KeyT');
  assert.ok(s1.cars[s1.player].speed_kmh > 20, `${s1.cars[s1.player].speed_kmh} km/h after 3 s of T`);
  assert.ok(s0.tick < s1.tick);
  await menu.close();
});

test('the first race from the menu with its defaults starts on the circuit', async () => {
  // Regression: the menu's first track was the long road (4 grid slots) and 5 opponents
  // its default: Race showed "6 cars for 4 grid slots".
  const menu = await browser.newPage({ viewport: { width: 480, height: 270 } });
  await menu.goto(server.url);
  await menu.waitForFunction(() => document.querySelector('#track').options.length > 0);
  assert.equal(await menu.inputValue('#track'), 'ring');
  // The fields keep to the limits the Rust side sets (the protocol's 24-character names
  // and 50 laps, the local game's 15 opponents, 5-character room codes): a name typed
  // longer stops at 24.
  await menu.locator('#name').pressSequentially('x'.repeat(30));
  assert.equal((await menu.inputValue('#name')).length, 24);
  assert.equal(await menu.getAttribute('#laps', 'max'), '50');
  assert.equal(await menu.getAttribute('#ai', 'max'), '15');
  assert.equal(await menu.evaluate(() => document.getElementById('code').maxLength), 5);
  // The opponents' field takes what the chosen track's grid holds.
  await menu.selectOption('#track', 'long_road');
  assert.equal(await menu.inputValue('#ai'), '3');
  assert.equal(await menu.getAttribute('#ai', 'max'), '3');
  await menu.selectOption('#track', 'ring');
  await menu.fill('#ai', '5');
  await menu.click('#start-local');
  await menu.waitForURL(/play=local/);
  await menu.evaluate(() => window.hempster.ready);
  const s = await menu.evaluate(() => window.hempster.state());
  assert.equal(s.cars.length, 6);
  assert.equal(await menu.isVisible('#error'), false);
  // A deep link asking for more than the grid holds is cut to fit, and the page says so.
  await menu.goto(`${server.url}/?play=local&track=long_road&ai=9&laps=1`);
  await menu.evaluate(() => window.hempster.ready);
  assert.equal((await menu.evaluate(() => window.hempster.state())).cars.length, 4);
  await menu.waitForSelector('#hud-notice:not([hidden])');
  assert.match(await menu.textContent('#hud-notice'), /room for 3 autopilot opponents: racing 3, not 9/);
  await menu.close();
});

test('driving the wrong way shows the warning, and driving on takes it away', async () => {
  // Regression: the race rules' wrong-way warning never reached the player.
  const p = await browser.newPage({ viewport: { width: 480, height: 270 } });
  await p.goto(`${server.url}/?play=local&ai=0&laps=1`);
  await p.evaluate(() => window.hempster.ready);
  await waitForPage(p, 'the start', (s) => s.phase === 'racing', 60000);
  assert.equal(await p.isVisible('#wrong-way'), false);
  // Q from neutral at rest is reverse; the throttle then backs the car along the line.
  await p.keyboard.press('KeyQ');
  await waitForPage(p, 'reverse', (s) => s.cars[s.player].gear === -1, 20000);
  await p.keyboard.down('ArrowUp');
  await waitForPage(p, 'the warning', (s) => s.wrong_way, 60000);
  await p.keyboard.up('ArrowUp');
  await p.waitForSelector('#wrong-way', { state: 'visible' });
  assert.equal(await p.textContent('#wrong-way'), 'Wrong way');
  // Stopped, back into first, forwards: the warning goes.
  await p.keyboard.down('ArrowDown');
  await waitForPage(p, 'stopped', (s) => s.cars[s.player].speed_kmh < 1, 60000);
  await p.keyboard.up('ArrowDown');
  await p.keyboard.press('KeyE');
  await p.keyboard.down('ArrowUp');
  await waitForPage(p, 'the warning gone', (s) => !s.wrong_way, 60000);
  await p.keyboard.up('ArrowUp');
  await p.waitForSelector('#wrong-way', { state: 'hidden' });
  await p.close();
});
