//! The race: its rules (a synchronized start, laps, positions, the flag, wrong-way
//! warnings and resets), where each car is along the track's drive line, and the autopilot
//! that drives a car along it.
//!
//! - the rules: [`Race`] and its [`RaceEvent`]s, in this module.
//! - [`grid`]: the race loop, every car with its driver (re-exported here).
//! - [`progress`]: projecting a car onto the drive line, and lap counting.
//! - [`autopilot`]: a driver for AI opponents, bots and traffic.

pub mod autopilot;
pub mod grid;
pub mod progress;
mod rules;

pub use grid::{
    CarChange, Change, Driver, DriverKind, Entrant, Grid, GridCar, MAX_AHEAD, Stepped, observe,
};
pub use rules::*;
