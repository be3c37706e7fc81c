//! Experiments for driver research and training: a file that scripts a drive (the road and
//! its lanes, the traffic, events triggered by time, distance or place, the conditions with
//! their impairments, a detection task), a run of it on the race loop, and the standard
//! measures of the participant's driving worked out from it.
//!
//! - [`file`]: the experiment file, its schema and its errors.
//! - [`run`]: one run of an experiment: its scene, its events, its samples.
//! - [`measures`]: reaction times, time to collision, SDLP, time to line crossing, lane
//!   exceedances, speed and headway.
//! - [`detection`]: the peripheral detection task, its stimuli and its scoring.

pub mod detection;
pub mod file;
pub mod measures;
pub mod run;

pub use detection::{DetectionMeasures, Stimulus};
pub use file::{Action, Condition, Experiment, Trigger, parse};
pub use measures::{EventMeasures, RunMeasures, Sample};
pub use run::{Fired, RoadSign, Run, RunResults, rerun};
