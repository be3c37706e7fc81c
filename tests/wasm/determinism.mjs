// WASM side of the determinism test run by `cargo xtask test`.
//
// Usage: node tests/wasm/determinism.mjs <bindings dir>   (e.g. target/wasm-node)
// Runs every case of cases.json through the web-client's `run_scenario` and prints one JSON
// line per case: {car, scenario, ticks, state_digest} or {car, scenario, ticks, error}.
// xtask compares the digests with the native ones.

import { readFileSync } from 'node:fs';
import { loadWebClient } from './load.mjs';

const wasm = loadWebClient(process.argv[2]);
const cases = JSON.parse(readFileSync(new URL('./cases.json', import.meta.url), 'utf8'));

for (const car of cases.cars) {
  for (const scenario of cases.scenarios) {
    const line = { car, scenario, ticks: cases.ticks };
    try {
      line.state_digest = JSON.parse(wasm.run_scenario(car, scenario, cases.ticks)).state_digest;
    } catch (e) {
      // One failing case must not hide the others: report it and go on.
      line.error = String(e?.message ?? e);
    }
    console.log(JSON.stringify(line));
  }
}
