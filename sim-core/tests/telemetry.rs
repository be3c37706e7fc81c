//! Telemetry over a whole race: the accelerometer agrees with the motion it reads, and the
//! lap summary agrees with the race's own clock.

use glam::{Quat, Vec3};
use sim_core::blueprint::builtin_car;
use sim_core::race::{Driver, Grid, Phase};
use sim_core::telemetry::sample::body_accel;
use sim_core::telemetry::{LapSummarizer, SECTORS, Sampler, Telemetry};
use sim_core::tick::TICK_HZ;
use sim_core::world::GRAVITY;

#[test]
fn an_accelerometer_reads_the_velocity_change_less_gravity() {
    // 1 m/s² along the body's nose (+y), then the same car turned to face -x.
    let dv = 1.0 / TICK_HZ as f32;
    let (long, lat) = body_accel(Vec3::ZERO, Vec3::new(0.0, dv, 0.0), Quat::IDENTITY, 1);
    assert!(
        (long - 1.0).abs() < 1e-4 && lat.abs() < 1e-4,
        "{long} {lat}"
    );
    let facing_west = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    let (long, lat) = body_accel(Vec3::ZERO, Vec3::new(-dv, 0.0, 0.0), facing_west, 1);
    assert!(
        (long - 1.0).abs() < 1e-4 && lat.abs() < 1e-4,
        "{long} {lat}"
    );
    // Speeding towards the left of a car facing +y (-x): positive lateral.
    let (_, lat) = body_accel(
        Vec3::ZERO,
        Vec3::new(-2.0 * dv, 0.0, 0.0),
        Quat::IDENTITY,
        1,
    );
    assert!((lat - 2.0).abs() < 1e-4, "{lat}");
    // The same change over four ticks is a quarter of it.
    let (_, lat) = body_accel(
        Vec3::ZERO,
        Vec3::new(-2.0 * dv, 0.0, 0.0),
        Quat::IDENTITY,
        4,
    );
    assert!((lat - 0.5).abs() < 1e-4, "{lat}");
    // Falling freely, nose pitched down 30°: nothing is felt.
    let pitched = Quat::from_rotation_x(-0.5);
    let (long, lat) = body_accel(Vec3::ZERO, Vec3::new(0.0, 0.0, -GRAVITY * dv), pitched, 1);
    assert!(long.abs() < 1e-4 && lat.abs() < 1e-4, "{long} {lat}");
}

/// Two laps of the ring by one autopilot 917, every tick sampled, with the sideways force
/// its tyres gave it that tick over its mass (m/s², the steered wheels' forces turned into
/// the body's frame).
fn two_laps() -> (Grid, Vec<(Telemetry, f32)>) {
    let track = sim_core::track::builtin_track("ring").unwrap();
    let car = builtin_car("p917").unwrap();
    let mut grid = Grid::new(&track, 2, &[(&car, Driver::Autopilot)]).unwrap();
    let id = grid.cars()[0].id;
    let mut sampler = Sampler::new();
    let mut samples = Vec::new();
    while grid.race().phase() != Phase::Over {
        grid.step();
        let v = grid.world().vehicle(id).unwrap();
        let sideways: f32 = v
            .state
            .wheels
            .iter()
            .map(|w| w.tyre.fx * w.steer.sin() + w.tyre.fy * w.steer.cos())
            .sum();
        samples.push((sampler.grid(&grid, id).unwrap(), sideways / v.mass));
        assert!(samples.len() < 400 * TICK_HZ as usize, "not over in 400 s");
    }
    (grid, samples)
}

#[test]
fn the_lap_summary_keeps_the_races_clock_and_the_accelerometer_the_cars_motion() {
    let (grid, samples) = two_laps();
    let tyres: Vec<f32> = samples.iter().map(|s| s.1).collect();
    let samples: Vec<Telemetry> = samples.into_iter().map(|s| s.0).collect();
    let result = grid.race().results().remove(0);
    let mut laps = LapSummarizer::new(grid.race().go(), 2, grid.line().length());
    for t in &samples {
        laps.push(t);
    }
    let laps = laps.finish();
    // Both laps, timed to the tick as the race timed them, each in three sectors that add
    // up to it.
    assert_eq!(laps.len(), 2, "{laps:#?}");
    for (lap, &time) in laps.iter().zip(&result.lap_times) {
        assert_eq!(lap.ticks, Some(time), "lap {}", lap.lap);
        assert_eq!(lap.sectors.len(), SECTORS as usize, "{lap:?}");
        assert_eq!(lap.sectors.iter().sum::<u64>(), time, "{lap:?}");
        println!(
            "lap {}: {:.3} s, sectors {:?}, top {:.1} km/h, corners {:?}, lateral {:.2} g, braking {:.2} g, driving {:.2} g",
            lap.lap,
            time as f64 / 120.0,
            lap.sectors,
            lap.top_speed_kmh,
            lap.corners
                .iter()
                .map(|c| (c.distance.round(), c.speed_kmh.round()))
                .collect::<Vec<_>>(),
            lap.max_lateral_g,
            lap.max_braking_g,
            lap.max_accel_g
        );
    }
    assert_eq!(laps[1].start, laps[0].start + laps[0].ticks.unwrap());
    // The top speed is the fastest sample of the lap; each corner is slower than it, and
    // the ring has corners.
    let lap2: Vec<&Telemetry> = samples
        .iter()
        .filter(|t| t.tick > laps[1].start && t.tick <= laps[1].start + laps[1].ticks.unwrap())
        .collect();
    let fastest = lap2.iter().map(|t| t.speed() * 3.6).fold(0.0, f32::max);
    assert_eq!(laps[1].top_speed_kmh, fastest);
    assert!(!laps[1].corners.is_empty());
    for c in &laps[1].corners {
        assert!(c.speed_kmh + 10.0 <= fastest, "{c:?}");
        assert!((0.0..grid.line().length()).contains(&c.distance), "{c:?}");
    }
    // The tyres' grip bounds every acceleration (the seed's peak friction is about 1.1 to
    // 1.3; aerodynamic downforce adds a little), and the ring makes the car corner, brake
    // and accelerate.
    for lap in &laps {
        for g in [lap.max_lateral_g, lap.max_braking_g, lap.max_accel_g] {
            assert!((0.2..2.0).contains(&g), "{lap:?}");
        }
    }
    // In the corners the sideways reading is what the tyres push the car with over its
    // mass, within a tenth (the ring's corners are banked: speed times yaw rate, the
    // horizontal v²/r, is not what the car feels).
    let (mut read, mut pushed) = (0.0f64, 0.0f64);
    for (t, tyre) in samples
        .iter()
        .zip(&tyres)
        .filter(|(t, _)| t.yaw_rate.abs() > 0.1)
    {
        read += f64::from(t.accel_lat);
        pushed += f64::from(*tyre);
    }
    assert!(
        (read - pushed).abs() < 0.1 * pushed.abs(),
        "{read} vs {pushed}"
    );
    // What the driver applied and where on the lap it was are in every sample.
    assert!(lap2.iter().any(|t| t.input.throttle > 0.9));
    assert!(lap2.iter().any(|t| t.input.brake > 0.1));
    // The lap's distance runs from the line round to it (its last tick is the next lap's
    // first).
    let d: Vec<f64> = lap2.iter().map(|t| t.lap.unwrap().distance).collect();
    let (first, last) = (d[0], d[d.len() - 2]);
    assert!(
        first < 1.0 && last > grid.line().length() - 1.0 && d[d.len() - 1] < 1.0,
        "{first} {last} {}",
        d[d.len() - 1]
    );
}

#[test]
fn a_csv_row_has_a_value_for_every_column_of_its_header() {
    let (_, samples) = two_laps();
    let t = &samples[1000].0;
    let header = Telemetry::csv_header(t.wheels.len());
    let row = t.csv_row();
    assert_eq!(header.split(',').count(), row.split(',').count());
    let col = |name: &str| {
        let k = header.split(',').position(|h| h == name).unwrap();
        row.split(',').nth(k).unwrap().to_string()
    };
    assert_eq!(col("lap"), "1");
    assert_eq!(col("throttle"), format!("{:.4}", t.input.throttle));
    let d: f64 = col("lap_distance_m").parse().unwrap();
    assert!((d - t.lap.unwrap().distance).abs() < 1e-3);
}
