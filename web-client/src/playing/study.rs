//! A run of an experiment in the browser (the `?experiment=NAME` mode): sim-core's
//! [`Run`] (the scene, its traffic and events, the condition's motor impairment and the
//! detection task) driven by the participant's controls, recorded as a replay that names the
//! study, to send to the server. Pure logic, so it is tested natively; the page steps it at
//! 120 Hz and draws the condition's visual impairment over the picture.

use crate::game::{Watch, grid_state};
use crate::hud::HudState;
use crate::telemetry::Trace;
use serde::Serialize;
use sim_core::blueprint::{BUILTIN_CARS, builtin_car};
use sim_core::experiment::{Experiment, Run, RunResults, file::Visual, parse};
use sim_core::input::DriverInput;
use sim_core::race::Driver;
use sim_core::replay::{Replay, TrackRef};
use sim_core::tick::{Tick, seconds};
use sim_core::track::Track;

/// Where the participant sees things: the condition's visual impairment, the screen's size and
/// distance, and the detection task's stimulus when one is up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ParticipantView {
    pub visual: Visual,
    pub screen_width_cm: f32,
    pub viewing_distance_cm: f32,
    pub stimulus: Option<StimulusRow>,
}

impl ParticipantView {
    /// Pixels from the centre of a picture `width_px` wide (as wide as the screen the
    /// experiment states) to `deg` degrees of visual angle from it.
    pub fn px_at(&self, deg: f32, width_px: f32) -> f32 {
        let cm = self.viewing_distance_cm * deg.to_radians().tan();
        cm / self.screen_width_cm.max(1.0) * width_px
    }
}

/// The detection task's stimulus as the page shows it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StimulusRow {
    pub eccentricity_deg: f32,
    pub left: bool,
    /// Where it is across the picture, 0 (left edge) to 1, at half its height.
    pub x: f32,
}

/// What the HUD shows of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudyRow {
    pub experiment: String,
    pub title: String,
    pub instructions: String,
    pub condition: String,
    pub participant: String,
    /// The participant has started the run (it holds still on its instructions until then).
    pub started: bool,
    pub elapsed_s: f64,
    pub duration_s: f64,
    /// The speed limit now, km/h (0: none).
    pub limit_kmh: f32,
    /// The detection task: stimuli shown so far, answers given, the one up now.
    pub stimuli: usize,
    pub answers: usize,
    pub stimulus: Option<StimulusRow>,
    pub over: bool,
}

/// One run of experiment `name` by `participant`.
pub struct StudyGame {
    run: Run,
    name: String,
    participant: String,
    watch: Watch,
    trace: Trace,
    names: Vec<String>,
    /// The participant answered the detection task: the tick that takes it.
    answer: Option<Tick>,
    started: bool,
}

impl StudyGame {
    /// Experiment `name` from its file's text `source` (as the server gives it), under
    /// `condition`, driven by `participant`, on `track` (the experiment's, whose file is
    /// `file`), recorded at `recorded_at` (seconds since 1970).
    pub fn new(
        name: &str,
        source: &str,
        condition: &str,
        participant: &str,
        track: &Track,
        file: TrackRef,
        recorded_at: u64,
    ) -> Result<StudyGame, String> {
        let participant = sim_core::protocol::clean_name(participant)
            .map_err(|e| format!("the participant's id: {e}"))?;
        let cars: Vec<&str> = BUILTIN_CARS.iter().map(|(n, _)| *n).collect();
        // Only `file`'s track is known: an experiment on another is refused, naming it.
        let e: Experiment = parse(&format!("{name}.toml"), source, &[&file.name], &cars)?;
        let car = builtin_car(&e.car)?;
        let traffic = builtin_car(&e.traffic.car)?;
        let mut run = Run::new(
            &e,
            condition,
            Driver::Controls(DriverInput::default()),
            track,
            &car,
            &traffic,
        )?;
        run.record(file, &participant, recorded_at);
        let me = run.participant();
        let mut trace = Trace::default();
        trace.follow(Some(me), run.grid().race().go());
        let names = run.names(&participant);
        Ok(StudyGame {
            run,
            name: name.to_string(),
            participant,
            watch: Watch::default(),
            trace,
            names,
            answer: None,
            started: false,
        })
    }

    /// The participant has read the instructions: the run goes.
    pub fn start(&mut self) {
        self.started = true;
    }

    pub fn started(&self) -> bool {
        self.started
    }

    /// The participant answered the detection task (a key, a button) `later` ticks on from
    /// the tick the run stands at (the page's frames come seldom; a key's moment falls
    /// between them). A second answer before the first is taken is the same press.
    pub fn answer(&mut self, later: Tick) {
        if self.started && self.answer.is_none() {
            self.answer = Some(self.run.grid().tick() + later);
        }
    }

    /// One 120 Hz tick with the participant's controls (the handbrake's key and button
    /// answer the detection task, so the car gets no handbrake). Nothing before the start
    /// or after the end.
    pub fn step(&mut self, input: DriverInput) {
        if !self.started || self.run.is_over() {
            return;
        }
        let me = self.run.participant();
        let input = DriverInput {
            handbrake: 0.0,
            ..input.sanitized()
        };
        self.run.grid_mut().set_driver(me, Driver::Controls(input));
        if self.answer.is_some_and(|t| t <= self.run.grid().tick()) {
            self.answer = None;
            self.run.answer();
        }
        self.run.step();
        self.watch.stepped(self.run.grid());
        self.trace.sample(self.run.grid());
    }

    pub fn run(&self) -> &Run {
        &self.run
    }

    pub fn is_over(&self) -> bool {
        self.run.is_over()
    }

    /// The run so far as a replay that names the study.
    pub fn replay(&self) -> Replay {
        self.run
            .replay(&self.name)
            .expect("recorded from the start")
    }

    /// The measures so far.
    pub fn results(&self) -> RunResults {
        self.run.results()
    }

    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// What the participant sees of the condition and the task.
    pub fn view(&self) -> ParticipantView {
        let e = self.run.experiment();
        let mut view = ParticipantView {
            visual: self.run.condition().visual,
            screen_width_cm: e.display.screen_width_cm,
            viewing_distance_cm: e.display.viewing_distance_cm,
            stimulus: None,
        };
        view.stimulus = self.run.stimulus_now().map(|s| {
            let off = view.px_at(s.eccentricity_deg, 1.0);
            StimulusRow {
                eccentricity_deg: s.eccentricity_deg,
                left: s.left,
                x: if s.left { 0.5 - off } else { 0.5 + off },
            }
        });
        view
    }

    /// What the HUD shows.
    pub fn state(&self) -> HudState {
        let grid = self.run.grid();
        let e = self.run.experiment();
        let me = self.run.participant();
        let followed = grid.cars().iter().position(|c| c.id == me).unwrap_or(0);
        let tick = grid.tick();
        let over = self.run.is_over();
        let row = StudyRow {
            experiment: self.name.clone(),
            title: e.title.clone(),
            instructions: e.instructions.trim().to_string(),
            condition: self.run.condition().name.clone(),
            participant: self.participant.clone(),
            started: self.started,
            elapsed_s: seconds(self.run.elapsed()),
            duration_s: e.duration_s,
            limit_kmh: (self.run.limit() * 3.6 * 10.0).round() / 10.0,
            stimuli: self.run.stimuli().iter().filter(|s| s.onset < tick).count(),
            answers: self.run.answers().len(),
            stimulus: self.view().stimulus,
            over,
        };
        let base = grid_state(grid, &self.names, &self.watch, followed, "study");
        HudState {
            phase: if over { "over" } else { base.phase },
            // A run has no race to classify.
            results: Vec::new(),
            laps: 0,
            study: Some(row),
            ..base
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_core::experiment::rerun;
    use sim_core::tick::TICK_HZ;
    use sim_core::track::builtin_track;

    /// A short car-following run with the detection task: the lead brakes 8 s in.
    const SHORT: &str = r#"
title = "Short"
track = "long_road"
car = "hatch"
duration_s = 14
instructions = "Follow the car ahead."
[traffic]
cars = [{ name = "lead", ahead_m = 40, desired_kmh = 60 }]
[[events]]
name = "lead brakes"
when = { kind = "time", s = 8 }
do = { kind = "lead_brakes", decel_m_s2 = 6, to_kmh = 20 }
[detection]
eccentricities_deg = [10]
interval_s = [3, 4]
[[conditions]]
name = "baseline"
[[conditions]]
name = "narrow"
visual = { field_deg = 12, contrast = 0.7 }
motor = { delay_ms = 100 }
"#;

    fn game(condition: &str) -> (StudyGame, Track, u64) {
        let track = builtin_track("long_road").unwrap();
        let bytes = sim_core::track::BUILTIN_TRACKS
            .iter()
            .find(|(n, _)| *n == "long_road")
            .unwrap()
            .1;
        let digest = sim_core::track::file_digest(bytes);
        let file = TrackRef {
            name: "long_road".into(),
            digest,
        };
        let g = StudyGame::new("short", SHORT, condition, "P7", &track, file, 0).unwrap();
        (g, track, digest)
    }

    #[test]
    fn a_run_holds_on_its_instructions_until_started_and_its_replay_verifies_with_its_answers() {
        let (mut g, track, digest) = game("narrow");
        let s = g.state();
        let row = s.study.as_ref().unwrap();
        assert_eq!(
            (s.mode, row.started, row.instructions.as_str()),
            ("study", false, "Follow the car ahead.")
        );
        let tick = s.tick;
        g.step(DriverInput::default());
        g.answer(0);
        assert_eq!(g.state().tick, tick, "nothing moves before the start");
        g.start();
        let throttle = DriverInput {
            throttle: 0.4,
            handbrake: 1.0,
            ..Default::default()
        };
        // The participant answers each stimulus 0.5 s after it shows (the handbrake's key),
        // the key's moment 24 ticks past the tick the page stood at when it came.
        let mut answered = 0;
        while !g.is_over() {
            let up = g.view().stimulus;
            if let Some(st) = up {
                assert!(
                    (st.x - 0.5).abs() > 0.1,
                    "10 degrees is off the centre: {st:?}"
                );
            }
            let onset = g
                .run()
                .stimuli()
                .iter()
                .any(|s| s.onset + u64::from(TICK_HZ) / 2 - 24 == g.run().grid().tick());
            if onset {
                g.answer(24);
                answered += 1;
            }
            g.step(throttle);
        }
        let s = g.state();
        assert_eq!(s.phase, "over");
        let row = s.study.unwrap();
        assert!(answered >= 2 && row.answers == answered, "{row:?}");
        assert!((row.elapsed_s - 14.0).abs() < 0.01, "{row:?}");
        // The handbrake never reached the car: it answered.
        let me = g.run().participant();
        assert_eq!(
            g.run().grid().world().vehicle(me).unwrap().input.handbrake,
            0.0
        );
        // Raced again as the server does: the same measures, answers and all.
        let replay = Replay::decode(&g.replay().encode()).unwrap();
        let study = replay.study.clone().unwrap();
        assert_eq!(
            (study.participant.as_str(), study.condition.as_str()),
            ("P7", "narrow")
        );
        let e = parse("short.toml", SHORT, &["long_road"], &["hatch"]).unwrap();
        let hatch = builtin_car("hatch").unwrap();
        let again = rerun(&e, &replay, &track, digest, &hatch, &hatch).unwrap();
        assert_eq!(again, g.results());
        let d = again.detection.unwrap();
        assert_eq!(d.drt_hits as usize, answered, "{d:?}");
        assert!((d.drt_mean_rt_s.unwrap() - 0.5).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn the_view_puts_a_stimulus_where_its_visual_angle_says() {
        let (g, _, _) = game("narrow");
        let v = g.view();
        assert_eq!(v.visual.field_deg, 12.0);
        // The default screen: 53 cm wide at 65 cm. 10 degrees out is 65 tan 10 = 11.46 cm,
        // 0.2162 of the width.
        assert!(
            (v.px_at(10.0, 1.0) - 0.2162).abs() < 1e-3,
            "{}",
            v.px_at(10.0, 1.0)
        );
        assert!((v.px_at(0.0, 960.0)).abs() < 1e-6);
    }

    #[test]
    fn an_unknown_condition_or_a_bad_participant_id_is_refused() {
        let track = builtin_track("long_road").unwrap();
        let file = TrackRef {
            name: "long_road".into(),
            digest: 0,
        };
        let e = StudyGame::new("short", SHORT, "drunk", "P7", &track, file.clone(), 0)
            .err()
            .unwrap();
        assert!(e.contains("no condition called `drunk`"), "{e}");
        let e = StudyGame::new("short", SHORT, "baseline", "", &track, file.clone(), 0)
            .err()
            .unwrap();
        assert!(e.contains("participant"), "{e}");
        let e = StudyGame::new("short", "track = 3", "baseline", "P7", &track, file, 0)
            .err()
            .unwrap();
        assert!(e.contains("short.toml:1:"), "{e}");
    }
}
