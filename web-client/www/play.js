// The one loop over a `Page` (web-client/src/page/mod.rs), whatever it plays: each
// animation frame the controls go in, the game runs on and draws, and the page shows its
// state (`present`): the HUD over the race, the lobby, the results, and the sound.
import { $, banner, hud, lobby, results, show } from './ui.js';
import { drive, input, rumble } from './controls.js';
import { sizeCanvas, speedIn } from './settings.js';
import { touchScreen } from './touch.js';
import { dash } from './dash.js';

// Runs `page`. `hooks`: `before(now)` (awaited first in each frame: the online game loads
// its track there), `after()` (the socket's flush), `stopped()` (true: the loop ends),
// `frame(s)` (each frame's state, once shown; false ends the loop), `first(s)` (the first
// frame past connecting), `fail(message)`, `over` (the results panel's extra buttons when
// a local race is over, by id); `sound` plays the followed car. Gives the tests' handles on
// the loop: `hold(on)` (animation frames draw nothing while held) and `step(n)` (draws `n`
// frames now, one after another: a test counts the frames a picture takes to show).
export function run(page, sound, hooks) {
  let last = performance.now();
  let first = true;
  let held = false;
  let ended = false;
  // One frame at `now`; false when the loop has ended.
  const once = async (now) => {
    if (ended || hooks.stopped?.()) return false;
    try {
      const dt = Math.min((now - last) / 1000, 0.25);
      last = now;
      await hooks.before?.(now);
      drive(page, dt);
      // The one in the page: the display swaps in a fresh canvas to fall back to WebGL2.
      const view = $('view');
      if (sizeCanvas(view)) page.resize(view.width, view.height);
      page.frame(now);
      hooks.after?.();
      const s = JSON.parse(page.state(now));
      banner('gpu-status', s.gpu_message);
      present(s, sound, hooks);
      if (hooks.frame?.(s) === false) return false;
      if (first && s.phase !== 'connecting') { first = false; hooks.first?.(s); }
    } catch (e) {
      hooks.fail(String(e.message || e));
      return false;
    }
    return true;
  };
  const frame = async (now) => {
    if (!held && !(await once(now))) { ended = true; return; }
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
  return {
    hold: (on) => { held = on; },
    step: async (n = 1) => {
      for (let k = 0; k < n; k++) if (!(await once(performance.now()))) ended = true;
    },
  };
}

// Results stay up (online, the room is already back in its lobby) until dismissed.
let resultsDismissed = false;

// Shows state `s` of either game.
function present(s, sound, hooks) {
  // A study's run holds still on its instructions until the participant starts it.
  if (s.study && !s.study.started) { sound.hush(true); return; }
  if (s.phase === 'countdown') resultsDismissed = false;
  // A local race paused: quiet behind its pause panel.
  if (s.paused && s.phase !== 'over') {
    sound.hush(true);
    if ($('pause').hidden) { show('pause'); $('hud').hidden = true; }
    return;
  }
  if (!$('pause').hidden) show(null);
  if (s.phase === 'over') {
    // A local race holds still behind its results, and is quiet.
    sound.hush(true);
    const note = s.mode === 'study' ? 'The run is over.' : 'The race is over.';
    if ($('results').hidden) results(s.results, note, { 'results-again': () => location.reload(), ...hooks.over });
    return;
  }
  if (s.results.length && !resultsDismissed && (s.phase === 'lobby' || s.phase === 'results')) {
    sound.hush(true);
    if ($('results').hidden) {
      results(s.results, 'The room is back in its lobby for the next race.',
        { 'results-back': () => { resultsDismissed = true; } });
    }
    return;
  }
  if (s.phase === 'lobby') {
    sound.hush(true);
    lobby(s);
  } else if (s.phase === 'countdown' || s.phase === 'racing') {
    // A field of a panel now hidden (the lobby's car or colour) keeps the keys otherwise:
    // the race would not hear them (regression: the lobby's colour input had the focus).
    if (document.activeElement?.closest?.('.panel')) document.activeElement.blur();
    show(null);
    $('hud').hidden = false;
    // On a touch screen, a player's race has the on-screen controls.
    $('touch').hidden = !(touchScreen() && s.you != null && !s.autopilot);
    $('hud').classList.toggle('touching', !$('touch').hidden);
    // A field cut to the track's grid is said at the start; online, a player who joined
    // during the race is told he watches it.
    const cut = s.mode === 'local' && s.message && (s.phase === 'countdown' || (s.cars[s.player].lap === 0 && s.lap_time_s < 10));
    const watching = s.mode === 'online' && s.you == null && s.watching_until_next;
    banner('hud-notice', cut || watching ? s.message : '');
    // The followed car: this player's, or a spectator's first.
    if (s.player != null) {
      hud(s, speedIn);
      dash(s, speedIn);
      listen(s, s.cars[s.player], s.autopilot || s.you == null ? 0.5 : input.throttle, sound);
      // The pad in the player's hands feels the player's own car.
      if (s.you != null && s.cars[s.player]?.id === s.you && !s.paused) rumble(s.cars[s.player], performance.now());
    }
  }
}

// Sound for the followed car `me` (its `throttle` as given or guessed) and every other car
// of `s` heard from it, by distance and direction.
function listen(s, me, throttle, sound) {
  sound.hush(false);
  sound.update(me.rpm, throttle, me.slip ?? 0, me.impact ?? 0, me.speed_kmh ?? 0);
  sound.others({ position: me.position, heading: me.heading ?? 0 }, s.cars.filter((c) => c !== me));
}
