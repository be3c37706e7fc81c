// The telemetry panel: the followed car's channels plotted with uPlot (served with the page,
// loaded when the panel first opens), a g-g diagram, two laps by distance with the lap
// delta, and a map of the car's path coloured by a channel with the braking points.
//
// The samples come from the page (`Page.telemetry_rows`, `telemetry_info`: see
// web-client/src/page/mod.rs): every tick of a local race or a replay, and once a frame
// online. Live, the plots show the last `WINDOW_S` seconds; over a replay they span the whole
// race with the playback's place as a line, and a click on a plot jumps there.
import { $, saveFile, trackOutline } from './ui.js';

// Seconds a live plot spans, and the g-g diagram's trail.
const WINDOW_S = 30;
const GG_S = 10;
// Samples the panel keeps (a live race's older ones go): 20 minutes at 120 Hz.
const KEEP = 20 * 60 * 120;
// Distance step two laps are compared at, m.
const STEP_M = 5;
// Page time between redraws of the plots, ms, at least: the samples arrive at 120 Hz, the
// plots are drawn at most 10 times a second, and less often where drawing them takes long
// (SwiftShader): they take at most a tenth of the page's time. The two laps and the map
// change slowly and are drawn a third as often.
const REDRAW_MS = 100;
const SHARE = 0.1;

const COLOURS = ['#ffd75e', '#ff6b5e', '#5ec8ff', '#8fff5e'];
const WHEELS = ['fl', 'fr', 'rl', 'rr'];

let uPlotLoading = null;
function loadUPlot() {
  if (!uPlotLoading) {
    uPlotLoading = new Promise((ok, fail) => {
      const css = Object.assign(document.createElement('link'), { rel: 'stylesheet', href: 'uPlot.min.css' });
      document.head.append(css);
      const script = Object.assign(document.createElement('script'), { src: 'uPlot.iife.min.js' });
      script.onload = () => ok(window.uPlot);
      script.onerror = () => fail(new Error('the plotting library did not load'));
      document.head.append(script);
    });
  }
  return uPlotLoading;
}

// Runs `make` with every 2D canvas it creates drawn by the CPU (`willReadFrequently`): the
// plots are small and change a few times a second, and where there is no GPU (SwiftShader)
// an accelerated 2D canvas is rasterized on the same cores as the 3D picture, which then
// drew at a third of its frame rate with the panel open.
function onTheCpu(make) {
  const get = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function getContext(kind, options) {
    return get.call(this, kind, kind === '2d' ? { ...options, willReadFrequently: true } : options);
  };
  try {
    return make();
  } finally {
    HTMLCanvasElement.prototype.getContext = get;
  }
}

export class Telemetry {
  // `page` plays `mode` (`local`, `online`, `replay`); `hz` ticks a second; `seek(tick)`
  // jumps a replay.
  constructor(page, mode, hz, seek) {
    this.page = page;
    this.mode = mode;
    this.hz = hz;
    this.seek = seek;
    this.open = false;
    this.plots = null;
    this.lastDraw = -Infinity;
    this.lastSlow = -Infinity;
    // What a redraw took last, ms.
    this.cost = 0;
    this.reset(null);
  }

  reset(car) {
    const info = JSON.parse(this.page.telemetry_info());
    this.names = info.channels.map((c) => c[0]);
    this.units = info.channels.map((c) => c[1]);
    this.at = Object.fromEntries(this.names.map((n, k) => [n, k]));
    this.cols = this.names.map(() => []);
    this.counts = this.names.map(() => 0);
    this.next = 0;
    this.car = car;
    this.info = info;
  }

  async toggle(on = !this.open) {
    this.open = on;
    $('telemetry').hidden = !on;
    if (on && !this.plots) {
      try {
        const uPlot = await loadUPlot();
        onTheCpu(() => this.build(uPlot));
      } catch (e) {
        $('tm-status').textContent = `No plots: ${e.message || e}`;
      }
    }
  }

  // Takes the samples that came since the last frame.
  pull() {
    const info = JSON.parse(this.page.telemetry_info());
    if (info.car !== this.car || info.next < this.next) this.reset(info.car);
    this.info = info;
    const n = this.names.length;
    for (;;) {
      const rows = this.page.telemetry_rows(Math.max(this.next, info.first));
      if (!rows.length) break;
      for (let r = 0; r < rows.length; r += n) {
        for (let c = 0; c < n; c++) {
          const v = rows[r + c];
          const ok = Number.isFinite(v);
          this.cols[c].push(ok ? v : null);
          if (ok) this.counts[c]++;
        }
      }
      this.next = Math.max(this.next, info.first) + rows.length / n;
      if (rows.length / n < 7200) break;
    }
    const over = this.cols[0].length - KEEP;
    if (over > 0) {
      for (const [c, col] of this.cols.entries()) {
        this.counts[c] -= col.slice(0, over).filter((v) => v != null).length;
        col.splice(0, over);
      }
    }
  }

  // What `window.hempster.telemetry()` gives: what the panel plots (the samples so far,
  // taken now: a closed panel takes none each frame).
  describe() {
    this.pull();
    return {
      open: this.open,
      car: this.car,
      progress: this.info.progress,
      reference: this.info.reference,
      // Where a replay's plots draw the playback's line, s.
      cursor_s: this.cursor ?? null,
      // What the last redraw of the plots took, ms.
      redraw_ms: this.cost,
      channels: this.names.map((name, k) => ({
        name,
        unit: this.units[k],
        samples: this.counts[k],
        latest: this.latest(k),
        max: this.cols[k].reduce((m, v) => (v != null && (m == null || v > m) ? v : m), null),
      })),
    };
  }

  latest(k) {
    const col = this.cols[k];
    for (let i = col.length - 1; i >= 0; i--) if (col[i] != null) return col[i];
    return null;
  }

  col(name) { return this.cols[this.at[name]]; }

  build(uPlot) {
    const box = $('tm-plots');
    const width = Math.max(240, box.clientWidth - 8);
    const height = 84;
    const time = (title, series, extra = {}) => {
      const el = document.createElement('div');
      el.className = 'tm-plot';
      box.append(el);
      const plot = new uPlot({
        title, width, height,
        legend: { show: true, live: false },
        cursor: { drag: { x: false, y: false } },
        scales: { x: { time: false } },
        axes: [{ stroke: '#aab', grid: { stroke: '#333' }, size: 24 }, { stroke: '#aab', grid: { stroke: '#333' }, size: 44, ...extra.axis }],
        series: [{ label: 's' }, ...series.map(([label, colour]) => ({ label, stroke: colour, width: 1.2, points: { show: false } }))],
        hooks: { draw: [(u) => this.cursorLine(u)] },
      }, [[], ...series.map(() => [])], el);
      // Over a replay a click jumps there.
      plot.over.addEventListener('click', (e) => {
        if (this.mode !== 'replay') return;
        const t = plot.posToVal(e.offsetX, 'x');
        if (Number.isFinite(t)) this.seek(Math.round(t * this.hz));
      });
      return { plot, keys: series.map((s) => s[2]) };
    };
    const wheels = (prefix) => WHEELS.map((w, k) => [w.toUpperCase(), COLOURS[k], `${prefix}_${w}`]);
    this.plots = [
      time('Speed, km/h', [['speed', COLOURS[0], 'speed']]),
      time('Throttle, brake, steering, %', [['throttle', '#8fff5e', 'throttle'], ['brake', '#ff6b5e', 'brake'], ['steering', '#5ec8ff', 'steering']]),
      time('Engine, rpm', [['rpm', COLOURS[0], 'rpm']]),
      time('Gear', [['gear', '#d0d0ff', 'gear']]),
      time('Slip angle, °', wheels('slip_angle')),
      time('Slip ratio', wheels('slip_ratio')),
      time('Vertical load, kN', wheels('load')),
      time('Yaw rate, °/s', [['yaw', '#d0d0ff', 'yaw_rate']]),
    ];
    // The g-g diagram: the last seconds' accelerations, sideways against along, inside the
    // circle of 1 g.
    const gg = document.createElement('div');
    gg.className = 'tm-plot';
    box.append(gg);
    const circle = (u) => {
      const ctx = u.ctx;
      ctx.save();
      ctx.strokeStyle = '#777';
      ctx.beginPath();
      const cx = u.valToPos(0, 'x', true);
      const cy = u.valToPos(0, 'y', true);
      const rx = Math.abs(u.valToPos(1, 'x', true) - cx);
      const ry = Math.abs(u.valToPos(1, 'y', true) - cy);
      ctx.ellipse(cx, cy, rx, ry, 0, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.restore();
    };
    this.gg = new uPlot({
      title: 'g-g: sideways (left +) and along, g', mode: 2, width: Math.min(width, 220), height: 200,
      legend: { show: false }, cursor: { show: false },
      scales: { x: { time: false, auto: false, range: [-2, 2] }, y: { auto: false, range: [-2, 2] } },
      axes: [{ stroke: '#aab', grid: { stroke: '#333' }, size: 24 }, { stroke: '#aab', grid: { stroke: '#333' }, size: 30 }],
      series: [{}, { stroke: COLOURS[0], fill: COLOURS[0], paths: uPlot.paths.points(), points: { show: true, size: 3 },
        facets: [{ scale: 'x', auto: false }, { scale: 'y', auto: false }] }],
      hooks: { drawClear: [circle] },
    }, [null, [[], []]], gg);
    // Two laps by distance: this lap (or the one at the replay's place) against the best
    // (or the ghost's), and the time between them.
    const laps = document.createElement('div');
    laps.className = 'tm-plot';
    box.append(laps);
    this.laps = new uPlot({
      title: 'This lap against the best, by distance (m)', width, height: 110,
      legend: { show: true, live: false }, cursor: { drag: { x: false, y: false } },
      scales: { x: { time: false }, delta: {} },
      axes: [{ stroke: '#aab', grid: { stroke: '#333' }, size: 24 }, { stroke: '#aab', grid: { stroke: '#333' }, size: 44 },
        { scale: 'delta', side: 1, stroke: '#aab', grid: { show: false }, size: 40 }],
      series: [{ label: 'm' }, { label: 'this lap, km/h', stroke: COLOURS[0], width: 1.2 }, { label: 'best, km/h', stroke: '#888', width: 1.2 },
        { label: 'delta, s', stroke: '#ff6b5e', scale: 'delta', width: 1.2 }],
    }, [[], [], [], []], laps);
    // The map's canvas too is made only now: a closed panel adds nothing to the page.
    $('tm-map-box').replaceChildren(Object.assign(document.createElement('canvas'), { id: 'tm-map', width: 380, height: 240 }));
    $('tm-status').textContent = '';
  }

  // The playback's place on a replay's plot.
  cursorLine(u) {
    if (this.mode !== 'replay' || this.cursor == null) return;
    const x = u.valToPos(this.cursor, 'x', true);
    const ctx = u.ctx;
    ctx.save();
    ctx.strokeStyle = '#fff';
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(x, u.bbox.top);
    ctx.lineTo(x, u.bbox.top + u.bbox.height);
    ctx.stroke();
    ctx.restore();
  }

  // Each frame, with the page's state `s`.
  frame(s, now) {
    this.cursor = s.tick / this.hz;
    // Closed, it takes nothing: the page keeps the samples, and opening takes them all.
    if (!this.open || !this.plots) return;
    this.pull();
    const every = Math.max(REDRAW_MS, this.cost / SHARE);
    if (now - this.lastDraw < every) return;
    this.lastDraw = now;
    const t = this.col('time');
    if (!t.length) return;
    const began = performance.now();
    // Live: the last seconds; a replay: the whole race.
    const lo = this.mode === 'replay' ? 0 : t.findIndex((v) => v >= t[t.length - 1] - WINDOW_S);
    const x = t.slice(lo);
    for (const { plot, keys } of this.plots) {
      plot.setData([x, ...keys.map((k) => this.col(k).slice(lo))]);
    }
    this.drawGg(t);
    if (now - this.lastSlow >= 3 * every) {
      this.lastSlow = now;
      this.drawLaps(t);
      drawMap($('tm-map'), this, $('tm-colour').value);
    }
    // uPlot draws in a microtask after setData: this one runs after those.
    queueMicrotask(() => { this.cost = performance.now() - began; });
    const progress = this.info.progress;
    $('tm-status').textContent = this.mode === 'replay' && progress < 1 ? `Reading the race: ${Math.round(progress * 100)} %` : '';
  }

  // The index range of the samples of the lap in progress at time `at` (the latest live).
  lapRange(t, at) {
    const lap = this.col('lap');
    let i = t.length - 1;
    if (at != null) while (i > 0 && t[i] > at) i--;
    const n = lap[i];
    let a = i;
    let b = i;
    while (a > 0 && lap[a - 1] === n) a--;
    while (b < t.length - 1 && lap[b + 1] === n) b++;
    return n == null ? [i, i] : [a, b];
  }

  drawGg(t) {
    const end = this.mode === 'replay' ? this.index(t, this.cursor) : t.length - 1;
    const from = this.index(t, t[end] - GG_S);
    const lat = this.col('accel_lat').slice(from, end + 1);
    const long = this.col('accel_long').slice(from, end + 1);
    this.gg.setData([null, [lat, long]]);
  }

  drawLaps(t) {
    const [a, b] = this.lapRange(t, this.mode === 'replay' ? this.cursor : null);
    const dist = this.col('distance');
    const speed = this.col('speed');
    const delta = this.col('delta');
    const ref = this.page.telemetry_reference();
    const length = Math.max(dist[b] || 0, ref.length ? ref[ref.length - 2] : 0);
    const n = Math.floor(length / STEP_M) + 1;
    const xs = Array.from({ length: n }, (_, k) => k * STEP_M);
    const mine = new Array(n).fill(null);
    const gap = new Array(n).fill(null);
    for (let i = a; i <= b; i++) {
      if (dist[i] == null) continue;
      const k = Math.floor(dist[i] / STEP_M);
      if (k < n) { mine[k] = speed[i]; gap[k] = delta[i]; }
    }
    const best = new Array(n).fill(null);
    for (let i = 0; i < ref.length; i += 2) {
      const k = Math.floor(ref[i] / STEP_M);
      if (k < n && best[k] == null) best[k] = ref[i + 1];
    }
    this.laps.setData([xs, mine, best, gap]);
  }

  // The last index of `t` at or before `at`.
  index(t, at) {
    let lo = 0;
    let hi = t.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (t[mid] <= at) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  // The lap of the followed car at state `s`'s tick (1 for the first; 0 before Go).
  latestLap(s) {
    this.pull();
    const t = this.col('time');
    if (!t.length || !s) return 0;
    const i = this.index(t, s.tick / this.hz);
    return this.col('lap')[i] ?? 0;
  }

  // The followed car's samples as a CSV file: all of them, or only lap `lap`.
  download(lap) {
    const text = this.page.telemetry_csv(lap);
    saveFile(`hempster-telemetry-car${this.car ?? ''}${lap ? `-lap${lap}` : ''}.csv`, new Blob([text], { type: 'text/csv' }));
  }
}

// The map: the drive line, the followed car's path coloured by channel `by` (slow or low
// blue, fast or high yellow) and where it braked.
function drawMap(canvas, tm, by) {
  const line = tm.page.drive_line();
  if (!line.length) return;
  const { ctx, px, py } = trackOutline(canvas, line, tm);
  const xs = tm.col('x');
  const ys = tm.col('y');
  const values = tm.col(by);
  const brake = tm.col('brake');
  let [lo, hi] = [Infinity, -Infinity];
  for (const v of values) if (v != null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  // The path in a few colours, one stroke each (a stroke a segment is thousands), every
  // few samples.
  const BANDS = 12;
  const paths = Array.from({ length: BANDS }, () => new Path2D());
  const every = Math.max(1, Math.floor(xs.length / 4000));
  for (let i = every; i < xs.length; i += every) {
    if (xs[i] == null || xs[i - every] == null || values[i] == null) continue;
    const f = hi > lo ? (values[i] - lo) / (hi - lo) : 0;
    const path = paths[Math.min(BANDS - 1, Math.floor(f * BANDS))];
    path.moveTo(px(xs[i - every]), py(ys[i - every]));
    path.lineTo(px(xs[i]), py(ys[i]));
  }
  ctx.lineWidth = 2.5;
  for (const [k, path] of paths.entries()) {
    const f = (k + 0.5) / BANDS;
    ctx.strokeStyle = `hsl(${220 - f * 170}, 90%, ${45 + f * 15}%)`;
    ctx.stroke(path);
  }
  // Braking points: where the brake went past half.
  ctx.fillStyle = '#ff3b2e';
  for (let i = 1; i < xs.length; i++) {
    if (brake[i] != null && brake[i] >= 50 && !(brake[i - 1] >= 50) && xs[i] != null) {
      ctx.beginPath();
      ctx.arc(px(xs[i]), py(ys[i]), 3.5, 0, 2 * Math.PI);
      ctx.fill();
    }
  }
}
