//! CMyFirstCar (seed 3.8.2): a rigid body on prismatic suspensions with tyres, driven by an
//! engine through clutch, gearbox and differential.
//!
//! rapier owns the chassis body (its mass, inertia, collisions and integration). Once per
//! tick the vehicle model reads the body's pose and velocity, runs [`SUBSTEPS`] substeps of
//! the stiff parts it owns (wheel travel, wheel spin, tyre rings, engine), and hands the
//! body the summed impulse of everything the wheels did to it; rapier then steps.
//!
//! Simplifications, all small against the forces involved: the body's pose and velocity are
//! frozen during a tick's substeps (its point velocities are extrapolated linearly); the
//! wheel's joint feels gravity but not the body's own acceleration; the engine's torque
//! reaction on the body (a roll moment for a longitudinal engine) is not applied.

//!
//! Its parts, each a module:
//! - [`engine`]: torque curves, idle governor and rev limiter.
//! - [`gearbox`]: ratios, automatic shifting and the shift time.
//! - [`drivetrain`]: clutch, differential and the spin solver that couples them.
//! - [`suspension`]: the prismatic joint with its roll axis, spring, dampers and stops.
//! - [`tyre`]: the rigid ring clamped by the steady-state slip model.
//! - [`aero`]: drag and lift.
//! - [`aids`]: anti-lock brakes, traction control and the automatic.
//! - [`curve`]: the piecewise-linear curves the parts are tabulated with.

pub mod aero;
pub mod aids;
pub mod curve;
pub mod drivetrain;
pub mod engine;
pub mod gearbox;
pub mod suspension;
pub mod tyre;

use crate::aero::Aero;
use crate::aids::{AidTuning, Aids};
use crate::blueprint::Assembly;
use crate::digest::Digest;
use crate::drivetrain::{Clutch, Differential, SpinWheel, solve_spin};
use crate::engine::Engine;
use crate::gearbox::{Gearbox, GearboxState};
use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::suspension::Suspension;
use crate::tick::{SUBSTEP_DT, SUBSTEPS, TICK_DT};
use crate::tyre::{PatchMotion, Tyre, TyreState, TyreTuning};
use glam::{Quat, Vec3};

/// Most wheels a vehicle may have (the spin solver keeps per-wheel impulses on the stack).
pub const MAX_WHEELS: usize = 8;

/// The road under one wheel, found by a ray cast along its joint axis once per tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundHit {
    /// A point on the road, in the physics frame.
    pub point: Vec3,
    /// Unit normal of the road there.
    pub normal: Vec3,
    /// Surface friction factor (1 on dry asphalt).
    pub grip: f32,
    /// Surface rolling-resistance factor (1 on asphalt).
    pub rolling: f32,
    /// Whether the surface is the road (asphalt, kerbs) for track limits.
    pub road: bool,
}

/// One wheel's constants.
#[derive(Clone, Debug)]
pub struct Wheel {
    pub name: String,
    pub id: EntityId,
    pub suspension: Suspension,
    pub tyre: Tyre,
    pub hub_offset: f32,
    pub width: f32,
}

/// One wheel's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelState {
    /// Joint length (distance of the wheel centre from the mount along the axis), m.
    pub length: f32,
    /// Its rate, m/s.
    pub rate: f32,
    /// Spin, rad/s, positive rolling forward.
    pub omega: f32,
    /// Spin angle in [0, 2π), rad (for the renderer).
    pub angle: f32,
    /// Steering angle about the joint axis, rad.
    pub steer: f32,
    /// True when the tyre touched the ground in the last substep.
    pub contact: bool,
    /// True when that ground was the road (asphalt, kerbs), not grass, gravel or a wall.
    pub on_road: bool,
    pub tyre: TyreState,
}

/// A vehicle's whole state apart from the rapier body.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VehicleState {
    /// Engine speed, rad/s.
    pub engine_speed: f32,
    pub gearbox: GearboxState,
    /// Mean clutch torque of the last substep, N·m.
    pub clutch_torque: f32,
    pub wheels: Vec<WheelState>,
}

/// A car built from an [`Assembly`].
#[derive(Clone, Debug)]
pub struct Vehicle {
    /// Id of the body; the wheels' ids follow it.
    pub id: EntityId,
    pub name: String,
    /// The car model it is drawn from (the assembly's `<Car model>`); None: a plain box.
    pub model: Option<String>,
    pub engine: Engine,
    pub gearbox: Gearbox,
    pub clutch: Clutch,
    pub differential: Differential,
    pub aero: Option<Aero>,
    pub wheels: Vec<Wheel>,
    /// Driven wheels joined by the differential, as index pairs (left, right).
    pub diff_pairs: Vec<(usize, usize)>,
    /// Drive share per wheel, summing to 1 over the driven wheels.
    pub drive_share: Vec<f32>,
    /// Drive-share-weighted tyre radius of the driven wheels, m.
    pub drive_radius: f32,
    /// Chassis mass including the wheels, kg, and its centre in the body frame.
    pub mass: f32,
    pub centre_of_mass: Vec3,
    /// Principal inertia about the centre of mass, wheels included, kg·m².
    pub inertia: Vec3,
    pub state: VehicleState,
    pub input: DriverInput,
    /// ABS and traction control as set ([`Vehicle::set_aids`]); whether the gearbox is
    /// automatic is its own [`Gearbox::auto`].
    aids: Aids,
    pub aid_tuning: AidTuning,
}

/// The chassis as the vehicle model sees it during one tick.
#[derive(Clone, Copy, Debug)]
pub struct BodyFrame {
    pub translation: Vec3,
    pub rotation: Quat,
    pub linvel: Vec3,
    pub angvel: Vec3,
    /// World-space centre of mass.
    pub com: Vec3,
}

impl BodyFrame {
    fn point(&self, local: Vec3) -> Vec3 {
        self.translation + self.rotation * local
    }
    fn velocity_at(&self, p: Vec3) -> Vec3 {
        self.linvel + self.angvel.cross(p - self.com)
    }
}

/// Impulse for the chassis from one tick of the vehicle model.
#[derive(Clone, Copy, Debug, Default)]
pub struct BodyImpulse {
    pub linear: Vec3,
    /// About the world-space centre of mass.
    pub angular: Vec3,
}

impl BodyImpulse {
    fn add(&mut self, force_times_dt: Vec3, at: Vec3, com: Vec3) {
        self.linear += force_times_dt;
        self.angular += (at - com).cross(force_times_dt);
    }
}

impl Vehicle {
    /// The vehicle of `assembly` outside any world, at rest (ids 0, 1, ...; default tyre
    /// tuning): for what only needs its constants (drawing it, reading its limits).
    pub fn of_assembly(assembly: &Assembly) -> Self {
        let ids: Vec<EntityId> = (0..=assembly.wheels.len() as u32).map(EntityId).collect();
        Vehicle::new(assembly, &ids, TyreTuning::default())
    }

    /// Builds the vehicle's constants; `ids` are the body's then each wheel's, in order.
    pub fn new(assembly: &Assembly, ids: &[EntityId], tuning: TyreTuning) -> Self {
        let car = &assembly.car;
        let wheels: Vec<Wheel> = assembly
            .wheels
            .iter()
            .zip(&ids[1..])
            .map(|(w, &id)| Wheel {
                name: w.name.clone(),
                id,
                suspension: Suspension::new(&w.suspension),
                tyre: Tyre::new(&w.wheel.tyre, tuning),
                hub_offset: w.wheel.hub_offset,
                width: w.wheel.width,
            })
            .collect();
        let total_drive: f32 = wheels.iter().map(|w| w.suspension.drive).sum();
        let drive_share = wheels
            .iter()
            .map(|w| {
                if total_drive > 0.0 {
                    w.suspension.drive / total_drive
                } else {
                    0.0
                }
            })
            .collect();
        let diff_pairs = differential_pairs(&wheels);
        let drive_radius = wheels
            .iter()
            .zip(&drive_share)
            .map(|(w, k): (&Wheel, &f32)| w.tyre.radius * k)
            .sum::<f32>();

        // The wheels ride with the body: their mass joins the chassis as point masses at
        // their rest positions; their travel along the joint is the separate degree of freedom.
        let rb = &car.rigid_body;
        let body_com = Vec3::from_array(rb.centre_of_mass);
        let mut mass = rb.mass;
        let mut moment = body_com * rb.mass;
        for w in &wheels {
            let s = &w.suspension;
            let p = s.mount + s.axis * s.spring_length;
            mass += s.wheel_mass;
            moment += p * s.wheel_mass;
        }
        let com = moment / mass;
        let offset = body_com - com;
        let mut inertia = Vec3::from_array(rb.inertia) + parallel_axis(offset, rb.mass);
        for w in &wheels {
            let s = &w.suspension;
            inertia += parallel_axis(s.mount + s.axis * s.spring_length - com, s.wheel_mass);
        }

        let state = VehicleState {
            wheels: vec![WheelState::default(); wheels.len()],
            ..VehicleState::default()
        };
        let mut vehicle = Vehicle {
            id: ids[0],
            name: car.name.clone(),
            model: assembly.model.clone(),
            engine: Engine::new(&car.engine),
            gearbox: Gearbox::new(&car.gearbox),
            clutch: Clutch::new(&car.clutch),
            differential: Differential::new(&car.differential),
            aero: car.aero.as_ref().map(Aero::new),
            wheels,
            diff_pairs,
            drive_share,
            drive_radius: if drive_radius > 0.0 {
                drive_radius
            } else {
                0.3
            },
            mass,
            centre_of_mass: com,
            inertia,
            state,
            input: DriverInput::default(),
            aids: Aids {
                abs: false,
                traction: false,
                automatic: car.gearbox.auto,
            },
            aid_tuning: AidTuning::default(),
        };
        vehicle.restart();
        vehicle
    }

    /// Puts the state back as built: engine at idle, first gear, wheels at rest at their
    /// spring length with relaxed tyres. In place, without allocating: a reset car keeps
    /// its memory where it was (the fleet benchmark is 25 % slower with each car's state
    /// cloned beside it).
    pub fn restart(&mut self) {
        self.state.engine_speed = self.engine.idle_speed;
        self.state.gearbox = GearboxState::default();
        self.state.clutch_torque = 0.0;
        for (w, s) in self.wheels.iter().zip(&mut self.state.wheels) {
            *s = WheelState {
                length: w.suspension.spring_length,
                ..WheelState::default()
            };
        }
    }

    /// Height of the body frame's origin above flat ground at static equilibrium, m, with
    /// the wheel states set to match (joint lengths and spins for forward speed `speed`).
    pub fn settle_on_flat_ground(&mut self, gravity: f32, speed: f32) -> f32 {
        let loads = self.static_loads(gravity);
        let mut height = 0.0;
        for ((w, s), load) in self
            .wheels
            .iter_mut()
            .zip(&mut self.state.wheels)
            .zip(loads)
        {
            w.tyre.nominal_load = load;
            let susp = &w.suspension;
            s.length = susp.static_length(load, gravity);
            s.rate = 0.0;
            s.omega = speed / w.tyre.radius;
            s.tyre = TyreState::default();
            let sink = load / w.tyre.vertical_stiffness;
            let centre = susp.mount + susp.axis * s.length;
            height += -(centre.z - (w.tyre.radius - sink));
        }
        self.state.wheels.iter_mut().for_each(|s| s.contact = true);
        self.pick_gear_for_speed(speed);
        height / self.wheels.len().max(1) as f32
    }

    /// Static tyre loads on flat ground, N: weight split between the axles by the lever
    /// rule along y, evenly between the wheels of an axle.
    fn static_loads(&self, gravity: f32) -> Vec<f32> {
        let weight = self.mass * gravity;
        let y = |w: &Wheel| w.suspension.mount.y;
        let cy = self.centre_of_mass.y;
        let (front, rear): (Vec<_>, Vec<_>) = self.wheels.iter().partition(|w| y(w) >= cy);
        if front.is_empty() || rear.is_empty() {
            return vec![weight / self.wheels.len() as f32; self.wheels.len()];
        }
        let mean = |ws: &[&Wheel]| ws.iter().map(|w| y(w)).sum::<f32>() / ws.len() as f32;
        let (yf, yr) = (mean(&front), mean(&rear));
        let front_total = weight * (cy - yr) / (yf - yr);
        self.wheels
            .iter()
            .map(|w| {
                if y(w) >= cy {
                    front_total / front.len() as f32
                } else {
                    (weight - front_total) / rear.len() as f32
                }
            })
            .collect()
    }

    /// Selects the gear an automatic gearbox would hold at `speed` m/s and matches the
    /// engine speed to it (for scenarios that start rolling).
    fn pick_gear_for_speed(&mut self, speed: f32) {
        if speed <= 0.0 {
            return;
        }
        let shaft = self.shaft_speed();
        let top = self.gearbox.top_gear();
        let gear = (1..=top)
            .find(|&g| self.gearbox.total_ratio(g) * shaft < self.gearbox.upshift_speed)
            .unwrap_or(top);
        self.state.gearbox.gear = gear;
        self.state.engine_speed = (self.gearbox.total_ratio(gear) * shaft)
            .clamp(self.engine.idle_speed, self.engine.max_speed);
    }

    /// Speed of the differential's input, rad/s: the drive-share-weighted wheel spin.
    pub fn shaft_speed(&self) -> f32 {
        self.state
            .wheels
            .iter()
            .zip(&self.drive_share)
            .map(|(s, k)| s.omega * k)
            .sum()
    }

    /// Engine speed in revolutions per minute.
    pub fn rpm(&self) -> f32 {
        self.state.engine_speed * 60.0 / std::f32::consts::TAU
    }

    /// Ray-cast origin and direction for each wheel this tick: from the mount along the
    /// joint axis, as far as the droop stop plus the tyre radius and a margin.
    pub fn wheel_rays(&self, body: BodyFrame) -> impl Iterator<Item = (Vec3, Vec3, f32)> + '_ {
        self.wheels.iter().map(move |w| {
            let s = &w.suspension;
            (
                body.point(s.mount),
                body.rotation * s.axis,
                s.max_length + w.tyre.radius + 0.25,
            )
        })
    }

    /// The aids it drives with: none but the blueprint's automatic until set.
    pub fn aids(&self) -> Aids {
        Aids {
            automatic: self.gearbox.auto,
            ..self.aids
        }
    }

    /// Drives with `aids` from the next tick on (a setting: [`Vehicle::restart`] keeps it).
    pub fn set_aids(&mut self, aids: Aids) {
        self.aids = aids;
        self.gearbox.auto = aids.automatic;
    }

    /// One tick of the vehicle model. `ground[i]` is the road under wheel `i` (None: in
    /// the air). Returns the impulse to apply to the chassis before rapier steps.
    pub fn step(
        &mut self,
        body: &BodyFrame,
        ground: &[Option<GroundHit>],
        gravity: Vec3,
    ) -> BodyImpulse {
        let input = self.input;
        self.input.shift = 0;
        let up = body.rotation * Vec3::Z;
        let car_forward = body.rotation * Vec3::Y;
        let car_speed = body.linvel.dot(car_forward);

        // The automatic shifts on road speed, not wheel speed, so wheelspin does not
        // force upshifts (the same logic a transmission controller applies).
        let ratio_now = self.gearbox.total_ratio(self.state.gearbox.gear);
        let input_speed = (ratio_now * car_speed / self.drive_radius).abs();
        self.gearbox.update(
            &mut self.state.gearbox,
            TICK_DT,
            input.shift,
            input.throttle,
            input_speed,
            car_speed,
        );
        let gear = self.state.gearbox.gear;
        let shifting = self.state.gearbox.shift_left > 0.0;
        let ratio = self.gearbox.total_ratio(gear);
        // Traction control eases the throttle by the most spinning driven wheel.
        let traction = if self.aids.traction {
            self.wheels
                .iter()
                .zip(&self.state.wheels)
                .zip(&self.drive_share)
                .filter(|((_, s), share)| **share > 0.0 && s.contact)
                .map(|((w, s), _)| {
                    self.aid_tuning
                        .throttle_share(s.tyre.slip_ratio, w.tyre.longitudinal.peak_slip)
                })
                .fold(1.0f32, f32::min)
        } else {
            1.0
        };
        // Without traction control the share is 1, and x · 1 is x to the bit.
        let driver_throttle = if shifting {
            0.0
        } else {
            input.throttle * traction
        };

        // Per-wheel quantities that hold for the whole tick.
        let n = self.wheels.len();
        let mut frames = [WheelFrame::default(); MAX_WHEELS];
        for (i, (w, s)) in self.wheels.iter().zip(&mut self.state.wheels).enumerate() {
            let susp = &w.suspension;
            s.steer = susp.steer_angle(input.steering);
            let steer = Quat::from_axis_angle(susp.steer_axis, s.steer);
            let mount = body.point(susp.mount);
            let axis = body.rotation * susp.axis;
            let heading = body.rotation * (steer * Vec3::Y);
            let outward = body.rotation * (steer * Vec3::X) * susp.hub_side;
            let hit = ground.get(i).copied().flatten();
            let normal = hit.map_or(up, |h| h.normal);

            let fwd = (heading - normal * normal.dot(heading)).normalize_or(heading);
            frames[i] = WheelFrame {
                mount,
                mount_velocity: body.velocity_at(mount),
                axis,
                roll_point: body.point(susp.roll_point),
                roll_axis: body.rotation * susp.roll_axis,
                hub: outward * w.hub_offset,
                fwd,
                left: normal.cross(fwd),
                hit,
                brake: susp.brake_torque
                    * (susp.brake * input.brake + susp.hand_brake * input.handbrake),
                foot_brake: susp.brake_torque * susp.brake * input.brake,
                hand_brake: susp.brake_torque * susp.hand_brake * input.handbrake,
            };
        }

        let mut impulse = BodyImpulse::default();
        let h = SUBSTEP_DT;
        let mut spins = [SpinWheel::default(); MAX_WHEELS];
        for k in 0..SUBSTEPS {
            let tau = k as f32 * h;
            for i in 0..n {
                let (w, s, f) = (&self.wheels[i], &mut self.state.wheels[i], &frames[i]);
                let susp = &w.suspension;
                let centre = f.mount + f.mount_velocity * tau + f.axis * s.length;
                let mut tyre_force = Vec3::ZERO;
                let mut rolling = 0.0;
                let mut contact = centre;
                let mut jacobian = f.axis;
                s.contact = false;
                if let Some(hit) = f.hit {
                    let height = hit.normal.dot(centre - hit.point);
                    let sink = w.tyre.radius - height;
                    if sink > 0.0 {
                        contact = centre - hit.normal * height + f.hub;
                        jacobian = Suspension::jacobian(f.axis, f.roll_point, f.roll_axis, contact);
                        let v = body.velocity_at(contact) + jacobian * s.rate;
                        let sink_rate = -hit.normal.dot(v);
                        let fz = (w.tyre.vertical_stiffness * sink
                            + w.tyre.vertical_damping * sink_rate)
                            .max(0.0);
                        let (vx, vy) = (f.fwd.dot(v), f.left.dot(v));
                        let patch = w.tyre.ring_step(
                            &mut s.tyre,
                            h,
                            PatchMotion {
                                vx,
                                vy,
                                tread: s.omega * w.tyre.radius,
                            },
                            fz,
                            hit.grip,
                        );
                        tyre_force = hit.normal * fz + f.fwd * patch.fx + f.left * patch.fy;
                        rolling = w.tyre.rolling_resistance * hit.rolling * fz * w.tyre.radius;
                        s.contact = true;
                        s.on_road = hit.road;
                    }
                }
                if !s.contact {
                    w.tyre.lift_off(&mut s.tyre);
                }

                // The joint (seed 3.12): the tyre force's roll-axis part Q, the spring, the
                // damper and the wheel's weight accelerate the wheel along its joint; the body
                // gets the tyre force less what went into that acceleration.
                let q = tyre_force.dot(jacobian);
                let spring = susp.spring_damper(s.length, s.rate);
                let weight = susp.wheel_mass * gravity.dot(jacobian);
                let joint_force = q + spring + weight;
                impulse.add((tyre_force - jacobian * joint_force) * h, contact, body.com);
                s.rate += h * joint_force / susp.wheel_mass;
                s.length += h * s.rate;
                let stop = if s.length < susp.min_length {
                    Some(susp.min_length)
                } else if s.length > susp.max_length {
                    Some(susp.max_length)
                } else {
                    None
                };
                if let Some(limit) = stop {
                    // The stop takes the wheel's relative momentum into the body.
                    impulse.add(jacobian * (susp.wheel_mass * s.rate), contact, body.com);
                    s.length = limit;
                    s.rate = 0.0;
                }

                // ABS eases the foot brake of a wheel locking now (its slip this substep).
                // Without it the sum is the one a car without aids has always had, to the bit.
                let brake = if self.aids.abs && s.contact {
                    let share = self.aid_tuning.brake_share(
                        s.tyre.slip_ratio,
                        w.tyre.longitudinal.peak_slip,
                        car_speed,
                    );
                    f.foot_brake * share + f.hand_brake
                } else {
                    f.brake
                };
                spins[i] = SpinWheel {
                    omega: s.omega,
                    inertia: susp.wheel_inertia,
                    torque: -s.tyre.fx * w.tyre.radius,
                    brake: brake + rolling,
                    drive_share: self.drive_share[i],
                };
            }

            let speed = self.state.engine_speed;
            let throttle = self.engine.effective_throttle(speed, driver_throttle);
            let engine_torque = self.engine.torque(speed, throttle);
            let capacity = if shifting {
                0.0
            } else {
                self.clutch.max_torque * self.clutch.engagement(speed, self.engine.idle_speed)
            };
            let result = solve_spin(
                h,
                &mut self.state.engine_speed,
                self.engine.inertia,
                engine_torque,
                ratio,
                capacity,
                self.differential,
                &self.diff_pairs,
                &mut spins[..n],
            );
            self.state.clutch_torque = result.clutch_torque;
            for ((s, spin), f) in self.state.wheels.iter_mut().zip(&spins[..n]).zip(&frames) {
                // The tyre force went to the body whole, at the contact patch; the part of
                // its torque that spun the wheel up is not the body's (ω points to the left).
                impulse.angular -= f.left * (spin.inertia * (spin.omega - s.omega));
                s.omega = spin.omega;
                s.angle = (s.angle + spin.omega * h).rem_euclid(std::f32::consts::TAU);
            }
        }

        if let Some(aero) = &self.aero {
            let at = body.point(aero.centre);
            impulse.add(aero.force(body.velocity_at(at), up) * TICK_DT, at, body.com);
        }
        impulse
    }

    /// Feeds this vehicle's whole state into `d`.
    pub fn digest(&self, d: &mut Digest) {
        let st = &self.state;
        d.u32(self.id.0);
        d.f32s(&[
            st.engine_speed,
            st.gearbox.shift_left,
            st.gearbox.since_shift,
            st.clutch_torque,
        ]);
        d.i32(st.gearbox.gear as i32);
        let i = &self.input;
        d.f32s(&[i.steering, i.throttle, i.brake, i.handbrake]);
        d.i32(i.shift as i32);
        for w in &st.wheels {
            d.f32s(&[w.length, w.rate, w.omega, w.angle, w.steer]);
            d.f32s(&[w.tyre.deflection_lat, w.tyre.deflection_long]);
            d.u32(w.contact as u32);
        }
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct WheelFrame {
    mount: Vec3,
    mount_velocity: Vec3,
    axis: Vec3,
    roll_point: Vec3,
    roll_axis: Vec3,
    /// Offset of the tyre's centre plane from the hub, world.
    hub: Vec3,
    fwd: Vec3,
    left: Vec3,
    hit: Option<GroundHit>,
    /// Brake torque, N·m: both brakes', and apart the pedal's (which ABS eases) and the
    /// handbrake's.
    brake: f32,
    foot_brake: f32,
    hand_brake: f32,
}

/// Diagonal of a point mass's inertia about an origin `offset` away, kg·m².
fn parallel_axis(offset: Vec3, mass: f32) -> Vec3 {
    let o2 = offset * offset;
    mass * Vec3::new(o2.y + o2.z, o2.x + o2.z, o2.x + o2.y)
}

/// Pairs of driven wheels that mirror each other across the car's centre line.
fn differential_pairs(wheels: &[Wheel]) -> Vec<(usize, usize)> {
    let driven: Vec<usize> = (0..wheels.len())
        .filter(|&i| wheels[i].suspension.drive > 0.0)
        .collect();
    let mut pairs = Vec::new();
    for (k, &a) in driven.iter().enumerate() {
        for &b in &driven[k + 1..] {
            let (ma, mb) = (wheels[a].suspension.mount, wheels[b].suspension.mount);
            if (ma.y - mb.y).abs() < 0.1 && ma.x * mb.x < 0.0 {
                pairs.push((a, b));
            }
        }
    }
    pairs
}

/// A change of velocity in one tick above this, m/s, is a knock: braking at 1.5 g changes
/// it by 0.12 m/s a tick.
pub const IMPACT_THRESHOLD: f32 = 0.5;

/// The knock `impact` (m/s, fading) after a tick that changed a car's velocity by `dv`
/// m/s: a change above [`IMPACT_THRESHOLD`] is a knock; the last one fades by a tenth a tick.
pub fn knock(impact: f32, dv: f32) -> f32 {
    (impact * 0.9).max(if dv > IMPACT_THRESHOLD { dv } else { 0.0 })
}
