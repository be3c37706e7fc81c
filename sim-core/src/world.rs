//! The physical world (seed 3.5, CPhysics): rapier's bodies and colliders, the vehicles, the
//! ground, the tick clock and the world-space origin.
//!
//! Each [`World::step`] is one 120 Hz tick, in the seed's order (3.7): the vehicle model
//! computes and applies its forces for every car (in id order), then rapier integrates the
//! bodies and resolves collisions.

use crate::blueprint::Assembly;
use crate::blueprint::ColliderBlueprint;
use crate::digest::Digest;
use crate::ids::{EntityId, IdDatabase};
use crate::input::DriverInput;
use crate::tick::{TICK_DT, Tick};
use crate::track::{StartSlot, Surface, SurfaceKind, Track};
use crate::tyre::TyreTuning;
use crate::vehicle::{BodyFrame, GroundHit, MAX_WHEELS, Vehicle};
use crate::world_space::{CELL_SIZE, WorldPosition};
use glam::{DVec3, IVec3, Quat, Vec3};
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::parry::query::RayCast;
use rapier3d::prelude::{
    Aabb, CoefficientCombineRule, Collider, ColliderBuilder, ColliderHandle, MassProperties,
    PhysicsWorld, Pose, QueryFilter, QueryPipeline, Ray, RayIntersection, RigidBody,
    RigidBodyBuilder, RigidBodyHandle, TriMesh, TriMeshFlags,
};
use std::collections::BTreeMap;

/// Standard gravity, m/s².
pub const GRAVITY: f32 = 9.81;

/// Half the edge of the flat test ground, m. The ground is re-centred under the world's
/// origin on every rebase, so it behaves as an infinite plane.
const GROUND_HALF_SIZE: f32 = 4.0 * CELL_SIZE;

/// How far above and below a spawn point the road is looked for, m.
const SPAWN_PROBE: f32 = 3.0;

/// How far straight below a car with no wheel on the ground the fixed world is looked for
/// before the car counts as off every surface ([`World::grounded`]), m. Far more than any
/// jump or crest lifts a car, so a car in the air over ground is never taken for one falling
/// off the world; and beyond the race rules' fall depth (20 m), which resets a car that deep
/// below the line whatever lies under it.
const GROUND_PROBE: f32 = 50.0;

/// Edge of a collision chunk of a track, m: the seed's world chunks (3.9.1). Each surface's
/// triangles in one chunk make one rapier trimesh with its own BVH, so a wheel's ray only
/// descends into the chunks its box overlaps.
pub const CHUNK_SIZE: f64 = 256.0;

/// How the friction and restitution of two touching colliders combine, on every collider
/// the world makes: the smaller value wins. A wall is then as slippery and as dead as its
/// surface says whichever car slides along it, a car's soft body is not made bouncy by a
/// hard wall, and two cars take the less grippy and less bouncy of their two bodies.
/// (Rapier's default, the mean, would let a grippy chassis make a slippery wall grip.)
const COMBINE_RULE: CoefficientCombineRule = CoefficientCombineRule::Min;

/// How far ahead of a chassis rapier's soft CCD looks for contacts, m: a tick's travel at
/// 300 km/h (0.7 m) and some. Two cars closing at 40 m/s meet 0.33 m apart from one tick to
/// the next; with contacts found only once they touch, they sank 13 cm into each other.
const SOFT_CCD_PREDICTION: f32 = 1.0;

/// How many fixed colliders about a car's wheels are cast against one by one; with more, its
/// wheel rays go through the broad phase ([`cast_wheel_ray`]).
const NEAR_COLLIDERS: usize = 16;

/// Margin of the box round a car's wheel rays, m: far more than rounding.
const WHEEL_BOX_MARGIN: f32 = 0.01;

/// Two hits along a wheel ray closer than this, or one this close to the end of its reach,
/// are left to the broad phase's own cast, m ([`cast_wheel_ray`]).
const WHEEL_TIE: f32 = 1e-4;

/// Where a spawned car starts.
#[derive(Clone, Copy, Debug)]
pub struct Spawn {
    /// Ground point under the car's centre.
    pub position: WorldPosition,
    /// Heading, rad, counter-clockwise from +y (the world's north).
    pub heading: f32,
    /// Forward speed, m/s.
    pub speed: f32,
}

impl Spawn {
    /// On grid slot `slot`, facing its heading, at `speed` m/s.
    pub fn on_slot(slot: &StartSlot, speed: f32) -> Spawn {
        Spawn {
            position: WorldPosition::from_world(slot.position),
            heading: slot.heading,
            speed,
        }
    }
}

#[derive(Clone)]
struct Car {
    vehicle: Vehicle,
    body: RigidBodyHandle,
}

/// The simulation: everything that is stepped and digested.
pub struct World {
    physics: PhysicsWorld,
    tick: Tick,
    origin: IVec3,
    gravity: Vec3,
    cars: Vec<Car>,
    ids: IdDatabase,
    ground: Option<(RigidBodyHandle, f32)>,
    /// Fixed bodies that move with the origin on a rebase (track chunks).
    statics: Vec<RigidBodyHandle>,
    surfaces: Vec<Surface>,
    tuning: TyreTuning,
    /// The triangles near one car's wheels ([`NearShapes`]), kept to spare an allocation a car.
    near_triangles: Vec<u32>,
}

/// A copy that steps on exactly as the original would, to the bit: every set of rapier's
/// (bodies, colliders, contacts with their warm-start impulses, islands, the broad phase's
/// tree) is copied. Only the pipelines are made anew, as they hold no state between steps
/// (rapier's own snapshot leaves them out for that reason). The track's shapes are shared,
/// not copied, so a copy costs about what the cars and their contacts do (a replay's
/// checkpoints for seeking).
impl Clone for World {
    fn clone(&self) -> Self {
        let p = &self.physics;
        let physics = PhysicsWorld {
            gravity: p.gravity,
            integration_parameters: p.integration_parameters,
            physics_pipeline: Default::default(),
            collision_pipeline: Default::default(),
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            soft_bodies: p.soft_bodies.clone(),
            ccd_solver: p.ccd_solver.clone(),
        };
        World {
            physics,
            tick: self.tick,
            origin: self.origin,
            gravity: self.gravity,
            cars: self.cars.clone(),
            ids: self.ids.clone(),
            ground: self.ground,
            statics: self.statics.clone(),
            surfaces: self.surfaces.clone(),
            tuning: self.tuning,
            near_triangles: Vec::new(),
        }
    }
}

impl World {
    /// An empty world whose physics frame is centred on cell `origin`.
    pub fn new(origin: IVec3) -> Self {
        let mut physics = PhysicsWorld::default();
        let gravity = Vec3::new(0.0, 0.0, -GRAVITY);
        physics.gravity = gravity;
        physics.integration_parameters.dt = TICK_DT;
        World {
            physics,
            tick: 0,
            origin,
            gravity,
            cars: Vec::new(),
            ids: IdDatabase::default(),
            ground: None,
            statics: Vec::new(),
            surfaces: Vec::new(),
            near_triangles: Vec::new(),
            tuning: TyreTuning::default(),
        }
    }

    /// A world centred on the cell of `position`, with a flat asphalt ground through it.
    pub fn flat(position: WorldPosition) -> Self {
        let mut world = World::new(position.cell);
        world.add_flat_ground(position, Surface::ASPHALT);
        world
    }

    /// A world centred on the cell of `track`'s first grid slot, with the track's meshes.
    pub fn on_track(track: &Track) -> Result<Self, String> {
        let slot = track
            .start_slots
            .first()
            .ok_or("the track has no start slot")?;
        let mut world = World::new(WorldPosition::from_world(slot.position).cell);
        world.add_track(track)?;
        Ok(world)
    }

    /// Adds an infinite horizontal ground whose surface passes through `at`.
    pub fn add_flat_ground(&mut self, at: WorldPosition, surface: Surface) {
        let z = at.relative_to(self.origin).z;
        let surface_id = self.surfaces.len() as u128;
        self.surfaces.push(surface);
        let (body, _) = self.physics.insert(
            RigidBodyBuilder::fixed().translation(Vec3::new(0.0, 0.0, z - 1.0)),
            ColliderBuilder::cuboid(GROUND_HALF_SIZE, GROUND_HALF_SIZE, 1.0)
                .friction(0.8)
                .friction_combine_rule(COMBINE_RULE)
                .restitution_combine_rule(COMBINE_RULE)
                .user_data(surface_id),
        );
        self.ground = Some((body, z));
    }

    /// Adds a track's surface meshes as fixed trimesh colliders, chunked by
    /// [`CHUNK_SIZE`], each tagged with its surface for the tyres. Returns the number of
    /// colliders made.
    pub fn add_track(&mut self, track: &Track) -> Result<usize, String> {
        let mut colliders = 0;
        // Paint lies millimetres over the road: the tyres roll on the road under it.
        for mesh in track
            .meshes
            .iter()
            .filter(|m| m.surface != SurfaceKind::Paint)
        {
            let surface_id = self.surfaces.len() as u128;
            self.surfaces.push(mesh.surface.surface());
            let contact = mesh.surface.contact();
            let mut chunks: BTreeMap<(i64, i64), Vec<[u32; 3]>> = BTreeMap::new();
            for t in &mesh.triangles {
                let c = t.iter().map(|&i| mesh.vertices[i as usize]).sum::<DVec3>() / 3.0;
                let key = (
                    (c.x / CHUNK_SIZE).floor() as i64,
                    (c.y / CHUNK_SIZE).floor() as i64,
                );
                chunks.entry(key).or_default().push(*t);
            }
            for (&(cx, cy), triangles) in &chunks {
                // Vertices relative to the chunk's corner, a whole number of metres: small
                // numbers keep f32's micrometres however far the chunk lies from the
                // origin, and the body's translation stays exact through every rebase.
                let corner = WorldPosition::from_world(DVec3::new(
                    cx as f64 * CHUNK_SIZE,
                    cy as f64 * CHUNK_SIZE,
                    0.0,
                ));
                let corner_world = corner.to_world();
                let mut remap: BTreeMap<u32, u32> = BTreeMap::new();
                let mut vertices = Vec::new();
                let indices: Vec<[u32; 3]> = triangles
                    .iter()
                    .map(|t| {
                        t.map(|i| {
                            *remap.entry(i).or_insert_with(|| {
                                vertices.push((mesh.vertices[i as usize] - corner_world).as_vec3());
                                vertices.len() as u32 - 1
                            })
                        })
                    })
                    .collect();
                // Without the adjacent faces' normals a box sliding along a wall catches
                // the edges between its triangles and is kicked up and over it.
                let collider = ColliderBuilder::trimesh_with_flags(
                    vertices,
                    indices,
                    TriMeshFlags::FIX_INTERNAL_EDGES,
                )
                .map_err(|e| format!("{} mesh: {e}", mesh.surface.name()))?
                .friction(contact.friction)
                .restitution(contact.restitution)
                .friction_combine_rule(COMBINE_RULE)
                .restitution_combine_rule(COMBINE_RULE)
                .user_data(surface_id);
                let (body, _) = self.physics.insert(
                    RigidBodyBuilder::fixed().translation(corner.relative_to(self.origin)),
                    collider,
                );
                self.statics.push(body);
                colliders += 1;
            }
        }
        Ok(colliders)
    }

    pub fn tick(&self) -> Tick {
        self.tick
    }

    /// The cell the physics frame is centred on.
    pub fn origin(&self) -> IVec3 {
        self.origin
    }

    pub fn ids(&self) -> &IdDatabase {
        &self.ids
    }

    /// Builds a car from `assembly` and places it at `spawn`, settled on its springs on
    /// flat ground. Returns the id of its body; its wheels take the next ids.
    pub fn spawn(&mut self, assembly: &Assembly, spawn: Spawn) -> EntityId {
        let group = self.cars.len() as u32;
        let mut parts = vec!["Body"];
        parts.extend(assembly.wheels.iter().map(|w| w.name.as_str()));
        let ids = self.ids.create_ids(group, &parts);
        let vehicle = Vehicle::new(assembly, &ids, self.tuning);
        let body = RigidBodyBuilder::dynamic()
            // A car covers 0.7 m a tick at 300 km/h: without CCD it can pass a wall (a 917
            // at 270 km/h went through the ring's wall and fell out of the world).
            .ccd_enabled(true)
            .soft_ccd_prediction(SOFT_CCD_PREDICTION)
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                vehicle.centre_of_mass,
                vehicle.mass,
                vehicle.inertia,
            ));
        let collider = chassis_collider(&assembly.car.collider)
            .density(0.0)
            .friction(assembly.car.collider.friction)
            .restitution(assembly.car.collider.restitution)
            .friction_combine_rule(COMBINE_RULE)
            .restitution_combine_rule(COMBINE_RULE);
        let (body, _): (RigidBodyHandle, ColliderHandle) = self.physics.insert(body, collider);
        // Rapier would fold the collider and the additional mass in only at the next step,
        // so the first tick's vehicle model would see the collider's centre as the centre
        // of mass; do it now.
        self.physics.bodies[body].recompute_mass_properties_from_colliders(&self.physics.colliders);
        self.cars.push(Car { vehicle, body });
        let index = self.cars.len() - 1;
        self.place(index, spawn);
        ids[0]
    }

    /// Everything that makes car `id` move as it does: its body's pose and velocities (the
    /// position in world space, so another world can take it) and its vehicle state.
    pub fn car_state(&self, id: EntityId) -> Option<CarState> {
        let car = &self.cars[self.car_index(id)?];
        let rb = &self.physics.bodies[car.body];
        Some(CarState {
            position: WorldPosition::from_relative(self.origin, rb.translation()),
            rotation: *rb.rotation(),
            linvel: rb.linvel(),
            angvel: rb.angvel(),
            vehicle: car.vehicle.state.clone(),
            input: car.vehicle.input,
        })
    }

    /// Puts car `id` into `state` (from [`World::car_state`], perhaps of another world).
    pub fn set_car_state(&mut self, id: EntityId, state: &CarState) -> bool {
        let Some(index) = self.car_index(id) else {
            return false;
        };
        let car = &mut self.cars[index];
        car.vehicle.state = state.vehicle.clone();
        car.vehicle.input = state.input;
        let rb = &mut self.physics.bodies[car.body];
        let translation = state.position.relative_to(self.origin);
        rb.set_position(Pose::from_parts(translation, state.rotation), true);
        rb.set_linvel(state.linvel, true);
        rb.set_angvel(state.angvel, true);
        true
    }

    /// Sets the tick counter: a client replaying its inputs after a correction steps the
    /// same ticks again.
    pub fn set_tick(&mut self, tick: Tick) {
        self.tick = tick;
    }

    /// Puts car `id` back at `spawn` as [`World::spawn`] would: settled on its springs,
    /// facing the heading at the forward speed, not turning, with its engine, gearbox,
    /// wheels and tyres as at spawn. The driver's input is kept. Returns false for an
    /// unknown id.
    pub fn reset_car(&mut self, id: EntityId, spawn: Spawn) -> bool {
        let Some(index) = self.car_index(id) else {
            return false;
        };
        self.cars[index].vehicle.restart();
        self.place(index, spawn);
        true
    }

    /// Settles car `index`'s vehicle at `spawn` and puts its body there at rest but for the
    /// forward speed: the one placement `spawn` and `reset_car` share.
    fn place(&mut self, index: usize, spawn: Spawn) {
        let ground = spawn.position.relative_to(self.origin);
        // On a slope or a banked road the car stands square to the road: spawned level, its
        // uphill wheels would start compressed and the downhill ones light, and the first
        // seconds would be a transient (0.4 % of grade moved a braking distance by 6 %).
        let probe = Ray::new(ground + Vec3::Z * SPAWN_PROBE, -Vec3::Z);
        let road = self
            .physics
            .cast_ray_and_get_normal(
                &probe,
                2.0 * SPAWN_PROBE,
                true,
                QueryFilter::exclude_dynamic(),
            )
            .map(|(_, hit)| (probe.point_at(hit.time_of_impact), hit.normal))
            .filter(|(_, n)| n.z > 0.5 && n.z < 1.0 - 1e-6);
        let car = &mut self.cars[index];
        let height = car.vehicle.settle_on_flat_ground(GRAVITY, spawn.speed);
        let heading = Quat::from_rotation_z(spawn.heading);
        let (rotation, translation) = match road {
            Some((point, normal)) => {
                let tilt = Quat::from_rotation_arc(Vec3::Z, normal);
                (tilt * heading, point + normal * height)
            }
            None => (heading, ground + Vec3::Z * height),
        };
        let rb = &mut self.physics.bodies[car.body];
        rb.set_position(Pose::from_parts(translation, rotation), true);
        rb.set_linvel(rotation * Vec3::Y * spawn.speed, true);
        rb.set_angvel(Vec3::ZERO, true);
        rb.reset_forces(false);
        rb.reset_torques(false);
    }

    /// Gives car `id`'s body an instant push: `linear` N·s through its centre of mass and
    /// `angular` N·m·s about it, in the physics frame (a scripted shove, or a test rolling
    /// a car over). Returns false for an unknown id.
    pub fn apply_impulse(&mut self, id: EntityId, linear: Vec3, angular: Vec3) -> bool {
        let Some(index) = self.car_index(id) else {
            return false;
        };
        let rb = &mut self.physics.bodies[self.cars[index].body];
        rb.apply_impulse(linear, true);
        rb.apply_torque_impulse(angular, true);
        true
    }

    fn car_index(&self, id: EntityId) -> Option<usize> {
        self.cars.iter().position(|c| c.vehicle.id == id)
    }

    /// Sets the controls car `id` will use from the next tick on (sanitized). Returns false
    /// for an unknown id.
    pub fn set_input(&mut self, id: EntityId, input: DriverInput) -> bool {
        match self.car_index(id) {
            Some(i) => {
                self.cars[i].vehicle.input = input.sanitized();
                true
            }
            None => false,
        }
    }

    /// Car `id` drives with `aids` from the next tick on; false if there is no such car.
    pub fn set_aids(&mut self, id: EntityId, aids: crate::aids::Aids) -> bool {
        match self.car_index(id) {
            Some(i) => {
                self.cars[i].vehicle.set_aids(aids);
                true
            }
            None => false,
        }
    }

    /// Each wheel's joint length, m, for `vehicle` with its body at `position` turned by
    /// `rotation`: the ray cast along each joint axis that the physics makes, onto the fixed
    /// world, less the tyre radius, within the travel limits (fully drooped where nothing is
    /// under the wheel). For drawing a car known only by its pose (another client's car).
    pub fn wheel_lengths_at(
        &self,
        vehicle: &Vehicle,
        position: WorldPosition,
        rotation: Quat,
    ) -> Vec<f32> {
        let body = BodyFrame {
            translation: position.relative_to(self.origin),
            rotation,
            linvel: Vec3::ZERO,
            angvel: Vec3::ZERO,
            com: Vec3::ZERO,
        };
        vehicle
            .wheel_rays(body)
            .zip(&vehicle.wheels)
            .map(|((origin, dir, reach), w)| {
                let s = &w.suspension;
                self.physics
                    .cast_ray(
                        &Ray::new(origin, dir),
                        reach,
                        true,
                        QueryFilter::exclude_dynamic(),
                    )
                    .map_or(s.max_length, |(_, toi)| {
                        (toi - w.tyre.radius).clamp(s.min_length, s.max_length)
                    })
            })
            .collect()
    }

    /// The vehicle model of car `id`.
    pub fn vehicle(&self, id: EntityId) -> Option<&Vehicle> {
        self.car_index(id).map(|i| &self.cars[i].vehicle)
    }

    /// Takes car `id` out of the world: its body, its collider and its vehicle. Returns
    /// false for an unknown id. Its ids stay taken (ids are never reused).
    pub fn remove_car(&mut self, id: EntityId) -> bool {
        let Some(index) = self.car_index(id) else {
            return false;
        };
        let car = self.cars.remove(index);
        self.physics.remove_body(car.body);
        true
    }

    /// Ids of every car's body, in spawn order.
    pub fn car_ids(&self) -> Vec<EntityId> {
        self.cars.iter().map(|c| c.vehicle.id).collect()
    }

    /// Pose and velocity of car `id`'s body in the physics frame.
    pub fn body_frame(&self, id: EntityId) -> Option<BodyFrame> {
        let car = &self.cars[self.car_index(id)?];
        let rb = &self.physics.bodies[car.body];
        Some(frame_of(rb))
    }

    /// World position of car `id`'s body origin.
    pub fn position(&self, id: EntityId) -> Option<WorldPosition> {
        let frame = self.body_frame(id)?;
        Some(WorldPosition::from_relative(self.origin, frame.translation))
    }

    /// World position of car `id` in world metres.
    pub fn world_position(&self, id: EntityId) -> Option<DVec3> {
        self.position(id).map(WorldPosition::to_world)
    }

    /// Every two cars whose bodies touched on the last step, each pair once (the lower id
    /// first), in id order: collisions.
    pub fn cars_touching(&self) -> Vec<(EntityId, EntityId)> {
        let car_of = |h: rapier3d::prelude::ColliderHandle| {
            let body = self.physics.colliders.get(h)?.parent()?;
            self.cars
                .iter()
                .find(|c| c.body == body)
                .map(|c| c.vehicle.id)
        };
        let mut pairs: Vec<(EntityId, EntityId)> = self
            .physics
            .narrow_phase
            .contact_pairs()
            .filter(|p| p.has_any_active_contact())
            .filter_map(|p| {
                let (a, b) = (car_of(p.collider1)?, car_of(p.collider2)?);
                Some(if a.0 < b.0 { (a, b) } else { (b, a) })
            })
            .collect();
        pairs.sort_by_key(|&(a, b)| (a.0, b.0));
        pairs.dedup();
        pairs
    }

    /// Whether car `id` is on or over something: a wheel touched the ground on the last
    /// step, or the fixed world (never another car) lies straight below its body origin
    /// within 50 m (deeper than any jump leaves it). False only for a car off every
    /// surface: past the edge of the mesh, or fallen through it.
    pub fn grounded(&self, id: EntityId) -> Option<bool> {
        let car = &self.cars[self.car_index(id)?];
        if car.vehicle.state.wheels.iter().any(|w| w.contact) {
            return Some(true);
        }
        let origin = self.physics.bodies[car.body].translation();
        let below = self.physics.cast_ray(
            &Ray::new(origin, -Vec3::Z),
            GROUND_PROBE,
            true,
            QueryFilter::exclude_dynamic(),
        );
        Some(below.is_some())
    }

    /// Advances the world by one tick.
    pub fn step(&mut self) {
        self.rebase_if_needed();
        let gravity = self.gravity;
        let mut hits = [None; MAX_WHEELS];
        for car in &mut self.cars {
            let rb = &self.physics.bodies[car.body];
            let frame = frame_of(rb);
            // Wheels stand on the fixed world only: never on another car (or their own).
            let pipeline = self
                .physics
                .query_pipeline_with_filter(QueryFilter::exclude_dynamic());
            let mut rays = [(Vec3::ZERO, Vec3::ZERO, 0.0); MAX_WHEELS];
            let mut bounds = Aabb::new_invalid();
            for (slot, ray) in rays.iter_mut().zip(car.vehicle.wheel_rays(frame)) {
                let (origin, dir, reach) = ray;
                bounds.take_point(origin);
                bounds.take_point(origin + dir * reach);
                *slot = ray;
            }
            // One broad-phase query for the car instead of one walk of its tree a wheel, and
            // one walk of each near trimesh's tree for its triangles.
            let bounds = bounds.loosened(WHEEL_BOX_MARGIN);
            let near = near_colliders(&pipeline, bounds)
                .map(|near| NearShapes::of(near, &bounds, &mut self.near_triangles));
            let wheels = car.vehicle.wheels.len();
            for (slot, &(origin, dir, reach)) in hits.iter_mut().zip(&rays[..wheels]) {
                let ray = Ray::new(origin, dir);
                *slot =
                    cast_wheel_ray(&pipeline, near.as_ref(), &ray, reach).map(|(collider, hit)| {
                        let surface = self
                            .surfaces
                            .get(self.physics.colliders[collider].user_data as usize);
                        let surface = surface.copied().unwrap_or(Surface::ASPHALT);
                        let normal = if hit.normal.dot(dir) > 0.0 {
                            -hit.normal
                        } else {
                            hit.normal
                        };
                        GroundHit {
                            point: origin + dir * hit.time_of_impact,
                            normal,
                            grip: surface.grip,
                            rolling: surface.rolling,
                            road: surface.road,
                        }
                    });
            }
            let impulse = car
                .vehicle
                .step(&frame, &hits[..car.vehicle.wheels.len()], gravity);
            // As forces, not impulses: rapier then integrates them over its own substeps just
            // as it does gravity, so a car at rest on its springs has exactly zero velocity.
            let rb = &mut self.physics.bodies[car.body];
            rb.reset_forces(false);
            rb.reset_torques(false);
            rb.add_force(impulse.linear / TICK_DT, true);
            rb.add_torque(impulse.angular / TICK_DT, true);
        }
        self.physics.step();
        self.tick += 1;
    }

    /// Keeps the physics frame near the cars: once their centre is more than a cell from
    /// the origin on any axis, shift everything by whole cells (exact in `f32`).
    fn rebase_if_needed(&mut self) {
        if self.cars.is_empty() {
            return;
        }
        let sum: Vec3 = self
            .cars
            .iter()
            .map(|c| self.physics.bodies[c.body].translation())
            .sum();
        let centre = sum / self.cars.len() as f32;
        if centre.abs().max_element() <= CELL_SIZE {
            return;
        }
        let shift = (centre / CELL_SIZE).round();
        let delta = -shift * CELL_SIZE;
        for car in &self.cars {
            let rb = &mut self.physics.bodies[car.body];
            let t = rb.translation() + delta;
            rb.set_translation(t, false);
        }
        for &body in &self.statics {
            let rb = &mut self.physics.bodies[body];
            let t = rb.translation() + delta;
            rb.set_translation(t, false);
        }
        if let Some((ground, z)) = &mut self.ground {
            *z += delta.z;
            self.physics.bodies[*ground].set_translation(Vec3::new(0.0, 0.0, *z - 1.0), false);
        }
        self.origin += shift.as_ivec3();
    }

    /// Digest of the whole simulation state: clock, origin, and for every car its body's
    /// pose and velocities and its vehicle state, in id order.
    pub fn state_digest(&self) -> u64 {
        let mut d = Digest::default();
        d.u64(self.tick);
        d.i32(self.origin.x);
        d.i32(self.origin.y);
        d.i32(self.origin.z);
        for car in &self.cars {
            let rb = &self.physics.bodies[car.body];
            d.f32s(&rb.translation().to_array());
            d.f32s(&rb.rotation().to_array());
            d.f32s(&rb.linvel().to_array());
            d.f32s(&rb.angvel().to_array());
            car.vehicle.digest(&mut d);
        }
        d.finish()
    }
}

/// The chassis shape of a blueprint: its convex hull when it has one, else its box.
fn chassis_collider(col: &ColliderBlueprint) -> ColliderBuilder {
    let cuboid = || {
        let [x, y, z] = col.half_extents;
        ColliderBuilder::cuboid(x, y, z).translation(Vec3::from_array(col.offset))
    };
    match &col.hull {
        Some(points) => {
            let points: Vec<Vec3> = points.iter().map(|&p| Vec3::from_array(p)).collect();
            // The loader has rejected flat and short point sets, so this only falls back
            // for a blueprint built by hand; the box is then the hull's bounding box.
            ColliderBuilder::convex_hull(&points).unwrap_or_else(cuboid)
        }
        None => cuboid(),
    }
}

/// One car's whole dynamic state (see [`World::car_state`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CarState {
    pub position: WorldPosition,
    pub rotation: Quat,
    pub linvel: Vec3,
    pub angvel: Vec3,
    pub vehicle: crate::vehicle::VehicleState,
    pub input: DriverInput,
}

/// The colliders `pipeline` holds whose boxes meet `bounds`; None when there are more than
/// [`NEAR_COLLIDERS`].
fn near_colliders<'a>(
    pipeline: &'a QueryPipeline<'a>,
    bounds: Aabb,
) -> Option<[Option<(ColliderHandle, &'a Collider)>; NEAR_COLLIDERS]> {
    let mut found = pipeline.intersect_aabb_conservative(bounds).fuse();
    let near = std::array::from_fn(|_| found.next());
    found.next().is_none().then_some(near)
}

/// The fixed colliders about one car's wheels ([`near_colliders`]), each trimesh with the
/// triangles whose boxes meet the box round the car's rays: a wheel ray is cast against those
/// few instead of walking the trimesh's tree again for every wheel.
struct NearShapes<'a> {
    colliders: [Option<(ColliderHandle, &'a Collider)>; NEAR_COLLIDERS],
    /// For each collider that is a trimesh, the mesh and its triangles' range in `triangles`.
    meshes: [Option<(&'a TriMesh, std::ops::Range<usize>)>; NEAR_COLLIDERS],
    triangles: &'a [u32],
}

impl<'a> NearShapes<'a> {
    fn of(
        colliders: [Option<(ColliderHandle, &'a Collider)>; NEAR_COLLIDERS],
        bounds: &Aabb,
        triangles: &'a mut Vec<u32>,
    ) -> Self {
        triangles.clear();
        let meshes = std::array::from_fn(|i| {
            let (_, collider) = colliders[i]?;
            let mesh = collider.shape().as_trimesh()?;
            let local = bounds.transform_by(&collider.position().inverse());
            let start = triangles.len();
            triangles.extend(mesh.bvh().intersect_aabb(&local));
            Some((mesh, start..triangles.len()))
        });
        NearShapes {
            colliders,
            meshes,
            triangles,
        }
    }
}

/// What wheel ray `ray` hits of the fixed world within `reach`, exactly as the broad phase's
/// cast (`pipeline`) reports it: the nearest hit among `near`'s shapes (None: too many
/// colliders, the broad phase is asked), each cast against as the broad phase casts against
/// it, a trimesh triangle by triangle. Which of two (nearly) tied hits it reports, whether a
/// hit at the very end of the reach counts, or whether a trimesh's tree finds a triangle hit
/// at the edge of the triangle's box, depends on how it walks its trees: then it is asked.
fn cast_wheel_ray(
    pipeline: &QueryPipeline,
    near: Option<&NearShapes>,
    ray: &Ray,
    reach: f32,
) -> Option<(ColliderHandle, RayIntersection)> {
    let Some(near) = near else {
        return pipeline.cast_ray_and_get_normal(ray, reach, true);
    };
    let mut best: Option<(ColliderHandle, RayIntersection)> = None;
    let mut runner_up = f32::INFINITY;
    let mut doubtful = false;
    // Whether the nearest hit so far lies at its triangle's box edge: only its doubt counts.
    let mut at_edge = false;
    let mut offer = |handle: ColliderHandle, hit: RayIntersection, edge: bool| {
        doubtful |= !hit.time_of_impact.is_finite();
        match &best {
            Some((_, b)) if b.time_of_impact <= hit.time_of_impact => {
                runner_up = runner_up.min(hit.time_of_impact);
            }
            _ => {
                if let Some((_, b)) = &best {
                    runner_up = runner_up.min(b.time_of_impact);
                }
                best = Some((handle, hit));
                at_edge = edge;
            }
        }
    };
    for (slot, mesh) in near.colliders.iter().zip(&near.meshes) {
        let Some((handle, collider)) = *slot else {
            continue;
        };
        let pose = collider.position();
        match mesh {
            Some((mesh, range)) => {
                // As the trimesh's own cast: the ray into its frame, each triangle's hit
                // back out.
                let local = ray.inverse_transform_by(pose);
                // The car's box holds every wheel's triangles: this wheel's own box rules
                // out most of them before the exact test.
                let end = local.point_at(reach);
                let lo = local.origin.min(end) - Vec3::splat(WHEEL_BOX_MARGIN);
                let hi = local.origin.max(end) + Vec3::splat(WHEEL_BOX_MARGIN);
                for &i in &near.triangles[range.clone()] {
                    let triangle = mesh.triangle(i);
                    let t_lo = triangle.a.min(triangle.b).min(triangle.c);
                    let t_hi = triangle.a.max(triangle.b).max(triangle.c);
                    if t_lo.cmpgt(hi).any() || t_hi.cmplt(lo).any() {
                        continue;
                    }
                    if let Some(hit) = triangle.cast_local_ray_and_get_normal(&local, reach, true) {
                        let edge = at_box_edge(t_lo, t_hi, local.point_at(hit.time_of_impact));
                        offer(handle, hit.transform_by(pose), edge);
                    }
                }
            }
            None => {
                if let Some(hit) = collider
                    .shape()
                    .cast_ray_and_get_normal(pose, ray, reach, true)
                {
                    offer(handle, hit, false);
                }
            }
        }
    }
    match best {
        Some((_, b))
            if doubtful
                || at_edge
                || runner_up - b.time_of_impact < WHEEL_TIE
                || reach - b.time_of_impact < WHEEL_TIE =>
        {
            pipeline.cast_ray_and_get_normal(ray, reach, true)
        }
        best => best,
    }
}

/// Whether `point` (on a triangle whose box spans `lo` to `hi`) lies within [`WHEEL_TIE`] of
/// the box's faces on more than one axis. A ray meets the box of the triangle it hits on one
/// face at the hit; near a second face, rounding may let a tree's box test miss what the
/// triangle's own test hits.
fn at_box_edge(lo: Vec3, hi: Vec3, point: Vec3) -> bool {
    let gap = (point - lo).abs().min((hi - point).abs());
    gap.cmplt(Vec3::splat(WHEEL_TIE)).bitmask().count_ones() > 1
}

/// The chassis as the vehicle model sees it.
fn frame_of(rb: &RigidBody) -> BodyFrame {
    BodyFrame {
        translation: rb.translation(),
        rotation: *rb.rotation(),
        linvel: rb.linvel(),
        angvel: rb.angvel(),
        com: rb.center_of_mass(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::builtin_track;

    /// Wheel-like rays over every shipped track, in clusters of four as a car casts them:
    /// the near shapes' cast triangle by triangle answers exactly what the broad phase's
    /// own cast answers (collider, distance and normal), tie or not.
    #[test]
    fn wheel_rays_cast_triangle_by_triangle_hit_what_the_broad_phase_hits() {
        for name in ["ring", "long_road", "proving_ground"] {
            let track = builtin_track(name).unwrap();
            let mut world = World::new(IVec3::ZERO);
            world.add_track(&track).unwrap();
            // The broad phase takes the colliders in on a step.
            world.step();
            let pipeline = world
                .physics
                .query_pipeline_with_filter(QueryFilter::exclude_dynamic());
            let mut scratch = Vec::new();
            let (mut rays, mut hits) = (0, 0);
            let line = &track.drive_line;
            for (k, &knot) in line.iter().enumerate() {
                let next = line[(k + 1) % line.len()];
                for f in [0.0, 0.37, 0.71] {
                    let at = knot.lerp(next, f);
                    for lateral in [-7.0, -3.3, 0.0, 2.9, 6.1] {
                        let centre = WorldPosition::from_world(at + DVec3::new(0.0, lateral, 0.0))
                            .relative_to(world.origin);
                        // Four wheels 1.5 m by 1.3 m about the centre, 0.6 m up, tilted as a
                        // car rolls and pitches.
                        let cluster: Vec<(Vec3, Vec3, f32)> =
                            [(1.5, 0.8), (1.5, -0.8), (-1.3, 0.8), (-1.3, -0.8)]
                                .iter()
                                .map(|&(x, y)| {
                                    let origin = centre + Vec3::new(x, y, 0.6);
                                    let dir = Vec3::new(0.03 * y, -0.02 * x, -1.0).normalize();
                                    (origin, dir, 1.2)
                                })
                                .collect();
                        let mut bounds = Aabb::new_invalid();
                        for &(o, d, r) in &cluster {
                            bounds.take_point(o);
                            bounds.take_point(o + d * r);
                        }
                        let bounds = bounds.loosened(WHEEL_BOX_MARGIN);
                        let near = near_colliders(&pipeline, bounds)
                            .map(|near| NearShapes::of(near, &bounds, &mut scratch));
                        for &(o, d, r) in &cluster {
                            let ray = Ray::new(o, d);
                            let ours = cast_wheel_ray(&pipeline, near.as_ref(), &ray, r);
                            let theirs = pipeline.cast_ray_and_get_normal(&ray, r, true);
                            let key = |h: Option<(ColliderHandle, RayIntersection)>| {
                                h.map(|(c, i)| {
                                    (
                                        c,
                                        i.time_of_impact.to_bits(),
                                        i.normal.to_array().map(f32::to_bits),
                                    )
                                })
                            };
                            assert_eq!(key(ours), key(theirs), "{name}: ray from {o} along {d}");
                            rays += 1;
                            hits += usize::from(theirs.is_some());
                        }
                    }
                }
            }
            // The rays stand over the road and its verges: nearly all of them land.
            assert!(hits * 10 > rays * 8, "{name}: {hits} of {rays} rays hit");
        }
    }
}
