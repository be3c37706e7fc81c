// A study in a real browser: a participant's link opens the experiment's instructions, the
// run starts when they say so, the detection task's red light shows in the picture where its
// visual angle puts it and is answered with the space bar, and at the end the run goes to the
// server, which races it again and gives its rows in the results CSV. A condition's
// restricted visual field blacks out the picture's edges, a late picture is as many frames
// late as the condition says, and a blurred one is the sharp one blurred by the condition's
// visual angle.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { startServer, launch, openPage, state, waitFor, waitTicks, decodePng, luminance } from './harness.mjs';

// 16 s behind a lead car that brakes at 10 s; the red light 10 degrees out every 5 to 6 s,
// up for 4.5 s unless answered and answerable for as long (the page draws a few frames a
// second on SwiftShader, and a screenshot takes a while: a human's 2.5 s would be too
// short for the test's reading of the picture).
const SHORT = `
title = "Short test run"
track = "long_road"
car = "hatch"
duration_s = 16
instructions = "Follow the car ahead."
[traffic]
cars = [{ name = "lead", ahead_m = 40, desired_kmh = 50 }]
[[events]]
name = "lead brakes"
when = { kind = "time", s = 10 }
do = { kind = "lead_brakes", decel_m_s2 = 5, to_kmh = 20 }
[detection]
eccentricities_deg = [10]
interval_s = [5, 6]
shown_s = 4.5
answer_s = 4.5
[[conditions]]
name = "baseline"
[[conditions]]
name = "narrow"
visual = { field_deg = 6, contrast = 0.8 }
[[conditions]]
name = "late"
visual = { latency_frames = 3 }
[[conditions]]
name = "blurred"
visual = { blur_arcmin = 20 }
`;

let server, browser, page;

before(async () => {
  const dir = mkdtempSync(join(tmpdir(), 'hempster-experiments-'));
  writeFileSync(join(dir, 'short.toml'), SHORT);
  server = await startServer(['--experiments', dir]);
  browser = await launch();
  page = await openPage(browser);
});

after(async () => {
  await browser?.close();
  server?.stop();
});

// The reddest pixel within 8 px of (fx, fy) of the picture: [r, g, b].
function reddest(png, fx, fy) {
  let best = [0, 0, 0];
  for (let dy = -8; dy <= 8; dy += 2) {
    for (let dx = -8; dx <= 8; dx += 2) {
      const c = png.at(fx + dx / png.width, fy + dy / png.height);
      if (c[0] - c[1] > best[0] - best[1]) best = c;
    }
  }
  return best;
}

test('a participant reads the instructions, answers the detection task by key and the run lands in the results CSV', async () => {
  await page.goto(`${server.url}/?experiment=short&participant=P7&condition=baseline`);
  await page.evaluate(() => window.hempster.ready);
  // The instructions, and a run that holds still until the participant starts it.
  const panel = page.locator('#study');
  await panel.waitFor({ state: 'visible' });
  const text = await panel.innerText();
  assert.match(text, /Short test run/);
  assert.match(text, /Participant P7/);
  assert.match(text, /Follow the car ahead\./);
  assert.match(text, /space bar/);
  const held = await state(page);
  assert.equal(held.mode, 'study');
  assert.equal(held.study.started, false);
  await page.waitForTimeout(500);
  assert.equal((await state(page)).tick, held.tick, 'nothing moves before Start');
  await page.click('#study-start');
  await page.keyboard.down('ArrowUp');
  await waitTicks(page, 60);
  // The HUD: the road's limit (the default 80 km/h) and the run's clock.
  assert.equal(await page.locator('#limit').innerText(), '80');
  assert.match(await page.locator('#study-clock').innerText(), /\/ 0:16\.000$/);

  // Two stimuli: each is a red disc in the picture at its place, and the space bar answers it.
  let answered = 0;
  let seen = 0;
  for (let k = 0; k < 2; k++) {
    const up = await waitFor(page, `stimulus ${k + 1}`, (s) => s.study.stimulus, 120000);
    const shot = await page.locator('#view').screenshot();
    const png = decodePng(shot);
    if (process.env.E2E_SHOTS) writeFileSync(`${process.env.E2E_SHOTS}/study-stimulus-${k}.png`, shot);
    const still = await state(page);
    // Still up after the screenshot (it stays 4.5 s unless answered): the picture has it.
    if (still.study.stimulus?.x === up.study.stimulus.x) {
      seen++;
      const [r, g, b] = reddest(png, up.study.stimulus.x, 0.5);
      assert.ok(r > 180 && g < 80 && b < 80, `the red light at x ${up.study.stimulus.x.toFixed(3)}: ${[r, g, b]}`);
      // 10 degrees on the default screen (53 cm at 65 cm) is 0.216 of the width off centre.
      assert.ok(Math.abs(Math.abs(up.study.stimulus.x - 0.5) - 0.2162) < 0.002, JSON.stringify(up.study.stimulus));
    }
    await page.keyboard.press('Space');
    answered++;
    await waitFor(page, `stimulus ${k + 1} answered`, (s) => !s.study.stimulus && s.study.answers === answered, 60000);
  }
  assert.ok(seen > 0, 'a screenshot caught the red light');
  const over = await waitFor(page, 'the run is over', (s) => s.phase === 'over', 200000);
  await page.keyboard.up('ArrowUp');
  assert.ok(Math.abs(over.study.elapsed_s - 16) < 0.01, JSON.stringify(over.study));
  // The results screen: the run sent, raced again and kept.
  await page.locator('#results-verdict', { hasText: /saved|keep|answer/ }).waitFor({ timeout: 120000 });
  const verdict = await page.locator('#results-verdict').innerText();
  assert.match(verdict, /^Your run is saved \(run (\d+)\)\. Thank you\.$/, verdict);
  assert.match(await page.locator('#results-note').innerText(), /The run is over\./);
  const mine = await page.evaluate(() => window.hempster.studyResults());
  assert.ok(mine.detection.drt_hits >= 2, JSON.stringify(mine.detection));

  // The results CSV has the run's rows, and they are what the browser worked out.
  const csv = await (await fetch(`${server.url}/api/experiments/short/results.csv`)).text();
  const [header, ...rows] = csv.trim().split('\n');
  const cols = header.split(',');
  const at = (row, name) => row.split(',')[cols.indexOf(name)];
  assert.ok(['run', 'participant', 'condition', 'event', 'measure', 'value'].every((c) => cols.includes(c)), header);
  const run = rows.filter((r) => at(r, 'participant') === 'P7');
  assert.ok(run.length > 10 && run.every((r) => at(r, 'condition') === 'baseline'), csv);
  const value = (measure, event = '') => at(run.find((r) => at(r, 'measure') === measure && at(r, 'event') === event), 'value');
  assert.equal(Number(value('drt_hits')), mine.detection.drt_hits);
  assert.ok(Math.abs(Number(value('drt_mean_rt_s')) - mine.detection.drt_mean_rt_s) < 1e-6, csv);
  assert.ok(Math.abs(Number(value('sdlp_m')) - mine.run.sdlp_m) < 1e-6, csv);
  assert.ok(run.some((r) => at(r, 'event') === 'lead brakes'), 'the event has its rows');
});

test('a restricted visual field blacks out the edges of the picture and not its centre', async () => {
  await page.goto(`${server.url}/?experiment=short&participant=P8&condition=narrow`);
  await page.evaluate(() => window.hempster.ready);
  await page.locator('#study').waitFor({ state: 'visible' });
  await page.click('#study-start');
  await waitTicks(page, 30);
  const shot = await page.locator('#view').screenshot();
  if (process.env.E2E_SHOTS) writeFileSync(`${process.env.E2E_SHOTS}/study-narrow.png`, shot);
  const png = decodePng(shot);
  // 6 degrees clear and 5 more fading: at 800 px for 53 cm at 65 cm, 11 degrees is 190 px
  // from the centre. The edges are black (away from the HUD's text over the picture), the
  // road ahead is not.
  for (const [fx, fy] of [[0.02, 0.5], [0.98, 0.5], [0.25, 0.05], [0.75, 0.05], [0.5, 0.97]]) {
    assert.ok(luminance(png, fx, fy) < 2, `black at ${fx}, ${fy}: ${luminance(png, fx, fy)}`);
  }
  assert.ok(luminance(png, 0.5, 0.5) > 20, `the centre shows: ${luminance(png, 0.5, 0.5)}`);
});

// Opens the run of `condition` on its instructions (the simulation holds still there, so
// every load shows the same picture), holds the page's loop and draws `frames` frames:
// the picture is settled and the loop draws only when the test says.
async function heldRun(condition, frames = 6) {
  await page.goto(`${server.url}/?experiment=short&participant=P9&condition=${condition}`);
  await page.evaluate(() => window.hempster.ready);
  await page.locator('#study').waitFor({ state: 'visible' });
  await page.evaluate(() => window.hempster.hold(true));
  await page.evaluate((n) => window.hempster.step(n), frames);
}

const shoot = async (name) => {
  const shot = await page.locator('#view').screenshot();
  if (process.env.E2E_SHOTS) writeFileSync(`${process.env.E2E_SHOTS}/study-${name}.png`, shot);
  return decodePng(shot);
};

// Mean absolute difference of two pictures of one size, per channel, 0..255.
function difference(a, b) {
  let sum = 0;
  for (let i = 0; i < a.data.length; i += 4) {
    for (let c = 0; c < 3; c++) sum += Math.abs(a.data[i + c] - b.data[i + c]);
  }
  return sum / (a.width * a.height * 3);
}

test('a late condition shows the picture as many frames late as it says', async () => {
  for (const [condition, late] of [['baseline', 0], ['late', 3]]) {
    await heldRun(condition);
    const before = await shoot(`${condition}-before`);
    // The sun goes down to the horizon: the whole sky changes in the next scene drawn.
    await page.evaluate(() => window.hempster.sun(0.98, 0.0, 0.2));
    const seen = [];
    for (let k = 1; k <= late + 1; k++) {
      await page.evaluate(() => window.hempster.step(1));
      seen.push(+difference(before, await shoot(`${condition}-${k}`)).toFixed(2));
    }
    // The first `late` frames still show the old sun; the one after shows the new.
    const want = seen.map((_, k) => k < late);
    assert.deepEqual(seen.map((d) => d < 0.5), want, `${condition}: differences from the picture before, frame by frame: ${seen}`);
    assert.ok(seen[late] > 5, `${condition}: the new sun shows: ${seen}`);
    await page.evaluate(() => window.hempster.hold(false));
  }
});

// `png` blurred as the participant's view blurs: 5 x 5 taps `sigma` px apart, each read
// between pixels as a GPU's linear filter does, weighted by a Gaussian of `sigma`, in linear
// colour when the screen's format is sRGB (the picture's textures then hold linear colour).
function blurred(png, sigma, srgb) {
  const { width, height, data } = png;
  const toLinear = (v) => (srgb ? ((v / 255 + 0.055) / 1.055) ** 2.4 * 255 : v);
  const fromLinear = (v) => (srgb ? (1.055 * (v / 255) ** (1 / 2.4) - 0.055) * 255 : v);
  const lin = new Float64Array(width * height * 3);
  for (let i = 0; i < width * height; i++) {
    for (let c = 0; c < 3; c++) lin[i * 3 + c] = toLinear(data[i * 4 + c]);
  }
  const px = (x, y, c) => lin[(Math.min(height - 1, Math.max(0, y)) * width + Math.min(width - 1, Math.max(0, x))) * 3 + c];
  const sample = (x, y, c) => {
    const x0 = Math.floor(x);
    const y0 = Math.floor(y);
    const fx = x - x0;
    const fy = y - y0;
    return (px(x0, y0, c) * (1 - fx) + px(x0 + 1, y0, c) * fx) * (1 - fy) + (px(x0, y0 + 1, c) * (1 - fx) + px(x0 + 1, y0 + 1, c) * fx) * fy;
  };
  const out = new Uint8Array(data.length);
  for (let y = 0; y < height; y++) {
    for (let x = 0; x < width; x++) {
      const sum = [0, 0, 0];
      let weights = 0;
      for (let j = -2; j <= 2; j++) {
        for (let i = -2; i <= 2; i++) {
          const w = Math.exp(-(i * i + j * j) / 2);
          for (let c = 0; c < 3; c++) sum[c] += sample(x + i * sigma, y + j * sigma, c) * w;
          weights += w;
        }
      }
      for (let c = 0; c < 3; c++) out[(y * width + x) * 4 + c] = Math.round(fromLinear(sum[c] / weights));
    }
  }
  return { width, height, data: out };
}

test('a blurred condition shows the sharp picture blurred by its visual angle', async () => {
  await heldRun('baseline');
  const sharp = await shoot('sharp');
  const srgb = (await state(page)).gpu_srgb;
  // The instructions' panel is over the picture, sharp in both: compare the picture only
  // where no tap reaches it or its shadow (30 px blurred, 8 px down).
  const view = await page.locator('#view').boundingBox();
  const panel = await page.locator('#study').boundingBox();
  await heldRun('blurred');
  const blur = await shoot('blurred');
  assert.equal(difference(sharp, await shoot('blurred-again')), difference(sharp, blur), 'the held picture holds');
  // 20 minutes of arc on the default screen (53 cm wide at 65 cm): tan(1/3 deg) 65 / 53 of
  // the picture's width.
  const sigma = Math.tan((20 / 60) * Math.PI / 180) * 65 / 53 * sharp.width;
  const scale = sharp.width / view.width;
  const margin = 2 * 1.6 * sigma + 3;
  const outside = (x, y) => {
    const px = view.x + x / scale;
    const py = view.y + y / scale;
    const m = margin / scale + 40;
    return px < panel.x - m || px > panel.x + panel.width + m || py < panel.y - m || py > panel.y + panel.height + m;
  };
  // Root mean square difference from the blurred picture, over the picture outside the
  // panel and away from the picture's edges.
  const error = (png) => {
    let sum = 0;
    let n = 0;
    for (let y = Math.ceil(margin); y < blur.height - margin; y++) {
      for (let x = Math.ceil(margin); x < blur.width - margin; x++) {
        if (!outside(x, y)) continue;
        for (let c = 0; c < 3; c++) {
          const i = (y * blur.width + x) * 4 + c;
          sum += (png.data[i] - blur.data[i]) ** 2;
          n++;
        }
      }
    }
    assert.ok(n > 20000, `enough of the picture is outside the panel: ${n / 3} px`);
    return Math.sqrt(sum / n);
  };
  const errors = {
    sharp: error(sharp),
    half: error(blurred(sharp, sigma * 0.6, srgb)),
    right: error(blurred(sharp, sigma, srgb)),
    double: error(blurred(sharp, sigma * 1.6, srgb)),
  };
  const said = JSON.stringify({ sigma, srgb, errors });
  // The blur is the condition's: nearer the picture shown than the sharp picture, or one
  // blurred by 0.6 or 1.6 times as much.
  assert.ok(errors.right < 0.5 * errors.sharp, said);
  assert.ok(errors.right < errors.half && errors.right < errors.double, said);
  assert.ok(errors.right < 0.5, said);
});
