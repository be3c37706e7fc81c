//! What a driver (a person, a script or the autopilot) asks of a car each tick.

/// Driver controls. Whatever arrives (from a socket, a CSV file) goes through
/// [`DriverInput::sanitized`] before the physics sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriverInput {
    /// Steering in [-1, 1]; positive turns left (counter-clockwise seen from above).
    pub steering: f32,
    /// Throttle pedal in [0, 1].
    pub throttle: f32,
    /// Brake pedal in [0, 1].
    pub brake: f32,
    /// Handbrake in [0, 1].
    pub handbrake: f32,
    /// Gear request for this tick: -1 shift down, +1 shift up, 0 none.
    pub shift: i8,
}

impl DriverInput {
    /// Clamps every control to its range; NaN counts as released.
    pub fn sanitized(self) -> Self {
        let unit = |v: f32| if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
        DriverInput {
            steering: if self.steering.is_nan() {
                0.0
            } else {
                self.steering.clamp(-1.0, 1.0)
            },
            throttle: unit(self.throttle),
            brake: unit(self.brake),
            handbrake: unit(self.handbrake),
            shift: self.shift.signum(),
        }
    }

    /// The controls for one tick. The gear request is an event: the first tick to run
    /// takes it (it is cleared here), while the pedals and the steering stay held.
    pub fn take_tick(&mut self) -> DriverInput {
        let now = *self;
        self.shift = 0;
        now
    }
}

/// Whatever gives a car its controls tick by tick: a [`DriverInput`] held as it is, or a
/// [`PedalRamp`] easing a keyboard's pedals in.
pub trait TickInput {
    /// The controls for the next tick (a gear request goes to the first tick only).
    fn take_tick(&mut self) -> DriverInput;
}

impl TickInput for DriverInput {
    fn take_tick(&mut self) -> DriverInput {
        DriverInput::take_tick(self)
    }
}

/// A driver's controls with the pedals eased in tick by tick when they come from keys,
/// which are only on or off: full throttle at once spins a car's wheels, as a foot
/// stamped down would. Per tick, so it is the same at any frame rate; the eased pedals are
/// the controls the car gets (and a replay records).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PedalRamp {
    /// The controls asked for.
    pub want: DriverInput,
    /// Whether to ease the pedals (keys); off, `want` goes through as it is (a gamepad's
    /// pedals are already a foot's).
    pub ease: bool,
    /// How fast a pedal goes down, travel per second (5: full in a fifth of a second).
    /// Raising it makes the keys more abrupt.
    pub rise_per_s: f32,
    /// How fast a pedal comes up, travel per second.
    pub fall_per_s: f32,
    throttle: f32,
    brake: f32,
}

impl Default for PedalRamp {
    fn default() -> Self {
        PedalRamp {
            want: DriverInput::default(),
            ease: false,
            rise_per_s: 5.0,
            fall_per_s: 10.0,
            throttle: 0.0,
            brake: 0.0,
        }
    }
}

impl PedalRamp {
    /// The throttle and brake the last tick had.
    pub fn pedals(&self) -> (f32, f32) {
        (self.throttle, self.brake)
    }
}

impl TickInput for PedalRamp {
    fn take_tick(&mut self) -> DriverInput {
        let mut tick = self.want.take_tick();
        if self.ease {
            let dt = crate::tick::TICK_DT;
            let (up, down) = (self.rise_per_s * dt, self.fall_per_s * dt);
            let toward = |now: f32, want: f32| now + (want - now).clamp(-down, up);
            self.throttle = toward(self.throttle, tick.throttle);
            self.brake = toward(self.brake, tick.brake);
            tick.throttle = self.throttle;
            tick.brake = self.brake;
        } else {
            self.throttle = tick.throttle;
            self.brake = tick.brake;
        }
        tick
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyboard_pedals_come_in_over_a_fifth_of_a_second_and_out_over_a_tenth() {
        let mut keys = PedalRamp {
            ease: true,
            ..PedalRamp::default()
        };
        keys.want.throttle = 1.0;
        keys.want.shift = 1;
        let first = keys.take_tick();
        // 5 a second at 120 Hz: 1/24 a tick; the gear request on the first tick only.
        assert!((first.throttle - 1.0 / 24.0).abs() < 1e-6 && first.shift == 1);
        let ticks: Vec<f32> = (0..30).map(|_| keys.take_tick().throttle).collect();
        assert!((ticks[10] - 12.0 / 24.0).abs() < 1e-5, "{}", ticks[10]);
        assert!(ticks[22] > 1.0 - 1e-5, "full after 24 ticks (0.2 s)");
        assert_eq!(keys.take_tick().shift, 0);
        keys.want.throttle = 0.0;
        keys.want.brake = 1.0;
        let off: Vec<DriverInput> = (0..12).map(|_| keys.take_tick()).collect();
        assert!((off[0].throttle - 11.0 / 12.0).abs() < 1e-5 && off[11].throttle < 1e-5);
        assert!((off[11].brake - 0.5).abs() < 1e-5);
        // A gamepad's pedals go through as they are.
        let mut pad = PedalRamp::default();
        pad.want.brake = 0.7;
        assert_eq!(pad.take_tick().brake, 0.7);
    }

    #[test]
    fn nan_and_out_of_range_inputs_are_clamped() {
        let i = DriverInput {
            steering: f32::NAN,
            throttle: 7.0,
            brake: -1.0,
            handbrake: f32::INFINITY,
            shift: -9,
        };
        assert_eq!(
            i.sanitized(),
            DriverInput {
                steering: 0.0,
                throttle: 1.0,
                brake: 0.0,
                handbrake: 1.0,
                shift: -1
            }
        );
    }
}
