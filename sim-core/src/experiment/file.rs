//! The experiment file: a TOML document a researcher writes (the schema is
//! `docs/experiments.md`). Every field has a default but the track; an error names the
//! file, the line and column, and the field.

use serde::{Deserialize, Serialize};

/// Most events an experiment may script.
pub const MAX_EVENTS: usize = 200;
/// Most traffic cars an experiment may place or ask for by density.
pub const MAX_TRAFFIC: usize = 64;
/// Most conditions an experiment may have.
pub const MAX_CONDITIONS: usize = 32;
/// Largest experiment file, bytes.
pub const MAX_FILE_BYTES: usize = 256 * 1024;

/// One experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Shown to the participant before the run and in the lists.
    #[serde(default)]
    pub title: String,
    /// A track the server has (`long_road`, `ring`, ...).
    pub track: String,
    /// The participant's car: a blueprint the server has (`hatch`, `p917`).
    #[serde(default = "default_car")]
    pub car: String,
    /// The sun's time of day, hours (0 to 24).
    #[serde(default = "default_time_of_day")]
    pub time_of_day: f32,
    /// Shown to the participant before the run: what to do.
    #[serde(default)]
    pub instructions: String,
    /// The run ends this long after the start, s, or at `distance_m`, whichever comes first.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// The run ends once the participant has driven this far along the road, m (0: no limit).
    #[serde(default)]
    pub distance_m: f64,
    #[serde(default)]
    pub road: Road,
    #[serde(default)]
    pub participant: Participant,
    #[serde(default)]
    pub traffic: TrafficPlan,
    #[serde(default)]
    pub events: Vec<Event>,
    /// At least one; with none given, one called `baseline` without impairments.
    #[serde(default = "default_conditions")]
    pub conditions: Vec<Condition>,
    /// The screen the participant sits at, for visual angles.
    #[serde(default)]
    pub display: Display,
    /// A peripheral detection task during the run.
    #[serde(default)]
    pub detection: Option<Detection>,
}

/// The road's lanes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Road {
    /// Lanes each way.
    #[serde(default = "one")]
    pub lanes: u8,
    /// Width of a lane, m.
    #[serde(default = "default_lane_width")]
    pub lane_width: f32,
    /// Traffic drives both ways: the drive line is the road's centre and everyone keeps
    /// right. One-way, the lanes lie each side of the line, the rightmost first.
    #[serde(default = "yes")]
    pub two_way: bool,
    /// The speed limit at the start, km/h (0: none).
    #[serde(default = "default_limit")]
    pub speed_limit_kmh: f32,
}

/// Where the participant starts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Participant {
    /// Distance along the drive line from its first knot, m.
    #[serde(default = "default_start")]
    pub start_m: f64,
    /// Lane, 0 the rightmost.
    #[serde(default)]
    pub lane: u8,
}

/// The traffic: cars placed by name, and more by density.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrafficPlan {
    /// Cars per km driving the participant's way, placed at random over `span_m` ahead.
    #[serde(default)]
    pub per_km: f32,
    /// Oncoming cars per km (a two-way road), over `span_m` ahead.
    #[serde(default)]
    pub oncoming_per_km: f32,
    /// How far ahead of the participant density traffic is placed, m.
    #[serde(default = "default_span")]
    pub span_m: f64,
    /// Desired speed of density traffic, km/h, and its standard deviation between cars.
    #[serde(default = "default_desired")]
    pub desired_kmh: f32,
    #[serde(default = "default_spread")]
    pub spread_kmh: f32,
    /// Time gap density traffic keeps, s.
    #[serde(default = "default_headway")]
    pub headway_s: f32,
    /// Seed of the placement and the speeds: the same seed, the same traffic.
    #[serde(default)]
    pub seed: u64,
    /// The blueprint of traffic cars.
    #[serde(default = "default_car")]
    pub car: String,
    #[serde(default)]
    pub cars: Vec<PlacedCar>,
}

/// A traffic car put where the script needs it (the lead car, a parked car that pulls out).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacedCar {
    /// What events call it.
    pub name: String,
    /// How far ahead of the participant it starts, m (negative: behind).
    pub ahead_m: f64,
    /// Lane, 0 the rightmost of its way.
    #[serde(default)]
    pub lane: u8,
    #[serde(default)]
    pub oncoming: bool,
    /// It waits at the roadside (a lane's width right of its lane) until an event sends it.
    #[serde(default)]
    pub parked: bool,
    /// Its desired speed, km/h (default: the traffic's).
    #[serde(default)]
    pub desired_kmh: Option<f32>,
    /// Its time gap, s (default: the traffic's).
    #[serde(default)]
    pub headway_s: Option<f32>,
}

/// Something that happens during the run, once.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// How the results name it.
    pub name: String,
    pub when: Trigger,
    #[serde(rename = "do")]
    pub action: Action,
}

/// When an event happens.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Trigger {
    /// This long after the start, s.
    Time { s: f64 },
    /// Once the participant has driven this far from where it started, m.
    Distance { m: f64 },
    /// Once the participant is within `radius_m` of the point (world metres, x east and y
    /// north).
    Position { x: f64, y: f64, radius_m: f64 },
}

/// What an event does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Action {
    /// A traffic car (by default the one ahead of the participant in its lane) brakes at
    /// `decel_m_s2` down to `to_kmh`, then drives on.
    LeadBrakes {
        #[serde(default = "default_decel")]
        decel_m_s2: f32,
        #[serde(default)]
        to_kmh: f32,
        #[serde(default)]
        car: Option<String>,
    },
    /// A parked car pulls out into its lane.
    PullOut { car: String },
    /// A car appears standing in the participant's lane (or `lane`) `ahead_m` ahead.
    Obstacle {
        car: String,
        #[serde(default = "default_obstacle_ahead")]
        ahead_m: f64,
        #[serde(default)]
        lane: Option<u8>,
    },
    /// The speed limit is now `kmh` (0: none), for the traffic and the measures.
    SpeedLimit { kmh: f32 },
}

/// One of the experiment's conditions: what it does to the participant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    pub name: String,
    /// Shown in the results; not to the participant.
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub motor: Motor,
    #[serde(default)]
    pub visual: Visual,
}

/// A condition's impairment of the driver's inputs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Every input reaches the car this late, ms (at most 2000).
    #[serde(default)]
    pub delay_ms: f32,
    /// Steering gain (1: unchanged).
    #[serde(default = "one_f32")]
    pub steering_gain: f32,
    /// Standard deviation of steering noise, in steering input (1: full lock).
    #[serde(default)]
    pub steering_noise: f32,
    /// Its correlation time, s.
    #[serde(default = "default_noise_time")]
    pub noise_time_s: f32,
}

impl Default for Motor {
    fn default() -> Self {
        Motor {
            delay_ms: 0.0,
            steering_gain: 1.0,
            steering_noise: 0.0,
            noise_time_s: default_noise_time(),
        }
    }
}

/// A condition's impairment of what the participant sees (drawn by the browser).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Visual {
    /// Radius of the clear visual field, degrees of visual angle from the centre of the
    /// screen (0: unrestricted); outside it the picture fades to black over 5 degrees.
    #[serde(default)]
    pub field_deg: f32,
    /// Blur, standard deviation in minutes of arc (0: none).
    #[serde(default)]
    pub blur_arcmin: f32,
    /// Contrast kept, 0 to 1 (0 is taken as 1: unchanged).
    #[serde(default)]
    pub contrast: f32,
    /// Frames the picture is shown late (0: none).
    #[serde(default)]
    pub latency_frames: u32,
}

/// The screen the participant sits at.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Display {
    /// Width of the picture on the screen, cm.
    #[serde(default = "default_screen_width")]
    pub screen_width_cm: f32,
    /// Eye to screen, cm.
    #[serde(default = "default_viewing_distance")]
    pub viewing_distance_cm: f32,
}

impl Default for Display {
    fn default() -> Self {
        Display {
            screen_width_cm: default_screen_width(),
            viewing_distance_cm: default_viewing_distance(),
        }
    }
}

/// A peripheral detection task (ISO 17488's detection response task, the visual variant).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Detection {
    /// Eccentricities the stimulus is shown at, degrees of visual angle from the centre,
    /// drawn at random for each.
    #[serde(default = "default_eccentricities")]
    pub eccentricities_deg: Vec<f32>,
    /// The next stimulus comes this long after the last one, drawn evenly between the two, s.
    #[serde(default = "default_interval")]
    pub interval_s: [f32; 2],
    /// How long a stimulus stays up, s (ISO 17488: 1 s or until answered).
    #[serde(default = "one_f32")]
    pub shown_s: f32,
    /// Answers later than this after the onset are misses, s (ISO 17488: 2.5 s).
    #[serde(default = "default_answer")]
    pub answer_s: f32,
    /// Answers sooner than this after the onset are too early to be a response, s (0.1 s).
    #[serde(default = "default_too_soon")]
    pub too_soon_s: f32,
}

impl Default for Road {
    fn default() -> Self {
        Road {
            lanes: 1,
            lane_width: default_lane_width(),
            two_way: true,
            speed_limit_kmh: default_limit(),
        }
    }
}

impl Default for Participant {
    fn default() -> Self {
        Participant {
            start_m: default_start(),
            lane: 0,
        }
    }
}

impl Default for TrafficPlan {
    fn default() -> Self {
        TrafficPlan {
            per_km: 0.0,
            oncoming_per_km: 0.0,
            span_m: default_span(),
            desired_kmh: default_desired(),
            spread_kmh: default_spread(),
            headway_s: default_headway(),
            seed: 0,
            car: default_car(),
            cars: Vec::new(),
        }
    }
}

fn default_car() -> String {
    "hatch".into()
}
fn default_time_of_day() -> f32 {
    14.0
}
fn default_duration() -> f64 {
    300.0
}
fn default_conditions() -> Vec<Condition> {
    vec![Condition {
        name: "baseline".into(),
        description: String::new(),
        motor: Motor::default(),
        visual: Visual::default(),
    }]
}
fn one() -> u8 {
    1
}
fn one_f32() -> f32 {
    1.0
}
fn yes() -> bool {
    true
}
fn default_lane_width() -> f32 {
    3.5
}
fn default_limit() -> f32 {
    80.0
}
fn default_start() -> f64 {
    50.0
}
fn default_span() -> f64 {
    3000.0
}
fn default_desired() -> f32 {
    80.0
}
fn default_spread() -> f32 {
    5.0
}
fn default_headway() -> f32 {
    1.5
}
fn default_decel() -> f32 {
    6.0
}
fn default_obstacle_ahead() -> f64 {
    80.0
}
fn default_noise_time() -> f32 {
    0.5
}
fn default_screen_width() -> f32 {
    53.0
}
fn default_viewing_distance() -> f32 {
    65.0
}
fn default_eccentricities() -> Vec<f32> {
    vec![10.0, 20.0, 30.0]
}
fn default_interval() -> [f32; 2] {
    [3.0, 5.0]
}
fn default_answer() -> f32 {
    2.5
}
fn default_too_soon() -> f32 {
    0.1
}

impl Experiment {
    /// A digest of everything the experiment says (of its canonical JSON): a replay names
    /// the experiment it is a run of by its name and this.
    pub fn digest(&self) -> u64 {
        let json = serde_json::to_string(self).expect("an experiment always serializes");
        crate::track::file_digest(json.as_bytes())
    }

    /// The condition called `name`.
    pub fn condition(&self, name: &str) -> Option<&Condition> {
        self.conditions.iter().find(|c| c.name == name)
    }

    /// The placed traffic car called `name`, and its index among them.
    pub fn placed(&self, name: &str) -> Option<(usize, &PlacedCar)> {
        self.traffic
            .cars
            .iter()
            .enumerate()
            .find(|(_, c)| c.name == name)
    }

    /// What is wrong with the experiment beyond its syntax, each with the path of the field
    /// (`events[2].do.car`) and what is wrong with it; `tracks` and `cars` are the names the
    /// server has.
    pub fn problems(&self, tracks: &[&str], cars: &[&str]) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let mut bad = |path: String, what: String| out.push((path, what));
        if !tracks.contains(&self.track.as_str()) {
            bad(
                "track".into(),
                format!(
                    "no track called `{}` (there are: {})",
                    self.track,
                    tracks.join(", ")
                ),
            );
        }
        for (path, car) in [("car", &self.car), ("traffic.car", &self.traffic.car)] {
            if !cars.contains(&car.as_str()) {
                bad(
                    path.into(),
                    format!("no car called `{car}` (there are: {})", cars.join(", ")),
                );
            }
        }
        if !(0.0..=24.0).contains(&self.time_of_day) {
            bad(
                "time_of_day".into(),
                "must be between 0 and 24 hours".into(),
            );
        }
        if !(self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            bad(
                "duration_s".into(),
                "must be above 0 and at most 3600 s".into(),
            );
        }
        if self.distance_m.is_nan() || self.distance_m < 0.0 {
            bad("distance_m".into(), "must not be negative".into());
        }
        let road = &self.road;
        if road.lanes == 0 || road.lanes > 3 {
            bad("road.lanes".into(), "must be 1, 2 or 3 each way".into());
        }
        if !(2.5..=5.0).contains(&road.lane_width) {
            bad(
                "road.lane_width".into(),
                "must be between 2.5 and 5 m".into(),
            );
        }
        if !(road.speed_limit_kmh >= 0.0 && road.speed_limit_kmh <= 300.0) {
            bad(
                "road.speed_limit_kmh".into(),
                "must be between 0 and 300 km/h".into(),
            );
        }
        if self.participant.lane >= road.lanes.max(1) {
            bad(
                "participant.lane".into(),
                format!(
                    "the road has {} lane(s) each way, counted from 0",
                    road.lanes
                ),
            );
        }
        let t = &self.traffic;
        for (path, v) in [
            ("traffic.per_km", t.per_km),
            ("traffic.oncoming_per_km", t.oncoming_per_km),
        ] {
            if !(0.0..=60.0).contains(&v) {
                bad(path.into(), "must be between 0 and 60 cars per km".into());
            }
        }
        if t.oncoming_per_km > 0.0 && !road.two_way {
            bad(
                "traffic.oncoming_per_km".into(),
                "a one-way road has no oncoming traffic".into(),
            );
        }
        if !(t.span_m >= 0.0 && t.span_m <= 20_000.0) {
            bad(
                "traffic.span_m".into(),
                "must be between 0 and 20000 m".into(),
            );
        }
        if !(t.desired_kmh > 0.0 && t.desired_kmh <= 250.0) {
            bad(
                "traffic.desired_kmh".into(),
                "must be above 0 and at most 250 km/h".into(),
            );
        }
        if !(t.headway_s > 0.2 && t.headway_s <= 10.0) {
            bad(
                "traffic.headway_s".into(),
                "must be above 0.2 and at most 10 s".into(),
            );
        }
        let density = ((t.per_km + t.oncoming_per_km) as f64 * t.span_m / 1000.0).round() as usize;
        if density + t.cars.len() > MAX_TRAFFIC {
            bad(
                "traffic".into(),
                format!(
                    "at most {MAX_TRAFFIC} traffic cars (density times span, and the placed cars)"
                ),
            );
        }
        for (k, c) in t.cars.iter().enumerate() {
            if c.name.trim().is_empty() {
                bad(
                    format!("traffic.cars[{k}].name"),
                    "must not be empty".into(),
                );
            }
            if t.cars[..k].iter().any(|o| o.name == c.name) {
                bad(
                    format!("traffic.cars[{k}].name"),
                    format!("a second car called `{}`", c.name),
                );
            }
            if c.lane >= road.lanes.max(1) {
                bad(
                    format!("traffic.cars[{k}].lane"),
                    format!(
                        "the road has {} lane(s) each way, counted from 0",
                        road.lanes
                    ),
                );
            }
            if c.oncoming && !road.two_way {
                bad(
                    format!("traffic.cars[{k}].oncoming"),
                    "a one-way road has no oncoming traffic".into(),
                );
            }
            if c.ahead_m.is_nan() || c.ahead_m.abs() > 20_000.0 {
                bad(
                    format!("traffic.cars[{k}].ahead_m"),
                    "must be within 20000 m".into(),
                );
            }
        }
        if self.events.len() > MAX_EVENTS {
            bad("events".into(), format!("at most {MAX_EVENTS} events"));
        }
        for (k, e) in self.events.iter().enumerate() {
            if self.events[..k].iter().any(|o| o.name == e.name) {
                out.push((
                    format!("events[{k}].name"),
                    format!("a second event called `{}`", e.name),
                ));
            }
            let finite = match e.when {
                Trigger::Time { s } => s.is_finite() && s >= 0.0,
                Trigger::Distance { m } => m.is_finite() && m >= 0.0,
                Trigger::Position { x, y, radius_m } => {
                    x.is_finite() && y.is_finite() && radius_m > 0.0
                }
            };
            if !finite {
                out.push((
                    format!("events[{k}].when"),
                    "times and distances must not be negative, a radius must be above 0".into(),
                ));
            }
            let car =
                |name: &str, path: &str, out: &mut Vec<(String, String)>| -> Option<PlacedCar> {
                    match self.placed(name) {
                        Some((_, c)) => Some(c.clone()),
                        None => {
                            out.push((
                                format!("events[{k}].do.{path}"),
                                format!("no traffic car called `{name}` in [[traffic.cars]]"),
                            ));
                            None
                        }
                    }
                };
            match &e.action {
                Action::LeadBrakes {
                    decel_m_s2,
                    to_kmh,
                    car: name,
                } => {
                    if !(*decel_m_s2 > 0.0 && *decel_m_s2 <= 12.0) {
                        out.push((
                            format!("events[{k}].do.decel_m_s2"),
                            "must be above 0 and at most 12 m/s²".into(),
                        ));
                    }
                    if to_kmh.is_nan() || *to_kmh < 0.0 {
                        out.push((
                            format!("events[{k}].do.to_kmh"),
                            "must not be negative".into(),
                        ));
                    }
                    if let Some(name) = name {
                        car(name, "car", &mut out);
                    }
                }
                Action::PullOut { car: name } => {
                    if let Some(c) = car(name, "car", &mut out)
                        && !c.parked
                    {
                        out.push((
                            format!("events[{k}].do.car"),
                            format!("`{name}` is not parked: give it `parked = true`"),
                        ));
                    }
                }
                Action::Obstacle {
                    car: name,
                    ahead_m,
                    lane,
                } => {
                    if let Some(c) = car(name, "car", &mut out)
                        && !c.parked
                    {
                        out.push((
                            format!("events[{k}].do.car"),
                            format!("`{name}` is not parked: give it `parked = true` (it waits at the roadside until it appears)"),
                        ));
                    }
                    if !(*ahead_m > 5.0 && *ahead_m <= 1000.0) {
                        out.push((
                            format!("events[{k}].do.ahead_m"),
                            "must be above 5 and at most 1000 m".into(),
                        ));
                    }
                    if lane.is_some_and(|l| l >= road.lanes.max(1)) {
                        out.push((
                            format!("events[{k}].do.lane"),
                            format!(
                                "the road has {} lane(s) each way, counted from 0",
                                road.lanes
                            ),
                        ));
                    }
                }
                Action::SpeedLimit { kmh } => {
                    if !(*kmh >= 0.0 && *kmh <= 300.0) {
                        out.push((
                            format!("events[{k}].do.kmh"),
                            "must be between 0 and 300 km/h".into(),
                        ));
                    }
                }
            }
        }
        if self.conditions.is_empty() {
            out.push(("conditions".into(), "at least one condition".into()));
        }
        if self.conditions.len() > MAX_CONDITIONS {
            out.push((
                "conditions".into(),
                format!("at most {MAX_CONDITIONS} conditions"),
            ));
        }
        for (k, c) in self.conditions.iter().enumerate() {
            let mut bad = |field: &str, what: &str| {
                out.push((format!("conditions[{k}].{field}"), what.into()))
            };
            if c.name.trim().is_empty() || c.name.len() > 40 {
                bad("name", "must be 1 to 40 characters");
            }
            if self.conditions[..k].iter().any(|o| o.name == c.name) {
                bad("name", "a second condition of that name");
            }
            let m = c.motor;
            if !(0.0..=2000.0).contains(&m.delay_ms) {
                bad("motor.delay_ms", "must be between 0 and 2000 ms");
            }
            if !(0.2..=3.0).contains(&m.steering_gain) {
                bad("motor.steering_gain", "must be between 0.2 and 3");
            }
            if !(0.0..=0.5).contains(&m.steering_noise) {
                bad("motor.steering_noise", "must be between 0 and 0.5");
            }
            if !(0.02..=10.0).contains(&m.noise_time_s) {
                bad("motor.noise_time_s", "must be between 0.02 and 10 s");
            }
            let v = c.visual;
            if !(0.0..=90.0).contains(&v.field_deg) {
                bad("visual.field_deg", "must be between 0 and 90 degrees");
            }
            if !(0.0..=60.0).contains(&v.blur_arcmin) {
                bad(
                    "visual.blur_arcmin",
                    "must be between 0 and 60 minutes of arc",
                );
            }
            if !(0.0..=1.0).contains(&v.contrast) {
                bad("visual.contrast", "must be between 0 and 1");
            }
            if v.latency_frames > 30 {
                bad("visual.latency_frames", "must be at most 30 frames");
            }
        }
        let d = self.display;
        if !(10.0..=500.0).contains(&d.screen_width_cm) {
            out.push((
                "display.screen_width_cm".into(),
                "must be between 10 and 500 cm".into(),
            ));
        }
        if !(20.0..=500.0).contains(&d.viewing_distance_cm) {
            out.push((
                "display.viewing_distance_cm".into(),
                "must be between 20 and 500 cm".into(),
            ));
        }
        if let Some(det) = &self.detection {
            let mut bad =
                |field: &str, what: &str| out.push((format!("detection.{field}"), what.into()));
            let half = super::detection::half_field_deg(d.screen_width_cm, d.viewing_distance_cm);
            if det.eccentricities_deg.is_empty()
                || det
                    .eccentricities_deg
                    .iter()
                    .any(|e| !(0.0..=half).contains(e))
            {
                let what = format!(
                    "one or more angles from 0 to {half:.1} degrees: the picture's half-width on the [display]"
                );
                bad("eccentricities_deg", &what);
            }
            let [lo, hi] = det.interval_s;
            if !(lo >= 0.5 && hi >= lo && hi <= 60.0) {
                bad(
                    "interval_s",
                    "[shortest, longest], at least 0.5 s and at most 60 s",
                );
            }
            if !(det.shown_s > 0.0 && det.shown_s <= 5.0) {
                bad("shown_s", "must be above 0 and at most 5 s");
            }
            if !(det.answer_s > det.too_soon_s && det.answer_s <= 10.0 && det.too_soon_s >= 0.0) {
                bad("answer_s", "must be above too_soon_s and at most 10 s");
            }
        }
        out
    }
}

/// Reads an experiment file's text (`file` names it in errors) and checks it against the
/// tracks and cars there are. An error says where: `file:line:column: error: what (field)`.
pub fn parse(file: &str, text: &str, tracks: &[&str], cars: &[&str]) -> Result<Experiment, String> {
    if text.len() > MAX_FILE_BYTES {
        return Err(format!(
            "{file}: error: the file is over {MAX_FILE_BYTES} bytes"
        ));
    }
    let experiment: Experiment = toml::from_str(text).map_err(|e| {
        let (line, col) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        let message = e.message().trim_end_matches('\n').replace('\n', "; ");
        match key_at(text, line) {
            Some(key) if !message.contains(&format!("`{key}`")) => {
                format!("{file}:{line}:{col}: error: {message} (field `{key}`)")
            }
            _ => format!("{file}:{line}:{col}: error: {message}"),
        }
    })?;
    let problems = experiment.problems(tracks, cars);
    if let Some((path, what)) = problems.first() {
        let (line, col) = locate(text, path).unwrap_or((1, 1));
        let more = match problems.len() {
            1 => String::new(),
            n => format!(" (and {} more)", n - 1),
        };
        return Err(format!(
            "{file}:{line}:{col}: error: `{path}`: {what}{more}"
        ));
    }
    Ok(experiment)
}

/// Line and column (from 1) of byte `at` in `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// The dotted key of the `key = value` on line `line` (from 1), with the table it is in.
fn key_at(text: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let own = lines.get(line.checked_sub(1)?)?;
    let key = own.split_once('=').map(|(k, _)| k.trim().to_string())?;
    if key.is_empty() || key.starts_with('[') || key.contains('{') {
        return None;
    }
    let table = lines[..line - 1]
        .iter()
        .rev()
        .map(|l| l.trim())
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key,
    })
}

/// Where the field at `path` (`events[2].do.car`) is written in `text`: its value's line
/// and column, or the nearest enclosing part that is written.
fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let mut span = doc.span();
    let mut table = Some(doc.get_ref());
    let mut value: Option<&DeValue> = None;
    for part in path.split('.') {
        let (key, index) = match part.split_once('[') {
            Some((k, i)) => (k, i.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let here = match (table, value) {
            (Some(t), _) => t.get(key),
            (None, Some(DeValue::Table(t))) => t.get(key),
            _ => None,
        };
        let Some(found) = here else { break };
        span = found.span();
        let mut v = found.get_ref();
        if let Some(i) = index {
            match v {
                DeValue::Array(a) => match a.get(i) {
                    Some(item) => {
                        span = item.span();
                        v = item.get_ref();
                    }
                    None => break,
                },
                _ => break,
            }
        }
        table = None;
        value = Some(v);
    }
    Some(line_col(text, span.start))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRACKS: &[&str] = &["long_road", "ring"];
    const CARS: &[&str] = &["hatch", "p917"];

    fn refused(text: &str) -> String {
        parse("x.toml", text, TRACKS, CARS).unwrap_err()
    }

    #[test]
    fn a_file_with_only_a_track_gets_every_default() {
        let e = parse("x.toml", "track = \"ring\"\n", TRACKS, CARS).unwrap();
        assert_eq!(e.car, "hatch");
        assert_eq!(e.conditions.len(), 1);
        assert_eq!(e.conditions[0].name, "baseline");
        assert_eq!(e.road, Road::default());
        assert!(e.detection.is_none());
    }

    #[test]
    fn an_unknown_field_is_named_with_its_line_and_column() {
        let err = refused("track = \"ring\"\n\n[road]\nlanes = 2\nlane_widht = 3.5\n");
        assert!(
            err.starts_with("x.toml:5:1: error: unknown field `lane_widht`"),
            "{err}"
        );
    }

    #[test]
    fn a_value_of_the_wrong_type_names_its_field() {
        let err = refused("track = \"ring\"\n[road]\nspeed_limit_kmh = \"fast\"\n");
        assert!(err.starts_with("x.toml:3:19: error: invalid type"), "{err}");
        assert!(err.contains("`road.speed_limit_kmh`"), "{err}");
    }

    #[test]
    fn an_unknown_event_kind_is_named_with_the_kinds_there_are() {
        let err = refused(
            "track = \"ring\"\n[[events]]\nname = \"a\"\nwhen = { kind = \"time\", s = 1 }\ndo = { kind = \"explode\" }\n",
        );
        assert!(err.starts_with("x.toml:5:"), "{err}");
        assert!(err.contains("unknown variant `explode`"), "{err}");
        assert!(err.contains("lead_brakes"), "{err}");
    }

    #[test]
    fn an_unknown_track_car_or_traffic_car_is_named_where_it_is_written() {
        let err = refused("title = \"t\"\ntrack = \"moon\"\n");
        assert!(
            err.starts_with("x.toml:2:9: error: `track`: no track called `moon`"),
            "{err}"
        );
        assert!(err.contains("long_road, ring"), "{err}");
        let err = refused("track = \"ring\"\ncar = \"tractor\"\n");
        assert!(
            err.starts_with("x.toml:2:7: error: `car`: no car called `tractor`"),
            "{err}"
        );
        let err = refused(
            "track = \"ring\"\n\n[[events]]\nname = \"a\"\nwhen = { kind = \"time\", s = 1 }\n\n[[events]]\nname = \"b\"\nwhen = { kind = \"time\", s = 2 }\ndo = { kind = \"pull_out\", car = \"ghost\" }\n",
        );
        assert!(err.starts_with("x.toml:"), "{err}");
        // The first event lacks its `do`: that is a syntax error, found first.
        assert!(err.contains("missing field `do`"), "{err}");
        let err = refused(
            "track = \"ring\"\n\n[[events]]\nname = \"b\"\nwhen = { kind = \"time\", s = 2 }\ndo = { kind = \"pull_out\", car = \"ghost\" }\n",
        );
        assert!(err.starts_with("x.toml:6:"), "{err}");
        assert!(
            err.contains("`events[0].do.car`: no traffic car called `ghost`"),
            "{err}"
        );
    }

    #[test]
    fn out_of_range_values_are_refused_with_their_field() {
        let err = refused(
            "track = \"ring\"\n[[conditions]]\nname = \"x\"\nmotor = { delay_ms = 9000 }\n",
        );
        assert!(err.starts_with("x.toml:4:"), "{err}");
        assert!(
            err.contains("`conditions[0].motor.delay_ms`: must be between 0 and 2000 ms"),
            "{err}"
        );
    }

    #[test]
    fn an_oversized_file_is_refused_unread() {
        let big = format!("track = \"ring\"\n#{}\n", "x".repeat(MAX_FILE_BYTES));
        assert!(refused(&big).contains("over"));
    }
}
