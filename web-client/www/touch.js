// Touch play on a phone or tablet: the left half of the screen steers (the finger's travel
// sideways from where it touched down, a third of the screen's width for full lock), the
// pedals and the gear buttons sit on the right. Pointer events, so a pen or a mouse on a
// touch screen drives too. `touch` is what the controls read each frame.
import { $ } from './ui.js';

export const touch = { steering: 0, throttle: 0, brake: 0, shift: 0, active: false };

// Full lock is this share of the screen's width away from where the steering finger
// touched down: raising it makes steering finer and slower.
const FULL_LOCK_SHARE = 1 / 3;

// Whether this device takes touch (the controls show over the race then).
export const touchScreen = () => navigator.maxTouchPoints > 0 || matchMedia('(pointer: coarse)').matches;

// Wires the on-screen controls; `camera()` cycles the camera.
export function listenTouch(camera) {
  const steer = $('touch-steer');
  let from = null;
  steer.addEventListener('pointerdown', (e) => {
    steer.setPointerCapture?.(e.pointerId);
    from = { id: e.pointerId, x: e.clientX };
    touch.active = true;
    e.preventDefault();
  });
  steer.addEventListener('pointermove', (e) => {
    if (!from || e.pointerId !== from.id) return;
    const full = Math.max(40, innerWidth * FULL_LOCK_SHARE);
    // Positive left, as the game steers.
    touch.steering = Math.max(-1, Math.min(1, -(e.clientX - from.x) / full));
    e.preventDefault();
  });
  const letGo = (e) => {
    if (from && e.pointerId === from.id) { from = null; touch.steering = 0; }
  };
  steer.addEventListener('pointerup', letGo);
  steer.addEventListener('pointercancel', letGo);
  // A pedal is down while a finger is on it.
  for (const [id, pedal] of [['touch-throttle', 'throttle'], ['touch-brake', 'brake']]) {
    const el = $(id);
    el.addEventListener('pointerdown', (e) => { touch[pedal] = 1; touch.active = true; el.classList.add('down'); e.preventDefault(); });
    const up = () => { touch[pedal] = 0; el.classList.remove('down'); };
    el.addEventListener('pointerup', up);
    el.addEventListener('pointercancel', up);
    el.addEventListener('pointerleave', up);
  }
  $('touch-up').addEventListener('pointerdown', (e) => { touch.shift = 1; e.preventDefault(); });
  $('touch-down').addEventListener('pointerdown', (e) => { touch.shift = -1; e.preventDefault(); });
  $('touch-camera').addEventListener('pointerdown', (e) => { camera(); e.preventDefault(); });
}
