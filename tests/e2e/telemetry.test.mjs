// The telemetry panel in a real browser: it opens with T, its plots take the car's samples
// while it drives (the plotted speed is the HUD's), the CSV download has a row a tick, and
// over a replay the plots span the whole race and follow the timeline; an instructor
// watching a room plots any car and marks moments that are kept in the race's replay.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { readFile } from 'node:fs/promises';
import { startServer, launch, openPage, state, waitFor, waitFrames } from './harness.mjs';

let server, browser, page;
const extra = [];
let replayId = null;

before(async () => {
  server = await startServer();
  browser = await launch();
  page = await openPage(browser);
});

after(async () => {
  for (const b of extra) await b.close();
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
  // Vertical loads: each wheel carries part of the car, and on the proving ground's flat
  // asphalt the four together carry about its weight (the 917 has no downforce; 1000 kg body
  // and 4 x 30 kg wheels is 11.0 kN). One wheel alone may be light: a front wheel in a
  // corner under power was seen at 0.92 kN (regression: the first bound asked > 1 kN).
  const loads = ['load_fl', 'load_fr', 'load_rl', 'load_rr'].map((n) => channel(t, n).latest);
  for (const l of loads) assert.ok(l >= 0 && l < 11, `${loads} kN`);
  const sum = loads.reduce((a, b) => a + b, 0);
  assert.ok(sum > 0.7 * 11.0 && sum < 1.4 * 11.0, `the four loads sum to ${sum} kN`);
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

test('an instructor watching a room plots the car and marks a moment that its replay keeps', async () => {
  // Each page in a browser of its own (SwiftShader's WebGPU gives a third page of one
  // browser no adapter).
  const open = async (query) => {
    const b = await launch();
    extra.push(b);
    const p = await b.newPage({ viewport: { width: 800, height: 450 } });
    await p.goto(`${server.url}/?${query}`);
    return p;
  };
  const ada = await open('room=new&track=proving_ground&laps=1&name=Ada&car=p917');
  const code = (await waitFor(ada, 'a room', (s) => s.phase === 'lobby' && s.room, 60000)).room;
  const coach = await open(`room=${code}&spectate=1&name=Coach`);
  await waitFor(coach, 'watching the lobby', (s) => s.phase === 'lobby' && s.you === null, 60000);
  await ada.click('#lobby-start');
  await ada.keyboard.down('ArrowUp');
  const s = await waitFor(coach, 'Ada driving off', (x) => x.phase === 'racing' && x.cars[0]?.speed_kmh > 20, 120000);
  // The instructor's plots are of the car followed, from the snapshots: its speed, not
  // the pedals a snapshot does not carry.
  await coach.keyboard.press('KeyT');
  const t = await waitFor(coach, 'samples of Ada', (x) => channel(x, 'speed').samples > 5, 60000, telemetry);
  assert.equal(t.car, s.cars[0].id);
  assert.equal(channel(t, 'throttle').samples, 0);
  // M marks the moment with a note; the server confirms it under the picture.
  await coach.keyboard.press('KeyM');
  await coach.locator('#mark-note').fill('late on the brakes');
  await coach.keyboard.press('Enter');
  await coach.locator('#mark-list', { hasText: 'Ada: late on the brakes (Coach)' }).waitFor({ timeout: 60000 });
  // Everyone leaves: the room closes once Ada's parked car's grace is over, and keeps its
  // race as a replay.
  await ada.goto('about:blank');
  await coach.goto('about:blank');
  let id = null;
  for (const until = Date.now() + 180000; !id && Date.now() < until;) {
    const list = await (await fetch(`${server.url}/api/replays`)).json();
    id = list.replays.find((r) => r.room === code)?.id;
    if (!id) await new Promise((ok) => setTimeout(ok, 500));
  }
  assert.ok(id, `room ${code}'s replay kept`);
  // On its timeline: the marker, a line to jump to.
  await coach.goto(`${server.url}/?replay=${id}`);
  await coach.evaluate(() => window.hempster.ready);
  const mark = coach.locator('#tl-marks li', { hasText: 'Ada: late on the brakes (Coach)' });
  await mark.waitFor({ timeout: 60000 });
  const at = (await state(coach)).markers[0].tick;
  await coach.click('#tl-play');
  await mark.click();
  await waitFor(coach, 'at the marker', (x) => x.tick === at, 60000);
});
