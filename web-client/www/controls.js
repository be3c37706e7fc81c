// The player's controls, from the keyboard, any gamepad and the touch screen: `input` is what goes to the
// game each frame (`shift` is a press: the page clears it once handed over, and the game
// keeps it until a tick takes it).
import { game, gamepads, keys, padMap } from './settings.js';
import { value } from './pad.js';
import { touch } from './touch.js';
import { newKnock } from './audio.js';

export const input = { steering: 0, throttle: 0, brake: 0, handbrake: 0, shift: 0 };
const held = new Set();
const padGears = new Map();
const pressed = (action) => keys[action].some((k) => held.has(k));

// The keys of the race: gears and the camera on the press; `page()` is the page playing
// (none in the menu), `actions` what the page does for the autopilot, the telemetry panel,
// a marker and the menu key (a local race pauses on it).
export function listenKeys(page, actions) {
  addEventListener('keydown', (e) => {
    // Typing a note is not driving.
    if (!page() || e.target instanceof HTMLInputElement) return;
    held.add(e.code);
    if (keys.up.includes(e.code) && !e.repeat) input.shift = 1;
    if (keys.down.includes(e.code) && !e.repeat) input.shift = -1;
    if (keys.camera.includes(e.code) && !e.repeat) page().cycle_camera();
    if (keys.autopilot.includes(e.code) && !e.repeat) actions.autopilot();
    if (keys.telemetry.includes(e.code) && !e.repeat) actions.telemetry();
    if (keys.mark.includes(e.code) && !e.repeat) { e.preventDefault(); actions.mark(); return; }
    if (keys.fullscreen.includes(e.code) && !e.repeat) {
      if (document.fullscreenElement) document.exitFullscreen(); else document.documentElement.requestFullscreen?.().catch(() => {});
    }
    if (keys.menu.includes(e.code) && !e.repeat) actions.menu();
    if (Object.values(keys).flat().includes(e.code)) e.preventDefault();
  });
  addEventListener('keyup', (e) => held.delete(e.code));
}

function flyCamera(page, dt) {
  const speed = 20 * dt;
  const ahead = (pressed('flyAhead') ? speed : 0) - (pressed('flyBack') ? speed : 0);
  const up = (pressed('flyUp') ? speed : 0) - (pressed('flyDown') ? speed : 0);
  const yaw = ((pressed('flyLeft') ? 1 : 0) - (pressed('flyRight') ? 1 : 0)) * 1.2 * dt;
  if (ahead || up || yaw) page.fly(ahead, 0, up, yaw, 0);
}

// Reads the controls for a frame `dt` s long and hands them to `page`. Keyboard steering
// moves towards full lock at 2.5/s and back faster, like a hand on a wheel; the page eases
// a key's pedal in tick by tick (sim-core's PedalRamp: full in a fifth of a second); a
// gamepad's axes are taken as they are.
export function drive(page, dt) {
  flyCamera(page, dt);
  const want = (pressed('left') ? 1 : 0) - (pressed('right') ? 1 : 0);
  const rate = (want === 0 ? 5 : 2.5) * game.sensitivity;
  input.steering += Math.max(-rate * dt, Math.min(rate * dt, want - input.steering));
  // A finger on the screen's steering half steers as a pad's stick does.
  if (touch.steering !== 0) input.steering = Math.max(-1, Math.min(1, touch.steering * game.sensitivity));
  // The on-screen pedals are on or off, as keys are (eased in by the page).
  input.throttle = pressed('throttle') || touch.throttle ? 1 : 0;
  input.brake = pressed('brake') || touch.brake ? 1 : 0;
  if (touch.shift) { input.shift = touch.shift; touch.shift = 0; }
  // A pad's pedal pressed makes these a foot's, not keys to ease in.
  let fromKeys = true;
  input.handbrake = pressed('handbrake') ? 1 : 0;
  for (const pad of gamepads()) {
    const steer = value(pad, padMap.steer, game.deadZone) * game.sensitivity;
    if (steer !== 0) input.steering = Math.max(-1, Math.min(1, steer));
    const [throttle, brake] = [value(pad, padMap.throttle), value(pad, padMap.brake)];
    if (throttle > 0 || brake > 0) fromKeys = false;
    input.throttle = Math.max(input.throttle, throttle);
    input.brake = Math.max(input.brake, brake);
    if (value(pad, padMap.handbrake) > 0.5) input.handbrake = 1;
    // Gears on the press, not while held.
    const was = padGears.get(pad.index) || {};
    const now = { up: value(pad, padMap.up) > 0.5, down: value(pad, padMap.down) > 0.5 };
    if (now.up && !was.up) input.shift = 1;
    if (now.down && !was.down) input.shift = -1;
    padGears.set(pad.index, now);
  }
  page.set_input(input.steering, input.throttle, input.brake, input.handbrake, input.shift, fromKeys);
  input.shift = 0;
}

// Force feedback where the browser gives it (a pad's `vibrationActuator`): a knock shakes
// the pad's strong motor in proportion to the impact (full at 10 m/s), wheels on the grass
// or gravel buzz its weak motor with the speed (full at 150 km/h, a quarter a wheel).
let lastImpact = 0;
let buzzUntil = 0;
export function rumble(car, now) {
  const effects = [];
  if (newKnock(car.impact, lastImpact)) {
    effects.push({ duration: 180, strongMagnitude: Math.min(1, car.impact / 10), weakMagnitude: 0.3 });
  }
  lastImpact = car.impact;
  if (car.off_road > 0 && car.speed_kmh > 10 && now >= buzzUntil) {
    buzzUntil = now + 100;
    const weak = Math.min(1, car.speed_kmh / 150) * Math.min(4, car.off_road) / 4;
    effects.push({ duration: 120, strongMagnitude: 0, weakMagnitude: weak });
  }
  for (const effect of effects) {
    for (const pad of gamepads()) {
      pad.vibrationActuator?.playEffect?.('dual-rumble', { startDelay: 0, ...effect })?.catch?.(() => {});
    }
  }
}
