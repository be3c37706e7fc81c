// What the page shows: its panels, banners, the HUD, the lobby and the results, each drawn
// from the game's one state (`Page.state()`: the same fields local and online).
export const $ = (id) => document.getElementById(id);

// One panel at a time (or none, over the race).
export function show(id) {
  for (const p of ['menu', 'loading', 'error', 'lobby', 'results', 'study', 'pause']) $(p).hidden = p !== id;
}

// A banner shows while `text` is set.
export function banner(id, text) {
  $(id).hidden = !text;
  if (text && $(id).textContent !== text) $(id).textContent = text;
}

export const clock = (s) => {
  if (s == null) return '-';
  const m = Math.floor(s / 60);
  return `${m}:${(s - m * 60).toFixed(3).padStart(6, '0')}`;
};

// A car's standing behind the leader as the tower shows it.
function gapText(c) {
  if (c.laps_down != null) return `+${c.laps_down} lap${c.laps_down === 1 ? '' : 's'}`;
  if (c.gap_s != null) return `+${c.gap_s.toFixed(3)}`;
  return c.rank === 1 ? 'Leader' : '';
}

// The cars of `s` in race order in `list`, one line a car (its place, name and gap to the
// leader), the followed one marked; each line's `data-car` is the car's index in `s.cars`.
export function standings(list, s) {
  const order = s.cars.map((c, k) => ({ c, k })).sort((a, b) => (a.c.rank || 99) - (b.c.rank || 99));
  const rows = order.map(({ c, k }) => [k, c.rank || '', c.name, gapText(c), k === s.player, c.id]);
  const key = JSON.stringify(rows);
  if (list.dataset.items === key) return;
  list.dataset.items = key;
  // The lines are kept and rewritten, not replaced: a line replaced between the press and
  // the release of a click loses the click (regression: clicking a car to follow it failed
  // while the gaps changed every frame). Names are text, never markup.
  const span = (className) => Object.assign(document.createElement('span'), { className });
  while (list.children.length > rows.length) list.lastChild.remove();
  while (list.children.length < rows.length) {
    const li = document.createElement('li');
    li.append(span('place'), span('name'), span('gap'));
    list.append(li);
  }
  rows.forEach(([k, place, name, gap, followed, id], n) => {
    const li = list.children[n];
    li.className = followed ? 'followed' : '';
    li.dataset.car = String(k);
    li.dataset.id = String(id);
    const [p, nm, g] = li.children;
    p.textContent = String(place);
    nm.textContent = name;
    g.textContent = gap;
  });
}

// The drive line `line` (x, y pairs, world m) on `canvas`, fitted once into `fit` (an
// object that keeps the bounds), `width` px wide in `colour`: the 2D context and the
// world-to-canvas mapping.
export function trackOutline(canvas, line, fit, width = 6, colour = '#555') {
  if (!fit.bounds) {
    let [x0, y0, x1, y1] = [Infinity, Infinity, -Infinity, -Infinity];
    for (let i = 0; i < line.length; i += 2) {
      x0 = Math.min(x0, line[i]); x1 = Math.max(x1, line[i]);
      y0 = Math.min(y0, line[i + 1]); y1 = Math.max(y1, line[i + 1]);
    }
    fit.bounds = { x0, y0, x1, y1 };
  }
  const { x0, y0, x1, y1 } = fit.bounds;
  const w = canvas.width;
  const h = canvas.height;
  const scale = Math.min((w - 16) / Math.max(1, x1 - x0), (h - 16) / Math.max(1, y1 - y0));
  // Centred in the canvas.
  const ox = (w - (x1 - x0) * scale) / 2;
  const oy = (h - (y1 - y0) * scale) / 2;
  const px = (x) => ox + (x - x0) * scale;
  const py = (y) => h - oy - (y - y0) * scale;
  const ctx = canvas.getContext('2d', { willReadFrequently: true });
  ctx.clearRect(0, 0, w, h);
  ctx.strokeStyle = colour;
  ctx.lineWidth = width;
  ctx.lineJoin = 'round';
  ctx.beginPath();
  for (let i = 0; i < line.length; i += 2) ctx[i ? 'lineTo' : 'moveTo'](px(line[i]), py(line[i + 1]));
  ctx.closePath();
  ctx.stroke();
  return { ctx, px, py };
}

// The minimap's page (its drive line) and fit, set when a game starts.
const minimapState = { page: null, line: [], fit: {} };
export function minimapFor(page) {
  Object.assign(minimapState, { page, line: [], fit: {} });
}

/** The followed car's colour on the minimap, and the others'. */
const MINIMAP_COLOURS = { followed: '#ff3b2e', other: '#f2f2f2' };

// Every car of `s` as a dot on the track's outline, the followed car's larger and red.
function minimap(s) {
  const m = minimapState;
  if (!m.line.length) m.line = m.page?.drive_line() ?? [];
  const canvas = $('minimap');
  canvas.hidden = !m.line.length;
  if (!m.line.length) return;
  const { ctx, px, py } = trackOutline(canvas, m.line, m.fit, 4, '#9a9a9a');
  const dot = (c, r, colour) => {
    ctx.fillStyle = colour;
    ctx.beginPath();
    ctx.arc(px(c.position[0]), py(c.position[1]), r, 0, 2 * Math.PI);
    ctx.fill();
  };
  s.cars.forEach((c, k) => { if (k !== s.player) dot(c, 3.5, MINIMAP_COLOURS.other); });
  if (s.cars[s.player]) dot(s.cars[s.player], 5, MINIMAP_COLOURS.followed);
}

// The followed car's sectors of the lap in progress: each it has finished, against its best
// in that sector (`best` when it is the best).
function sectors(splits) {
  const text = [0, 1, 2].map((k) => {
    const now = splits.current[k];
    if (now == null) return `S${k + 1} -`;
    const best = splits.best[k];
    return `S${k + 1} ${now.toFixed(2)}${now <= best ? ' best' : ` +${(now - best).toFixed(2)}`}`;
  }).join(' · ');
  if ($('sectors').textContent !== text) $('sectors').textContent = text;
}

// The followed car's dials (its speed as `speedIn` gives it: [number, unit]) and the race's
// clock, the standings tower and the minimap.
export function hud(s, speedIn) {
  // A study's participant sees neither (no race to place in); a replay lists the cars on
  // its timeline.
  $('standings').hidden = s.mode === 'study' || s.mode === 'replay';
  // Watching online, a car of the standings is followed by a click.
  $('standings').classList.toggle('pick', s.mode === 'online' && s.you == null);
  if (!$('standings').hidden) standings($('standings'), s);
  if (s.mode === 'study') $('minimap').hidden = true; else minimap(s);
  const me = s.cars[s.player];
  const [speed, unit] = speedIn(me.speed_kmh);
  $('speed').textContent = Math.round(speed);
  $('speed-unit').textContent = unit;
  $('rpm').textContent = Math.round(me.rpm / 10) * 10;
  $('gear').textContent = me.gear === 0 ? 'N' : me.gear < 0 ? 'R' : me.gear;
  $('lap').textContent = `${Math.min(me.lap + 1, s.laps)}/${s.laps}`;
  $('position').textContent = `${me.rank}/${s.cars.length}${s.autopilot ? ' · autopilot' : ''}${s.you == null ? ' (watching)' : ''}`;
  $('lap-time').textContent = clock(s.phase === 'countdown' ? 0 : s.lap_time_s);
  $('best-lap').textContent = clock(s.best_lap_s);
  $('last-lap').textContent = clock(s.last_lap_s);
  sectors(s.sectors);
  $('countdown').textContent = s.phase === 'countdown' ? Math.ceil(s.countdown_s) : '';
  $('wrong-way').hidden = !s.wrong_way;
  // The lap delta to a ghost: + behind it, − ahead.
  if (s.ghost) {
    $('ghost').hidden = false;
    $('ghost-name').textContent = `${s.ghost.name} ${clock(s.ghost.lap_s)}`;
    const d = s.ghost.delta_s;
    $('ghost-delta').textContent = d == null ? '-' : `${d >= 0 ? '+' : '−'}${Math.abs(d).toFixed(2)}`;
  }
}

// The room's lobby: its code, settings (the host's to change), players (the host may
// remove one), this player's ready button, the start (which may wait for players to load
// the track) and the chat.
export function lobby(s) {
  show('lobby');
  $('hud').hidden = true;
  $('lobby-code').textContent = s.room || '';
  const people = s.players.filter((p) => !p.bot).length;
  const bots = s.players.length - people;
  $('lobby-track').textContent = `Track ${s.track || ''} · ${s.laps} lap${s.laps === 1 ? '' : 's'} · ${s.players.length} of ${s.max_players} players${bots ? ` (${bots} autopilot${bots === 1 ? '' : 's'})` : ''}`;
  // The host's fields follow the room, except the one being edited.
  $('lobby-settings').hidden = !s.host;
  if (s.host) {
    const set = (id, v) => { if (document.activeElement !== $(id) && $(id).value !== String(v)) $(id).value = String(v); };
    set('lobby-track-choice', s.track);
    set('lobby-laps', s.laps);
    set('lobby-max', s.max_players);
    set('lobby-bots', bots);
  }
  const list = $('lobby-players');
  const items = s.players.map((p) => ({
    id: p.id,
    text: `${p.name}${p.host ? ' (host)' : ''}${p.bot ? ' (autopilot)' : ''} — ${p.car}${p.ready && !p.bot ? ', ready' : ''}${p.loaded || p.bot ? '' : ', loading the track'}`,
    paint: `rgb(${p.paint.map(Number).join(', ')})`,
    removable: s.host && p.id !== s.you,
  }));
  if (list.dataset.items !== JSON.stringify(items)) {
    list.dataset.items = JSON.stringify(items);
    // Names are text, never markup; each car's paint a swatch before it.
    list.replaceChildren(...items.map(({ id, text, paint, removable }) => {
      const li = document.createElement('li');
      const swatch = Object.assign(document.createElement('span'), { className: 'swatch' });
      swatch.style.background = paint;
      li.append(swatch, text);
      if (removable) li.append(Object.assign(document.createElement('button'), { className: 'remove', textContent: 'Remove', value: String(id) }));
      return li;
    }));
  }
  $('lobby-choice').hidden = s.you == null;
  const me = s.players.find((p) => p.id === s.you);
  $('lobby-ready').hidden = !me || s.host;
  $('lobby-ready').textContent = me?.ready ? 'Not ready' : 'Ready';
  $('lobby-start').hidden = !s.host;
  $('lobby-force').hidden = !(s.host && s.starting);
  const loading = s.players.filter((p) => !p.loaded && !p.bot).map((p) => p.name);
  const waiting = s.starting ? `Starting once ${loading.join(', ') || 'everyone'} ${loading.length === 1 ? 'has' : 'have'} loaded the track.` : null;
  $('lobby-message').textContent = waiting || s.message || (s.host ? 'Start when everyone is ready.' : me?.ready ? 'Ready: waiting for the host to start.' : 'Press Ready when you are; the host starts the race.');
  chat(s.chat);
}

// The room's chat, one line a message: the sender and the text, each as text.
function chat(lines) {
  const list = $('chat-lines');
  const key = JSON.stringify(lines);
  if (list.dataset.lines === key) return;
  list.dataset.lines = key;
  list.replaceChildren(...lines.map(({ from, text }) => {
    const li = document.createElement('li');
    li.append(Object.assign(document.createElement('span'), { className: 'from', textContent: `${from}:` }), text);
    return li;
  }));
  list.scrollTop = list.scrollHeight;
}

// The results panel: one line a car, with the name it raced under; `buttons` maps the
// panel's optional buttons to what they do.
export function results(list, note, buttons) {
  show('results');
  $('hud').hidden = true;
  $('results-note').textContent = note;
  $('results-verdict').textContent = '';
  const all = { 'results-again': null, 'results-back': null, 'results-download': null, 'results-submit': null };
  for (const [id, onclick] of Object.entries({ ...all, ...buttons })) {
    $(id).hidden = !onclick;
    $(id).onclick = onclick;
  }
  $('results-menu').onclick = () => { location.search = ''; };
  // Each car's line, and under it every lap it completed.
  $('results-list').replaceChildren(...list.map((r) => {
    const li = Object.assign(document.createElement('li'),
      { textContent: `${r.name}: ${r.finished ? clock(r.total_s) : `${r.laps} laps, not finished`}${r.best_lap_s ? `, best ${clock(r.best_lap_s)}` : ''}` });
    if (r.lap_times_s?.length) {
      li.append(Object.assign(document.createElement('div'), {
        className: 'laps',
        textContent: r.lap_times_s.map((t, k) => `lap ${k + 1} ${clock(t)}`).join(' · '),
      }));
    }
    return li;
  }));
}

// A download with its progress on the loading panel.
export async function fetchWithProgress(url, label) {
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

// Offers `blob` to the person as a file called `name` (the browser's download).
export function saveFile(name, blob) {
  const a = Object.assign(document.createElement('a'), { href: URL.createObjectURL(blob), download: name });
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}
