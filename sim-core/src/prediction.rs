//! Client-side prediction and reconciliation of the local car: the client steps its own car
//! with each input the moment it is given (no added latency) and remembers the inputs; when
//! the server's state for tick T arrives with the newest input tick it applied, the client
//! puts its car into that state and steps again through the inputs it has sent since. If the
//! server applied exactly what the client predicted with, the replay lands where the
//! prediction was; if an input arrived too late and the server held the previous one, the
//! replay corrects the car, and [`Prediction::reconcile`] says by how much.

use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::tick::Tick;
use crate::world::{CarState, World};
use std::collections::VecDeque;

/// Inputs remembered for replay: two seconds at 120 Hz.
pub const HISTORY: usize = 240;

/// The local car's unacknowledged inputs.
#[derive(Clone, Debug, Default)]
pub struct Prediction {
    inputs: VecDeque<(Tick, DriverInput)>,
}

impl Prediction {
    /// Remembers that `input` was applied on tick `tick` (call as the client steps).
    pub fn record(&mut self, tick: Tick, input: DriverInput) {
        if self.inputs.len() == HISTORY {
            self.inputs.pop_front();
        }
        self.inputs.push_back((tick, input));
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
        let now = world.tick();
        let Some(predicted) = world.world_position(id) else {
            return 0.0;
        };
        // Inputs of ticks before the server's state are history.
        while self.inputs.front().is_some_and(|&(t, _)| t < server_tick) {
            self.inputs.pop_front();
        }
        world.set_car_state(id, state);
        world.set_tick(server_tick);
        for &(t, input) in self.inputs.iter().take_while(|&&(t, _)| t < now) {
            debug_assert_eq!(t, world.tick());
            world.set_input(id, input);
            world.step();
        }
        world.set_tick(now);
        world
            .world_position(id)
            .map_or(0.0, |p| p.distance(predicted))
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
    /// the start), then throttle, a weave, a brake.
    fn input(t: Tick) -> DriverInput {
        if t < 30 {
            return DriverInput::default();
        }
        DriverInput {
            steering: 0.3 * libm::sinf(t as f32 / 60.0),
            throttle: if t < 700 { 0.8 } else { 0.0 },
            brake: if t >= 900 { 0.6 } else { 0.0 },
            ..Default::default()
        }
    }

    /// A server and a client, inputs crossing with `delay(t)` ticks of latency each way;
    /// the server holds the last input when one is late (as the room's jitter buffer does).
    /// Returns the corrections the client made, m.
    fn harness(lead: Tick, delay: impl Fn(Tick) -> Tick) -> Vec<f64> {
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
            // The client runs `lead` ticks ahead of the server; it starts there.
            while client.tick() < stamped {
                let i = input(client.tick());
                prediction.record(client.tick(), i);
                client.set_input(cid, i);
                client.step();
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
                corrections.push(prediction.reconcile(&mut client, cid, tick, &state));
            }
        }
        corrections
    }

    #[test]
    fn with_inputs_on_time_the_prediction_needs_no_correction() {
        // 50 ms each way (6 ticks), inputs stamped 8 ticks ahead: all arrive in time and the
        // replays land exactly where the predictions were.
        let corrections = harness(8, |_| 6);
        assert!(corrections.len() > 500);
        assert!(
            corrections.iter().all(|&c| c == 0.0),
            "{:?}",
            corrections.iter().cloned().fold(0.0, f64::max)
        );
    }

    #[test]
    fn late_inputs_are_corrected_and_the_correction_is_measured() {
        // 100 ms RTT ± 20 ms: 4 to 8 ticks each way, inputs stamped only 4 ahead, so some
        // arrive late and the server holds the previous one; the client corrects.
        let delay = |t: Tick| 4 + (t * 7919 % 5);
        let corrections = harness(4, delay);
        let worst = corrections.iter().cloned().fold(0.0, f64::max);
        let mean = corrections.iter().sum::<f64>() / corrections.len() as f64;
        println!(
            "corrections: mean {mean:.3e} m, worst {worst:.3e} m over {}",
            corrections.len()
        );
        assert!(worst > 0.0, "some inputs were late");
        // A held input for a tick or two moves a car by millimetres, not metres.
        assert!(worst < 0.05, "{worst} m");
        // With enough lead for the worst delay, none.
        let safe = harness(10, delay);
        assert!(safe.iter().all(|&c| c == 0.0));
    }
}
