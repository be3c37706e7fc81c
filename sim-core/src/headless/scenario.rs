//! Headless vehicle-dynamics scenarios on flat ground or a track, as a test engineer runs
//! them: idle, full-throttle acceleration, braking, coasting, a constant-radius skidpad with
//! a slow speed ramp, an ISO 7401-style step steer, scripted inputs from CSV, and laps of a
//! track's drive line by the [`Autopilot`].
//!
//! The drivers here are simple closed-loop controllers (a Stanley lane keeper, pure
//! pursuit on the skidpad circle, a speed PI, the autopilot) that produce the same
//! [`DriverInput`] a player would. [`HeadlessRace`] runs a whole race of autopilot cars
//! under the [`Race`] rules. Nothing here does I/O: the CLI reads scripts and writes
//! telemetry.

use crate::autopilot::{Autopilot, AutopilotTuning, CarView};
use crate::blueprint::{Assembly, builtin_car};
use crate::ids::EntityId;
use crate::input::DriverInput;
use crate::progress::{DriveLine, LapCounter};
use crate::race::{Driver, Grid, Phase, Race};
use crate::replay::{Recorder, Replay, TrackRef};
use crate::telemetry::{Sampler, Telemetry};
use crate::tick::{TICK_DT, TICK_HZ, Tick};
use crate::track::Track;
use crate::world::{GRAVITY, Spawn, World};
use crate::world_space::WorldPosition;
use glam::{DVec3, Quat, Vec3};
use serde_json::{Value, json};

/// A scenario to run.
#[derive(Clone, Debug, PartialEq)]
pub enum Scenario {
    Idle,
    Accel,
    Brake,
    Coast,
    Skidpad,
    StepSteer,
    /// The autopilot drives [`Config::laps`] laps of the track from `startpos00`.
    Lap,
    /// Inputs per tick, from [`parse_script`].
    Script(Vec<ScriptRow>),
}

impl Scenario {
    /// The scenario for a CLI name (`script:FILE` is parsed by the caller).
    pub fn from_name(name: &str) -> Option<Scenario> {
        Some(match name {
            "idle" => Scenario::Idle,
            "accel" => Scenario::Accel,
            "brake" => Scenario::Brake,
            "coast" => Scenario::Coast,
            "skidpad" => Scenario::Skidpad,
            "step-steer" => Scenario::StepSteer,
            "lap" => Scenario::Lap,
            _ => return None,
        })
    }

    pub fn name(&self) -> &'static str {
        match self {
            Scenario::Idle => "idle",
            Scenario::Accel => "accel",
            Scenario::Brake => "brake",
            Scenario::Coast => "coast",
            Scenario::Skidpad => "skidpad",
            Scenario::StepSteer => "step-steer",
            Scenario::Lap => "lap",
            Scenario::Script(_) => "script",
        }
    }

    /// Ticks run when the caller gives none.
    pub fn default_ticks(&self) -> u32 {
        let s = match self {
            Scenario::Idle => 10,
            Scenario::Accel => 40,
            Scenario::Brake => 10,
            Scenario::Coast => 30,
            Scenario::Skidpad => 150,
            Scenario::StepSteer => 6,
            // A time limit, not a target: the scenario ends with its last lap.
            Scenario::Lap => 3600,
            Scenario::Script(rows) => return rows.last().map_or(0, |r| r.tick as u32) + TICK_HZ,
        };
        s * TICK_HZ
    }
}

/// One line of an input script: from `tick` on, these inputs (shift only at that tick).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScriptRow {
    pub tick: Tick,
    pub input: DriverInput,
}

/// Parses an input script: a header `tick,steering,throttle,brake,handbrake[,shift]`, then one
/// row per change, ticks strictly increasing. Errors name `file:line:column`.
pub fn parse_script(file: &str, text: &str) -> Result<Vec<ScriptRow>, String> {
    let mut rows = Vec::new();
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err(format!(
            "{file}:1:1: error: empty script (expected a header line)"
        ));
    };
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    if columns.len() < 5 || columns[..5] != ["tick", "steering", "throttle", "brake", "handbrake"] {
        return Err(format!(
            "{file}:1:1: error: header must be `tick,steering,throttle,brake,handbrake[,shift]`, found `{header}`"
        ));
    }
    for (n, line) in lines {
        let mut col = 1;
        let mut values = Vec::new();
        for field in line.split(',') {
            let v: f64 = field.trim().parse().map_err(|_| {
                format!(
                    "{file}:{}:{col}: error: `{}` is not a number",
                    n + 1,
                    field.trim()
                )
            })?;
            if !v.is_finite() {
                return Err(format!(
                    "{file}:{}:{col}: error: `{}` is not finite",
                    n + 1,
                    field.trim()
                ));
            }
            values.push((v, col));
            col += field.len() + 1;
        }
        if values.len() != columns.len() {
            return Err(format!(
                "{file}:{}:1: error: {} fields, the header has {}",
                n + 1,
                values.len(),
                columns.len()
            ));
        }
        let tick = values[0].0;
        if tick < 0.0
            || tick.fract() != 0.0
            || rows
                .last()
                .is_some_and(|r: &ScriptRow| r.tick as f64 >= tick)
        {
            return Err(format!(
                "{file}:{}:1: error: tick `{tick}` must be a whole number above the last",
                n + 1
            ));
        }
        let input = DriverInput {
            steering: values[1].0 as f32,
            throttle: values[2].0 as f32,
            brake: values[3].0 as f32,
            handbrake: values[4].0 as f32,
            shift: values.get(5).map_or(0, |v| v.0.clamp(-1.0, 1.0) as i8),
        }
        .sanitized();
        rows.push(ScriptRow {
            tick: tick as Tick,
            input,
        });
    }
    Ok(rows)
}

/// How to run a scenario.
#[derive(Clone, Debug)]
pub struct Config {
    pub scenario: Scenario,
    /// Ticks to run (`None`: the scenario's default). Scenarios that end by themselves
    /// (brake, skidpad) may stop earlier.
    pub ticks: Option<u32>,
    /// Initial speed for brake, coast and step-steer, km/h.
    pub speed_kmh: f32,
    /// Skidpad circle radius, m.
    pub radius: f32,
    /// Where in the world the whole scenario (ground included) takes place, m. Ignored on
    /// a track.
    pub offset: DVec3,
    /// Run on this track from `startpos00` instead of on flat ground.
    pub track: Option<Track>,
    /// Laps the `lap` scenario drives.
    pub laps: u32,
    /// The driver aids the car drives with (None: the blueprint's gearbox, no ABS or
    /// traction control).
    pub aids: Option<crate::aids::Aids>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            scenario: Scenario::Idle,
            ticks: None,
            speed_kmh: 100.0,
            radius: 40.0,
            offset: DVec3::ZERO,
            track: None,
            laps: 1,
            aids: None,
        }
    }
}

/// Runs `config` with `assembly`; every tick's telemetry goes to `on_tick`. Returns the
/// JSON summary that `hempster sim --json` prints.
pub fn run(
    assembly: &Assembly,
    config: &Config,
    mut on_tick: impl FnMut(&Telemetry),
) -> Result<Value, String> {
    let initial_speed = match config.scenario {
        Scenario::Brake | Scenario::Coast | Scenario::StepSteer => config.speed_kmh / 3.6,
        _ => 0.0,
    };
    let (mut world, spawn) = match &config.track {
        None => {
            let position = WorldPosition::from_world(config.offset);
            (
                World::flat(position),
                Spawn {
                    position,
                    heading: 0.0,
                    speed: initial_speed,
                },
            )
        }
        Some(track) => {
            let world = World::on_track(track)?;
            (world, Spawn::on_slot(&track.start_slots[0], initial_speed))
        }
    };
    if config.scenario == Scenario::Lap && config.track.is_none() {
        return Err("the lap scenario needs a track (--track NAME)".into());
    }
    let id = world.spawn(assembly, spawn);
    if let Some(aids) = config.aids {
        world.set_aids(id, aids);
    }
    let ticks = config
        .ticks
        .unwrap_or_else(|| config.scenario.default_ticks());
    let mut run = Run::new(&world, id, config);
    let mut sampler = Sampler::new();
    for tick in 0..ticks as Tick {
        let input = run.driver(&world, tick);
        world.set_input(id, input);
        world.step();
        let t = sampler.world(&world, id).expect("spawned");
        on_tick(&t);
        if run.observe(&world, &t, tick) {
            break;
        }
    }
    Ok(run.report(&world, assembly))
}

/// Runs a scenario on a built-in car (`p917`, `hatch`) and returns its JSON summary as text
/// (used by the WASM determinism test and the browser).
pub fn run_builtin_json(car: &str, scenario: &str, ticks: u32) -> Result<String, String> {
    let assembly = builtin_car(car)?;
    let scenario =
        Scenario::from_name(scenario).ok_or_else(|| format!("unknown scenario `{scenario}`"))?;
    let config = Config {
        scenario,
        ticks: Some(ticks),
        ..Config::default()
    };
    Ok(run(&assembly, &config, |_| {})?.to_string())
}

/// Per-run bookkeeping: the driver's targets and the figures it measures.
struct Run {
    scenario: Scenario,
    id: EntityId,
    start: DVec3,
    /// Heading of the start, rad: the drivers work in the frame of the start.
    start_heading: f32,
    speed_target: f32,
    radius: f32,
    wheelbase: f32,
    max_steer: f32,
    ticks: Tick,
    max_speed: f32,
    t_0_100: Option<f64>,
    stopped_at: Option<(f64, f64)>,
    distance: f64,
    last_position: DVec3,
    held_throttle: f32,
    // Skidpad: (a_y / g, steer angle deg) samples on the circle, and the best held a_y.
    skid_samples: Vec<(f32, f32)>,
    skid_window: Vec<f32>,
    max_lateral_g: f32,
    lost_at: Option<f64>,
    // Step steer: yaw-rate history after the step.
    yaw_rates: Vec<f32>,
    lateral: Vec<f32>,
    script_next: usize,
    script_input: DriverInput,
    lap: Option<LapRun>,
}

/// The lap scenario's driver and its lap book.
struct LapRun {
    pilot: Autopilot,
    counter: LapCounter,
    laps: u32,
    /// Tick each lap ended.
    lap_ends: Vec<Tick>,
    /// Ticks with a wheel on grass, gravel or a wall.
    off_track_ticks: u64,
    /// Largest distance of the car from the drive line, m.
    max_line_distance: f64,
}

/// Steering step of the step-steer test: starts at 1 s, reaches its value in 0.1 s.
const STEP_AT: f64 = 1.0;
const STEP_RISE: f64 = 0.1;
/// Lateral acceleration the step is sized for (ISO 7401 suggests 4 m/s²).
const STEP_LATERAL: f32 = 4.0;
/// Skidpad speed ramp, m/s per second, from a start of 4 m/s.
const SKIDPAD_RAMP: f32 = 0.2;
const SKIDPAD_START: f32 = 4.0;

impl Run {
    fn new(world: &World, id: EntityId, config: &Config) -> Self {
        let v = world.vehicle(id).expect("spawned");
        let steered: Vec<_> = v
            .wheels
            .iter()
            .filter(|w| w.suspension.max_steer > 0.0)
            .collect();
        let max_steer = steered
            .iter()
            .map(|w| w.suspension.max_steer)
            .fold(0.0, f32::max);
        let ys: Vec<f32> = v.wheels.iter().map(|w| w.suspension.mount.y).collect();
        let wheelbase = ys.iter().cloned().fold(f32::MIN, f32::max)
            - ys.iter().cloned().fold(f32::MAX, f32::min);
        let start = world.world_position(id).expect("spawned");
        let start_heading = world.body_frame(id).map_or(0.0, |f| {
            let fwd = f.rotation * Vec3::Y;
            libm::atan2f(-fwd.x, fwd.y)
        });
        Run {
            scenario: config.scenario.clone(),
            id,
            start,
            start_heading,
            speed_target: config.speed_kmh / 3.6,
            radius: config.radius,
            wheelbase,
            max_steer,
            ticks: 0,
            max_speed: 0.0,
            t_0_100: None,
            stopped_at: None,
            distance: 0.0,
            last_position: start,
            held_throttle: 0.0,
            skid_samples: Vec::new(),
            skid_window: Vec::new(),
            max_lateral_g: 0.0,
            lost_at: None,
            yaw_rates: Vec::new(),
            lateral: Vec::new(),
            script_next: 0,
            script_input: DriverInput::default(),
            lap: match (&config.scenario, &config.track) {
                (Scenario::Lap, Some(track)) => {
                    let line = DriveLine::new(track.drive_line.clone());
                    Some(LapRun {
                        counter: LapCounter::new(&line, start),
                        pilot: Autopilot::for_car(world, id, line, AutopilotTuning::default()),
                        laps: config.laps.max(1),
                        lap_ends: Vec::new(),
                        off_track_ticks: 0,
                        max_line_distance: 0.0,
                    })
                }
                _ => None,
            },
        }
    }

    /// The driver: inputs for `tick`.
    fn driver(&mut self, world: &World, tick: Tick) -> DriverInput {
        let frame = world.body_frame(self.id).expect("spawned");
        // Everything in the frame of the start: origin at the start, +y its heading.
        let undo = glam::DQuat::from_rotation_z(-self.start_heading as f64);
        let pos = undo * (world.world_position(self.id).expect("spawned") - self.start);
        let world_forward = frame.rotation * Vec3::Y;
        let speed = frame.linvel.dot(world_forward);
        let forward = Quat::from_rotation_z(-self.start_heading) * world_forward;
        let heading = libm::atan2f(-forward.x, forward.y);
        let t = crate::tick::seconds(tick);
        let keep_lane = |lateral: f32, heading: f32| -> f32 {
            // Stanley controller on the line x = 0, heading +y: steer against heading error
            // and toward the line, scaled to the steering range.
            let delta = -heading
                - libm::atanf(1.0 * lateral / speed.abs().max(3.0))
                - 0.05 * frame.angvel.z;
            (delta / self.max_steer.max(1e-3)).clamp(-1.0, 1.0)
        };
        match &self.scenario {
            Scenario::Idle => DriverInput::default(),
            Scenario::Accel => DriverInput {
                throttle: 1.0,
                steering: keep_lane(-pos.x as f32, heading),
                ..Default::default()
            },
            Scenario::Brake => DriverInput {
                brake: 1.0,
                steering: keep_lane(-pos.x as f32, heading),
                ..Default::default()
            },
            Scenario::Coast => DriverInput {
                steering: keep_lane(-pos.x as f32, heading),
                ..Default::default()
            },
            Scenario::Skidpad => {
                let target = SKIDPAD_START + SKIDPAD_RAMP * t as f32;
                let centre = DVec3::new(-self.radius as f64, 0.0, 0.0);
                let rel = (pos - centre).as_vec3();
                let angle = libm::atan2f(rel.y, rel.x);
                let lookahead = (0.4 * speed).clamp(4.0, 12.0);
                let aim = angle + lookahead / self.radius;
                let point = Vec3::new(
                    self.radius * libm::cosf(aim),
                    self.radius * libm::sinf(aim),
                    0.0,
                );
                let to = point - Vec3::new(rel.x, rel.y, 0.0);
                let eta = libm::atan2f(to.y, to.x) - libm::atan2f(forward.y, forward.x);
                let eta = libm::atan2f(libm::sinf(eta), libm::cosf(eta));
                let delta =
                    libm::atanf(2.0 * self.wheelbase * libm::sinf(eta) / to.length().max(1.0));
                DriverInput {
                    steering: (delta / self.max_steer.max(1e-3)).clamp(-1.0, 1.0),
                    ..speed_hold(speed, target)
                }
            }
            Scenario::StepSteer => {
                let v = self.speed_target.max(1.0);
                let delta = self.wheelbase * STEP_LATERAL / (v * v);
                let ramp = ((t - STEP_AT) / STEP_RISE).clamp(0.0, 1.0) as f32;
                // ISO 7401 holds the throttle where the speed hold had it at the step.
                if t < STEP_AT {
                    self.held_throttle = speed_hold(speed, self.speed_target).throttle;
                }
                let throttle = self.held_throttle;
                let steering = if t < STEP_AT {
                    keep_lane(-pos.x as f32, heading)
                } else {
                    (ramp * delta / self.max_steer.max(1e-3)).clamp(-1.0, 1.0)
                };
                DriverInput {
                    steering,
                    throttle,
                    ..Default::default()
                }
            }
            Scenario::Lap => {
                let view = CarView::of(world, self.id).expect("spawned");
                self.lap
                    .as_mut()
                    .map_or_else(DriverInput::default, |lap| lap.pilot.drive(&view))
            }
            Scenario::Script(rows) => {
                let mut input = DriverInput {
                    shift: 0,
                    ..self.script_input
                };
                while let Some(row) = rows.get(self.script_next).filter(|r| r.tick <= tick) {
                    input = row.input;
                    self.script_input = row.input;
                    self.script_next += 1;
                }
                input
            }
        }
    }

    /// Records one tick's telemetry; returns true when the scenario has finished.
    fn observe(&mut self, world: &World, t: &Telemetry, tick: Tick) -> bool {
        self.ticks = tick + 1;
        let time = crate::tick::seconds(self.ticks);
        let speed = t.speed();
        self.max_speed = self.max_speed.max(speed);
        self.distance += (t.position - self.last_position).length();
        self.last_position = t.position;
        if self.t_0_100.is_none() && speed * 3.6 >= 100.0 {
            self.t_0_100 = Some(time);
        }
        match self.scenario {
            Scenario::Brake => {
                if self.stopped_at.is_none() && speed < 0.1 {
                    self.stopped_at = Some((time, self.distance));
                }
                // One second after the stop the figures are in.
                return self.stopped_at.is_some_and(|(at, _)| time > at + 1.0);
            }
            Scenario::Skidpad => {
                let lateral_g = t.speed() * t.yaw_rate / GRAVITY;
                let centre = self.start
                    + glam::DQuat::from_rotation_z(self.start_heading as f64)
                        * DVec3::new(-self.radius as f64, 0.0, 0.0);
                let r = ((t.position - centre) * DVec3::new(1.0, 1.0, 0.0)).length() as f32;
                let error = (r - self.radius).abs() / self.radius;
                self.skid_window.push(lateral_g);
                if self.skid_window.len() > TICK_HZ as usize / 2 {
                    self.skid_window.remove(0);
                }
                if error < 0.05 && self.skid_window.len() == TICK_HZ as usize / 2 {
                    let mean = self.skid_window.iter().sum::<f32>() / self.skid_window.len() as f32;
                    self.max_lateral_g = self.max_lateral_g.max(mean);
                    if tick.is_multiple_of(6) {
                        self.skid_samples.push((mean, t.steer_angle.to_degrees()));
                    }
                }
                // The car can no longer hold the circle: it has run wide by 15 %.
                if error > 0.15 && time > 5.0 {
                    self.lost_at = Some(time);
                    return true;
                }
            }
            Scenario::StepSteer if time >= STEP_AT => {
                self.yaw_rates.push(t.yaw_rate);
                self.lateral.push(t.speed() * t.yaw_rate / GRAVITY);
            }
            Scenario::Lap => {
                let lap = self.lap.as_mut().expect("a lap run");
                let v = world.vehicle(self.id).expect("spawned");
                if v.state.wheels.iter().any(|w| w.contact && !w.on_road) {
                    lap.off_track_ticks += 1;
                }
                if lap.counter.update(lap.pilot.line(), t.position) {
                    lap.lap_ends.push(self.ticks);
                }
                let distance = lap.counter.projection().distance;
                lap.max_line_distance = lap.max_line_distance.max(distance);
                return lap.lap_ends.len() as u32 >= lap.laps;
            }
            _ => {}
        }
        false
    }

    fn report(&self, world: &World, assembly: &Assembly) -> Value {
        let end = world.world_position(self.id).expect("spawned");
        let mut out = json!({
            "scenario": self.scenario.name(),
            "car": assembly.name,
            "ticks": self.ticks,
            "tick_hz": TICK_HZ,
            "final_position": [end.x, end.y, end.z],
            "max_speed_kmh": self.max_speed * 3.6,
            "distance_m": self.distance,
            "state_digest": format!("{:016x}", world.state_digest()),
        });
        let extra = match self.scenario {
            Scenario::Idle => {
                let d = end - self.start;
                json!({ "drift_m": d.length(), "drift_horizontal_m": d.truncate().length() })
            }
            Scenario::Accel => {
                json!({ "t_0_100_s": self.t_0_100, "top_speed_kmh": self.max_speed * 3.6 })
            }
            Scenario::Brake => {
                let (time, dist) = self.stopped_at.unwrap_or((f64::NAN, f64::NAN));
                let v0 = self.speed_target as f64;
                json!({
                    "initial_speed_kmh": v0 * 3.6,
                    "braking_distance_m": self.stopped_at.map(|_| dist),
                    "stopping_time_s": self.stopped_at.map(|_| time),
                    "mean_deceleration_g": self.stopped_at.map(|_| v0 * v0 / (2.0 * dist) / GRAVITY as f64),
                })
            }
            Scenario::Coast => json!({
                "initial_speed_kmh": self.speed_target * 3.6,
                "final_speed_kmh": world.body_frame(self.id).map(|f| f.linvel.length() * 3.6),
            }),
            Scenario::Skidpad => {
                let (gradient, intercept) =
                    fit(&self.skid_samples, 0.1, 0.5).unwrap_or((f32::NAN, f32::NAN));
                json!({
                    "radius_m": self.radius,
                    "max_lateral_g": self.max_lateral_g,
                    "understeer_gradient_deg_per_g": finite(gradient),
                    "steer_at_zero_g_deg": finite(intercept),
                    "ackermann_steer_deg": (self.wheelbase / self.radius).to_degrees(),
                    "lost_circle_at_s": self.lost_at,
                })
            }
            Scenario::StepSteer => self.step_steer_figures(),
            Scenario::Lap => self.lap_figures(),
            Scenario::Script(_) => json!({}),
        };
        if let (Value::Object(out), Value::Object(extra)) = (&mut out, extra) {
            out.extend(extra);
        }
        out
    }

    fn lap_figures(&self) -> Value {
        let Some(lap) = &self.lap else {
            return json!({});
        };
        let seconds = crate::tick::seconds;
        let times: Vec<f64> = std::iter::once(0)
            .chain(lap.lap_ends.iter().copied())
            .collect::<Vec<_>>()
            .windows(2)
            .map(|w| seconds(w[1] - w[0]))
            .collect();
        json!({
            "laps": lap.lap_ends.len(),
            "laps_requested": lap.laps,
            "lap_times_s": times,
            "best_lap_s": times.iter().copied().reduce(f64::min),
            "off_track_s": lap.off_track_ticks as f64 / TICK_HZ as f64,
            "max_line_distance_m": lap.max_line_distance,
            "line_length_m": lap.pilot.line().length(),
        })
    }

    fn step_steer_figures(&self) -> Value {
        let n = self.yaw_rates.len();
        if n < TICK_HZ as usize * 2 {
            return json!({ "steady_yaw_rate_rad_s": null });
        }
        let tail = &self.yaw_rates[n - TICK_HZ as usize..];
        let steady = tail.iter().sum::<f32>() / tail.len() as f32;
        let peak = self.yaw_rates.iter().cloned().fold(f32::MIN, f32::max);
        // ISO 7401 response time: from 50 % of the steering step to 90 % of steady yaw rate.
        let half_step = STEP_RISE / 2.0;
        let reach = self.yaw_rates.iter().position(|&r| r >= 0.9 * steady);
        let lat_tail = &self.lateral[n - TICK_HZ as usize..];
        json!({
            "steady_yaw_rate_rad_s": steady,
            "peak_yaw_rate_rad_s": peak,
            "yaw_overshoot_pct": (peak / steady - 1.0) * 100.0,
            "yaw_response_time_s": reach.map(|i| i as f64 * TICK_DT as f64 - half_step),
            "steady_lateral_g": lat_tail.iter().sum::<f32>() / lat_tail.len() as f32,
        })
    }
}

/// Throttle and brake that hold `target` m/s.
fn speed_hold(speed: f32, target: f32) -> DriverInput {
    let error = target - speed;
    DriverInput {
        throttle: (0.3 * error + 0.05).clamp(0.0, 1.0),
        brake: (-0.3 * error).clamp(0.0, 1.0),
        ..Default::default()
    }
}

fn finite(v: f32) -> Option<f32> {
    v.is_finite().then_some(v)
}

/// Least-squares line y = a·x + b through the samples with x in [lo, hi]: (a, b).
fn fit(samples: &[(f32, f32)], lo: f32, hi: f32) -> Option<(f32, f32)> {
    let pts: Vec<(f64, f64)> = samples
        .iter()
        .filter(|(x, _)| (lo..=hi).contains(x))
        .map(|&(x, y)| (x as f64, y as f64))
        .collect();
    if pts.len() < 5 {
        return None;
    }
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = pts.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
    let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let a = sxy / sxx;
    Some((a as f32, (my - a * mx) as f32))
}

/// How to run a headless race.
#[derive(Clone, Debug)]
pub struct RaceConfig {
    /// Cars on the grid (at most the track's start slots).
    pub cars: u32,
    pub laps: u32,
    /// Stop after this many ticks even if the race is not over (`None`: ten minutes a lap
    /// and the finish timeout).
    pub max_ticks: Option<u64>,
}

/// A race of autopilot cars on a track, stepped tick by tick to its end (the `race`
/// scenario, and the race benchmark): a [`Grid`] with a tick limit and a report.
pub struct HeadlessRace {
    grid: Grid,
    max_ticks: Tick,
    recorder: Option<Recorder>,
}

impl HeadlessRace {
    /// `config.cars` cars on the first grid slots of `track`, the blueprints in `cars`
    /// taking the slots in turn; the countdown starts at once.
    pub fn new(cars: &[&Assembly], track: &Track, config: &RaceConfig) -> Result<Self, String> {
        if cars.is_empty() {
            return Err("a race needs at least one car blueprint".into());
        }
        if config.cars == 0 {
            return Err(format!("0 cars for {} grid slots", track.start_slots.len()));
        }
        let entries: Vec<(&Assembly, Driver)> = (0..config.cars as usize)
            .map(|k| (cars[k % cars.len()], Driver::Autopilot))
            .collect();
        let grid = Grid::new(track, config.laps, &entries)?;
        let rules = grid.race().rules();
        let max_ticks = config.max_ticks.unwrap_or(
            rules.countdown + rules.finish_timeout + rules.laps as u64 * 600 * TICK_HZ as u64,
        );
        Ok(HeadlessRace {
            grid,
            max_ticks,
            recorder: None,
        })
    }

    /// Records the race from now on (call before the first step) on `track`: its drivers
    /// are named `Autopilot 1`, `Autopilot 2`, ... in grid order.
    pub fn record(&mut self, track: TrackRef, recorded_at: u64) {
        let names = (1..=self.grid.cars().len())
            .map(|k| format!("Autopilot {k}"))
            .collect();
        self.recorder = Some(Recorder::new(&self.grid, track, names, recorded_at));
    }

    /// The replay of the race so far, when it is recorded.
    pub fn replay(&self) -> Option<Replay> {
        Some(self.recorder.as_ref()?.replay(&self.grid))
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    pub fn world(&self) -> &World {
        self.grid.world()
    }

    pub fn race(&self) -> &Race {
        self.grid.race()
    }

    /// True once every car is classified or the tick limit is reached.
    pub fn is_over(&self) -> bool {
        self.grid.race().phase() == Phase::Over || self.grid.tick() >= self.max_ticks
    }

    pub fn step(&mut self) {
        self.grid.step();
        if let Some(r) = &mut self.recorder {
            r.stepped(&self.grid);
        }
    }

    /// The results so far as JSON: finishing order with total and best-lap times, resets,
    /// and the state digest.
    pub fn report(&self) -> Value {
        let seconds = crate::tick::seconds;
        let race = self.grid.race();
        let cars = self.grid.cars();
        let results: Vec<Value> = race
            .results()
            .iter()
            .map(|r| {
                let k = cars
                    .iter()
                    .position(|c| c.id == r.car)
                    .expect("a car on the grid");
                json!({
                    "place": r.place,
                    "car": r.car.0,
                    "blueprint": cars[k].blueprint,
                    "grid": k + 1,
                    "finished": r.finished,
                    "laps": r.laps,
                    "total_s": r.total.map(seconds),
                    "best_lap_s": r.best.map(seconds),
                    "lap_times_s": r.lap_times.iter().map(|&t| seconds(t)).collect::<Vec<_>>(),
                    "resets": cars[k].resets,
                })
            })
            .collect();
        json!({
            "scenario": "race",
            "cars": cars.len(),
            "laps": race.rules().laps,
            "ticks": self.grid.tick(),
            "tick_hz": TICK_HZ,
            "over": race.phase() == Phase::Over,
            "results": results,
            "state_digest": format!("{:016x}", self.grid.world().state_digest()),
        })
    }
}

/// Runs a whole race (see [`HeadlessRace`]) and returns [`HeadlessRace::report`].
pub fn run_race(cars: &[&Assembly], track: &Track, config: &RaceConfig) -> Result<Value, String> {
    let mut race = HeadlessRace::new(cars, track, config)?;
    while !race.is_over() {
        race.step();
    }
    Ok(race.report())
}
