// Replays in a real browser: a local race recorded in WASM and sent from the results
// screen is raced again by the native server and verified; its lap then races as a ghost
// beside the player; and the server's replay plays back on its timeline.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launch, openPage, state, waitFor } from './harness.mjs';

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

// A lap of the proving ground for the autopilot is about 26 s of race; SwiftShader runs
// slower than real time, so the waits are on the race's phase, with room.
const RACE = '/?play=local&track=proving_ground&car=p917&ai=0&laps=1&autopilot=1&name=Ada';

test('a local race recorded in the browser is raced again and verified by the server', async () => {
  await page.goto(`${server.url}${RACE}`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the race is over', (s) => s.phase === 'over', 400000);
  // The results screen offers the replay: to download, and to send.
  await page.locator('#results-download').waitFor({ state: 'visible' });
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#results-download')]);
  assert.match(download.suggestedFilename(), /^hempster-proving_ground-.*\.hrp$/);
  await page.click('#results-submit');
  await page.locator('#results-verdict', { hasText: /Verified|refused|answer/ }).waitFor({ timeout: 120000 });
  const verdict = await page.locator('#results-verdict').innerText();
  assert.match(verdict, /^Verified by the server \(replay (\d+)\): best laps Ada \d:\d\d\.\d{3}\.$/, verdict);
  replayId = verdict.match(/replay (\d+)/)[1];
  // On the leaderboard now, from the verified replay.
  const board = await (await fetch(`${server.url}/api/leaderboard?track=proving_ground&car=p917`)).json();
  assert.equal(board.laps[0].name, 'Ada');
  assert.equal(String(board.laps[0].replay), replayId);
});

test('the leaderboard\'s best lap races as a ghost beside the player, and the HUD gives the delta', async () => {
  assert.ok(replayId, 'the first test kept a replay');
  await page.goto(`${server.url}/?play=local&track=proving_ground&car=p917&ai=0&laps=1&autopilot=1&ghost=best`);
  await page.evaluate(() => window.hempster.ready);
  const a = await waitFor(page, 'racing with the ghost', (s) => s.phase === 'racing' && s.ghost && s.lap_time_s > 3, 120000);
  // Past the line (before it, the lap has no distance to compare) and two seconds on.
  const b = await waitFor(page, 'over the line, two seconds on', (s) => s.lap_time_s > a.lap_time_s + 2 && s.ghost.delta_s != null, 120000);
  // It moves along the lap: metres on in two seconds of race.
  const moved = Math.hypot(b.ghost.position[0] - a.ghost.position[0], b.ghost.position[1] - a.ghost.position[1]);
  assert.ok(moved > 10, `the ghost moved ${moved} m`);
  // The same autopilot from the same slot drives the same lap: level with it.
  assert.deepEqual(b.ghost.position, b.cars[b.player].position);
  assert.equal(b.ghost.delta_s, 0);
  await page.locator('#ghost').waitFor({ state: 'visible' });
  assert.match(await page.locator('#ghost').innerText(), /^Ghost Ada \d:\d\d\.\d{3} \+0\.00$/);
});

test('a server replay plays on its timeline: pause, jump, speed and the car followed', async () => {
  assert.ok(replayId, 'the first test kept a replay');
  await page.goto(`${server.url}/?replay=${replayId}`);
  await page.evaluate(() => window.hempster.ready);
  await page.locator('#timeline').waitFor({ state: 'visible' });
  const s0 = await waitFor(page, 'playing', (s) => s.mode === 'replay' && s.tick > 120, 60000);
  assert.equal(s0.cars[0].name, 'Ada');
  assert.match(await page.locator('#tl-time').innerText(), /^\d:\d\d\.\d{3} \/ 0:\d\d\.\d{3}$/);
  // Paused, it holds.
  await page.click('#tl-play');
  const held = (await waitFor(page, 'paused', (s) => s.timeline.paused)).tick;
  await page.waitForTimeout(500);
  assert.equal((await state(page)).tick, held);
  // A jump to 20 s of race lands there exactly, and the HUD shows the car there.
  await page.locator('#tl-seek').evaluate((el) => { el.value = '2400'; el.dispatchEvent(new Event('change')); });
  const there = await waitFor(page, 'at tick 2400', (s) => s.tick === 2400);
  assert.equal(there.phase, 'racing');
  assert.ok(there.cars[0].speed_kmh > 20, JSON.stringify(there.cars[0]));
  // 4x: played on, the race clock runs four times the page's.
  await page.selectOption('#tl-speed', '4');
  await page.click('#tl-play');
  const after = await waitFor(page, 'playing at 4x', (s) => s.tick > 2400 + 240 && s.timeline.speed === 4);
  assert.ok(!after.timeline.paused);
  // Its standings follow the car clicked.
  await page.locator('#tl-standings li', { hasText: 'Ada' }).click();
  await waitFor(page, 'following Ada', (s) => s.cars[s.player].name === 'Ada');
  await page.locator('#tl-standings li.followed', { hasText: 'Ada' }).waitFor();
});

test('a damaged replay file opened from the menu says what is wrong', async () => {
  await page.goto(server.url);
  await page.locator('#menu').waitFor({ state: 'visible' });
  await page.locator('#replay-file').setInputFiles({ name: 'cut.hrp', mimeType: 'application/octet-stream', buffer: Buffer.from('HRP\0\x01\x00') });
  await page.locator('#error').waitFor({ state: 'visible' });
  assert.match(await page.locator('#error-text').innerText(), /the replay is cut short: 6 bytes of 18/);
});
