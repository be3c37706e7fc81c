// The menu: a local race's settings, the online rooms of this server and the servers on
// the network, and the settings panels. Its fields keep to the page's limits (from Rust:
// `limits()`).
import { $, show } from './ui.js';
import { settingsPanels } from './settings.js';

// Shows the menu; `limits` as `limits()` gives them, `fail(message)` when the server does
// not answer.
export async function menu(limits, fail) {
  show('menu');
  settingsPanels();
  $('name').maxLength = limits.name_chars;
  $('code').maxLength = limits.code_chars;
  $('laps').min = String(limits.laps[0]);
  $('laps').max = String(limits.laps[1]);
  $('ai').min = String(limits.opponents[0]);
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
      // Names and codes are text, never markup.
      li.textContent = `${r.code}: ${r.track}, ${r.players}/${r.max_players} players${r.racing ? ', racing' : ''}`;
      $('rooms').append(li);
    }
    if (!rooms.length) $('rooms').append(Object.assign(document.createElement('li'), { textContent: 'none' }));
  } catch (e) {
    fail(`The server did not answer: ${e.message || e}`);
  }
  $('start-local').addEventListener('click', () => {
    const q = new URLSearchParams({ play: 'local', track: $('track').value, car: $('car').value,
      ai: $('ai').value, laps: $('laps').value, time: $('time-of-day').value });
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
