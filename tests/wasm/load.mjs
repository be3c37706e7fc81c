// Loads the web-client's Node.js bindings that `cargo xtask` generates (wasm-bindgen
// `--target nodejs`, a CommonJS module) from the folder given on the command line.

import { createRequire } from 'node:module';
import { resolve } from 'node:path';

const require = createRequire(import.meta.url);

export function loadWebClient(dir) {
  if (!dir) {
    console.error(`usage: node ${process.argv[1]} <bindings dir, e.g. target/wasm-node>`);
    process.exit(2);
  }
  return require(resolve(dir, 'web_client.js'));
}
