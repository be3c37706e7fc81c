//! The Hempster simulation: the seed thesis's vehicle model (engine, gearbox, clutch,
//! differential, prismatic suspension with roll axis, rigid-ring tyre clamped by a
//! steady-state slip model) on rapier rigid bodies, loaded from the seed's XML blueprints,
//! stepped at a fixed 120 Hz with integer tick time, in a world-space system of cells, and
//! deterministic to the bit natively and in WASM.
//!
//! Pure Rust with no I/O of its own beyond reading blueprint files: the server, the CLI and
//! the browser client all run this same crate.
//!
//! By part:
//! - [`vehicle`]: the vehicle model and its engine, gearbox, drivetrain, suspension, tyre,
//!   aerodynamics and driver aids.
//! - [`blueprint`]: the XML blueprints cars are loaded from.
//! - [`track`]: tracks read from glTF, their surfaces, checks and authoring.
//! - [`world`]: the physical world that steps the cars on a track; [`tick`] its clock,
//!   [`ids`] its entities, [`input`] what a driver asks of a car, [`world_space`] its
//!   positions, [`digest`] its state digest, [`random`] its seeded random numbers.
//! - [`race`]: the race rules, progress along the drive line, the autopilot, traffic and
//!   impairments.
//! - [`net`]: the protocol, snapshots, prediction, interpolation and the input log.
//! - [`replay`]: races recorded, raced again, verified and sought through.
//! - [`telemetry`]: per-tick figures of a car, CSV rows and lap summaries.
//! - [`experiment`]: experiment files, their runs with traffic and events, and the
//!   measures of the participant's driving.
//! - [`model`]: the glTF models cars are drawn from: reading, checking them against their
//!   blueprint, and the generator of the shipped ones ([`glb`] writes binary glTF).
//! - [`headless`]: scenarios and the benchmark workload.
//!
//! Each part's modules are also re-exported here (`sim_core::tyre` is
//! `sim_core::vehicle::tyre`), so a module can move inside its part without its users
//! changing.

pub mod blueprint;
pub mod digest;
pub mod experiment;
pub mod glb;
pub mod headless;
pub mod ids;
pub mod input;
pub mod model;
pub mod net;
pub mod race;
pub mod random;
pub mod replay;
pub mod telemetry;
pub mod tick;
pub mod track;
pub mod vehicle;
pub mod world;
pub mod world_space;

pub use headless::{bench, scenario};

/// The simulation's version: raised by every change that makes a race run differently (a
/// recorded digest in the tests changes). A replay raced by another version is refused
/// rather than shown diverging.
pub const SIM_VERSION: u32 = 1;
pub use net::{client, input_log, interpolation, prediction, protocol, snapshot};
pub use race::{autopilot, impairment, progress, traffic};
pub use vehicle::{aero, aids, curve, drivetrain, engine, gearbox, suspension, tyre};
