//! The autopilot: a driver that follows a track's drive line, for AI opponents, load-test
//! bots and traffic.
//!
//! Steering is pure pursuit on a point a speed-dependent distance ahead along the line, plus
//! the line's own curvature as feed-forward and a little yaw-rate damping. The target speed
//! comes from a speed plan made once per line: the corner speed the line's curvature allows
//! with the car's tyre grip (v² κ = a_lat), then a backward pass so that the car brakes for
//! a corner in time (v² ≤ v_next² + 2 a_brake ds). Throttle and brake hold that speed, with
//! a traction control and an ABS that read the wheels' slip ratios, as a car's driver aids
//! would. The output is a plain [`DriverInput`], exactly what a player sends.

use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::progress::{DriveLine, NearProjection, Projection};
use crate::tick::Tick;
use crate::vehicle::Vehicle;
use crate::world::{GRAVITY, World};
use glam::{DVec3, Vec3};
use serde::{Deserialize, Serialize};

/// Centre-to-centre lateral distance under which two cars side by side touch, m (the
/// shipped cars are 1.8 to 2.0 m wide).
const CAR_WIDTH: f32 = 2.0;

/// How the autopilot drives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutopilotTuning {
    /// Fraction of the tyres' peak lateral friction the speed plan corners with. Raising it
    /// takes corners faster, closer to the limit.
    pub cornering_grip: f32,
    /// Fraction of the tyres' peak longitudinal friction the speed plan brakes with. Raising
    /// it brakes later.
    pub braking_grip: f32,
    /// Pure-pursuit preview, s: the aim point lies this long ahead at the current speed.
    /// Raising it smooths the steering but cuts corners more.
    pub lookahead_time: f32,
    /// Shortest and longest preview distance, m.
    pub min_lookahead: f32,
    pub max_lookahead: f32,
    /// Yaw-rate feedback, steering rad per rad/s by which the car turns slower than the
    /// pursuit arc asks. Raising it corrects understeer and oversteer harder.
    pub yaw_gain: f32,
    /// Integral of the same error, steering rad per rad (the steady understeer the
    /// kinematic pursuit cannot know). Raising it removes the drift wide in long corners
    /// sooner.
    pub yaw_integral: f32,
    /// The speed plan is read this long ahead of the car, s (pedal and tyre lag).
    pub speed_preview: f32,
    /// Throttle and brake per m/s of speed error. Raising it holds the plan tighter and
    /// jerkier.
    pub pedal_gain: f32,
    /// Traction control: throttle is cut above this fraction of the peak slip ratio on a
    /// driven wheel. Raising it allows more wheelspin.
    pub traction_slip: f32,
    /// ABS: brake is eased beyond this fraction of the peak slip ratio. Raising it allows
    /// deeper locking.
    pub abs_slip: f32,
    /// Top speed the plan allows anywhere, m/s.
    pub max_speed: f32,
    /// Time gap kept to a car ahead in the same lane, s. Raising it follows further back.
    pub following_time: f32,
    /// Two cars whose lateral offsets differ by less than this share a lane, m.
    pub lane_width: f32,
    /// How fast the driver drifts back to the line once nobody is beside it, m/s.
    pub lane_return: f32,
    /// Sideways step of a pass: the new lane lies this far beside the car passed, m.
    pub lane_change: f32,
    /// How fast the driver moves across into a passing lane, m/s. Raising it passes more
    /// abruptly (and unsettles the car more in a corner).
    pub lane_speed: f32,
    /// A pass starts only where the line runs straighter than this radius, m, for
    /// `pass_room` metres ahead: changing lanes in a corner at the limit spins the car. A
    /// standing car is passed anywhere, once the driver has slowed to `crawl_speed`.
    pub pass_radius: f32,
    pub pass_room: f32,
    /// Below this speed a driver held up by a standing car pulls out round it even in a
    /// corner, m/s (without it, a car stopped on the line in a bend held everyone behind it
    /// until the stuck reset). Raising it swerves at higher speed.
    pub crawl_speed: f32,
    /// Farthest a lane may lie from the line, m: the road's half width less a car's half
    /// width and a margin (the ring is 12 to 14 m wide).
    pub max_lane: f32,
    /// The lane the driver returns to when the road beside it is clear, m left of the line:
    /// 0 races on the line; on a road whose line is its centre, keeping right is minus half
    /// a lane.
    pub home_lane: f32,
    /// Whether the driver pulls out to pass a slower car. Off for a driver that must stay
    /// in its lane (a study's stand-in participant on a two-way road).
    pub passing: bool,
    /// Whether brake lights on the car ahead in its lane make the driver brake at once, as
    /// an attentive driver does, instead of waiting for the gap to shrink. Off for racing.
    pub brake_lights: bool,
}

impl Default for AutopilotTuning {
    fn default() -> Self {
        AutopilotTuning {
            cornering_grip: 0.7,
            braking_grip: 0.45,
            lookahead_time: 0.5,
            min_lookahead: 8.0,
            max_lookahead: 40.0,
            yaw_gain: 0.05,
            yaw_integral: 0.1,
            speed_preview: 0.3,
            pedal_gain: 0.4,
            traction_slip: 1.0,
            abs_slip: 1.0,
            max_speed: 85.0,
            following_time: 0.6,
            lane_width: 2.4,
            lane_return: 0.4,
            lane_change: 3.5,
            lane_speed: 1.0,
            max_lane: 4.0,
            pass_radius: 500.0,
            crawl_speed: 8.0,
            pass_room: 150.0,
            home_lane: 0.0,
            passing: true,
            brake_lights: false,
        }
    }
}

/// An autopilot standing in for a study's participant, to try an experiment and its
/// measures before a study: it keeps its lane, never passes, brakes at once at brake lights
/// ahead, and sees the other cars `reaction` ticks late, as a person's reaction time has it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StandIn {
    /// How late it sees the other cars, ticks. Raising it reacts later to everything they do.
    pub reaction: Tick,
    /// The lane it keeps, m left of the drive line.
    pub lane: f32,
    /// The fastest it drives, m/s.
    pub max_speed: f32,
    /// The time gap it keeps to the car ahead, s.
    pub headway: f32,
}

impl Default for StandIn {
    fn default() -> Self {
        StandIn {
            reaction: 0,
            lane: 0.0,
            max_speed: 100.0 / 3.6,
            headway: 1.5,
        }
    }
}

impl StandIn {
    /// The autopilot's tuning for it.
    pub fn tuning(&self) -> AutopilotTuning {
        AutopilotTuning {
            // An ordinary driver's corners and braking, well inside the tyres.
            cornering_grip: 0.35,
            braking_grip: 0.3,
            max_speed: self.max_speed.max(1.0),
            following_time: self.headway,
            home_lane: self.lane,
            passing: false,
            brake_lights: true,
            ..AutopilotTuning::default()
        }
    }
}

/// What the autopilot knows of its car, in world terms. A bot builds it from snapshots; in
/// the simulation [`CarView::of`] reads it from the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarView {
    /// World position of the body origin, m.
    pub position: DVec3,
    /// Unit forward (body +y) and velocity, world axes, m/s.
    pub forward: Vec3,
    pub velocity: Vec3,
    /// Yaw rate about world up, rad/s, positive turning left.
    pub yaw_rate: f32,
    /// Largest slip ratio of a driven wheel (positive: spinning up), when known.
    pub drive_slip: Option<f32>,
    /// Most negative slip ratio of any wheel (locking), when known.
    pub brake_slip: Option<f32>,
    /// Its brake lights are on: its last tick's brake input was above
    /// [`BRAKE_LIGHT_INPUT`].
    pub braking: bool,
}

/// Brake input above which a car's brake lights are on.
pub const BRAKE_LIGHT_INPUT: f32 = 0.05;

impl CarView {
    /// Car `id` as the world has it after its last step.
    pub fn of(world: &World, id: EntityId) -> Option<CarView> {
        let frame = world.body_frame(id)?;
        let v = world.vehicle(id)?;
        let wheels = v.wheels.iter().zip(&v.state.wheels).zip(&v.drive_share);
        let (mut drive, mut lock) = (0.0f32, 0.0f32);
        for ((_, s), &share) in wheels {
            if !s.contact {
                continue;
            }
            if share > 0.0 {
                drive = drive.max(s.tyre.slip_ratio);
            }
            lock = lock.min(s.tyre.slip_ratio);
        }
        Some(CarView {
            position: world.world_position(id)?,
            forward: frame.rotation * Vec3::Y,
            velocity: frame.linvel,
            yaw_rate: frame.angvel.z,
            drive_slip: Some(drive),
            brake_slip: Some(lock),
            braking: v.input.brake > BRAKE_LIGHT_INPUT,
        })
    }
}

/// Another car as the autopilot sees it, on the same line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Traffic {
    /// Its arc length along the line, m.
    pub s: f64,
    /// Its offset from the line, m, positive to the left.
    pub lateral: f32,
    /// Its speed, m/s.
    pub speed: f32,
    /// Its brake lights are on (it braked on its last tick).
    pub braking: bool,
}

impl Traffic {
    /// A car as the others see it, `view` projecting onto `line` at `projection`.
    pub fn at(line: &DriveLine, projection: Projection, view: &CarView) -> Traffic {
        let (s, lateral) = place_on(line, projection, view.position);
        Traffic {
            s,
            lateral,
            speed: view.velocity.length(),
            braking: view.braking,
        }
    }
}

/// Where a point lies relative to a line: (arc length, offset to the left of it), m.
pub fn place_on(line: &DriveLine, projection: Projection, p: DVec3) -> (f64, f32) {
    let (q, dir) = line.point_at(projection.s);
    let d = p - q;
    (projection.s, (dir.x * d.y - dir.y * d.x) as f32)
}

/// The car's constants the autopilot plans with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarLimits {
    /// Distance between the front and rear axles, m.
    pub wheelbase: f32,
    /// Largest road-wheel steering angle, rad (at input 1).
    pub max_steer: f32,
    /// Peak lateral and longitudinal friction coefficients of the tyres (the weakest wheel).
    pub lateral_mu: f32,
    pub longitudinal_mu: f32,
    /// Slip ratio at the longitudinal peak (the smallest among the wheels).
    pub peak_slip: f32,
    /// Deceleration of full brakes were the tyres to hold, m/s²: each wheel's brake torque
    /// over its radius, summed, over the car's mass.
    pub brake_decel: f32,
}

impl CarLimits {
    pub fn of(v: &Vehicle) -> CarLimits {
        let ys = v.wheels.iter().map(|w| w.suspension.mount.y);
        let (lo, hi) = ys.fold((f32::MAX, f32::MIN), |(lo, hi), y| (lo.min(y), hi.max(y)));
        let min =
            |f: fn(&crate::vehicle::Wheel) -> f32| v.wheels.iter().map(f).fold(f32::MAX, f32::min);
        CarLimits {
            wheelbase: (hi - lo).max(0.5),
            max_steer: v
                .wheels
                .iter()
                .map(|w| w.suspension.max_steer)
                .fold(0.0, f32::max)
                .max(1e-3),
            lateral_mu: min(|w| w.tyre.lateral.peak_mu),
            longitudinal_mu: min(|w| w.tyre.longitudinal.peak_mu),
            peak_slip: min(|w| w.tyre.longitudinal.peak_slip),
            brake_decel: v
                .wheels
                .iter()
                .map(|w| w.suspension.brake * w.suspension.brake_torque / w.tyre.radius.max(0.05))
                .sum::<f32>()
                / v.mass.max(1.0),
        }
    }
}

/// Curvature is measured over a chord of about this many metres each side (smooths the
/// polyline's kinks).
const CURVATURE_SPAN: f64 = 12.0;

/// A driver for one car on one line.
#[derive(Clone, Debug)]
pub struct Autopilot {
    line: DriveLine,
    /// Signed curvature at each knot, 1/m, positive turning left.
    curvature: Vec<f32>,
    /// Planned speed at each knot, m/s.
    plan: Vec<f32>,
    limits: CarLimits,
    tuning: AutopilotTuning,
    last: Option<Projection>,
    /// The yaw-rate integrator's steering, rad.
    trim: f32,
    /// The lane the driver aims along, m left of the line, and the one it is moving to.
    lane: f32,
    lane_target: f32,
    /// Pulling over: to the left edge of the road, and stop.
    stopping: bool,
}

impl Autopilot {
    pub fn new(line: DriveLine, limits: CarLimits, tuning: AutopilotTuning) -> Self {
        let curvature = curvature(&line);
        let plan = speed_plan(&line, &curvature, &limits, &tuning);
        Autopilot {
            line,
            curvature,
            plan,
            limits,
            tuning,
            last: None,
            trim: 0.0,
            lane: 0.0,
            lane_target: 0.0,
            stopping: false,
        }
    }

    /// For car `id` in `world` (limits read from its vehicle).
    pub fn for_car(world: &World, id: EntityId, line: DriveLine, tuning: AutopilotTuning) -> Self {
        let limits = CarLimits::of(world.vehicle(id).expect("a car in the world"));
        Autopilot::new(line, limits, tuning)
    }

    /// From now on (or no longer) the driver pulls over to the left edge of the road and
    /// stops there, out of the racing line (a car whose driver has gone).
    pub fn pull_over(&mut self, stop: bool) {
        self.stopping = stop;
    }

    pub fn line(&self) -> &DriveLine {
        &self.line
    }

    pub fn tuning(&self) -> &AutopilotTuning {
        &self.tuning
    }

    /// Planned speed at arc length `s`, m/s (linear between knots).
    pub fn planned_speed(&self, s: f64) -> f32 {
        let (i, f) = self.knot_at(s);
        let n = self.plan.len();
        self.plan[i] + (self.plan[(i + 1) % n] - self.plan[i]) * f as f32
    }

    /// Whether the line runs nearly straight (radius above [`AutopilotTuning::pass_radius`])
    /// for `distance` metres from `s`.
    fn straight_ahead(&self, s: f64, distance: f32) -> bool {
        let n = self.curvature.len();
        let (start, _) = self.knot_at(s);
        let (end, _) = self.knot_at(s + distance as f64);
        let count = (end + n - start) % n + 1;
        (0..count).all(|k| self.curvature[(start + k) % n].abs() * self.tuning.pass_radius < 1.0)
    }

    /// The knot at or before `s` and the fraction of the way to the next.
    fn knot_at(&self, s: f64) -> (usize, f64) {
        let s = s.rem_euclid(self.line.length());
        let n = self.line.knots().len();
        let mut lo = 0;
        let mut hi = n;
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.line.knot_s(mid) <= s {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let next = if lo + 1 == n {
            self.line.length()
        } else {
            self.line.knot_s(lo + 1)
        };
        let len = (next - self.line.knot_s(lo)).max(1e-9);
        (lo, ((s - self.line.knot_s(lo)) / len).clamp(0.0, 1.0))
    }

    /// The inputs for the next tick, alone on the road.
    pub fn drive(&mut self, car: &CarView) -> DriverInput {
        self.drive_in_traffic(car, &[])
    }

    /// The inputs for the next tick among `traffic` (the other cars; it may include this
    /// one, which is recognised by its position and ignored). The driver keeps the lane it is
    /// in while a car is beside it (so a grid of two columns does not merge into one), drifts
    /// back to the line when the road beside it is clear, and keeps a time gap to the car
    /// ahead in its lane.
    pub fn drive_in_traffic(&mut self, car: &CarView, traffic: &[Traffic]) -> DriverInput {
        self.drive_known(car, traffic, None)
    }

    /// [`Autopilot::drive_in_traffic`], taking the car's projection onto the line from
    /// `near` when it answers the same search ([`DriveLine::project_near_known`]).
    pub fn drive_known(
        &mut self,
        car: &CarView,
        traffic: &[Traffic],
        near: Option<&NearProjection>,
    ) -> DriverInput {
        let first = self.last.is_none();
        let projection = match self.last {
            Some(last) => self.line.project_near_known(car.position, last, near),
            None => self.line.project(car.position),
        };
        self.last = Some(projection);
        let (s, lateral) = place_on(&self.line, projection, car.position);
        let speed = car.velocity.dot(car.forward);
        let v = speed.max(0.0);
        let length = self.line.length();
        let t = self.tuning;
        if first {
            // Start in the lane the car stands in (a grid column).
            self.lane = lateral.clamp(-t.max_lane, t.max_lane);
            self.lane_target = self.lane;
        }
        // Signed distance along the line to another car, m: positive ahead.
        let along = |o: &Traffic| {
            let d = (o.s - s).rem_euclid(length);
            if d > length / 2.0 { d - length } else { d }
        };
        let others = traffic.iter().filter(|o| along(o).abs() > 0.5);
        let in_lane = |o: &Traffic, lane: f32| (o.lateral - lane).abs() < t.lane_width;
        // A car alongside in the strip between this lane and the line (and a lane beyond
        // either) blocks the drift back to the line.
        let (lo, hi) = (
            self.lane.min(t.home_lane) - t.lane_width,
            self.lane.max(t.home_lane) + t.lane_width,
        );
        // One pass over the others, each one's distance along the line worked out once: the
        // leader is the nearest car ahead in the lane being driven to, or a standing car
        // still in the way of where this car actually is (pulling out from behind it, the
        // lane clears it before the car does); the first of equals, as `min_by` takes it.
        let mut leader: Option<(f64, &Traffic)> = None;
        let mut beside = false;
        let sighted = traffic.iter().map(|o| (along(o), o));
        for (ahead, o) in sighted.filter(|(ahead, _)| ahead.abs() > 0.5) {
            let in_the_way = o.speed < 1.0 && (o.lateral - lateral).abs() < CAR_WIDTH;
            if (in_lane(o, self.lane) || in_the_way)
                && ahead > 0.0
                && ahead < 150.0
                && leader.is_none_or(|(nearest, _)| ahead.total_cmp(&nearest).is_lt())
            {
                leader = Some((ahead, o));
            }
            beside |= ahead.abs() < 10.0 && (lo..hi).contains(&o.lateral);
        }
        let plan_here = self.planned_speed(s);
        let held_up = leader.filter(|&(ahead, o)| ahead < 50.0 && o.speed < plan_here - 1.5);
        if self.stopping {
            self.lane_target = t.max_lane;
        } else if let Some((_, slow)) = held_up.filter(|&(_, o)| {
            t.passing
                && ((o.speed < 1.0 && v < t.crawl_speed) || self.straight_ahead(s, t.pass_room))
        }) {
            // Pull out beside it, on the nearer side that is clear from 10 m behind to 40 m
            // ahead and on the road.
            let mut sides = [slow.lateral + t.lane_change, slow.lateral - t.lane_change];
            sides.sort_by(|a, b| (a - self.lane).abs().total_cmp(&(b - self.lane).abs()));
            let clear = |lane: f32| {
                lane.abs() <= t.max_lane
                    && !others
                        .clone()
                        .any(|o| in_lane(o, lane) && (-10.0..40.0).contains(&along(o)))
            };
            if let Some(&lane) = sides.iter().find(|&&l| clear(l)) {
                self.lane_target = lane;
            }
        } else if !beside {
            self.lane_target = t.home_lane;
        }
        // Lanes change gently; the return to the line is slower still.
        let rate = if self.lane_target == t.home_lane {
            t.lane_return
        } else {
            t.lane_speed
        } * crate::tick::TICK_DT;
        self.lane += (self.lane_target - self.lane).clamp(-rate, rate);
        let follow = leader.map(|(ahead, o)| {
            // Close to the gap at 1 m/s per metre of shortfall, never faster than 3 m/s over.
            let gap = ahead as f32 - 6.0;
            let want = t.following_time * v;
            let limit = o.speed + ((gap - want) * 1.0).clamp(-30.0, 3.0);
            // Brake lights close ahead: brake now, whether or not the gap is closing yet.
            let lights = t.brake_lights && o.braking && gap < 3.0 * v.max(10.0);
            if lights {
                limit.min(o.speed.min(v) - 2.0)
            } else {
                limit
            }
        });
        let steering = self.steer(car, projection, v);

        // Speed: the plan a little ahead, held by throttle or brake.
        let mut target = if self.stopping {
            0.0
        } else {
            self.planned_speed(projection.s + (t.speed_preview * v) as f64)
        };
        if let Some(limit) = follow {
            target = target.min(limit.max(0.0));
        }
        let (mut throttle, mut brake) = self.pedals(car, target, speed);
        if self.stopping {
            // No creeping once it is all but stopped: hold it on the brakes.
            throttle = 0.0;
            if v < 2.0 {
                brake = 1.0;
            }
        }
        DriverInput {
            steering,
            throttle,
            brake,
            ..Default::default()
        }
    }

    /// The inputs for the next tick in lane `lane` (m left of the line) at speed `target`
    /// (m/s, capped by the speed plan a little ahead), whatever the others do: traffic, whose
    /// speed its own car-following model sets.
    pub fn drive_lane(
        &mut self,
        car: &CarView,
        near: Option<&NearProjection>,
        lane: f32,
        target: f32,
    ) -> DriverInput {
        let projection = match self.last {
            Some(last) => self.line.project_near_known(car.position, last, near),
            None => self.line.project(car.position),
        };
        self.last = Some(projection);
        let speed = car.velocity.dot(car.forward);
        let v = speed.max(0.0);
        self.lane = lane;
        self.lane_target = lane;
        let steering = self.steer(car, projection, v);
        let plan = self.planned_speed(projection.s + (self.tuning.speed_preview * v) as f64);
        let (throttle, brake) = self.pedals(car, target.min(plan), speed);
        DriverInput {
            steering,
            throttle,
            brake,
            ..Default::default()
        }
    }

    /// Where the car is along the line, m, once it has been driven a tick.
    pub fn s(&self) -> Option<f64> {
        self.last.map(|p| p.s)
    }

    /// Steering: pure pursuit on the aim point in the lane, curvature feed-forward, yaw
    /// damping.
    fn steer(&mut self, car: &CarView, projection: Projection, v: f32) -> f32 {
        let t = self.tuning;
        let reach = (t.lookahead_time * v).clamp(t.min_lookahead, t.max_lookahead);
        let aim = self.point(projection.s + reach as f64);
        let to = (aim - car.position).as_vec3().truncate();
        let fwd = car.forward.truncate().normalize_or_zero();
        let (sin_a, cos_a) = (fwd.perp_dot(to), fwd.dot(to));
        let alpha = libm::atan2f(sin_a, cos_a);
        let pursuit = 2.0 * libm::sinf(alpha) / to.length().max(1.0);
        let wb = self.limits.wheelbase;
        let max = self.limits.max_steer;
        let yaw_error = v * pursuit - car.yaw_rate;
        // Integrate only while moving and not saturated; hold a third of the range at most.
        if v > 3.0 {
            self.trim = (self.trim + t.yaw_integral * yaw_error * crate::tick::TICK_DT)
                .clamp(-max / 3.0, max / 3.0);
        }
        let delta = libm::atanf(wb * pursuit) + t.yaw_gain * yaw_error + self.trim;
        (delta / max).clamp(-1.0, 1.0)
    }

    /// Throttle and brake holding speed `target` (m/s) from `speed`, with the traction
    /// control and the ABS.
    fn pedals(&self, car: &CarView, target: f32, speed: f32) -> (f32, f32) {
        let t = self.tuning;
        let error = target - speed;
        let mut throttle = (t.pedal_gain * error + 0.1).clamp(0.0, 1.0);
        let brake = (-t.pedal_gain * (error + 0.5)).clamp(0.0, 1.0);
        let peak = self.limits.peak_slip;
        if let Some(slip) = car.drive_slip {
            let over = slip / (t.traction_slip * peak);
            if over > 0.7 {
                throttle *= ((1.0 - over) / 0.3).clamp(0.0, 1.0);
            }
        }
        (throttle, self.abs(car, brake))
    }

    /// `brake` eased by the ABS where a wheel is locking.
    pub fn abs(&self, car: &CarView, brake: f32) -> f32 {
        match car.brake_slip {
            Some(slip) => {
                let over = -slip / (self.tuning.abs_slip * self.limits.peak_slip);
                if over > 0.7 {
                    brake * ((1.0 - over) / 0.3).clamp(0.2, 1.0)
                } else {
                    brake
                }
            }
            None => brake,
        }
    }

    pub fn limits(&self) -> &CarLimits {
        &self.limits
    }

    /// The point `s` metres along the line, moved sideways by the lane offset.
    fn point(&self, s: f64) -> DVec3 {
        let (p, dir) = self.line.point_at(s);
        let left = DVec3::new(-dir.y, dir.x, 0.0).normalize_or_zero();
        p + left * self.lane as f64
    }
}

/// Signed curvature at every knot from the turn between chords about
/// [`CURVATURE_SPAN`] metres long either side.
fn curvature(line: &DriveLine) -> Vec<f32> {
    let knots = line.knots();
    let n = knots.len();
    let len = line.length();
    (0..n)
        .map(|i| {
            let s = line.knot_s(i);
            let (back, _) = line.point_at(s - CURVATURE_SPAN);
            let (ahead, _) = line.point_at(s + CURVATURE_SPAN);
            let (a, b) = ((knots[i] - back).truncate(), (ahead - knots[i]).truncate());
            let turn = libm::atan2(a.perp_dot(b), a.dot(b));
            let arc = (a.length() + b.length()).min(len).max(1e-6);
            (2.0 * turn / arc) as f32
        })
        .collect()
}

/// Corner speeds from curvature and grip, then braking zones by a backward pass around the
/// closed line (twice, so the zone before knot 0 is found too). Braking in a corner gets
/// only what the friction ellipse leaves beside the cornering force.
fn speed_plan(
    line: &DriveLine,
    curvature: &[f32],
    limits: &CarLimits,
    tuning: &AutopilotTuning,
) -> Vec<f32> {
    let a_lat = tuning.cornering_grip * limits.lateral_mu * GRAVITY;
    let a_brake = tuning.braking_grip * limits.longitudinal_mu * GRAVITY;
    let mut plan: Vec<f32> = curvature
        .iter()
        .map(|k| {
            libm::sqrtf(a_lat / k.abs().max(1e-6))
                .min(tuning.max_speed)
                .max(5.0)
        })
        .collect();
    let n = plan.len();
    let ds = |i: usize| {
        let next = if i + 1 == n {
            line.length()
        } else {
            line.knot_s(i + 1)
        };
        (next - line.knot_s(i)) as f32
    };
    let a_lat_peak = limits.lateral_mu * GRAVITY;
    for _ in 0..2 {
        for i in (0..n).rev() {
            let next = plan[(i + 1) % n];
            let used = (next * next * curvature[i].abs() / a_lat_peak).min(1.0);
            let a = a_brake * libm::sqrtf(1.0 - used * used).max(0.1);
            let reachable = libm::sqrtf(next * next + 2.0 * a * ds(i));
            plan[i] = plan[i].min(reachable);
        }
    }
    plan
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(radius: f64, knots: usize) -> DriveLine {
        DriveLine::new(
            (0..knots)
                .map(|k| {
                    let a = k as f64 / knots as f64 * std::f64::consts::TAU;
                    DVec3::new(radius * libm::cos(a), radius * libm::sin(a), 0.0)
                })
                .collect(),
        )
    }

    fn limits() -> CarLimits {
        CarLimits {
            wheelbase: 2.5,
            max_steer: 0.3,
            lateral_mu: 1.0,
            longitudinal_mu: 1.0,
            peak_slip: 0.15,
            brake_decel: 12.0,
        }
    }

    #[test]
    fn curvature_of_a_circle_is_one_over_its_radius() {
        // Counter-clockwise: turning left, positive.
        let k = curvature(&circle(50.0, 200));
        for c in k {
            assert!((c - 0.02).abs() < 2e-4, "{c}");
        }
    }

    #[test]
    fn corner_speed_follows_the_grip() {
        // v = sqrt(0.7 · 1.0 · 9.81 · 50) = 18.53 m/s on a 50 m circle.
        let pilot = Autopilot::new(circle(50.0, 200), limits(), AutopilotTuning::default());
        let v = pilot.planned_speed(10.0);
        assert!((v - 18.53).abs() < 0.1, "{v}");
    }

    #[test]
    fn the_plan_brakes_before_a_corner() {
        // A 1 km straight then a hairpin: speed falls as v² = v_c² + 2 a d approaching it.
        let line = stadium(1000.0, 20.0, 20);
        let pilot = Autopilot::new(line, limits(), AutopilotTuning::default());
        let corner = pilot.planned_speed(1000.0 + 31.4);
        let a_brake = 0.45 * 9.81;
        for d in [100.0f32, 200.0, 300.0] {
            let v = pilot.planned_speed(1000.0 - d as f64);
            let expected = (corner * corner + 2.0 * a_brake * d).sqrt().min(85.0);
            assert!(
                (v - expected).abs() < 0.05 * expected,
                "{d} m before: {v} vs {expected}"
            );
        }
        assert!(pilot.planned_speed(500.0) <= 85.0);
    }

    /// A stadium: a straight of `length` m east from the origin (knots every 10 m), a half
    /// circle of `radius` m in `arc` segments, the straight back west and the half circle
    /// home.
    fn stadium(length: f64, radius: f64, arc: usize) -> DriveLine {
        let n = (length / 10.0) as usize;
        let half_circle = |centre_x: f64, from: f64| {
            (1..arc).map(move |k| {
                let a = from + k as f64 / arc as f64 * std::f64::consts::PI;
                DVec3::new(
                    centre_x + radius * libm::cos(a),
                    radius + radius * libm::sin(a),
                    0.0,
                )
            })
        };
        let mut knots: Vec<DVec3> = (0..=n)
            .map(|k| DVec3::new(k as f64 * 10.0, 0.0, 0.0))
            .collect();
        knots.extend(half_circle(length, -std::f64::consts::FRAC_PI_2));
        knots.extend(
            (0..=n)
                .rev()
                .map(|k| DVec3::new(k as f64 * 10.0, 2.0 * radius, 0.0)),
        );
        knots.extend(half_circle(0.0, std::f64::consts::FRAC_PI_2));
        DriveLine::new(knots)
    }

    /// A car on the stadium's first straight at `x`, on the line, heading east at `v` m/s.
    fn eastbound(x: f64, v: f32) -> CarView {
        CarView {
            position: DVec3::new(x, 0.0, 0.0),
            forward: Vec3::X,
            velocity: Vec3::X * v,
            yaw_rate: 0.0,
            drive_slip: None,
            brake_slip: None,
            braking: false,
        }
    }

    #[test]
    fn a_driver_closes_on_a_slower_car_only_to_its_gap() {
        let slow = Traffic {
            s: 330.0,
            lateral: 0.0,
            speed: 20.0,
            braking: false,
        };
        // Alone at 30 m/s on the straight: full throttle towards the planned 85 m/s.
        let mut pilot = Autopilot::new(
            stadium(2000.0, 100.0, 32),
            limits(),
            AutopilotTuning::default(),
        );
        assert_eq!(pilot.drive(&eastbound(300.0, 30.0)).throttle, 1.0);
        // 30 m behind a car doing 20 m/s, inside the 0.6 s x 30 m/s + 6 m gap: brakes.
        let mut pilot = Autopilot::new(
            stadium(2000.0, 100.0, 32),
            limits(),
            AutopilotTuning::default(),
        );
        let input = pilot.drive_in_traffic(&eastbound(300.0, 30.0), &[slow]);
        assert!(input.throttle == 0.0 && input.brake > 0.0, "{input:?}");
        // The same car in the other lane is no reason to slow down.
        let mut pilot = Autopilot::new(
            stadium(2000.0, 100.0, 32),
            limits(),
            AutopilotTuning::default(),
        );
        let beside = Traffic {
            lateral: 3.5,
            ..slow
        };
        assert_eq!(
            pilot
                .drive_in_traffic(&eastbound(300.0, 30.0), &[beside])
                .throttle,
            1.0
        );
    }

    #[test]
    fn a_held_up_driver_pulls_out_to_pass_on_a_straight_but_not_before_a_corner() {
        let tuning = AutopilotTuning::default();
        let pass = |x: f64| {
            let mut pilot = Autopilot::new(stadium(2000.0, 100.0, 32), limits(), tuning);
            let slow = Traffic {
                s: x + 30.0,
                lateral: 0.0,
                speed: 20.0,
                braking: false,
            };
            // One second of being held up.
            for _ in 0..120 {
                pilot.drive_in_traffic(&eastbound(x, 25.0), &[slow]);
            }
            pilot.lane
        };
        // Mid-straight: the lane moves at 1 m/s towards 3.5 m beside the slow car.
        let lane = pass(500.0);
        assert!((lane.abs() - 1.0).abs() < 0.02, "{lane}");
        // 100 m before the hairpin there is no room to pass: it stays behind, on the line.
        assert_eq!(pass(1900.0), 0.0);
    }

    #[test]
    fn a_driver_held_up_by_a_car_standing_in_a_corner_pulls_out_round_it() {
        // Regression: on a 50 m circle (a corner all the way) a car standing on the line
        // held the autopilot behind it for good: passes waited for a straight.
        let standing = Traffic {
            s: 130.0,
            lateral: 0.0,
            speed: 0.0,
            braking: false,
        };
        let mut pilot = Autopilot::new(circle(50.0, 200), limits(), AutopilotTuning::default());
        let (p, dir) = pilot.line.point_at(100.0);
        let at = |v: f32| CarView {
            position: p,
            forward: dir.as_vec3(),
            velocity: dir.as_vec3() * v,
            yaw_rate: v / 50.0,
            drive_slip: None,
            brake_slip: None,
            braking: false,
        };
        // At corner speed it only brakes: no lane change at the limit.
        let fast = pilot.drive_in_traffic(&at(17.0), &[standing]);
        assert!(fast.brake > 0.0, "{fast:?}");
        assert_eq!(pilot.lane_target, 0.0);
        // Slowed to a crawl, it picks a side a lane change away.
        pilot.drive_in_traffic(&at(6.0), &[standing]);
        assert!(
            (pilot.lane_target.abs() - AutopilotTuning::default().lane_change).abs() < 1e-6,
            "{}",
            pilot.lane_target
        );
        // A slow car (not standing) in the corner is still followed, not passed.
        let mut follower = Autopilot::new(circle(50.0, 200), limits(), AutopilotTuning::default());
        let slow = Traffic {
            speed: 4.0,
            ..standing
        };
        follower.drive_in_traffic(&at(6.0), &[slow]);
        assert_eq!(follower.lane_target, 0.0);
    }

    #[test]
    fn a_driver_pulling_out_from_behind_a_standing_car_does_not_drive_into_it() {
        // Regression: a car standing on the grid (its player idle) with a car 8 m behind it
        // in the same column. The one behind pulls out; its lane cleared the standing car
        // before its body did, it went to full throttle and pushed the standing car 60 m.
        let standing = Traffic {
            s: 308.0,
            lateral: 3.5,
            speed: 0.0,
            braking: false,
        };
        let mut pilot = Autopilot::new(
            stadium(2000.0, 100.0, 32),
            limits(),
            AutopilotTuning::default(),
        );
        // The driver sits 2.5 m left of the line, its lane already moved to the line.
        let car = CarView {
            position: DVec3::new(300.0, 2.5, 0.0),
            ..eastbound(300.0, 2.0)
        };
        pilot.drive_in_traffic(&car, &[standing]);
        pilot.lane = 0.0;
        pilot.lane_target = 0.0;
        let input = pilot.drive_in_traffic(&car, &[standing]);
        assert!(input.throttle < 0.5 && input.brake > 0.0, "{input:?}");
        // Once its body is clear of the standing car, it goes.
        let clear = CarView {
            position: DVec3::new(300.0, 1.0, 0.0),
            ..car
        };
        assert_eq!(pilot.drive_in_traffic(&clear, &[standing]).throttle, 1.0);
    }
}
