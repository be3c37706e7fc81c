// Touch play: on a touch screen the race has on-screen pedals and a steering half, and
// real touches (the browser's touch events, two fingers at once) drive the car.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { serverAndBrowser, state, waitFor, waitTicks } from './harness.mjs';

const env = serverAndBrowser();

test('on a touch screen the on-screen pedals and steering drive the car', async () => {
  const context = await env.browser.newContext({ hasTouch: true, viewport: { width: 800, height: 450 } });
  const page = await context.newPage();
  page.on('pageerror', (e) => console.log('page error:', e.message));
  await page.goto(`${env.server.url}/?play=local&track=ring&ai=0&laps=1&car=hatch`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the start', (s) => s.phase === 'racing', 120000);
  assert.equal(await page.isVisible('#touch-throttle'), true);
  const cdp = await context.newCDPSession(page);
  const centre = async (id) => {
    const b = await page.locator(id).boundingBox();
    return { x: b.x + b.width / 2, y: b.y + b.height / 2 };
  };
  const touches = (type, points) => cdp.send('Input.dispatchTouchEvent', { type, touchPoints: points });
  const speed = (s) => s.cars[s.player].speed_kmh;

  // A finger on the throttle: the car drives off.
  const pedal = { ...(await centre('#touch-throttle')), id: 1 };
  await touches('touchStart', [pedal]);
  await waitTicks(page, 240);
  const fast = await waitFor(page, 'the car under way', (s) => speed(s) > 30);
  assert.equal(fast.input.throttle, 1);
  assert.equal(await page.evaluate(() => document.getElementById('touch-throttle').classList.contains('down')), true);

  // The finger moves to the brake (lifting one and putting another down): it slows.
  await touches('touchEnd', []);
  const before = speed(await state(page));
  await touches('touchStart', [{ ...(await centre('#touch-brake')), id: 3 }]);
  await waitFor(page, 'braking', (s) => s.input.brake === 1 && s.input.throttle === 0);
  await waitFor(page, 'the car slowed', (s) => speed(s) < before / 2, 60000);
  await touches('touchEnd', []);

  // On the throttle again, a second finger slides left on the steering half: the wheel
  // turns left and so does the car.
  await touches('touchStart', [pedal]);
  const wheel = { ...(await centre('#touch-steer')), id: 2 };
  await touches('touchStart', [pedal, wheel]);
  await touches('touchMove', [pedal, { ...wheel, x: wheel.x - 160 }]);
  const turning = await waitFor(page, 'steering left', (s) => s.input.steering > 0.5);
  const heading = turning.cars[turning.player].heading;
  if (process.env.E2E_SHOTS) await page.screenshot({ path: `${process.env.E2E_SHOTS}/touch.png` });
  await waitTicks(page, 120);
  const turned = await state(page);
  const dh = Math.atan2(Math.sin(turned.cars[turned.player].heading - heading), Math.cos(turned.cars[turned.player].heading - heading));
  assert.ok(dh > 0.1, `turned ${dh} rad left`);
  // The steering finger lifted (CDP lifts every finger at once; the throttle's goes down
  // again): the wheel comes back.
  await touches('touchEnd', []);
  await touches('touchStart', [pedal]);
  await waitFor(page, 'the wheel straight again', (s) => Math.abs(s.input.steering) < 0.05 && s.input.throttle === 1);
  await touches('touchEnd', []);
  await context.close();
});
