// Online play in real browsers: two pages race in one room while a third watches; names
// stay text; the cars are heard; a player who reloads drives on; an unknown room and a
// server that goes away get clear messages.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launch, state, waitFor, waitDrawnTick } from './harness.mjs';


let server;
const pages = {};
const browsers = [];

before(async () => {
  server = await startServer();
});

after(async () => {
  for (const b of browsers) await b.close();
  server?.stop();
});

// Each page in a browser of its own, as each player has: SwiftShader's WebGPU in one
// browser did not give a third page an adapter while two others drew.
async function open(name, query) {
  const browser = await launch();
  browsers.push(browser);
  const page = await browser.newPage({ viewport: { width: 480, height: 270 } });
  page.on('pageerror', (e) => console.log(`${name} page error:`, e.message));
  await page.goto(`${server.url}/?${query}`);
  pages[name] = page;
  return page;
}


test('two pages race in one room and a third watches both cars move', async () => {
  const ada = await open('ada', 'room=new&track=ring&laps=1&name=Ada&car=p917');
  const hosted = await waitFor(ada, 'a room', (s) => s.phase === 'lobby' && s.room);
  const code = hosted.room;
  assert.match(code, /^[A-Z0-9]{5}$/);
  const bob = await open('bob', `room=${code}&name=${encodeURIComponent('<b>Bob</b>')}&car=hatch`);
  // Bob says he is ready with the lobby's button.
  await waitFor(bob, 'Bob in the lobby', (s) => s.phase === 'lobby' && s.you != null);
  await bob.click('#lobby-ready');
  await waitFor(ada, 'Bob in the lobby, ready', (s) => s.players.some((p) => p.name === '<b>Bob</b>' && p.ready));
  // Cy finds the room in the menu's list and watches it by its link.
  const cy = await open('cy', '');
  await cy.fill('#name', 'Cy');
  await cy.locator('#rooms li', { hasText: code }).locator('a', { hasText: 'watch' }).click();
  await cy.waitForURL(/spectate=1/);
  await waitFor(cy, 'the spectator in the room', (s) => s.phase === 'lobby' && s.you === null);
  // A name with markup shows as text: no <b> element in the lobby list.
  assert.ok((await ada.textContent('#lobby-players')).includes('<b>Bob</b>'));
  assert.equal(await ada.evaluate(() => document.querySelectorAll('#lobby-players b').length), 0);
  // Bob chooses another car and colour in the lobby; Ada's lobby shows them, and the race
  // gives him that car.
  assert.equal(await cy.isVisible('#lobby-choice'), false);
  await bob.locator('#lobby-car option[value="p917"]').waitFor({ state: 'attached' });
  await bob.selectOption('#lobby-car', 'p917');
  await bob.fill('#lobby-paint', '#00ff00');
  await bob.dispatchEvent('#lobby-paint', 'change');
  const chosen = await waitFor(ada, 'Bob in his new car and colour', (s) => s.players.some((p) => p.name === '<b>Bob</b>' && p.car === 'p917' && p.paint.join() === '0,255,0'));
  const bobId = chosen.players.find((p) => p.name === '<b>Bob</b>').id;
  await ada.waitForFunction(() => [...document.querySelectorAll('#lobby-players li')]
    .some((li) => li.textContent.includes('<b>Bob</b> — p917') && li.querySelector('.swatch').style.background === 'rgb(0, 255, 0)'));
  // Only the host has the start button.
  assert.equal(await bob.isVisible('#lobby-start'), false);
  await ada.click('#lobby-start');
  for (const p of [ada, bob, cy]) await waitFor(p, 'the countdown', (s) => s.phase === 'countdown' || s.phase === 'racing');
  const starts = Object.fromEntries((await state(cy)).cars.map((c) => [c.id, c.position]));
  // Both cars are 917s now, and Bob's keeps its colour for everyone.
  assert.ok((await state(ada)).players.find((p) => p.id === bobId).paint.join() === '0,255,0');

  // Each player drives once the page shows the race (regression: a key pressed before
  // the page's next frame had hidden the lobby went to Bob's colour field, and his car
  // never moved; a slower page drew that frame later).
  for (const p of [ada, bob]) await p.locator('#hud').waitFor({ state: 'visible' });
  await ada.keyboard.down('ArrowUp');
  await bob.keyboard.down('ArrowUp');
  const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1]);
  const moved = (s) => s.cars.length === 2 && s.cars.every((c) => dist(c.position, starts[c.id]) > 10);
  for (const [name, p] of Object.entries({ ada, bob, cy })) {
    await waitFor(p, `${name} sees both cars 10 m down the road`, (s) => s.phase === 'racing' && moved(s), 40000);
    // A player's own car is predicted ahead of the server's clock (sampled between frames
    // of a page drawing a few frames a second, so look a few times).
    if (name !== 'cy') await waitFor(p, `${name} predicting ahead of the server`, (s) => s.predicted_tick > s.tick, 10000);
  }
  // Everyone ranks the two cars alike, and each player's HUD shows its place and lap clock.
  const ranks = async (p) => Object.fromEntries((await state(p)).cars.map((c) => [c.id, c.rank]));
  const watched = await ranks(cy);
  assert.deepEqual(Object.values(watched).sort(), [1, 2]);
  for (const [name, p] of Object.entries({ ada, bob })) {
    assert.deepEqual(await ranks(p), watched, name);
    const s = await state(p);
    assert.equal(await p.textContent('#position'), `${s.cars[s.player].rank}/2`, name);
    assert.ok(s.lap_time_s > 1, `${name}: lap clock ${s.lap_time_s}`);
    assert.match(await p.textContent('#lap-time'), /^\d+:\d\d\.\d{3}$/, name);
  }
  assert.match(await cy.textContent('#position'), /^[12]\/2 \(watching\)$/);
  // The HUD's clock runs with the race (regression: it was written into a hidden select).
  const seconds = (text) => { const [m, sec] = text.split(':'); return Number(m) * 60 + Number(sec); };
  // What one frame drew: the clock's text and the state it was written from.
  const shown = async () => {
    const { text, s } = await ada.evaluate(() => ({ text: document.getElementById('lap-time').textContent, s: window.hempster.drawn() }));
    const clock = seconds(text);
    assert.ok(Math.abs(clock - s.lap_time_s) < 0.0015, `Ada's clock shows ${text} for ${s.lap_time_s} s`);
    return { clock, tick: s.tick };
  };
  // Two seconds of race time on, it shows what the ticks between the two frames took
  // (the tick is whole, the clock to the millisecond: within a tick and the rounding).
  // Wait on the frames drawn, not the live state: a slow page's last frame can lag it by
  // half a second (regression: the clock test failed when it did).
  const c1 = await shown();
  await waitDrawnTick(ada, c1.tick + 240);
  const c2 = await shown();
  const span = (c2.tick - c1.tick) / 120;
  assert.ok(c2.clock - c1.clock > 1.5 && Math.abs(c2.clock - c1.clock - span) < 1 / 120 + 0.002,
    `Ada's clock ${c1.clock} then ${c2.clock} over ${span} s`);
});

test('online, each player hears their own engine and the other car from where it is; the spectator hears the car it follows', async () => {
  // Regression: online play was silent.
  const { ada, cy } = pages;
  await cy.mouse.click(5, 5);
  // The sound and the cars of one frame: the sound was made from that frame's state.
  const heard = async (p) => p.evaluate(() => ({ audio: window.hempster.audio(), s: window.hempster.drawn() }));
  const firing = (rpm) => Math.max(rpm, 300) / 60 * 3;
  for (const [name, p] of Object.entries({ ada, cy })) {
    const { audio, s } = await heard(p);
    const me = s.cars[s.player];
    assert.ok(audio.running, `${name}: ${JSON.stringify(audio)}`);
    assert.ok(Math.abs(audio.engine_hz - firing(me.rpm)) < 0.2 * firing(me.rpm) + 5, `${name}: ${audio.engine_hz} Hz at ${me.rpm} rpm`);
    // The other car is one voice, placed where it is.
    const other = s.cars.find((c) => c.id !== me.id);
    const voice = audio.voices.find((v) => v.id === other.id);
    assert.ok(voice, `${name} hears car ${other.id}: ${JSON.stringify(audio.voices)}`);
    const d = Math.hypot(other.position[0] - me.position[0], other.position[1] - me.position[1], other.position[2] - me.position[2]);
    // The same frame: the distance as the sound reports it, to a decimetre.
    assert.ok(Math.abs(voice.distance_m - d) < 0.06, `${name}: voice at ${voice.distance_m} m, car at ${d.toFixed(1)} m`);
  }
});

test('an online page whose GPU device is lost draws again and keeps racing', async () => {
  const bob = pages.bob;
  const before = await state(bob);
  await bob.evaluate(() => window.hempster.loseDevice());
  const after = await waitFor(bob, 'a new renderer', (s) => s.gpu_recoveries === 1, 20000);
  assert.equal(after.phase, 'racing');
  assert.ok(after.tick > before.tick, 'the race went on');
  await waitFor(bob, 'predicting again', (s) => s.predicted_tick > s.tick, 10000);
});

test('a player who reloads mid-race drives on in the same car', async () => {
  // Regression: a reload put the player in the lobby as a new member ("Ready is not
  // allowed while Racing") while the old car was parked and renamed "Car 1".
  const { ada, bob } = pages;
  await bob.keyboard.up('ArrowUp');
  const before = await state(bob);
  assert.equal(before.phase, 'racing');
  // The page keeps its room in the address: a reload joins it, not a new one.
  assert.match(bob.url(), new RegExp(`room=${before.room}`));
  await bob.reload();
  const back = await waitFor(bob, 'racing again, predicting', (s) => s.phase === 'racing' && s.predicted_tick > s.tick, 60000);
  assert.equal(back.you, before.you);
  assert.equal(back.message, null);
  assert.equal(await bob.isVisible('#lobby'), false);
  // Taken back where the server has the car, not on the grid, and it drives on.
  const mine = (s) => s.cars.find((c) => c.id === s.you);
  const from = mine(back).position;
  await bob.keyboard.down('ArrowUp');
  const on = await waitFor(bob, 'driving on', (s) => Math.hypot(mine(s).position[0] - from[0], mine(s).position[1] - from[1]) > 5, 60000);
  await bob.keyboard.up('ArrowUp');
  assert.equal(mine(on).name, '<b>Bob</b>');
  // Ada still races against Bob: the same car, his name.
  const seen = await state(ada);
  assert.ok(seen.cars.some((c) => c.id === before.you && c.name === '<b>Bob</b>'), JSON.stringify(seen.cars));
});

test('a dropped connection comes back on its own, says so, and drives the same car', async () => {
  const { ada, bob } = pages;
  const before = await state(bob);
  await bob.evaluate(() => window.hempster.dropSocket());
  // Seen while it happens (the first try waits half a second).
  await bob.waitForSelector('#net-status:not([hidden])', { timeout: 20000 });
  assert.match(await bob.textContent('#net-status'), /Connection lost: reconnecting \(try 1 of \d\)/);
  const back = await waitFor(bob, 'racing again, predicting', (s) => !s.reconnecting && s.phase === 'racing' && s.predicted_tick > s.tick && s.tick > before.tick, 60000);
  assert.equal(back.you, before.you);
  await bob.waitForSelector('#net-status', { state: 'hidden' });
  const mine = (s) => s.cars.find((c) => c.id === s.you);
  const from = mine(back).position;
  await bob.keyboard.down('ArrowUp');
  await waitFor(bob, 'driving on', (s) => Math.hypot(mine(s).position[0] - from[0], mine(s).position[1] - from[1]) > 5, 60000);
  await bob.keyboard.up('ArrowUp');
  assert.ok((await state(ada)).cars.some((c) => c.id === before.you && c.name === '<b>Bob</b>'));
});

test('an unknown room code is a clear message', async () => {
  const dee = await open('dee', 'room=ZZZZZ&name=Dee');
  await dee.waitForSelector('#error:not([hidden])', { timeout: 20000 });
  assert.match(await dee.textContent('#error-text'), /no room with that code/i);
});

test('the server going away mid-race says so and offers the menu', async () => {
  const ada = pages.ada;
  server.stop();
  // First the page tries again, and says so; then it gives up.
  await ada.waitForSelector('#net-status:not([hidden])', { timeout: 20000 });
  assert.match(await ada.textContent('#net-status'), /reconnecting \(try \d of \d\)/);
  await ada.waitForSelector('#error:not([hidden])', { timeout: 60000 });
  assert.match(await ada.textContent('#error-text'), /server went away|closed the connection/i);
  assert.ok(await ada.isVisible('#back'));
});
