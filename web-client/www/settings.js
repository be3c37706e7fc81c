// The settings kept in localStorage: the display (graphics API, shadows, resolution) and
// the controls (keys, and the gamepad's mapping), with the menu's panels that change them.
import { $ } from './ui.js';
import { DEFAULT_PAD, PAD_LABELS, describe, learn, loadPad, savePad, snapshot } from './pad.js';

const params = new URLSearchParams(location.search);

// Display settings: the graphics API, shadows, the track's scenery, and the resolution as a fraction of the
// window's pixels.
const DEFAULT_DISPLAY = { gpu: 'auto', shadows: true, scenery: true, scale: 1, telemetry: false };
export const display = (() => {
  try {
    const d = { ...DEFAULT_DISPLAY, ...JSON.parse(localStorage.getItem('hempster.display') || '{}') };
    return {
      gpu: ['auto', 'webgpu', 'webgl2'].includes(d.gpu) ? d.gpu : 'auto',
      shadows: d.shadows !== false,
      scenery: d.scenery !== false,
      scale: [1, 0.75, 0.5].includes(d.scale) ? d.scale : 1,
      telemetry: d.telemetry === true,
    };
  } catch { return { ...DEFAULT_DISPLAY }; }
})();
// `gpu=webgl2` draws with WebGL2 even where WebGPU is there (`auto`: WebGPU if it gives an adapter).
export const gpu = params.get('gpu') || display.gpu;
// `time=HH:MM`, local solar time: where the sun stands (16:00 when left out).
export const timeOfDay = (() => {
  const m = /^(\d{1,2}):(\d{2})$/.exec(params.get('time') || '');
  return m ? Math.min(24, Number(m[1]) + Number(m[2]) / 60) : 16;
})();

// Driving settings: the driver aids (sim-core's, so a replay has them too), all on at
// first: a keyboard's pedals are on or off, and the aids make them drivable.
const DEFAULT_DRIVING = { abs: true, traction: true, automatic: true };
export const driving = (() => {
  try {
    const d = { ...DEFAULT_DRIVING, ...JSON.parse(localStorage.getItem('hempster.driving') || '{}') };
    return { abs: d.abs !== false, traction: d.traction !== false, automatic: d.automatic !== false };
  } catch { return { ...DEFAULT_DRIVING }; }
})();
// The aids on `page`'s player's car, as the settings have them.
export const applyDriving = (page) => page.set_aids(driving.abs, driving.traction, driving.automatic);

// Game settings: units, field of view, the master volume (and mute), the steering's
// sensitivity (how fast the keys turn the wheel, and a pad's axis scaled) and a pad's
// dead zone.
const DEFAULT_GAME = { units: 'kmh', fov: 60, volume: 50, mute: false, sensitivity: 1, deadZone: 0.08 };
const within = (v, lo, hi, d) => (Number.isFinite(v) ? Math.max(lo, Math.min(hi, v)) : d);
export const game = (() => {
  try {
    const g = { ...DEFAULT_GAME, ...JSON.parse(localStorage.getItem('hempster.game') || '{}') };
    return {
      units: g.units === 'mph' ? 'mph' : 'kmh',
      fov: within(Number(g.fov), 40, 100, 60),
      volume: within(Number(g.volume), 0, 100, 50),
      mute: g.mute === true,
      sensitivity: within(Number(g.sensitivity), 0.5, 2, 1),
      deadZone: within(Number(g.deadZone), 0, 0.5, 0.08),
    };
  } catch { return { ...DEFAULT_GAME }; }
})();
// A speed in m/s as the settings' units show it: [number, unit].
export const speedIn = (kmh) => (game.units === 'mph' ? [kmh / 1.609344, 'mph'] : [kmh, 'km/h']);
// The game settings on `page` and `sound`.
export function applyGame(page, sound) {
  page?.set_fov(game.fov);
  sound?.setVolume(game.mute ? 0 : game.volume / 100);
}

// The player's paint (`#rrggbb`), kept from the menu's colour field.
export const paint = {
  get: () => (/^#[0-9a-f]{6}$/i.test(localStorage.getItem('hempster.paint') || '') ? localStorage.getItem('hempster.paint') : '#cc1409'),
  set: (hex) => localStorage.setItem('hempster.paint', hex),
};

// Keys: action -> key codes.
const DEFAULT_KEYS = {
  throttle: ['ArrowUp', 'KeyW'], brake: ['ArrowDown', 'KeyS'],
  left: ['ArrowLeft', 'KeyA'], right: ['ArrowRight', 'KeyD'],
  handbrake: ['Space'], down: ['KeyQ'], up: ['KeyE'], camera: ['KeyC'], menu: ['Escape'],
  autopilot: ['KeyP'], telemetry: ['KeyT'], mark: ['KeyM'], fullscreen: ['KeyF'],
  // The free camera: I / K ahead and back, J / L turn, U / O down and up.
  flyAhead: ['KeyI'], flyBack: ['KeyK'], flyLeft: ['KeyJ'], flyRight: ['KeyL'], flyUp: ['KeyO'], flyDown: ['KeyU'],
};
export const keys = structuredClone(DEFAULT_KEYS);
try {
  const saved = JSON.parse(localStorage.getItem('hempster.keys') || '{}');
  for (const [action, codes] of Object.entries(saved)) {
    if (action in keys && Array.isArray(codes) && codes.every((c) => typeof c === 'string')) keys[action] = codes;
  }
} catch { /* unreadable settings: the defaults */ }

const LABELS = {
  throttle: 'Throttle', brake: 'Brake', left: 'Steer left', right: 'Steer right', handbrake: 'Handbrake',
  down: 'Gear down', up: 'Gear up', camera: 'Camera', autopilot: 'Autopilot drives (local game)', telemetry: 'Telemetry panel', fullscreen: 'Full screen', mark: 'Mark a moment (watching online)', flyAhead: 'Free camera ahead', flyBack: 'Free camera back',
  flyLeft: 'Free camera left', flyRight: 'Free camera right', flyUp: 'Free camera up', flyDown: 'Free camera down',
};

// The pads' mapping, and the action being learnt (with every control's reading when it
// started).
export const padMap = loadPad();
let learning = null;
export const gamepads = () => [...(navigator.getGamepads ? navigator.getGamepads() : [])].filter((p) => p && p.connected);
function showPad() {
  const rows = Object.entries(PAD_LABELS).map(([action, label]) => {
    const b = document.createElement('button');
    b.id = `pad-${action}`;
    b.textContent = learning?.action === action ? `${label}: move it now…` : `${label}: ${describe(padMap[action])}`;
    b.onclick = () => {
      learning = { action, rest: snapshot(gamepads()) };
      showPad();
      const watch = () => {
        if (!learning || learning.action !== action) return;
        const found = learn(action, learning.rest, gamepads());
        if (found) {
          padMap[action] = found;
          savePad(padMap);
          learning = null;
          showPad();
        } else {
          requestAnimationFrame(watch);
        }
      };
      requestAnimationFrame(watch);
    };
    return b;
  });
  $('pad-bindings').replaceChildren(...rows);
}
addEventListener('keydown', (e) => {
  if (learning && e.code === 'Escape') { learning = null; showPad(); }
});

// The key being remapped: the next key pressed is its new one (Esc keeps the old).
let remapping = null;
function showBindings() {
  const rows = Object.entries(LABELS).map(([action, label]) => {
    const b = document.createElement('button');
    b.id = `bind-${action}`;
    b.textContent = remapping === action ? `${label}: press a key…` : `${label}: ${keys[action].join(', ')}`;
    b.onclick = () => { remapping = action; showBindings(); };
    return b;
  });
  $('bindings').replaceChildren(...rows);
}
addEventListener('keydown', (e) => {
  if (!remapping) return;
  e.preventDefault();
  e.stopImmediatePropagation();
  if (e.code !== 'Escape') {
    keys[remapping] = [e.code];
    localStorage.setItem('hempster.keys', JSON.stringify(keys));
  }
  remapping = null;
  showBindings();
}, true);

// The menu's settings panels; `changed` is called when a game setting changes.
let onGameChange = null;
export function settingsPanels(changed) {
  onGameChange = changed;
  showBindings();
  showPad();
  $('pad-reset').onclick = () => {
    Object.assign(padMap, structuredClone(DEFAULT_PAD));
    localStorage.removeItem('hempster.pad');
    learning = null;
    showPad();
  };
  $('keys-reset').onclick = () => {
    Object.assign(keys, structuredClone(DEFAULT_KEYS));
    localStorage.removeItem('hempster.keys');
    showBindings();
  };
  $('display-gpu').value = display.gpu;
  $('display-shadows').checked = display.shadows;
  $('display-scenery').checked = display.scenery;
  $('display-scale').value = String(display.scale);
  $('display-telemetry').checked = display.telemetry;
  const saveDisplay = () => {
    display.gpu = $('display-gpu').value;
    display.shadows = $('display-shadows').checked;
    display.scenery = $('display-scenery').checked;
    display.scale = Number($('display-scale').value);
    display.telemetry = $('display-telemetry').checked;
    localStorage.setItem('hempster.display', JSON.stringify(display));
  };
  for (const id of ['display-gpu', 'display-shadows', 'display-scenery', 'display-scale', 'display-telemetry']) $(id).onchange = saveDisplay;
  const fields = { units: 'game-units', fov: 'game-fov', volume: 'game-volume', mute: 'game-mute', sensitivity: 'game-sensitivity', deadZone: 'game-deadzone' };
  for (const [key, id] of Object.entries(fields)) {
    const el = $(id);
    if (el.type === 'checkbox') el.checked = game[key]; else el.value = String(game[key]);
    el.onchange = () => {
      game[key] = el.type === 'checkbox' ? el.checked : key === 'units' ? el.value : Number(el.value);
      localStorage.setItem('hempster.game', JSON.stringify(game));
      onGameChange?.();
    };
  }
  for (const aid of ['abs', 'traction', 'automatic']) {
    const box = $(`driving-${aid}`);
    box.checked = driving[aid];
    box.onchange = () => {
      driving[aid] = box.checked;
      localStorage.setItem('hempster.driving', JSON.stringify(driving));
    };
  }
}

// The canvas's pixels: the window's (up to twice its CSS size on dense screens) times the
// resolution setting. True when they changed.
export function sizeCanvas(canvas) {
  const scale = Math.min(devicePixelRatio || 1, 2) * display.scale;
  const w = Math.max(1, Math.floor(canvas.clientWidth * scale));
  const h = Math.max(1, Math.floor(canvas.clientHeight * scale));
  if (w === canvas.width && h === canvas.height) return false;
  canvas.width = w;
  canvas.height = h;
  return true;
}
