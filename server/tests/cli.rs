//! The `hempster` command line as a user runs it: `check`, `sim` and `replay`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hempster(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hempster"))
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("hempster runs")
}

/// Runs `hempster ARGS`, which must succeed.
fn hempster_ok(args: &[&str]) -> Output {
    let out = hempster(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `hempster sim ARGS --json`, which must succeed, and parses its summary.
fn sim_json(args: &[&str]) -> serde_json::Value {
    let out = hempster(&[&["sim"][..], args, &["--json"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hempster-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn check_accepts_every_shipped_blueprint() {
    let files = [
        "blueprints/CarAssembly1.xml",
        "blueprints/Hatch.xml",
        "blueprints/Cars/Blueprints/p917.xml",
        "blueprints/Cars/Blueprints/hatch.xml",
        "blueprints/Cars/Blueprints/WheelFront.xml",
        "blueprints/Cars/Blueprints/WheelRear.xml",
        "blueprints/Cars/Blueprints/HatchWheel.xml",
    ];
    let out = hempster(&[&["check"][..], &files[..]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn check_lists_every_error_with_file_line_and_column_and_exits_1() {
    let bad = scratch("bad_wheel.xml");
    std::fs::write(
        &bad,
        "<?xml version='1.0'?>\n<HH>\n<Blueprint id=\"x\">\n  <Wheel Width=\"0.2\" HubOffset=\"0\" Radius=\"-0.3\"/>\n  <Tyre Radius=\"abc\"/>\n</Blueprint>\n</HH>\n",
    )
    .unwrap();
    let out = hempster(&["check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    let name = bad.to_string_lossy();
    // The negative radius on line 4 and the unparsable one on line 5 are both reported.
    assert!(err.contains(&format!("{name}:4:")), "{err}");
    assert!(err.contains(&format!("{name}:5:")), "{err}");
    assert!(
        err.lines().filter(|l| l.contains(": error: ")).count() >= 3,
        "{err}"
    );
}

#[test]
fn check_model_accepts_the_shipped_models_against_their_blueprints() {
    for (model, blueprint) in [
        ("assets/cars/p917.glb", "blueprints/CarAssembly1.xml"),
        ("assets/cars/hatch.glb", "blueprints/Hatch.xml"),
    ] {
        let out = hempster_ok(&["check", "--model", model, blueprint]);
        let said = String::from_utf8_lossy(&out.stdout);
        assert_eq!(said.trim(), format!("{model} fits {blueprint}"));
    }
}

#[test]
fn check_model_refuses_a_model_without_wheel_nodes_naming_them() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let shipped = std::fs::read(root.join("assets/cars/p917.glb")).unwrap();
    let mut model = sim_core::model::read("p917.glb", &shipped).unwrap();
    model
        .parts
        .retain(|p| p.kind != sim_core::model::PartKind::Wheel);
    let file = scratch("wheelless.glb");
    std::fs::write(&file, sim_core::model::authoring::glb::write(&model)).unwrap();
    let name = file.to_str().unwrap();
    let out = hempster(&["check", "--model", name, "blueprints/CarAssembly1.xml"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{name}: error: no wheel nodes")),
        "{err}"
    );
    for wheel in ["Wheel_FL", "Wheel_FR", "Wheel_RL", "Wheel_RR"] {
        assert!(err.contains(&format!("`{wheel}`")), "{err}");
    }
    // The hatch's blueprint against the 917's model: its wheels are elsewhere.
    let out = hempster(&[
        "check",
        "--model",
        "assets/cars/p917.glb",
        "blueprints/Hatch.xml",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`Wheel_RL` is at") && err.contains("from its suspension's travel"),
        "{err}"
    );
}

#[test]
fn check_of_a_missing_file_is_an_error_not_a_panic() {
    let out = hempster(&["check", "no/such/file.xml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/file.xml"));
}

#[test]
fn sim_with_abs_stops_shorter_than_on_locked_tyres_and_an_unknown_aid_is_named() {
    let brake = |aids: &[&str]| {
        let v = sim_json(
            &[
                &[
                    "--car",
                    "blueprints/CarAssembly1.xml",
                    "--scenario",
                    "brake",
                ][..],
                aids,
            ]
            .concat(),
        );
        v["braking_distance_m"].as_f64().unwrap()
    };
    // From 100 km/h: locked (µ 1.2) about 32.8 m with the brakes' build-up; held near the
    // peak (µ 1.5) no shorter than 26.2 m.
    let (locked, abs) = (brake(&[]), brake(&["--aids", "abs"]));
    assert!(
        abs < locked * 0.95 && abs > 26.2,
        "{abs} m with ABS, {locked} m without"
    );
    let out = hempster(&[
        "sim",
        "--car",
        "blueprints/CarAssembly1.xml",
        "--scenario",
        "brake",
        "--aids",
        "abs,turbo",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown aid `turbo`"), "{err}");
}

#[test]
fn sim_json_has_the_promised_fields() {
    let v = sim_json(&[
        "--car",
        "blueprints/CarAssembly1.xml",
        "--scenario",
        "brake",
        "--speed",
        "80",
    ]);
    for key in [
        "scenario",
        "ticks",
        "tick_hz",
        "final_position",
        "max_speed_kmh",
        "state_digest",
        "braking_distance_m",
    ] {
        assert!(!v[key].is_null(), "{key} missing in {v}");
    }
    assert_eq!(v["tick_hz"], 120);
    assert_eq!(v["state_digest"].as_str().unwrap().len(), 16);
    // From 80 km/h on locked tyres (µ 1.2): (80/3.6)² / (2 · 1.2 · 9.81) = 21.0 m.
    let d = v["braking_distance_m"].as_f64().unwrap();
    assert!((d - 21.0).abs() < 3.0, "{d} m");
}

#[test]
fn sim_offset_reports_world_coordinates() {
    let v = sim_json(&[
        "--car",
        "blueprints/Hatch.xml",
        "--scenario",
        "idle",
        "--ticks",
        "240",
        "--offset",
        "1000000,-5000,250",
    ]);
    let p: Vec<f64> = v["final_position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (p[0] - 1.0e6).abs() < 0.01 && (p[1] + 5000.0).abs() < 0.01,
        "{p:?}"
    );
    assert!(
        p[2] > 250.3 && p[2] < 251.0,
        "body origin rides ~0.53 m above the ground: {p:?}"
    );
    assert!(v["drift_m"].as_f64().unwrap() < 0.01);
}

#[test]
fn sim_csv_writes_a_row_per_tick_with_every_wheel() {
    let csv = scratch("telemetry.csv");
    let out = hempster(&[
        "sim",
        "--car",
        "blueprints/CarAssembly1.xml",
        "--scenario",
        "accel",
        "--ticks",
        "360",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 361, "header plus one row per tick");
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(header.len(), 19 + 4 * 6);
    for col in [
        "time_s",
        "x_m",
        "vx_m_s",
        "yaw_rate_rad_s",
        "rpm",
        "gear",
        "w3_slip_ratio",
        "w0_fz_n",
        "w2_travel_m",
    ] {
        assert!(header.contains(&col), "{col} missing");
    }
    // Outside a race the lap columns are empty.
    let last: Vec<f64> = lines[360]
        .split(',')
        .map(|f| f.parse().unwrap_or(f64::NAN))
        .collect();
    let col = |name: &str| last[header.iter().position(|&h| h == name).unwrap()];
    assert!(
        (last[0] - 3.0).abs() < 1e-6,
        "360 ticks at 120 Hz end at 3 s"
    );
    assert!(last[2] > 10.0, "the car drove forward: y = {}", last[2]);
    assert!(col("lap").is_nan() && col("lap_distance_m").is_nan());
    // Flat out, the accelerometer reads the car speeding up: less than the tyres' grip
    // allows (about 1.2 g) and more than nothing.
    assert_eq!(col("throttle"), 1.0);
    let a = col("accel_long_m_s2");
    assert!((1.0..12.0).contains(&a), "{a} m/s²");
}

#[test]
fn sim_script_replays_inputs_and_names_bad_lines() {
    let script = scratch("inputs.csv");
    std::fs::write(&script, "tick,steering,throttle,brake,handbrake,shift\n0,0,0.6,0,0,0\n240,0.5,0.6,0,0,0\n480,0,0,1,0,0\n").unwrap();
    let arg = format!("script:{}", script.display());
    let a = hempster(&[
        "sim",
        "--car",
        "blueprints/Hatch.xml",
        "--scenario",
        &arg,
        "--json",
    ]);
    let b = hempster(&[
        "sim",
        "--car",
        "blueprints/Hatch.xml",
        "--scenario",
        &arg,
        "--json",
    ]);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let (va, vb): (serde_json::Value, serde_json::Value) = (
        serde_json::from_slice(&a.stdout).unwrap(),
        serde_json::from_slice(&b.stdout).unwrap(),
    );
    assert_eq!(va["ticks"], 600, "last row at tick 480, plus one second");
    assert_eq!(
        va["state_digest"], vb["state_digest"],
        "a replayed script is deterministic"
    );
    assert!(
        va["final_position"][0].as_f64().unwrap() < -1.0,
        "steered left (toward -x)"
    );

    std::fs::write(
        &script,
        "tick,steering,throttle,brake,handbrake\n0,0,zero,0,0\n",
    )
    .unwrap();
    let bad = hempster(&["sim", "--car", "blueprints/Hatch.xml", "--scenario", &arg]);
    assert_eq!(bad.status.code(), Some(1));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains(&format!("{}:2:5", script.display())), "{err}");
}

#[test]
fn sim_rejects_an_unknown_scenario_clearly() {
    let out = hempster(&["sim", "--car", "blueprints/Hatch.xml", "--scenario", "warp"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario `warp`"));
}

#[test]
fn sim_rejects_an_offset_beyond_the_world() {
    for offset in ["1e13,0,0", "nan,0,0", "1,2"] {
        let out = hempster(&[
            "sim",
            "--car",
            "blueprints/Hatch.xml",
            "--scenario",
            "idle",
            "--offset",
            offset,
        ]);
        assert_eq!(out.status.code(), Some(2), "{offset}: clap's usage error");
        assert!(String::from_utf8_lossy(&out.stderr).contains("--offset"));
    }
}

#[test]
fn check_reports_what_is_wrong_with_a_track() {
    use sim_core::track::{StartSlot, SurfaceKind, SurfaceMesh, Track, authoring};
    let road = SurfaceMesh {
        surface: SurfaceKind::Asphalt,
        vertices: vec![
            [-5.0, -5.0, 0.0],
            [5.0, -5.0, 0.0],
            [5.0, 50.0, 0.0],
            [-5.0, 50.0, 0.0],
        ]
        .into_iter()
        .map(glam::DVec3::from)
        .collect(),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    let line = vec![
        glam::DVec3::new(0.0, 0.0, 0.0),
        glam::DVec3::new(0.0, 40.0, 0.0),
        glam::DVec3::new(2.0, 40.0, 0.0),
    ];
    let good = Track {
        drive_line: line,
        drive_line_closed: true,
        start_slots: vec![StartSlot {
            position: glam::DVec3::ZERO,
            heading: 0.0,
        }],
        has_sky: true,
        meshes: vec![road],
    };
    let ok = scratch("good.glb");
    std::fs::write(&ok, authoring::glb::write(&good)).unwrap();
    let out = hempster(&["check", ok.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let bad = Track {
        start_slots: vec![StartSlot {
            position: glam::DVec3::new(30.0, 0.0, 0.0),
            heading: 0.0,
        }],
        has_sky: false,
        ..good
    };
    let file = scratch("bad.glb");
    std::fs::write(&file, authoring::glb::write(&bad)).unwrap();
    let out = hempster(&["check", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no `Sky` node") && err.contains("`startpos00`"),
        "{err}"
    );
}

#[test]
fn sim_runs_on_a_shipped_track_from_its_grid() {
    let v = sim_json(&[
        "--car",
        "blueprints/CarAssembly1.xml",
        "--track",
        "proving_ground",
        "--scenario",
        "brake",
    ]);
    // startpos00 of the proving ground is at (-30, -180); the 917 stops from 100 km/h
    // within the same bounds as on the flat test ground (26.2 to 36 m).
    let p = v["final_position"].as_array().unwrap();
    assert!((p[0].as_f64().unwrap() + 30.0).abs() < 0.5, "{p:?}");
    let d = v["braking_distance_m"].as_f64().unwrap();
    assert!(d > 26.2 && d < 36.0, "{d} m");

    let missing = hempster(&[
        "sim",
        "--car",
        "blueprints/Hatch.xml",
        "--track",
        "atlantis",
        "--scenario",
        "idle",
    ]);
    assert_eq!(missing.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no track `atlantis`"));
}

#[test]
fn check_accepts_the_shipped_tracks() {
    let out = hempster(&[
        "check",
        "assets/tracks/ring.glb",
        "assets/tracks/proving_ground.glb",
        "assets/tracks/long_road.glb",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn sim_lap_drives_the_ring_and_reports_its_laps() {
    let out = sim_json(&[
        "--car",
        "blueprints/Hatch.xml",
        "--scenario",
        "lap",
        "--track",
        "ring",
        "--laps",
        "1",
    ]);
    assert_eq!(out["laps"], 1, "{out}");
    let lap = out["lap_times_s"][0].as_f64().unwrap();
    // The hatch's standing lap of the 3705 m ring: about 106 s, i.e. 126 km/h on average.
    assert!((90.0..130.0).contains(&lap), "{out}");
    assert_eq!(out["best_lap_s"], out["lap_times_s"][0]);
    assert_eq!(out["off_track_s"], 0.0, "{out}");
}

#[test]
fn sim_race_prints_the_results_in_finishing_order() {
    let out = sim_json(&[
        "--car",
        "blueprints/CarAssembly1.xml",
        "--car",
        "blueprints/Hatch.xml",
        "--scenario",
        "race",
        "--track",
        "ring",
        "--cars",
        "3",
        "--laps",
        "1",
    ]);
    assert_eq!(out["over"], true, "{out}");
    let results = out["results"].as_array().unwrap();
    let blueprints: Vec<&str> = results
        .iter()
        .map(|r| r["blueprint"].as_str().unwrap())
        .collect();
    // Grid: 917, hatch, 917. Both 917s beat the hatch.
    assert_eq!(
        blueprints,
        ["CarAssembly1", "CarAssembly1", "Hatch"],
        "{out}"
    );
    let totals: Vec<f64> = results
        .iter()
        .map(|r| r["total_s"].as_f64().unwrap())
        .collect();
    assert!(totals.windows(2).all(|w| w[0] < w[1]), "{totals:?}");
    assert!(out["state_digest"].as_str().unwrap().len() == 16, "{out}");
}

#[test]
fn sim_race_and_lap_refuse_what_they_cannot_run() {
    let run = |args: &[&str]| {
        let out = hempster(&[&["sim", "--car", "blueprints/Hatch.xml"][..], args].concat());
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert!(run(&["--scenario", "lap"]).contains("needs a track"));
    assert!(run(&["--scenario", "race"]).contains("needs --track"));
    // The proving ground has 16 grid slots.
    let err = run(&[
        "--scenario",
        "race",
        "--track",
        "proving_ground",
        "--cars",
        "17",
    ]);
    assert!(err.contains("17 cars for 16 grid slots"), "{err}");
    let err = run(&["--car", "blueprints/Hatch.xml", "--scenario", "accel"]);
    assert!(err.contains("only the race scenario"), "{err}");
}

#[test]
fn a_race_recorded_by_sim_verifies_describes_itself_and_gives_telemetry() {
    let file = scratch("race.hrp");
    let f = file.to_str().unwrap();
    let report = sim_json(&[
        "--car",
        "blueprints/CarAssembly1.xml",
        "--car",
        "blueprints/Hatch.xml",
        "--scenario",
        "race",
        "--track",
        "ring",
        "--cars",
        "4",
        "--ticks",
        "1500",
        "--record",
        f,
    ]);
    let info = hempster_ok(&["replay", "info", f]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["track"], "ring");
    assert_eq!(info["ticks"], 1500);
    assert_eq!(info["duration_s"], 12.5);
    assert_eq!(info["cars"].as_array().unwrap().len(), 4);
    assert_eq!(info["cars"][1]["blueprint"], "hatch");
    assert_eq!(info["bytes"], std::fs::metadata(&file).unwrap().len());
    // The end's digest is the race's.
    assert_eq!(info["end_digest"], report["state_digest"]);

    let verify = hempster_ok(&["replay", "verify", f]);
    let said = String::from_utf8_lossy(&verify.stdout);
    assert!(said.contains("verified: 1500 ticks (12.5 s)"), "{said}");

    // A row a tick for the car second on the grid, from the first tick to the last.
    let csv = scratch("car2.csv");
    hempster_ok(&[
        "replay",
        "csv",
        f,
        "--car",
        "2",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), 1 + 1500);
    assert!(rows[0].starts_with("time_s,x_m,"), "{}", rows[0]);
    assert!(rows[1500].starts_with("12.500000,"), "{}", rows[1500]);
    // The driver's inputs and the lap are columns; one lap alone is the rows of that lap.
    let header: Vec<&str> = rows[0].split(',').collect();
    for column in ["throttle", "brake", "steering", "lap", "lap_distance_m"] {
        assert!(header.contains(&column), "{column}: {}", rows[0]);
    }
    let lap = header.iter().position(|&h| h == "lap").unwrap();
    assert!(rows[1..].iter().all(|r| r.split(',').nth(lap) == Some("1")));
    let csv1 = scratch("car2-lap1.csv");
    hempster_ok(&[
        "replay",
        "csv",
        f,
        "--car",
        "2",
        "--lap",
        "1",
        "--out",
        csv1.to_str().unwrap(),
    ]);
    let lap1 = std::fs::read_to_string(&csv1).unwrap();
    // From the tick after Go (the 3 s countdown's end, tick 360) to the last recorded.
    assert_eq!(lap1.lines().count(), 1 + 1500 - 360);
    let out = hempster(&["replay", "csv", f, "--car", "2", "--lap", "9"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no lap 9 in the race"));
    // The laps begun, as JSON: lap 1 of every car, not completed in 12.5 s.
    let laps = hempster_ok(&["replay", "laps", f]);
    let laps: serde_json::Value = serde_json::from_slice(&laps.stdout).unwrap();
    assert_eq!(laps["cars"].as_array().unwrap().len(), 4);
    assert_eq!(laps["cars"][1]["laps"][0]["lap"], 1);
    assert_eq!(laps["cars"][1]["laps"][0]["complete"], false);
    let out = hempster(&["replay", "csv", f, "--car", "5"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no car 5 on the grid (it has 1 to 4)"));

    // Edited (a keyframe's digest) and cut short: refused, exit 1, saying where and why.
    let bytes = std::fs::read(&file).unwrap();
    let mut replay = sim_core::replay::Replay::decode(&bytes).unwrap();
    replay.keyframes[2].digest ^= 1;
    let tick = replay.keyframes[2].tick;
    let edited = scratch("edited.hrp");
    std::fs::write(&edited, replay.encode()).unwrap();
    let out = hempster(&["replay", "verify", edited.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "first differs at tick {tick} (tick {} still matched)",
            tick - 600
        )),
        "{err}"
    );
    let cut = scratch("cut.hrp");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = hempster(&["replay", "verify", cut.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the replay is cut short"), "{err}");
}

#[test]
fn experiment_run_prints_each_event_s_measures_and_its_recording_verifies_to_the_same() {
    let hrp = scratch("car_following.hrp");
    let out = hempster_ok(&[
        "experiment",
        "run",
        "car_following",
        "--driver",
        "autopilot",
        "--reaction-ms",
        "500",
        "--json",
        "--record",
        hrp.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["condition"], "baseline");
    let events = v["events"].as_array().unwrap();
    assert_eq!(events.len(), 3, "{v}");
    for e in events {
        // 60 ticks late, plus the tick the brake lights take to be seen.
        let brt = e["brake_reaction_time_s"].as_f64().unwrap();
        assert!((brt - 61.0 / 120.0).abs() < 1e-9, "{e}");
        assert_eq!(e["collision"], false);
        assert!(e["min_ttc_s"].as_f64().unwrap() > 1.0, "{e}");
    }
    let run = &v["run"];
    assert_eq!(run["collisions"], 0);
    assert!(
        (run["duration_s"].as_f64().unwrap() - 240.0).abs() < 0.01,
        "{run}"
    );
    for key in ["sdlp_m", "mean_headway_s", "min_tlc_s", "mean_speed_kmh"] {
        assert!(run[key].is_number(), "{key}: {run}");
    }
    // The recording raced again under the experiment: the same measures, to the digit.
    let out = hempster_ok(&["experiment", "verify", hrp.to_str().unwrap(), "--json"]);
    let again: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(again["run"], v["run"]);
    assert_eq!(again["events"], v["events"]);
    assert_eq!(again["participant"], "autopilot");
    // It is a replay like any other, that says what it is a run of.
    let out = hempster_ok(&["replay", "info", hrp.to_str().unwrap()]);
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["study"]["experiment"], "car_following");
    assert_eq!(
        info["markers"].as_array().unwrap().len(),
        3,
        "the events on its timeline"
    );
    // An edited recording is refused.
    let mut bytes = std::fs::read(&hrp).unwrap();
    let mut replay = sim_core::replay::Replay::decode(&bytes).unwrap();
    replay.study.as_mut().unwrap().condition = "delayed".into();
    bytes = replay.encode();
    std::fs::write(&hrp, bytes).unwrap();
    let out = hempster(&["experiment", "verify", hrp.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("differ"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn an_experiment_with_an_error_is_refused_with_its_line_and_field() {
    let dir = scratch("experiments");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "track = \"long_road\"\n[[events]]\nname = \"e\"\nwhen = { kind = \"time\", s = 5 }\ndo = { kind = \"lead_brakes\", decel_m_s2 = \"hard\" }\n",
    )
    .unwrap();
    let out = hempster(&["check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:5:"), "{err}");
    assert!(err.contains("invalid type"), "{err}");
    // The list says why it is refused; running it says the same; an unknown name lists
    // the ones there are.
    let dir_arg = dir.to_str().unwrap();
    let out = hempster_ok(&["experiment", "list", "--experiments", dir_arg]);
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(
        listed.starts_with("bad: refused: ") && listed.contains("bad.toml:5:"),
        "{listed}"
    );
    let out = hempster(&["experiment", "run", "bad", "--experiments", dir_arg]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.toml:5:"));
    let out = hempster(&["experiment", "run", "nothing", "--experiments", dir_arg]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no experiment `nothing`") && err.contains("there are: bad"),
        "{err}"
    );
    // The shipped ones pass the check.
    hempster_ok(&[
        "check",
        "experiments/car_following.toml",
        "experiments/lane_keeping.toml",
    ]);
}
