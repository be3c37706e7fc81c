// The page's entry: it routes the address to the menu, a local race, an online room, a
// replay or a run of an experiment (`study.js`),
// starts the WASM `Page` (web-client/src/page/mod.rs) over that game, and runs it in the
// one loop (`play.js`). The parts: `ui.js` (panels, HUD, lobby, results), `settings.js`
// (display, keys, gamepad), `controls.js` (keyboard and pad to the controls), `net.js`
// (the socket, which reconnects on its own), `menu.js`, `audio.js`, `pad.js`.
//
// `window.hempster` is the automation API: `ready` (a Promise, resolved on the first frame
// drawn), `state()`, `drawn()` (the state of the last frame drawn), `input` (what the page
// is sending), `audio()`, `telemetry()` (what the telemetry panel plots) and
// `toggleTelemetry()`, and the picture tests' handles (`pause`, `hold` and `step`, ...).
import init, { Page, load_car_model, load_track, replay_track, limits as rustLimits } from './pkg/web_client.js';
import { Sound } from './audio.js';
import { $, clock, fetchWithProgress, minimapFor, saveFile, show } from './ui.js';
import { applyDriving, applyGame, display, gpu, paint, sizeCanvas, timeOfDay } from './settings.js';
import { input, listenKeys } from './controls.js';
import { listenTouch } from './touch.js';
import { connect } from './net.js';
import { run } from './play.js';
import { menu } from './menu.js';
import { showMarkers, showTimeline, timeline } from './replay.js';
import { Telemetry } from './telemetry.js';
import { fetchExperiment, instructions, listenAnswers, studyHud, submitRun } from './study.js';

const params = new URLSearchParams(location.search);
let page = null;
let mode = 'menu';
let socket = null;
let drawn = null;
// The loop's handles (`play.js`), once a game runs.
let loop = null;
// The telemetry panel over the game being played.
let tm = null;
let tickHz = 120;
let resolveReady, rejectReady;
// When each stage of loading finished, ms since the page started (`ready` gives them).
const phases = {};
const mark = (name) => { phases[name] = Math.round(performance.now()); };
const ready = new Promise((ok, fail) => { resolveReady = ok; rejectReady = fail; });
ready.catch(() => {});
// The cars' models (`/cars/NAME.glb`), fetched beside the module and kept in it once it
// runs: every game draws its cars from them. A model that does not come is said on the
// console, and its cars are drawn as boxes.
const carModels = fetch('/api/cars')
  .then((r) => (r.ok ? r.json() : []))
  .then((cars) => Promise.all([...new Set(cars.map((c) => c.model).filter(Boolean))].map((name) =>
    fetch(`/cars/${encodeURIComponent(name)}.glb`)
      .then((r) => (r.ok ? r.arrayBuffer() : Promise.reject(new Error(`HTTP ${r.status}`))))
      .then((b) => [name, new Uint8Array(b)])
      .catch((e) => { console.warn(`car model ${name}: ${e.message || e}`); return null; }))))
  .catch(() => []);
const wasm = init({ module_or_path: new URL('./pkg/web_client_bg.wasm', import.meta.url) }).then(async () => {
  mark('module');
  const limits = JSON.parse(rustLimits());
  tickHz = limits.tick_hz;
  for (const [name, bytes] of (await carModels).filter(Boolean)) {
    try { load_car_model(name, bytes); } catch (e) { console.warn(`car model ${name}: ${e.message || e}`); }
  }
  mark('car_models');
  return limits;
});

const sound = new Sound();
addEventListener('keydown', () => sound.start());
addEventListener('pointerdown', () => sound.start());
const now = () => performance.now();
window.hempster = {
  ready,
  input,
  state() {
    return page ? JSON.parse(page.state(now())) : { mode: 'menu', tick: 0, room: null, cars: [], fps: 0 };
  },
  // The state the last frame drew: the HUD's text and the sound were made from it, so a
  // test compares them with this, not with `state()` (a later moment).
  drawn: () => drawn,
  // For tests: hold the simulation, switch shadows, and where things are on the canvas.
  // (pause and probe: the local game only.)
  pause: (on) => mode === 'local' && page.pause(on),
  // A run of an experiment: its measures so far, as the server works them out.
  studyResults: () => (mode === 'study' ? JSON.parse(page.study_results()) : null),
  shadows: (on) => page?.set_shadows(on),
  scenery: (on) => page?.set_scenery(on),
  // For tests of the picture's timing: hold the loop (no frame is drawn), and draw `n`
  // frames now; `step` resolves when they are drawn.
  hold: (on) => loop?.hold(on),
  step: (n) => loop?.step(n),
  sun: (x, y, z) => page?.set_sun(x, y, z),
  probe: () => (mode === 'local' ? JSON.parse(page.probe()) : null),
  audio: () => sound.state(),
  // What the telemetry panel plots: per channel its name, unit, samples held and latest
  // value (null before a game); and the panel opened or closed as the key T does.
  telemetry: () => tm?.describe() ?? null,
  toggleTelemetry: (on) => tm?.toggle(on),
  loseDevice: () => page?.lose_device(),
  // Online: drops the socket as a network would (for tests of the reconnection).
  dropSocket: () => socket?.drop(),
};
listenKeys(() => page, {
  autopilot: () => { if (mode === 'local') page.set_autopilot(!JSON.parse(page.state(now())).autopilot); },
  telemetry: () => tm?.toggle(),
  mark: () => { if (mode === 'online') openMark(); },
  // Esc: a local race pauses (and goes on again), anything else goes back to the menu.
  menu: () => {
    if (mode !== 'local') { location.search = ''; return; }
    const s = JSON.parse(page.state(now()));
    if (s.phase === 'over') { location.search = ''; return; }
    page.player_pause(!s.paused);
  },
});
listenTouch(() => page?.cycle_camera());
$('pause-resume').onclick = () => page?.player_pause(false);
// Again from the grid: the page loads the same race anew.
$('pause-restart').onclick = () => location.reload();
$('pause-menu').onclick = () => { location.search = ''; };

// A marker of the moment M was pressed, about the car followed, with the note typed.
function openMark() {
  const s = JSON.parse(page.state(now()));
  const car = s.cars[s.player];
  if (!car || (s.phase !== 'racing' && s.phase !== 'countdown')) return;
  // The room's race clock, as its replay's timeline counts: from the countdown's start.
  $('mark-what').textContent = `${car.name} at ${clock(s.tick / tickHz)}`;
  const box = $('mark-box');
  box.hidden = false;
  $('mark-note').value = '';
  $('mark-note').focus();
  box.onsubmit = (e) => {
    e.preventDefault();
    page.mark(s.tick, car.id, $('mark-note').value);
    socket?.flush();
    box.hidden = true;
  };
  $('mark-note').onkeydown = (e) => { if (e.code === 'Escape') { e.stopPropagation(); box.hidden = true; } };
}

function fail(message) {
  $('error-text').textContent = message;
  show('error');
  $('hud').hidden = true;
  rejectReady(new Error(message));
}

// The page's settings for any game, its telemetry panel, then the loop.
function play(hooks) {
  page.set_time_of_day(timeOfDay);
  applyGame(page, sound);
  minimapFor(page);
  page.set_shadows(display.shadows);
  page.set_scenery(display.scenery);
  tm = new Telemetry(page, mode, tickHz, (tick) => page.seek(tick));
  $('tm-close').onclick = () => tm.toggle(false);
  $('tm-csv').onclick = () => tm.download(0);
  // The lap of the followed car in progress (or at a replay's place).
  $('tm-csv-lap').onclick = () => tm.download(Math.max(1, tm.latestLap(drawn)));
  if (display.telemetry) tm.toggle(true);
  loop = run(page, sound, {
    fail,
    first: (s) => { mark('first_frame'); resolveReady({ backend: s.gpu, firstFrameMs: phases.first_frame, phases }); },
    ...hooks,
    frame: (s) => { drawn = s; tm.frame(s, now()); return hooks.frame?.(s); },
  });
}

// The replay file a ghost's lap comes from, and the car's place on its grid (-1: its
// quickest lap, whoever drove it): `best` is the leaderboard's first lap for this track and
// car, anything else a replay's id.
async function ghostReplay(ghost, track, car) {
  let id = ghost;
  let grid = -1;
  if (ghost === 'best') {
    const board = await fetch(`/api/leaderboard?${new URLSearchParams({ track, car })}`).then((r) => r.json());
    const best = board.laps?.[0];
    if (!best) throw new Error(`no lap of ${track} in the ${car} on the leaderboard yet`);
    id = String(best.replay);
    grid = best.grid - 1;
  }
  const r = await fetch(`/replays/${encodeURIComponent(id)}.hrp`);
  if (!r.ok) throw new Error(`no replay ${id} on this server`);
  return [new Uint8Array(await r.arrayBuffer()), grid];
}

async function startLocal({ track, car, ai, laps, autopilot, name, ghost }) {
  show('loading');
  $('loading-text').textContent = 'Loading the simulation…';
  // The module, the track and a ghost's replay download at once.
  const [limits, glb, ghostLap] = await Promise.all([
    wasm,
    fetchWithProgress(`/tracks/${encodeURIComponent(track)}.glb`, `Track ${track}`).then((b) => { mark('track_fetched'); return b; }),
    ghost ? ghostReplay(ghost, track, car).catch((e) => e) : null,
  ]);
  const loaded = await load_track(track, glb);
  mark('track_read');
  $('loading-text').textContent = 'Starting the GPU…';
  const canvas = $('view');
  sizeCanvas(canvas);
  page = await Page.local(canvas, gpu, loaded, car, number(ai, 5, limits.opponents), number(laps, 3, limits.laps),
    (name || 'Driver').slice(0, limits.name_chars));
  mode = 'local';
  applyDriving(page);
  page.set_car(car, paint.get());
  mark('client');
  if (autopilot) page.set_autopilot(true);
  if (ghostLap) {
    $('ghost').hidden = false;
    try {
      if (ghostLap instanceof Error) throw ghostLap;
      page.set_ghost(ghostLap[0], ghostLap[1]);
    } catch (e) {
      $('ghost-name').textContent = `none: ${e.message || e}`;
    }
  }
  show(null);
  $('hud').hidden = false;
  play({ over: { 'results-download': () => download(track), 'results-submit': submit } });
}

// The local race's replay as a file download.
function download(track) {
  const stamp = new Date().toISOString().replace(/[:.]/g, '-').slice(0, 19);
  saveFile(`hempster-${track}-${stamp}.hrp`, new Blob([page.replay()], { type: 'application/octet-stream' }));
}

// Sends the local race's replay to the server, which races it again before it counts; its
// verdict goes under the results.
async function submit() {
  const verdict = $('results-verdict');
  verdict.textContent = 'The server is racing it again…';
  $('results-submit').disabled = true;
  try {
    const r = await fetch('/api/replays', { method: 'POST', body: page.replay(), headers: { 'Content-Type': 'application/octet-stream' } });
    const body = await r.json();
    if (r.ok) {
      const best = (body.best_laps || []).map((l) => `${l.name} ${clock(l.lap_s)}`).join(', ');
      verdict.textContent = `Verified by the server (replay ${body.id})${best ? `: best laps ${best}` : ''}.`;
    } else {
      verdict.textContent = `The server refused it: ${body.error}`;
      $('results-submit').disabled = false;
    }
  } catch (e) {
    verdict.textContent = `The server did not answer: ${e.message || e}`;
    $('results-submit').disabled = false;
  }
}

// A run of experiment `name` by `participant` under `condition` (the file's first when left
// out): its instructions, the run, and the run sent to the server at its end.
async function startStudy({ name, participant, condition }) {
  show('loading');
  $('loading-text').textContent = 'Loading the experiment…';
  const [limits, info] = await Promise.all([wasm, fetchExperiment(name)]);
  const e = info.experiment;
  if (!participant) throw new Error('This link names no participant: it needs &participant=ID.');
  const glb = await fetchWithProgress(`/tracks/${encodeURIComponent(e.track)}.glb`, `Track ${e.track}`);
  const loaded = await load_track(e.track, glb);
  $('loading-text').textContent = 'Starting the GPU…';
  const canvas = $('view');
  sizeCanvas(canvas);
  page = await Page.study(canvas, gpu, loaded, name, info.source, condition || e.conditions[0].name,
    participant.slice(0, limits.name_chars));
  mode = 'study';
  const answers = listenAnswers(page);
  let sent = false;
  instructions(e, participant, () => page.start());
  play({
    over: { 'results-again': null, 'results-download': () => download(`${name}-${participant}`) },
    frame: (s) => {
      answers(now());
      if (s.study?.started && s.phase !== 'over') studyHud(s);
      if (s.phase === 'over' && !sent) {
        sent = true;
        submitRun(page, name);
      }
    },
  });
  // The experiment's time of day, not the page's setting.
  page.set_time_of_day(e.time_of_day);
}

// A replay file's bytes played back: its track fetched, then the timeline over the race.
async function startReplay(bytes) {
  show('loading');
  $('loading-text').textContent = 'Loading the simulation…';
  const limits = await wasm;
  const track = replay_track(bytes);
  const glb = await fetchWithProgress(`/tracks/${encodeURIComponent(track)}.glb`, `Track ${track}`);
  const loaded = await load_track(track, glb);
  $('loading-text').textContent = 'Starting the GPU…';
  const canvas = $('view');
  sizeCanvas(canvas);
  page = await Page.playback(canvas, gpu, loaded, bytes);
  mode = 'replay';
  show(null);
  $('hud').hidden = false;
  $('results-again').textContent = 'Watch again';
  timeline(page);
  play({
    over: { 'results-again': () => page.seek(0) },
    frame: (s) => { showTimeline(s, limits.tick_hz); },
  });
}

// This tab's session with the server (sessionStorage: a reload keeps it, another tab has
// its own): the token and the room it was for, so a reload takes the same car back.
const SESSION = 'hempster.session';

async function startOnline({ name, car, kind, arg, laps }) {
  show('loading');
  $('loading-text').textContent = 'Loading the simulation…';
  await wasm;
  $('loading-text').textContent = 'Starting the GPU…';
  const canvas = $('view');
  sizeCanvas(canvas);
  let saved = null;
  try { saved = JSON.parse(sessionStorage.getItem(SESSION) || 'null'); } catch { /* none */ }
  const token = kind !== 'create' && saved?.room === arg ? String(saved.token || '') : '';
  page = await Page.online(canvas, gpu, name, car, kind, arg, laps, token);
  mode = 'online';
  if (kind !== 'spectate') {
    applyDriving(page);
    page.set_car(car, paint.get());
    // The lobby's choice of car and colour, for the next race.
    $('lobby-paint').value = paint.get();
    fetch('/api/cars').then((r) => r.json()).then((cars) => {
      $('lobby-car').replaceChildren(...cars.map((c) => new Option(c.name, c.name)));
      $('lobby-car').value = car;
    }).catch(() => {});
    const choose = () => {
      paint.set($('lobby-paint').value);
      page.set_car($('lobby-car').value, $('lobby-paint').value);
      socket.flush();
    };
    $('lobby-car').onchange = choose;
    $('lobby-paint').onchange = choose;
  }
  socket = connect(page, fail);
  lobbyControls(page, () => socket.flush());
  // Watching (a spectator, or a player waiting out a race), the car followed is another
  // with , and . or a click on it in the standings (the telemetry follows it too); a
  // player's page follows their own car whatever they press.
  addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLInputElement) return;
    if (e.code === 'Comma') page.follow_next(-1);
    if (e.code === 'Period') page.follow_next(1);
  });
  // On the press: the rows are rewritten in place as places change, so by the release the
  // row under the pointer may hold another car.
  $('standings').onpointerdown = (e) => {
    const li = e.target.closest('li');
    if (li) page.follow_car(Number(li.dataset.id));
  };
  play({
    stopped: () => socket.over,
    // The room's track, and again whenever its host changes it (the page drops one that
    // was changed while it loaded, and fetches the new one).
    before: async () => {
      const want = page.wanted_track();
      if (want) {
        const glb = await fetchWithProgress(`/tracks/${encodeURIComponent(want)}.glb`, `Track ${want}`);
        page.set_track(await load_track(want, glb));
      }
    },
    after: () => socket.flush(),
    frame: (s) => {
      remember(kind);
      // What was marked in this race, as the server confirmed it.
      showMarkers($('mark-list'), s, tickHz, 0);
      if (s.phase === 'refused') { fail(s.message || 'Refused.'); socket.close(); return false; }
      return true;
    },
  });
}

// The lobby's buttons and fields: ready, start (and start now), the host's settings and
// removals, and the chat; `flush` sends what they queued.
function lobbyControls(page, flush) {
  const act = (f) => (e) => { e?.preventDefault?.(); f(); flush(); };
  $('lobby-start').onclick = act(() => page.start());
  $('lobby-force').onclick = act(() => page.force_start());
  $('lobby-ready').onclick = act(() => {
    const s = JSON.parse(page.state(now()));
    page.set_ready(!s.players.find((p) => p.id === s.you)?.ready);
  });
  fetch('/api/tracks').then((r) => r.json()).then((tracks) => {
    $('lobby-track-choice').replaceChildren(...tracks.map((t) => new Option(t.name, t.name)));
  }).catch(() => {});
  // Each field changes its own setting; the others stay as the room has them (the fields
  // show the room's until the server's answer, which may keep a limit to the track's grid).
  const settings = (id) => act(() => {
    const s = JSON.parse(page.state(now()));
    const field = (which, v) => (which === id ? $(which).value : v);
    page.set_room(field('lobby-track-choice', s.track), Number(field('lobby-laps', s.laps)) || 1,
      Number(field('lobby-max', s.max_players)) || 1);
  });
  for (const id of ['lobby-track-choice', 'lobby-laps', 'lobby-max']) $(id).onchange = settings(id);
  $('lobby-bots').onchange = act(() => page.set_bots(Math.max(0, Number($('lobby-bots').value) || 0)));
  $('lobby-players').onclick = (e) => {
    if (e.target instanceof HTMLButtonElement && e.target.classList.contains('remove')) act(() => page.remove_player(Number(e.target.value)))();
  };
  $('chat-form').onsubmit = act(() => {
    const text = $('chat-text').value.trim();
    if (text) page.say(text);
    $('chat-text').value = '';
  });
}

// Once in a room: its code goes into the address (a reload joins it, not a new one) and
// the session into this tab's storage.
function remember(kind) {
  const room = page.room();
  const token = page.session();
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

$('back').addEventListener('click', () => { location.search = ''; });

// A whole number from `text` kept to [lo, hi], or `fallback` when there is none.
function number(text, fallback, [lo, hi]) {
  const v = Number.parseInt(text ?? '', 10);
  return Number.isFinite(v) ? Math.max(lo, Math.min(hi, v)) : fallback;
}

async function route() {
  if (params.get('experiment')) {
    await startStudy({ name: params.get('experiment'), participant: params.get('participant'), condition: params.get('condition') });
    return;
  }
  if (params.get('replay')) {
    const id = params.get('replay');
    const r = await fetch(`/replays/${encodeURIComponent(id)}.hrp`);
    if (!r.ok) throw new Error(`No replay ${id} on this server (${r.status}).`);
    await startReplay(new Uint8Array(await r.arrayBuffer()));
    return;
  }
  if (params.get('play') === 'local') {
    // Every parameter left out takes a default: `/?play=local` alone starts a race.
    await startLocal({
      track: params.get('track') || 'ring',
      car: params.get('car') || 'p917',
      ai: params.get('ai'),
      laps: params.get('laps'),
      autopilot: params.get('autopilot') === '1',
      name: params.get('name'),
      ghost: params.get('ghost'),
    });
    return;
  }
  const limits = await wasm;
  if (params.get('room')) {
    // `?room=CODE&name=NAME&car=CAR` joins, `?room=new&track=T&laps=L` hosts, and
    // `?room=CODE&spectate=1` watches.
    const room = params.get('room');
    const kind = room === 'new' ? 'create' : params.get('spectate') ? 'spectate' : 'join';
    await startOnline({
      name: (params.get('name') || 'Driver').slice(0, limits.name_chars),
      car: params.get('car') || 'p917',
      kind,
      arg: kind === 'create' ? (params.get('track') || 'ring') : room,
      laps: number(params.get('laps'), 3, limits.laps),
    });
  } else {
    await menu(limits, fail, (bytes) => startReplay(bytes).catch((e) => fail(String(e.message || e))));
  }
}
route().catch((e) => fail(String(e.message || e)));
