//! Motor impairments: what an experiment's condition does to a driver's inputs on their way
//! to the car. A delay holds every input back; the steering is scaled and has noise added
//! (an Ornstein-Uhlenbeck process: random, but with a correlation time, as a drifting hand
//! is). They act in the race loop, after the driver and before the car, so a person's own
//! inputs are what the replay keeps and the impairment is applied again, to the bit, when
//! the replay is raced: its noise comes from a seeded generator whose stream is the same on
//! every platform.

use crate::input::DriverInput;
use crate::random::{Rng, gaussian, seeded};
use crate::tick::{TICK_DT, TICK_HZ, Tick};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Longest delay an impairment may add, ticks (2 s).
pub const MAX_DELAY: Tick = 2 * TICK_HZ as Tick;

/// What a condition does to a driver's inputs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotorImpairment {
    /// Every input reaches the car this many ticks late (at most [`MAX_DELAY`]).
    pub delay: Tick,
    /// Steering is multiplied by this (1: unchanged). Raising it makes the car twitchier.
    pub steering_gain: f32,
    /// Standard deviation of the noise added to the steering, in steering input (1 is full
    /// lock). Raising it makes the car wander more.
    pub steering_noise: f32,
    /// Correlation time of that noise, s: how long a deviation lasts. Raising it gives slow
    /// drifts rather than a tremor.
    pub noise_time: f32,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for MotorImpairment {
    fn default() -> Self {
        MotorImpairment {
            delay: 0,
            steering_gain: 1.0,
            steering_noise: 0.0,
            noise_time: 0.5,
            seed: 0,
        }
    }
}

/// An impairment acting on one car's inputs.
#[derive(Clone, Debug)]
pub struct Impaired {
    spec: MotorImpairment,
    /// Inputs given and not yet passed on, oldest first.
    held: VecDeque<DriverInput>,
    noise: f32,
    rng: Rng,
}

impl Impaired {
    pub fn new(spec: MotorImpairment) -> Impaired {
        let spec = MotorImpairment {
            delay: spec.delay.min(MAX_DELAY),
            ..spec
        };
        Impaired {
            held: VecDeque::with_capacity(spec.delay as usize + 1),
            noise: 0.0,
            rng: seeded(spec.seed),
            spec,
        }
    }

    pub fn spec(&self) -> &MotorImpairment {
        &self.spec
    }

    /// The input that reaches the car this tick when the driver gives `input`.
    pub fn apply(&mut self, input: DriverInput) -> DriverInput {
        self.held.push_back(input);
        // Until the delay has filled, the car gets what it had at the start: nothing.
        let out = if self.held.len() > self.spec.delay as usize {
            self.held.pop_front().unwrap_or_default()
        } else {
            DriverInput::default()
        };
        let s = self.spec;
        if s.steering_noise > 0.0 {
            let keep = libm::expf(-TICK_DT / s.noise_time.max(TICK_DT));
            let fresh = s.steering_noise * libm::sqrtf(1.0 - keep * keep);
            self.noise = self.noise * keep + fresh * gaussian(&mut self.rng) as f32;
        }
        DriverInput {
            steering: (out.steering * s.steering_gain + self.noise).clamp(-1.0, 1.0),
            ..out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steer(s: f32) -> DriverInput {
        DriverInput {
            steering: s,
            ..DriverInput::default()
        }
    }

    #[test]
    fn a_delayed_input_reaches_the_car_exactly_its_delay_later() {
        let mut imp = Impaired::new(MotorImpairment {
            delay: 3,
            ..MotorImpairment::default()
        });
        let out: Vec<f32> = [0.1, 0.2, 0.3, 0.4, 0.5]
            .map(|s| imp.apply(steer(s)).steering)
            .to_vec();
        assert_eq!(out, [0.0, 0.0, 0.0, 0.1, 0.2]);
    }

    #[test]
    fn steering_noise_has_the_standard_deviation_asked_for_and_its_seed_fixes_it() {
        let spec = MotorImpairment {
            steering_noise: 0.05,
            noise_time: 0.2,
            seed: 7,
            ..MotorImpairment::default()
        };
        let run = |spec| {
            let mut imp = Impaired::new(spec);
            (0..120 * 600)
                .map(|_| imp.apply(steer(0.0)).steering)
                .collect::<Vec<f32>>()
        };
        let a = run(spec);
        let n = a.len() as f64;
        let mean = a.iter().map(|&x| x as f64).sum::<f64>() / n;
        let sd = (a.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
        // Ten minutes hold 3000 correlation times: the estimate is within a few per cent.
        assert!((sd - 0.05).abs() < 0.005, "sd {sd}");
        assert!(mean.abs() < 0.005, "mean {mean}");
        assert_eq!(a, run(spec));
        assert_ne!(a, run(MotorImpairment { seed: 8, ..spec }));
    }

    #[test]
    fn steering_gain_scales_and_the_result_stays_within_full_lock() {
        let mut imp = Impaired::new(MotorImpairment {
            steering_gain: 1.5,
            ..MotorImpairment::default()
        });
        assert!((imp.apply(steer(0.4)).steering - 0.6).abs() < 1e-6);
        assert_eq!(imp.apply(steer(0.9)).steering, 1.0);
    }
}
