//! Telemetry: what a car and its driver did, tick by tick, for the CSV files, the
//! browser's plots and the lap summaries.
//!
//! - [`sample`]: one car's figures in one tick ([`Telemetry`]) and its CSV row.
//! - [`sampler`]: samples tick after tick, with the accelerations and the lap.
//! - [`laps`]: a race cut into laps: lap and sector times, top speed, corners, maximum g.

pub mod laps;
pub mod sample;
pub mod sampler;

pub use laps::{CORNER_DROP_KMH, Corner, LapSummarizer, LapSummary, SECTORS};
pub use sample::{LapPoint, Telemetry, WheelTelemetry};
pub use sampler::Sampler;
