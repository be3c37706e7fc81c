// What the page shows: its panels, banners, the HUD, the lobby and the results, each drawn
// from the game's one state (`Page.state()`: the same fields local and online).
export const $ = (id) => document.getElementById(id);

// One panel at a time (or none, over the race).
export function show(id) {
  for (const p of ['menu', 'loading', 'error', 'lobby', 'results', 'study']) $(p).hidden = p !== id;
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

// The followed car's dials and the race's clock.
export function hud(s) {
  const me = s.cars[s.player];
  $('speed').textContent = Math.round(me.speed_kmh);
  $('rpm').textContent = Math.round(me.rpm / 10) * 10;
  $('gear').textContent = me.gear === 0 ? 'N' : me.gear < 0 ? 'R' : me.gear;
  $('lap').textContent = `${Math.min(me.lap + 1, s.laps)}/${s.laps}`;
  $('position').textContent = `${me.rank}/${s.cars.length}${s.autopilot ? ' · autopilot' : ''}${s.you == null ? ' (watching)' : ''}`;
  $('lap-time').textContent = clock(s.phase === 'countdown' ? 0 : s.lap_time_s);
  $('best-lap').textContent = clock(s.best_lap_s);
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

// The room's lobby: its code, track and players, and the host's start button.
export function lobby(s) {
  show('lobby');
  $('hud').hidden = true;
  $('lobby-code').textContent = s.room || '';
  $('lobby-track').textContent = `Track ${s.track || ''}`;
  const list = $('lobby-players');
  const items = s.players.map((p) => `${p.name}${p.host ? ' (host)' : ''}${p.bot ? ' (autopilot)' : ''} — ${p.car}${p.ready || p.host ? ', ready' : ''}`);
  if (list.dataset.items !== JSON.stringify(items)) {
    list.dataset.items = JSON.stringify(items);
    // Names are text, never markup.
    list.replaceChildren(...items.map((t) => Object.assign(document.createElement('li'), { textContent: t })));
  }
  $('lobby-start').hidden = !s.host;
  $('lobby-message').textContent = s.message || (s.host ? 'Start when everyone is ready.' : 'Waiting for the host to start.');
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
  $('results-list').replaceChildren(...list.map((r) => Object.assign(document.createElement('li'),
    { textContent: `${r.name}: ${r.finished ? clock(r.total_s) : `${r.laps} laps, not finished`}${r.best_lap_s ? `, best ${clock(r.best_lap_s)}` : ''}` })));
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
