// The cockpit's dashboard over the lower part of the view: a rev counter to the car's rev
// limiter (its red zone the last thousand rpm), a speedometer in the settings' units, the
// gear, and the steering wheel turned as the front wheels are (a steering ratio of 14).
import { $ } from './ui.js';

// The needles sweep this many degrees, from straight down-left to down-right.
const SWEEP = 270;
const STEERING_RATIO = 14;
// The rev counter's scale when the page does not know the car's limiter (another's).
const DEFAULT_REDLINE = 8000;

// A needle's angle, degrees clockwise from straight up, for `value` on a dial to `max`.
export const needleAngle = (value, max) => -SWEEP / 2 + SWEEP * Math.max(0, Math.min(1, value / max));

// Draws dial `group`'s scale to `max` in `steps` ticks, every `every`th labelled
// `label(k)`, red from `red` on.
function scale(group, max, steps, label, red = Infinity, every = 1) {
  const ticks = group.querySelector('.ticks');
  const key = `${max}/${steps}/${red}`;
  if (ticks.dataset.key === key) return;
  ticks.dataset.key = key;
  const ns = 'http://www.w3.org/2000/svg';
  const parts = [];
  for (let k = 0; k <= steps; k++) {
    const a = (needleAngle(k * max / steps, max) * Math.PI) / 180;
    const [sx, sy] = [Math.sin(a), -Math.cos(a)];
    const line = document.createElementNS(ns, 'line');
    for (const [n, v] of Object.entries({ x1: sx * 48, y1: sy * 48, x2: sx * 56, y2: sy * 56 })) line.setAttribute(n, v.toFixed(1));
    if (k * max / steps >= red) line.setAttribute('class', 'red');
    parts.push(line);
    if (k % every) continue;
    const text = document.createElementNS(ns, 'text');
    text.setAttribute('x', (sx * 38).toFixed(1));
    text.setAttribute('y', (sy * 38).toFixed(1));
    text.textContent = label(k);
    parts.push(text);
  }
  ticks.replaceChildren(...parts);
}

// Shows the dashboard for state `s` in the cockpit camera (hidden otherwise); `speedIn`
// gives the speed in the settings' units.
export function dash(s, speedIn) {
  const car = s.cars[s.player];
  const on = s.camera === 'cockpit' && !!car;
  // An SVG element has no `hidden` property: the attribute itself.
  $('dash').toggleAttribute('hidden', !on);
  $('hud').classList.toggle('cockpit', on);
  if (!on) return;
  const redline = s.redline_rpm || DEFAULT_REDLINE;
  const revMax = Math.ceil(redline / 1000) * 1000;
  scale($('revs'), revMax, revMax / 1000, (k) => String(k), redline - 1000);
  const [speed, unit] = speedIn(car.speed_kmh);
  const speedMax = unit === 'mph' ? 200 : 320;
  const steps = unit === 'mph' ? 10 : 8;
  scale($('speedo'), speedMax, steps, (k) => String(k * speedMax / steps), Infinity, 2);
  $('rev-needle').setAttribute('transform', `rotate(${needleAngle(car.rpm, revMax).toFixed(1)})`);
  $('speed-needle').setAttribute('transform', `rotate(${needleAngle(speed, speedMax).toFixed(1)})`);
  $('dash-speed').textContent = `${Math.round(speed)} ${unit}`;
  $('dash-gear').textContent = car.gear < 0 ? 'R' : car.gear === 0 ? 'N' : String(car.gear);
  // Positive steer is left: the wheel turns anticlockwise.
  const wheel = -(car.steer * 180) / Math.PI * STEERING_RATIO;
  $('wheel').setAttribute('transform', `translate(200 235) rotate(${wheel.toFixed(1)})`);
}
