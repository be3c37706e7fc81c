//! Traffic: cars that keep to a lane and follow the car ahead by the Intelligent Driver
//! Model (Treiber, Hennecke and Helbing, 2000), the standard car-following model of traffic
//! simulation, changing lanes where the road has more than one lane their way and the lane
//! beside is free (MOBIL's safety criterion, Kesting, Treiber and Helbing 2007).
//!
//! A lane is the drive line moved sideways; oncoming traffic drives the line the other way.
//! The cars are real cars of the same vehicle model as everyone's: the autopilot steers
//! them along their lane (pure pursuit) and holds the speed the model asks for with throttle
//! and brake. Everything they do follows from the world and the orders an experiment gives
//! them ([`TrafficOrder`], recorded with the race), so they are as deterministic as the rest.

use crate::autopilot::{Autopilot, AutopilotTuning, CarView, Traffic};
use crate::input::DriverInput;
use crate::progress::{DriveLine, NearProjection};
use crate::tick::TICK_DT;
use serde::{Deserialize, Serialize};

/// Length of a car, bumper to bumper, m: centre distances along the lane less this are the
/// gaps the model keeps (the shipped cars are 4.1 to 4.8 m long).
pub const CAR_LENGTH: f32 = 4.5;

/// A car whose lateral place is within this share of a lane width of a lane's centre is in
/// that lane.
const IN_LANE: f32 = 0.5;

/// How far ahead and behind a driver looks for cars, m.
const SIGHT: f64 = 250.0;

/// The Intelligent Driver Model's parameters for one driver (Treiber and Kesting's
/// "Traffic Flow Dynamics", table 11.2, city and country-road values).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Idm {
    /// Speed the driver wants on a free road, m/s; a speed limit below it caps it. Raising it
    /// drives faster.
    pub desired_speed: f32,
    /// Time gap kept to the car ahead, s. Raising it follows further back.
    pub time_headway: f32,
    /// Gap kept when standing, bumper to bumper, m. Raising it stops further back.
    pub min_gap: f32,
    /// Largest acceleration the driver asks for, m/s². Raising it pulls away harder.
    pub max_accel: f32,
    /// Deceleration the driver is comfortable with, m/s²: it brakes harder only when the gap
    /// demands it. Raising it brakes later and harder.
    pub comfort_decel: f32,
}

impl Default for Idm {
    fn default() -> Self {
        Idm {
            desired_speed: 80.0 / 3.6,
            time_headway: 1.5,
            min_gap: 2.0,
            max_accel: 1.0,
            comfort_decel: 2.0,
        }
    }
}

impl Idm {
    /// The acceleration the driver wants at speed `v` (m/s) when it wants `desired` (m/s),
    /// behind a car `gap` m ahead (bumper to bumper) going `lead` m/s, or on a free road,
    /// m/s².
    pub fn accel(&self, v: f32, desired: f32, leader: Option<(f32, f32)>) -> f32 {
        let r = v.max(0.0) / desired.max(0.1);
        let free = 1.0 - (r * r) * (r * r);
        let interaction = leader.map_or(0.0, |(gap, lead)| {
            let dv = v - lead;
            let brake = 2.0 * libm::sqrtf(self.max_accel * self.comfort_decel);
            let wanted = self.min_gap + (v * self.time_headway + v * dv / brake).max(0.0);
            let q = wanted / gap.max(0.1);
            q * q
        });
        self.max_accel * (free - interaction)
    }
}

/// Where a traffic car drives and how.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrafficSpec {
    /// Centre of the rightmost lane its way, m left of the drive line as it drives it (on a
    /// two-way road whose line is its centre, keeping right: minus half a lane).
    pub right_lane: f32,
    /// Lanes its way, the rightmost first; with more than one it changes lanes.
    pub lanes: u8,
    /// Width of a lane, m.
    pub lane_width: f32,
    /// The lane it starts in, 0 the rightmost.
    pub lane: u8,
    /// It drives the line the other way (oncoming on a two-way road).
    pub oncoming: bool,
    /// It starts parked (at the roadside, in a lay-by) and waits for [`TrafficOrder::Go`].
    pub parked: bool,
    pub idm: Idm,
}

impl Default for TrafficSpec {
    fn default() -> Self {
        TrafficSpec {
            right_lane: -1.75,
            lanes: 1,
            lane_width: 3.5,
            lane: 0,
            oncoming: false,
            parked: false,
            idm: Idm::default(),
        }
    }
}

impl TrafficSpec {
    /// Centre of lane `k`, m left of the line as the car drives it.
    pub fn lane_offset(&self, k: u8) -> f32 {
        self.right_lane + k as f32 * self.lane_width
    }
}

/// What an experiment tells a traffic car to do (recorded with the race as a change to the
/// car at its tick).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TrafficOrder {
    /// Brake at `decel` m/s² down to `speed` m/s, then drive on as before.
    Brake { decel: f32, speed: f32 },
    /// A parked car pulls out into its lane and drives.
    Go,
    /// The speed limit is now `speed` m/s (0: none).
    Limit { speed: f32 },
}

/// What a traffic car is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Doing {
    Parked,
    Driving,
    Braking { decel: f32, speed: f32 },
}

/// The driver of one traffic car.
#[derive(Clone, Debug)]
pub struct TrafficDriver {
    spec: TrafficSpec,
    pilot: Autopilot,
    /// The lane it is in or moving to, and the offset it aims along now, m.
    lane: u8,
    offset: f32,
    /// The speed it asks the pedals for, m/s: the model's acceleration integrated.
    command: Option<f32>,
    limit: Option<f32>,
    doing: Doing,
    /// Ticks until it may think about changing lanes again.
    settle: u32,
}

/// The nearest car ahead or behind in a lane: its gap (m) and speed (m/s).
type Neighbour = Option<(f32, f32)>;

/// How fast a traffic car moves across to another lane, m/s.
const LANE_SPEED: f32 = 1.0;

/// MOBIL's thresholds: a lane change must gain at least this acceleration, m/s², and may not
/// make the car behind in the new lane brake harder than the safe deceleration, m/s².
const CHANGE_GAIN: f32 = 0.3;
const SAFE_DECEL: f32 = 3.0;
/// Keeping right: a car returns to the lane on its right unless that costs more than this,
/// m/s².
const KEEP_RIGHT: f32 = 0.2;

impl TrafficDriver {
    /// A driver for a car of `limits` (its own) on `line` (the track's, in the race's
    /// direction; an oncoming car drives it reversed).
    pub fn new(spec: TrafficSpec, line: &DriveLine, limits: crate::autopilot::CarLimits) -> Self {
        let line = if spec.oncoming {
            reversed(line)
        } else {
            line.clone()
        };
        let tuning = AutopilotTuning {
            // Ordinary driving: gentle corners and braking, whatever the car could do.
            cornering_grip: 0.3,
            braking_grip: 0.25,
            max_speed: spec.idm.desired_speed.max(1.0),
            passing: false,
            ..AutopilotTuning::default()
        };
        let lane = spec.lane.min(spec.lanes.max(1) - 1);
        TrafficDriver {
            pilot: Autopilot::new(line, limits, tuning),
            lane,
            offset: if spec.parked {
                spec.right_lane - spec.lane_width
            } else {
                spec.lane_offset(lane)
            },
            command: None,
            limit: None,
            doing: if spec.parked {
                Doing::Parked
            } else {
                Doing::Driving
            },
            settle: 0,
            spec,
        }
    }

    pub fn spec(&self) -> &TrafficSpec {
        &self.spec
    }

    /// The lane it is in or moving to, 0 the rightmost.
    pub fn lane(&self) -> u8 {
        self.lane
    }

    pub fn order(&mut self, order: TrafficOrder) {
        match order {
            TrafficOrder::Brake { decel, speed } => {
                self.doing = Doing::Braking {
                    decel: decel.max(0.1),
                    speed: speed.max(0.0),
                }
            }
            TrafficOrder::Go => {
                if self.doing == Doing::Parked {
                    self.doing = Doing::Driving;
                }
            }
            TrafficOrder::Limit { speed } => {
                self.limit = (speed > 0.0).then_some(speed);
            }
        }
    }

    /// The speed it wants on a free road, m/s.
    fn desired(&self) -> f32 {
        let d = self.spec.idm.desired_speed;
        self.limit.map_or(d, |l| d.min(l))
    }

    /// The inputs for the next tick of the car seen as `car`, which is `others[me]` among
    /// every car on the road (`others` placed on the race's line; `near` its projection on
    /// that line when it drives it the race's way).
    pub fn drive(
        &mut self,
        car: &CarView,
        me: usize,
        others: &[Traffic],
        near: Option<&NearProjection>,
    ) -> DriverInput {
        let length = self.pilot.line().length();
        let own = |o: &Traffic| -> (f64, f32) {
            if self.spec.oncoming {
                ((length - o.s).rem_euclid(length), -o.lateral)
            } else {
                (o.s, o.lateral)
            }
        };
        let (s, _) = own(&others[me]);
        let v = car.velocity.dot(car.forward).max(0.0);
        let along = |o: f64| {
            let d = (o - s).rem_euclid(length);
            if d > length / 2.0 { d - length } else { d }
        };
        let width = self.spec.lane_width;
        // The nearest car ahead of and behind this one within a lane's offset: (gap, speed).
        let neighbours = |offset: f32| {
            let (mut ahead, mut behind): (Neighbour, Neighbour) = (None, None);
            for (k, o) in others.iter().enumerate() {
                let (os, lateral) = own(o);
                let d = along(os);
                if k == me || (lateral - offset).abs() > IN_LANE * width || d.abs() > SIGHT {
                    continue;
                }
                let gap = d.abs() as f32 - CAR_LENGTH;
                let slot = if d >= 0.0 { &mut ahead } else { &mut behind };
                if slot.is_none_or(|(g, _)| gap < g) {
                    *slot = Some((gap, o.speed));
                }
            }
            (ahead, behind)
        };
        let desired = self.desired();
        let idm = self.spec.idm;
        let (ahead, _) = neighbours(self.offset);
        let mut accel = idm.accel(v, desired, ahead);
        if self.doing == Doing::Driving && self.spec.lanes > 1 && self.settle == 0 {
            // MOBIL with no politeness: change when the lane beside gains enough and the car
            // behind there need not brake hard; keep right when it costs little.
            let mut best: Option<(u8, f32)> = None;
            for (k, bias) in [
                (self.lane.wrapping_sub(1), -KEEP_RIGHT),
                (self.lane + 1, CHANGE_GAIN),
            ] {
                if k >= self.spec.lanes {
                    continue;
                }
                let (new_ahead, new_behind) = neighbours(self.spec.lane_offset(k));
                let safe = new_behind.is_none_or(|(gap, speed)| {
                    gap > 0.0 && idm.accel(speed, desired, Some((gap, v))) > -SAFE_DECEL
                }) && new_ahead.is_none_or(|(gap, _)| gap > 0.0);
                let gain = idm.accel(v, desired, new_ahead) - accel;
                if safe && gain > bias && best.is_none_or(|(_, g)| gain > g) {
                    best = Some((k, gain));
                }
            }
            if let Some((k, _)) = best {
                self.lane = k;
                // Hold the new lane a while: no weaving.
                self.settle = (5.0 / TICK_DT) as u32;
            }
        }
        self.settle = self.settle.saturating_sub(1);
        let target_offset = match self.doing {
            Doing::Parked => self.offset,
            _ => self.spec.lane_offset(self.lane),
        };
        let step = LANE_SPEED * TICK_DT;
        self.offset += (target_offset - self.offset).clamp(-step, step);
        let near = if self.spec.oncoming { None } else { near };
        let command = self.command.unwrap_or(v);
        let command = match self.doing {
            Doing::Parked => 0.0,
            Doing::Driving => (command + accel * TICK_DT).clamp(v - 2.0, v + 2.0),
            Doing::Braking { decel, speed } => {
                // From the speed it has, not from above it (it may have been speeding up).
                accel = -decel;
                (command.min(v) - decel * TICK_DT).max(speed)
            }
        }
        .max(0.0);
        self.command = Some(command);
        let mut input = self.pilot.drive_lane(car, near, self.offset, command);
        match self.doing {
            Doing::Parked => {
                input.throttle = 0.0;
                input.brake = 1.0;
                input.handbrake = 1.0;
            }
            Doing::Braking { speed, .. } => {
                // Brakes at once, as hard as the deceleration asks (the pedal law alone
                // would wait for the speed to fall behind), eased by the ABS.
                let limits = *self.pilot.limits();
                let pedal =
                    (-accel / limits.brake_decel.max(1.0) + 0.3 * (v - command)).clamp(0.1, 1.0);
                input.throttle = 0.0;
                input.brake = self.pilot.abs(car, pedal);
                if v <= speed + 0.2 {
                    self.doing = Doing::Driving;
                }
            }
            Doing::Driving => {}
        }
        input
    }
}

/// `line` driven the other way: the same first knot, then the others in reverse, so that a
/// point's arc length along it is the line's length less its arc length along `line`.
pub fn reversed(line: &DriveLine) -> DriveLine {
    let knots = line.knots();
    let mut rev = Vec::with_capacity(knots.len());
    rev.push(knots[0]);
    rev.extend(knots[1..].iter().rev());
    DriveLine::new(rev)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_a_free_road_the_model_accelerates_to_its_desired_speed_and_no_further() {
        let idm = Idm::default();
        let v0 = idm.desired_speed;
        assert!((idm.accel(0.0, v0, None) - idm.max_accel).abs() < 1e-6);
        assert!(idm.accel(v0, v0, None).abs() < 1e-6);
        assert!(idm.accel(v0 * 1.1, v0, None) < 0.0);
    }

    #[test]
    fn behind_a_car_at_the_same_speed_the_model_settles_at_its_time_gap() {
        // The equilibrium gap at speed v: s = (s0 + vT) / sqrt(1 - (v/v0)^4).
        let idm = Idm::default();
        let (v, v0) = (15.0, idm.desired_speed);
        let r = v / v0;
        let s_eq = (idm.min_gap + v * idm.time_headway) / (1.0 - r * r * r * r).sqrt();
        assert!(idm.accel(v, v0, Some((s_eq, v))).abs() < 1e-4);
        // Closer than that it brakes; closing fast it brakes harder than the comfortable.
        assert!(idm.accel(v, v0, Some((s_eq * 0.8, v))) < 0.0);
        assert!(idm.accel(v, v0, Some((20.0, 0.0))) < -idm.comfort_decel);
    }
}
