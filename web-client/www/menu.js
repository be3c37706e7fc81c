// The menu: a local race's settings, the online rooms of this server and the servers on
// the network, and the settings panels. Its fields keep to the page's limits (from Rust:
// `limits()`).
import { $, clock, show } from './ui.js';
import { paint, settingsPanels } from './settings.js';

// Shows the menu; `limits` as `limits()` gives them, `fail(message)` when the server does
// not answer, `openReplay(bytes)` plays a replay file chosen here.
export async function menu(limits, fail, openReplay) {
  show('menu');
  settingsPanels();
  $('name').maxLength = limits.name_chars;
  $('code').maxLength = limits.code_chars;
  $('laps').min = String(limits.laps[0]);
  $('laps').max = String(limits.laps[1]);
  $('ai').min = String(limits.opponents[0]);
  $('paint').value = paint.get();
  $('paint').addEventListener('change', () => paint.set($('paint').value));
  $('replay-file').addEventListener('change', async () => {
    const file = $('replay-file').files[0];
    if (file) openReplay(new Uint8Array(await file.arrayBuffer()));
  });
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
      const slots = tracks.find((t) => t.name === $('track').value)?.grid_slots ?? limits.opponents[1] + 1;
      const most = Math.max(limits.opponents[0], Math.min(limits.opponents[1], slots - 1));
      $('ai').max = String(most);
      if (Number($('ai').value) > most) $('ai').value = String(most);
    };
    $('track').onchange = fit;
    fit();
    for (const c of cars) $('car').append(new Option(c.name, c.name));
    for (const r of rooms) {
      const li = document.createElement('li');
      // Names and codes are text, never markup; each room joined or watched by its links.
      li.append(`${r.code}: ${r.track}, ${r.players}/${r.max_players} players${r.racing ? ', racing' : ''} `);
      const to = (extra) => {
        const a = link('#', extra.spectate ? 'watch' : 'join');
        a.className = 'room-link';
        a.onclick = (e) => { e.preventDefault(); go({ room: r.code, ...extra }); };
        return a;
      };
      li.append(to({}), ' ', to({ spectate: '1' }));
      $('rooms').append(li);
    }
    if (!rooms.length) $('rooms').append(Object.assign(document.createElement('li'), { textContent: 'none' }));
  } catch (e) {
    fail(`The server did not answer: ${e.message || e}`);
  }
  replays();
  $('track').addEventListener('change', leaderboard);
  $('car').addEventListener('change', leaderboard);
  leaderboard();
  $('start-local').addEventListener('click', () => {
    const q = new URLSearchParams({ play: 'local', track: $('track').value, car: $('car').value,
      ai: $('ai').value, laps: $('laps').value, time: $('time-of-day').value, name: $('name').value || 'Driver' });
    location.search = q.toString();
  });
  const go = (extra) => {
    const q = new URLSearchParams({ name: $('name').value || 'Driver', car: $('car').value || 'p917',
      time: $('time-of-day').value, ...extra });
    location.search = q.toString();
  };
  $('host').addEventListener('click', () => go({ room: 'new', track: $('track').value, laps: $('laps').value }));
  $('join').addEventListener('click', () => go({ room: $('code').value.trim().toUpperCase() }));
  $('spectate').addEventListener('click', () => go({ room: $('code').value.trim().toUpperCase(), spectate: '1' }));
}

const link = (href, text) => Object.assign(document.createElement('a'), { href, textContent: text });

// The server's newest replays, each a link to watch it.
async function replays() {
  const { replays: list } = await fetch('/api/replays?limit=10').then((r) => r.json()).catch(() => ({ replays: [] }));
  const items = list.map((r) => {
    const li = document.createElement('li');
    const when = r.recorded_at ? new Date(r.recorded_at * 1000).toLocaleString() : '';
    const best = r.cars.filter((c) => c.best_lap_s).sort((a, b) => a.best_lap_s - b.best_lap_s)[0];
    li.append(link(`?replay=${r.id}`, `${r.track}, ${r.cars.length} cars, ${clock(r.duration_s)}`),
      ` ${when}${best ? `, best lap ${best.name} ${clock(best.best_lap_s)}` : ''} `, link(r.url, 'download'));
    return li;
  });
  $('replay-list').replaceChildren(...(items.length ? items : [Object.assign(document.createElement('li'), { textContent: 'none yet' })]));
}

// The leaderboard of the track and car chosen: each lap to watch, or to race as a ghost.
async function leaderboard() {
  const track = $('track').value;
  const car = $('car').value;
  if (!track || !car) return;
  const q = new URLSearchParams({ track, car });
  const board = await fetch(`/api/leaderboard?${q}`).then((r) => r.json()).catch(() => ({ laps: [] }));
  const items = (board.laps || []).map((l) => {
    const li = document.createElement('li');
    const ghost = new URLSearchParams({ play: 'local', track, car, ai: '0', laps: '3', ghost: String(l.replay), name: $('name').value || 'Driver' });
    li.append(`${l.name} ${clock(l.lap_s)} `, link(`?replay=${l.replay}`, 'watch'), ' ', link(`?${ghost}`, 'race its ghost'));
    return li;
  });
  $('leaderboard').replaceChildren(...(items.length ? items : [Object.assign(document.createElement('li'), { textContent: `no laps of ${track} in the ${car} yet` })]));
}
