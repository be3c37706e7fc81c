//! Where the sun stands at a time of day: the textbook solar position (declination from the
//! day of the year, hour angle from solar time) at a latitude, as the unit vector towards
//! it in world axes (x east, y north, z up). Tracks carry no place or date yet, so the page
//! picks a midsummer day in central Europe and lets the player choose the hour.

use glam::Vec3;

/// Latitude the sky is drawn for, degrees north.
pub const LATITUDE: f64 = 48.0;
/// Day of the year (1 = 1 January): midsummer, the longest day.
pub const DAY: u32 = 172;
/// The lowest the sun is put, degrees: below it the single-scattering sky has no light to
/// show (night is not drawn).
pub const MIN_ELEVATION: f64 = 3.0;

/// The direction towards the sun at `hours` local solar time (12 = noon) on `day` at
/// `latitude` degrees, kept at least [`MIN_ELEVATION`] up.
pub fn direction(hours: f64, latitude: f64, day: u32) -> Vec3 {
    let rad = std::f64::consts::PI / 180.0;
    let declination =
        -23.44 * rad * libm::cos(2.0 * std::f64::consts::PI / 365.0 * (f64::from(day) + 10.0));
    let hour_angle = (hours - 12.0) * 15.0 * rad;
    let phi = latitude * rad;
    // East, north, up components of the sun's direction.
    let east = -libm::cos(declination) * libm::sin(hour_angle);
    let north = libm::cos(phi) * libm::sin(declination)
        - libm::sin(phi) * libm::cos(declination) * libm::cos(hour_angle);
    let up = libm::sin(phi) * libm::sin(declination)
        + libm::cos(phi) * libm::cos(declination) * libm::cos(hour_angle);
    let min = libm::sin(MIN_ELEVATION * rad);
    let horizontal = libm::sqrt(east * east + north * north).max(1e-9);
    let (east, north, up) = if up < min {
        // Lifted to the lowest elevation, keeping its azimuth.
        let scale = libm::sqrt(1.0 - min * min) / horizontal;
        (east * scale, north * scale, min)
    } else {
        (east, north, up)
    };
    Vec3::new(east as f32, north as f32, up as f32).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn elevation(v: Vec3) -> f64 {
        f64::from(v.z).asin().to_degrees()
    }

    #[test]
    fn the_midsummer_noon_sun_stands_in_the_south_at_ninety_minus_latitude_plus_tilt() {
        let noon = direction(12.0, LATITUDE, DAY);
        assert!(
            (elevation(noon) - (90.0 - 48.0 + 23.44)).abs() < 0.1,
            "{noon}"
        );
        assert!(noon.y < 0.0 && noon.x.abs() < 1e-6, "due south: {noon}");
    }

    #[test]
    fn the_sun_rises_in_the_east_and_sets_in_the_west() {
        let morning = direction(8.0, LATITUDE, DAY);
        let evening = direction(16.0, LATITUDE, DAY);
        assert!(morning.x > 0.5 && evening.x < -0.5, "{morning} {evening}");
        // Symmetric about noon.
        assert!((morning.z - evening.z).abs() < 1e-6);
        assert!((morning.y - evening.y).abs() < 1e-6);
    }

    #[test]
    fn at_the_equinox_the_equator_has_the_sun_overhead_at_noon() {
        // Day 80 (21 March): declination about zero.
        let v = direction(12.0, 0.0, 80);
        assert!(elevation(v) > 89.0, "{v}");
    }

    #[test]
    fn a_sun_below_the_horizon_is_kept_just_above_it() {
        let midnight = direction(0.0, LATITUDE, DAY);
        assert!(
            (elevation(midnight) - MIN_ELEVATION).abs() < 1e-3,
            "{midnight}"
        );
        assert!((midnight.length() - 1.0).abs() < 1e-6);
    }
}
