//! Runs without a picture or a network: the test engineer's scenarios and races, the
//! telemetry they write ([`crate::telemetry`]), and the benchmark workload.
//!
//! - [`scenario`]: idle, acceleration, braking, skidpad, step steer, scripted inputs, laps
//!   and whole races.
//! - [`bench`](mod@bench): a fleet of cars on flat ground, the cost-per-tick workload.

pub mod bench;
pub mod scenario;
