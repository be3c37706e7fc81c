//! CPrismaticSuspension (seed 3.12): the wheel slides along a joint axis within travel
//! limits on a spring with bump and rebound damping; the body roll axis decides which part
//! of the tyre force goes through the spring and which straight into the body.
//!
//! The split follows the seed: the part of the contact force that makes a torque about the
//! roll axis accelerates the wheel along its joint; the rest is passed to the body as if it
//! acted on the roll axis. Concretely, for a force `F` at contact point `C`, the torque about
//! the roll axis (point `P`, direction `r`) is `τ = r · ((C − P) × F)`; a unit force along
//! the joint axis `a` at `C` makes `λ = r · ((C − P) × a)`; so the wheel gets `Q = τ / λ`
//! along `a` and the body gets `F − Q a`, which has no torque about the roll axis. This is
//! a swing axle pivoting on the roll axis, and it gives the classic roll-centre behaviour:
//! the higher the roll axis, the more of the lateral load transfer is carried geometrically
//! at that axle instead of through its springs, and the more that axle's tyres lose grip.

use crate::blueprint::PrismaticBlueprint;
use glam::Vec3;

/// Smallest roll-axis lever |λ| accepted, m. Below it the roll axis passes (nearly) through
/// the wheel's line of motion and `Q = τ / λ` would explode; the loader rejects such
/// geometry, and at run time the lever is held at this size.
pub const MIN_ROLL_LEVER: f32 = 0.05;

/// Suspension constants in the body frame (VRF).
#[derive(Clone, Debug)]
pub struct Suspension {
    pub mount: Vec3,
    pub axis: Vec3,
    /// Steering axis: the joint axis, pointed up so positive steering turns left.
    pub steer_axis: Vec3,
    pub roll_point: Vec3,
    pub roll_axis: Vec3,
    pub max_steer: f32,
    pub toe: f32,
    /// Which way the hub faces: +1 toward +x, -1 toward -x (from `DefaultRotation`).
    pub hub_side: f32,
    pub drive: f32,
    pub brake: f32,
    pub hand_brake: f32,
    pub brake_torque: f32,
    pub wheel_inertia: f32,
    pub wheel_mass: f32,
    pub spring_length: f32,
    pub spring_stiffness: f32,
    pub damping_bump: f32,
    pub damping_rebound: f32,
    pub min_length: f32,
    pub max_length: f32,
}

impl Suspension {
    pub fn new(bp: &PrismaticBlueprint) -> Self {
        let v = |a: [f32; 3]| Vec3::from_array(a);
        let axis = v(bp.joint_axis).normalize();
        Suspension {
            mount: v(bp.joint_mount),
            axis,
            steer_axis: if axis.z > 0.0 { axis } else { -axis },
            roll_point: v(bp.roll_point),
            roll_axis: v(bp.roll_axis).normalize(),
            max_steer: bp.max_steering_rotation,
            toe: bp.toe,
            hub_side: if libm::cosf(bp.default_rotation) >= 0.0 {
                1.0
            } else {
                -1.0
            },
            drive: bp.drive,
            brake: bp.brake,
            hand_brake: bp.hand_brake,
            brake_torque: bp.brake_torque,
            wheel_inertia: bp.inertia,
            wheel_mass: bp.mass,
            spring_length: bp.spring_length,
            spring_stiffness: bp.spring_stiffness,
            damping_bump: bp.damping_bump,
            damping_rebound: bp.damping_rebound,
            min_length: bp.min_length,
            max_length: bp.max_length,
        }
    }

    /// Spring plus damper force on the wheel along the joint axis, N (positive pushes the
    /// wheel away from the mount), at joint length `length` m moving at `rate` m/s.
    /// Negative rates (toward the mount) are bump, positive ones rebound (seed 3.12).
    pub fn spring_damper(&self, length: f32, rate: f32) -> f32 {
        let damping = if rate < 0.0 {
            self.damping_bump
        } else {
            self.damping_rebound
        };
        self.spring_stiffness * (self.spring_length - length) - damping * rate
    }

    /// Velocity of the contact point per unit joint rate, in one frame with `axis`,
    /// `roll_point` and `roll_axis`: the swing about the roll axis, scaled so that its
    /// component along the joint axis is 1 (`J = u / (a · u)` with `u = r × (C − P)`).
    /// The generalized force of a contact force `F` on the joint is `F · J = τ / λ`; using
    /// the same `J` for the contact's velocity keeps the coupling passive (no energy made).
    pub fn jacobian(axis: Vec3, roll_point: Vec3, roll_axis: Vec3, contact: Vec3) -> Vec3 {
        let u = roll_axis.cross(contact - roll_point);
        let mut lever = axis.dot(u);
        if lever.abs() < MIN_ROLL_LEVER {
            lever = MIN_ROLL_LEVER.copysign(lever);
        }
        u / lever
    }

    /// Splits force `force` acting at `contact` into the generalized force on the joint,
    /// N along `axis`, and the part passed straight to the body (which has no torque about
    /// the roll axis).
    pub fn split(
        axis: Vec3,
        roll_point: Vec3,
        roll_axis: Vec3,
        contact: Vec3,
        force: Vec3,
    ) -> (f32, Vec3) {
        let q = force.dot(Self::jacobian(axis, roll_point, roll_axis, contact));
        (q, force - q * axis)
    }

    /// Steering angle of this wheel for steering input `steer` in [-1, 1], rad.
    pub fn steer_angle(&self, steer: f32) -> f32 {
        steer * self.max_steer + self.toe
    }

    /// Joint length at rest under tyre load `load` N (spring carries load minus the wheel's
    /// own weight), clamped to the travel limits.
    pub fn static_length(&self, load: f32, gravity: f32) -> f32 {
        let spring = (load - self.wheel_mass * gravity).max(0.0);
        (self.spring_length - spring / self.spring_stiffness)
            .clamp(self.min_length, self.max_length)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AXIS: Vec3 = Vec3::new(0.0, 0.0, -1.0);
    const ROLL_AXIS: Vec3 = Vec3::new(0.0, 1.0, 0.0);

    #[test]
    fn vertical_load_goes_entirely_through_the_spring() {
        // The seed's left front: roll point 0.3 above the centre of gravity, contact at
        // (-0.78, 1.22, -0.3).
        let (q, body) = Suspension::split(
            AXIS,
            Vec3::new(0.0, 1.42, 0.3),
            ROLL_AXIS,
            Vec3::new(-0.78, 1.22, -0.3),
            Vec3::Z * 2500.0,
        );
        assert!(
            (q + 2500.0).abs() < 1e-2,
            "pushes the wheel toward the mount"
        );
        assert!(body.length() < 1e-2);
    }

    #[test]
    fn lateral_force_jacks_by_roll_centre_height_over_half_track() {
        // Roll centre h = 0.4 m above the contact, half track b = 0.78 m: a lateral force F
        // puts h/b · F straight into the body vertically (the geometric load transfer).
        let contact = Vec3::new(-0.78, 0.0, -0.3);
        let roll_point = Vec3::new(0.0, 0.0, 0.1);
        let f = Vec3::X * 1000.0;
        let (q, body) = Suspension::split(AXIS, roll_point, ROLL_AXIS, contact, f);
        let ratio = 0.4 / 0.78;
        assert!((q - ratio * 1000.0).abs() < 1e-2);
        assert!((body - Vec3::new(1000.0, 0.0, ratio * 1000.0)).length() < 1e-2);
        // What the body gets makes no torque about the roll axis.
        assert!(ROLL_AXIS.dot((contact - roll_point).cross(body)).abs() < 1e-2);
        // A roll centre on the ground: no jacking, the body gets the lateral force unchanged.
        let (q0, body0) = Suspension::split(AXIS, Vec3::new(0.0, 0.0, -0.3), ROLL_AXIS, contact, f);
        assert!(q0.abs() < 1e-3 && (body0 - f).length() < 1e-3);
    }

    #[test]
    fn longitudinal_force_about_a_longitudinal_roll_axis_goes_to_the_body() {
        let (q, body) = Suspension::split(
            AXIS,
            Vec3::new(0.0, 1.42, 0.3),
            ROLL_AXIS,
            Vec3::new(-0.78, 1.22, -0.3),
            Vec3::Y * 900.0,
        );
        assert!(q.abs() < 1e-3);
        assert!((body - Vec3::Y * 900.0).length() < 1e-3);
    }

    #[test]
    fn static_sag_is_load_over_stiffness() {
        let s = Suspension {
            mount: Vec3::ZERO,
            axis: AXIS,
            steer_axis: Vec3::Z,
            roll_point: Vec3::ZERO,
            roll_axis: ROLL_AXIS,
            max_steer: 0.2,
            toe: 0.0,
            hub_side: 1.0,
            drive: 0.0,
            brake: 1.0,
            hand_brake: 0.0,
            brake_torque: 1500.0,
            wheel_inertia: 1.0,
            wheel_mass: 30.0,
            spring_length: 0.3,
            spring_stiffness: 50000.0,
            damping_bump: 3000.0,
            damping_rebound: 5000.0,
            min_length: 0.075,
            max_length: 0.3,
        };
        // A quarter of 1000 kg + 30 kg of wheel on the tyre: the spring carries 1000/4 · g.
        let load = (250.0 + 30.0) * 9.81;
        let sag = 0.3 - s.static_length(load, 9.81);
        assert!(
            (sag - 250.0 * 9.81 / 50000.0).abs() < 1e-6,
            "m·g/k = 4.905 cm, got {sag}"
        );
        // 5 cm compressed: 2500 N of spring, plus bump or minus rebound damping at 0.1 m/s.
        assert!((s.spring_damper(0.25, -0.1) - (2500.0 + 300.0)).abs() < 1e-2);
        assert!((s.spring_damper(0.25, 0.1) - (2500.0 - 500.0)).abs() < 1e-2);
    }
}
