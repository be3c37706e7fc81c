//! The parsed, validated form of a car assembly: every value in SI units, every optional
//! extension of the seed's format already filled with its documented default.
//!
//! Vectors are in the vehicle reference frame (VRF) of the seed: +x to the right, +y forward,
//! +z up, origin at the body's centre of gravity.

/// A point or direction in the vehicle reference frame, metres (or unit-less for axes).
pub type Vrf = [f32; 3];

/// A complete car: the `<Blueprint type="assembly">` with its car and wheels resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Assembly {
    /// `name` of the assembly blueprint (e.g. `CarAssembly1`).
    pub name: String,
    /// `<Car name>`: the body's part name (e.g. `Body`); the renderer finds its mesh by it.
    pub body: String,
    /// The `<Car>` the assembly names (`file` resolved and parsed).
    pub car: CarBlueprint,
    /// One entry per `<Wheel>` of the assembly, in file order, each joined to its suspension.
    pub wheels: Vec<WheelAssembly>,
    /// `<Car model>`: the car model it is drawn from (`/cars/NAME.glb` on the server; see
    /// [`crate::model`]); None draws a plain box.
    pub model: Option<String>,
}

impl Assembly {
    /// A digest of everything loaded for this car (its assembly, car and wheel files as
    /// parsed, so layout and comments in the files do not count): two cars with the same
    /// digest drive the same. Every float is hashed by its exact value (Rust prints the
    /// shortest text that reads back to the same bits).
    pub fn digest(&self) -> u64 {
        // The model is how the car looks, not how it drives: the digest is of the rest,
        // printed as the assembly was before it had a model (so recorded digests hold).
        #[derive(Debug)]
        #[allow(dead_code)]
        struct Assembly<'a> {
            name: &'a String,
            body: &'a String,
            car: &'a CarBlueprint,
            wheels: &'a Vec<WheelAssembly>,
        }
        let drives = Assembly {
            name: &self.name,
            body: &self.body,
            car: &self.car,
            wheels: &self.wheels,
        };
        let mut d = crate::digest::Digest::default();
        d.bytes(format!("{drives:?}").as_bytes());
        d.finish()
    }
}

/// One `<Wheels><Wheel name file mount>` of an assembly.
#[derive(Clone, Debug, PartialEq)]
pub struct WheelAssembly {
    /// The wheel's `name` (e.g. `Wheel_FL`); the renderer finds its mesh by it.
    pub name: String,
    /// The `<Prismatic>` of the car whose `name` equals this wheel's `mount`.
    pub suspension: PrismaticBlueprint,
    /// The wheel and tyre blueprint from `file`.
    pub wheel: WheelBlueprint,
}

/// `<MyFirstCar>` and the elements inside it.
#[derive(Clone, Debug, PartialEq)]
pub struct CarBlueprint {
    /// `<Blueprint id>` of the car file (e.g. `p917`).
    pub id: String,
    /// `<MyFirstCar name>` (e.g. `Porsche 917`).
    pub name: String,
    pub rigid_body: RigidBodyBlueprint,
    pub engine: EngineBlueprint,
    pub gearbox: GearboxBlueprint,
    pub clutch: ClutchBlueprint,
    pub differential: DifferentialBlueprint,
    /// `None` when the car has no `<Aerodynamics>` element: no drag, no lift.
    pub aero: Option<AeroBlueprint>,
    pub collider: ColliderBlueprint,
    /// Every `<Suspension><Prismatic>`, in file order.
    pub suspensions: Vec<PrismaticBlueprint>,
}

/// `<RigidBody mass inertia [vCentreOfMass_VRF]>`.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidBodyBlueprint {
    /// `mass`, kg, of the sprung body (the wheels' `Mass` comes on top). > 0.
    pub mass: f32,
    /// `inertia`, kg·m², principal moments about the VRF x, y, z axes. Each > 0.
    pub inertia: Vrf,
    /// Extension `vCentreOfMass_VRF`, m: where the centre of gravity lies in the VRF.
    /// Default `0 0 0` (the VRF origin is the centre of gravity, as in the seed).
    pub centre_of_mass: Vrf,
}

/// `<Engine torque maxspeed [idlespeed] [inertia]>` with optional `<TorqueCurve>` children.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineBlueprint {
    /// `torque`, N·m: peak torque at full throttle. > 0.
    pub torque: f32,
    /// `maxspeed`, rad/s: the rev limiter; fuel is cut above it. > idle_speed.
    pub max_speed: f32,
    /// Extension `idlespeed`, rad/s: the idle governor holds the engine here.
    /// Default `0.12 · maxspeed`.
    pub idle_speed: f32,
    /// Extension `inertia`, kg·m², of the crank, flywheel and clutch disc. Default 0.2. > 0.
    pub inertia: f32,
    /// `<TorqueCurve throttle="full" points="speed:torque ...">`: (rad/s, N·m) pairs sorted by
    /// speed. Default: the seed-style curve derived from `torque` and `maxspeed`
    /// (see `default_full_curve`).
    pub full_throttle: Vec<(f32, f32)>,
    /// `<TorqueCurve throttle="zero" ...>`: engine braking, torques <= 0.
    /// Default: `default_zero_curve`.
    pub zero_throttle: Vec<(f32, f32)>,
}

/// Shape of the default full-throttle curve: (fraction of `maxspeed`, fraction of `torque`).
pub const DEFAULT_FULL_CURVE: [(f32, f32); 6] = [
    (0.0, 0.45),
    (0.12, 0.55),
    (0.3, 0.8),
    (0.6, 1.0),
    (0.85, 0.92),
    (1.0, 0.8),
];
/// Shape of the default zero-throttle (engine braking) curve, same units as the full one.
pub const DEFAULT_ZERO_CURVE: [(f32, f32); 3] = [(0.0, 0.0), (0.12, -0.04), (1.0, -0.16)];

/// The default full-throttle curve for a seed-style `<Engine torque maxspeed>`.
pub fn default_full_curve(torque: f32, max_speed: f32) -> Vec<(f32, f32)> {
    DEFAULT_FULL_CURVE
        .iter()
        .map(|&(w, t)| (w * max_speed, t * torque))
        .collect()
}

/// The default zero-throttle curve for a seed-style `<Engine torque maxspeed>`.
pub fn default_zero_curve(torque: f32, max_speed: f32) -> Vec<(f32, f32)> {
    DEFAULT_ZERO_CURVE
        .iter()
        .map(|&(w, t)| (w * max_speed, t * torque))
        .collect()
}

/// `<Gearbox autogears [ratios] [reverse] [finaldrive] [shifttime] [upshiftspeed] [downshiftspeed]>`.
#[derive(Clone, Debug, PartialEq)]
pub struct GearboxBlueprint {
    /// `autogears="1"`: shift automatically on engine speed. `"0"`: only on request.
    pub auto: bool,
    /// Extension `ratios`: forward gear ratios, first gear first, each > 0.
    /// Default `3.4 2.3 1.7 1.3 1.05 0.88`.
    pub ratios: Vec<f32>,
    /// Extension `reverse`: reverse gear ratio (a positive number). Default 3.2.
    pub reverse: f32,
    /// Extension `finaldrive`: final drive ratio. Default 3.2. > 0.
    pub final_drive: f32,
    /// Extension `shifttime`, s: the clutch is open and the throttle cut this long per shift.
    /// Default 0.12. >= 0.
    pub shift_time: f32,
    /// Extension `upshiftspeed`, rad/s: automatic upshift above this engine speed.
    /// Default `0.92 · maxspeed`.
    pub upshift_speed: f32,
    /// Extension `downshiftspeed`, rad/s: automatic downshift below this engine speed.
    /// Default `0.5 · maxspeed`. < upshift_speed.
    pub downshift_speed: f32,
}

/// The defaults of the optional extensions, in one place: the loader fills them in and the
/// field docs above quote them.
pub mod defaults {
    /// Idle speed as a fraction of `maxspeed`.
    pub const IDLE_SPEED_FRACTION: f32 = 0.12;
    /// Engine inertia, kg·m².
    pub const ENGINE_INERTIA: f32 = 0.2;
    /// Reverse and final drive ratios.
    pub const REVERSE_RATIO: f32 = 3.2;
    pub const FINAL_DRIVE: f32 = 3.2;
    /// Shift time, s.
    pub const SHIFT_TIME: f32 = 0.12;
    /// Automatic up- and downshift speeds as fractions of `maxspeed`.
    pub const UPSHIFT_FRACTION: f32 = 0.92;
    pub const DOWNSHIFT_FRACTION: f32 = 0.5;
    /// Clutch torque as a multiple of the engine's peak torque.
    pub const CLUTCH_TORQUE_FACTOR: f32 = 1.5;
    /// Clutch engagement speed: idle plus this fraction of the way to `maxspeed`.
    pub const CLUTCH_ENGAGE_FRACTION: f32 = 0.3;
    /// Limited-slip preload, N·m, and lock ratio.
    pub const LSD_PRELOAD: f32 = 50.0;
    pub const LSD_LOCK_RATIO: f32 = 0.3;
    /// Air density, kg/m³.
    pub const AIR_DENSITY: f32 = 1.225;
    /// Chassis collider friction and restitution.
    pub const COLLIDER_FRICTION: f32 = 0.5;
    pub const COLLIDER_RESTITUTION: f32 = 0.1;
    /// A convex-hull collider's points must span at least this far out of every plane, m.
    pub const HULL_MIN_THICKNESS: f32 = 0.01;
    /// Bump stop as a fraction of `SpringLength`.
    pub const MIN_LENGTH_FRACTION: f32 = 0.25;
    /// Tyre damping as time constants, s: damping = this · stiffness.
    pub const LATERAL_DAMPING_TIME: f32 = 0.03;
    pub const VERTICAL_DAMPING_TIME: f32 = 0.0015;
    pub const TORSIONAL_DAMPING_TIME: f32 = 0.005;
    /// Rolling resistance coefficient.
    pub const ROLLING_RESISTANCE: f32 = 0.012;
}

/// Default forward ratios of a gearbox without `ratios`.
pub const DEFAULT_GEAR_RATIOS: [f32; 6] = [3.4, 2.3, 1.7, 1.3, 1.05, 0.88];

/// Extension `<Clutch [torque] [engagespeed]>`: the automatic clutch.
#[derive(Clone, Debug, PartialEq)]
pub struct ClutchBlueprint {
    /// `torque`, N·m: friction torque of the fully closed clutch. Default `1.5 · engine torque`.
    pub max_torque: f32,
    /// `engagespeed`, rad/s: engine speed at which the automatic clutch is fully closed; it
    /// opens linearly down to idle speed. Default `idle + 0.3 · (maxspeed - idle)`.
    pub engage_speed: f32,
}

/// Extension `<Differential type [preload] [lockratio]>` on the driven wheels.
#[derive(Clone, Debug, PartialEq)]
pub enum DifferentialBlueprint {
    /// `type="open"` (the default): equal torque to both sides.
    Open,
    /// `type="limitedslip"`: a clutch-pack LSD whose locking torque is
    /// `preload + lockratio · |input torque|`.
    LimitedSlip {
        /// `preload`, N·m. Default 50. >= 0.
        preload: f32,
        /// `lockratio`, unit-less. Default 0.3. In [0, 1].
        lock_ratio: f32,
    },
    /// `type="locked"`: a spool; both sides turn together.
    Locked,
}

/// Extension `<Aerodynamics dragarea [liftarea] [vCentre_VRF] [airdensity]>`.
#[derive(Clone, Debug, PartialEq)]
pub struct AeroBlueprint {
    /// `dragarea`, m²: drag coefficient times frontal area (Cd·A). >= 0.
    pub drag_area: f32,
    /// `liftarea`, m²: lift coefficient times area (Cl·A); negative is downforce. Default 0.
    pub lift_area: f32,
    /// `vCentre_VRF`, m: centre of pressure where drag and lift act. Default `0 0 0`.
    pub centre: Vrf,
    /// `airdensity`, kg/m³. Default 1.225. > 0.
    pub air_density: f32,
}

/// Extension `<Collider halfextents|points [vOffset_VRF] [friction] [restitution]>`: the
/// chassis shape used for car-car and car-wall contacts, a box or a convex hull.
#[derive(Clone, Debug, PartialEq)]
pub struct ColliderBlueprint {
    /// `halfextents`, m, along VRF x, y, z. Each > 0. Default: x = max |mount x| + 0.1,
    /// y = max |mount y| + 0.6, z = 0.35. With `points`, the half size of the hull's
    /// bounding box.
    pub half_extents: Vrf,
    /// `vOffset_VRF`, m: box centre. Default `0 0 0.15`. With `points`, the centre of the
    /// hull's bounding box.
    pub offset: Vrf,
    /// `points="x y z, x y z, ..."`, m, in the VRF: the chassis is the convex hull of
    /// these points instead of the box. At least 4, not all in one plane; `halfextents`
    /// and `vOffset_VRF` are not given with it. Default: none (the box).
    pub hull: Option<Vec<Vrf>>,
    /// `friction`, unit-less. Default 0.5.
    pub friction: f32,
    /// `restitution`, unit-less, in [0, 1]. Default 0.1.
    pub restitution: f32,
}

/// `<Prismatic>`: one wheel's suspension (seed 3.12, appendix 7.5.2).
#[derive(Clone, Debug, PartialEq)]
pub struct PrismaticBlueprint {
    /// `name`: the mount an assembly's `<Wheel mount>` refers to (e.g. `Left Front`).
    pub name: String,
    /// `vJointMount_VRF`, m: top of the prismatic joint, where the spring is mounted.
    pub joint_mount: Vrf,
    /// `vJointAxis_VRF`: unit direction in which the wheel moves away from the mount
    /// (normalized on load; must not be zero). Also the steering axis.
    pub joint_axis: Vrf,
    /// `vRollPoint_VRF`, m: a point on the body roll axis for this wheel.
    pub roll_point: Vrf,
    /// `vRollAxis_VRF`: unit direction of the body roll axis (normalized on load).
    pub roll_axis: Vrf,
    /// `DefaultRotation`, rad: the wheel's rotation about the joint axis at zero steering; it
    /// says which way the hub faces (cos > 0: outer face toward +x).
    pub default_rotation: f32,
    /// `MaxSteeringRotation`, rad: steering angle at full steering input. In [0, 1.2].
    pub max_steering_rotation: f32,
    /// `Drive`: weight of this wheel in the drive torque split, in [0, 1]; the drivetrain
    /// normalizes the weights over the driven wheels (two fronts at 1.0 take half each).
    pub drive: f32,
    /// `Brake`: factor of the brake pedal applied to this wheel, in [0, 1].
    pub brake: f32,
    /// `HandBrake`: factor of the handbrake applied to this wheel, in [0, 1].
    pub hand_brake: f32,
    /// `BrakeTorque`, N·m: brake torque at full pedal (times `Brake`). >= 0.
    pub brake_torque: f32,
    /// `Inertia`, kg·m²: the wheel's spin inertia. > 0.
    pub inertia: f32,
    /// `Mass`, kg: the wheel's unsprung mass. > 0.
    pub mass: f32,
    /// `SpringLength`, m: spring relaxation length (joint length at zero spring force). > 0.
    pub spring_length: f32,
    /// `SpringStiffness`, N/m. > 0.
    pub spring_stiffness: f32,
    /// `DampingBump`, N·s/m: damping while the wheel moves toward the mount. >= 0.
    pub damping_bump: f32,
    /// `DampingRebound`, N·s/m: damping while the wheel moves away from the mount. >= 0.
    pub damping_rebound: f32,
    /// Extension `MinLength`, m: bump stop (shortest joint length). Default `0.25 · SpringLength`.
    pub min_length: f32,
    /// Extension `MaxLength`, m: droop stop (longest joint length). Default `SpringLength`.
    /// > min_length.
    pub max_length: f32,
    /// Extension `Toe`, rad: static steer of this wheel; positive turns its front
    /// counter-clockwise seen from above (toward the car's left). Default 0.
    pub toe: f32,
}

/// A wheel blueprint file: `<Wheel Width HubOffset Radius>` and its `<Tyre>`.
#[derive(Clone, Debug, PartialEq)]
pub struct WheelBlueprint {
    /// `<Blueprint id>` (e.g. `FrontTyre`).
    pub id: String,
    /// `<Wheel name>`.
    pub name: String,
    /// `Width`, m. > 0.
    pub width: f32,
    /// `HubOffset`, m: offset of the tyre's centre plane from the hub along the axle, outward.
    pub hub_offset: f32,
    /// `Radius`, m, of the rim/wheel. > 0.
    pub radius: f32,
    pub tyre: TyreBlueprint,
}

/// `<Tyre>` (seed 3.11 and 7.5.3).
#[derive(Clone, Debug, PartialEq)]
pub struct TyreBlueprint {
    /// `name`.
    pub name: String,
    /// `Radius`, m: unloaded rolling radius of the ring. > 0.
    pub radius: f32,
    /// `LateralStiffness`, N/m: the ring's lateral spring. > 0.
    pub lateral_stiffness: f32,
    /// `VerticalStiffness`, N/m: the ring's vertical (radial) spring. > 0.
    pub vertical_stiffness: f32,
    /// `TorsionalStiffness`, N·m/rad: the ring's torsional spring about the axle. > 0.
    pub torsional_stiffness: f32,
    /// `MyLat`: peak lateral friction coefficient. > 0.
    pub my_lat: f32,
    /// `MyLong`: peak longitudinal friction coefficient. > 0.
    pub my_long: f32,
    /// `MySlide`: sliding friction coefficient reached at `SlipSlide*`. > 0.
    pub my_slide: f32,
    /// `SlipPeakLat`, rad: slip angle of peak lateral force. > 0.
    pub slip_peak_lat: f32,
    /// `SlipSlideLat`, rad: slip angle from which the tyre slides. > slip_peak_lat.
    pub slip_slide_lat: f32,
    /// `StiffnessLat`, N/rad: cornering stiffness, slope of the lateral curve at zero slip. > 0.
    pub stiffness_lat: f32,
    /// `SlipPeakLong`: slip ratio of peak longitudinal force. > 0.
    pub slip_peak_long: f32,
    /// `SlipSlideLong`: slip ratio from which the tyre slides. > slip_peak_long.
    pub slip_slide_long: f32,
    /// `StiffnessLong`, N per unit slip ratio: slope of the longitudinal curve at zero slip. > 0.
    pub stiffness_long: f32,
    /// Extension `LateralDamping`, N·s/m. Default `0.03 s · LateralStiffness`.
    pub lateral_damping: f32,
    /// Extension `VerticalDamping`, N·s/m. Default `0.0015 s · VerticalStiffness`.
    pub vertical_damping: f32,
    /// Extension `TorsionalDamping`, N·m·s/rad. Default `0.005 s · TorsionalStiffness`.
    pub torsional_damping: f32,
    /// Extension `RollingResistance`: rolling resistance coefficient (force / load) on a
    /// surface of factor 1. Default 0.012. >= 0.
    pub rolling_resistance: f32,
}
