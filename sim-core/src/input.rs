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

#[cfg(test)]
mod tests {
    use super::*;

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
