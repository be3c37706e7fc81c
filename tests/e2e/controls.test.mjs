// The other ways to drive and what they answer with: a gamepad's analog stick and
// triggers, the knock of a car meeting the wall, and a local race run to its results
// screen with the autopilot driving the player's car.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { serverAndBrowser, state, waitFor, waitFrames, waitTicks, waitDrawnTick } from './harness.mjs';

const env = serverAndBrowser();

async function open(query, init) {
  const page = await env.browser.newPage({ viewport: { width: 480, height: 270 } });
  page.on('pageerror', (e) => console.log('page error:', e.message));
  if (init) await page.addInitScript(init);
  await page.goto(`${env.server.url}/?${query}`);
  await page.evaluate(() => window.hempster.ready);
  return page;
}


test('a gamepad steers and drives with its stick and triggers, in proportion', async () => {
  // A standard-mapping pad: the left stick half left, the right trigger at 0.8, the left
  // one a touch (inside nothing: brake 0.1).
  const page = await open('play=local&ai=0&laps=1', () => {
    const pad = {
      id: 'test pad', index: 0, connected: true, mapping: 'standard', timestamp: 0,
      axes: [-0.5, 0, 0, 0],
      buttons: Array.from({ length: 17 }, (_, k) => ({ pressed: false, touched: false, value: 0 })),
    };
    pad.buttons[7] = { pressed: true, touched: true, value: 0.8 };
    pad.buttons[6] = { pressed: false, touched: true, value: 0.1 };
    navigator.getGamepads = () => [pad];
  });
  await waitFor(page, 'the start', (s) => s.phase === 'racing');
  const s0 = await state(page);
  assert.ok(Math.abs(s0.input.steering - 0.5) < 1e-6, `steering ${s0.input.steering}`);
  assert.ok(Math.abs(s0.input.throttle - 0.8) < 1e-6, `throttle ${s0.input.throttle}`);
  assert.ok(Math.abs(s0.input.brake - 0.1) < 1e-6, `brake ${s0.input.brake}`);
  // It goes, and turns left (heading grows: positive is anticlockwise).
  const s1 = await waitFor(page, '15 km/h', (s) => s.cars[s.player].speed_kmh > 15, 20000);
  const turned = s1.cars[s1.player].heading - s0.cars[s0.player].heading;
  assert.ok(Math.sin(turned) > 0.05, `turned ${turned} rad`);
  await page.close();
});

test('a wheel whose pedals are axes is learnt in the settings and then drives', async () => {
  // A wheel: axis 0 steers, the throttle pedal is axis 1 and the brake axis 2, both
  // resting at +1 and pressed towards -1; no buttons pressed.
  const wheel = () => {
    window.testPad = {
      id: 'test wheel', index: 0, connected: true, mapping: '', timestamp: 0,
      axes: [0, 1, 1, 0],
      buttons: Array.from({ length: 12 }, () => ({ pressed: false, touched: false, value: 0 })),
    };
    navigator.getGamepads = () => [window.testPad];
  };
  const context = await env.browser.newContext({ viewport: { width: 480, height: 270 } });
  const menu = await context.newPage();
  await menu.addInitScript(wheel);
  await menu.goto(env.server.url);
  const learnt = async (action, move, text) => {
    await menu.click(`#pad-${action}`);
    assert.match(await menu.textContent(`#pad-${action}`), /move it now/);
    await menu.evaluate(move);
    await menu.waitForFunction(([a, t]) => document.querySelector(`#pad-${a}`).textContent.includes(t), [action, text]);
    await menu.evaluate(() => { window.testPad.axes = [0, 1, 1, 0]; });
  };
  await learnt('throttle', () => { window.testPad.axes[1] = -1; }, 'axis 1 (1 to -1)');
  await learnt('brake', () => { window.testPad.axes[2] = -0.8; }, 'axis 2 (1 to -1)');
  await learnt('steer', () => { window.testPad.axes[0] = -0.9; }, 'axis 0 (left negative)');
  // The same browser remembers it: half throttle on the pedal, the wheel a quarter left.
  await menu.goto(`${env.server.url}/?play=local&ai=0&laps=1`);
  await menu.evaluate(() => window.hempster.ready);
  await waitFor(menu, 'the start', (s) => s.phase === 'racing');
  await menu.evaluate(() => { window.testPad.axes = [-0.25, 0, 1, 0]; });
  const s = await waitFor(menu, '10 km/h', (x) => x.cars[x.player].speed_kmh > 10, 20000);
  assert.ok(Math.abs(s.input.throttle - 0.5) < 1e-6, `throttle ${s.input.throttle}`);
  assert.ok(Math.abs(s.input.steering - 0.25) < 1e-6, `steering ${s.input.steering}`);
  assert.equal(s.input.brake, 0);
  // The brake pedal pressed all the way.
  await menu.evaluate(() => { window.testPad.axes = [0, 1, -1, 0]; });
  const braking = await waitFor(menu, 'braking', (x) => x.input.brake === 1, 5000);
  assert.equal(braking.input.throttle, 0);
  await context.close();
});

test('the display settings choose the graphics API, shadows and resolution for the next race', async () => {
  const context = await env.browser.newContext({ viewport: { width: 480, height: 270 } });
  const menu = await context.newPage();
  await menu.goto(env.server.url);
  // This server does not announce itself (--no-mdns) and hears nobody.
  await menu.waitForFunction(() => document.querySelector('#servers').textContent === 'none found');
  await menu.selectOption('#display-gpu', 'webgl2');
  await menu.uncheck('#display-shadows');
  await menu.selectOption('#display-scale', '0.5');
  await menu.goto(`${env.server.url}/?play=local&ai=0&laps=1`);
  const ready = await menu.evaluate(() => window.hempster.ready);
  assert.equal(ready.backend, 'webgl2');
  const s = await state(menu);
  assert.equal(s.shadows, false);
  const size = await menu.evaluate(() => { const c = document.querySelector('#view'); return [c.width, c.clientWidth, c.height, c.clientHeight]; });
  assert.deepEqual([size[0], size[2]], [Math.floor(size[1] / 2), Math.floor(size[3] / 2)], `canvas ${size}`);
  // A deep link's gpu= still wins over the setting.
  await menu.goto(`${env.server.url}/?play=local&ai=0&laps=1&gpu=webgpu`);
  assert.equal((await menu.evaluate(() => window.hempster.ready)).backend, 'webgpu');
  await context.close();
});

test('a car driven into the wall knocks, and the knock is heard and felt on the pad', async () => {
  // The ring's wall is a few metres left of the grid: a second flat out, then a little
  // left (a pad, for steering that does not depend on the frame rate as the keyboard's
  // easing does); the native test `a_car_steered_into_the_wall_knocks` meets it in 3.5 s.
  const page = await open('play=local&ai=0&laps=1', () => {
    window.testPad = {
      id: 'test pad', index: 0, connected: true, mapping: 'standard', timestamp: 0,
      axes: [0, 0, 0, 0],
      buttons: Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 })),
    };
    window.testPad.buttons[7] = { pressed: true, touched: true, value: 1 };
    // Its motors, as the page drives them.
    window.rumbles = [];
    window.testPad.vibrationActuator = { playEffect: (type, e) => { window.rumbles.push({ type, ...e }); return Promise.resolve('complete'); } };
    navigator.getGamepads = () => [window.testPad];
  });
  // A click starts the page's sound, as a person's first key or click does.
  await page.mouse.click(10, 10);
  await waitFor(page, 'the start', (s) => s.phase === 'racing');
  await waitTicks(page, 120);
  await page.evaluate(() => { window.testPad.axes[0] = -0.15; });
  let heard;
  for (let k = 0; k < 150; k++) {
    heard = await page.evaluate(() => window.hempster.audio());
    if (heard.impacts > 0) break;
    await page.waitForTimeout(100);
  }
  assert.ok(heard.running, JSON.stringify(heard));
  assert.ok(heard.impacts >= 1, `no knock heard: ${JSON.stringify(heard)}`);
  assert.ok(heard.last_knock > 0.1 && heard.last_knock <= 1, JSON.stringify(heard));
  // The pad felt it: the grass of the run-off buzzed its weak motor on the way, and the
  // knock shook its strong one.
  const felt = await page.evaluate(() => window.rumbles);
  assert.ok(felt.every((e) => e.type === 'dual-rumble'), JSON.stringify(felt.slice(0, 3)));
  assert.ok(felt.some((e) => e.strongMagnitude === 0 && e.weakMagnitude > 0.05), `no buzz off the road: ${JSON.stringify(felt.slice(0, 5))}`);
  assert.ok(felt.some((e) => e.strongMagnitude > 0.1), `no knock felt: ${JSON.stringify(felt.slice(-5))}`);
  await page.close();
});

test('the HUD clock runs through a lap, the best lap shows after it, and the race stops behind its results', async () => {
  // Regression: the HUD's clock and the menu's time-of-day select shared an id, and the
  // clock was written into the hidden select: it never moved.
  const page = await open('play=local&track=proving_ground&ai=1&laps=2&autopilot=1');
  assert.equal((await state(page)).autopilot, true);
  assert.match(await page.textContent('#position'), /autopilot/);
  await waitFor(page, 'the start', (s) => s.phase === 'racing', 60000);
  const seconds = (text) => { const [m, s] = text.split(':'); return Number(m) * 60 + Number(s); };
  await waitTicks(page, 120);
  // Two seconds of race time later the clock shows two more: what the ticks between the two
  // frames took. Read from the frames drawn, which lag the live state on a slow page.
  const shown = async () => {
    const { text, s } = await page.evaluate(() => ({ text: document.getElementById('lap-time').textContent, s: window.hempster.drawn() }));
    return { clock: seconds(text), tick: s.tick };
  };
  const c1 = await shown();
  await waitDrawnTick(page, c1.tick + 240);
  const c2 = await shown();
  const span = (c2.tick - c1.tick) / 120;
  assert.ok(c2.clock - c1.clock > 1.5 && Math.abs(c2.clock - c1.clock - span) < 1 / 120 + 0.002,
    `clock ${c1.clock} then ${c2.clock} over ${span} s`);
  assert.equal(await page.textContent('#best-lap'), '-');
  const lapped = await waitFor(page, 'the first lap done', (s) => s.best_lap_s != null, 240000);
  const best = await page.textContent('#best-lap');
  assert.match(best, /^\d+:\d\d\.\d{3}$/);
  assert.ok(Math.abs(seconds(best) - lapped.best_lap_s) < 0.002, `${best} vs ${lapped.best_lap_s}`);
  // One lap done: it is the last lap too, and its three sectors (timed from the line, the
  // lap from Go) make up all of it but the run from the grid to the line, to within a
  // tick or two (each sector's ends are interpolated between 10 m marks).
  await page.waitForFunction((b) => document.getElementById('last-lap').textContent === b, best);
  const [s1, s2, s3] = lapped.sectors.last;
  assert.ok(s1 > 0 && s2 > 0 && s3 > 0, JSON.stringify(lapped.sectors));
  const sum = s1 + s2 + s3;
  assert.ok(sum <= lapped.last_lap_s + 0.02 && sum > 0.9 * lapped.last_lap_s, `sectors ${sum} s of a ${lapped.last_lap_s} s lap`);
  // The second lap's first sector shows against the best of the first.
  const split = await waitFor(page, 'the second lap\'s first sector', (s) => s.sectors.current.length >= 1, 240000);
  await page.waitForFunction(() => /^S1 \d+\.\d\d( best| \+\d+\.\d\d) · S2 /.test(document.getElementById('sectors').textContent));
  assert.equal(split.sectors.last.length, 3);
  await page.waitForSelector('#results:not([hidden])', { timeout: 240000 });
  const rows = await page.$$eval('#results-list li', (li) => li.map((l) => ({
    line: l.firstChild.textContent, laps: l.querySelector('.laps')?.textContent ?? '',
  })));
  assert.equal(rows.length, 2, JSON.stringify(rows));
  // Both finished, each with its time: "Name: m:ss.mmm, best m:ss.mmm", and under it both
  // its laps: "lap 1 m:ss.mmm · lap 2 m:ss.mmm".
  for (const { line, laps } of rows) {
    assert.match(line, /^(You|Autopilot 1): \d+:\d\d\.\d{3}, best \d+:\d\d\.\d{3}$/, line);
    assert.match(laps, /^lap 1 \d+:\d\d\.\d{3} · lap 2 \d+:\d\d\.\d{3}$/, laps);
  }
  assert.ok(rows.some((r) => r.line.startsWith('You: ')));
  const s = await state(page);
  assert.equal(s.phase, 'over');
  assert.deepEqual(s.results.map((r) => r.place).sort(), [1, 2]);
  // The laps make the race: from Go to the flag is the two laps together, and the best is
  // the quicker.
  for (const r of s.results) {
    const [a, b] = r.lap_times_s;
    assert.ok(Math.abs(a + b - r.total_s) < 1e-6, `${a} + ${b} vs ${r.total_s}`);
    assert.equal(r.best_lap_s, Math.min(a, b));
  }
  // Behind the results the race holds still while pictures go on being drawn.
  const later = await waitFrames(page, 10);
  assert.equal(later.tick, s.tick, 'the scene is frozen');
  assert.deepEqual(later.cars.map((c) => c.position), s.cars.map((c) => c.position));
  // Race again starts the same race anew; Menu is there too.
  assert.ok(await page.isVisible('#results-menu'));
  await page.click('#results-again');
  await page.waitForURL(/play=local/);
  await page.evaluate(() => window.hempster.ready);
  const again = await state(page);
  assert.equal(again.phase, 'countdown');
  assert.ok(again.tick < s.tick, `${again.tick} vs ${s.tick}`);
  await page.close();
});
