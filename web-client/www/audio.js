// The cars' sounds in WebAudio: the followed car's engine (a sawtooth at the firing
// frequency and a sine an octave below, through a low-pass that opens with the throttle),
// tyre squeal (filtered noise following the slip), wind and the tyres' roar on the road
// (noise rising with the speed) and impacts (a short burst of low noise);
// and the other cars' engines, each through a panner placed where the car is, heard from
// the followed car. The context starts on the first key or click, as browsers require.

const CYLINDERS = 6;
// Other cars heard at once: the nearest this many (each voice costs two oscillators).
const MAX_VOICES = 6;
// A car this far away is heard at full level, m; twice as far at half (inverse distance).
const REF_DISTANCE = 8;
// Farther than this a car is not heard at all, m.
const MAX_DISTANCE = 400;

const firingHz = (rpm) => Math.max(rpm, 300) / 60 * CYLINDERS / 2;
// Whether a car's `impact` (m/s, fading) after `last` the frame before is a new knock: a
// rise over 1 m/s, not the fading tail of the last one. The sound and the pad's rumble
// both follow it.
export const newKnock = (impact, last) => impact > 1 && impact > last * 1.2;
// Wind and road are at their loudest from this speed, km/h: wind rises with the square of
// the speed (its pressure), the road's roar with the speed.
const LOUDEST_KMH = 250;
export const windGain = (kmh) => 0.35 * Math.min(1, (kmh / LOUDEST_KMH) ** 2);
export const roadGain = (kmh) => 0.12 * Math.min(1, kmh / LOUDEST_KMH);

export class Sound {
  constructor() {
    this.ctx = null;
    this.level = { engine_hz: 0, engine_gain: 0, squeal_gain: 0, wind_gain: 0, road_gain: 0, impacts: 0, last_knock: 0, voices: [] };
    this.lastImpact = 0;
    // Car id -> its voice (oscillators, gain, panner).
    this.voices = new Map();
    // The master volume (0 to 1) the settings give; muted is 0.
    this.volume = 0.5;
  }

  /** The settings' master volume, 0 to 1 (0: muted). */
  setVolume(v) {
    this.volume = Math.max(0, Math.min(1, v));
    this.level.volume = this.volume;
    if (this.ctx && !this.level.hushed) this.master.gain.setTargetAtTime(this.volume, this.ctx.currentTime, 0.05);
  }

  /** Starts the context (call from a user gesture). */
  start() {
    if (this.ctx) {
      if (this.ctx.state === 'suspended') this.ctx.resume();
      return;
    }
    const ctx = new AudioContext();
    this.ctx = ctx;
    const master = ctx.createGain();
    master.gain.value = this.level.hushed ? 0 : this.volume;
    master.connect(ctx.destination);

    this.filter = ctx.createBiquadFilter();
    this.filter.type = 'lowpass';
    this.engineGain = ctx.createGain();
    this.engineGain.gain.value = 0;
    this.filter.connect(this.engineGain).connect(master);
    this.saw = ctx.createOscillator();
    this.saw.type = 'sawtooth';
    this.sub = ctx.createOscillator();
    this.sub.type = 'sine';
    const subGain = ctx.createGain();
    subGain.gain.value = 0.6;
    this.saw.connect(this.filter);
    this.sub.connect(subGain).connect(this.filter);
    this.saw.start();
    this.sub.start();

    // Two seconds of white noise, looped, for the squeal and the knocks.
    const noise = ctx.createBuffer(1, ctx.sampleRate * 2, ctx.sampleRate);
    const data = noise.getChannelData(0);
    for (let i = 0; i < data.length; i++) data[i] = Math.random() * 2 - 1;
    this.noise = noise;
    const squealSource = ctx.createBufferSource();
    squealSource.buffer = noise;
    squealSource.loop = true;
    const band = ctx.createBiquadFilter();
    band.type = 'bandpass';
    band.frequency.value = 1400;
    band.Q.value = 6;
    this.squealGain = ctx.createGain();
    this.squealGain.gain.value = 0;
    squealSource.connect(band).connect(this.squealGain).connect(master);
    squealSource.start();
    // Wind: the noise through a low-pass that opens with the speed; the road: a low band.
    const loop = () => Object.assign(ctx.createBufferSource(), { buffer: noise, loop: true });
    const windSource = loop();
    this.windFilter = Object.assign(ctx.createBiquadFilter(), { type: 'lowpass' });
    this.windFilter.frequency.value = 300;
    this.windGain = ctx.createGain();
    this.windGain.gain.value = 0;
    windSource.connect(this.windFilter).connect(this.windGain).connect(master);
    windSource.start(0, 0.7);
    const roadSource = loop();
    const roadBand = Object.assign(ctx.createBiquadFilter(), { type: 'bandpass' });
    roadBand.frequency.value = 180;
    roadBand.Q.value = 1.5;
    this.roadGain = ctx.createGain();
    this.roadGain.gain.value = 0;
    roadSource.connect(roadBand).connect(this.roadGain).connect(master);
    roadSource.start(0, 1.3);
    this.master = master;
  }

  /** Follows the player's car: `rpm`, `throttle` 0..1, `slip` 0..1, `impact` m/s,
   * `kmh` its speed. */
  update(rpm, throttle, slip, impact, kmh = 0) {
    const hz = firingHz(rpm);
    const engineGain = 0.15 + 0.35 * throttle;
    const squeal = slip > 0.35 ? Math.min(1, (slip - 0.35) / 0.65) * 0.6 : 0;
    this.level.engine_hz = hz;
    this.level.engine_gain = engineGain;
    this.level.squeal_gain = squeal;
    this.level.wind_gain = windGain(kmh);
    this.level.road_gain = roadGain(kmh);
    if (!this.ctx) return;
    const t = this.ctx.currentTime;
    this.saw.frequency.setTargetAtTime(hz, t, 0.02);
    this.sub.frequency.setTargetAtTime(hz / 2, t, 0.02);
    this.filter.frequency.setTargetAtTime(400 + 3600 * throttle, t, 0.05);
    this.engineGain.gain.setTargetAtTime(engineGain * 0.3, t, 0.05);
    this.squealGain.gain.setTargetAtTime(squeal, t, 0.03);
    this.windGain.gain.setTargetAtTime(this.level.wind_gain, t, 0.1);
    this.windFilter.frequency.setTargetAtTime(300 + 12 * kmh, t, 0.1);
    this.roadGain.gain.setTargetAtTime(this.level.road_gain, t, 0.1);
    if (newKnock(impact, this.lastImpact)) this.knock(Math.min(1, impact / 10));
    this.lastImpact = impact;
  }

  knock(strength) {
    this.level.impacts += 1;
    this.level.last_knock = strength;
    const ctx = this.ctx;
    const src = ctx.createBufferSource();
    src.buffer = this.noise;
    const low = ctx.createBiquadFilter();
    low.type = 'lowpass';
    low.frequency.value = 600;
    const gain = ctx.createGain();
    const t = ctx.currentTime;
    gain.gain.setValueAtTime(strength, t);
    gain.gain.exponentialRampToValueAtTime(0.001, t + 0.3);
    src.connect(low).connect(gain).connect(this.master);
    src.start(t, Math.random());
    src.stop(t + 0.35);
  }

  /** The other cars (`cars`: `{id, rpm, position}`, world metres, z up) heard from
   * `listener` (`{position, heading}`, heading rad anticlockwise from +y): the nearest
   * MAX_VOICES within MAX_DISTANCE, each from where it is. */
  others(listener, cars) {
    const [lx, ly, lz] = listener.position;
    const fwd = [-Math.sin(listener.heading), Math.cos(listener.heading)];
    const heard = cars
      .map((c) => ({ c, d: Math.hypot(c.position[0] - lx, c.position[1] - ly, c.position[2] - lz) }))
      .filter((h) => h.d < MAX_DISTANCE)
      .sort((a, b) => a.d - b.d)
      .slice(0, MAX_VOICES);
    // What the state reports: each voice's distance and side (+1 left, -1 right).
    this.level.voices = heard.map(({ c, d }) => {
      const dx = c.position[0] - lx, dy = c.position[1] - ly;
      const cross = fwd[0] * dy - fwd[1] * dx;
      return { id: c.id, distance_m: Math.round(d * 10) / 10, side: Math.abs(cross) < 0.5 ? 0 : Math.sign(cross), hz: firingHz(c.rpm) };
    });
    if (!this.ctx) return;
    const ctx = this.ctx;
    const t = ctx.currentTime;
    const l = ctx.listener;
    // The listener at the followed car, facing its way, z up: world axes as they are.
    if (l.positionX) {
      l.positionX.setValueAtTime(lx, t); l.positionY.setValueAtTime(ly, t); l.positionZ.setValueAtTime(lz, t);
      l.forwardX.setValueAtTime(fwd[0], t); l.forwardY.setValueAtTime(fwd[1], t); l.forwardZ.setValueAtTime(0, t);
      l.upX.setValueAtTime(0, t); l.upY.setValueAtTime(0, t); l.upZ.setValueAtTime(1, t);
    } else {
      l.setPosition(lx, ly, lz);
      l.setOrientation(fwd[0], fwd[1], 0, 0, 0, 1);
    }
    const wanted = new Set(heard.map((h) => h.c.id));
    for (const [id, v] of this.voices) {
      if (!wanted.has(id)) { v.saw.stop(); v.sub.stop(); v.panner.disconnect(); this.voices.delete(id); }
    }
    for (const { c } of heard) {
      let v = this.voices.get(c.id);
      if (!v) v = this.voice(c.id);
      const hz = firingHz(c.rpm);
      v.saw.frequency.setTargetAtTime(hz, t, 0.05);
      v.sub.frequency.setTargetAtTime(hz / 2, t, 0.05);
      v.panner.positionX.setValueAtTime(c.position[0], t);
      v.panner.positionY.setValueAtTime(c.position[1], t);
      v.panner.positionZ.setValueAtTime(c.position[2], t);
    }
  }

  voice(id) {
    const ctx = this.ctx;
    const saw = ctx.createOscillator();
    saw.type = 'sawtooth';
    const sub = ctx.createOscillator();
    sub.type = 'sine';
    const filter = ctx.createBiquadFilter();
    filter.type = 'lowpass';
    filter.frequency.value = 1500;
    const gain = ctx.createGain();
    gain.gain.value = 0.12;
    const panner = new PannerNode(ctx, { panningModel: 'equalpower', distanceModel: 'inverse',
      refDistance: REF_DISTANCE, maxDistance: MAX_DISTANCE, rolloffFactor: 1 });
    saw.connect(filter);
    sub.connect(filter);
    filter.connect(gain).connect(panner).connect(this.master);
    saw.start();
    sub.start();
    const v = { saw, sub, panner };
    this.voices.set(id, v);
    return v;
  }

  /** Silence (`on`) between races, or the cars heard again. */
  hush(on) {
    this.level.hushed = on;
    if (this.ctx) this.master.gain.setTargetAtTime(on ? 0 : this.volume, this.ctx.currentTime, 0.1);
  }

  /** What is playing, for `window.hempster.audio()`. */
  state() {
    return { running: !!this.ctx && this.ctx.state === 'running', ...this.level };
  }
}
