//! The race: its rules (a synchronized start, laps, positions, the flag, wrong-way
//! warnings and resets), where each car is along the track's drive line, and the autopilot
//! that drives a car along it.
//!
//! - the rules: [`Race`] and its [`RaceEvent`]s, in this module.
//! - [`grid`]: the race loop, every car with its driver (re-exported here).
//! - [`progress`]: projecting a car onto the drive line, and lap counting.
//! - [`gaps`]: the time gaps between cars a standings tower shows.
//! - [`autopilot`]: a driver for AI opponents, bots and a study's stand-in participant.
//! - [`traffic`]: traffic cars keeping their lane by the Intelligent Driver Model.
//! - [`impairment`]: what a study's condition does to a driver's inputs.

pub mod autopilot;
pub mod gaps;
pub mod grid;
pub mod impairment;
pub mod progress;
mod rules;
pub mod traffic;

pub use grid::{
    CarChange, Change, Driver, DriverKind, Entrant, Grid, GridCar, MAX_AHEAD, Stepped, observe,
};
pub use rules::*;
