// The standings tower and the minimap over a race, as a person reads them: every car in
// race order with its gap to the leader, and every car a dot on the track's outline.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync } from 'node:fs';
import { startServer, launch, openPage, drawn, waitFor, waitFrames, waitTicks, decodePng } from './harness.mjs';

let server, browser, page;

before(async () => {
  server = await startServer();
  browser = await launch();
  page = await openPage(browser);
});

after(async () => {
  await browser?.close();
  server?.stop();
});

// The tower's lines as shown: [place, name, gap].
const tower = () => page.locator('#standings li').evaluateAll((lis) =>
  lis.map((li) => [...li.querySelectorAll('span')].map((s) => s.innerText)));

test('the tower lists every car in race order with its gap, and a car standing still loses time by the clock', async () => {
  await page.goto(`${server.url}/?play=local&track=ring&ai=3&laps=2`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the start', (s) => s.phase === 'racing', 120000);
  // The player stays on the grid; the autopilots drive off.
  await waitTicks(page, 6 * 120);
  // Held still: the tower shows the state the frame was drawn from.
  await page.evaluate(() => window.hempster.pause(true));
  await waitFrames(page, 3);
  const first = await drawn(page);
  if (process.env.E2E_SHOTS) writeFileSync(`${process.env.E2E_SHOTS}/standings.png`, await page.screenshot());
  const lines = await tower();
  assert.equal(lines.length, 4, JSON.stringify(lines));
  const order = [...first.cars].sort((a, b) => a.rank - b.rank);
  assert.deepEqual(lines.map((l) => [l[0], l[1]]), order.map((c) => [String(c.rank), c.name]));
  assert.equal(lines[0][2], 'Leader');
  // Each gap as the state has it, to the millisecond, growing down the tower.
  const gaps = order.slice(1).map((c) => c.gap_s);
  assert.ok(gaps.every((g) => g > 0), JSON.stringify(order));
  assert.deepEqual(lines.slice(1).map((l) => l[2]), gaps.map((g) => `+${g.toFixed(3)}`));
  for (let k = 1; k < gaps.length; k++) assert.ok(gaps[k] >= gaps[k - 1], JSON.stringify(gaps));
  // The player, last and still behind the line, is as far behind the leader as the time
  // since the leader crossed it: 2 s more of race, 2 s more gap.
  const me = first.cars[first.player];
  assert.equal(me.rank, 4);
  assert.match(await page.locator('#standings li.followed').innerText(), /You/);
  await page.evaluate(() => window.hempster.pause(false));
  await waitTicks(page, 240);
  await page.evaluate(() => window.hempster.pause(true));
  await waitFrames(page, 3);
  const later = await drawn(page);
  const dt = (later.tick - first.tick) / 120;
  const grew = later.cars[later.player].gap_s - me.gap_s;
  assert.ok(Math.abs(grew - dt) < 0.02, `the gap grew ${grew} s in ${dt} s`);
  await page.evaluate(() => window.hempster.pause(false));
});

test('the minimap draws the track and every car, the followed one in red', async () => {
  const shot = await page.locator('#minimap').screenshot();
  if (process.env.E2E_SHOTS) writeFileSync(`${process.env.E2E_SHOTS}/minimap.png`, shot);
  const png = decodePng(shot);
  let red = 0;
  let white = 0;
  let grey = 0;
  for (let i = 0; i < png.data.length; i += 4) {
    const [r, g, b] = [png.data[i], png.data[i + 1], png.data[i + 2]];
    if (r > 200 && g < 100 && b < 100) red++;
    else if (r > 220 && g > 220 && b > 220) white++;
    else if (Math.abs(r - 0x9a) < 12 && Math.abs(g - 0x9a) < 12 && Math.abs(b - 0x9a) < 12) grey++;
  }
  // A dot of 5 px radius is about 78 px; three of 3.5 px, about 38 each; the outline a
  // 4 px line round a 140 px map.
  assert.ok(red > 40, `red ${red}`);
  assert.ok(white > 60, `white ${white}`);
  assert.ok(grey > 400, `grey ${grey}`);
});
