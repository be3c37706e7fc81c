//! The race: its rules (a synchronized start, laps, positions, the flag, wrong-way
//! warnings and resets), where each car is along the track's drive line, and the autopilot
//! that drives a car along it.
//!
//! - the rules: [`Race`] and its [`RaceEvent`]s, in this module.
//! - [`progress`]: projecting a car onto the drive line, and lap counting.
//! - [`autopilot`]: a driver for AI opponents, bots and traffic.

pub mod autopilot;
pub mod progress;
mod rules;

pub use rules::*;
