// What the browser tests share: a `hempster serve` of their own on a free loopback port,
// Debian's Chromium with WebGPU on SwiftShader, and screenshots decoded with pngjs.
import { spawn } from 'node:child_process';
import { after, before } from 'node:test';
import { mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import pngjs from 'pngjs';
import { chromium } from 'playwright-core';

const { PNG } = pngjs;

// Headless Chromium 156 here needs SwiftShader for Vulkan and for ANGLE, and its WebGPU
// adapter only with --enable-unsafe-swiftshader; with ANGLE on Vulkan the canvas never
// reaches the screenshot. No background networking: this machine's network is closed.
export const CHROMIUM_ARGS = [
  '--no-sandbox', '--enable-unsafe-webgpu', '--enable-unsafe-swiftshader',
  '--enable-features=Vulkan', '--use-vulkan=swiftshader', '--use-angle=swiftshader', '--use-gl=angle',
  '--disable-quic', '--disable-background-networking', '--disable-component-update', '--disable-sync',
];

/** Starts the server binary (HEMPSTER_BIN) on the web folder (HEMPSTER_WEB), with `args`
 * added to `serve`'s; resolves to `{ url, stop }` once it prints its address. */
export function startServer(args = []) {
  const bin = process.env.HEMPSTER_BIN;
  const web = process.env.HEMPSTER_WEB;
  if (!bin || !web) throw new Error('HEMPSTER_BIN and HEMPSTER_WEB must be set (cargo xtask test sets them)');
  const data = mkdtempSync(join(tmpdir(), 'hempster-e2e-'));
  const child = spawn(bin, ['serve', '--bind', '127.0.0.1', '--port', '0', '--no-mdns', '--web', web, '--data-dir', data, ...args],
    { stdio: ['ignore', 'pipe', 'inherit'] });
  return new Promise((resolve, reject) => {
    let out = '';
    child.on('exit', (code) => reject(new Error(`the server exited (${code}) before serving:\n${out}`)));
    child.stdout.on('data', (chunk) => {
      out += chunk;
      const m = out.match(/http:\/\/127\.0\.0\.1:(\d+)\//);
      if (m) {
        child.removeAllListeners('exit');
        resolve({ url: `http://127.0.0.1:${m[1]}`, stop: () => child.kill('SIGKILL'), child });
      }
    });
  });
}

/** Chromium with WebGPU, or (`{ webgpu: false }`) as a browser without it: then the page
 * falls back to WebGL2 (ANGLE on SwiftShader). Each of `args` replaces the switch of the
 * same name (`--use-angle=vulkan` for `--use-angle=swiftshader`) or is added. */
export async function launch({ webgpu = true, args: extra = [] } = {}) {
  const base = webgpu
    ? CHROMIUM_ARGS
    : [...CHROMIUM_ARGS.filter((a) => a !== '--enable-unsafe-webgpu'), '--disable-features=WebGPU'];
  const name = (a) => a.split('=')[0];
  const args = [...base.filter((a) => !extra.some((e) => name(e) === name(a))), ...extra];
  return chromium.launch({ executablePath: process.env.CHROMIUM || '/usr/bin/chromium', args });
}

/** For a test file: a server of its own and one browser, started before its tests and
 * stopped after them; their handles are `env.server` and `env.browser` once started. */
export function serverAndBrowser() {
  const env = {};
  before(async () => {
    env.server = await startServer();
    env.browser = await launch();
  });
  after(async () => {
    await env.browser?.close();
    env.server?.stop();
  });
  return env;
}

/** A new page of `browser`, 800 by 450, whose errors and console errors are printed. */
export async function openPage(browser) {
  const page = await browser.newPage({ viewport: { width: 800, height: 450 } });
  page.on('pageerror', (e) => console.log('page error:', e.message));
  page.on('console', (m) => { if (m.type() === 'error' && !m.text().includes('favicon')) console.log('console:', m.text()); });
  return page;
}

/** With a local race `page` on the grid: puts the sun ahead and to the left of the
 * player's car, 45 degrees up (its shadow falls behind and to the right, towards the chase
 * camera), holds the simulation, and measures a screenshot: the sky's colour at the top
 * (`sky`, three [r, g, b]), the luminance of the ground in the car's shadow (`shadow`), of
 * the lit road beside it (`lit`), and of the shadow's spot with shadows off
 * (`unshadowed`). Lets the race go on again. `shot` names a file for E2E_SHOTS. */
export async function measureShadow(page, shot = 'shadow') {
  await page.evaluate(() => {
    const s = window.hempster.state();
    const h = s.cars[s.player].heading;
    const fwd = [-Math.sin(h), Math.cos(h)];
    const left = [-fwd[1], fwd[0]];
    const e = Math.PI / 4, a = Math.PI / 6;
    window.hempster.sun(
      Math.cos(e) * (fwd[0] * Math.cos(a) + left[0] * Math.sin(a)),
      Math.cos(e) * (fwd[1] * Math.cos(a) + left[1] * Math.sin(a)),
      Math.sin(e));
    window.hempster.pause(true);
  });
  await waitFrames(page, 4);
  const probe = await page.evaluate(() => window.hempster.probe());
  const png = await page.screenshot();
  if (process.env.E2E_SHOTS) (await import('node:fs')).writeFileSync(`${process.env.E2E_SHOTS}/${shot}.png`, png);
  const picture = decodePng(png);
  const sky = [0.2, 0.5, 0.8].map((x) => picture.at(x, 0.04));
  const shadow = luminance(picture, ...probe.shadow);
  const lit = luminance(picture, ...probe.lit);
  const grain = spread(picture, ...probe.lit);
  // The same frame without shadows: that pixel is lit road.
  await page.evaluate(() => window.hempster.shadows(false));
  await waitFrames(page, 4);
  const unshadowed = luminance(decodePng(await page.screenshot()), ...probe.shadow);
  await page.evaluate(() => { window.hempster.shadows(true); window.hempster.pause(false); });
  return { sky, shadow, lit, grain, unshadowed, probe };
}

/** A PNG screenshot as `{ width, height, data, at(x, y) }`: `data` its RGBA bytes row by
 * row, `at` taking fractions of the size and giving [r, g, b] in 0..255. pngjs decodes it
 * (to RGBA, whatever the file's colour type). */
export function decodePng(buf) {
  const { width, height, data } = PNG.sync.read(buf);
  const at = (fx, fy) => {
    const x = Math.min(width - 1, Math.max(0, Math.round(fx * (width - 1))));
    const y = Math.min(height - 1, Math.max(0, Math.round(fy * (height - 1))));
    const i = (y * width + x) * 4;
    return [data[i], data[i + 1], data[i + 2]];
  };
  return { width, height, data, at };
}

/** Mean luminance of a 5x5 pixel patch around a point given in fractions. */
export function luminance(png, fx, fy) {
  let sum = 0;
  for (let dy = -2; dy <= 2; dy++) {
    for (let dx = -2; dx <= 2; dx++) {
      const [r, g, b] = png.at(fx + dx / png.width, fy + dy / png.height);
      sum += 0.2126 * r + 0.7152 * g + 0.0722 * b;
    }
  }
  return sum / 25;
}

/** Standard deviation of the luminance over a 9x9 pixel patch around a point given in
 * fractions: how much texture a lit, flat patch shows. */
export function spread(png, fx, fy) {
  const values = [];
  for (let dy = -4; dy <= 4; dy++) {
    for (let dx = -4; dx <= 4; dx++) {
      const [r, g, b] = png.at(fx + dx / png.width, fy + dy / png.height);
      values.push(0.2126 * r + 0.7152 * g + 0.0722 * b);
    }
  }
  const mean = values.reduce((a, b) => a + b, 0) / values.length;
  return Math.sqrt(values.reduce((a, v) => a + (v - mean) ** 2, 0) / values.length);
}

/** `window.hempster.state()` of `page`. */
export const state = (page) => page.evaluate(() => window.hempster.state());

/** `window.hempster.drawn()` of `page`: the state the last frame drawn showed. */
export const drawn = (page) => page.evaluate(() => window.hempster.drawn());

/** Polls `page`'s state (or what `read` reads of it) until `check` holds; fails saying
 * `what` after `ms`. */
export async function waitFor(page, what, check, ms = 30000, read = state) {
  const until = Date.now() + ms;
  for (;;) {
    const s = await read(page);
    if (check(s)) return s;
    if (Date.now() > until) throw new Error(`${what}: not within ${ms} ms; last ${JSON.stringify(s).slice(0, 600)}`);
    await page.waitForTimeout(150);
  }
}

/** Waits until `page`'s simulation has run `ticks` more ticks (120 a second of race time),
 * however slowly the page draws: tests wait on the game's clock, not the wall's. */
export async function waitTicks(page, ticks, ms = 120000) {
  const from = (await state(page)).tick;
  return waitFor(page, `${ticks} ticks after ${from}`, (s) => s.tick >= from + ticks, ms);
}

/** Waits until a frame `page` drew showed tick `tick` or later: the state a frame was drawn
 * from lags the live one by a frame or more on a slow page. */
export async function waitDrawnTick(page, tick, ms = 120000) {
  return waitFor(page, `a frame drawn at tick ${tick}`, (s) => s.tick >= tick, ms, drawn);
}

/** Waits until `page` has drawn `frames` more frames (`gpu_frames`): a picture set up now is
 * on the canvas, however slowly the page draws. */
export async function waitFrames(page, frames, ms = 60000) {
  const from = (await state(page)).gpu_frames;
  return waitFor(page, `${frames} frames after ${from}`, (s) => s.gpu_frames >= from + frames, ms);
}
