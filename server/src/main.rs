//! `hempster`: the Hempster command line: the multiplayer server (`serve`), validation of
//! blueprints and tracks (`check`), headless scenarios and races (`sim`) and replays
//! (`replay`).

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use glam::DVec3;
use hempster::catalog::Catalog;
use sim_core::blueprint::{FsSource, Severity, check_file, load_assembly};
use sim_core::replay::Replay;
use sim_core::scenario::{self, Config, Scenario, parse_script};
use sim_core::telemetry::Telemetry;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hempster",
    version,
    about = "Hempster: a multiplayer car simulator"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate blueprints, tracks and experiments: exit 0 when all are fine, 1 listing
    /// every error.
    Check {
        /// Blueprint XML files (assemblies, cars, wheels), tracks (.glb) and experiments
        /// (.toml); with `--model`, the one assembly the model is drawn for.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// A car model (.glb) to check against the assembly: its body and wheel nodes, each
        /// wheel's place on its suspension and its size, and its scale.
        #[arg(long, value_name = "CAR.glb")]
        model: Option<PathBuf>,
    },
    /// Run a headless scenario on flat ground or a track, or a whole race.
    Sim(SimArgs),
    /// Start the multiplayer server.
    Serve(ServeArgs),
    /// Join a room with autopilot clients (load tests, demos); prints their traffic as JSON.
    Bot(BotArgs),
    /// Check, describe or take telemetry from a recorded race (.hrp).
    #[command(subcommand)]
    Replay(ReplayCommand),
    /// List experiments, or run one headless with a stand-in participant.
    #[command(subcommand)]
    Experiment(ExperimentCommand),
}

#[derive(Subcommand)]
enum ExperimentCommand {
    /// Every experiment in the folder, its conditions, or why it is refused.
    List {
        #[command(flatten)]
        place: ExperimentsArg,
    },
    /// Run an experiment headless with an autopilot standing in for the participant, to
    /// check its script and its measures before a study; prints the measures per run and
    /// per event (named as in the results CSV).
    Run {
        /// The experiment's name: its file in the experiments folder without `.toml`.
        name: String,
        /// Who drives: `autopilot` (the stand-in; the only driver a headless run has).
        #[arg(long, default_value = "autopilot")]
        driver: String,
        /// The condition (default: the first in the file).
        #[arg(long)]
        condition: Option<String>,
        /// How late the stand-in sees what the other cars do, ms.
        #[arg(long, default_value_t = 700, value_parser = clap::value_parser!(u32).range(0..=5000))]
        reaction_ms: u32,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Record the run to this replay file (.hrp), a study's run as the browser's are.
        #[arg(long)]
        record: Option<PathBuf>,
        #[command(flatten)]
        place: ExperimentsArg,
    },
    /// Race a recorded run (.hrp) again under the experiment it names, checking that it is a
    /// faithful run of it (the scene, every event where its trigger puts it, every state
    /// digest), and print its measures as `run` does.
    Verify {
        file: PathBuf,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        place: ExperimentsArg,
    },
}

#[derive(clap::Args)]
struct ExperimentsArg {
    /// The experiments folder.
    #[arg(long, default_value = "experiments")]
    experiments: PathBuf,
    /// Folder with the tracks (default: assets/tracks when there is one, else the
    /// binary's).
    #[arg(long)]
    tracks: Option<PathBuf>,
}

#[derive(Subcommand)]
enum ReplayCommand {
    /// Race the replay again from its inputs and check every keyframe's digest and the
    /// results: exit 0 only when all match, else 1 naming the first tick that differs.
    Verify {
        file: PathBuf,
        #[command(flatten)]
        tracks: TracksArg,
    },
    /// Print a JSON summary: track, cars, laps, duration, size and results.
    Info { file: PathBuf },
    /// Race the replay again and print every car's laps as JSON: lap and sector times, top
    /// speed, each corner's slowest point and the largest accelerations (as
    /// `/api/replays/ID/laps`).
    Laps {
        file: PathBuf,
        #[command(flatten)]
        tracks: TracksArg,
    },
    /// Write one car's per-tick telemetry, from racing the replay again (the columns of
    /// `sim --csv`: with the driver's inputs and the lap and its distance).
    Csv {
        file: PathBuf,
        /// The car's place on the grid, 1 for the first.
        #[arg(long)]
        car: usize,
        /// Only this lap (1 for the first): from its first tick to the tick it completes.
        #[arg(long)]
        lap: Option<u32>,
        /// Write to this file instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        tracks: TracksArg,
    },
}

#[derive(clap::Args)]
struct TracksArg {
    /// The track the replay was raced on, when it is not found by its name (as `sim
    /// --track` finds one: a file, assets/tracks/NAME.glb, or a built-in track).
    #[arg(long)]
    track: Option<PathBuf>,
}

impl hempster::replays::Tracks for TracksArg {
    fn find(&self, name: &str) -> Result<(std::sync::Arc<sim_core::track::Track>, u64), String> {
        let given = self
            .track
            .as_ref()
            .map(|p| p.to_string_lossy().into_owned());
        let (track, digest) =
            load_track(given.as_deref().unwrap_or(name)).map_err(|e| format!("{e:#}"))?;
        Ok((std::sync::Arc::new(track), digest))
    }
}

#[derive(clap::Args)]
#[command(after_help = "Examples:
  hempster bot --room K7M2Q --count 8            8 bots join room K7M2Q and wait for its host
  hempster bot --room new --count 16 --laps 1    16 bots in a room of their own: prints
                                                 `room CODE`, then races as soon as all are in

At the end it prints one JSON object: room, bots, seconds, snapshots, inputs_sent, finished
(bots whose car took the flag) and kbit_per_s_down_per_bot.")]
struct BotArgs {
    /// The server's WebSocket.
    #[arg(long, default_value = "ws://127.0.0.1:8080/ws")]
    url: String,
    /// Room code to join, or `new`: the first bot creates a room (--track, --laps, for
    /// --count players) and hosts it, prints `room CODE` as soon as it has the code, and
    /// starts the race once every bot has joined and is ready.
    #[arg(long)]
    room: String,
    /// Bots to start (at most 64 with `--room new`: a room's player limit).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    count: u32,
    /// Stop after this many seconds (default: when the race's results arrive).
    #[arg(long)]
    seconds: Option<f64>,
    /// Built-in car to drive.
    #[arg(long, default_value = "p917")]
    car: String,
    /// Folder with the room's track (the bots steer along its drive line).
    #[arg(long, default_value = "assets/tracks")]
    tracks: PathBuf,
    /// With `--room new`: the track the room races on.
    #[arg(long, default_value = "ring")]
    track: String,
    /// With `--room new`: laps of the race.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(1..=50))]
    laps: u8,
}

#[derive(clap::Args)]
struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "0.0.0.0")]
    bind: std::net::IpAddr,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Folder of the tracks (.glb) the server offers (default: assets/tracks when there,
    /// else the shipped tracks compiled into the binary).
    #[arg(long)]
    tracks: Option<PathBuf>,
    /// Folder of the experiments offered (`*.toml`, see docs/experiments.md).
    #[arg(long, default_value = "experiments")]
    experiments: PathBuf,
    /// Folder of the results database (`hempster.sqlite`) and of every race's replay
    /// (`replays/`), created if missing.
    #[arg(long, default_value = "hempster-data")]
    data_dir: PathBuf,
    /// Most replays kept; past it the oldest are removed.
    #[arg(long, default_value_t = hempster::replays::Retention::default().max_count)]
    max_replays: usize,
    /// Most megabytes of replays kept; past it the oldest are removed.
    #[arg(long, default_value_t = hempster::replays::Retention::default().max_bytes >> 20)]
    max_replay_mb: u64,
    /// Most rooms open at once.
    #[arg(long, default_value_t = 32)]
    max_rooms: usize,
    /// Most players in one room.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u8).range(1..=64))]
    max_players: u8,
    /// Most rooms one player may have open at once.
    #[arg(long, default_value_t = 2)]
    max_rooms_per_client: usize,
    /// Most rooms the players of one IP address may have open at once.
    #[arg(long, default_value_t = 4)]
    max_rooms_per_address: usize,
    /// Most spectators in one room.
    #[arg(long, default_value_t = 16)]
    max_spectators: usize,
    /// Most TCP connections open at once (HTTP and WebSocket); past it, 503.
    #[arg(long, default_value_t = 1024)]
    max_connections: usize,
    /// Most TCP connections open at once from one IP address.
    #[arg(long, default_value_t = 256)]
    max_connections_per_address: usize,
    /// Hellos (new WebSocket sessions) one address may open a second, after a burst of
    /// four times as many.
    #[arg(long, default_value_t = 16.0)]
    hellos_per_second: f64,
    /// Seconds a request's headers may take to arrive.
    #[arg(long, default_value_t = 10)]
    header_timeout: u64,
    /// Seconds without a byte from a client before its connection is closed.
    #[arg(long, default_value_t = 60)]
    idle_timeout: u64,
    /// The name other servers and the browsers' server lists show (default: host:port).
    #[arg(long)]
    name: Option<String>,
    /// Folder of the web client's build, for files the binary does not embed (release
    /// binaries from `cargo xtask dist` embed it; `cargo xtask web` builds this one).
    #[arg(long, default_value = "target/web")]
    web: PathBuf,
    /// Do not announce this server on the LAN nor listen for others (mDNS).
    #[arg(long)]
    no_mdns: bool,
    /// Room clocks run this many times faster than real time (tests and demos race a lap in
    /// seconds).
    #[arg(long, default_value_t = 1.0, hide = true)]
    time_scale: f64,
    /// UDP port for mDNS: 5353 on a real network; others keep a test network apart.
    #[arg(long, default_value_t = hempster::discovery::MDNS_PORT)]
    mdns_port: u16,
}

#[derive(clap::Args)]
struct SimArgs {
    /// Car assembly blueprint, e.g. blueprints/CarAssembly1.xml. A race may name several;
    /// they take the grid slots in turn.
    #[arg(long, required = true)]
    car: Vec<PathBuf>,
    /// idle, accel, brake, coast, skidpad, step-steer, lap or race (both need --track), or
    /// script:FILE.
    #[arg(long)]
    scenario: String,
    /// Ticks to run at 120 Hz (default: the scenario's own).
    #[arg(long)]
    ticks: Option<u32>,
    /// Initial speed for brake, coast and step-steer, km/h.
    #[arg(long, default_value_t = 100.0)]
    speed: f32,
    /// Skidpad radius, m.
    #[arg(long, default_value_t = 40.0)]
    radius: f32,
    /// Run on a track (a name from assets/tracks, e.g. ring, or a .glb file) from
    /// startpos00 instead of on flat ground.
    #[arg(long)]
    track: Option<String>,
    /// Cars in a race (at most the track's grid slots).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=64))]
    cars: u32,
    /// Laps for the lap and race scenarios.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    laps: u32,
    /// Move the whole scenario, ground included, to X,Y,Z metres.
    #[arg(long, value_parser = parse_offset, allow_hyphen_values = true)]
    offset: Option<DVec3>,
    /// The car's driver aids, a comma list of `abs`, `traction` and `automatic` (or
    /// `none`); those left out are off. Without it: the blueprint's gearbox, no others.
    #[arg(long, value_parser = parse_aids)]
    aids: Option<sim_core::aids::Aids>,
    /// Write per-tick telemetry to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Record the race (the race scenario) to this replay file (.hrp).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

fn parse_aids(s: &str) -> Result<sim_core::aids::Aids, String> {
    let mut aids = sim_core::aids::Aids {
        abs: false,
        traction: false,
        automatic: false,
    };
    for part in s.split(',').map(str::trim) {
        match part {
            "abs" => aids.abs = true,
            "traction" => aids.traction = true,
            "automatic" => aids.automatic = true,
            "none" => {}
            other => {
                return Err(format!(
                    "unknown aid `{other}` (abs, traction, automatic or none)"
                ));
            }
        }
    }
    Ok(aids)
}

/// Largest `--offset` coordinate accepted, m.
const MAX_OFFSET: f64 = 1.0e9;

fn parse_offset(s: &str) -> Result<DVec3, String> {
    let parts: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{p}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match parts[..] {
        // Within ±1e9 m the cell index (metres / 1024) fits an i32 with room to spare.
        [x, y, z] if parts.iter().all(|v| v.is_finite() && v.abs() <= MAX_OFFSET) => {
            Ok(DVec3::new(x, y, z))
        }
        [_, _, _] => Err(format!(
            "each coordinate must be finite and within ±{MAX_OFFSET:e} m"
        )),
        _ => Err("expected X,Y,Z".into()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Check { files, model: None } => check(&files),
        Command::Check {
            files,
            model: Some(model),
        } => check_model(&model, &files),
        Command::Sim(args) => sim(args).map(|()| true),
        Command::Serve(args) => serve(args).map(|()| true),
        Command::Bot(args) => bots(args).map(|()| true),
        Command::Replay(command) => replay(command),
        Command::Experiment(command) => experiment(command),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The tracks in `folder`, else in `assets/tracks` when there is one, else the binary's.
fn catalog(folder: Option<PathBuf>) -> Result<Catalog> {
    let folder = folder.or_else(|| Some(PathBuf::from("assets/tracks")).filter(|d| d.is_dir()));
    let catalog = match &folder {
        Some(dir) => Catalog::load(dir),
        None => Catalog::builtin(),
    };
    if catalog.tracks.is_empty() {
        bail!(
            "no raceable track in {}",
            folder.map_or("the binary".into(), |d| d.display().to_string())
        );
    }
    Ok(catalog)
}

fn serve(args: ServeArgs) -> Result<()> {
    let catalog = catalog(args.tracks.clone())?;
    if !(args.hellos_per_second.is_finite() && args.hellos_per_second > 0.0) {
        bail!("--hellos-per-second must be a positive number");
    }
    let limits = hempster::Limits {
        max_rooms: args.max_rooms,
        max_players: args.max_players,
        time_scale: args.time_scale.clamp(0.01, 100.0),
        rooms_per_client: args.max_rooms_per_client,
        rooms_per_address: args.max_rooms_per_address,
        max_spectators: args.max_spectators,
        max_connections: args.max_connections,
        connections_per_address: args.max_connections_per_address,
        hellos_per_second: args.hellos_per_second,
        header_timeout: std::time::Duration::from_secs(args.header_timeout.max(1)),
        idle_timeout: std::time::Duration::from_secs(args.idle_timeout.max(3)),
    };
    // The results must be writable before the first race, not found lost after it.
    let store = hempster::store::Store::open(&args.data_dir).with_context(|| {
        format!(
            "the results database in {} cannot be opened for writing (is the folder \
             read-only, or the database open in another program?)",
            args.data_dir.display()
        )
    })?;
    let mut state = hempster::AppState::new(catalog, limits, store);
    let retention = hempster::replays::Retention {
        max_count: args.max_replays,
        max_bytes: args.max_replay_mb.saturating_mul(1 << 20),
    };
    state.keep_replays(args.data_dir.join("replays"), retention)?;
    state.web = hempster::web::WebFiles::new(Some(args.web.clone()));
    state.experiments = args.experiments.clone();
    let files = state
        .catalog
        .track_files
        .iter()
        .map(|(name, bytes)| (format!("tracks/{name}.glb"), bytes.clone()))
        .chain(
            state
                .catalog
                .model_files
                .iter()
                .map(|(name, bytes)| (format!("cars/{name}.glb"), bytes.clone())),
        )
        .collect();
    state.gzip.warm(&state.web, files);
    let runtime = tokio::runtime::Runtime::new().context("starting the runtime")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind((args.bind, args.port))
            .await
            .with_context(|| format!("binding {}:{}", args.bind, args.port))?;
        let port = listener.local_addr()?.port();
        println!("Hempster is serving. Open one of:");
        for url in urls(args.bind, port) {
            println!("  {url}");
        }
        println!("{}.", state.web.describe());
        // A server bound to loopback only is not on the LAN: nothing to announce.
        if !args.no_mdns && !args.bind.is_loopback() {
            let name = args
                .name
                .clone()
                .unwrap_or_else(|| format!("{}:{port}", hempster::discovery::host_label()));
            match hempster::discovery::Discovery::start(&name, port, args.mdns_port) {
                Ok(d) => {
                    println!(
                        "Announced on the LAN as \"{name}\" (mDNS); /api/servers lists the others."
                    );
                    state.discovery = Some(std::sync::Arc::new(d));
                }
                Err(e) => eprintln!("warning: no LAN discovery (mDNS): {e}"),
            }
        }
        hempster::listener::serve(listener, state, async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await
        .context("serving")
    })
}

fn bots(args: BotArgs) -> Result<()> {
    let started = std::time::Instant::now();
    let config = hempster::bot::BotConfig {
        url: args.url,
        room: args.room.clone(),
        count: args.count,
        seconds: args.seconds,
        car: args.car,
        tracks: args.tracks,
    };
    let runtime = tokio::runtime::Runtime::new().context("starting the runtime")?;
    let (room, stats) = if args.room == "new" {
        let room = hempster::bot::NewRoom {
            track: args.track,
            laps: args.laps,
        };
        // Scripts read the code while the bots run: out at once, on a line of its own.
        let announce = |code: &str| {
            println!("room {code}");
            let _ = std::io::stdout().flush();
        };
        runtime.block_on(hempster::bot::host(config, room, announce))
    } else {
        runtime
            .block_on(hempster::bot::run(config))
            .map(|stats| (args.room, stats))
    }
    .map_err(anyhow::Error::msg)?;
    let seconds = started.elapsed().as_secs_f64();
    let bytes: u64 = stats.iter().map(|s| s.bytes_received).sum();
    println!(
        "{}",
        serde_json::json!({
            "room": room,
            "bots": stats.len(),
            "seconds": seconds,
            "snapshots": stats.iter().map(|s| s.snapshots).sum::<u64>(),
            "inputs_sent": stats.iter().map(|s| s.inputs_sent).sum::<u64>(),
            "finished": stats.iter().filter(|s| s.finished).count(),
            "kbit_per_s_down_per_bot": bytes as f64 * 8.0 / 1000.0 / seconds / stats.len().max(1) as f64,
        })
    );
    Ok(())
}

/// The URLs a browser can open: loopback, and every address of the machine's up
/// interfaces when it listens on all of them.
fn urls(bind: std::net::IpAddr, port: u16) -> Vec<String> {
    let mut hosts = Vec::new();
    if bind.is_unspecified() {
        hosts.push(std::net::IpAddr::from([127, 0, 0, 1]));
        let mut lan: Vec<std::net::IpAddr> = if_addrs::get_if_addrs()
            .unwrap_or_default()
            .into_iter()
            .map(|i| i.ip())
            // IPv6 link-local addresses need a zone a browser URL cannot carry.
            .filter(|ip| {
                !ip.is_loopback()
                    && (bind.is_ipv6() || ip.is_ipv4())
                    && !matches!(ip, std::net::IpAddr::V6(v6) if v6.is_unicast_link_local())
            })
            .collect();
        lan.sort();
        lan.dedup();
        hosts.extend(lan);
    } else {
        hosts.push(bind);
    }
    hosts
        .into_iter()
        .map(|h| match h {
            std::net::IpAddr::V6(v6) => format!("http://[{v6}]:{port}/"),
            v4 => format!("http://{v4}:{port}/"),
        })
        .collect()
}

/// Prints every diagnostic of every file; true when none is an error.
fn check(files: &[PathBuf]) -> Result<bool> {
    let mut errors = 0;
    for file in files {
        if file
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("glb"))
        {
            errors += check_track(file);
            continue;
        }
        if file
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
        {
            if let Err(e) = hempster::experiments::load_file(file, &catalog(None)?) {
                eprintln!("{e}");
                errors += 1;
            }
            continue;
        }
        let diagnostics = check_file(&FsSource, &file.to_string_lossy());
        errors += diagnostics
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count();
        for d in &diagnostics {
            eprintln!("{d}");
        }
    }
    if errors == 0 {
        println!("{} file(s) ok", files.len());
    } else {
        eprintln!("{errors} error(s)");
    }
    Ok(errors == 0)
}

/// Checks car model `model` against the one assembly in `files`: prints what is wrong,
/// each naming the model's file; true when nothing is.
fn check_model(model: &std::path::Path, files: &[PathBuf]) -> Result<bool> {
    let [blueprint] = files else {
        bail!(
            "--model checks a model against one assembly blueprint; {} files given",
            files.len()
        );
    };
    let shown = model.display().to_string();
    let bytes = std::fs::read(model).with_context(|| format!("reading {shown}"))?;
    let loaded = match load_assembly(&FsSource, &blueprint.to_string_lossy()) {
        Ok(loaded) => loaded,
        Err(diagnostics) => {
            for d in &diagnostics {
                eprintln!("{d}");
            }
            return Ok(false);
        }
    };
    let read = match sim_core::model::read(&shown, &bytes) {
        Ok(read) => read,
        Err(e) => {
            eprintln!("{e}");
            return Ok(false);
        }
    };
    let vehicle = sim_core::vehicle::Vehicle::of_assembly(&loaded.assembly);
    let problems = sim_core::model::check(&read, &vehicle);
    for p in &problems {
        eprintln!("{shown}: error: {p}");
    }
    if problems.is_empty() {
        println!("{shown} fits {}", blueprint.display());
    } else {
        eprintln!("{} error(s)", problems.len());
    }
    Ok(problems.is_empty())
}

/// Prints what is wrong with a track file; returns the number of errors.
fn check_track(file: &std::path::Path) -> usize {
    let name = file.display().to_string();
    let bytes = match std::fs::read(file) {
        Ok(bytes) => bytes,
        Err(e) => {
            eprintln!("{name}: error: cannot read: {e}");
            return 1;
        }
    };
    match sim_core::track::glb::read(&name, &bytes) {
        Err(e) => {
            eprintln!("{e}");
            1
        }
        Ok((track, warnings)) => {
            for w in &warnings {
                eprintln!("warning: {w}");
            }
            let problems = sim_core::track::check::check(&track);
            for p in &problems {
                eprintln!("{name}: error: {p}");
            }
            problems.len()
        }
    }
}

/// A track by file name, by name from `assets/tracks/`, or by name among the tracks built
/// into the binary, and its file's digest; it must pass `check`.
fn load_track(name: &str) -> Result<(sim_core::track::Track, u64)> {
    let candidates = [
        PathBuf::from(name),
        PathBuf::from(format!("assets/tracks/{name}.glb")),
    ];
    let (shown, bytes) = match candidates.iter().find(|p| p.is_file()) {
        Some(path) => {
            let shown = path.display().to_string();
            let bytes = std::fs::read(path).with_context(|| format!("reading {shown}"))?;
            (shown, bytes)
        }
        None => {
            let (_, bytes) = sim_core::track::BUILTIN_TRACKS
                .iter()
                .find(|(n, _)| *n == name)
                .with_context(|| {
                    format!(
                        "no track `{name}` (looked for {} and {}, and among the built-in tracks)",
                        candidates[0].display(),
                        candidates[1].display()
                    )
                })?;
            (name.to_string(), bytes.to_vec())
        }
    };
    let (track, _) = sim_core::track::glb::read(&shown, &bytes).map_err(anyhow::Error::msg)?;
    let problems = sim_core::track::check::check(&track);
    if !problems.is_empty() {
        bail!("{shown} is not raceable:\n  {}", problems.join("\n  "));
    }
    Ok((track, sim_core::track::file_digest(&bytes)))
}

/// Loads a car blueprint, printing its warnings; every error is printed before failing.
fn load_car(file: &std::path::Path) -> Result<sim_core::blueprint::Assembly> {
    let path = file.to_string_lossy().into_owned();
    match load_assembly(&FsSource, &path) {
        Ok(loaded) => {
            for w in &loaded.warnings {
                eprintln!("{w}");
            }
            Ok(loaded.assembly)
        }
        Err(diagnostics) => {
            for d in &diagnostics {
                eprintln!("{d}");
            }
            bail!("cannot load {path}");
        }
    }
}

fn sim(args: SimArgs) -> Result<()> {
    let cars = args
        .car
        .iter()
        .map(|f| load_car(f))
        .collect::<Result<Vec<_>>>()?;
    if args.scenario == "race" {
        if args.aids.is_some() {
            bail!("--aids is for one car's scenario: a race's cars are its autopilots");
        }
        let Some(track) = args.track.as_deref() else {
            bail!("the race scenario needs --track NAME");
        };
        let name = std::path::Path::new(track)
            .file_stem()
            .map_or_else(|| track.to_string(), |s| s.to_string_lossy().into_owned());
        let (track, digest) = load_track(track)?;
        let config = scenario::RaceConfig {
            cars: args.cars,
            laps: args.laps,
            max_ticks: args.ticks.map(u64::from),
        };
        let refs: Vec<_> = cars.iter().collect();
        let mut race =
            scenario::HeadlessRace::new(&refs, &track, &config).map_err(anyhow::Error::msg)?;
        if args.record.is_some() {
            let track = sim_core::replay::TrackRef { name, digest };
            race.record(track, hempster::unix_now());
        }
        while !race.is_over() {
            race.step();
        }
        if let (Some(file), Some(replay)) = (&args.record, race.replay()) {
            hempster::replays::write_atomically(file, &replay.encode())
                .with_context(|| format!("writing {}", file.display()))?;
        }
        println!("{}", race.report());
        return Ok(());
    }
    if args.record.is_some() {
        bail!("--record records a race: use it with --scenario race");
    }
    if cars.len() > 1 {
        bail!("only the race scenario takes more than one --car");
    }
    let assembly = &cars[0];
    let scenario = match args.scenario.strip_prefix("script:") {
        Some(file) => {
            let text = std::fs::read_to_string(file).with_context(|| format!("reading {file}"))?;
            Scenario::Script(parse_script(file, &text).map_err(anyhow::Error::msg)?)
        }
        None => Scenario::from_name(&args.scenario).with_context(|| {
            format!(
                "unknown scenario `{}` (idle, accel, brake, coast, skidpad, step-steer, lap, race, script:FILE)",
                args.scenario
            )
        })?,
    };
    if !(args.speed.is_finite()
        && args.speed >= 0.0
        && args.radius.is_finite()
        && args.radius > 5.0)
    {
        bail!("--speed must be >= 0 and --radius > 5 m");
    }
    let track = args
        .track
        .as_deref()
        .map(load_track)
        .transpose()?
        .map(|(t, _)| t);
    if track.is_some() && args.offset.is_some() {
        bail!("--offset moves the flat ground; a track stays where it was built");
    }
    let config = Config {
        track,
        scenario,
        ticks: args.ticks,
        speed_kmh: args.speed,
        radius: args.radius,
        offset: args.offset.unwrap_or(DVec3::ZERO),
        laps: args.laps,
        aids: args.aids,
    };
    let mut csv = match &args.csv {
        Some(file) => {
            let f = std::fs::File::create(file)
                .with_context(|| format!("creating {}", file.display()))?;
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "{}", Telemetry::csv_header(assembly.wheels.len()))?;
            Some(w)
        }
        None => None,
    };
    let mut io_error = None;
    let report = scenario::run(assembly, &config, |t| {
        if let Some(w) = csv.as_mut()
            && io_error.is_none()
            && let Err(e) = writeln!(w, "{}", t.csv_row())
        {
            io_error = Some(e);
        }
    });
    let report = report.map_err(anyhow::Error::msg)?;
    if let Some(e) = io_error {
        return Err(e).context("writing telemetry");
    }
    if let Some(mut w) = csv {
        w.flush()?;
    }
    if args.json {
        println!("{report}");
    } else {
        for (key, value) in report.as_object().into_iter().flatten() {
            println!("{key:>30}: {value}");
        }
    }
    Ok(())
}

/// Reads a replay file, its errors naming it.
fn read_replay(file: &std::path::Path) -> Result<(Replay, usize)> {
    let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let replay = Replay::decode(&bytes).with_context(|| file.display().to_string())?;
    Ok((replay, bytes.len()))
}

fn replay(command: ReplayCommand) -> Result<bool> {
    match command {
        ReplayCommand::Info { file } => {
            let (replay, bytes) = read_replay(&file)?;
            println!("{}", replay.summary(bytes));
            Ok(true)
        }
        ReplayCommand::Verify { file, tracks } => {
            let (replay, _) = read_replay(&file)?;
            match hempster::replays::verify(&tracks, &replay) {
                Ok(v) => {
                    println!(
                        "{}: verified: {} ticks ({:.1} s) raced again, {} keyframes and the results match",
                        file.display(),
                        v.ticks,
                        sim_core::tick::seconds(v.ticks),
                        v.keyframes
                    );
                    Ok(true)
                }
                Err(e) => {
                    eprintln!("{}: {e}", file.display());
                    Ok(false)
                }
            }
        }
        ReplayCommand::Laps { file, tracks } => {
            let (replay, _) = read_replay(&file)?;
            let mut player = hempster::replays::replayer(&tracks, std::sync::Arc::new(replay))
                .with_context(|| file.display().to_string())?;
            player.keep_checkpoints(false);
            let laps = sim_core::replay::laps_json(&mut player)
                .with_context(|| file.display().to_string())?;
            println!("{laps}");
            Ok(true)
        }
        ReplayCommand::Csv {
            file,
            car,
            lap,
            out,
            tracks,
        } => {
            let (replay, _) = read_replay(&file)?;
            let mut w: Box<dyn Write> = match &out {
                Some(path) => Box::new(std::io::BufWriter::new(
                    std::fs::File::create(path)
                        .with_context(|| format!("creating {}", path.display()))?,
                )),
                None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
            };
            hempster::replays::write_csv(&tracks, replay, car, lap, &mut *w)
                .with_context(|| file.display().to_string())?;
            w.flush()?;
            Ok(true)
        }
    }
}

fn experiment(command: ExperimentCommand) -> Result<bool> {
    match command {
        ExperimentCommand::List { place } => {
            let catalog = catalog(place.tracks)?;
            for l in hempster::experiments::list(&place.experiments, &catalog) {
                match l.experiment {
                    Ok(e) => {
                        let conditions: Vec<&str> =
                            e.conditions.iter().map(|c| c.name.as_str()).collect();
                        println!(
                            "{}: {} ({} on {}, {:.0} s; conditions {})",
                            l.name,
                            e.title,
                            e.car,
                            e.track,
                            e.duration_s,
                            conditions.join(", ")
                        );
                    }
                    Err(e) => println!("{}: refused: {e}", l.name),
                }
            }
            Ok(true)
        }
        ExperimentCommand::Run {
            name,
            driver,
            condition,
            reaction_ms,
            json,
            record,
            place,
        } => {
            if driver != "autopilot" {
                bail!("--driver {driver}: a headless run has only `autopilot`");
            }
            let catalog = catalog(place.tracks)?;
            let e = hempster::experiments::load(&place.experiments, &name, &catalog)
                .map_err(anyhow::Error::msg)?;
            let condition = condition.unwrap_or_else(|| e.conditions[0].name.clone());
            let (results, replay) = hempster::experiments::run_stand_in(
                &name,
                &e,
                &condition,
                reaction_ms,
                &catalog,
                record.is_some(),
            )
            .map_err(anyhow::Error::msg)?;
            if let (Some(path), Some(replay)) = (&record, replay) {
                std::fs::write(path, replay.encode())
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            let title = format!(
                "{name}, condition {condition}, the autopilot reacting {reaction_ms} ms late"
            );
            let extra = serde_json::json!({ "driver": "autopilot", "reaction_ms": reaction_ms });
            print_results(&name, &results, json, &title, extra)?;
            Ok(true)
        }
        ExperimentCommand::Verify { file, json, place } => {
            let (replay, _) = read_replay(&file)?;
            let catalog = catalog(place.tracks)?;
            match hempster::experiments::verify(&place.experiments, &replay, &catalog) {
                Ok((_, results)) => {
                    let study = replay.study.as_ref().expect("verified runs have one");
                    let title = format!(
                        "{}: verified: a run of {}, condition {}, by {}",
                        file.display(),
                        study.experiment,
                        study.condition,
                        study.participant
                    );
                    let extra = serde_json::json!({ "participant": study.participant });
                    print_results(&study.experiment, &results, json, &title, extra)?;
                    Ok(true)
                }
                Err(e) => {
                    eprintln!("{}: {e}", file.display());
                    Ok(false)
                }
            }
        }
    }
}

/// A run's measures: one JSON object (the experiment, the condition, `extra`'s fields, the
/// run's and the events' measures), or `title` and a line for the run and each event.
fn print_results(
    name: &str,
    results: &sim_core::experiment::RunResults,
    json: bool,
    title: &str,
    extra: serde_json::Value,
) -> Result<()> {
    if json {
        let mut out = serde_json::json!({
            "experiment": name,
            "condition": results.condition,
            "run": results.run,
            "events": results.events,
            "detection": results.detection,
        });
        if let (Some(out), Some(extra)) = (out.as_object_mut(), extra.as_object()) {
            out.extend(extra.clone());
        }
        println!("{out}");
    } else {
        println!("{title}");
        print_measures("run", &serde_json::to_value(&results.run)?);
        for ev in &results.events {
            print_measures(&format!("event `{}`", ev.event), &serde_json::to_value(ev)?);
        }
        if let Some(d) = &results.detection {
            print_measures("detection task", &serde_json::to_value(d)?);
        }
    }
    Ok(())
}

/// One line of `name value` pairs, a missing value as `-`.
fn print_measures(title: &str, measures: &serde_json::Value) {
    let Some(map) = measures.as_object() else {
        return;
    };
    let pairs: Vec<String> = map
        .iter()
        .filter(|(k, _)| k.as_str() != "event")
        .map(|(k, v)| match v {
            serde_json::Value::Null => format!("{k} -"),
            serde_json::Value::Number(n) => match n.as_f64() {
                Some(x) if n.is_f64() => format!("{k} {x:.3}"),
                _ => format!("{k} {n}"),
            },
            v => format!("{k} {v}"),
        })
        .collect();
    println!("{title}: {}", pairs.join(", "));
}
