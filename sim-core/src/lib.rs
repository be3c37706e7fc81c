//! The Hempster simulation: the seed thesis's vehicle model (engine, gearbox, clutch,
//! differential, prismatic suspension with roll axis, rigid-ring tyre clamped by a
//! steady-state slip model) on rapier rigid bodies, loaded from the seed's XML blueprints,
//! stepped at a fixed 120 Hz with integer tick time, in a world-space system of cells, and
//! deterministic to the bit natively and in WASM.
//!
//! Pure Rust with no I/O of its own beyond reading blueprint files: the server, the CLI and
//! the browser client all run this same crate.

pub mod aero;
pub mod autopilot;
pub mod bench;
pub mod blueprint;
pub mod curve;
pub mod digest;
pub mod drivetrain;
pub mod engine;
pub mod gearbox;
pub mod ids;
pub mod input;
pub mod input_log;
pub mod interpolation;
pub mod prediction;
pub mod progress;
pub mod protocol;
pub mod race;
pub mod scenario;
pub mod snapshot;
pub mod suspension;
pub mod telemetry;
pub mod tick;
pub mod track;
pub mod tyre;
pub mod vehicle;
pub mod world;
pub mod world_space;
