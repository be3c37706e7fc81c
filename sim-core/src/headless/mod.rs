//! Runs without a picture or a network: the test engineer's scenarios and races, the
//! telemetry they write, and the benchmark workload.
//!
//! - [`scenario`]: idle, acceleration, braking, skidpad, step steer, scripted inputs, laps
//!   and whole races.
//! - [`telemetry`]: one car's per-tick figures, as the CLI writes them to CSV.
//! - [`bench`](mod@bench): a fleet of cars on flat ground, the cost-per-tick workload.

pub mod bench;
pub mod scenario;
pub mod telemetry;
