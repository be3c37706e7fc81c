//! One car's figures in one tick ([`Telemetry`]), and as a CSV row.

use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::tick::{TICK_HZ, Tick};
use crate::world::World;
use glam::{DVec3, Vec3};
use std::fmt::Write;

/// One wheel's line of telemetry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelTelemetry {
    /// rad
    pub slip_angle: f32,
    pub slip_ratio: f32,
    /// Tyre forces in the contact frame (x forward, y left) and the load, N.
    pub fx: f32,
    pub fy: f32,
    pub fz: f32,
    /// Suspension compression from full droop, m.
    pub travel: f32,
}

/// Where a racing car is on its lap.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LapPoint {
    /// Laps completed (0 on the first lap).
    pub laps: u32,
    /// How far into the lap in progress it has been credited along the drive line, m (0
    /// until a car starting behind the line first crosses it).
    pub distance: f64,
}

/// What one car did in one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Telemetry {
    pub tick: Tick,
    /// World position of the body origin, m.
    pub position: DVec3,
    /// World velocity, m/s.
    pub velocity: Vec3,
    /// Yaw rate about world up, rad/s (positive turning left).
    pub yaw_rate: f32,
    pub rpm: f32,
    pub gear: i8,
    /// Mean steering angle of the steered wheels, rad.
    pub steer_angle: f32,
    /// What the driver (a person or the autopilot) applied this tick, after the race's
    /// start gate.
    pub input: DriverInput,
    /// What an accelerometer at the body origin reads, m/s²: the velocity's change over the
    /// tick less gravity, along the body's forward axis (positive speeding up) and its left
    /// axis (positive turning left). Zero on a car's first sample ([`super::Sampler`]).
    pub accel_long: f32,
    pub accel_lat: f32,
    /// Where it is on its lap; None outside a race (a scenario on its own).
    pub lap: Option<LapPoint>,
    pub wheels: Vec<WheelTelemetry>,
}

impl Telemetry {
    /// Reads car `id` after the world's last step (no accelerations and no lap: a
    /// [`super::Sampler`] adds them).
    pub fn capture(world: &World, id: EntityId) -> Self {
        let frame = world
            .body_frame(id)
            .expect("telemetry for a car in the world");
        let v = world.vehicle(id).expect("telemetry for a car in the world");
        let steered: Vec<f32> = v
            .wheels
            .iter()
            .zip(&v.state.wheels)
            .filter(|(w, _)| w.suspension.max_steer > 0.0)
            .map(|(_, s)| s.steer)
            .collect();
        Telemetry {
            tick: world.tick(),
            position: world.world_position(id).expect("car in the world"),
            velocity: frame.linvel,
            yaw_rate: frame.angvel.z,
            rpm: v.rpm(),
            gear: v.state.gearbox.gear,
            steer_angle: if steered.is_empty() {
                0.0
            } else {
                steered.iter().sum::<f32>() / steered.len() as f32
            },
            input: v.input,
            accel_long: 0.0,
            accel_lat: 0.0,
            lap: None,
            wheels: v
                .wheels
                .iter()
                .zip(&v.state.wheels)
                .map(|(w, s)| WheelTelemetry {
                    slip_angle: s.tyre.slip_angle,
                    slip_ratio: s.tyre.slip_ratio,
                    fx: s.tyre.fx,
                    fy: s.tyre.fy,
                    fz: s.tyre.fz,
                    travel: w.suspension.max_length - s.length,
                })
                .collect(),
        }
    }

    /// Horizontal speed, m/s.
    pub fn speed(&self) -> f32 {
        self.velocity.truncate().length()
    }

    /// CSV header for a car with `wheels` wheels.
    pub fn csv_header(wheels: usize) -> String {
        let mut h = String::from(
            "time_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,yaw_rate_rad_s,rpm,gear,\
             steering,throttle,brake,handbrake,steer_angle_rad,accel_long_m_s2,accel_lat_m_s2,\
             lap,lap_distance_m",
        );
        for i in 0..wheels {
            for f in [
                "slip_angle_rad",
                "slip_ratio",
                "fx_n",
                "fy_n",
                "fz_n",
                "travel_m",
            ] {
                let _ = write!(h, ",w{i}_{f}");
            }
        }
        h
    }

    /// This tick as one CSV line (no newline). Outside a race the lap columns are empty; the
    /// lap is numbered from 1.
    pub fn csv_row(&self) -> String {
        let mut r = format!(
            "{:.6},{:.6},{:.6},{:.6},{:.5},{:.5},{:.5},{:.5},{:.1},{}",
            self.tick as f64 / TICK_HZ as f64,
            self.position.x,
            self.position.y,
            self.position.z,
            self.velocity.x,
            self.velocity.y,
            self.velocity.z,
            self.yaw_rate,
            self.rpm,
            self.gear
        );
        let i = &self.input;
        let _ = write!(
            r,
            ",{:.4},{:.4},{:.4},{:.4},{:.5},{:.4},{:.4}",
            i.steering,
            i.throttle,
            i.brake,
            i.handbrake,
            self.steer_angle,
            self.accel_long,
            self.accel_lat
        );
        match self.lap {
            Some(l) => {
                let _ = write!(r, ",{},{:.3}", l.laps + 1, l.distance);
            }
            None => r.push_str(",,"),
        }
        for w in &self.wheels {
            let _ = write!(
                r,
                ",{:.5},{:.5},{:.1},{:.1},{:.1},{:.5}",
                w.slip_angle, w.slip_ratio, w.fx, w.fy, w.fz, w.travel
            );
        }
        r
    }
}

/// Velocity `v` as it changed from `before` over `ticks` ticks, less gravity, along
/// `rotation`'s forward (+y) and left (-x) axes, m/s²: an accelerometer's reading.
pub fn body_accel(before: Vec3, v: Vec3, rotation: glam::Quat, ticks: Tick) -> (f32, f32) {
    let per_s = TICK_HZ as f32 / ticks.max(1) as f32;
    let specific = (v - before) * per_s + Vec3::new(0.0, 0.0, crate::world::GRAVITY);
    let forward = rotation * Vec3::Y;
    let left = rotation * -Vec3::X;
    (specific.dot(forward), specific.dot(left))
}
