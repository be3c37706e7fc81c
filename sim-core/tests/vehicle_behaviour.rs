//! Behaviour tests a vehicle engineer would run on the two shipped cars. Each states the
//! physical bound it checks and where the number comes from.

use glam::DVec3;
use serde_json::Value;
use sim_core::blueprint::{Assembly, BlueprintSource, MemorySource, builtin_source, load_assembly};
use sim_core::input::DriverInput;
use sim_core::scenario::{Config, Scenario, ScriptRow, run};
use sim_core::telemetry::Telemetry;
use sim_core::world::{GRAVITY, Spawn, World};
use sim_core::world_space::WorldPosition;

fn car(name: &str) -> Assembly {
    let path = if name == "p917" {
        "CarAssembly1.xml"
    } else {
        "Hatch.xml"
    };
    load_assembly(&builtin_source(), path)
        .expect("built-in car loads")
        .assembly
}

/// The 917 with the text of its car file edited by `edit`.
fn p917_with(edit: impl Fn(String) -> String) -> Assembly {
    let mut source = builtin_source();
    let file = "Cars/Blueprints/p917.xml";
    let text = source.read(file).expect("shipped");
    source.files.insert(file.into(), edit(text));
    load_assembly(&source as &dyn BlueprintSource, "CarAssembly1.xml")
        .expect("edited 917 loads")
        .assembly
}

fn scenario(
    assembly: &Assembly,
    scenario: Scenario,
    ticks: Option<u32>,
) -> (Value, Vec<Telemetry>) {
    with_aids(assembly, scenario, None, ticks)
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn car_at_rest_stays_at_rest() {
    for name in ["p917", "hatch"] {
        let (_, log) = scenario(&car(name), Scenario::Idle, Some(120 * 30));
        // After five seconds of settling on its springs the car must not creep at all: less
        // than 0.05 mm in 25 s (a creeping tyre model drifts centimetres), and nothing must
        // build up (the regressions of the roll-axis coupling and of the tyre clamp, which
        // both pumped energy into a standing car).
        let settled = log[600].position;
        let end = log.last().unwrap().position;
        let creep = ((end - settled) * DVec3::new(1.0, 1.0, 0.0)).length();
        assert!(creep < 5e-5, "{name} crept {creep} m");
        let late = log[120 * 20..]
            .iter()
            .map(|t| t.velocity.length())
            .fold(0.0, f32::max);
        assert!(late < 1e-3, "{name} still moves at {late} m/s after 20 s");
        let rpm = log.last().unwrap().rpm;
        let idle = car(name).car.engine.idle_speed * 60.0 / std::f32::consts::TAU;
        assert!(
            (rpm - idle).abs() < 0.02 * idle,
            "{name} idles at {rpm} rpm, not {idle}"
        );
    }
}

#[test]
fn idling_in_first_gear_does_not_creep() {
    // The automatic clutch is open at idle speed, so a car in gear with no throttle stands.
    let rows = vec![ScriptRow {
        tick: 0,
        input: DriverInput {
            shift: 1,
            ..Default::default()
        },
    }];
    let (_, log) = scenario(&car("hatch"), Scenario::Script(rows), Some(120 * 10));
    assert_eq!(log.last().unwrap().gear, 1);
    let moved =
        ((log.last().unwrap().position - log[600].position) * DVec3::new(1.0, 1.0, 0.0)).length();
    assert!(moved < 5e-5, "moved {moved} m in gear at idle");
}

#[test]
fn manual_gearbox_holds_its_gear_until_asked() {
    let mut source = builtin_source();
    let file = "Cars/Blueprints/hatch.xml";
    let text = source
        .read(file)
        .unwrap()
        .replace("autogears=\"1\"", "autogears=\"0\"");
    source.files.insert(file.into(), text);
    let hatch = load_assembly(&source as &dyn BlueprintSource, "Hatch.xml")
        .unwrap()
        .assembly;
    assert!(!hatch.car.gearbox.auto);
    let full = |shift| DriverInput {
        throttle: 1.0,
        shift,
        ..Default::default()
    };
    let rows = vec![
        ScriptRow {
            tick: 0,
            input: full(1),
        },
        ScriptRow {
            tick: 600,
            input: full(1),
        },
    ];
    let (_, log) = scenario(&hatch, Scenario::Script(rows), Some(900));
    // First gear from tick 0, held on the rev limiter (680 rad/s = 6494 rpm) well past the
    // automatic's upshift point, and second only on the request at tick 600.
    assert!(log[..600].iter().all(|t| t.gear == 1));
    assert!(
        log[..600].iter().all(|t| t.rpm < 6494.0 * 1.03),
        "the limiter caps the revs"
    );
    assert!(
        log[300..600].iter().any(|t| t.rpm > 6494.0 * 0.95),
        "it reached the limiter"
    );
    assert!(log[601..].iter().all(|t| t.gear == 2));
}

#[test]
fn reverse_gear_backs_the_car_up() {
    // From neutral at rest one shift down selects reverse; throttle then drives backwards,
    // and the automatic leaves reverse alone.
    let rows = vec![
        ScriptRow {
            tick: 0,
            input: DriverInput {
                shift: -1,
                ..Default::default()
            },
        },
        ScriptRow {
            tick: 60,
            input: DriverInput {
                throttle: 0.5,
                ..Default::default()
            },
        },
    ];
    let (_, log) = scenario(&car("hatch"), Scenario::Script(rows), Some(600));
    assert!(log.iter().all(|t| t.gear == -1));
    let end = log.last().unwrap();
    assert!(
        end.position.y < -3.0 && end.velocity.y < -1.0,
        "backed up to {:?}",
        end.position
    );
}

#[test]
fn static_sag_matches_m_g_over_k_per_corner() {
    // The 917 at rest: each spring carries its corner's share of the weight (lever rule
    // between the axles) less the wheel's own weight, so its length is L0 - (F - m_w g) / k.
    let asm = car("p917");
    let pos = WorldPosition::from_world(DVec3::ZERO);
    let mut world = World::flat(pos);
    let id = world.spawn(
        &asm,
        Spawn {
            position: pos,
            heading: 0.0,
            speed: 0.0,
        },
    );
    for _ in 0..600 {
        world.step();
    }
    let v = world.vehicle(id).unwrap();
    let weight = v.mass * GRAVITY;
    let (yf, yr) = (1.22, -1.08);
    let cy = v.centre_of_mass.y;
    let front = weight * (cy - yr) / (yf - yr) / 2.0;
    let rear = weight / 2.0 - front;
    for (w, s) in v.wheels.iter().zip(&v.state.wheels) {
        let load = if w.suspension.mount.y > 0.0 {
            front
        } else {
            rear
        };
        let susp = &w.suspension;
        let expected =
            susp.spring_length - (load - susp.wheel_mass * GRAVITY) / susp.spring_stiffness;
        // 1.5 mm: the four springs of a rigid body share the load statically indeterminately.
        assert!(
            (s.length - expected).abs() < 1.5e-3,
            "{}: {} vs {expected}",
            w.name,
            s.length
        );
        assert!(
            (s.tyre.fz - load).abs() < 0.03 * load,
            "{}: load {} vs {load}",
            w.name,
            s.tyre.fz
        );
    }
}

#[test]
fn full_throttle_acceleration_is_bounded_by_grip_and_gearing() {
    let asm = car("p917");
    let (r, log) = scenario(&asm, Scenario::Accel, None);
    let t = num(&r, "t_0_100_s");
    // Friction bound: even with all weight on the driven wheels at the peak µ of 1.5,
    // a <= 1.5 g, so 0-100 km/h takes at least 27.78 / (1.5 · 9.81) = 1.89 s. A 1120 kg car
    // with ~390 kW should not need more than 6 s.
    assert!((1.89..6.0).contains(&t), "0-100 in {t} s");
    // No drag on the seed's 917: top speed is the rev limit in top gear,
    // 700 rad/s / (0.88 · 3.2) · 0.33 m = 82.03 m/s = 295.3 km/h.
    let top = num(&r, "top_speed_kmh");
    assert!((top - 295.3).abs() < 0.01 * 295.3, "top speed {top} km/h");
    // It went through every gear, one at a time, and never hunted back down.
    let gears: Vec<i8> = log.iter().map(|t| t.gear).collect();
    assert_eq!(*gears.iter().max().unwrap(), 6);
    assert!(
        gears.windows(2).all(|w| w[1] >= w[0]),
        "downshift under full throttle"
    );
}

#[test]
fn hatch_top_speed_is_limited_by_power_against_drag() {
    let (r, _) = scenario(&car("hatch"), Scenario::Accel, Some(120 * 60));
    // Peak power on its curve is 160 N·m at 600 rad/s = 96 kW. At v the road load is
    // ½ρCdA v³ + C_rr m g v = 0.4165 v³ + 124 v, which reaches 96 kW at 59.8 m/s
    // (215 km/h): no drivetrain can beat that. Tyre slip and engine braking in the shifts
    // cost some, so it should still make 85 % of it.
    let top = num(&r, "top_speed_kmh");
    assert!(top < 215.5 && top > 0.85 * 215.0, "top speed {top} km/h");
    let t = num(&r, "t_0_100_s");
    assert!(
        (6.0..14.0).contains(&t),
        "a 1.15 t, 96 kW hatch does 0-100 in {t} s"
    );
}

#[test]
fn braking_distance_lies_between_peak_and_sliding_friction() {
    for (name, peak, slide) in [("p917", 1.5, 1.2), ("hatch", 1.05, 0.85)] {
        let (r, _) = scenario(&car(name), Scenario::Brake, None);
        let d = num(&r, "braking_distance_m");
        // From 100 km/h: d = v² / (2 µ g). No tyre can brake harder than its peak µ; locked
        // tyres slide at MySlide, and the stop takes 10 % extra for the brakes to build up.
        let v = 100.0 / 3.6;
        let (best, worst) = (
            v * v / (2.0 * peak * 9.81),
            1.1 * v * v / (2.0 * slide * 9.81),
        );
        assert!(
            d > best && d < worst,
            "{name}: {d} m, expected between {best} and {worst}"
        );
    }
}

#[test]
fn coasting_car_slows_down_monotonically_but_rolls_on() {
    let (r, log) = scenario(&car("hatch"), Scenario::Coast, None);
    // Rolling resistance alone would stop it within v² / (2 C_rr g) = 3.6 km; drag and
    // engine braking make it shorter, yet a free-rolling car must not stop in under 150 m.
    let d = num(&r, "distance_m");
    assert!(d > 150.0 && d < 3600.0, "coasted {d} m");
    assert!(
        log.windows(2).all(|w| w[1].speed() <= w[0].speed() + 1e-3),
        "gained speed coasting"
    );
}

#[test]
fn skidpad_grip_stays_below_the_tyres_peak_friction() {
    for (name, mu) in [("p917", 1.4), ("hatch", 1.0)] {
        let (r, _) = scenario(&car(name), Scenario::Skidpad, None);
        let g = num(&r, "max_lateral_g");
        // A steady circle needs all tyres at their peak µ to reach µ g; a real car with load
        // transfer gets less, but more than its sliding µ times 0.75.
        assert!(g < mu && g > 0.75 * mu * 0.85, "{name}: {g} g");
        assert!(
            r["lost_circle_at_s"].is_number(),
            "{name} reached its limit and ran wide"
        );
        // Both cars understeer, and at low g steer the Ackermann angle L / R.
        let k = num(&r, "understeer_gradient_deg_per_g");
        assert!(k > 0.2 && k < 6.0, "{name}: {k} deg/g");
        let (zero, ackermann) = (
            num(&r, "steer_at_zero_g_deg"),
            num(&r, "ackermann_steer_deg"),
        );
        assert!(
            (zero - ackermann).abs() < 0.3,
            "{name}: {zero} vs {ackermann} deg"
        );
    }
}

#[test]
fn raising_the_front_roll_centre_adds_understeer() {
    // Seed 3.12: the relation between the axles' roll centres sets the balance. Moving the
    // front roll axis up moves lateral load transfer to the front axle, whose load-sensitive
    // tyres then lose cornering stiffness: more understeer. Moving the rear one up: less.
    let gradient = |front_z: &str, rear_z: &str| {
        let asm = p917_with(|t| {
            t.replace(
                "vRollPoint_VRF=\"0.0 1.42 0.3\"",
                &format!("vRollPoint_VRF=\"0.0 1.42 {front_z}\""),
            )
            .replace(
                "vRollPoint_VRF=\"0.0 -1.08 0.25\"",
                &format!("vRollPoint_VRF=\"0.0 -1.08 {rear_z}\""),
            )
        });
        assert_eq!(
            asm.wheels[0].suspension.roll_point[2],
            front_z.parse::<f32>().unwrap()
        );
        let (r, _) = scenario(&asm, Scenario::Skidpad, Some(120 * 60));
        num(&r, "understeer_gradient_deg_per_g")
    };
    let (low, base, high) = (
        gradient("-0.2", "0.25"),
        gradient("0.3", "0.25"),
        gradient("0.7", "0.25"),
    );
    assert!(
        low < base && base < high,
        "front roll centre up: {low} < {base} < {high} deg/g"
    );
    let rear_up = gradient("0.3", "0.7");
    assert!(
        rear_up < base,
        "rear roll centre up: {rear_up} < {base} deg/g"
    );
}

#[test]
fn step_steer_yaw_rate_matches_the_bicycle_model() {
    let asm = car("p917");
    let (step, _) = scenario(&asm, Scenario::StepSteer, None);
    let (pad, _) = scenario(&asm, Scenario::Skidpad, None);
    // Steady state of the linear bicycle model: r = v δ / (L + K v² / g), with the
    // understeer gradient K measured on the skidpad and δ = L · 4 m/s² / v² the step.
    let (v, l) = (100.0 / 3.6, 2.3);
    let k = num(&pad, "understeer_gradient_deg_per_g").to_radians();
    let delta = l * 4.0 / (v * v);
    let expected = v * delta / (l + k * v * v / 9.81);
    let r = num(&step, "steady_yaw_rate_rad_s");
    assert!(
        (r - expected).abs() < 0.1 * expected,
        "yaw rate {r} vs bicycle model {expected}"
    );
    // A well-damped road car answers within a few tenths of a second, overshooting little.
    let t = num(&step, "yaw_response_time_s");
    assert!((0.05..0.5).contains(&t), "response time {t} s");
    assert!(num(&step, "yaw_overshoot_pct") < 30.0);
}

#[test]
fn same_scenario_twice_gives_the_same_digest() {
    let asm = car("p917");
    let a = scenario(&asm, Scenario::StepSteer, None).0;
    let b = scenario(&asm, Scenario::StepSteer, None).0;
    assert_eq!(a["state_digest"], b["state_digest"]);
    let other = scenario(&asm, Scenario::StepSteer, Some(700)).0;
    assert_ne!(a["state_digest"], other["state_digest"]);
}

#[test]
fn a_manoeuvre_1000_km_out_matches_the_one_at_the_origin() {
    // The world-space system keeps the physics in cell-local f32 coordinates, so the
    // trajectory relative to the start point must agree to millimetres (a plain f32 at
    // 1000 km resolves only 6 cm).
    let asm = car("p917");
    let run_at = |offset: DVec3| {
        let mut log = Vec::new();
        let config = Config {
            scenario: Scenario::StepSteer,
            offset,
            ..Config::default()
        };
        run(&asm, &config, |t| log.push(t.position - offset)).expect("runs");
        log
    };
    let here = run_at(DVec3::ZERO);
    let far = run_at(DVec3::new(1.0e6, -2.0e4, 300.0));
    assert_eq!(here.len(), far.len());
    let worst = here
        .iter()
        .zip(&far)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max);
    assert!(worst < 5e-3, "trajectories differ by {worst} m");
    // It drove far enough to cross into other cells of the far world.
    assert!((here.last().unwrap() - here[0]).length() > 150.0);
}

#[test]
fn long_drive_rebases_the_world_without_a_jump() {
    // 40 s of full throttle covers ~2.8 km: the origin moves by whole cells on the way and
    // the world position must stay continuous (no step larger than the speed allows).
    let (_, log) = scenario(&car("p917"), Scenario::Accel, None);
    let max_step = 83.0 / 120.0 + 0.01;
    assert!(
        log.windows(2)
            .all(|w| (w[1].position - w[0].position).length() < max_step)
    );
    assert!(log.last().unwrap().position.y > 2000.0);
}

#[test]
fn memory_and_file_sources_agree() {
    // The browser loads the embedded copies; the CLI reads files: the same car either way.
    let fs = load_assembly(
        &sim_core::blueprint::FsSource,
        "../blueprints/CarAssembly1.xml",
    )
    .unwrap()
    .assembly;
    assert_eq!(fs, car("p917"));
    let _ = MemorySource::default();
}

fn with_aids(
    assembly: &Assembly,
    scenario: Scenario,
    aids: Option<sim_core::aids::Aids>,
    ticks: Option<u32>,
) -> (Value, Vec<Telemetry>) {
    let config = Config {
        scenario,
        aids,
        ticks,
        ..Config::default()
    };
    let mut log = Vec::new();
    let report = run(assembly, &config, |t| log.push(t.clone())).expect("runs");
    (report, log)
}

/// Full throttle from the first tick on.
fn flat_out() -> Vec<ScriptRow> {
    vec![ScriptRow {
        tick: 0,
        input: DriverInput {
            throttle: 1.0,
            ..Default::default()
        },
    }]
}

#[test]
fn abs_keeps_the_wheels_from_locking_and_stops_no_longer() {
    use sim_core::aids::Aids;
    // ABS alone: the automatic's downshifts would add engine braking of their own.
    let abs = Aids {
        abs: true,
        traction: false,
        automatic: false,
    };
    for (name, peak) in [("p917", 0.15f32), ("hatch", 0.12)] {
        let (plain, plain_log) = with_aids(&car(name), Scenario::Brake, None, None);
        let (aided, aided_log) = with_aids(&car(name), Scenario::Brake, Some(abs), None);
        // Above 5 m/s (ABS lets go below 2) the most a wheel slips under ABS:
        // the brake is gone at twice the tyre's peak slip, so no wheel gets far past that.
        let worst = |log: &[Telemetry]| {
            log.iter()
                .filter(|t| t.velocity.length() > 5.0 && t.input.brake > 0.5)
                .flat_map(|t| t.wheels.iter().map(|w| w.slip_ratio))
                .fold(0.0f32, f32::min)
        };
        let (locked, eased) = (worst(&plain_log), worst(&aided_log));
        assert!(
            eased > -2.5 * peak,
            "{name}: a wheel slipped {eased} under ABS"
        );
        assert!(locked < eased, "{name}: without ABS {locked}, with {eased}");
        // Held at the peak rather than sliding, the car stops at least as short, and still
        // within the friction bound of the test above.
        let (d, d_abs) = (
            num(&plain, "braking_distance_m"),
            num(&aided, "braking_distance_m"),
        );
        eprintln!("{name}: {d} m locked ({locked}), {d_abs} m with ABS ({eased})");
        assert!(
            d_abs <= d * 1.01,
            "{name}: {d_abs} m with ABS against {d} m"
        );
    }
}

#[test]
fn traction_control_stops_full_throttle_in_first_spinning_the_wheels() {
    use sim_core::aids::Aids;
    // The hatch from rest on full throttle: without traction control its front wheels spin
    // up far past the road speed; with it the slip stays near the tyre's peak (0.12) and
    // the car pulls away at least as fast. How much faster the tread runs than the road,
    // m/s: the slip ratio times the speed it is divided by (at least the tyre model's
    // 1 m/s floor).
    let full = flat_out();
    let run_with = |aids| {
        with_aids(
            &car("hatch"),
            Scenario::Script(full.clone()),
            Some(Aids {
                traction: aids,
                ..Aids::ALL
            }),
            Some(360),
        )
        .1
    };
    let (plain, aided) = (run_with(false), run_with(true));
    let spin = |log: &[Telemetry]| {
        log[..240]
            .iter()
            .flat_map(|t| {
                let v = t.velocity.length().max(1.0);
                t.wheels.iter().map(move |w| w.slip_ratio * v)
            })
            .fold(0.0f32, f32::max)
    };
    let (spun, held) = (spin(&plain), spin(&aided));
    eprintln!("tread over road: {spun} m/s without traction control, {held} m/s with");
    assert!(spun > 5.0, "without traction control: {spun} m/s");
    assert!(held < 1.5, "with traction control: {held} m/s");
    let speed = |log: &[Telemetry]| log[240].velocity.length();
    assert!(
        speed(&aided) >= speed(&plain) * 0.95,
        "2 s on: {} m/s with traction control, {} without",
        speed(&aided),
        speed(&plain)
    );
}

#[test]
fn the_automatic_aid_shifts_a_manual_car_and_manual_holds_an_automatic_one() {
    use sim_core::aids::Aids;
    let full = flat_out();
    let gears = |name: &str, automatic: bool| -> Vec<i8> {
        let aids = Aids {
            automatic,
            ..Aids::ALL
        };
        let script = Scenario::Script(full.clone());
        let (_, log) = with_aids(&car(name), script, Some(aids), Some(120 * 12));
        log.iter().map(|t| t.gear).collect()
    };
    for name in ["p917", "hatch"] {
        // Both blueprints say `autogears="1"`. A car starts in neutral: the automatic
        // takes first on the throttle and goes up through the box (12 s is past 150 km/h
        // in either car); the aid off, the box stays in neutral until asked.
        let auto = gears(name, true);
        assert!(*auto.iter().max().unwrap() >= 3, "{name}: {auto:?}");
        assert!(gears(name, false).iter().all(|&g| g == 0), "{name}");
    }
}
