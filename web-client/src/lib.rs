//! The Hempster browser client: sim-core in WASM (a local race, and online the prediction
//! of the player's own car), a wgpu renderer on WebGPU or WebGL2 (shadow, sky, forward,
//! transparent and mipmap passes, glTF materials) behind a display that remakes it when the
//! device is lost, and the page's handles on them (`client::Client` local,
//! `online_client::OnlineClient` online, `loading::load_track`); the menus, HUD, input and
//! audio are HTML, CSS and a thin script in `www/`. The game logic, the online state
//! machine, the scenery read from glTF, meshes, cameras and the sun are plain Rust and
//! tested natively (the online one against a real server); the renderer and the page glue
//! exist only in wasm32.
//!
//! It also exposes sim-core to JavaScript for the WASM determinism test (`run_scenario`)
//! and the native-vs-WASM benchmark (`BenchFleet`).

pub mod camera;
#[cfg(target_arch = "wasm32")]
pub mod client;
#[cfg(target_arch = "wasm32")]
pub mod display;
pub mod game;
#[cfg(target_arch = "wasm32")]
pub mod loading;
pub mod mesh;
pub mod online;
#[cfg(target_arch = "wasm32")]
pub mod online_client;
#[cfg(target_arch = "wasm32")]
pub mod render;
pub mod scenery;
pub mod sun;

use sim_core::bench::Fleet;
use wasm_bindgen::prelude::*;

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(js_namespace = console, js_name = error)]
    fn console_error(message: &str);
}

/// Runs when the module is instantiated: without a hook a Rust panic surfaces in JS as a
/// bare `RuntimeError: unreachable`, which says nothing about what went wrong.
#[wasm_bindgen(start)]
fn start() {
    std::panic::set_hook(Box::new(|info| console_error(&info.to_string())));
}

/// Runs a headless scenario on a built-in car (`p917`, `hatch`) and returns the same JSON
/// summary the native `hempster sim --json` prints, including `state_digest`.
#[wasm_bindgen]
pub fn run_scenario(car: &str, scenario: &str, ticks: u32) -> Result<String, JsError> {
    sim_core::scenario::run_builtin_json(car, scenario, ticks).map_err(|e| JsError::new(&e))
}

/// A fleet of cars in one world, for timing the simulation tick from JavaScript.
#[wasm_bindgen]
pub struct BenchFleet(Fleet);

#[wasm_bindgen]
impl BenchFleet {
    #[wasm_bindgen(constructor)]
    pub fn new(cars: u32) -> BenchFleet {
        BenchFleet(Fleet::new(cars))
    }

    /// Advances the world by `ticks` 120 Hz ticks.
    pub fn step(&mut self, ticks: u32) {
        self.0.step(ticks);
    }

    /// The state digest as 16 hex digits: a string, because a `u64` would reach JS as a
    /// BigInt and the native side prints hex anyway.
    pub fn digest(&self) -> String {
        format!("{:016x}", self.0.digest())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digest_is_sixteen_hex_digits() {
        let mut fleet = BenchFleet::new(2);
        fleet.step(3);
        let digest = fleet.digest();
        assert_eq!(digest.len(), 16);
        assert!(digest.chars().all(|c| c.is_ascii_hexdigit()));
    }
}
