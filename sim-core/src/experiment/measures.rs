//! The measures of a run, worked out from one sample of the participant a tick: the same
//! code for a run in the browser, headless, and raced again from its replay.
//!
//! Definitions (after SAE J2944, "Operational Definitions of Driving Performance Measures"):
//! - **Reaction times** after an event's onset: brake, the first tick the brake pedal is
//!   past [`BRAKE_ON`]; accelerator release, the first below [`THROTTLE_OFF`]; steering, the
//!   first the steering differs from its value at the onset by [`STEER_MOVED`]. Each is
//!   missing when the pedal was already there at the onset, or nothing came within
//!   [`EVENT_WINDOW`].
//! - **Lateral position**: the car's centre from its lane's centre (the lane it started
//!   in), positive to the left; **SDLP** is its standard deviation over the run while moving.
//! - **Time to line crossing**: while the car drifts toward a lane edge, the distance from
//!   its side to that edge over its lateral speed; the minimum over the run.
//! - **Lane exceedances**: times a side of the car crossed out of its lane (each counted
//!   once until it is back in by 0.1 m), and the time spent out.
//! - **Headway**: the gap to the car ahead in the lane (bumper to bumper) over the
//!   participant's speed, while there is one within [`LEAD_RANGE`]; **time to collision**,
//!   the gap over the closing speed while closing.

use crate::tick::{TICK_HZ, Tick};
use serde::Serialize;

/// Brake pedal past which the driver is braking (0 to 1).
pub const BRAKE_ON: f32 = 0.1;
/// Accelerator below which it is released.
pub const THROTTLE_OFF: f32 = 0.05;
/// Steering change that counts as a steering response, in steering input (1: full lock).
pub const STEER_MOVED: f32 = 0.05;
/// How long after an event's onset its measures are taken, ticks (10 s).
pub const EVENT_WINDOW: Tick = 10 * TICK_HZ as Tick;
/// A car ahead farther than this is not followed, m.
pub const LEAD_RANGE: f32 = 150.0;
/// Below this speed the participant is standing: lane keeping is not measured, m/s.
pub const MOVING: f32 = 2.0;
/// Longest time to collision or to line crossing counted, s: above it nothing is imminent.
pub const MAX_TIME: f32 = 30.0;

/// The participant on one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub tick: Tick,
    /// Forward speed, m/s.
    pub speed: f32,
    /// From its lane's centre, m, positive left; and its rate, m/s.
    pub lateral: f32,
    pub lateral_speed: f32,
    /// The inputs that reached the car.
    pub steering: f32,
    pub throttle: f32,
    pub brake: f32,
    /// The car ahead in its lane: gap bumper to bumper (m) and its speed (m/s).
    pub lead: Option<(f32, f32)>,
    /// The speed limit, m/s (0: none).
    pub limit: f32,
    /// It touches another car.
    pub touching: bool,
}

/// The measures of one event.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EventMeasures {
    pub event: String,
    /// Onset, s after the start (Go).
    pub onset_s: f64,
    pub brake_reaction_time_s: Option<f64>,
    pub accelerator_release_time_s: Option<f64>,
    pub steer_reaction_time_s: Option<f64>,
    pub min_ttc_s: Option<f64>,
    pub min_headway_s: Option<f64>,
    pub min_speed_kmh: Option<f64>,
    /// Hardest deceleration, m/s², over 0.1 s.
    pub max_decel_m_s2: Option<f64>,
    pub collision: bool,
}

/// The measures of a whole run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RunMeasures {
    pub duration_s: f64,
    pub distance_m: f64,
    pub mean_speed_kmh: Option<f64>,
    pub sd_speed_kmh: Option<f64>,
    pub mean_lateral_m: Option<f64>,
    pub sdlp_m: Option<f64>,
    pub min_tlc_s: Option<f64>,
    pub lane_exceedances: u32,
    pub time_out_of_lane_s: f64,
    pub mean_headway_s: Option<f64>,
    pub sd_headway_s: Option<f64>,
    pub min_ttc_s: Option<f64>,
    pub speeding_s: f64,
    pub collisions: u32,
}

/// Running mean and standard deviation (Welford's).
#[derive(Clone, Copy, Debug, Default)]
struct Moments {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }
    fn mean(&self) -> Option<f64> {
        (self.n > 0).then_some(self.mean)
    }
    /// The sample standard deviation.
    fn sd(&self) -> Option<f64> {
        (self.n > 1).then(|| (self.m2 / (self.n - 1) as f64).sqrt())
    }
}

fn min_opt(a: Option<f64>, b: f64) -> Option<f64> {
    Some(a.map_or(b, |a| a.min(b)))
}

/// Seconds from ticks.
fn secs(ticks: Tick) -> f64 {
    ticks as f64 / TICK_HZ as f64
}

/// Time headway and time to collision of a sample, s (capped at [`MAX_TIME`]).
fn headway_ttc(s: &Sample) -> (Option<f32>, Option<f32>) {
    match s.lead {
        Some((gap, lead)) if gap < LEAD_RANGE && s.speed > MOVING => {
            let gap = gap.max(0.0);
            let headway = (gap / s.speed).min(MAX_TIME);
            let closing = s.speed - lead;
            let ttc = (closing > 0.01).then(|| (gap / closing).min(MAX_TIME));
            (Some(headway), ttc)
        }
        _ => (None, None),
    }
}

/// The lane: half its width, and half the car's width, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneGeometry {
    pub half_lane: f32,
    pub half_car: f32,
}

/// The run's measures from its samples (in tick order, from Go on).
pub fn run_measures(samples: &[Sample], lane: LaneGeometry) -> RunMeasures {
    let mut speed = Moments::default();
    let mut lateral = Moments::default();
    let mut headway = Moments::default();
    let mut out = RunMeasures::default();
    let mut outside = false;
    let mut touching = false;
    let room = lane.half_lane - lane.half_car;
    for s in samples {
        out.distance_m += (s.speed.max(0.0) / TICK_HZ as f32) as f64;
        if s.touching && !touching {
            out.collisions += 1;
        }
        touching = s.touching;
        if s.limit > 0.0 && s.speed > s.limit {
            out.speeding_s += secs(1);
        }
        let (h, ttc) = headway_ttc(s);
        if let Some(h) = h {
            headway.add(h as f64);
        }
        if let Some(ttc) = ttc {
            out.min_ttc_s = min_opt(out.min_ttc_s, ttc as f64);
        }
        if s.speed < MOVING {
            continue;
        }
        speed.add(s.speed as f64 * 3.6);
        lateral.add(s.lateral as f64);
        // How far the car's side is inside its lane's edge on the side it drifts to.
        let toward = s.lateral_speed.signum();
        let inside = room - s.lateral * toward;
        if s.lateral_speed.abs() > 0.01 && inside > 0.0 {
            let tlc = (inside / s.lateral_speed.abs()).min(MAX_TIME);
            out.min_tlc_s = min_opt(out.min_tlc_s, tlc as f64);
        }
        let over = s.lateral.abs() - room;
        if over > 0.0 {
            out.time_out_of_lane_s += secs(1);
            if !outside {
                out.lane_exceedances += 1;
                outside = true;
            }
        } else if over < -0.1 {
            outside = false;
        }
    }
    out.duration_s = secs(samples.len() as Tick);
    out.mean_speed_kmh = speed.mean();
    out.sd_speed_kmh = speed.sd();
    out.mean_lateral_m = lateral.mean();
    out.sdlp_m = lateral.sd();
    out.mean_headway_s = headway.mean();
    out.sd_headway_s = headway.sd();
    out
}

/// Event `name`'s measures, its onset at tick `onset` and `go` the run's start: from the
/// samples of [`EVENT_WINDOW`] after the onset (those in `samples` from Go on).
pub fn event_measures(name: &str, onset: Tick, go: Tick, samples: &[Sample]) -> EventMeasures {
    let first = samples.partition_point(|s| s.tick < onset);
    let window: Vec<&Sample> = samples[first..]
        .iter()
        .take_while(|s| s.tick < onset + EVENT_WINDOW)
        .collect();
    let mut out = EventMeasures {
        event: name.to_string(),
        onset_s: secs(onset.saturating_sub(go)),
        ..EventMeasures::default()
    };
    let Some(at) = window.first() else {
        return out;
    };
    let after =
        |f: &dyn Fn(&Sample) -> bool| window.iter().find(|s| f(s)).map(|s| secs(s.tick - onset));
    if at.brake < BRAKE_ON {
        out.brake_reaction_time_s = after(&|s| s.brake >= BRAKE_ON);
    }
    if at.throttle >= THROTTLE_OFF {
        out.accelerator_release_time_s = after(&|s| s.throttle < THROTTLE_OFF);
    }
    let steer0 = at.steering;
    out.steer_reaction_time_s = after(&|s| (s.steering - steer0).abs() >= STEER_MOVED);
    let span = (TICK_HZ / 10) as usize;
    for (k, s) in window.iter().enumerate() {
        let (h, ttc) = headway_ttc(s);
        if let Some(h) = h {
            out.min_headway_s = min_opt(out.min_headway_s, h as f64);
        }
        if let Some(ttc) = ttc {
            out.min_ttc_s = min_opt(out.min_ttc_s, ttc as f64);
        }
        out.min_speed_kmh = min_opt(out.min_speed_kmh, s.speed as f64 * 3.6);
        out.collision |= s.touching;
        if let Some(later) = window.get(k + span) {
            let decel = (s.speed - later.speed) as f64 / secs(span as Tick);
            out.max_decel_m_s2 = Some(out.max_decel_m_s2.map_or(decel, |d| d.max(decel)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cruise(tick: Tick) -> Sample {
        Sample {
            tick,
            speed: 20.0,
            lateral: 0.0,
            lateral_speed: 0.0,
            steering: 0.0,
            throttle: 0.3,
            brake: 0.0,
            lead: Some((30.0, 20.0)),
            limit: 80.0 / 3.6,
            touching: false,
        }
    }

    const LANE: LaneGeometry = LaneGeometry {
        half_lane: 1.75,
        half_car: 0.9,
    };

    #[test]
    fn a_brake_press_half_a_second_after_the_onset_is_a_half_second_reaction() {
        let samples: Vec<Sample> = (0..600)
            .map(|t| {
                let mut s = cruise(t);
                if t >= 160 {
                    s.throttle = 0.0;
                }
                if t >= 180 {
                    s.brake = 0.8;
                }
                s
            })
            .collect();
        let m = event_measures("brake", 120, 0, &samples);
        assert_eq!(m.brake_reaction_time_s, Some(0.5));
        assert_eq!(m.accelerator_release_time_s, Some(40.0 / 120.0));
        assert_eq!(m.steer_reaction_time_s, None);
        assert_eq!(m.onset_s, 1.0);
        // 30 m at 20 m/s: 1.5 s of headway; no closing, no time to collision.
        assert_eq!(m.min_headway_s, Some(1.5));
        assert_eq!(m.min_ttc_s, None);
    }

    #[test]
    fn weaving_widens_sdlp_and_a_side_over_the_line_is_one_exceedance() {
        // A sine of amplitude A has standard deviation A/sqrt(2).
        let weave = |amp: f32| -> Vec<Sample> {
            // Three whole periods of 4 s.
            (0..1440)
                .map(|t| {
                    let phase = t as f32 / 120.0 * std::f32::consts::TAU / 4.0;
                    Sample {
                        lateral: amp * phase.sin(),
                        lateral_speed: amp * phase.cos() * std::f32::consts::TAU / 4.0,
                        ..cruise(t)
                    }
                })
                .collect()
        };
        let calm = run_measures(&weave(0.2), LANE);
        let wide = run_measures(&weave(1.0), LANE);
        let sd = |a: f64| a / 2f64.sqrt();
        assert!((calm.sdlp_m.unwrap() - sd(0.2)).abs() < 0.005, "{calm:?}");
        assert!((wide.sdlp_m.unwrap() - sd(1.0)).abs() < 0.01, "{wide:?}");
        assert_eq!(calm.lane_exceedances, 0);
        // 1.0 m of swing against 0.85 m of room: out on each side once a period.
        assert_eq!(wide.lane_exceedances, 6);
        assert!(wide.min_tlc_s.unwrap() < calm.min_tlc_s.unwrap());
        assert!((wide.distance_m - 240.0).abs() < 1e-3);
    }
}
