// Gamepads and wheels: each action comes from a button or an axis of any connected pad.
// The defaults suit a standard-mapping pad (left stick steers, triggers are the pedals);
// the settings learn another mapping by watching which control moves when asked (a
// wheel's pedals are often axes resting at +1 and pressed towards -1).

/** action -> binding: `{ button: k }`, `{ axis: k, from, to }` (a pedal: `from` at rest,
 * `to` fully pressed) or, for steering, `{ axis: k, invert }` (invert: the axis goes
 * negative to the left). */
export const DEFAULT_PAD = {
  steer: { axis: 0, invert: true },
  throttle: { button: 7 }, brake: { button: 6 }, handbrake: { button: 0 },
  down: { button: 4 }, up: { button: 5 },
};

export const PAD_LABELS = {
  steer: 'Steering (turn it left)', throttle: 'Throttle', brake: 'Brake',
  handbrake: 'Handbrake', down: 'Gear down', up: 'Gear up',
};

/** Steering below this (of full lock) is the stick's rest, not a driver. */
const DEAD_ZONE = 0.08;

export function loadPad() {
  const pad = structuredClone(DEFAULT_PAD);
  try {
    const saved = JSON.parse(localStorage.getItem('hempster.pad') || '{}');
    for (const [action, b] of Object.entries(saved)) {
      if (action in pad && b && (Number.isInteger(b.button) || Number.isInteger(b.axis))) pad[action] = b;
    }
  } catch { /* unreadable settings: the defaults */ }
  return pad;
}

export function savePad(pad) {
  localStorage.setItem('hempster.pad', JSON.stringify(pad));
}

export function describe(b) {
  if (Number.isInteger(b.button)) return `button ${b.button}`;
  if ('invert' in b) return `axis ${b.axis}${b.invert ? ' (left negative)' : ''}`;
  return `axis ${b.axis} (${b.from} to ${b.to})`;
}

/** The action's value on `pad`: -1..1 for steering (positive left), else 0..1. */
// `deadZone`: a centred axis's reading within it is 0, and the rest of its travel is
// stretched to reach 1 (the settings' steering dead zone; the default is DEAD_ZONE).
export function value(pad, b, deadZone = DEAD_ZONE) {
  if (Number.isInteger(b.button)) return pad.buttons[b.button]?.value ?? 0;
  const v = pad.axes[b.axis] ?? 0;
  if ('invert' in b) {
    const s = b.invert ? -v : v;
    if (Math.abs(s) <= deadZone) return 0;
    return deadZone <= DEAD_ZONE ? s : Math.sign(s) * (Math.abs(s) - deadZone) / (1 - deadZone);
  }
  const span = b.to - b.from;
  return span === 0 ? 0 : Math.max(0, Math.min(1, (v - b.from) / span));
}

/** Every control's reading, to tell later which one moved. */
export function snapshot(pads) {
  return [...pads].filter((p) => p && p.connected).map((p) => ({
    index: p.index, axes: [...p.axes], buttons: p.buttons.map((b) => b.value),
  }));
}

/** The binding for `action` if a control moved well away from `rest` (a snapshot): the
 * button or axis that moved most; `null` while nothing has. */
export function learn(action, rest, pads) {
  let best = null;
  for (const p of [...pads].filter((q) => q && q.connected)) {
    const before = rest.find((r) => r.index === p.index);
    if (!before) continue;
    p.buttons.forEach((b, k) => {
      const d = Math.abs(b.value - (before.buttons[k] ?? 0));
      if (d > 0.5 && (!best || d > best.d)) best = { d, binding: { button: k } };
    });
    p.axes.forEach((v, k) => {
      const from = before.axes[k] ?? 0;
      const d = v - from;
      if (Math.abs(d) <= 0.5 || (best && Math.abs(d) <= best.d)) return;
      const binding = action === 'steer'
        ? { axis: k, invert: d < 0 }
        // A pedal runs from where it rested to the end it moved towards.
        : { axis: k, from: Math.round(from), to: d > 0 ? 1 : -1 };
      best = { d: Math.abs(d), binding };
    });
  }
  return best && best.binding;
}
