//! Traces the autopilot around a track, for tuning it:
//! `cargo run --release -p sim-core --example autopilot_trace -- CAR.xml TRACK [EVERY]`
//! prints a line every EVERY ticks (0: only the summary) and whenever a wheel is off the
//! road. Tuning overrides come from the environment: CG, BG (cornering and braking grip),
//! LT, ML (lookahead time and minimum), YG, YI (yaw gain and integral), ABS, TC.
use sim_core::autopilot::{Autopilot, AutopilotTuning, CarView};
use sim_core::blueprint::{FsSource, load_assembly};
use sim_core::progress::DriveLine;
use sim_core::world::{Spawn, World};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let car = &args[1];
    let track = &args[2];
    let every: u64 = args.get(3).map_or(120, |s| s.parse().unwrap());
    let bytes = std::fs::read(format!("assets/tracks/{track}.glb")).unwrap();
    let (track, _) = sim_core::track::glb::read(track, &bytes).unwrap();
    let loaded = load_assembly(&FsSource, car).unwrap_or_else(|e| panic!("{e:?}"));
    let mut world = World::on_track(&track).unwrap();
    let id = world.spawn(&loaded.assembly, Spawn::on_slot(&track.start_slots[0], 0.0));
    let line = DriveLine::new(track.drive_line.clone());
    let mut tuning = AutopilotTuning::default();
    let env = |k: &str, d: f32| std::env::var(k).ok().map_or(d, |v| v.parse().unwrap());
    tuning.cornering_grip = env("CG", tuning.cornering_grip);
    tuning.braking_grip = env("BG", tuning.braking_grip);
    tuning.lookahead_time = env("LT", tuning.lookahead_time);
    tuning.min_lookahead = env("ML", tuning.min_lookahead);
    tuning.yaw_gain = env("YG", tuning.yaw_gain);
    tuning.yaw_integral = env("YI", tuning.yaw_integral);
    tuning.abs_slip = env("ABS", tuning.abs_slip);
    tuning.traction_slip = env("TC", tuning.traction_slip);
    let mut pilot = Autopilot::for_car(&world, id, line.clone(), tuning);
    let mut maxlat: f64 = 0.0;
    let mut last = line.project(world.world_position(id).unwrap());
    let mut off = 0;
    for tick in 0..120 * 200u64 {
        let view = CarView::of(&world, id).unwrap();
        let input = pilot.drive(&view);
        world.set_input(id, input);
        world.step();
        let p = world.world_position(id).unwrap();
        last = line.project_near(p, last);
        let v = world.vehicle(id).unwrap();
        let offroad = v
            .state
            .wheels
            .iter()
            .filter(|w| w.contact && !w.on_road)
            .count();
        if offroad > 0 {
            off += 1;
        }
        {
            let (lp, dir) = line.point_at(last.s);
            let d = p - lp;
            maxlat = maxlat.max((dir.x * d.y - dir.y * d.x).abs());
        }
        if every > 0 && tick % every == 0 || (every > 0 && offroad > 0 && off % 30 == 1) {
            let (lp, dir) = line.point_at(last.s);
            let d = p - lp;
            let side = dir.x * d.y - dir.y * d.x;
            println!(
                "t={:6.2} s={:7.1} lat={:+6.2} v={:5.1} plan={:5.1} st={:+.2} th={:.2} br={:.2} yaw={:+.3} gear={} off={} slip={:?}/{:?}",
                tick as f64 / 120.0,
                last.s,
                side,
                view.velocity.length(),
                pilot.planned_speed(last.s),
                input.steering,
                input.throttle,
                input.brake,
                view.yaw_rate,
                v.state.gearbox.gear,
                offroad,
                view.drive_slip,
                view.brake_slip
            );
        }
        if last.s > line.length() - 20.0 && tick > 1200 {
            println!(
                "lap at {:.2} off {:.2} s maxlat {:.2}",
                tick as f64 / 120.0,
                off as f64 / 120.0,
                maxlat
            );
            return;
        }
    }
    println!(
        "no lap: s {:.0} off {:.2} s maxlat {:.2}",
        last.s,
        off as f64 / 120.0,
        maxlat
    );
}
