//! Client-side prediction and reconciliation of the local car: the client steps its own car
//! with each input the moment it is given (no added latency) and remembers the inputs; when
//! the server's state for tick T arrives with the newest input tick it applied, the client
//! puts its car into that state and steps again through the inputs it has sent since. If the
//! server applied exactly what the client predicted with, the replay lands where the
//! prediction was; if an input arrived too late and the server held the previous one, the
//! replay corrects the car, and [`Prediction::reconcile`] says by how much.
//!
//! Snapshots carry the car quantized ([`CarSnapshot`]), not its whole state. The client
//! also remembers its own predicted state after each tick; [`Prediction::reconcile_snapshot`]
//! quantizes the prediction for the snapshot's tick the same way and compares integers. Within
//! [`TOLERANCE`] quanta the prediction stands untouched (with on-time inputs it is equal);
//! beyond, the server's pose, velocities, engine speed and gear go into the predicted state
//! of that tick (wheel spin, suspension and tyres stay as predicted) and the inputs since are
//! replayed.
//!
//! The other cars near the local one can share its world ([`Other`]): at every snapshot they
//! are put where the server had them on its tick, and the replay drives them on with the
//! inputs the client guesses for them (the snapshot's steering, no pedals: a car held on
//! its course). The local car then meets them as it will on the server, so a push arrives
//! predicted, not as a correction.

use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::snapshot::CarSnapshot;
use crate::tick::Tick;
use crate::vehicle::Vehicle;
use crate::world::{CarState, World};
use glam::{IVec3, Quat, Vec3};
use std::collections::VecDeque;

/// Inputs remembered for replay: two seconds at 120 Hz.
pub const HISTORY: usize = 240;

/// How far, in quanta of any field (4 mm of position, 6 cm/s of velocity, ...), the
/// quantized prediction may be from a snapshot and stand. Once corrected from a quantized
/// snapshot, the client is off the server by up to half a quantum, which can round to one
/// quantum next time: with 0 such a car is corrected on most snapshots (by quantization
/// noise, 3 mm each in the netcode harness); with 1, a twelfth as often; raising it further
/// lets real errors grow before they are corrected.
pub const TOLERANCE: u32 = 1;

/// The local car's unacknowledged inputs and its predicted states.
#[derive(Clone, Debug, Default)]
pub struct Prediction {
    inputs: VecDeque<(Tick, DriverInput)>,
    /// The car's state after each predicted tick (keyed by the world's tick after it).
    states: VecDeque<(Tick, CarState)>,
}

/// Another car in the local car's world: its entity there, its state on the server's tick
/// (from the snapshot), and the input it is driven on with through the replay.
#[derive(Clone, Debug)]
pub struct Other {
    pub id: EntityId,
    pub state: CarState,
    pub input: DriverInput,
}

/// What [`Prediction::reconcile_snapshot`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Correction {
    /// The prediction matched the snapshot within [`TOLERANCE`].
    None,
    /// The car was put into the snapshot's state and replayed; it moved this far, m.
    Moved(f64),
}

impl Prediction {
    /// Remembers that `input` was applied on tick `tick` (call as the client steps).
    pub fn record(&mut self, tick: Tick, input: DriverInput) {
        if self.inputs.len() == HISTORY {
            self.inputs.pop_front();
        }
        self.inputs.push_back((tick, input));
    }

    /// Remembers car `id`'s state as `world` has it now (call after each step).
    pub fn record_state(&mut self, world: &World, id: EntityId) {
        let Some(state) = world.car_state(id) else {
            return;
        };
        while self.states.back().is_some_and(|(t, _)| *t >= world.tick()) {
            self.states.pop_back();
        }
        if self.states.len() == HISTORY {
            self.states.pop_front();
        }
        self.states.push_back((world.tick(), state));
    }

    /// The state remembered for after tick `tick`.
    pub fn predicted(&self, tick: Tick) -> Option<&CarState> {
        self.states
            .iter()
            .rev()
            .find(|(t, _)| *t == tick)
            .map(|(_, s)| s)
    }

    /// The server says: after its tick `server_tick` car `id` was `snapshot` (quantized
    /// against cell `reference`). Leaves the prediction alone when it quantizes to within
    /// [`TOLERANCE`] of that, else corrects and replays as [`Prediction::reconcile`] does.
    pub fn reconcile_snapshot(
        &mut self,
        world: &mut World,
        id: EntityId,
        reference: IVec3,
        server_tick: Tick,
        snapshot: &CarSnapshot,
    ) -> Correction {
        self.reconcile_among(world, id, reference, server_tick, snapshot, &[])
    }

    /// As [`Prediction::reconcile_snapshot`], with `others` sharing the world: they are put
    /// in their server states of `server_tick` and the local car's ticks since are replayed
    /// with them every time (a prediction within [`TOLERANCE`] replays from itself), so the
    /// contacts to come are predicted from where the server has them.
    pub fn reconcile_among(
        &mut self,
        world: &mut World,
        id: EntityId,
        reference: IVec3,
        server_tick: Tick,
        snapshot: &CarSnapshot,
        others: &[Other],
    ) -> Correction {
        while self.states.front().is_some_and(|(t, _)| *t < server_tick) {
            self.states.pop_front();
        }
        let predicted = match self.predicted(server_tick) {
            Some(p) if CarSnapshot::of(reference, p).distance(snapshot) <= TOLERANCE => {
                if !others.is_empty() {
                    let state = p.clone();
                    self.replay(world, id, server_tick, &state, others);
                    return Correction::None;
                }
                while self.inputs.front().is_some_and(|&(t, _)| t < server_tick) {
                    self.inputs.pop_front();
                }
                return Correction::None;
            }
            Some(p) => p.clone(),
            // Nothing predicted for that tick (a snapshot from before the first input, or
            // older than the history): start from the car as it is.
            None => match world.car_state(id) {
                Some(s) => s,
                None => return Correction::None,
            },
        };
        let mut state = predicted.clone();
        snapshot.apply_to(&mut state);
        if let Some(vehicle) = world.vehicle(id) {
            carry_wheel_spin(vehicle, &predicted, &mut state);
        }
        Correction::Moved(self.replay(world, id, server_tick, &state, others))
    }

    /// Inputs still held for replay.
    pub fn pending(&self) -> usize {
        self.inputs.len()
    }

    /// The server says: after its tick `server_tick` car `id` was in `state`. Puts the car
    /// there in `world` (whose clock is ahead, at the tick the client has predicted to) and
    /// replays the remembered inputs of ticks `server_tick..` up to the world's tick. Returns
    /// the correction: how far the car's position moved compared with the prediction, m.
    pub fn reconcile(
        &mut self,
        world: &mut World,
        id: EntityId,
        server_tick: Tick,
        state: &CarState,
    ) -> f64 {
        self.replay(world, id, server_tick, state, &[])
    }

    /// [`Prediction::reconcile`] with `others` put in their states and driven by their
    /// inputs through the replay.
    fn replay(
        &mut self,
        world: &mut World,
        id: EntityId,
        server_tick: Tick,
        state: &CarState,
        others: &[Other],
    ) -> f64 {
        let now = world.tick();
        let Some(predicted) = world.world_position(id) else {
            return 0.0;
        };
        // Inputs of ticks before the server's state are history.
        while self.inputs.front().is_some_and(|&(t, _)| t < server_tick) {
            self.inputs.pop_front();
        }
        world.set_car_state(id, state);
        for other in others {
            world.set_car_state(other.id, &other.state);
            world.set_input(other.id, other.input);
        }
        world.set_tick(server_tick);
        // The server's state and the replayed ones replace what was predicted.
        self.record_state(world, id);
        let replay: Vec<(Tick, DriverInput)> = self
            .inputs
            .iter()
            .take_while(|&&(t, _)| t < now)
            .copied()
            .collect();
        for (t, input) in replay {
            debug_assert_eq!(t, world.tick());
            world.set_input(id, input);
            world.step();
            self.record_state(world, id);
        }
        world.set_tick(now);
        world
            .world_position(id)
            .map_or(0.0, |p| p.distance(predicted))
    }
}

/// Moves each wheel's spin with the ground speed the correction gave its hub, keeping its
/// slip speed (ω·r − v): a rolling wheel stays rolling, a spinning one spinning. Without
/// this a car corrected to a stop would keep its predicted wheel spin and roll off again.
fn carry_wheel_spin(vehicle: &Vehicle, predicted: &CarState, corrected: &mut CarState) {
    for (w, s) in vehicle
        .wheels
        .iter()
        .zip(corrected.vehicle.wheels.iter_mut())
    {
        let susp = &w.suspension;
        let lever = susp.mount - vehicle.centre_of_mass;
        let heading = Quat::from_axis_angle(susp.steer_axis, s.steer) * Vec3::Y;
        let speed = |linvel: Vec3, angvel: Vec3, rotation: Quat| {
            (linvel + angvel.cross(rotation * lever)).dot(rotation * heading)
        };
        let before = speed(predicted.linvel, predicted.angvel, predicted.rotation);
        let after = speed(corrected.linvel, corrected.angvel, corrected.rotation);
        s.omega += (after - before) / w.tyre.radius.max(0.05);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blueprint::{builtin_source, load_assembly};
    use crate::world::Spawn;
    use crate::world_space::WorldPosition;
    use glam::DVec3;
    use std::collections::BTreeMap;

    /// A driver's inputs: nothing while the first inputs are in flight (as on a grid before
    /// the start), then first gear, throttle, a weave, a brake.
    fn input(t: Tick) -> DriverInput {
        if t < 30 {
            return DriverInput::default();
        }
        DriverInput {
            steering: 0.3 * libm::sinf(t as f32 / 60.0),
            throttle: if t < 700 { 0.8 } else { 0.0 },
            brake: if t >= 900 { 0.6 } else { 0.0 },
            shift: i8::from(t == 30),
            ..Default::default()
        }
    }

    /// A server and a client, inputs crossing with `delay(t)` ticks of latency each way;
    /// the server holds the last input when one is late (as the room's jitter buffer does).
    /// Returns the corrections the client made, m. With `quantized` the server sends
    /// snapshots ([`CarSnapshot`]) rather than its whole state, and a reconciliation that
    /// leaves the prediction alone counts as `None`.
    fn harness(lead: Tick, delay: impl Fn(Tick) -> Tick, quantized: bool) -> Vec<Option<f64>> {
        let hatch = load_assembly(&builtin_source(), "Hatch.xml")
            .unwrap()
            .assembly;
        let spawn = Spawn {
            position: WorldPosition::from_world(DVec3::ZERO),
            heading: 0.0,
            speed: 0.0,
        };
        let mut server = World::flat(spawn.position);
        let mut client = World::flat(spawn.position);
        let sid = server.spawn(&hatch, spawn);
        let cid = client.spawn(&hatch, spawn);
        let mut prediction = Prediction::default();
        // Inputs in flight to the server: arrival tick -> (stamped tick, input).
        let mut to_server: BTreeMap<Tick, Vec<(Tick, DriverInput)>> = BTreeMap::new();
        let mut jitter: BTreeMap<Tick, DriverInput> = BTreeMap::new();
        // States in flight to the client: arrival tick -> (server tick, state).
        let mut to_client: BTreeMap<Tick, Vec<(Tick, CarState)>> = BTreeMap::new();
        let mut held = DriverInput::default();
        let mut corrections = Vec::new();
        for t in 0..1200 {
            // The client: predicts tick t + lead at once and sends it.
            let stamped = t + lead;
            // The client runs `lead` ticks ahead of the server: while the server steps tick
            // t, the client steps tick t + lead (and those before it, at the start).
            while client.tick() <= stamped {
                let i = input(client.tick());
                prediction.record(client.tick(), i);
                client.set_input(cid, i);
                client.step();
                prediction.record_state(&client, cid);
                to_server
                    .entry(t + delay(t))
                    .or_default()
                    .push((client.tick() - 1, i));
            }
            // Arrivals at the server: kept if not already stepped.
            for (tick, i) in to_server.remove(&t).unwrap_or_default() {
                if tick >= server.tick() {
                    jitter.insert(tick, i);
                }
            }
            // A held input repeats its controls but not its gear request (as in the room).
            held.shift = 0;
            if let Some(i) = jitter.remove(&server.tick()) {
                held = i;
            }
            server.set_input(sid, held);
            server.step();
            if t % 2 == 0 {
                let state = server.car_state(sid).unwrap();
                to_client
                    .entry(t + delay(t))
                    .or_default()
                    .push((server.tick(), state));
            }
            for (tick, state) in to_client.remove(&t).unwrap_or_default() {
                corrections.push(if quantized {
                    let origin = client.origin();
                    let snapshot = CarSnapshot::of(origin, &state);
                    match prediction.reconcile_snapshot(&mut client, cid, origin, tick, &snapshot) {
                        Correction::None => None,
                        Correction::Moved(d) => Some(d),
                    }
                } else {
                    Some(prediction.reconcile(&mut client, cid, tick, &state))
                });
            }
        }
        corrections
    }

    fn worst(corrections: &[Option<f64>]) -> f64 {
        corrections.iter().flatten().cloned().fold(0.0, f64::max)
    }

    #[test]
    fn with_inputs_on_time_the_prediction_needs_no_correction() {
        // 50 ms each way (6 ticks), inputs stamped 8 ticks ahead: all arrive in time and the
        // replays land exactly where the predictions were.
        let corrections = harness(8, |_| 6, false);
        assert!(corrections.len() > 500);
        assert_eq!(worst(&corrections), 0.0);
        // From quantized snapshots the prediction quantizes to the same integers: never
        // touched at all.
        let quantized = harness(8, |_| 6, true);
        assert!(quantized.len() > 500);
        assert!(
            quantized.iter().all(Option::is_none),
            "{:?}",
            worst(&quantized)
        );
    }

    #[test]
    fn late_inputs_are_corrected_and_the_correction_is_measured() {
        // 100 ms RTT ± 20 ms: 5 to 7 ticks (42 to 58 ms) each way, inputs stamped only 6
        // ahead, so a third of them arrive a tick late and the server holds the previous
        // one; the client corrects.
        let delay = |t: Tick| 5 + (t * 7919 % 3);
        for quantized in [false, true] {
            let corrections = harness(6, delay, quantized);
            let moved: Vec<f64> = corrections.iter().flatten().cloned().collect();
            let worst = worst(&corrections);
            let mean = moved.iter().sum::<f64>() / corrections.len() as f64;
            println!(
                "quantized {quantized}: {} of {} snapshots corrected, mean {mean:.3e} m, worst {worst:.3e} m",
                moved.iter().filter(|&&d| d > 0.0).count(),
                corrections.len()
            );
            assert!(worst > 0.0, "some inputs were late");
            // A held input for a tick or two moves a car by millimetres, not metres; from
            // quantized snapshots the correction is within a few quanta (2 mm each).
            assert!(worst < 0.05, "{worst} m");
        }
        // With enough lead for the worst delay, none.
        let safe = harness(7, delay, false);
        assert_eq!(worst(&safe), 0.0);
        let safe = harness(7, delay, true);
        assert!(safe.iter().all(Option::is_none));
    }
}
