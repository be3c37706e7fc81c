// A replay's timeline: play and pause, the speed, a slider to jump anywhere, the clock, and
// the standings, each a car to follow. Drawn each frame from the page's state (`timeline`).
import { $, clock, standings } from './ui.js';

// Wires the timeline's controls to `page` (a `Page.playback`).
export function timeline(page) {
  $('timeline').hidden = false;
  $('tl-play').onclick = () => page.hold($('tl-play').textContent === 'Pause');
  $('tl-speed').onchange = () => page.set_speed(Number($('tl-speed').value));
  // On release, not while dragging: a jump races on from the nearest checkpoint.
  $('tl-seek').onchange = () => page.seek(Number($('tl-seek').value));
  $('tl-standings').onclick = (e) => {
    const li = e.target.closest('li');
    if (li) page.follow(Number(li.dataset.car));
  };
  $('tl-marks').onclick = (e) => {
    const li = e.target.closest('li');
    if (li) page.seek(Number(li.dataset.tick));
  };
  addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLInputElement) return;
    if (e.code === 'Space') $('tl-play').click();
    if (e.code === 'Comma') page.follow_next(-1);
    if (e.code === 'Period') page.follow_next(1);
  });
}

// The moments marked in `s` as a list in `list`, each a line of text: its time in the race
// (`hz` ticks a second from `start`), the car, the note and who marked it.
export function showMarkers(list, s, hz, start) {
  const items = s.markers.map((m) => `${clock((m.tick - start) / hz)} ${m.name}: ${m.note || '(no note)'} (${m.author})`);
  if (list.dataset.items === JSON.stringify(items)) return;
  list.dataset.items = JSON.stringify(items);
  list.hidden = !items.length && list.id === 'mark-list';
  // Notes and names are text, never markup.
  list.replaceChildren(...items.map((text, k) => {
    const li = Object.assign(document.createElement('li'), { textContent: text });
    li.dataset.tick = String(s.markers[k].tick);
    return li;
  }));
}

// Shows state `s` on the timeline (`hz`: ticks a second).
export function showTimeline(s, hz) {
  const t = s.timeline;
  if (!t) return;
  showMarkers($('tl-marks'), s, hz, t.start);
  $('tl-play').textContent = t.paused || t.over ? 'Play' : 'Pause';
  const seek = $('tl-seek');
  seek.min = String(t.start);
  seek.max = String(t.end);
  // Not while the slider is held.
  if (document.activeElement !== seek) seek.value = String(s.tick);
  $('tl-time').textContent = `${clock((s.tick - t.start) / hz)} / ${clock((t.end - t.start) / hz)}`;
  standings($('tl-standings'), s);
}
