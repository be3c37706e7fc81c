//! [`HudState`]: the one contract between a game and the page. The HUD, the lobby, the
//! results and `window.hempster.state()` read it, whatever is played (a local race, an
//! online room); fields that one kind of game has no use for hold their empty value.

use serde::Serialize;
use sim_core::protocol::LobbyPlayer;
use sim_core::race::ResultRow;
use sim_core::race::gaps::Gap;
use sim_core::tick::Tick;

/// One car as the HUD and the automation API see it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CarRow {
    pub id: u32,
    pub name: String,
    pub speed_kmh: f32,
    pub rpm: f32,
    pub gear: i32,
    /// Laps completed.
    pub lap: u32,
    /// Race position, 1 for the leader (0: not yet placed).
    pub rank: u32,
    /// World metres.
    pub position: [f64; 3],
    /// The steered wheels' angle, rad, positive left.
    pub steer: f32,
    /// Where the car points, rad anticlockwise from +y (north), seen from above.
    pub heading: f32,
    /// How hard the tyres slide, 0 (gripping) to 1 (a slip ratio or angle of 0.3 or more on
    /// some wheel on the ground): what the tyre squeal follows. Online, the player's own
    /// car only (0 for the others).
    pub slip: f32,
    /// The latest knock, m/s of velocity change in a tick beyond what the tyres and gravity
    /// give, fading over a few ticks: what the impact sound follows (online, the player's
    /// own car only).
    pub impact: f32,
    /// Wheels on the ground off the road (grass, gravel): what a pad's rumble follows
    /// (online, the player's own car only).
    pub off_road: u8,
    /// Behind the leader (the standings tower): seconds, or whole laps down; both None for
    /// the leader and a car not yet timed.
    pub gap_s: Option<f64>,
    pub laps_down: Option<u32>,
}

impl CarRow {
    /// Sets the gap of a car `gap` (from [`sim_core::race::gaps::Gaps::gap`]) behind the
    /// leader.
    pub fn with_gap(mut self, gap: Option<Gap>) -> CarRow {
        (self.gap_s, self.laps_down) = match gap {
            Some(Gap::Behind(s)) => (Some(s), None),
            Some(Gap::Laps(n)) => (None, Some(n)),
            None => (None, None),
        };
        self
    }
}

/// One line of the classification, with the name the car raced under.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ResultLine {
    pub place: u32,
    pub name: String,
    pub finished: bool,
    pub laps: u32,
    pub total_s: Option<f64>,
    pub best_lap_s: Option<f64>,
    /// Every lap it completed, in order, s.
    pub lap_times_s: Vec<f64>,
}

impl ResultLine {
    /// Row `r` of the results, the car named `name`.
    pub fn of<Id>(r: &ResultRow<Id>, name: String) -> ResultLine {
        let seconds = sim_core::tick::seconds;
        ResultLine {
            place: r.place,
            name,
            finished: r.finished,
            laps: r.laps,
            total_s: r.total.map(seconds),
            best_lap_s: r.best.map(seconds),
            lap_times_s: r.lap_times.iter().map(|&t| seconds(t)).collect(),
        }
    }
}

/// What a game shows (the page adds the picture's fields: `fps`, `gpu`, ...).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct HudState {
    /// `local`, `online`, `replay` or `study`.
    pub mode: &'static str,
    /// Local: `countdown`, `racing` or `over`. Online: `connecting`, `lobby`, `countdown`,
    /// `racing`, `results` or `refused`.
    pub phase: &'static str,
    /// The race's tick (online: the server's, as estimated now), and the tick the player's
    /// car has been simulated to (online: predicted ahead; local: the same).
    pub tick: Tick,
    pub predicted_tick: Tick,
    /// Seconds to Go while counting down (0 after).
    pub countdown_s: f64,
    /// The race's laps.
    pub laps: u32,
    /// The followed car's index in `cars` (the player's, or a spectator's first car's).
    pub player: Option<usize>,
    /// The player's car id (`None` watching).
    pub you: Option<u32>,
    /// The followed car's lap in progress and its best lap, s.
    pub lap_time_s: f64,
    pub best_lap_s: Option<f64>,
    /// The followed car's last lap completed, s.
    pub last_lap_s: Option<f64>,
    /// The followed car's sector times.
    pub sectors: Splits,
    pub cars: Vec<CarRow>,
    /// The classification (local: so far, final once `phase` is `over`).
    pub results: Vec<ResultLine>,
    /// The player's car is driving itself (local).
    pub autopilot: bool,
    /// The local race is paused (the pause panel is up).
    pub paused: bool,
    /// The race rules warn the followed car that it drives the wrong way.
    pub wrong_way: bool,
    /// Something to tell the player: the field cut to the track's grid (local), the latest
    /// refusal, notice or close (online).
    pub message: Option<String>,
    /// The track raced on.
    pub track: Option<String>,
    /// Online: the room's code and lobby, whether this player hosts it, and whether the
    /// socket is being opened again (the phase is where it was).
    pub room: Option<String>,
    pub players: Vec<LobbyPlayer>,
    pub host: bool,
    pub reconnecting: bool,
    /// Online: the room's player limit, whether its start waits for players' tracks, and
    /// its chat, oldest first.
    pub max_players: u8,
    pub starting: bool,
    pub chat: Vec<ChatLine>,
    /// The followed car's rev limiter, rpm (the cockpit's rev counter reads to it); None
    /// where the page does not simulate that car (another's, online).
    pub redline_rpm: Option<f32>,
    /// Online: this client joined as a player during a race, and watches it until the
    /// next (the `message` says so).
    pub watching_until_next: bool,
    /// Online: snapshots that corrected the prediction, the largest move, m, and the times
    /// the prediction fell behind the server and started again from its car.
    pub corrections: u32,
    pub worst_correction_m: f64,
    pub resyncs: u32,
    /// A replay's timeline (the replay mode only).
    pub timeline: Option<Timeline>,
    /// The lap raced against (a local race with a ghost).
    pub ghost: Option<GhostRow>,
    /// Moments marked in the race: a replay's, or those an online room confirmed to this
    /// spectator (or to the player who marked them).
    pub markers: Vec<MarkerRow>,
    /// A run of an experiment (the study mode only).
    pub study: Option<crate::study::StudyRow>,
}

/// A car's sectors ([`sim_core::race::gaps::SECTORS`] a lap), s: those of the lap in
/// progress it has finished, those of its last lap, and its best time in each.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Splits {
    pub current: Vec<f64>,
    pub last: Vec<f64>,
    pub best: Vec<f64>,
}

impl Splits {
    /// From every lap's sectors, the last the lap in progress
    /// ([`sim_core::race::gaps::Gaps::sectors`]).
    pub fn of(laps: &[Vec<f64>]) -> Splits {
        let mut best: Vec<f64> = Vec::new();
        for lap in laps {
            for (k, &t) in lap.iter().enumerate() {
                match best.get_mut(k) {
                    Some(b) => *b = b.min(t),
                    None => best.push(t),
                }
            }
        }
        let n = laps.len();
        Splits {
            current: laps.last().cloned().unwrap_or_default(),
            last: if n >= 2 {
                laps[n - 2].clone()
            } else {
                Vec::new()
            },
            best,
        }
    }
}

/// A line of a room's chat: who said it, and what (text, never markup).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ChatLine {
    pub from: String,
    pub text: String,
}

/// A moment marked, as the timeline lists it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MarkerRow {
    pub tick: Tick,
    /// The car it is about: its id and driver's name.
    pub car: u32,
    pub name: String,
    pub author: String,
    pub note: String,
}

/// The ghost as the HUD shows it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct GhostRow {
    /// Who drove the lap, and its time, s.
    pub name: String,
    pub lap_s: f64,
    /// Where it is now, world m, and where it points (as [`CarRow::heading`]).
    pub position: [f64; 3],
    pub heading: f32,
    /// The player's lap time less the ghost's at the same point of the lap, s: positive
    /// behind it. None before the line.
    pub delta_s: Option<f64>,
}

/// Where a replay's playback stands.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Timeline {
    /// The first and last recorded ticks (`tick` is where it stands).
    pub start: Tick,
    pub end: Tick,
    /// Times real time.
    pub speed: f64,
    pub paused: bool,
    /// At the last recorded tick.
    pub over: bool,
    /// Seconds since 1970 when it was recorded (0: not known).
    pub recorded_at: u64,
}

impl HudState {
    /// A state of `mode` with nothing in it (the games fill in what they have).
    pub fn empty(mode: &'static str, phase: &'static str) -> HudState {
        HudState {
            mode,
            phase,
            tick: 0,
            predicted_tick: 0,
            countdown_s: 0.0,
            laps: 0,
            player: None,
            you: None,
            lap_time_s: 0.0,
            best_lap_s: None,
            last_lap_s: None,
            sectors: Splits::default(),
            cars: Vec::new(),
            results: Vec::new(),
            autopilot: false,
            paused: false,
            wrong_way: false,
            message: None,
            track: None,
            room: None,
            players: Vec::new(),
            host: false,
            reconnecting: false,
            max_players: 0,
            starting: false,
            chat: Vec::new(),
            watching_until_next: false,
            redline_rpm: None,
            corrections: 0,
            worst_correction_m: 0.0,
            resyncs: 0,
            timeline: None,
            ghost: None,
            markers: Vec::new(),
            study: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_give_the_lap_in_progress_the_last_lap_and_the_best_of_each_sector() {
        let laps = vec![vec![30.0, 20.0, 25.0], vec![29.0, 21.0, 24.5], vec![31.0]];
        let s = Splits::of(&laps);
        assert_eq!(s.current, [31.0]);
        assert_eq!(s.last, [29.0, 21.0, 24.5]);
        assert_eq!(s.best, [29.0, 20.0, 24.5]);
        // Before the line: nothing to show.
        assert_eq!(Splits::of(&[Vec::new()]), Splits::default());
    }
}
