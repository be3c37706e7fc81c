// WASM side of `cargo xtask bench`: the cost of one simulation tick in Node.
//
// Usage: node tests/wasm/bench.mjs <bindings dir> [cars...]   (default cars: 1 8 64)
// Prints one JSON line per fleet size, as the native `tick_timing` example does:
// {cars, median_us_per_tick, us_per_car_tick, digest}.

import { loadWebClient } from './load.mjs';

// Same protocol as sim-core/examples/tick_timing.rs, so the numbers compare.
const WARMUP_TICKS = 240;
const SAMPLES = 15;
const TICKS_PER_SAMPLE = 120;

const { BenchFleet } = loadWebClient(process.argv[2]);
const sizes = process.argv.length > 3 ? process.argv.slice(3).map(Number) : [1, 8, 64];

for (const cars of sizes) {
  const fleet = new BenchFleet(cars);
  fleet.step(WARMUP_TICKS);
  const perTick = [];
  for (let s = 0; s < SAMPLES; s++) {
    const start = performance.now();
    for (let t = 0; t < TICKS_PER_SAMPLE; t++) fleet.step(1);
    perTick.push(((performance.now() - start) * 1000) / TICKS_PER_SAMPLE);
  }
  perTick.sort((a, b) => a - b);
  const median = perTick[SAMPLES >> 1];
  const digest = fleet.digest();
  fleet.free();
  console.log(JSON.stringify({ cars, median_us_per_tick: median, us_per_car_tick: median / cars, digest }));
}
