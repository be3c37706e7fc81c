// The page: the menu and its settings (display, keys, gamepad), loading, the HUD, results
// and banners, keyboard and gamepad input, sound, and the loops that drive the two WASM
// clients: a local race (`Client`, web-client/src/client.rs) and an online one
// (`OnlineClient`, web-client/src/online_client.rs) with its WebSocket, which reconnects on
// its own and keeps the tab's session. `window.hempster` is the automation API: `ready` (a
// Promise, resolved on the first frame drawn), `state()`, `drawn()` (the state of the last
// frame drawn), `input` (what the client is sending), `audio()`, and the picture tests'
// handles.
import init, { Client, OnlineClient, load_track } from './pkg/web_client.js';
import { Sound } from './audio.js';
import { DEFAULT_PAD, PAD_LABELS, describe, learn, loadPad, savePad, snapshot, value } from './pad.js';

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
// Display settings (the menu's, kept in localStorage): the graphics API, shadows, and the
// resolution as a fraction of the window's pixels.
const DEFAULT_DISPLAY = { gpu: 'auto', shadows: true, scale: 1 };
const display = (() => {
  try {
    const d = { ...DEFAULT_DISPLAY, ...JSON.parse(localStorage.getItem('hempster.display') || '{}') };
    return {
      gpu: ['auto', 'webgpu', 'webgl2'].includes(d.gpu) ? d.gpu : 'auto',
      shadows: d.shadows !== false,
      scale: [1, 0.75, 0.5].includes(d.scale) ? d.scale : 1,
    };
  } catch { return { ...DEFAULT_DISPLAY }; }
})();
// `gpu=webgl2` draws with WebGL2 even where WebGPU is there (`auto`: WebGPU if it gives an adapter).
const gpu = params.get('gpu') || display.gpu;
// `time=HH:MM`, local solar time: where the sun stands (16:00 when left out).
const timeOfDay = (() => {
  const m = /^(\d{1,2}):(\d{2})$/.exec(params.get('time') || '');
  return m ? Math.min(24, Number(m[1]) + Number(m[2]) / 60) : 16;
})();
let client = null;
let online = false;
let dropSocket = null;
let resolveReady, rejectReady;
// When each stage of loading finished, ms since the page started (`ready` gives them).
const phases = {};
const mark = (name) => { phases[name] = Math.round(performance.now()); };
const ready = new Promise((ok, fail) => { resolveReady = ok; rejectReady = fail; });
ready.catch(() => {});

const input = { steering: 0, throttle: 0, brake: 0, handbrake: 0, shift: 0 };
let drawn = null;
const sound = new Sound();
addEventListener('keydown', () => sound.start());
addEventListener('pointerdown', () => sound.start());
window.hempster = {
  ready,
  input,
  state() {
    if (!client) return { mode: 'menu', tick: 0, room: null, cars: [], fps: 0 };
    if (online) return JSON.parse(client.state(performance.now()));
    const s = JSON.parse(client.state());
    s.room = null;
    return s;
  },
  // For tests: hold the simulation, switch shadows, and where things are on the canvas.
  // (pause and probe: the local game only.)
  pause: (on) => client?.pause?.(on),
  shadows: (on) => client?.set_shadows(on),
  sun: (x, y, z) => client?.set_sun(x, y, z),
  probe: () => (client?.probe ? JSON.parse(client.probe()) : null),
  audio: () => sound.state(),
  // The state the last frame drew: the HUD's text and the sound were made from it, so a
  // test compares them with this, not with `state()` (a later moment).
  drawn: () => drawn,
  loseDevice: () => client?.lose_device(),
  // Online: drops the socket as a network would (for tests of the reconnection).
  dropSocket: () => dropSocket?.(),
};

function show(id) {
  for (const p of ['menu', 'loading', 'error', 'lobby', 'results']) $(p).hidden = p !== id;
}

function fail(message) {
  $('error-text').textContent = message;
  show('error');
  $('hud').hidden = true;
  rejectReady(new Error(message));
}

// Keys: action -> key codes; the settings remap them (kept in localStorage).
const DEFAULT_KEYS = {
  throttle: ['ArrowUp', 'KeyW'], brake: ['ArrowDown', 'KeyS'],
  left: ['ArrowLeft', 'KeyA'], right: ['ArrowRight', 'KeyD'],
  handbrake: ['Space'], down: ['KeyQ'], up: ['KeyE'], camera: ['KeyC'], menu: ['Escape'],
  autopilot: ['KeyP'],
  // The free camera: I / K ahead and back, J / L turn, U / O down and up.
  flyAhead: ['KeyI'], flyBack: ['KeyK'], flyLeft: ['KeyJ'], flyRight: ['KeyL'], flyUp: ['KeyO'], flyDown: ['KeyU'],
};
const keys = structuredClone(DEFAULT_KEYS);
try {
  const saved = JSON.parse(localStorage.getItem('hempster.keys') || '{}');
  for (const [action, codes] of Object.entries(saved)) {
    if (action in keys && Array.isArray(codes) && codes.every((c) => typeof c === 'string')) keys[action] = codes;
  }
} catch { /* unreadable settings: the defaults */ }

const LABELS = {
  throttle: 'Throttle', brake: 'Brake', left: 'Steer left', right: 'Steer right', handbrake: 'Handbrake',
  down: 'Gear down', up: 'Gear up', camera: 'Camera', autopilot: 'Autopilot drives (local game)', flyAhead: 'Free camera ahead', flyBack: 'Free camera back',
  flyLeft: 'Free camera left', flyRight: 'Free camera right', flyUp: 'Free camera up', flyDown: 'Free camera down',
};
// The pads' mapping (kept in localStorage), each pad's gear buttons as last seen, and the
// action being learnt (with every control's reading when it started).
const padMap = loadPad();
const padGears = new Map();
let learning = null;
const gamepads = () => [...(navigator.getGamepads ? navigator.getGamepads() : [])].filter((p) => p && p.connected);
function showPad() {
  const rows = Object.entries(PAD_LABELS).map(([action, label]) => {
    const b = document.createElement('button');
    b.id = `pad-${action}`;
    b.textContent = learning?.action === action ? `${label}: move it now…` : `${label}: ${describe(padMap[action])}`;
    b.onclick = () => {
      learning = { action, rest: snapshot(gamepads()) };
      showPad();
      const watch = () => {
        if (!learning || learning.action !== action) return;
        const found = learn(action, learning.rest, gamepads());
        if (found) {
          padMap[action] = found;
          savePad(padMap);
          learning = null;
          showPad();
        } else {
          requestAnimationFrame(watch);
        }
      };
      requestAnimationFrame(watch);
    };
    return b;
  });
  $('pad-bindings').replaceChildren(...rows);
}

addEventListener('keydown', (e) => {
  if (learning && e.code === 'Escape') { learning = null; showPad(); }
});

let remapping = null;
function showBindings() {
  const rows = Object.entries(LABELS).map(([action, label]) => {
    const b = document.createElement('button');
    b.id = `bind-${action}`;
    b.textContent = remapping === action ? `${label}: press a key…` : `${label}: ${keys[action].join(', ')}`;
    b.onclick = () => { remapping = action; showBindings(); };
    return b;
  });
  $('bindings').replaceChildren(...rows);
}
addEventListener('keydown', (e) => {
  if (!remapping) return;
  e.preventDefault();
  e.stopImmediatePropagation();
  if (e.code !== 'Escape') {
    keys[remapping] = [e.code];
    localStorage.setItem('hempster.keys', JSON.stringify(keys));
  }
  remapping = null;
  showBindings();
}, true);
const held = new Set();
addEventListener('keydown', (e) => {
  if (!client) return;
  held.add(e.code);
  if (keys.up.includes(e.code) && !e.repeat) input.shift = 1;
  if (keys.down.includes(e.code) && !e.repeat) input.shift = -1;
  if (keys.camera.includes(e.code) && !e.repeat) client.cycle_camera();
  if (keys.autopilot.includes(e.code) && !e.repeat && client.set_autopilot) {
    client.set_autopilot(!JSON.parse(client.state()).autopilot);
  }
  if (keys.menu.includes(e.code)) location.search = '';
  if (Object.values(keys).flat().includes(e.code)) e.preventDefault();
});
addEventListener('keyup', (e) => held.delete(e.code));
const pressed = (action) => keys[action].some((k) => held.has(k));

// Keyboard steering moves towards full lock at 2.5/s and back faster, like a hand on a
// wheel; a gamepad's axis is taken as it is.
function flyCamera(dt) {
  const speed = 20 * dt;
  const ahead = (pressed('flyAhead') ? speed : 0) - (pressed('flyBack') ? speed : 0);
  const up = (pressed('flyUp') ? speed : 0) - (pressed('flyDown') ? speed : 0);
  const yaw = ((pressed('flyLeft') ? 1 : 0) - (pressed('flyRight') ? 1 : 0)) * 1.2 * dt;
  if (ahead || up || yaw) client.fly(ahead, 0, up, yaw, 0);
}

function readInput(dt) {
  flyCamera(dt);
  const want = (pressed('left') ? 1 : 0) - (pressed('right') ? 1 : 0);
  const rate = want === 0 ? 5 : 2.5;
  input.steering += Math.max(-rate * dt, Math.min(rate * dt, want - input.steering));
  input.throttle = pressed('throttle') ? 1 : 0;
  input.brake = pressed('brake') ? 1 : 0;
  input.handbrake = pressed('handbrake') ? 1 : 0;
  for (const pad of gamepads()) {
    const steer = value(pad, padMap.steer);
    if (steer !== 0) input.steering = steer;
    input.throttle = Math.max(input.throttle, value(pad, padMap.throttle));
    input.brake = Math.max(input.brake, value(pad, padMap.brake));
    if (value(pad, padMap.handbrake) > 0.5) input.handbrake = 1;
    // Gears on the press, not while held.
    const was = padGears.get(pad.index) || {};
    const now = { up: value(pad, padMap.up) > 0.5, down: value(pad, padMap.down) > 0.5 };
    if (now.up && !was.up) input.shift = 1;
    if (now.down && !was.down) input.shift = -1;
    padGears.set(pad.index, now);
  }
}

const clock = (s) => {
  if (s == null) return '-';
  const m = Math.floor(s / 60);
  return `${m}:${(s - m * 60).toFixed(3).padStart(6, '0')}`;
};

// A banner shows while `text` is set.
function banner(id, text) {
  $(id).hidden = !text;
  if (text && $(id).textContent !== text) $(id).textContent = text;
}

function hud(s) {
  const me = s.cars[s.player];
  $('speed').textContent = Math.round(me.speed_kmh);
  $('rpm').textContent = Math.round(me.rpm / 10) * 10;
  $('gear').textContent = me.gear === 0 ? 'N' : me.gear < 0 ? 'R' : me.gear;
  $('lap').textContent = `${Math.min(me.lap + 1, s.laps)}/${s.laps}`;
  $('position').textContent = `${me.rank}/${s.cars.length}${s.autopilot ? ' · autopilot' : ''}`;
  $('lap-time').textContent = clock(s.phase === 'countdown' ? 0 : s.lap_time_s);
  $('best-lap').textContent = clock(s.best_lap_s);
  $('countdown').textContent = s.phase === 'countdown' ? Math.ceil(s.countdown_s) : '';
  $('wrong-way').hidden = !s.wrong_way;
}

// The results panel, local and online alike: one line a car, with the name it raced under.
function showResults(results, note, buttons) {
  sound.hush(true);
  show('results');
  $('hud').hidden = true;
  $('results-note').textContent = note;
  for (const [id, onclick] of Object.entries({ 'results-again': null, 'results-back': null, ...buttons })) {
    $(id).hidden = !onclick;
    $(id).onclick = onclick;
  }
  $('results-menu').onclick = () => { location.search = ''; };
  $('results-list').replaceChildren(...results.map((r) => Object.assign(document.createElement('li'),
    { textContent: `${r.name}: ${r.finished ? clock(r.total_s) : `${r.laps} laps, not finished`}${r.best_lap_s ? `, best ${clock(r.best_lap_s)}` : ''}` })));
}

// Sound for the followed car `me` (its `throttle` as given or guessed) and every other car
// of `s` heard from it, by distance and direction.
function listen(s, me, throttle) {
  sound.hush(false);
  sound.update(me.rpm, throttle, me.slip ?? 0, me.impact ?? 0);
  sound.others({ position: me.position, heading: me.heading ?? 0 }, s.cars.filter((c) => c !== me));
}

async function fetchWithProgress(url, label) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: ${response.status} ${response.statusText}`);
  const total = Number(response.headers.get('content-length')) || 0;
  const reader = response.body.getReader();
  const parts = [];
  let got = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    parts.push(value);
    got += value.length;
    $('loading-text').textContent = `${label}: ${(got / 1e6).toFixed(1)} MB`;
    if (total) $('loading-bar').value = got / total;
  }
  const bytes = new Uint8Array(got);
  let at = 0;
  for (const p of parts) { bytes.set(p, at); at += p.length; }
  return bytes;
}

// The canvas's pixels: the window's (up to twice its CSS size on dense screens) times the
// resolution setting. True when they changed.
function sizeCanvas(canvas) {
  const scale = Math.min(devicePixelRatio || 1, 2) * display.scale;
  const w = Math.max(1, Math.floor(canvas.clientWidth * scale));
  const h = Math.max(1, Math.floor(canvas.clientHeight * scale));
  if (w === canvas.width && h === canvas.height) return false;
  canvas.width = w;
  canvas.height = h;
  return true;
}

async function startLocal({ track, car, ai, laps, autopilot }) {
  show('loading');
  $('loading-text').textContent = 'Loading the simulation…';
  // The module and the track download at once.
  const [, glb] = await Promise.all([
    init({ module_or_path: new URL('./pkg/web_client_bg.wasm', import.meta.url) }).then(() => mark('module')),
    fetchWithProgress(`/tracks/${encodeURIComponent(track)}.glb`, `Track ${track}`).then((b) => { mark('track_fetched'); return b; }),
  ]);
  const loaded = await load_track(track, glb);
  mark('track_read');
  $('loading-text').textContent = 'Starting the GPU…';
  const canvas = $('view');
  sizeCanvas(canvas);
  client = await Client.local(canvas, gpu, loaded, car, ai, laps);
  mark('client');
  client.set_time_of_day(timeOfDay);
  client.set_shadows(display.shadows);
  if (autopilot) client.set_autopilot(true);
  show(null);
  $('hud').hidden = false;
  let last = performance.now();
  let first = true;
  const frame = (now) => {
    try {
      const dt = Math.min((now - last) / 1000, 0.25);
      last = now;
      readInput(dt);
      client.set_input(input.steering, input.throttle, input.brake, input.handbrake, input.shift);
      input.shift = 0;
      // The one in the page: the display swaps in a fresh canvas to fall back to WebGL2.
      const view = $('view');
      if (sizeCanvas(view)) client.resize(view.width, view.height);
      client.frame(now);
      const s = JSON.parse(client.state());
      drawn = s;
      hud(s);
      banner('gpu-status', s.gpu_message);
      // A field cut to the track's grid is said at the start.
      banner('hud-notice', s.notice && (s.phase === 'countdown' || (s.lap === 0 && s.lap_time_s < 10)) ? s.notice : '');
      if (s.phase === 'over') {
        // The race holds still behind its results, and is quiet.
        if ($('results').hidden) showResults(s.results, 'The race is over.', { 'results-again': () => location.reload() });
      } else {
        listen(s, s.cars[s.player], s.autopilot ? 0.5 : input.throttle);
      }
      if (first) { first = false; mark('first_frame'); resolveReady({ backend: s.gpu, firstFrameMs: phases.first_frame, phases }); }
    } catch (e) {
      fail(String(e.message || e));
      return;
    }
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
}

// This tab's session with the server (sessionStorage: a reload keeps it, another tab has
// its own): the token and the room it was for, so a reload takes the same car back.
const SESSION = 'hempster.session';
// A dropped socket is opened again after 0.5 s, 1 s, 2 s, 4 s, then every 5 s, this many
// times before the page gives up.
const RECONNECT_TRIES = 6;
const reconnectDelay = (k) => Math.min(5000, 500 * 2 ** k);

// An online game: the socket's frames go to the WASM client and its frames back.
async function startOnline({ name, car, kind, arg, laps }) {
  show('loading');
  $('loading-text').textContent = 'Loading the simulation…';
  await init({ module_or_path: new URL('./pkg/web_client_bg.wasm', import.meta.url) });
  $('loading-text').textContent = 'Starting the GPU…';
  const canvas = $('view');
  sizeCanvas(canvas);
  let saved = null;
  try { saved = JSON.parse(sessionStorage.getItem(SESSION) || 'null'); } catch { /* none */ }
  const token = kind !== 'create' && saved?.room === arg ? String(saved.token || '') : '';
  client = await OnlineClient.connect(canvas, gpu, name, car, kind, arg, laps, token);
  client.set_time_of_day(timeOfDay);
  client.set_shadows(display.shadows);
  online = true;
  let ws = null;
  let tries = 0;
  let gone = false;
  const flush = () => {
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    for (const frame of client.take_outgoing()) ws.send(frame);
  };
  const open = () => {
    ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`);
    ws.binaryType = 'arraybuffer';
    ws.onopen = () => {
      if (tries > 0) client.reconnected();
      tries = 0;
      banner('net-status', '');
      flush();
    };
    ws.onmessage = (e) => { client.receive(new Uint8Array(e.data), performance.now()); flush(); };
    ws.onclose = (e) => {
      if (gone) return;
      // A close with a reason is the server's word (a refusal, too slow a client): final.
      if (e.reason || tries >= RECONNECT_TRIES) {
        gone = true;
        client.closed(e.reason || '');
        banner('net-status', '');
        fail(e.reason ? `The server closed the connection: ${e.reason}` : 'The server went away.');
        return;
      }
      client.disconnected();
      tries += 1;
      banner('net-status', `Connection lost: reconnecting (try ${tries} of ${RECONNECT_TRIES})…`);
      setTimeout(open, reconnectDelay(tries - 1));
    };
  };
  open();
  dropSocket = () => ws?.close();
  $('lobby-start').onclick = () => { client.start(); flush(); };
  let loadingTrack = false;
  let last = performance.now();
  let first = true;
  let shownPhase = '';
  const frame = async (now) => {
    if (gone) return;
    try {
      const dt = Math.min((now - last) / 1000, 0.25);
      last = now;
      const want = client.wanted_track();
      if (want && !loadingTrack) {
        loadingTrack = true;
        const glb = await fetchWithProgress(`/tracks/${encodeURIComponent(want)}.glb`, `Track ${want}`);
        client.set_track(await load_track(want, glb));
      }
      readInput(dt);
      client.set_input(input.steering, input.throttle, input.brake, input.handbrake, input.shift);
      input.shift = 0;
      // The one in the page: the display swaps in a fresh canvas to fall back to WebGL2.
      const view = $('view');
      if (sizeCanvas(view)) client.resize(view.width, view.height);
      client.frame(now);
      flush();
      const s = JSON.parse(client.state(now));
      drawn = s;
      banner('gpu-status', s.gpu_message);
      remember(kind);
      onlineUi(s, shownPhase);
      shownPhase = s.phase;
      if (first && s.phase !== 'connecting') { first = false; mark('first_frame'); resolveReady({ backend: s.gpu, firstFrameMs: phases.first_frame, phases }); }
      if (s.phase === 'refused') { gone = true; fail(s.message || 'Refused.'); ws.close(); return; }
    } catch (e) {
      fail(String(e.message || e));
      return;
    }
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
}

// Once in a room: its code goes into the address (a reload joins it, not a new one) and
// the session into this tab's storage.
function remember(kind) {
  const room = client.room();
  const token = client.session();
  if (!room || !token) return;
  const q = new URLSearchParams(location.search);
  if (q.get('room') !== room) {
    q.set('room', room);
    q.delete('track');
    q.delete('laps');
    history.replaceState(null, '', `?${q}`);
  }
  const saved = JSON.stringify({ token, room, spectate: kind === 'spectate' });
  if (sessionStorage.getItem(SESSION) !== saved) sessionStorage.setItem(SESSION, saved);
}

// Results stay up (the room is already back in its lobby) until dismissed.
let resultsDismissed = false;
function onlineUi(s, before) {
  if (s.phase === 'countdown') resultsDismissed = false;
  if (s.results.length && !resultsDismissed && (s.phase === 'lobby' || s.phase === 'results')) {
    if ($('results').hidden) {
      showResults(s.results, 'The room is back in its lobby for the next race.',
        { 'results-back': () => { resultsDismissed = true; } });
    }
    return;
  }
  if (s.phase === 'lobby') {
    sound.hush(true);
    show('lobby');
    $('hud').hidden = true;
    $('lobby-code').textContent = s.room || '';
    $('lobby-track').textContent = `Track ${s.track || ''}`;
    const list = $('lobby-players');
    const items = s.players.map((p) => `${p.name}${p.host ? ' (host)' : ''}${p.bot ? ' (autopilot)' : ''} — ${p.car}${p.ready || p.host ? ', ready' : ''}`);
    if (list.dataset.items !== JSON.stringify(items)) {
      list.dataset.items = JSON.stringify(items);
      list.replaceChildren(...items.map((t) => Object.assign(document.createElement('li'), { textContent: t })));
    }
    $('lobby-start').hidden = !s.host;
    $('lobby-message').textContent = s.message || (s.host ? 'Start when everyone is ready.' : 'Waiting for the host to start.');
  } else if (s.phase === 'countdown' || s.phase === 'racing') {
    show(null);
    $('hud').hidden = false;
    // The followed car: this player's, or a spectator's first.
    if (s.player != null) {
      hud(s);
      listen(s, s.cars[s.player], s.you == null ? 0.5 : input.throttle);
    }
    if (s.you == null) $('position').textContent = `${$('position').textContent} (watching)`;
  }
}

async function menu() {
  show('menu');
  showBindings();
  showPad();
  $('pad-reset').onclick = () => {
    Object.assign(padMap, structuredClone(DEFAULT_PAD));
    localStorage.removeItem('hempster.pad');
    learning = null;
    showPad();
  };
  $('keys-reset').onclick = () => {
    Object.assign(keys, structuredClone(DEFAULT_KEYS));
    localStorage.removeItem('hempster.keys');
    showBindings();
  };
  $('display-gpu').value = display.gpu;
  $('display-shadows').checked = display.shadows;
  $('display-scale').value = String(display.scale);
  const saveDisplay = () => {
    display.gpu = $('display-gpu').value;
    display.shadows = $('display-shadows').checked;
    display.scale = Number($('display-scale').value);
    localStorage.setItem('hempster.display', JSON.stringify(display));
  };
  for (const id of ['display-gpu', 'display-shadows', 'display-scale']) $(id).onchange = saveDisplay;
  // Other Hempster servers on this network (mDNS), each a link to its own page.
  fetch('/api/servers').then((r) => r.json()).then((servers) => {
    const items = servers.flatMap((srv) => {
      const url = (srv.urls || []).find((u) => /^https?:\/\//.test(u));
      if (!url) return [];
      const a = Object.assign(document.createElement('a'), { href: url, textContent: srv.name });
      const li = document.createElement('li');
      li.append(a, ` (${url})`);
      return [li];
    });
    $('servers').replaceChildren(...(items.length ? items
      : [Object.assign(document.createElement('li'), { textContent: 'none found' })]));
  }).catch(() => {});
  try {
    const [tracks, cars, rooms] = await Promise.all(
      ['/api/tracks', '/api/cars', '/api/rooms'].map((u) => fetch(u).then((r) => r.json())));
    for (const t of tracks) $('track').append(new Option(`${t.name} (${(t.length_m / 1000).toFixed(1)} km)`, t.name));
    // The circuit first; the opponents' field holds what the chosen track's grid takes
    // (one slot is the player's).
    if (tracks.some((t) => t.name === 'ring')) $('track').value = 'ring';
    const fit = () => {
      const slots = tracks.find((t) => t.name === $('track').value)?.grid_slots ?? 16;
      const most = Math.max(0, Math.min(15, slots - 1));
      $('ai').max = String(most);
      if (Number($('ai').value) > most) $('ai').value = String(most);
    };
    $('track').onchange = fit;
    fit();
    for (const c of cars) $('car').append(new Option(c.name, c.name));
    for (const r of rooms) {
      const li = document.createElement('li');
      // Names and codes are text, never markup.
      li.textContent = `${r.code}: ${r.track}, ${r.players}/${r.max_players} players${r.racing ? ', racing' : ''}`;
      $('rooms').append(li);
    }
    if (!rooms.length) $('rooms').append(Object.assign(document.createElement('li'), { textContent: 'none' }));
  } catch (e) {
    fail(`The server did not answer: ${e.message || e}`);
  }
}

$('start-local').addEventListener('click', () => {
  const q = new URLSearchParams({ play: 'local', track: $('track').value, car: $('car').value,
    ai: $('ai').value, laps: $('laps').value, time: $('time-of-day').value });
  location.search = q.toString();
});
$('back').addEventListener('click', () => { location.search = ''; });
const go = (extra) => {
  const q = new URLSearchParams({ name: $('name').value || 'Driver', car: $('car').value || 'p917',
    time: $('time-of-day').value, ...extra });
  location.search = q.toString();
};
$('host').addEventListener('click', () => go({ room: 'new', track: $('track').value, laps: $('laps').value }));
$('join').addEventListener('click', () => go({ room: $('code').value.trim().toUpperCase() }));
$('spectate').addEventListener('click', () => go({ room: $('code').value.trim().toUpperCase(), spectate: '1' }));

if (params.get('play') === 'local') {
  // Every parameter left out takes a default: `/?play=local` alone starts a race.
  const number = (name, fallback, lo, hi) => {
    const v = Number.parseInt(params.get(name) ?? '', 10);
    return Number.isFinite(v) ? Math.max(lo, Math.min(hi, v)) : fallback;
  };
  startLocal({
    track: params.get('track') || 'ring',
    car: params.get('car') || 'p917',
    ai: number('ai', 5, 0, 15),
    laps: number('laps', 3, 1, 50),
    autopilot: params.get('autopilot') === '1',
  }).catch((e) => fail(String(e.message || e)));
} else if (params.get('room')) {
  // `?room=CODE&name=NAME&car=CAR` joins, `?room=new&track=T&laps=L` hosts, and
  // `?room=CODE&spectate=1` watches.
  const room = params.get('room');
  const kind = room === 'new' ? 'create' : params.get('spectate') ? 'spectate' : 'join';
  startOnline({
    name: (params.get('name') || 'Driver').slice(0, 24),
    car: params.get('car') || 'p917',
    kind,
    arg: kind === 'create' ? (params.get('track') || 'ring') : room,
    laps: Math.max(1, Math.min(50, Number.parseInt(params.get('laps') || '3', 10) || 3)),
  }).catch((e) => fail(String(e.message || e)));
} else {
  menu();
}
