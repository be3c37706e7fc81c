//! `cargo xtask bench`: the criterion tick benchmark, the cost of a tick natively and in
//! WASM side by side (the design's target: WASM within 2x native, with the same digest), and
//! the cost of a race tick on the ring (autopilots, race rules and collisions included), and
//! replays (their size a car-minute, and how fast a replay is raced again to verify it), and
//! the server's room tick with its snapshots, and the server under load through real
//! sockets (one room of 16 clients, many rooms at once), and the browser client's frame
//! times in Chromium on SwiftShader (WebGPU and WebGL2, scenery and shadows on and off), and last the
//! soak test ([`soak`]: 8 rooms of 16 bots for 10 minutes, the server's memory and tick
//! times watched).
//!
//! `cargo xtask bench soak [--minutes N]` runs only the soak; `--minutes` sets its length
//! in the whole bench too.

mod soak;

use crate::{Workspace, capture, cargo_step, step, wasm};
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::ffi::OsStr;

/// Fleet sizes for the native-vs-WASM table; both timing programs get them as arguments.
const FLEET_SIZES: [&str; 3] = ["1", "8", "64"];

/// Race sizes for the race tick table.
const RACE_SIZES: [&str; 2] = ["16", "64"];

/// What `race_timing` prints per race size.
#[derive(Deserialize)]
struct RaceTiming {
    cars: u32,
    median_us_per_tick: f64,
    p99_us_per_tick: f64,
    us_per_car_tick: f64,
    /// The same ticks' physics alone: a bare world on the ring given the race's inputs.
    world_median_us_per_tick: f64,
    world_p99_us_per_tick: f64,
    /// Whether the bare world ended in the race's state (false once a rule reset a car).
    same_state: bool,
    /// The rules' resets in the race: the bare world goes its own way from the first.
    resets: u32,
}

/// Race sizes for the replay table.
const REPLAY_SIZES: [&str; 2] = ["1", "16"];

/// What `replay_timing` prints per race.
#[derive(Deserialize)]
struct ReplayTiming {
    cars: u32,
    drivers: String,
    race_s: f64,
    bytes: u64,
    input_bytes: u64,
    bytes_per_car_minute: f64,
    verify_s: f64,
    times_real_time: f64,
}

/// Room sizes for the server table.
const ROOM_SIZES: [&str; 4] = ["1", "8", "16", "64"];

/// What `room_timing` prints per room size.
#[derive(Deserialize)]
struct RoomTiming {
    cars: u32,
    p50_us: f64,
    p99_us: f64,
    snapshot_bytes: f64,
    bytes_per_car: f64,
    kbit_per_s_per_client: f64,
}

/// What `socket_load` prints per test.
#[derive(Deserialize)]
struct SocketLoad {
    test: String,
    rooms: u32,
    cars_per_room: u32,
    p50_us: f64,
    p99_us: f64,
    kbit_per_s_down_per_client: f64,
    snapshot_bytes: f64,
    deltas: f64,
}

/// What `tick_timing` and `bench.mjs` print per fleet size.
#[derive(Deserialize)]
struct Timing {
    cars: u32,
    median_us_per_tick: f64,
    us_per_car_tick: f64,
    digest: String,
}

const USAGE: &str = "usage: cargo xtask bench [soak] [--minutes N]
  soak         only the soak test: 8 rooms of 16 bots, the server's memory and tick times
  --minutes N  the soak's length (default 10)";

pub fn run(ws: &Workspace) -> Result<()> {
    let mut only_soak = false;
    let mut minutes = soak::DEFAULT_MINUTES;
    let mut args = std::env::args().skip(2);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "soak" => only_soak = true,
            "--minutes" => {
                let value = args
                    .next()
                    .with_context(|| format!("--minutes N\n{USAGE}"))?;
                minutes = value
                    .parse()
                    .with_context(|| format!("--minutes {value}: not a number\n{USAGE}"))?;
            }
            other => bail!("unknown argument `{other}`\n{USAGE}"),
        }
    }
    if only_soak {
        return soak::run(ws, minutes);
    }
    step("toolchain", || wasm::ensure_tools(ws))?;
    cargo_step(ws, &["bench", "-p", "sim-core", "--bench", "tick"])?;

    let mut native = BTreeMap::new();
    let mut example = vec![
        "run",
        "--release",
        "-p",
        "sim-core",
        "--example",
        "tick_timing",
        "--",
    ];
    example.extend(FLEET_SIZES);
    step(&format!("cargo {}", example.join(" ")), || {
        native = timings("tick_timing", &capture(&mut ws.cargo(&example))?)?;
        Ok(())
    })?;

    let package = wasm::build_node_package(ws)?;
    let mut wasm = BTreeMap::new();
    step(
        &format!(
            "node --no-liftoff tests/wasm/bench.mjs {}",
            FLEET_SIZES.join(" ")
        ),
        || {
            // V8 first runs WASM through its baseline compiler and optimizes hot code later;
            // a game loop lives in the optimized tier, so measure that one from the start.
            let script = ws.root.join("tests/wasm/bench.mjs");
            let args = [
                OsStr::new("--no-liftoff"),
                script.as_os_str(),
                package.as_os_str(),
            ];
            let mut node = ws.command("node", args);
            wasm = timings("bench.mjs", &capture(node.args(FLEET_SIZES))?)?;
            Ok(())
        },
    )?;

    println!("\nsimulation tick, median of 15 samples of 120 ticks (release builds)");
    println!(
        "{:>5} {:>15} {:>13} {:>19} {:>17} {:>12}  digest",
        "cars",
        "native µs/tick",
        "wasm µs/tick",
        "native µs/car/tick",
        "wasm µs/car/tick",
        "wasm/native"
    );
    for (cars, n) in &native {
        let Some(w) = wasm.get(cars) else {
            bail!("bench.mjs did not time {cars} cars");
        };
        println!(
            "{cars:>5} {:>15.2} {:>13.2} {:>19.3} {:>17.3} {:>11.2}x  {}",
            n.median_us_per_tick,
            w.median_us_per_tick,
            n.us_per_car_tick,
            w.us_per_car_tick,
            w.median_us_per_tick / n.median_us_per_tick,
            if n.digest == w.digest {
                "same"
            } else {
                "DIFFERS"
            }
        );
    }

    let mut race = vec![
        "run",
        "--release",
        "-p",
        "sim-core",
        "--example",
        "race_timing",
        "--",
    ];
    race.extend(RACE_SIZES);
    let mut printed = String::new();
    step(&format!("cargo {}", race.join(" ")), || {
        printed = capture(&mut ws.cargo(&race))?;
        Ok(())
    })?;
    println!(
        "\nrace tick on the ring, 30 s of racing after the start (native release build), and \
         the same ticks' physics alone (a bare world on the ring given the race's inputs)"
    );
    println!(
        "{:>5} {:>17} {:>14} {:>19} {:>18} {:>15} {:>11} {:>11}",
        "cars",
        "median µs/tick",
        "p99 µs/tick",
        "median µs/car/tick",
        "physics median µs",
        "physics p99 µs",
        "race/phys",
        "same state"
    );
    for line in printed.lines().filter(|l| !l.trim().is_empty()) {
        let t: RaceTiming =
            serde_json::from_str(line).with_context(|| format!("race_timing printed {line:?}"))?;
        println!(
            "{:>5} {:>17.2} {:>14.2} {:>19.3} {:>18.2} {:>15.2} {:>10.2}x {:>11}{}",
            t.cars,
            t.median_us_per_tick,
            t.p99_us_per_tick,
            t.us_per_car_tick,
            t.world_median_us_per_tick,
            t.world_p99_us_per_tick,
            t.median_us_per_tick / t.world_median_us_per_tick,
            if t.same_state { "yes" } else { "no" },
            if t.resets > 0 {
                format!(" (the race reset cars {} times)", t.resets)
            } else {
                String::new()
            }
        );
    }

    replays(ws)?;

    let mut room = vec![
        "run",
        "--release",
        "-p",
        "hempster",
        "--example",
        "room_timing",
        "--",
    ];
    room.extend(ROOM_SIZES);
    let mut printed = String::new();
    step(&format!("cargo {}", room.join(" ")), || {
        printed = capture(&mut ws.cargo(&room))?;
        Ok(())
    })?;
    println!(
        "\nserver room tick: physics, rules and a snapshot delta-coded and framed for every \
         client every other tick (targets: 64 cars p99 <= 2000 us; 16 cars <= 64 kbit/s down \
         per client, 6 bytes a car)"
    );
    println!(
        "{:>5} {:>9} {:>9} {:>15} {:>13} {:>22}",
        "cars", "p50 µs", "p99 µs", "snapshot bytes", "bytes a car", "kbit/s down per client"
    );
    for line in printed.lines().filter(|l| !l.trim().is_empty()) {
        let t: RoomTiming =
            serde_json::from_str(line).with_context(|| format!("room_timing printed {line:?}"))?;
        println!(
            "{:>5} {:>9.1} {:>9.1} {:>15.1} {:>13.2} {:>22.1}",
            t.cars, t.p50_us, t.p99_us, t.snapshot_bytes, t.bytes_per_car, t.kbit_per_s_per_client
        );
    }

    let load = [
        "run",
        "--release",
        "-p",
        "hempster",
        "--example",
        "socket_load",
    ];
    let mut printed = String::new();
    step(&format!("cargo {}", load.join(" ")), || {
        printed = capture(&mut ws.cargo(load))?;
        Ok(())
    })?;
    println!(
        "\nthrough real sockets on loopback (clients decode and acknowledge every snapshot; one \
         room: 15 bot clients driving, in a process of their own; many rooms: a host client each, server autopilots)"
    );
    println!(
        "{:>18} {:>6} {:>5} {:>9} {:>9} {:>15} {:>8} {:>22}",
        "test",
        "rooms",
        "cars",
        "p50 µs",
        "p99 µs",
        "snapshot bytes",
        "deltas",
        "kbit/s down per client"
    );
    for line in printed.lines().filter(|l| !l.trim().is_empty()) {
        let t: SocketLoad =
            serde_json::from_str(line).with_context(|| format!("socket_load printed {line:?}"))?;
        println!(
            "{:>18} {:>6} {:>5} {:>9.1} {:>9.1} {:>15.1} {:>7.1}% {:>22.1}",
            t.test,
            t.rooms,
            t.cars_per_room,
            t.p50_us,
            t.p99_us,
            t.snapshot_bytes,
            t.deltas * 100.0,
            t.kbit_per_s_down_per_client
        );
    }
    frames(ws)?;
    soak::run(ws, minutes)
}

/// The replay table: size per car-minute and re-simulation speed.
fn replays(ws: &Workspace) -> Result<()> {
    let mut args = vec![
        "run",
        "--release",
        "-p",
        "sim-core",
        "--example",
        "replay_timing",
        "--",
    ];
    args.extend(REPLAY_SIZES);
    let mut printed = String::new();
    step(&format!("cargo {}", args.join(" ")), || {
        printed = capture(&mut ws.cargo(&args))?;
        Ok(())
    })?;
    println!(
        "\nreplays of one lap of the ring (native release build): size (target <= 20 KB a \
         car-minute, goal 8 KB; people: a new input every tick from each car's own driver, \
         the worst case) and verification, racing the file again with every keyframe checked, \
         as a multiple of real time"
    );
    println!(
        "{:>5} {:>11} {:>8} {:>9} {:>12} {:>18} {:>10} {:>16}",
        "cars",
        "drivers",
        "race s",
        "bytes",
        "input bytes",
        "bytes a car-min",
        "verify s",
        "x real time"
    );
    for line in printed.lines().filter(|l| !l.trim().is_empty()) {
        let t: ReplayTiming = serde_json::from_str(line)
            .with_context(|| format!("replay_timing printed {line:?}"))?;
        println!(
            "{:>5} {:>11} {:>8.1} {:>9} {:>12} {:>18.0} {:>10.2} {:>15.1}x",
            t.cars,
            t.drivers,
            t.race_s,
            t.bytes,
            t.input_bytes,
            t.bytes_per_car_minute,
            t.verify_s,
            t.times_real_time
        );
    }
    Ok(())
}

fn timings(program: &str, printed: &str) -> Result<BTreeMap<u32, Timing>> {
    printed
        .lines()
        .filter(|line| !line.trim().is_empty())
        .map(|line| {
            let timing: Timing = serde_json::from_str(line)
                .with_context(|| format!("{program} printed {line:?}"))?;
            Ok((timing.cars, timing))
        })
        .collect()
}

/// What `tests/e2e/frames.mjs` prints per case.
#[derive(Deserialize)]
struct Frames {
    gpu: String,
    width: u32,
    height: u32,
    scenery: bool,
    shadows: bool,
    median_ms: f64,
    p90_ms: f64,
    first_frame_ms: f64,
}

/// Frame times of the local game in Chromium on SwiftShader (relative figures only).
fn frames(ws: &Workspace) -> Result<()> {
    let chromium = crate::test::browser_tools(ws)?;
    let web = wasm::build_web(ws)?;
    cargo_step(ws, &["build", "-p", "hempster"])?;
    let mut printed = String::new();
    step("node tests/e2e/frames.mjs", || {
        let script = ws.root.join("tests/e2e/frames.mjs");
        printed = capture(
            ws.command("node", [script.as_os_str()])
                .env("HEMPSTER_BIN", ws.target_dir.join("debug/hempster"))
                .env("HEMPSTER_WEB", &web)
                .env("CHROMIUM", &chromium),
        )?;
        Ok(())
    })?;
    println!(
        "\nlocal game frames in Chromium on SwiftShader (the CPU as the GPU: ratios only; \
         frame gaps are whole vsyncs of 16.7 ms; ring, 6 cars, standing)"
    );
    println!(
        "{:>7} {:>9} {:>8} {:>8} {:>10} {:>8} {:>15}",
        "gpu", "size", "scenery", "shadows", "median ms", "p90 ms", "first frame ms"
    );
    for line in printed.lines().filter(|l| l.starts_with('{')) {
        let f: Frames =
            serde_json::from_str(line).with_context(|| format!("frames.mjs printed {line:?}"))?;
        println!(
            "{:>7} {:>9} {:>8} {:>8} {:>10.1} {:>8.1} {:>15.0}",
            f.gpu,
            format!("{}x{}", f.width, f.height),
            if f.scenery { "on" } else { "off" },
            if f.shadows { "on" } else { "off" },
            f.median_ms,
            f.p90_ms,
            f.first_frame_ms
        );
    }
    Ok(())
}
