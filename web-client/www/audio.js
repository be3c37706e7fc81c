// The car's sounds in WebAudio: the engine (a sawtooth at the firing frequency and a sine
// an octave below, through a low-pass that opens with the throttle), tyre squeal (filtered
// noise following the slip) and impacts (a short burst of low noise). The context starts on
// the first key or click, as browsers require.

const CYLINDERS = 6;

export class Sound {
  constructor() {
    this.ctx = null;
    this.level = { engine_hz: 0, engine_gain: 0, squeal_gain: 0, impacts: 0, last_knock: 0 };
    this.lastImpact = 0;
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
    master.gain.value = 0.5;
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
    this.master = master;
  }

  /** Follows the player's car: `rpm`, `throttle` 0..1, `slip` 0..1, `impact` m/s. */
  update(rpm, throttle, slip, impact) {
    const hz = Math.max(rpm, 300) / 60 * CYLINDERS / 2;
    const engineGain = 0.15 + 0.35 * throttle;
    const squeal = slip > 0.35 ? Math.min(1, (slip - 0.35) / 0.65) * 0.6 : 0;
    this.level.engine_hz = hz;
    this.level.engine_gain = engineGain;
    this.level.squeal_gain = squeal;
    if (!this.ctx) return;
    const t = this.ctx.currentTime;
    this.saw.frequency.setTargetAtTime(hz, t, 0.02);
    this.sub.frequency.setTargetAtTime(hz / 2, t, 0.02);
    this.filter.frequency.setTargetAtTime(400 + 3600 * throttle, t, 0.05);
    this.engineGain.gain.setTargetAtTime(engineGain * 0.3, t, 0.05);
    this.squealGain.gain.setTargetAtTime(squeal, t, 0.03);
    // A new knock (a rise, not the fading tail of the last one) plays a burst.
    if (impact > 1 && impact > this.lastImpact * 1.2) this.knock(Math.min(1, impact / 10));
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

  /** What is playing, for `window.hempster.audio()`. */
  state() {
    return { running: !!this.ctx && this.ctx.state === 'running', ...this.level };
  }
}
