//! The wire protocol between clients (browsers, bots) and the server: one message enum per
//! direction, postcard-encoded in binary WebSocket frames, a versioned hello/welcome
//! handshake, and the limits every frame is checked against.
//!
//! The client and the server both link this module, so they cannot disagree on the format.
//! Decoding never panics: an oversized frame, bytes that are not a message, a message that
//! is out of place in the connection's [`ConnectionPhase`], and contents out of range (a
//! name too long, too many inputs, an unknown gear request) are each a [`ProtocolError`]
//! that says what was wrong; the server answers with [`ServerMessage::Refused`] or drops
//! the frame.
//!
//! Inputs travel quantized ([`InputFrame`], 5 bytes): a quantized input cannot be NaN or out
//! of range, and the server applies exactly what the client predicted with.

use crate::input::DriverInput;
pub use crate::race::ResultRow;
use crate::tick::Tick;
use serde::{Deserialize, Serialize};

/// Bumped on every incompatible change to either enum.
pub const PROTOCOL_VERSION: u16 = 7;
/// Largest frame a client may send, bytes: a hello or a full input batch fits many times.
pub const MAX_CLIENT_FRAME: usize = 1024;
/// Largest frame the server sends, bytes (a 64-car snapshot or a long room list).
pub const MAX_SERVER_FRAME: usize = 64 * 1024;
/// Longest player name, characters.
pub const MAX_NAME_CHARS: usize = 24;
/// Combining marks kept on one base character. Raising it lets through taller stacks of
/// diacritics (a name that draws over the lines above and below it); real scripts such as
/// Vietnamese (ễ: e, circumflex, tilde) need 2.
pub const MAX_COMBINING_MARKS: usize = 2;
/// Longest raw name a hello may carry, characters: room for invisible characters and
/// marks that [`clean_name`] strips, but not for an unbounded amount of them.
pub const MAX_RAW_NAME_CHARS: usize = 4 * MAX_NAME_CHARS;
/// Most input frames in one message: a client resends what the server has not yet applied,
/// a quarter of a second at 120 Hz.
pub const MAX_INPUTS_PER_MESSAGE: usize = 30;
/// Room codes are this many characters from [`ROOM_CODE_ALPHABET`].
pub const ROOM_CODE_LEN: usize = 5;
/// Capital letters and digits without the look-alikes (0/O, 1/I/L).
pub const ROOM_CODE_ALPHABET: &str = "ABCDEFGHJKMNPQRSTUVWXYZ23456789";
/// Longest track or car name a client may ask for, bytes.
pub const MAX_ASSET_NAME: usize = 64;
/// Longest note on a marker, characters.
pub const MAX_NOTE_CHARS: usize = 140;
/// Most markers one member of a room may drop in one race (the rest are dropped, and said).
pub const MAX_MARKS_PER_RACE: u32 = 100;
/// Longest chat line, characters (once cleaned as a name is: one line, no invisible
/// characters).
pub const MAX_CHAT_CHARS: usize = 200;
/// Longest raw chat line a client may send, characters: room for some that cleaning
/// strips, and at 4 bytes each it still fits a client frame.
pub const MAX_RAW_CHAT_CHARS: usize = MAX_CHAT_CHARS + 50;
/// Chat lines one member may send at once; raising it lets a burst through before the
/// rate below holds it.
pub const CHAT_BURST: u32 = 5;
/// One more chat line is allowed this often, ms (past the burst): raising it slows a
/// flood.
pub const CHAT_REFILL_MS: u64 = 2000;
/// The latest chat lines a room keeps, and tells whoever joins.
pub const CHAT_HISTORY: usize = 20;
/// Most laps and players a room may be created with.
pub const MAX_LAPS: u8 = 50;
pub const MAX_PLAYERS: u8 = 64;
/// The paints a room gives its cars until their players choose (sRGB), in joining order:
/// red, white, blue, yellow, green, orange, black, silver.
pub const DEFAULT_PAINTS: [[u8; 3]; 8] = [
    [204, 20, 9],
    [232, 232, 236],
    [26, 64, 180],
    [235, 190, 20],
    [20, 120, 50],
    [230, 110, 10],
    [24, 24, 28],
    [150, 155, 165],
];

/// One tick's controls on the wire.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFrame {
    /// Steering × 127, positive left.
    pub steering: i8,
    /// Pedals × 255.
    pub throttle: u8,
    pub brake: u8,
    pub handbrake: u8,
    /// -1 shift down, 0 none, +1 shift up.
    pub shift: i8,
}

impl InputFrame {
    /// Quantizes (after sanitizing: NaN counts as released).
    pub fn from_input(input: DriverInput) -> Self {
        let i = input.sanitized();
        let pedal = |v: f32| libm::roundf(v * 255.0) as u8;
        InputFrame {
            steering: libm::roundf(i.steering * 127.0) as i8,
            throttle: pedal(i.throttle),
            brake: pedal(i.brake),
            handbrake: pedal(i.handbrake),
            shift: i.shift,
        }
    }

    /// The controls the physics uses: what both the predicting client and the server apply.
    pub fn to_input(self) -> DriverInput {
        DriverInput {
            steering: f32::from(self.steering.max(-127)) / 127.0,
            throttle: f32::from(self.throttle) / 255.0,
            brake: f32::from(self.brake) / 255.0,
            handbrake: f32::from(self.handbrake) / 255.0,
            shift: self.shift.signum(),
        }
    }
}

/// What a client may send.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ClientMessage {
    /// First message on a connection. `session` is the token of an earlier connection, to
    /// take back its car after a disconnect.
    Hello {
        version: u16,
        name: String,
        session: Option<u64>,
    },
    ListRooms,
    /// Creates a room and joins it as its host.
    CreateRoom {
        track: String,
        laps: u8,
        max_players: u8,
        car: String,
    },
    JoinRoom {
        code: String,
        car: String,
    },
    Spectate {
        code: String,
    },
    Ready {
        ready: bool,
    },
    /// The host starts the race: once every player has loaded the track, or at once when
    /// `force`d (who has not loaded it then watches the countdown from a loading screen).
    Start {
        force: bool,
    },
    /// This player has the room's track `track` loaded (and its cars' models): the start
    /// waits for it.
    Loaded {
        track: String,
    },
    /// The host changes the next race's track, laps and player limit (between races).
    SetRoom {
        track: String,
        laps: u8,
        max_players: u8,
    },
    /// The host removes player `id` (a car id in the lobby) from the room, between races;
    /// they may not come back to it.
    Remove {
        id: u32,
    },
    /// A line for the room's chat (plain text: cleaned as a name is, shown as text).
    Chat {
        text: String,
    },
    /// The host sets how many autopilot drivers fill grid slots (within the player limit).
    SetBots {
        count: u8,
    },
    /// Controls for ticks `first`, `first + 1`, ...
    Inputs {
        first: Tick,
        frames: Vec<InputFrame>,
    },
    /// The newest snapshot received, for delta coding.
    Ack {
        snapshot: u32,
    },
    Leave,
    Ping {
        nonce: u32,
    },
    /// Marks a moment of the race with a note about car `car` (an instructor watching; a
    /// driver may too): kept in the race's replay and shown on its timeline. `tick` is the
    /// moment the mark was asked for (the server keeps it within the race so far).
    Mark {
        tick: Tick,
        car: u32,
        note: String,
    },
    /// The driver aids this player's car drives with, from the server's next tick on (and
    /// in every race after, until changed). Recorded in the race's replay.
    SetAids {
        aids: crate::aids::Aids,
    },
    /// In the lobby, this player's car (a built-in blueprint's name) and its paint (sRGB)
    /// for the next race; a player waiting out a race chooses for the one after it.
    SetCar {
        car: String,
        paint: [u8; 3],
    },
}

/// Why the server turned a request (or a whole connection) down.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Refusal {
    /// The client speaks another protocol version.
    Version {
        server: u16,
    },
    NoSuchRoom,
    RoomFull,
    /// The server's room limit is reached.
    TooManyRooms,
    UnknownTrack,
    UnknownCar,
    /// Only the host may do that.
    NotHost,
    /// A race is running: join as a spectator or wait for the next one.
    RaceRunning,
    /// The host removed this client from the room: it may not join it again.
    Removed,
    /// The frame broke the protocol; the connection closes.
    Protocol(String),
    /// A limit of this server (rooms per client or address, spectators per room, hellos a
    /// second, its tick budget), with the reason for a person.
    Limit(String),
}

/// Something the server tells a client that is neither an answer nor a refusal.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Notice {
    /// Joined as a player while a race runs: watching it until it ends, then a player in
    /// the lobby (a [`ServerMessage::Lobby`] with `you` set says when).
    WatchingUntilRaceEnds,
    /// The name was cleaned of invisible characters or taken in the room: this is the one
    /// the others see.
    Renamed { name: String },
    /// The host removed this player from the room: back to the menu.
    Removed,
}

/// A room as the lobby list shows it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RoomSummary {
    pub code: String,
    pub track: String,
    pub laps: u8,
    pub players: u8,
    pub max_players: u8,
    pub racing: bool,
}

/// One player in a room's lobby.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LobbyPlayer {
    /// The player's car id in the race (also its id in snapshots).
    pub id: u32,
    pub name: String,
    pub car: String,
    pub ready: bool,
    pub host: bool,
    /// Filled by the server's autopilot, not a person.
    pub bot: bool,
    /// The car's paint, sRGB.
    pub paint: [u8; 3],
    /// Whether the player has the room's track loaded (the start waits for it).
    pub loaded: bool,
}

/// What the server sends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ServerMessage {
    /// Answer to a good hello: the connection's id and its session token (keep it to
    /// reconnect), and the clock.
    Welcome {
        version: u16,
        client: u32,
        session: u64,
        tick_hz: u16,
        snapshot_hz: u16,
    },
    Refused(Refusal),
    Rooms(Vec<RoomSummary>),
    /// The room this client is in, after every change.
    Lobby {
        code: String,
        track: String,
        laps: u8,
        max_players: u8,
        players: Vec<LobbyPlayer>,
        /// This client's car id, or `None` for a spectator.
        you: Option<u32>,
        /// The host has started the race, which waits for these players' tracks to load.
        starting: bool,
    },
    /// The race starts at tick `go`; `now` is the server's tick as this was sent. `grid`
    /// lists the car ids in grid order: the order of the cars in every snapshot.
    Countdown {
        now: Tick,
        go: Tick,
        grid: Vec<u32>,
    },
    /// The world after tick `tick`: every car's state ([`crate::snapshot::CarSnapshot`]) in
    /// grid order, packed by [`crate::snapshot::SnapshotCars::encode`] against cell
    /// `reference`, delta-coded against this client's snapshot `baseline` (one it
    /// acknowledged) or absolute when `None`; and the newest tick of this client's inputs
    /// the server has applied (for reconciliation; `None` for spectators and before the
    /// first). Acknowledge each decoded one with [`ClientMessage::Ack`].
    Snapshot {
        seq: u32,
        tick: Tick,
        baseline: Option<u32>,
        reference: [i32; 3],
        last_input: Option<Tick>,
        cars: Vec<u8>,
    },
    Lap {
        id: u32,
        lap: u32,
        time: Tick,
        best: bool,
    },
    Finished {
        id: u32,
        place: u32,
        total: Tick,
    },
    WrongWay {
        id: u32,
        on: bool,
    },
    /// Car `id` has left the race (its driver did not come back in time): drop it from the
    /// grid, and so from every later snapshot.
    CarRemoved {
        id: u32,
    },
    /// The race's classification, cars by their ids, with every lap's time.
    Results(Vec<ResultRow<u32>>),
    Pong {
        nonce: u32,
        tick: Tick,
    },
    Notice(Notice),
    /// A line of the room's chat from `from` (a member's name), as the server cleaned it.
    Chat {
        from: String,
        text: String,
    },
    /// A moment marked in the race (to the room's spectators and to whoever marked it).
    Marked {
        tick: Tick,
        car: u32,
        author: String,
        note: String,
    },
}

/// Where a connection is in its life; each phase admits some messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConnectionPhase {
    /// Before the hello.
    Connected,
    /// Welcomed, in no room.
    Lobby,
    /// In a room's lobby, as a player.
    Player,
    /// Driving in a running race.
    Racing,
    /// Watching a room.
    Spectator,
}

/// A frame the server cannot take.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ProtocolError {
    /// Larger than the direction's limit (size, limit), bytes.
    TooLarge(usize, usize),
    /// Not a message of this protocol (postcard's reason).
    Malformed(String),
    /// A well-formed message the connection's phase does not admit.
    OutOfPhase(&'static str, ConnectionPhase),
    /// A field out of range (which, and why).
    Invalid(&'static str, String),
}

impl std::fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProtocolError::TooLarge(size, limit) => {
                write!(f, "frame of {size} bytes exceeds the {limit}-byte limit")
            }
            ProtocolError::Malformed(why) => write!(f, "not a protocol message: {why}"),
            ProtocolError::OutOfPhase(what, phase) => {
                write!(f, "{what} is not allowed while {phase:?}")
            }
            ProtocolError::Invalid(field, why) => write!(f, "{field}: {why}"),
        }
    }
}

impl std::error::Error for ProtocolError {}

impl ClientMessage {
    /// The message's name, for errors and metrics.
    pub fn name(&self) -> &'static str {
        match self {
            ClientMessage::Hello { .. } => "Hello",
            ClientMessage::ListRooms => "ListRooms",
            ClientMessage::CreateRoom { .. } => "CreateRoom",
            ClientMessage::JoinRoom { .. } => "JoinRoom",
            ClientMessage::Spectate { .. } => "Spectate",
            ClientMessage::Ready { .. } => "Ready",
            ClientMessage::Start { .. } => "Start",
            ClientMessage::Loaded { .. } => "Loaded",
            ClientMessage::SetRoom { .. } => "SetRoom",
            ClientMessage::Remove { .. } => "Remove",
            ClientMessage::Chat { .. } => "Chat",
            ClientMessage::SetBots { .. } => "SetBots",
            ClientMessage::Inputs { .. } => "Inputs",
            ClientMessage::Ack { .. } => "Ack",
            ClientMessage::Leave => "Leave",
            ClientMessage::Ping { .. } => "Ping",
            ClientMessage::Mark { .. } => "Mark",
            ClientMessage::SetAids { .. } => "SetAids",
            ClientMessage::SetCar { .. } => "SetCar",
        }
    }

    /// Whether `phase` admits this message. Leaving and pinging are always fine once
    /// welcomed; inputs only while racing; snapshot acks while racing or watching.
    pub fn allowed_in(&self, phase: ConnectionPhase) -> bool {
        use ClientMessage as M;
        use ConnectionPhase as P;
        match self {
            M::Hello { .. } => phase == P::Connected,
            M::Ping { .. } | M::Leave => phase != P::Connected,
            M::ListRooms | M::CreateRoom { .. } | M::JoinRoom { .. } | M::Spectate { .. } => {
                phase == P::Lobby
            }
            M::Ready { .. }
            | M::Start { .. }
            | M::SetBots { .. }
            | M::SetRoom { .. }
            | M::Remove { .. } => phase == P::Player,
            // A player loads the track in the lobby, or while watching a race it joined
            // (for the next); one who came back to a running race says it then.
            M::Loaded { .. } => matches!(phase, P::Player | P::Racing | P::Spectator),
            M::Chat { .. } => matches!(phase, P::Player | P::Racing | P::Spectator),
            M::Inputs { .. } => phase == P::Racing,
            M::Ack { .. } => matches!(phase, P::Racing | P::Spectator),
            M::Mark { .. } => matches!(phase, P::Racing | P::Spectator),
            // A player waiting out a race watches it: its aids are for the next.
            M::SetAids { .. } => matches!(phase, P::Player | P::Racing | P::Spectator),
            // The car is chosen between races (a waiting player watches as a spectator).
            M::SetCar { .. } => matches!(phase, P::Player | P::Spectator),
        }
    }

    /// Checks every field against the limits above.
    pub fn validate(&self) -> Result<(), ProtocolError> {
        match self {
            ClientMessage::Hello { name, .. } => validate_name(name),
            ClientMessage::CreateRoom {
                track,
                laps,
                max_players,
                car,
            } => {
                asset_name("car", car)?;
                room_settings(track, *laps, *max_players)
            }
            ClientMessage::SetRoom {
                track,
                laps,
                max_players,
            } => room_settings(track, *laps, *max_players),
            ClientMessage::Loaded { track } => asset_name("track", track),
            ClientMessage::Chat { text } => validate_chat(text),
            ClientMessage::JoinRoom { code, car } => {
                validate_code(code)?;
                asset_name("car", car)
            }
            ClientMessage::SetCar { car, .. } => asset_name("car", car),
            ClientMessage::Spectate { code } => validate_code(code),
            ClientMessage::Inputs { frames, .. } => {
                if frames.is_empty() || frames.len() > MAX_INPUTS_PER_MESSAGE {
                    return Err(ProtocolError::Invalid(
                        "frames",
                        format!(
                            "{} input frames (1..={MAX_INPUTS_PER_MESSAGE} allowed)",
                            frames.len()
                        ),
                    ));
                }
                if let Some(f) = frames.iter().find(|f| !(-1..=1).contains(&f.shift)) {
                    return Err(ProtocolError::Invalid(
                        "shift",
                        format!("{} is not -1, 0 or 1", f.shift),
                    ));
                }
                Ok(())
            }
            ClientMessage::Mark { note, .. } => validate_note(note),
            _ => Ok(()),
        }
    }
}

/// A room's track, laps and player limit, as created or changed.
fn room_settings(track: &str, laps: u8, max_players: u8) -> Result<(), ProtocolError> {
    asset_name("track", track)?;
    if !(1..=MAX_LAPS).contains(&laps) {
        return Err(ProtocolError::Invalid(
            "laps",
            format!("{laps} is not in 1..={MAX_LAPS}"),
        ));
    }
    if !(1..=MAX_PLAYERS).contains(&max_players) {
        return Err(ProtocolError::Invalid(
            "max_players",
            format!("{max_players} is not in 1..={MAX_PLAYERS}"),
        ));
    }
    Ok(())
}

/// A chat line: at most [`MAX_RAW_CHAT_CHARS`] characters as sent, and [`clean_chat`] must
/// leave some text of it.
pub fn validate_chat(text: &str) -> Result<(), ProtocolError> {
    let raw = text.chars().count();
    if raw > MAX_RAW_CHAT_CHARS {
        return Err(ProtocolError::Invalid(
            "chat",
            format!("too long: {raw} characters, at most {MAX_RAW_CHAT_CHARS} before cleaning"),
        ));
    }
    clean_chat(text).map(|_| ())
}

/// A marker's note: at most [`MAX_NOTE_CHARS`] characters, none of them control characters
/// (a note is one line of text; it may be empty).
pub fn validate_note(note: &str) -> Result<(), ProtocolError> {
    let n = note.chars().count();
    if n > MAX_NOTE_CHARS {
        return Err(ProtocolError::Invalid(
            "note",
            format!("{n} characters (at most {MAX_NOTE_CHARS})"),
        ));
    }
    if note.chars().any(char::is_control) {
        return Err(ProtocolError::Invalid(
            "note",
            "control characters are not allowed".into(),
        ));
    }
    Ok(())
}

/// Names are what a person types: [`clean_name`] must leave 1 to [`MAX_NAME_CHARS`]
/// characters of it, and the raw name may be at most [`MAX_RAW_NAME_CHARS`] characters.
/// Invisible characters are not refused here but stripped: the server keeps
/// `clean_name(name)`. Markup characters are allowed (a client shows names as text).
pub fn validate_name(name: &str) -> Result<(), ProtocolError> {
    let raw = name.chars().count();
    if raw > MAX_RAW_NAME_CHARS {
        return Err(ProtocolError::Invalid(
            "name",
            format!("too long: {raw} characters, at most {MAX_RAW_NAME_CHARS} before cleaning"),
        ));
    }
    clean_name(name).map(|_| ())
}

/// The name others see for `raw`: without control, format and line or paragraph separator
/// characters (Unicode categories Cc, Cf, Zl, Zp: right-to-left overrides, zero-width
/// spaces and joiners, byte order marks, tag characters, newlines), with every other
/// space (Zs) a plain one, runs of spaces collapsed and the ends trimmed, and at most
/// [`MAX_COMBINING_MARKS`] combining marks (Mn, Mc, Me) on each base character (marks with
/// no base before them are dropped). Refused when nothing is left or more than
/// [`MAX_NAME_CHARS`] characters are.
pub fn clean_name(raw: &str) -> Result<String, ProtocolError> {
    clean_text(raw, "name", MAX_NAME_CHARS)
}

/// The chat line others see for `raw`: cleaned as [`clean_name`] cleans a name (one line,
/// no invisible characters, spaces collapsed), refused when empty or longer than
/// [`MAX_CHAT_CHARS`].
pub fn clean_chat(raw: &str) -> Result<String, ProtocolError> {
    clean_text(raw, "chat", MAX_CHAT_CHARS)
}

fn clean_text(raw: &str, field: &'static str, max: usize) -> Result<String, ProtocolError> {
    use unicode_general_category::{GeneralCategory as G, get_general_category};
    let mut name = String::with_capacity(raw.len());
    // Marks on the last character kept; `None` before the first one.
    let mut marks: Option<usize> = None;
    for c in raw.chars() {
        match get_general_category(c) {
            G::Control | G::Format | G::LineSeparator | G::ParagraphSeparator => {}
            G::SpaceSeparator => {
                // Leading and repeated spaces are dropped here, a trailing one below.
                if !(name.is_empty() || name.ends_with(' ')) {
                    name.push(' ');
                    marks = Some(0);
                }
            }
            G::NonspacingMark | G::SpacingMark | G::EnclosingMark => {
                if let Some(n) = marks.as_mut().filter(|n| **n < MAX_COMBINING_MARKS) {
                    *n += 1;
                    name.push(c);
                }
            }
            _ => {
                name.push(c);
                marks = Some(0);
            }
        }
    }
    if name.ends_with(' ') {
        name.pop();
    }
    let count = name.chars().count();
    if count == 0 {
        Err(ProtocolError::Invalid(
            field,
            "empty once invisible characters are removed".into(),
        ))
    } else if count > max {
        Err(ProtocolError::Invalid(
            field,
            format!("too long: {count} characters, at most {max}"),
        ))
    } else {
        Ok(name)
    }
}

/// `name`, or `name (2)`, `name (3)`, ... the first that no entry of `taken` equals,
/// compared without regard to case (Unicode lowercase). The base is shortened, by
/// characters, where the suffix would make the name longer than [`MAX_NAME_CHARS`].
pub fn unique_name(name: &str, taken: &[&str]) -> String {
    let taken: Vec<String> = taken.iter().map(|t| t.to_lowercase()).collect();
    let free = |candidate: &str| {
        let lower = candidate.to_lowercase();
        !taken.contains(&lower)
    };
    if free(name) {
        return name.to_string();
    }
    (2usize..)
        .map(|n| {
            let suffix = format!(" ({n})");
            let room = MAX_NAME_CHARS.saturating_sub(suffix.chars().count());
            let base: String = name.chars().take(room).collect();
            format!("{}{suffix}", base.trim_end())
        })
        .find(|candidate| free(candidate))
        .expect("a finite list leaves some suffix free")
}

fn validate_code(code: &str) -> Result<(), ProtocolError> {
    if code.len() == ROOM_CODE_LEN && code.chars().all(|c| ROOM_CODE_ALPHABET.contains(c)) {
        Ok(())
    } else {
        Err(ProtocolError::Invalid(
            "code",
            format!("`{}` is not a room code", code.escape_default()),
        ))
    }
}

fn asset_name(field: &'static str, name: &str) -> Result<(), ProtocolError> {
    let ok = !name.is_empty()
        && name.len() <= MAX_ASSET_NAME
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(ProtocolError::Invalid(
            field,
            format!("`{}` is not a name", name.escape_default()),
        ))
    }
}

/// Decodes a client frame, in order: size, format, phase, contents.
pub fn decode_client(bytes: &[u8], phase: ConnectionPhase) -> Result<ClientMessage, ProtocolError> {
    if bytes.len() > MAX_CLIENT_FRAME {
        return Err(ProtocolError::TooLarge(bytes.len(), MAX_CLIENT_FRAME));
    }
    let (msg, rest): (ClientMessage, _) =
        postcard::take_from_bytes(bytes).map_err(|e| ProtocolError::Malformed(e.to_string()))?;
    // One message a frame: bytes after it are not ours to guess at.
    if !rest.is_empty() {
        return Err(ProtocolError::Malformed(format!(
            "{} bytes after the message",
            rest.len()
        )));
    }
    // One way to write each message: an overlong integer (postcard takes `0x80 0x00` for 0)
    // is not it.
    if encode_client(&msg) != bytes {
        return Err(ProtocolError::Malformed(
            "not written the canonical way".into(),
        ));
    }
    if !msg.allowed_in(phase) {
        return Err(ProtocolError::OutOfPhase(msg.name(), phase));
    }
    msg.validate()?;
    Ok(msg)
}

pub fn encode_client(msg: &ClientMessage) -> Vec<u8> {
    postcard::to_allocvec(msg).expect("client messages always serialize")
}

/// Encodes a server message; errors if it would exceed [`MAX_SERVER_FRAME`] (the caller
/// splits or trims, never sends a frame the client refuses).
pub fn encode_server(msg: &ServerMessage) -> Result<Vec<u8>, ProtocolError> {
    let bytes = postcard::to_allocvec(msg).expect("server messages always serialize");
    if bytes.len() > MAX_SERVER_FRAME {
        return Err(ProtocolError::TooLarge(bytes.len(), MAX_SERVER_FRAME));
    }
    Ok(bytes)
}

pub fn decode_server(bytes: &[u8]) -> Result<ServerMessage, ProtocolError> {
    if bytes.len() > MAX_SERVER_FRAME {
        return Err(ProtocolError::TooLarge(bytes.len(), MAX_SERVER_FRAME));
    }
    postcard::from_bytes(bytes).map_err(|e| ProtocolError::Malformed(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hello(name: &str) -> ClientMessage {
        ClientMessage::Hello {
            version: PROTOCOL_VERSION,
            name: name.into(),
            session: None,
        }
    }

    // Every message round-trips in its phase, and every prefix of one is refused: the
    // corpus in `tests/fuzz.rs` holds every variant with several values of each field.

    #[test]
    fn an_input_batch_is_small_on_the_wire() {
        // Tag, varint tick, length, then 5 bytes a frame: 8 frames of a steady input fit in
        // 45 bytes at tick 10^6.
        let msg = ClientMessage::Inputs {
            first: 1_000_000,
            frames: vec![
                InputFrame::from_input(DriverInput {
                    steering: -0.5,
                    throttle: 1.0,
                    ..Default::default()
                });
                8
            ],
        };
        assert_eq!(encode_client(&msg).len(), 1 + 3 + 1 + 8 * 5);
    }

    #[test]
    fn quantized_inputs_survive_nan_and_out_of_range_values() {
        let wild = DriverInput {
            steering: f32::NAN,
            throttle: 7.0,
            brake: -3.0,
            handbrake: f32::INFINITY,
            shift: 100,
        };
        let frame = InputFrame::from_input(wild);
        assert_eq!(
            frame,
            InputFrame {
                steering: 0,
                throttle: 255,
                brake: 0,
                handbrake: 255,
                shift: 1
            }
        );
        // Full left and right map to exactly ±1; a half pedal to within 1/510.
        let full = |s: f32| {
            InputFrame::from_input(DriverInput {
                steering: s,
                throttle: 0.5,
                ..Default::default()
            })
        };
        assert_eq!(full(1.0).to_input().steering, 1.0);
        assert_eq!(full(-1.0).to_input().steering, -1.0);
        assert!((full(0.0).to_input().throttle - 0.5).abs() <= 0.5 / 255.0 + 1e-6);
        // i8::MIN cannot come from a client's quantizer but may arrive: it means full left.
        let min = InputFrame {
            steering: i8::MIN,
            ..Default::default()
        };
        assert_eq!(min.to_input().steering, -1.0);
    }

    #[test]
    fn oversized_and_garbage_frames_are_errors_not_panics() {
        assert_eq!(
            decode_client(&vec![0u8; MAX_CLIENT_FRAME + 1], ConnectionPhase::Connected),
            Err(ProtocolError::TooLarge(
                MAX_CLIENT_FRAME + 1,
                MAX_CLIENT_FRAME
            ))
        );
        for garbage in [
            &[][..],
            &[0xff],
            &[0x00, 0xff, 0xff, 0xff, 0xff, 0xff],
            b"GET / HTTP/1.1",
        ] {
            assert!(
                matches!(
                    decode_client(garbage, ConnectionPhase::Connected),
                    Err(ProtocolError::Malformed(_))
                ),
                "{garbage:?}"
            );
        }
    }

    #[test]
    fn messages_out_of_phase_are_refused() {
        let start = encode_client(&ClientMessage::Start { force: true });
        assert_eq!(
            decode_client(&start, ConnectionPhase::Connected),
            Err(ProtocolError::OutOfPhase(
                "Start",
                ConnectionPhase::Connected
            ))
        );
        let inputs = encode_client(&ClientMessage::Inputs {
            first: 5,
            frames: vec![InputFrame::default()],
        });
        // A spectator cannot drive, nor a player before the race.
        assert!(decode_client(&inputs, ConnectionPhase::Spectator).is_err());
        assert!(decode_client(&inputs, ConnectionPhase::Player).is_err());
        // A second hello is out of place.
        assert!(decode_client(&encode_client(&hello("Ada")), ConnectionPhase::Lobby).is_err());
    }

    #[test]
    fn names_are_length_limited_and_markup_is_kept_as_text() {
        let ok = |n: &str| decode_client(&encode_client(&hello(n)), ConnectionPhase::Connected);
        assert!(ok("<b>Ada</b> & Bob").is_ok());
        assert_eq!(clean_name("<b>Ada</b> & Bob").unwrap(), "<b>Ada</b> & Bob");
        assert!(ok("Zoë 🏎").is_ok());
        assert!(ok(&"x".repeat(MAX_NAME_CHARS)).is_ok());
        // Spaces at the ends and control characters are stripped now, not refused.
        for fixable in [" Ada", "Ada\n", "A\u{0}da"] {
            assert!(ok(fixable).is_ok(), "{fixable:?}");
            assert_eq!(clean_name(fixable).unwrap(), "Ada", "{fixable:?}");
        }
        for bad in ["", " ", "\n\u{0}", &"x".repeat(MAX_NAME_CHARS + 1)] {
            assert!(
                matches!(ok(bad), Err(ProtocolError::Invalid("name", _))),
                "{bad:?}"
            );
        }
    }

    fn clean(raw: &str) -> String {
        clean_name(raw).unwrap_or_else(|e| panic!("{raw:?}: {e}"))
    }

    #[test]
    fn a_right_to_left_override_is_stripped_from_a_name() {
        assert_eq!(clean("Ada\u{202E}gnirts"), "Adagnirts");
        // And the other bidirectional controls: embeddings, isolates, marks.
        assert_eq!(
            clean(
                "\u{202A}\u{202B}\u{202C}\u{202D}\u{2066}\u{2067}\u{2068}\u{2069}\u{200E}\u{200F}Bo"
            ),
            "Bo"
        );
    }

    #[test]
    fn zero_width_characters_and_byte_order_marks_are_stripped() {
        // Zero-width space, non-joiner, joiner, word joiner, byte order mark, soft hyphen.
        assert_eq!(
            clean("A\u{200B}d\u{200C}a\u{200D}\u{2060}\u{FEFF}\u{AD}"),
            "Ada"
        );
    }

    #[test]
    fn tag_characters_are_stripped() {
        // U+E0041 TAG LATIN CAPITAL LETTER A ... U+E007F CANCEL TAG: invisible text.
        assert_eq!(clean("Ada\u{E0041}\u{E0042}\u{E007F}"), "Ada");
    }

    #[test]
    fn line_and_paragraph_separators_and_control_characters_are_stripped() {
        assert_eq!(
            clean("Ada\u{2028}Love\u{2029}lace\r\n\t\u{7F}\u{85}\u{1B}[31m"),
            "AdaLovelace[31m"
        );
    }

    #[test]
    fn other_spaces_become_one_plain_space_and_the_ends_are_trimmed() {
        assert_eq!(
            clean("\u{3000}Ada\u{A0}\u{A0} \u{2003}Lovelace\u{202F} "),
            "Ada Lovelace"
        );
        // Invisible characters between spaces do not keep them apart.
        assert_eq!(clean("Ada \u{200B} Bob"), "Ada Bob");
    }

    #[test]
    fn a_stack_of_combining_marks_keeps_two_on_its_base() {
        let tall = format!("A{}", "\u{301}".repeat(30));
        assert_eq!(clean(&tall), "A\u{301}\u{301}");
        // The expectations here are written for two.
        const { assert!(MAX_COMBINING_MARKS == 2) };
        // Each base gets its own allowance; enclosing and spacing marks count too.
        let zalgo = format!(
            "Z{}a{}l\u{20DD}\u{20DD}\u{20DD}g\u{93F}\u{93F}\u{93F}o",
            "\u{300}".repeat(5),
            "\u{316}".repeat(9)
        );
        assert_eq!(
            clean(&zalgo),
            "Z\u{300}\u{300}a\u{316}\u{316}l\u{20DD}\u{20DD}g\u{93F}\u{93F}o"
        );
        // Marks cannot hide behind a stripped character either.
        assert_eq!(clean("A\u{301}\u{200B}\u{301}\u{301}"), "A\u{301}\u{301}");
    }

    #[test]
    fn combining_marks_with_no_base_at_the_start_are_dropped() {
        assert_eq!(clean("\u{301}\u{302}Ada"), "Ada");
        assert_eq!(clean(" \u{202E}\u{301}Ada"), "Ada");
        assert!(clean_name("\u{301}\u{302}").is_err());
    }

    #[test]
    fn vietnamese_and_other_real_names_are_unchanged() {
        for name in [
            "Nguyễn",
            // The same, decomposed: e, circumflex, tilde.
            "Nguye\u{302}\u{303}n",
            "Trần Hưng Đạo",
            "Zoë 🏎\u{FE0F}",
            "Łukasz Żółć",
            "Μαρία",
            "王小明",
            "क्षत्रिय",
            "محمد",
            "<b>Ada</b> & Bob",
        ] {
            assert_eq!(clean(name), name);
        }
    }

    #[test]
    fn a_name_of_only_invisible_characters_is_refused() {
        for raw in [
            "",
            "   ",
            "\u{202E}",
            "\u{200B}\u{200D}\u{FEFF}\u{E0041}",
            "\u{2028}\u{2029}\u{3000}\n",
            "\u{301}\u{301}",
        ] {
            assert_eq!(
                clean_name(raw),
                Err(ProtocolError::Invalid(
                    "name",
                    "empty once invisible characters are removed".into()
                )),
                "{raw:?}"
            );
            assert!(
                decode_client(&encode_client(&hello(raw)), ConnectionPhase::Connected).is_err(),
                "{raw:?}"
            );
        }
    }

    #[test]
    fn a_chat_line_is_cleaned_as_a_name_is_and_bounded() {
        assert_eq!(
            clean_chat(" <script>gg</script>\u{202e}\n  wp ").unwrap(),
            "<script>gg</script> wp"
        );
        assert!(clean_chat("\u{200b}\u{feff}").is_err(), "nothing left");
        let longest = "é".repeat(MAX_CHAT_CHARS);
        assert!(validate_chat(&longest).is_ok());
        assert!(validate_chat(&format!("{longest}x")).is_err());
        // Invisible characters stripped do not count, up to the raw bound.
        let padded = format!("{}hi", "\u{200b}".repeat(MAX_RAW_CHAT_CHARS - 2));
        assert_eq!(clean_chat(&padded).unwrap(), "hi");
        assert!(validate_chat(&format!("{padded}\u{200b}")).is_err());
        // The longest line fits a client frame.
        let msg = ClientMessage::Chat {
            text: "\u{10348}".repeat(MAX_RAW_CHAT_CHARS),
        };
        assert!(encode_client(&msg).len() <= MAX_CLIENT_FRAME);
    }

    #[test]
    fn a_markers_note_is_one_line_of_at_most_its_limit() {
        let mark = |note: &str| ClientMessage::Mark {
            tick: 100,
            car: 1,
            note: note.into(),
        };
        assert!(mark("late on the brakes, turn 3").validate().is_ok());
        assert!(mark("").validate().is_ok());
        assert!(mark(&"é".repeat(MAX_NOTE_CHARS)).validate().is_ok());
        for bad in [
            "x".repeat(MAX_NOTE_CHARS + 1),
            "two\nlines".into(),
            "bell\u{7}".into(),
        ] {
            assert!(
                matches!(
                    mark(&bad).validate(),
                    Err(ProtocolError::Invalid("note", _))
                ),
                "{bad:?}"
            );
        }
        // A watcher and a driver may mark; not before a race.
        assert!(mark("x").allowed_in(ConnectionPhase::Spectator));
        assert!(mark("x").allowed_in(ConnectionPhase::Racing));
        assert!(!mark("x").allowed_in(ConnectionPhase::Player));
    }

    #[test]
    fn a_name_too_long_once_cleaned_is_refused_and_the_raw_name_is_bounded() {
        assert!(clean_name(&"x".repeat(MAX_NAME_CHARS + 1)).is_err());
        // Invisible padding does not count against the cleaned name...
        let padded = format!("{}{}", "x".repeat(MAX_NAME_CHARS), "\u{200B}".repeat(10));
        assert_eq!(clean(&padded), "x".repeat(MAX_NAME_CHARS));
        assert!(validate_name(&padded).is_ok());
        // ...but a raw name is at most four times the limit.
        let huge = format!("Ada{}", "\u{200B}".repeat(MAX_RAW_NAME_CHARS));
        assert_eq!(clean(&huge), "Ada");
        assert!(matches!(
            validate_name(&huge),
            Err(ProtocolError::Invalid("name", why)) if why.contains("too long")
        ));
        let just = format!("Ada{}", "\u{200B}".repeat(MAX_RAW_NAME_CHARS - 3));
        assert!(validate_name(&just).is_ok());
    }

    #[test]
    fn a_hello_with_a_right_to_left_override_in_its_name_decodes() {
        let msg = hello("\u{202E}Ada\u{200B}");
        assert_eq!(
            decode_client(&encode_client(&msg), ConnectionPhase::Connected),
            Ok(msg)
        );
        assert_eq!(clean("\u{202E}Ada\u{200B}"), "Ada");
    }

    #[test]
    fn a_name_taken_in_the_room_gets_the_first_free_suffix() {
        assert_eq!(unique_name("Ada", &[]), "Ada");
        assert_eq!(unique_name("Ada", &["Bob"]), "Ada");
        assert_eq!(unique_name("Ada", &["Ada"]), "Ada (2)");
        assert_eq!(unique_name("Ada", &["Ada", "Ada (2)"]), "Ada (3)");
        assert_eq!(unique_name("Ada", &["Ada (2)", "Ada"]), "Ada (3)");
        // A gap is filled.
        assert_eq!(unique_name("Ada", &["Ada", "Ada (3)"]), "Ada (2)");
        // Case does not tell names apart, in any script.
        assert_eq!(unique_name("ada", &["ADA"]), "ada (2)");
        assert_eq!(unique_name("ÉMILE", &["émile"]), "ÉMILE (2)");
        assert_eq!(unique_name("Ada", &["ada", "ADA (2)"]), "Ada (3)");
        let many: Vec<String> = std::iter::once("Bo".to_string())
            .chain((2..12).map(|n| format!("Bo ({n})")))
            .collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        assert_eq!(unique_name("Bo", &many), "Bo (12)");
    }

    #[test]
    fn a_long_name_is_shortened_so_its_suffix_fits() {
        let long = "x".repeat(MAX_NAME_CHARS);
        let got = unique_name(&long, &[&long]);
        assert_eq!(got, format!("{} (2)", "x".repeat(MAX_NAME_CHARS - 4)));
        assert_eq!(got.chars().count(), MAX_NAME_CHARS);
        // By characters, not bytes: a name of accented letters.
        let accented = "é".repeat(MAX_NAME_CHARS);
        let got = unique_name(&accented, &[&accented]);
        assert_eq!(got.chars().count(), MAX_NAME_CHARS);
        assert!(got.ends_with(" (2)"));
        // A cut that lands on a space does not leave two.
        let spaced = format!("{} bcdefghi", "a".repeat(MAX_NAME_CHARS - 10 - 4 + 1));
        assert_eq!(spaced.chars().count(), MAX_NAME_CHARS - 4);
        let taken = [spaced.as_str()];
        let got = unique_name(&spaced, &taken);
        assert!(!got.contains("  "), "{got:?}");
        assert!(got.chars().count() <= MAX_NAME_CHARS);
        // Every suffix up to two digits still fits, and every result is itself a valid name.
        let mut taken = vec![long.clone()];
        for _ in 0..120 {
            let refs: Vec<&str> = taken.iter().map(String::as_str).collect();
            let next = unique_name(&long, &refs);
            assert!(next.chars().count() <= MAX_NAME_CHARS, "{next}");
            assert_eq!(clean(&next), next);
            assert!(!taken.contains(&next));
            taken.push(next);
        }
        assert!(taken.contains(&format!("{} (121)", "x".repeat(MAX_NAME_CHARS - 6))));
    }

    #[test]
    fn room_requests_are_range_checked() {
        let create = |laps, max_players, track: &str| {
            decode_client(
                &encode_client(&ClientMessage::CreateRoom {
                    track: track.into(),
                    laps,
                    max_players,
                    car: "p917".into(),
                }),
                ConnectionPhase::Lobby,
            )
        };
        assert!(create(3, 16, "ring").is_ok());
        assert!(create(0, 16, "ring").is_err());
        assert!(create(3, 0, "ring").is_err());
        assert!(create(3, 65, "ring").is_err());
        assert!(create(3, 16, "../etc/passwd").is_err());
        let join = |code: &str| {
            decode_client(
                &encode_client(&ClientMessage::JoinRoom {
                    code: code.into(),
                    car: "hatch".into(),
                }),
                ConnectionPhase::Lobby,
            )
        };
        assert!(join("K7M2Q").is_ok());
        for bad in ["K7M2", "K7M2QQ", "k7m2q", "K0M2Q", "K7M2<"] {
            assert!(join(bad).is_err(), "{bad}");
        }
        let inputs = |n: usize| {
            decode_client(
                &encode_client(&ClientMessage::Inputs {
                    first: 0,
                    frames: vec![InputFrame::default(); n],
                }),
                ConnectionPhase::Racing,
            )
        };
        assert!(inputs(MAX_INPUTS_PER_MESSAGE).is_ok());
        assert!(inputs(0).is_err());
        assert!(inputs(MAX_INPUTS_PER_MESSAGE + 1).is_err());
    }

    #[test]
    fn server_messages_round_trip_and_respect_the_frame_limit() {
        let msgs = [
            ServerMessage::Welcome {
                version: PROTOCOL_VERSION,
                client: 3,
                session: 0xdead_beef_cafe,
                tick_hz: 120,
                snapshot_hz: 60,
            },
            ServerMessage::Refused(Refusal::Version { server: 1 }),
            ServerMessage::Lobby {
                code: "K7M2Q".into(),
                track: "ring".into(),
                laps: 3,
                players: vec![LobbyPlayer {
                    id: 0,
                    name: "<i>Ada</i>".into(),
                    car: "p917".into(),
                    ready: true,
                    host: true,
                    bot: false,
                    paint: [12, 200, 255],
                    loaded: false,
                }],
                you: Some(0),
                max_players: 16,
                starting: false,
            },
            ServerMessage::Countdown {
                now: 10,
                go: 370,
                grid: vec![0, 1, 2],
            },
            ServerMessage::Snapshot {
                seq: 7,
                tick: 400,
                baseline: Some(5),
                reference: [0, -1, 0],
                last_input: Some(398),
                cars: vec![1, 2, 3],
            },
            ServerMessage::Results(vec![ResultRow {
                car: 0,
                place: 1,
                finished: true,
                laps: 3,
                total: Some(26_000),
                best: Some(8_700),
                lap_times: vec![8_900, 8_700, 8_400],
            }]),
        ];
        for msg in msgs {
            let bytes = encode_server(&msg).unwrap();
            assert_eq!(decode_server(&bytes), Ok(msg));
        }
        // A room list too long for one frame is refused at encoding, not sent.
        let rooms = vec![
            RoomSummary {
                code: "K7M2Q".into(),
                track: "x".repeat(60),
                laps: 3,
                players: 1,
                max_players: 8,
                racing: false,
            };
            2000
        ];
        assert!(matches!(
            encode_server(&ServerMessage::Rooms(rooms)),
            Err(ProtocolError::TooLarge(_, MAX_SERVER_FRAME))
        ));
    }
}
