// Frame times of the local game in Chromium on SwiftShader (`cargo xtask bench` runs it):
// WebGPU and WebGL2, the track's scenery on and off, shadows on and off, at two sizes. SwiftShader is the CPU standing in
// for a GPU, so only the ratios mean anything. Prints one JSON line per case.
import { startServer, launch, waitFor } from './harness.mjs';

const FRAMES = 40;
const server = await startServer();
const browser = await launch();
try {
  for (const [width, height] of [[800, 450], [480, 270]]) {
    for (const gpu of ['webgpu', 'webgl2']) {
      const page = await browser.newPage({ viewport: { width, height } });
      await page.goto(`${server.url}/?play=local&track=ring&ai=5&laps=1&gpu=${gpu}`);
      const ready = await page.evaluate(() => window.hempster.ready);
      // Past the countdown's first second, the cars standing: the same picture each time.
      await waitFor(page, 'a second of countdown', (s) => s.tick >= 120);
      await page.evaluate(() => window.hempster.pause(true));
      for (const [scenery, shadows] of [[true, true], [true, false], [false, true], [false, false]]) {
        await page.evaluate(([sc, sh]) => { window.hempster.scenery(sc); window.hempster.shadows(sh); }, [scenery, shadows]);
        const gaps = await page.evaluate((n) => new Promise((resolve) => {
          const t = [];
          let last = null;
          const f = (now) => {
            if (last !== null) t.push(now - last);
            last = now;
            if (t.length < n + 5) requestAnimationFrame(f); else resolve(t.slice(5));
          };
          requestAnimationFrame(f);
        }), FRAMES);
        gaps.sort((a, b) => a - b);
        const at = (q) => gaps[Math.min(gaps.length - 1, Math.floor(q * gaps.length))];
        console.log(JSON.stringify({
          gpu: ready.backend, width, height, scenery, shadows, frames: gaps.length,
          median_ms: +at(0.5).toFixed(1), p90_ms: +at(0.9).toFixed(1),
          first_frame_ms: Math.round(ready.firstFrameMs), phases: ready.phases,
        }));
      }
      await page.close();
    }
  }
} finally {
  await browser.close();
  server.stop();
}
