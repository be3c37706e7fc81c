//! CGearbox (seed 3.8.3): forward ratios, reverse, final drive; automatic or requested shifts.
//!
//! The output shaft turns at engine speed / (gear ratio · final drive); the seed writes the
//! ratio the other way round, as a speed factor. Gear numbers: -1 reverse, 0 neutral,
//! 1..=n forward.

use crate::blueprint::GearboxBlueprint;

/// Gearbox constants.
#[derive(Clone, Debug)]
pub struct Gearbox {
    pub ratios: Vec<f32>,
    pub reverse: f32,
    pub final_drive: f32,
    pub auto: bool,
    /// Seconds a shift keeps the clutch open and the throttle cut.
    pub shift_time: f32,
    /// Automatic upshift above this gearbox input speed, rad/s.
    pub upshift_speed: f32,
    /// Automatic downshift below this gearbox input speed, rad/s.
    pub downshift_speed: f32,
    /// The car must be slower than this (m/s) to shift between neutral and reverse.
    pub reverse_max_speed: f32,
    /// An automatic downshift waits this long after any shift, s. Without it, wheelspin
    /// that forces an upshift collapses during the shift and the box hunts between gears.
    pub downshift_hold: f32,
}

/// Gearbox state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GearboxState {
    pub gear: i8,
    /// Seconds left of the shift in progress (0 when none).
    pub shift_left: f32,
    /// Seconds since the last shift began.
    pub since_shift: f32,
}

impl Gearbox {
    pub fn new(bp: &GearboxBlueprint) -> Self {
        Gearbox {
            ratios: bp.ratios.clone(),
            reverse: bp.reverse,
            final_drive: bp.final_drive,
            auto: bp.auto,
            shift_time: bp.shift_time,
            upshift_speed: bp.upshift_speed,
            downshift_speed: bp.downshift_speed,
            reverse_max_speed: 1.5,
            downshift_hold: 1.0,
        }
    }

    pub fn top_gear(&self) -> i8 {
        self.ratios.len() as i8
    }

    /// Overall ratio engine speed / wheel speed in `gear`, negative in reverse, 0 in neutral.
    pub fn total_ratio(&self, gear: i8) -> f32 {
        match gear {
            0 => 0.0,
            g if g < 0 => -self.reverse * self.final_drive,
            g => self.ratios[(g - 1) as usize] * self.final_drive,
        }
    }

    /// Advances the gearbox by `dt` seconds. `request` is the driver's shift (-1 down, +1 up,
    /// 0 none); `input_speed` is what the engine would turn at with the clutch closed (rad/s);
    /// `car_speed` is the forward speed of the car (m/s).
    pub fn update(
        &self,
        s: &mut GearboxState,
        dt: f32,
        request: i8,
        throttle: f32,
        input_speed: f32,
        car_speed: f32,
    ) {
        s.shift_left = (s.shift_left - dt).max(0.0);
        s.since_shift += dt;
        let slow = car_speed.abs() < self.reverse_max_speed;
        let target = match request.signum() {
            1 if s.gear < self.top_gear() && (s.gear != -1 || slow) => Some(s.gear + 1),
            -1 if s.gear > 0 || (s.gear == 0 && slow) => Some(s.gear - 1),
            _ if self.auto && s.shift_left == 0.0 => self.automatic(s, throttle, input_speed),
            _ => None,
        };
        if let Some(gear) = target {
            s.gear = gear;
            s.shift_left = if gear == 0 { 0.0 } else { self.shift_time };
            s.since_shift = 0.0;
        }
    }

    fn automatic(&self, s: &GearboxState, throttle: f32, input_speed: f32) -> Option<i8> {
        let gear = s.gear;
        if gear == 0 && throttle > 0.05 {
            Some(1)
        } else if gear >= 1 && gear < self.top_gear() && input_speed > self.upshift_speed {
            Some(gear + 1)
        } else if gear > 1
            && input_speed < self.downshift_speed
            && s.since_shift >= self.downshift_hold
        {
            Some(gear - 1)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gearbox(auto: bool) -> Gearbox {
        Gearbox::new(&GearboxBlueprint {
            auto,
            ratios: vec![3.4, 2.3, 1.7, 1.3, 1.05, 0.88],
            reverse: 3.2,
            final_drive: 3.2,
            shift_time: 0.12,
            upshift_speed: 644.0,
            downshift_speed: 350.0,
        })
    }

    #[test]
    fn total_ratio_is_gear_times_final_drive() {
        let g = gearbox(true);
        assert!((g.total_ratio(1) - 10.88).abs() < 1e-5); // 3.4 · 3.2
        assert!((g.total_ratio(6) - 2.816).abs() < 1e-5); // 0.88 · 3.2
        assert!((g.total_ratio(-1) + 10.24).abs() < 1e-5); // reverse turns the wheels back
        assert_eq!(g.total_ratio(0), 0.0);
        // 700 rad/s in top gear on a 0.33 m wheel: 700 / 2.816 · 0.33 = 82.0 m/s.
        assert!((700.0 / g.total_ratio(6) * 0.33 - 82.03).abs() < 0.01);
    }

    #[test]
    fn automatic_gearbox_shifts_on_input_speed_and_waits_for_each_shift() {
        let g = gearbox(true);
        let mut s = GearboxState::default();
        g.update(&mut s, 1.0 / 120.0, 0, 1.0, 0.0, 0.0);
        assert_eq!(s.gear, 1);
        g.update(&mut s, 0.2, 0, 1.0, 650.0, 20.0);
        assert_eq!(s.gear, 2, "upshift above 644 rad/s");
        assert!(s.shift_left > 0.0);
        g.update(&mut s, 0.05, 0, 1.0, 650.0, 20.0);
        assert_eq!(s.gear, 2, "no second shift while the first is in progress");
        g.update(&mut s, 0.1, 0, 1.0, 300.0, 10.0);
        assert_eq!(s.gear, 2, "no downshift within a second of the upshift");
        g.update(&mut s, 1.0, 0, 1.0, 300.0, 10.0);
        assert_eq!(s.gear, 1, "downshift below 350 rad/s");
    }

    #[test]
    fn reverse_needs_a_nearly_stopped_car() {
        let g = gearbox(false);
        let mut s = GearboxState {
            gear: 1,
            ..GearboxState::default()
        };
        g.update(&mut s, 0.01, -1, 0.0, 0.0, 10.0);
        assert_eq!(s.gear, 0);
        g.update(&mut s, 0.01, -1, 0.0, 0.0, 10.0);
        assert_eq!(s.gear, 0, "no reverse at 10 m/s");
        g.update(&mut s, 0.01, -1, 0.0, 0.0, 0.2);
        assert_eq!(s.gear, -1);
        g.update(&mut s, 0.01, 0, 1.0, 900.0, 0.2);
        assert_eq!(s.gear, -1, "a manual gearbox never shifts by itself");
    }
}
