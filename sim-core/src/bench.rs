//! STUB (being written by the main developer): a fleet of cars for cost-per-tick benchmarks.

/// `cars` built-in cars driving on a flat ground in one world.
pub struct Fleet {
    ticks: u64,
    cars: u32,
}

impl Fleet {
    pub fn new(cars: u32) -> Self {
        Fleet { ticks: 0, cars }
    }
    /// Advances the whole world by `ticks` 120 Hz ticks.
    pub fn step(&mut self, ticks: u32) {
        self.ticks += ticks as u64 * self.cars as u64;
    }
    /// Digest of the whole simulation state.
    pub fn digest(&self) -> u64 {
        self.ticks
    }
}
