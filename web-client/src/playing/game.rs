//! A local game: the player's car and autopilot opponents racing on a track, simulated
//! entirely in the browser with sim-core (the `?play=local` mode). Pure logic, so it is
//! tested natively; the page steps it at 120 Hz and reads its [`HudState`] for the HUD and
//! for `window.hempster.state()`.

use crate::hud::{CarRow, GhostRow, HudState, ResultLine, Splits};
use crate::telemetry::{Reference, Trace};
use sim_core::blueprint::{Assembly, builtin_car};
use sim_core::input::DriverInput;
use sim_core::race::Phase;
use sim_core::race::gaps::Gaps;
use sim_core::race::{Driver, Grid};
use sim_core::replay::{Ghost, GhostFrame, Recorder, Replay, TrackRef};
use sim_core::tick::Tick;
use sim_core::track::Track;
use sim_core::vehicle::knock;
use sim_core::world_space::heading;

/// Most autopilot opponents a local game takes (the grid has more slots; the browser's
/// budget is the limit).
pub const MAX_AI: u32 = 15;

/// The player's car and `ai` autopilots on `track`.
pub struct LocalGame {
    grid: Grid,
    names: Vec<String>,
    player: usize,
    watch: Watch,
    /// The player's car drives itself (the autopilots' driver takes it over).
    autopilot: bool,
    notice: Option<String>,
    /// The race's replay as it goes ([`LocalGame::record`]).
    recorder: Option<Recorder>,
    /// A lap to race against ([`LocalGame::set_ghost`]).
    ghost: Option<Ghost>,
    /// The player's car's telemetry.
    trace: Trace,
}

impl LocalGame {
    /// The player starts from the back of the grid, behind `ai` autopilots that alternate
    /// the two built-in cars. More autopilots than [`MAX_AI`] or than the track has grid
    /// slots for are cut to fit, and [`HudState::message`] says so.
    pub fn new(track: &Track, car: &str, ai: u32, laps: u32) -> Result<LocalGame, String> {
        let fits = max_opponents(track);
        let notice = (ai > fits).then(|| {
            format!("This track's grid has room for {fits} autopilot opponents: racing {fits}, not {ai}.")
        });
        let ai = ai.min(fits);
        let player_car = builtin_car(car)?;
        let opponents = [builtin_car("p917")?, builtin_car("hatch")?];
        let cars: Vec<&Assembly> = (0..=ai)
            .map(|k| {
                if k == ai {
                    &player_car
                } else {
                    &opponents[k as usize % 2]
                }
            })
            .collect();
        let player = ai as usize;
        let entries: Vec<(&Assembly, Driver)> = cars
            .iter()
            .enumerate()
            .map(|(k, &car)| {
                let driver = if k == player {
                    Driver::Controls(DriverInput::default())
                } else {
                    Driver::Autopilot
                };
                (car, driver)
            })
            .collect();
        let grid = Grid::new(track, laps, &entries)?;
        let mut trace = Trace::default();
        trace.follow(Some(grid.cars()[player].id), grid.race().go());
        let names: Vec<String> = (0..=ai)
            .map(|k| {
                if k == ai {
                    "You".to_string()
                } else {
                    format!("Autopilot {}", k + 1)
                }
            })
            .collect();
        Ok(LocalGame {
            grid,
            names,
            player,
            watch: Watch::default(),
            autopilot: false,
            notice,
            recorder: None,
            ghost: None,
            trace,
        })
    }

    /// Races the player against `ghost`: it starts each of the player's laps with them, and
    /// the telemetry's lap delta is against it.
    pub fn set_ghost(&mut self, ghost: Ghost) {
        self.trace
            .set_reference(Reference::of_ghost(&ghost.name, &ghost.frames));
        self.ghost = Some(ghost);
    }

    /// The player's car's telemetry.
    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// Ticks into the player's lap in progress (0 before Go).
    fn lap_ticks(&self) -> Tick {
        let tick = self.grid.tick();
        let me = self.grid.cars()[self.player].id;
        let done: Tick = self
            .grid
            .race()
            .results()
            .iter()
            .find(|r| r.car == me)
            .map_or(0, |r| r.lap_times.iter().sum());
        tick.saturating_sub(self.grid.race().go() + done)
    }

    /// The ghost where it is now, beside the player's lap in progress.
    pub fn ghost(&self) -> Option<(&Ghost, &GhostFrame)> {
        let ghost = self.ghost.as_ref()?;
        Some((ghost, ghost.at(self.lap_ticks())))
    }

    fn ghost_row(&self) -> Option<GhostRow> {
        let (ghost, frame) = self.ghost()?;
        let me = self.grid.cars()[self.player].id;
        let length = self.grid.line().length();
        let standing = self
            .grid
            .race()
            .standings()
            .into_iter()
            .find(|s| s.car == me)?;
        let into = standing.distance - f64::from(standing.laps) * length;
        let delta_s = ghost
            .tick_at(into)
            .map(|t| sim_core::tick::seconds(self.lap_ticks()) - sim_core::tick::seconds(t));
        Some(GhostRow {
            name: ghost.name.clone(),
            lap_s: sim_core::tick::seconds(ghost.ticks),
            position: frame.position.to_array(),
            heading: heading(frame.rotation),
            delta_s,
        })
    }

    /// Records the race from here on (call it before the first step): on `track` (its
    /// file), the player named `player`, at `recorded_at` (seconds since 1970).
    pub fn record(&mut self, track: TrackRef, player: &str, recorded_at: u64) {
        let mut names = self.names.clone();
        names[self.player] = player.to_string();
        self.recorder = Some(Recorder::new(&self.grid, track, names, recorded_at));
    }

    /// The race so far as a replay, when it is recorded.
    pub fn replay(&self) -> Option<Replay> {
        Some(self.recorder.as_ref()?.replay(&self.grid))
    }

    /// Hands the player's car to an autopilot (`on`), or back to the player.
    pub fn set_autopilot(&mut self, on: bool) {
        self.autopilot = on;
        if on {
            let me = self.grid.cars()[self.player].id;
            self.grid.set_driver(me, Driver::Autopilot);
        }
    }

    pub fn autopilot(&self) -> bool {
        self.autopilot
    }

    /// The player's car drives with `aids` from the next tick on (kept in the replay).
    pub fn set_aids(&mut self, aids: sim_core::aids::Aids) {
        let me = self.grid.cars()[self.player].id;
        self.grid.set_aids(me, aids);
    }

    /// The aids the player's car drives with.
    pub fn aids(&self) -> Option<sim_core::aids::Aids> {
        let me = self.grid.cars()[self.player].id;
        self.grid.world().vehicle(me).map(|v| v.aids())
    }

    /// One 120 Hz tick with the player's controls (ignored while the autopilot drives).
    /// Once the race is over the scene holds still behind the results.
    pub fn step(&mut self, input: DriverInput) {
        if self.grid.race().phase() == Phase::Over {
            return;
        }
        if !self.autopilot {
            let me = self.grid.cars()[self.player].id;
            self.grid
                .set_driver(me, Driver::Controls(input.sanitized()));
        }
        self.grid.step();
        if let Some(r) = &mut self.recorder {
            r.stepped(&self.grid);
        }
        self.watch.stepped(&self.grid);
        self.trace.sample(&self.grid);
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    pub fn player(&self) -> usize {
        self.player
    }

    /// What the HUD shows.
    pub fn state(&self) -> HudState {
        HudState {
            autopilot: self.autopilot,
            message: self.notice.clone(),
            ghost: self.ghost_row(),
            ..grid_state(&self.grid, &self.names, &self.watch, self.player, "local")
        }
    }
}

/// What the HUD keeps of a grid tick by tick: each car's last knock (fading), by its place
/// in the grid's cars, and the gaps between the cars.
#[derive(Clone, Debug, Default)]
pub struct Watch {
    /// Per car: its velocity a tick ago, and its impact.
    last_velocity: Vec<glam::Vec3>,
    impacts: Vec<f32>,
    gaps: Gaps,
}

impl Watch {
    /// Call after every step of `grid`. A car leaving starts the count again.
    pub fn stepped(&mut self, grid: &Grid) {
        let tick = grid.world().tick();
        if tick >= grid.race().go() {
            for s in grid.race().standings() {
                self.gaps.record(s.car.0, s.distance, tick);
            }
        }
        let n = grid.cars().len();
        if self.impacts.len() != n {
            self.last_velocity = vec![glam::Vec3::ZERO; n];
            self.impacts = vec![0.0; n];
        }
        let world = grid.world();
        for (k, car) in grid.cars().iter().enumerate() {
            let v = world
                .body_frame(car.id)
                .map_or(glam::Vec3::ZERO, |f| f.linvel);
            let dv = (v - self.last_velocity[k]).length();
            self.last_velocity[k] = v;
            self.impacts[k] = knock(self.impacts[k], dv);
        }
    }

    fn of(&self, k: usize) -> f32 {
        self.impacts.get(k).copied().unwrap_or(0.0)
    }
}

/// What the HUD shows of `grid` (mode `mode`), its cars named by `names` in grid order, the
/// camera on the `followed`th car still racing.
pub fn grid_state(
    grid: &Grid,
    names: &[String],
    watch: &Watch,
    followed: usize,
    mode: &'static str,
) -> HudState {
    let world = grid.world();
    let tick = world.tick();
    let standings = grid.race().standings();
    let results = grid.race().results();
    let seconds = sim_core::tick::seconds;
    let name_of = |id| {
        grid.entrants()
            .iter()
            .position(|e| e.id == id)
            .and_then(|k| names.get(k))
            .cloned()
            .unwrap_or_default()
    };
    let lap_m = grid.line().length();
    let leader = standings.first();
    let cars = grid
        .cars()
        .iter()
        .enumerate()
        .map(|(k, car)| {
            let id = car.id;
            let frame = world.body_frame(id).expect("spawned");
            let vehicle = world.vehicle(id).expect("spawned");
            let standing = standings.iter().find(|s| s.car == id);
            let gap = standing.zip(leader).and_then(|(s, l)| {
                let gaps = &watch.gaps;
                (s.car != l.car)
                    .then(|| gaps.gap(s.distance, l.car.0, l.distance, lap_m, tick))
                    .flatten()
            });
            CarRow {
                id: id.0,
                name: name_of(id),
                speed_kmh: frame.linvel.length() * 3.6,
                rpm: vehicle.rpm(),
                gear: i32::from(vehicle.state.gearbox.gear),
                lap: standing.map_or(0, |s| s.laps),
                rank: standing.map_or(0, |s| s.position),
                position: world.world_position(id).expect("spawned").to_array(),
                // As a snapshot has it: the most steered wheel's angle.
                steer: vehicle
                    .state
                    .wheels
                    .iter()
                    .map(|w| w.steer)
                    .max_by(|a, b| a.abs().total_cmp(&b.abs()))
                    .unwrap_or(0.0),
                heading: heading(frame.rotation),
                slip: slip(vehicle),
                impact: watch.of(k),
                off_road: off_road(vehicle),
                gap_s: None,
                laps_down: None,
            }
            .with_gap(gap)
        })
        .collect();
    let followed = followed.min(grid.cars().len().saturating_sub(1));
    let me = grid.cars().get(followed).map(|c| c.id);
    let mine = results.iter().find(|r| Some(r.car) == me);
    let done: Tick = mine.map_or(0, |r| r.lap_times.iter().sum());
    let (phase, countdown_s) = match grid.race().phase() {
        Phase::Countdown { go } => ("countdown", seconds(go.saturating_sub(tick))),
        Phase::Racing => ("racing", 0.0),
        Phase::Over => ("over", 0.0),
    };
    let results = results
        .iter()
        .map(|r| ResultLine::of(r, name_of(r.car)))
        .collect();
    let redline_rpm = me.and_then(|id| world.vehicle(id)).map(redline_rpm);
    HudState {
        tick,
        predicted_tick: tick,
        countdown_s,
        redline_rpm,
        laps: grid.race().rules().laps,
        player: me.map(|_| followed),
        you: me.map(|id| id.0),
        lap_time_s: seconds(tick.saturating_sub(grid.race().go() + done)),
        best_lap_s: mine.and_then(|r| r.best).map(seconds),
        last_lap_s: mine.and_then(|r| r.lap_times.last().copied()).map(seconds),
        sectors: me
            .and_then(|id| standings.iter().find(|s| s.car == id))
            .map(|s| Splits::of(&watch.gaps.sectors(s.car.0, lap_m, s.distance, tick)))
            .unwrap_or_default(),
        cars,
        results,
        wrong_way: grid.cars().get(followed).is_some_and(|c| c.wrong_way),
        ..HudState::empty(mode, phase)
    }
}

/// How hard `vehicle`'s tyres slide, 0 (gripping) to 1 (a slip ratio or angle of 0.3 or
/// more on some wheel on the ground): what the tyre squeal follows.
pub fn slip(vehicle: &sim_core::vehicle::Vehicle) -> f32 {
    vehicle
        .state
        .wheels
        .iter()
        .filter(|w| w.contact)
        .map(|w| w.tyre.slip_ratio.abs().max(w.tyre.slip_angle.abs()) / 0.3)
        .fold(0.0f32, f32::max)
        .min(1.0)
}

/// `vehicle`'s rev limiter, rpm (what the cockpit's rev counter reads to).
pub fn redline_rpm(vehicle: &sim_core::vehicle::Vehicle) -> f32 {
    vehicle.engine.max_speed * 60.0 / std::f32::consts::TAU
}

/// How many of `vehicle`'s wheels are on the ground off the road.
pub fn off_road(vehicle: &sim_core::vehicle::Vehicle) -> u8 {
    let n = vehicle
        .state
        .wheels
        .iter()
        .filter(|w| w.contact && !w.on_road)
        .count();
    n.min(u8::MAX as usize) as u8
}

/// Most autopilot opponents a local game on `track` takes: [`MAX_AI`], and one grid slot
/// left for the player.
pub fn max_opponents(track: &Track) -> u32 {
    let slots = u32::try_from(track.start_slots.len()).unwrap_or(u32::MAX);
    MAX_AI.min(slots.saturating_sub(1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_core::tick::TICK_HZ;

    /// A shipped track.
    fn track(name: &str) -> Track {
        sim_core::track::builtin_track(name).unwrap()
    }

    fn ring() -> Track {
        track("ring")
    }

    #[test]
    fn brake_lights_come_on_with_the_brake_and_reverse_lights_in_reverse() {
        use crate::mesh::Lights;
        let mut game = LocalGame::new(&ring(), "hatch", 0, 1).unwrap();
        let me = game.grid().cars()[game.player()].id;
        let lights = |g: &LocalGame| Lights::of(g.grid().world().vehicle(me).unwrap());
        let go = DriverInput {
            throttle: 1.0,
            ..DriverInput::default()
        };
        for _ in 0..4 * TICK_HZ {
            game.step(go);
        }
        assert_eq!(
            lights(&game),
            Lights::default(),
            "driving on: no brake or reverse light"
        );
        let brake = DriverInput {
            brake: 1.0,
            ..DriverInput::default()
        };
        game.step(brake);
        assert!(lights(&game).brake && !lights(&game).reverse);
        // Stopped, then two shifts down (to neutral, to reverse): the reverse lights, and
        // the brake's off.
        for _ in 0..6 * TICK_HZ {
            game.step(brake);
        }
        for _ in 0..2 {
            game.step(DriverInput {
                shift: -1,
                ..DriverInput::default()
            });
            for _ in 0..TICK_HZ {
                game.step(DriverInput::default());
            }
        }
        let gearbox = game.grid().world().vehicle(me).unwrap().state.gearbox;
        assert_eq!(
            lights(&game),
            Lights {
                reverse: true,
                ..Lights::default()
            },
            "{gearbox:?}"
        );
    }

    #[test]
    fn the_player_starts_last_and_drives_only_by_its_inputs() {
        let mut game = LocalGame::new(&ring(), "hatch", 3, 2).unwrap();
        let s = game.state();
        assert_eq!((s.cars.len(), s.player, s.phase), (4, Some(3), "countdown"));
        assert_eq!(s.cars[3].name, "You");
        assert!((s.countdown_s - 3.0).abs() < 0.01, "{}", s.countdown_s);
        // Through the countdown and 4 s past Go with no input: the autopilots leave, the
        // player's car stands.
        for _ in 0..(3 + 4) * TICK_HZ {
            game.step(DriverInput::default());
        }
        let s = game.state();
        assert_eq!(s.phase, "racing");
        assert!(s.cars[3].speed_kmh < 1.0, "{:?}", s.cars[3]);
        assert!(
            s.cars[..3].iter().all(|c| c.speed_kmh > 40.0),
            "{:?}",
            s.cars
        );
        // Full throttle for 3 s: it goes (the automatic box takes first gear itself).
        let throttle = DriverInput {
            throttle: 1.0,
            ..Default::default()
        };
        for _ in 0..3 * TICK_HZ {
            game.step(throttle);
        }
        let s = game.state();
        assert!(s.cars[3].speed_kmh > 30.0, "{:?}", s.cars[3]);
        assert!(
            s.cars[3].gear >= 1 && s.cars[3].rpm > 1000.0,
            "{:?}",
            s.cars[3]
        );
        // The lap clock runs from Go: 7 s.
        assert!((s.lap_time_s - 7.0).abs() < 0.02, "{}", s.lap_time_s);
        // Full throttle in first the 917's rear tyres spin (no traction control for a
        // person): the squeal is full. Rolling on a little throttle they grip, and nothing
        // has knocked.
        assert_eq!(s.cars[3].slip, 1.0, "{:?}", s.cars[3]);
        for _ in 0..TICK_HZ {
            game.step(DriverInput {
                throttle: 0.1,
                ..Default::default()
            });
        }
        let rolling = game.state();
        assert!(
            rolling.cars[3].slip < 0.5 && rolling.cars[3].impact == 0.0,
            "{:?}",
            rolling.cars[3]
        );
        // Ranks are a permutation of 1..=4.
        let mut ranks: Vec<u32> = s.cars.iter().map(|c| c.rank).collect();
        ranks.sort();
        assert_eq!(ranks, [1, 2, 3, 4]);
    }

    #[test]
    fn a_local_race_ends_with_every_car_classified() {
        // One lap of the ring: the autopilot finishes; the player who never drives
        // (standing on its grid slot, off the line) is classified behind it when the finish
        // timeout runs out.
        let mut game = LocalGame::new(&ring(), "hatch", 1, 1).unwrap();
        let mut ticks = 0;
        while game.state().phase != "over" {
            game.step(DriverInput::default());
            ticks += 1;
            assert!(
                ticks < 400 * TICK_HZ,
                "not over in 400 s: {:?}",
                game.state()
            );
        }
        let s = game.state();
        assert_eq!(s.results.len(), 2);
        assert_eq!(
            (s.results[0].name.as_str(), s.results[0].finished),
            ("Autopilot 1", true)
        );
        assert_eq!(s.results[0].total_s, s.results[0].best_lap_s);
        assert_eq!(
            (s.results[1].name.as_str(), s.results[1].finished),
            ("You", false)
        );
    }

    #[test]
    fn a_car_steered_into_the_wall_knocks() {
        // The ring's grid is a few metres from its wall: a second flat out, then a little
        // left, and the 917 meets it within 5 s of Go, at 20 km/h or so.
        let mut game = LocalGame::new(&ring(), "p917", 0, 1).unwrap();
        for _ in 0..3 * TICK_HZ {
            game.step(DriverInput::default());
        }
        let mut knock = None;
        let mut speed_before = 0.0;
        for t in 0..5 * TICK_HZ {
            let steering = if t < TICK_HZ { 0.0 } else { 0.15 };
            game.step(DriverInput {
                throttle: 1.0,
                steering,
                ..Default::default()
            });
            let me = &game.state().cars[0];
            if t < TICK_HZ {
                // Accelerating hard is no knock (a few m/s a second, not per tick).
                assert_eq!(me.impact, 0.0, "{me:?}");
            }
            if me.impact > 1.0 {
                knock = Some(me.impact);
                break;
            }
            speed_before = me.speed_kmh / 3.6;
        }
        let knock = knock.expect("the wall was met");
        // At most a full bounce: the velocity it came in with, reversed.
        assert!(
            knock <= 2.0 * speed_before + 0.5,
            "{knock} m/s at {speed_before} m/s"
        );
    }

    #[test]
    fn the_autopilot_drives_the_players_car_round_the_proving_ground() {
        let pad = track("proving_ground");
        let mut game = LocalGame::new(&pad, "p917", 1, 1).unwrap();
        game.set_autopilot(true);
        let mut ticks = 0;
        while game.state().phase != "over" {
            // What a person would give is ignored.
            game.step(DriverInput {
                brake: 1.0,
                ..Default::default()
            });
            ticks += 1;
            assert!(
                ticks < 120 * TICK_HZ,
                "not over in 120 s: {:?}",
                game.state()
            );
        }
        let s = game.state();
        println!(
            "proving ground, 1 lap: over after {:.1} s",
            ticks as f64 / 120.0
        );
        assert!(s.results.iter().all(|r| r.finished), "{:?}", s.results);
        assert!(s.results.iter().any(|r| r.name == "You"));
        // Take it back: the inputs count again.
        game.set_autopilot(false);
        assert!(!game.autopilot());
    }

    #[test]
    fn an_autopilot_gets_round_a_player_standing_on_the_skidpad_circle() {
        // The proving ground's line is a circle: the grid stands in a corner. The player
        // stays put on it; the autopilot must still finish its lap.
        let pad = track("proving_ground");
        let mut game = LocalGame::new(&pad, "p917", 1, 1).unwrap();
        for t in 0..90 * TICK_HZ {
            game.step(DriverInput::default());
            let s = game.state();
            if let Some(r) = s.results.iter().find(|r| r.name == "Autopilot 1")
                && r.finished
            {
                println!("the autopilot finished after {:.1} s", t as f64 / 120.0);
                return;
            }
        }
        panic!("the autopilot did not finish: {:?}", game.state().results);
    }

    #[test]
    fn more_opponents_than_the_grid_holds_are_cut_to_fit_and_said() {
        // Regression: the menu's default of 5 opponents on the long road (4 grid slots)
        // failed the first race with "6 cars for 4 grid slots".
        let road = track("long_road");
        let slots = road.start_slots.len() as u32;
        assert_eq!(max_opponents(&road), slots - 1);
        let game = LocalGame::new(&road, "p917", 5, 1).unwrap();
        let s = game.state();
        assert_eq!(s.cars.len() as u32, slots);
        let notice = s.message.expect("the cut is said");
        assert!(
            notice.contains(&format!("racing {}, not 5", slots - 1)),
            "{notice}"
        );
        // Within the grid: no notice.
        let game = LocalGame::new(&ring(), "p917", 5, 1).unwrap();
        assert_eq!(game.state().message, None);
    }

    #[test]
    fn a_race_that_is_over_holds_still_behind_the_results() {
        // Regression: the results screen lay over a race that kept driving.
        let mut game = LocalGame::new(&ring(), "hatch", 1, 1).unwrap();
        let mut ticks = 0;
        while game.state().phase != "over" {
            game.step(DriverInput::default());
            ticks += 1;
            assert!(ticks < 400 * TICK_HZ, "not over in 400 s");
        }
        let before = game.state();
        for _ in 0..TICK_HZ {
            game.step(DriverInput {
                throttle: 1.0,
                ..Default::default()
            });
        }
        let after = game.state();
        assert_eq!(after.tick, before.tick);
        assert_eq!(
            after.cars.iter().map(|c| c.position).collect::<Vec<_>>(),
            before.cars.iter().map(|c| c.position).collect::<Vec<_>>()
        );
    }

    #[test]
    fn driving_the_wrong_way_is_warned() {
        // The ring's grid faces along the line: turned round and driven, the car is warned
        // within the rules' wrong-way time; turned back, the warning goes.
        let mut game = LocalGame::new(&ring(), "p917", 0, 1).unwrap();
        for _ in 0..3 * TICK_HZ {
            game.step(DriverInput::default());
        }
        assert!(!game.state().wrong_way);
        // Reverse gear backs the car along the line the wrong way: above the rules' 3 m/s
        // for their 1.5 s.
        game.step(DriverInput {
            shift: -1,
            ..Default::default()
        });
        assert_eq!(game.state().cars[0].gear, -1);
        let mut warned = false;
        for _ in 0..8 * TICK_HZ {
            game.step(DriverInput {
                throttle: 0.6,
                ..Default::default()
            });
            if game.state().wrong_way {
                warned = true;
                break;
            }
        }
        assert!(warned, "{:?}", game.state().cars[0]);
        // Forward again: stopped, out of reverse, and driven along the line, the warning
        // goes as soon as it moves forward.
        while game.state().cars[0].speed_kmh > 1.0 {
            game.step(DriverInput {
                brake: 1.0,
                ..Default::default()
            });
        }
        game.step(DriverInput {
            shift: 1,
            ..Default::default()
        });
        let mut cleared = false;
        for _ in 0..8 * TICK_HZ {
            game.step(DriverInput {
                throttle: 0.6,
                ..Default::default()
            });
            if !game.state().wrong_way {
                cleared = true;
                break;
            }
        }
        assert!(cleared, "{:?}", game.state().cars[0]);
    }

    #[test]
    fn a_local_race_is_recorded_and_races_again_to_the_bit() {
        // The player drives by hand, hands the car to the autopilot and takes it back:
        // every input and change is in the replay, which verifies as the server would.
        let (_, bytes) = sim_core::track::BUILTIN_TRACKS
            .iter()
            .find(|(n, _)| *n == "proving_ground")
            .unwrap();
        let pad = track("proving_ground");
        let file = TrackRef {
            name: "proving_ground".into(),
            digest: sim_core::track::file_digest(bytes),
        };
        let mut game = LocalGame::new(&pad, "hatch", 1, 1).unwrap();
        game.record(file, "Ada", 1_800_000_000);
        let mut t = 0u64;
        while game.state().phase != "over" {
            if t == 6 * TICK_HZ as u64 {
                game.set_autopilot(true);
            }
            if t == 12 * TICK_HZ as u64 {
                game.set_autopilot(false);
            }
            let steering = ((t / 40) % 9) as f32 / 8.0 - 0.5;
            game.step(DriverInput {
                throttle: 0.7,
                steering,
                shift: i8::from(t == 700),
                ..Default::default()
            });
            t += 1;
            assert!(t < 400 * TICK_HZ as u64, "not over in 400 s");
        }
        let replay = game.replay().unwrap();
        assert_eq!(replay.cars[1].name, "Ada");
        assert_eq!(replay.changes.len(), 2, "{:?}", replay.changes);
        let back = Replay::decode(&replay.encode()).unwrap();
        let cars = sim_core::replay::builtin_cars(&back).unwrap();
        let verified = sim_core::replay::verify(&back, &pad, back.track.digest, &cars).unwrap();
        assert_eq!(verified.ticks, game.grid().tick());
    }

    #[test]
    fn a_ghost_of_the_same_lap_drives_where_the_player_does_and_braking_falls_behind_it() {
        // The autopilot's lap alone on the proving ground, recorded; raced again by the
        // same autopilot from the same slot, the player is where the ghost is, to the bit,
        // and level with it; braking, the player falls behind by the time it loses.
        let (_, bytes) = sim_core::track::BUILTIN_TRACKS
            .iter()
            .find(|(n, _)| *n == "proving_ground")
            .unwrap();
        let pad = track("proving_ground");
        let digest = sim_core::track::file_digest(bytes);
        let file = TrackRef {
            name: "proving_ground".into(),
            digest,
        };
        let mut first = LocalGame::new(&pad, "p917", 0, 1).unwrap();
        first.record(file, "Ada", 0);
        first.set_autopilot(true);
        while first.state().phase != "over" {
            first.step(DriverInput::default());
        }
        let replay = std::sync::Arc::new(first.replay().unwrap());
        let cars = sim_core::replay::builtin_cars(&replay).unwrap();
        let mut player = sim_core::replay::Replayer::new(replay, &pad, digest, &cars).unwrap();
        let ghost = Ghost::best_lap(&mut player, None).unwrap();
        assert_eq!(ghost.name, "Ada");

        let mut game = LocalGame::new(&pad, "p917", 0, 1).unwrap();
        game.set_ghost(ghost);
        game.set_autopilot(true);
        for _ in 0..13 * TICK_HZ {
            game.step(DriverInput::default());
        }
        let s = game.state();
        let g = s.ghost.clone().unwrap();
        assert_eq!(g.position, s.cars[0].position);
        assert_eq!(g.delta_s, Some(0.0));
        // Two seconds of braking: behind, by more than a second.
        game.set_autopilot(false);
        for _ in 0..2 * TICK_HZ {
            game.step(DriverInput {
                brake: 1.0,
                ..Default::default()
            });
        }
        let behind = game.state().ghost.unwrap().delta_s.unwrap();
        assert!((1.0..3.0).contains(&behind), "{behind}");
    }

    #[test]
    fn an_unknown_car_is_a_clear_error() {
        let err = LocalGame::new(&ring(), "tractor", 1, 1).err().unwrap();
        assert!(err.contains("tractor") && err.contains("p917"), "{err}");
    }
}
