//! Per-tick telemetry of one car, as the CLI writes it to CSV.

use crate::ids::EntityId;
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
    pub wheels: Vec<WheelTelemetry>,
}

impl Telemetry {
    /// Reads car `id` after the world's last step.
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
        let mut h = String::from("time_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,yaw_rate_rad_s,rpm,gear");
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

    /// This tick as one CSV line (no newline).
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
