//! Replays: a race recorded as its setup, the inputs its people applied and the changes
//! made to its cars, with a keyframe of every car and the state digest every few seconds.
//! The simulation is deterministic to the bit, natively and in WASM, so racing those inputs
//! again gives the same race; the digests prove it did, and point at where it did not.
//!
//! - [`file`]: the `.hrp` file, [`Replay`] and its errors.
//! - [`recorder`]: recording a [`crate::race::Grid`] as it races.
//! - [`player`]: racing a replay again ([`Replayer`], with exact seeking) and [`verify`].
//! - [`summary`]: what a replay holds, as JSON.
//! - [`ghost`]: one car's best lap, to race against.
//! - [`laps`]: its telemetry raced again: a car's samples, every car's laps.

pub mod file;
pub mod ghost;
pub mod laps;
pub mod player;
pub mod recorder;
pub mod summary;

pub use file::*;
pub use ghost::{Ghost, GhostFrame};
pub use laps::{lap_summaries, laps_json, on_lap, samples};
pub use player::{Replayer, Verified, builtin_cars, verify};
pub use recorder::Recorder;
