// A room's lobby in real browsers: a player marks himself ready, the host changes the next
// race (track, laps, autopilots) and the other page loads the new track, chat is text, the
// host removes a player (told so), and one who joins during the race is told he watches,
// picks the car he follows in the standings and watches it from the trackside TV camera.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launch, state, waitFor } from './harness.mjs';

let server;
const browsers = {};

before(async () => {
  server = await startServer();
});

after(async () => {
  for (const b of Object.values(browsers)) await b.close();
  server?.stop();
});

// Each page in a browser of its own (SwiftShader's WebGPU gives a third page of one
// browser no adapter while two others draw).
async function open(name, query) {
  const browser = await launch();
  browsers[name] = browser;
  const page = await browser.newPage({ viewport: { width: 640, height: 480 } });
  page.on('pageerror', (e) => console.log(`${name} page error:`, e.message));
  await page.goto(`${server.url}/?${query}`);
  return page;
}

const lobbyText = (page) => page.textContent('#lobby-players');

test('the lobby: ready, the host changes the race and removes a player, chat is text, a late joiner watches from the TV camera', async () => {
  const ada = await open('ada', 'room=new&track=ring&laps=1&name=Ada&car=p917');
  const { room: code } = await waitFor(ada, 'a room', (s) => s.phase === 'lobby' && s.room);
  const bob = await open('bob', `room=${code}&name=Bob&car=hatch`);
  await waitFor(bob, 'Bob in the lobby', (s) => s.phase === 'lobby' && s.you != null);

  // Ready: Bob's button, seen on Ada's page; only the host has the race's settings.
  assert.equal(await bob.textContent('#lobby-ready'), 'Ready');
  assert.equal(await ada.isVisible('#lobby-ready'), false);
  assert.equal(await bob.isVisible('#lobby-settings'), false);
  assert.equal(await ada.isVisible('#lobby-settings'), true);
  await bob.click('#lobby-ready');
  await ada.waitForFunction(() => document.getElementById('lobby-players').textContent.includes('Bob — hatch, ready'));
  await bob.waitForFunction(() => document.getElementById('lobby-ready').textContent === 'Not ready');

  // The host changes the track, the laps and the autopilots: Bob's page shows it and
  // loads the new track (the lobby says so of each player until they have).
  await ada.locator('#lobby-track-choice option[value="long_road"]').waitFor({ state: 'attached' });
  await ada.selectOption('#lobby-track-choice', 'long_road');
  await waitFor(ada, 'the new track', (s) => s.track === 'long_road');
  await ada.fill('#lobby-laps', '2');
  await ada.dispatchEvent('#lobby-laps', 'change');
  await waitFor(ada, 'the new settings', (s) => s.track === 'long_road' && s.laps === 2);
  await ada.fill('#lobby-bots', '1');
  await ada.dispatchEvent('#lobby-bots', 'change');
  // The long road's grid of four caps the room at four.
  await bob.waitForFunction(() => document.getElementById('lobby-track').textContent
    === 'Track long_road · 2 laps · 3 of 4 players (1 autopilot)');
  assert.match(await lobbyText(bob), /Autopilot 1 \(autopilot\)/);
  const loaded = await waitFor(ada, 'both pages have the long road loaded', (s) => s.players.filter((p) => !p.bot).every((p) => p.loaded), 60000);
  assert.equal(loaded.players.length, 3);
  await ada.waitForFunction(() => !document.getElementById('lobby-players').textContent.includes('loading the track'));

  // Chat: markup typed is shown as the text it is, on both pages.
  const said = '<img src=x onerror="window.pwned=1">hi';
  await bob.fill('#chat-text', said);
  await bob.press('#chat-text', 'Enter');
  for (const p of [ada, bob]) {
    await p.waitForFunction((t) => document.getElementById('chat-lines').textContent.includes(`Bob:${t}`), said);
    assert.equal(await p.evaluate(() => document.querySelectorAll('#chat-lines img').length), 0);
  }
  assert.equal(await bob.inputValue('#chat-text'), '');
  assert.equal(await ada.evaluate(() => window.pwned), undefined);

  // Ada removes Bob: his page says so; her lobby no longer lists him.
  await ada.locator('#lobby-players li', { hasText: 'Bob' }).locator('button', { hasText: 'Remove' }).click();
  await bob.waitForFunction(() => !document.getElementById('error').hidden
    && document.getElementById('error').textContent.includes('The host removed you from the room.'));
  await ada.waitForFunction(() => !document.getElementById('lobby-players').textContent.includes('Bob'));
  await browsers.bob.close();
  delete browsers.bob;

  // The race: Ada and the autopilot. Cy joins during it and is told he watches it.
  await ada.click('#lobby-start');
  await waitFor(ada, 'the countdown', (s) => s.phase === 'countdown' || s.phase === 'racing');
  const cy = await open('cy', `room=${code}&name=Cy&car=p917`);
  await waitFor(cy, 'Cy watching the race', (s) => (s.phase === 'countdown' || s.phase === 'racing') && s.you == null);
  await cy.waitForFunction(() => {
    const notice = document.getElementById('hud-notice');
    return !notice.hidden && notice.textContent === 'A race is running: you watch it, and drive in the next one.';
  });

  // He follows the autopilot by clicking it in the standings: the tower marks it. (Once
  // it leads by a length: a click as the lines swap places lands on the other car.)
  const followed = (s) => s.cars[s.player]?.name;
  const lead = (s) => {
    const [bot, ada] = ['Autopilot 1', 'Ada'].map((n) => s.cars.find((c) => c.name === n));
    return bot && ada && bot.rank === 1 && Math.hypot(bot.position[0] - ada.position[0], bot.position[1] - ada.position[1]) > 30;
  };
  await waitFor(cy, 'the autopilot leading Ada, who stands still', lead, 60000);
  await cy.locator('#standings li', { hasText: 'Autopilot 1' }).click();
  await waitFor(cy, 'Cy following the autopilot', (s) => followed(s) === 'Autopilot 1');
  await cy.waitForFunction(() => document.querySelector('#standings li.followed')?.textContent.includes('Autopilot 1'));
  // The camera key: chase, cockpit, then the TV camera, which stands beside the road
  // (not on the car), and cuts to the next post as the car drives on.
  await cy.keyboard.press('KeyC');
  await cy.keyboard.press('KeyC');
  const off = (s) => {
    const car = s.cars[s.player].position;
    return Math.hypot(s.camera_eye[0] - car[0], s.camera_eye[1] - car[1]);
  };
  await waitFor(cy, 'the TV camera drawn', (s) => s.camera === 'tv' && off(s) > 10);
  const seen = [];
  await waitFor(cy, 'a cut to another post with the car in view', (s) => {
    const d = off(s);
    if (d < 10 || d > 160) throw new Error(`the TV camera is ${d.toFixed(1)} m from the car`);
    const eye = s.camera_eye.map((v) => v.toFixed(1)).join();
    if (!seen.includes(eye)) seen.push(eye);
    return seen.length >= 2;
  }, 120000);
  if (process.env.E2E_SHOTS) await cy.screenshot({ path: `${process.env.E2E_SHOTS}/tv-camera.png` });
});
