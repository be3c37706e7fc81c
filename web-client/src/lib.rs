//! The Hempster browser client: sim-core in WASM (a local race, and online sim-core's
//! network client predicting the player's own car), a wgpu renderer on WebGPU or WebGL2
//! behind a display that remakes it when the device is lost, and one page type over the
//! game it plays; the menus, HUD, input and audio are HTML, CSS and ES modules in `www/`.
//! What is played, the scenery read from glTF, meshes, cameras and the sun are plain Rust
//! tested natively (the online game against a real server); the renderer and the page
//! exist only in wasm32.
//!
//! - [`playing`]: the local race ([`game`]), the online game's view of the network
//!   client ([`online`]), a replay played back ([`replay`]), a run of an experiment
//!   ([`study`]), the one state each gives the page ([`hud`]) and the followed car's
//!   [`telemetry`].
//! - [`view`]: [`camera`], [`mesh`] (and its coarser [`lod`]s), the loaded car [`models`],
//!   [`scenery`], [`sun`] and the render passes ([`render`]).
//! - [`page`] (wasm32): `Page` over a game trait, its [`display`] and track [`loading`].
//!
//! It also exposes sim-core to JavaScript for the WASM determinism test (`run_scenario`),
//! the native-vs-WASM benchmark (`BenchFleet`) and the page's limits (`limits`).

#[cfg(target_arch = "wasm32")]
pub mod page;
pub mod playing;
pub mod view;

#[cfg(target_arch = "wasm32")]
pub use page::{display, loading};
pub use playing::{game, hud, online, replay, study, telemetry};
#[cfg(target_arch = "wasm32")]
pub use view::render;
pub use view::{camera, lod, mesh, models, scenery, skid, smoke, sun, tv};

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

/// The limits the page's forms and its address parameters keep to, as JSON: `{name_chars,
/// laps: [lo, hi], opponents: [lo, hi], tick_hz, code_chars}`.
#[wasm_bindgen]
pub fn limits() -> String {
    use sim_core::protocol::{MAX_LAPS, MAX_NAME_CHARS, ROOM_CODE_LEN};
    serde_json::json!({
        "name_chars": MAX_NAME_CHARS,
        "laps": [1, MAX_LAPS],
        "opponents": [0, game::MAX_AI],
        "tick_hz": sim_core::tick::TICK_HZ,
        "code_chars": ROOM_CODE_LEN,
    })
    .to_string()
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
