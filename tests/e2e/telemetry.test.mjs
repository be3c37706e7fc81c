// The telemetry panel in a real browser: it opens with T, its plots take the car's samples
// while it drives (the plotted speed is the HUD's), the CSV download has a row a tick, and
// over a replay the plots span the whole race and follow the timeline.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFile } from 'node:fs/promises';
import { startServer, launch, openPage, state, waitFor, waitFrames } from './harness.mjs';

let server, browser, page;
let replayId = null;

before(async () => {
  server = await startServer();
  browser = await launch();
  page = await openPage(browser);
});

after(async () => {
  await browser?.close();
  server?.stop();
});

const telemetry = (p) => p.evaluate(() => window.hempster.telemetry());
const channel = (t, name) => t.channels.find((c) => c.name === name);

// Milliseconds a frame takes on average over `frames` frames (page time).
async function frameMs(p, frames = 8) {
  const a = await state(p);
  const t0 = await p.evaluate(() => performance.now());
  await waitFrames(p, frames, 120000);
  const t1 = await p.evaluate(() => performance.now());
  const b = await state(p);
  return (t1 - t0) / Math.max(1, b.gpu_frames - a.gpu_frames);
}

test('the panel opens with T and plots what the car does while it drives', async () => {
  await page.goto(`${server.url}/?play=local&track=proving_ground&car=p917&ai=0&laps=1&autopilot=1&name=Ada`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'racing', (s) => s.phase === 'racing' && s.lap_time_s > 2, 120000);
  const closed = await frameMs(page);
  assert.equal((await telemetry(page)).open, false);
  await page.keyboard.press('KeyT');
  await page.locator('#telemetry').waitFor({ state: 'visible' });
  // uPlot draws each plot on a canvas under its title: eight over time, the g-g diagram and
  // the two laps by distance.
  await page.locator('.tm-plot canvas').nth(9).waitFor({ state: 'attached', timeout: 30000 });
  for (const title of ['Speed, km/h', 'Throttle, brake, steering, %', 'Slip angle, °', 'Vertical load, kN']) {
    await page.locator('.tm-plot .u-title', { hasText: title }).waitFor({ state: 'visible' });
  }
  const open = await frameMs(page);
  const again = await frameMs(page);
  const redraw = (await telemetry(page)).redraw_ms;
  console.log(`frame time, SwiftShader: panel closed ${closed.toFixed(0)} ms, open ${open.toFixed(0)} ms then ${again.toFixed(0)} ms (${(again / closed).toFixed(2)}x); a redraw of the plots ${redraw.toFixed(0)} ms`);
  // Held still, the plotted speed is the car's: the HUD's, to the rounding of the two
  // (the HUD's is the 3D speed, the plot's the horizontal).
  await waitFor(page, '5 s of samples', (x) => channel(x, 'speed').samples > 600, 120000, telemetry);
  await page.evaluate(() => window.hempster.pause(true));
  await waitFrames(page, 2);
  const s = await state(page);
  const t = await telemetry(page);
  const speed = channel(t, 'speed');
  assert.equal(speed.unit, 'km/h');
  assert.ok(speed.samples > 600, `${speed.samples} samples`);
  assert.ok(Math.abs(speed.latest - s.cars[s.player].speed_kmh) < 1, `${speed.latest} vs ${s.cars[s.player].speed_kmh}`);
  // A sample a tick since the first (the trace starts with the race's first tick).
  assert.equal(speed.samples, s.tick);
  for (const name of ['throttle', 'rpm', 'gear', 'slip_angle_fl', 'slip_ratio_rr', 'load_fl', 'accel_lat', 'yaw_rate', 'distance']) {
    assert.ok(channel(t, name).samples === s.tick, `${name}: ${channel(t, name).samples}`);
  }
  assert.ok(channel(t, 'load_fl').latest > 1 && channel(t, 'load_fl').latest < 10, `${channel(t, 'load_fl').latest} kN`);
  // The CSV: the header of `hempster replay csv` and a row a tick.
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#tm-csv')]);
  const csv = (await readFile(await download.path(), 'utf8')).trim().split('\n');
  assert.match(csv[0], /^time_s,x_m,.*,throttle,brake,.*,lap,lap_distance_m,w0_slip_angle_rad/);
  assert.equal(csv.length, 1 + s.tick);
  await page.evaluate(() => window.hempster.pause(false));
  // To the end; the race goes to the server for the replay test.
  await waitFor(page, 'the race is over', (x) => x.phase === 'over', 400000);
  await page.click('#results-submit');
  await page.locator('#results-verdict', { hasText: /Verified|refused|answer/ }).waitFor({ timeout: 120000 });
  replayId = (await page.locator('#results-verdict').innerText()).match(/replay (\d+)/)?.[1];
  assert.ok(replayId, await page.locator('#results-verdict').innerText());
});

test('over a replay the plots span the whole race and follow the timeline', async () => {
  assert.ok(replayId, 'the first test kept a replay');
  await page.goto(`${server.url}/?replay=${replayId}`);
  await page.evaluate(() => window.hempster.ready);
  await page.evaluate(() => window.hempster.toggleTelemetry(true));
  await page.locator('.tm-plot canvas').nth(9).waitFor({ state: 'attached', timeout: 30000 });
  // The survey races the whole race beside the playback: every tick of it.
  const t = await waitFor(page, 'the whole race read', (x) => x?.progress === 1, 300000, telemetry);
  const s = await state(page);
  const ticks = s.timeline.end - s.timeline.start;
  assert.equal(channel(t, 'time').samples, ticks);
  const last = channel(t, 'time').latest * 120;
  assert.ok(Math.abs(last - s.timeline.end) < 0.01, `${last} vs ${s.timeline.end}`);
  // A jump on the timeline moves the plots' line there; a click on a plot jumps the playback.
  await page.locator('#tl-seek').evaluate((el) => { el.value = '1200'; el.dispatchEvent(new Event('change')); });
  await waitFor(page, 'the line at 10 s', (x) => Math.abs(x.cursor_s - 10) < 0.5, 30000, telemetry);
  await page.click('#tl-play');
  const box = await page.locator('.tm-plot').first().locator('.u-over').boundingBox();
  await page.mouse.click(box.x + box.width * 0.75, box.y + box.height / 2);
  const there = await waitFor(page, 'jumped three quarters through', (x) => x.tick > ticks * 0.6, 30000);
  assert.ok(there.tick < ticks * 0.9, `${there.tick} of ${ticks}`);
  // The lap summary of the same replay agrees with the plotted top speed.
  const laps = await (await fetch(`${server.url}/api/replays/${replayId}/laps`)).json();
  const top = laps.cars[0].laps[0].top_speed_kmh;
  const plotted = await page.evaluate(() => window.hempster.telemetry());
  assert.ok(top > 50, `${top} km/h`);
  assert.ok(Math.abs(top - plotted.channels.find((c) => c.name === 'speed').max) < 0.1, `${top} vs ${JSON.stringify(plotted.channels[1])}`);
});
