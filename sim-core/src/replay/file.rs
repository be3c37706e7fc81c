//! The replay file (`.hrp`): a fixed head (magic, format version, the body's length and
//! digest), then the [`Replay`] in postcard.
//!
//! The head is read before the body, so a file of another format version, a file cut
//! short and a file whose bytes were damaged each get their own error before anything is
//! decoded; a body that decodes but was edited is caught by re-simulation instead
//! ([`crate::replay::verify`]).

use crate::digest::Digest;
use crate::race::{Change, DriverKind, RaceRules, ResultRow};
use crate::snapshot::CarSnapshot;
use crate::tick::Tick;
use crate::track::StartSlot;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The first bytes of every replay file.
pub const MAGIC: [u8; 4] = *b"HRP\0";
/// The layout of the body; raised whenever [`Replay`]'s shape changes.
pub const FORMAT_VERSION: u16 = 4;
/// The oldest format version read: version 1 is version 2 without its markers, version 2
/// is version 3 without its study, and version 3 is version 4 with no change of a car's
/// driver aids ([`crate::race::CarChange::Aids`]): its body reads as it is.
pub const OLDEST_FORMAT_VERSION: u16 = 1;
/// Most markers a replay holds.
pub const MAX_MARKERS: usize = 10_000;
/// The file name's extension.
pub const EXTENSION: &str = "hrp";
/// The head: magic, format version (u16), body length (u32), body digest (u64), LE.
pub const HEAD_BYTES: usize = 4 + 2 + 4 + 8;
/// The largest replay file read, bytes (a 64-car race of 25 minutes at the 20 KB a
/// car-minute target is 32 MB; a file claiming more is refused from its head).
pub const MAX_REPLAY_BYTES: usize = 32 << 20;
/// The longest race a replay may hold, ticks (two hours): racing one again is bounded.
pub const MAX_REPLAY_TICKS: Tick = 2 * 3600 * crate::tick::TICK_HZ as Tick;
/// The most cars a replay may hold (a room's most).
pub const MAX_REPLAY_CARS: usize = crate::protocol::MAX_PLAYERS as usize;
/// A keyframe every this many ticks (5 s), and one at the start and at the end.
pub const KEYFRAME_EVERY: Tick = 5 * crate::tick::TICK_HZ as Tick;

/// A recorded race: everything needed to race it again to the bit, and the checks that
/// tell whether that happened.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Replay {
    /// The [`crate::SIM_VERSION`] that raced it: another version cannot re-simulate it.
    pub sim_version: u32,
    /// Seconds since 1970 (UTC) when it was recorded; 0 when not known.
    pub recorded_at: u64,
    pub track: TrackRef,
    pub rules: RaceRules,
    /// The tick the grid was set up at: the countdown starts there.
    pub start: Tick,
    /// The cars in grid order.
    pub cars: Vec<ReplayCar>,
    /// Per car (its entity id) the inputs people applied to it, change-coded
    /// ([`crate::input_log::InputLog::coded`]).
    pub inputs: Vec<(u32, Vec<u8>)>,
    /// Drivers changed, cars parked, reclaimed and placed, in order.
    pub changes: Vec<Change>,
    /// At the start, every [`KEYFRAME_EVERY`] ticks and at the end, in tick order.
    pub keyframes: Vec<Keyframe>,
    /// The classification when the recording ended, each car by its index in `cars`.
    pub results: Vec<ResultRow<u32>>,
    /// Moments marked while it was raced, in tick order (format version 2 on; last, so that
    /// a version 1 body is a version 2 body without them).
    pub markers: Vec<Marker>,
    /// The experiment it is a run of, if it is one (format version 3 on; last).
    pub study: Option<Study>,
}

/// What a replay that is a run of an experiment says of it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Study {
    /// The experiment's name (its file's, without `.toml`), and the digest of what the file
    /// said ([`crate::experiment::Experiment::digest`]): a run of an experiment since
    /// changed is not one of this one.
    pub experiment: String,
    pub experiment_digest: u64,
    pub condition: String,
    /// Whoever drove, as the study's link named them.
    pub participant: String,
    /// The ticks the detection task was answered at, in order.
    pub answers: Vec<Tick>,
}

/// A moment marked in a race with a note (an instructor watching a student drive).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Marker {
    pub tick: Tick,
    /// The car it is about, by its index in [`Replay::cars`].
    pub car: u32,
    /// Who marked it, and what they noted.
    pub author: String,
    pub note: String,
}

/// The track a replay was raced on.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrackRef {
    pub name: String,
    /// [`crate::track::file_digest`] of its file.
    pub digest: u64,
}

/// One car on a replay's grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplayCar {
    /// Its entity id in the race (the input log and the changes name it by that).
    pub id: u32,
    /// The built-in blueprint's name (`p917`, `hatch`) and its
    /// [`crate::blueprint::Assembly::digest`].
    pub blueprint: String,
    pub blueprint_digest: u64,
    /// Its driver's name as the race showed it.
    pub name: String,
    /// Where it started: world metres, and heading in rad.
    pub slot: [f64; 3],
    pub heading: f32,
    /// Who drove it at the start.
    pub driver: DriverKind,
}

impl ReplayCar {
    pub fn start_slot(&self) -> StartSlot {
        StartSlot {
            position: glam::DVec3::from_array(self.slot),
            heading: self.heading,
        }
    }
}

/// The race at one tick: its state digest, and each car still racing as a snapshot has it
/// (enough to draw the moment, and to say which car went astray when a digest differs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Keyframe {
    pub tick: Tick,
    /// [`crate::world::World::state_digest`] after that tick.
    pub digest: u64,
    pub cars: Vec<KeyCar>,
}

/// One car of a [`Keyframe`]: a [`CarSnapshot`]'s integers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyCar {
    /// Its index in [`Replay::cars`].
    pub car: u32,
    pub cell: [i32; 3],
    pub position: [i32; 3],
    pub rotation_largest: u8,
    pub rotation_small: [u16; 3],
    pub linvel: [i32; 3],
    pub angvel: [i32; 3],
    pub steer: i32,
    pub rpm: i32,
    pub gear: i32,
}

impl KeyCar {
    pub fn of(car: u32, s: &CarSnapshot) -> KeyCar {
        KeyCar {
            car,
            cell: s.cell.to_array(),
            position: s.position,
            rotation_largest: s.rotation.largest,
            rotation_small: s.rotation.small,
            linvel: s.linvel,
            angvel: s.angvel,
            steer: s.steer,
            rpm: s.rpm,
            gear: s.gear,
        }
    }

    pub fn snapshot(&self) -> CarSnapshot {
        CarSnapshot {
            cell: glam::IVec3::from_array(self.cell),
            position: self.position,
            rotation: crate::snapshot::QuantRotation {
                largest: self.rotation_largest.min(3),
                small: self.rotation_small,
            },
            linvel: self.linvel,
            angvel: self.angvel,
            steer: self.steer,
            rpm: self.rpm,
            gear: self.gear,
            // A keyframe keeps no pedals: a replay's cars are simulated again from inputs.
            brake: false,
        }
    }
}

impl Replay {
    /// The last tick recorded.
    pub fn end(&self) -> Tick {
        self.keyframes.last().map_or(self.start, |k| k.tick)
    }

    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let body = postcard::to_allocvec(self).expect("a replay always serializes");
        let mut out = Vec::with_capacity(HEAD_BYTES + body.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(body.len() as u32).to_le_bytes());
        out.extend_from_slice(&body_digest(&body).to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// Reads a file's bytes (see the module's doc for what is refused, and why).
    pub fn decode(bytes: &[u8]) -> Result<Replay, ReplayError> {
        if bytes.len() > MAX_REPLAY_BYTES {
            return Err(ReplayError::TooLarge { bytes: bytes.len() });
        }
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err(ReplayError::NotAReplay);
        }
        if bytes.len() < HEAD_BYTES {
            return Err(ReplayError::Truncated {
                have: bytes.len(),
                want: HEAD_BYTES,
            });
        }
        let version = u16::from_le_bytes([bytes[4], bytes[5]]);
        if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(ReplayError::FormatVersion { found: version });
        }
        let length = u32::from_le_bytes(bytes[6..10].try_into().expect("4 bytes")) as usize;
        let digest = u64::from_le_bytes(bytes[10..18].try_into().expect("8 bytes"));
        let want = HEAD_BYTES.saturating_add(length);
        if want > MAX_REPLAY_BYTES {
            return Err(ReplayError::TooLarge { bytes: want });
        }
        if bytes.len() < want {
            return Err(ReplayError::Truncated {
                have: bytes.len(),
                want,
            });
        }
        if bytes.len() > want {
            return Err(ReplayError::Corrupt(format!(
                "{} bytes follow the replay's end",
                bytes.len() - want
            )));
        }
        let body = &bytes[HEAD_BYTES..];
        if body_digest(body) != digest {
            return Err(ReplayError::Corrupt(
                "its bytes do not match the digest in its head".into(),
            ));
        }
        // A version 1 body lacks the markers and the study at its end, a version 2 body the
        // study: an empty list and a None are one zero byte each.
        let body = match version {
            1 => std::borrow::Cow::Owned([body, &[0, 0]].concat()),
            2 => std::borrow::Cow::Owned([body, &[0]].concat()),
            _ => std::borrow::Cow::Borrowed(body),
        };
        let replay: Replay =
            postcard::from_bytes(&body).map_err(|e| ReplayError::Corrupt(e.to_string()))?;
        replay.check_shape()?;
        Ok(replay)
    }

    /// What must hold for the body to make sense at all: the rest is for re-simulation.
    fn check_shape(&self) -> Result<(), ReplayError> {
        let bad = |what: String| Err(ReplayError::Corrupt(what));
        if self.cars.is_empty() {
            return bad("it has no cars".into());
        }
        if self.keyframes.is_empty() {
            return bad("it has no keyframes".into());
        }
        if self.keyframes.windows(2).any(|w| w[1].tick <= w[0].tick) {
            return bad("its keyframes are out of order".into());
        }
        if self.markers.len() > MAX_MARKERS {
            return bad(format!(
                "it has {} markers; a replay holds at most {MAX_MARKERS}",
                self.markers.len()
            ));
        }
        if let Some(m) = self.markers.iter().find(|m| {
            m.car as usize >= self.cars.len() || m.tick < self.start || m.tick > self.end()
        }) {
            return bad(format!(
                "a marker is of car {} at tick {}, outside the race",
                m.car + 1,
                m.tick
            ));
        }
        if self.cars.len() > MAX_REPLAY_CARS {
            return bad(format!(
                "it has {} cars; a race has at most {MAX_REPLAY_CARS}",
                self.cars.len()
            ));
        }
        if self.keyframes[0].tick < self.start || self.end() - self.start > MAX_REPLAY_TICKS {
            return bad(format!(
                "it runs from tick {} to {}; a replay is at most {MAX_REPLAY_TICKS} ticks (two hours)",
                self.start,
                self.end()
            ));
        }
        if !self.rules_are_finite()
            || !self
                .cars
                .iter()
                .all(|c| c.slot.iter().all(|v| v.is_finite()) && c.heading.is_finite())
        {
            return bad("a rule or a grid slot is not a finite number".into());
        }
        let finite_place = |c: &Change| match c.change {
            crate::race::CarChange::Place {
                local,
                heading,
                speed,
                ..
            } => local.iter().all(|v| v.is_finite()) && heading.is_finite() && speed.is_finite(),
            _ => true,
        };
        if !self.changes.iter().all(finite_place) {
            return bad("a car is placed at a point that is not a finite number".into());
        }
        if self.changes.windows(2).any(|w| w[1].tick < w[0].tick) {
            return bad("its changes are out of order".into());
        }
        let n = self.cars.len() as u32;
        let known = |id: u32| self.cars.iter().any(|c| c.id == id);
        if let Some(c) = self.changes.iter().find(|c| !known(c.car)) {
            return bad(format!(
                "a change names car {}, which is not on its grid",
                c.car
            ));
        }
        if let Some((id, _)) = self.inputs.iter().find(|(id, _)| !known(*id)) {
            return bad(format!("inputs name car {id}, which is not on its grid"));
        }
        if self.results.iter().any(|r| r.car >= n)
            || self
                .keyframes
                .iter()
                .flat_map(|k| &k.cars)
                .any(|c| c.car >= n)
        {
            return bad(format!("a result or keyframe names a car past its {n}"));
        }
        Ok(())
    }
}

impl Replay {
    fn rules_are_finite(&self) -> bool {
        let r = &self.rules;
        [
            r.stuck_speed,
            r.upside_down_up,
            r.fall_depth,
            r.off_line_distance,
            r.bounds_margin,
            r.wrong_way_speed,
            r.reset_back,
            r.reset_clearance,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// The digest a file's head gives of its body.
pub fn body_digest(body: &[u8]) -> u64 {
    let mut d = Digest::default();
    d.bytes(body);
    d.finish()
}

/// Why a replay cannot be read or raced again.
#[derive(Clone, Debug, PartialEq)]
pub enum ReplayError {
    /// Larger than [`MAX_REPLAY_BYTES`] (or its head says it is).
    TooLarge { bytes: usize },
    /// It does not start with [`MAGIC`].
    NotAReplay,
    /// Another [`FORMAT_VERSION`].
    FormatVersion { found: u16 },
    /// Cut short: `have` bytes of `want`.
    Truncated { have: usize, want: usize },
    /// Its bytes are damaged, or they do not make a replay.
    Corrupt(String),
    /// Raced by another [`crate::SIM_VERSION`]: this build would race it differently.
    SimVersion { found: u32 },
    /// Its track is not the one given to re-simulate it (or not known at all).
    Track(String),
    /// One of its cars is not known, or not the same car.
    Car(String),
    /// Raced again, it first differs from the recording at the check of tick `tick`; the
    /// check before it (`matched`) agreed.
    Differs {
        tick: Tick,
        matched: Option<Tick>,
        detail: String,
    },
}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReplayError::TooLarge { bytes } => write!(
                f,
                "the replay is {bytes} bytes; at most {MAX_REPLAY_BYTES} are read"
            ),
            ReplayError::NotAReplay => write!(f, "not a Hempster replay (.{EXTENSION}) file"),
            ReplayError::FormatVersion { found } => write!(
                f,
                "the replay is in format version {found}; this build reads versions {OLDEST_FORMAT_VERSION} to {FORMAT_VERSION}"
            ),
            ReplayError::Truncated { have, want } => {
                write!(f, "the replay is cut short: {have} bytes of {want}")
            }
            ReplayError::Corrupt(why) => write!(f, "the replay is damaged: {why}"),
            ReplayError::SimVersion { found } => write!(
                f,
                "the replay was raced by simulation version {found}; this build simulates version {}, \
                 which would race it differently",
                crate::SIM_VERSION
            ),
            ReplayError::Track(why) => write!(f, "the replay's track: {why}"),
            ReplayError::Car(why) => write!(f, "the replay's cars: {why}"),
            ReplayError::Differs {
                tick,
                matched,
                detail,
            } => {
                write!(f, "raced again, the replay first differs at tick {tick}")?;
                if let Some(m) = matched {
                    write!(f, " (tick {m} still matched)")?;
                }
                write!(f, ": {detail}")
            }
        }
    }
}

impl std::error::Error for ReplayError {}
