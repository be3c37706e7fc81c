//! A fleet of cars driving on flat ground in one world: the workload of the cost-per-tick
//! benchmarks (natively with criterion, and in WASM under Node).

use crate::blueprint::{builtin_source, load_assembly};
use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::world::{Spawn, World};
use crate::world_space::WorldPosition;
use glam::DVec3;

/// Lateral spacing of the cars on the start line, m.
const SPACING: f64 = 8.0;

/// `cars` built-in cars (alternately 917 and hatch) side by side, each driving a gentle
/// slalom at part throttle, so every part of the model (drive, steering, load transfer,
/// gear changes) is busy.
pub struct Fleet {
    world: World,
    cars: Vec<EntityId>,
}

impl Fleet {
    pub fn new(cars: u32) -> Self {
        let source = builtin_source();
        let p917 = load_assembly(&source, "CarAssembly1.xml")
            .expect("built-in 917")
            .assembly;
        let hatch = load_assembly(&source, "Hatch.xml")
            .expect("built-in hatch")
            .assembly;
        let mut world = World::flat(WorldPosition::from_world(DVec3::ZERO));
        let ids = (0..cars)
            .map(|i| {
                let x = (i as f64 - (cars as f64 - 1.0) / 2.0) * SPACING;
                let position = WorldPosition::from_world(DVec3::new(x, 0.0, 0.0));
                let assembly = if i % 2 == 0 { &p917 } else { &hatch };
                world.spawn(
                    assembly,
                    Spawn {
                        position,
                        heading: 0.0,
                        speed: 10.0,
                    },
                )
            })
            .collect();
        Fleet { world, cars: ids }
    }

    /// Advances the whole world by `ticks` 120 Hz ticks.
    pub fn step(&mut self, ticks: u32) {
        for _ in 0..ticks {
            let t = self.world.tick() as f32 / 120.0;
            for (i, &id) in self.cars.iter().enumerate() {
                let phase = i as f32 * 0.7;
                let input = DriverInput {
                    steering: 0.15 * libm::sinf(0.8 * t + phase),
                    throttle: 0.4 + 0.2 * libm::sinf(0.3 * t + phase),
                    ..DriverInput::default()
                };
                self.world.set_input(id, input);
            }
            self.world.step();
        }
    }

    /// Digest of the whole simulation state.
    pub fn digest(&self) -> u64 {
        self.world.state_digest()
    }

    pub fn world(&self) -> &World {
        &self.world
    }
}
