// The cars as a person sees them: drawn from their glTF models (`/cars/NAME.glb`, wheels,
// glass and lights by node), a car's brake lights lighting up in the picture when it
// brakes, and the skid marks its tyres leave on the road.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync } from 'node:fs';
import { startServer, launch, openPage, state, waitFor, waitFrames, waitTicks, decodePng } from './harness.mjs';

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

test('the server serves each car model and the page draws every car from its own', async () => {
  const cars = await (await fetch(`${server.url}/api/cars`)).json();
  assert.deepEqual(cars.map((c) => [c.name, c.model]), [['p917', 'p917'], ['hatch', 'hatch']]);
  for (const c of cars) {
    const r = await fetch(`${server.url}/cars/${c.model}.glb`);
    assert.equal(r.status, 200);
    assert.equal(r.headers.get('content-type'), 'model/gltf-binary');
    // A binary glTF: its magic and version.
    const head = new DataView(await r.arrayBuffer());
    assert.equal(head.getUint32(0, true), 0x46546c67);
    assert.equal(head.getUint32(4, true), 2);
  }
  assert.equal((await fetch(`${server.url}/cars/nothing.glb`)).status, 404);

  await page.goto(`${server.url}/?play=local&track=ring&ai=3&laps=1&car=hatch`);
  await page.evaluate(() => window.hempster.ready);
  const s = await state(page);
  // Four cars (the player's hatch, and the autopilots in both cars), each drawn from its
  // model with its four wheel nodes, its glass and its four lights (head, tail, brake,
  // reverse).
  assert.equal(s.models.length, 4, JSON.stringify(s.models));
  assert.deepEqual(new Set(s.models.map((m) => m.file)), new Set(['p917', 'hatch']));
  for (const m of s.models) {
    assert.equal(m.wheels, 4, JSON.stringify(m));
    assert.equal(m.lights, 4, JSON.stringify(m));
    assert.ok(m.glass >= 1 && m.triangles > 10000, JSON.stringify(m));
  }
});

// The reddest, brightest pixel within 4 px of (fx, fy): [r, g, b].
function lamp(png, [fx, fy]) {
  let best = [0, 0, 0];
  for (let dy = -4; dy <= 4; dy++) {
    for (let dx = -4; dx <= 4; dx++) {
      const c = png.at(fx + dx / png.width, fy + dy / png.height);
      if (c[0] - c[1] > best[0] - best[1]) best = c;
    }
  }
  return best;
}

test('the brake lights light up in the picture while the car brakes', async () => {
  await page.goto(`${server.url}/?play=local&track=ring&ai=0&laps=1&car=hatch`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the start', (s) => s.phase === 'racing', 120000);
  await page.keyboard.down('ArrowUp');
  await waitTicks(page, 240);
  // Held still on the throttle, then on the brake: the same view of the car's back, once
  // the chase camera has settled behind the still car.
  const look = async (name) => {
    await page.evaluate(() => window.hempster.pause(true));
    await waitFrames(page, 12);
    const probe = await page.evaluate(() => window.hempster.probe());
    const shot = await page.locator('#view').screenshot();
    if (process.env.E2E_SHOTS) writeFileSync(`${process.env.E2E_SHOTS}/cars-${name}.png`, shot);
    const png = decodePng(shot);
    await page.evaluate(() => window.hempster.pause(false));
    assert.equal(probe.brake_lights.length, 2, JSON.stringify(probe));
    return probe.brake_lights.map((p) => lamp(png, p));
  };
  const off = await look('driving');
  await page.keyboard.up('ArrowUp');
  await page.keyboard.down('ArrowDown');
  await waitTicks(page, 30);
  const on = await look('braking');
  await page.keyboard.up('ArrowDown');
  const said = JSON.stringify({ off, on });
  for (let k = 0; k < 2; k++) {
    // Lit: a saturated red, far redder than the unlit lens.
    assert.ok(on[k][0] > 230 && on[k][0] - on[k][1] > 120, said);
    assert.ok(on[k][0] - off[k][0] > 40, said);
  }
});

test('a car sliding on its handbrake smokes its tyres and leaves dark skid marks on the road', async () => {
  await page.goto(`${server.url}/?play=local&track=ring&ai=0&laps=1&car=p917`);
  await page.evaluate(() => window.hempster.ready);
  await waitFor(page, 'the start', (s) => s.phase === 'racing', 120000);
  await page.keyboard.down('ArrowUp');
  await waitFor(page, '80 km/h', (s) => s.cars[s.player].speed_kmh > 80, 60000);
  // (The launch may have left a few.) Off the throttle, on the handbrake: the rear wheels
  // lock and slide.
  const launch = (await state(page)).skid_segments;
  await page.keyboard.up('ArrowUp');
  await page.keyboard.down('Space');
  const marked = await waitFor(page, 'marks laid', (s) => s.skid_segments > launch + 20, 60000);
  // The locked wheels smoke, and the chase camera sees it behind the car.
  const smoking = await waitFor(page, 'smoke drawn', (s) => s.smoke_puffs > 0 && s.smoke_drawn > 0, 30000);
  if (process.env.E2E_SHOTS) await page.locator('#view').screenshot({ path: `${process.env.E2E_SHOTS}/smoke.png` });
  assert.ok(smoking.smoke_drawn <= smoking.smoke_puffs, JSON.stringify(smoking));
  await page.keyboard.up('Space');
  await page.keyboard.down('ArrowDown');
  await waitFor(page, 'stopped', (s) => s.cars[s.player].speed_kmh < 2, 60000);
  await page.keyboard.up('ArrowDown');
  // From the trackside TV camera (C: cockpit, TV) the marks behind the car are in view.
  await page.keyboard.press('KeyC');
  await page.keyboard.press('KeyC');
  await waitFor(page, 'the TV camera', (s) => s.camera === 'tv');
  await page.evaluate(() => window.hempster.pause(true));
  const drawn = await waitFrames(page, 8);
  const probe = await page.evaluate(() => window.hempster.probe());
  const shot = await page.locator('#view').screenshot();
  if (process.env.E2E_SHOTS) writeFileSync(`${process.env.E2E_SHOTS}/skid-marks.png`, shot);
  await page.evaluate(() => window.hempster.pause(false));
  const png = decodePng(shot);
  const said = JSON.stringify({ probe, segments: marked.skid_segments, drawn: drawn.skid_triangles });
  assert.ok(drawn.skid_triangles >= 2 * marked.skid_segments, said);
  assert.ok(probe.skid && probe.beside_skid, said);
  // The darkest pixel near each point (a mark a tread wide is a few pixels across from
  // the TV camera): rubber on asphalt, clearly darker than the road beside it.
  const darkest = ([fx, fy]) => {
    let least = Infinity;
    for (let dy = -3; dy <= 3; dy++) {
      for (let dx = -3; dx <= 3; dx++) {
        const [r, g, b] = png.at(fx + dx / png.width, fy + dy / png.height);
        least = Math.min(least, 0.2126 * r + 0.7152 * g + 0.0722 * b);
      }
    }
    return least;
  };
  const [mark, road] = [darkest(probe.skid), darkest(probe.beside_skid)];
  assert.ok(mark < road * 0.6, `mark ${mark.toFixed(1)} vs road ${road.toFixed(1)}: ${said}`);
});
