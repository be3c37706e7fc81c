//! Fixtures for tests of the network client ([`NetClient`]): room ABCDE on the ring, Ada
//! driving car 1 and hosting, Bob driving car 2, a countdown from tick 0 to Go at 360, and
//! the server's messages to give the client. Compiled for sim-core's own tests and, with
//! the `fixtures` feature, for other crates' tests (the web client's HUD).

use crate::client::{NetClient, Want};
use crate::protocol::{
    ClientMessage, ConnectionPhase, InputFrame, LobbyPlayer, PROTOCOL_VERSION, ServerMessage,
    decode_client, encode_server,
};
use crate::snapshot::{CarSnapshot, SnapshotCars};
use crate::tick::Tick;
use crate::track::Track;
use crate::world::{Spawn, World};
use glam::{DVec3, IVec3};

/// The ring, the track the fixtures' room races on.
pub fn ring() -> Track {
    crate::track::builtin_track("ring").unwrap()
}

/// Gives `c` the server's message `m`, received at page time `now_ms`.
pub fn give(c: &mut NetClient, m: ServerMessage, now_ms: f64) {
    c.receive(&encode_server(&m).unwrap(), now_ms).unwrap();
}

/// The server's welcome with session token `session`.
pub fn welcome(session: u64) -> ServerMessage {
    ServerMessage::Welcome {
        version: PROTOCOL_VERSION,
        client: 5,
        session,
        tick_hz: 120,
        snapshot_hz: 60,
    }
}

/// Room ABCDE's lobby, `laps` laps of the ring: `players` (id, name), car 1 hosting, `you`.
pub fn lobby(laps: u8, players: &[(u32, &str)], you: Option<u32>) -> ServerMessage {
    ServerMessage::Lobby {
        code: "ABCDE".into(),
        track: "ring".into(),
        laps,
        players: players
            .iter()
            .map(|&(id, name)| LobbyPlayer {
                id,
                name: name.into(),
                car: "p917".into(),
                ready: true,
                host: id == 1,
                bot: false,
                paint: crate::protocol::DEFAULT_PAINTS[id as usize % 8],
                loaded: false,
            })
            .collect(),
        you,
        max_players: 8,
        starting: false,
    }
}

/// The countdown of cars 1 and 2 from tick 0 to Go at 360.
pub fn countdown() -> ServerMessage {
    ServerMessage::Countdown {
        now: 0,
        go: 360,
        grid: vec![1, 2],
    }
}

/// Ada's client wanting `want`, car `you`, `laps` laps, `track` set if given, counting down.
pub fn counting_down_as(
    want: Want,
    you: Option<u32>,
    laps: u8,
    track: Option<&Track>,
) -> NetClient {
    let mut c = NetClient::new("Ada", "p917", want);
    if let Some(track) = track {
        c.set_track(track.clone()).unwrap();
    }
    give(&mut c, lobby(laps, &[(1, "Ada"), (2, "Bob")], you), 0.0);
    give(&mut c, countdown(), 0.0);
    c.take_outgoing();
    c
}

/// Car 1 of [`counting_down_as`] in a one-lap race without the track (as a bot runs).
pub fn counting_down() -> NetClient {
    counting_down_as(Want::Join("ABCDE".into()), Some(1), 1, None)
}

/// Car 1 of [`counting_down_as`] in a one-lap race with `track` (the ring) loaded.
pub fn on_the_grid(track: &Track) -> NetClient {
    counting_down_as(Want::Join("ABCDE".into()), Some(1), 1, Some(track))
}

/// Snapshot `seq` at `tick`: cars 1, 2 on the ring's grid, inputs applied to `last_input`.
pub fn standing(seq: u32, tick: Tick, last_input: Option<Tick>) -> ServerMessage {
    standing_off(seq, tick, last_input, DVec3::ZERO)
}

/// As [`standing`], car 1 `off` from its slot, m.
pub fn standing_off(seq: u32, tick: Tick, last_input: Option<Tick>, off: DVec3) -> ServerMessage {
    let track = ring();
    let assembly = crate::blueprint::builtin_car("p917").unwrap();
    let mut world = World::on_track(&track).unwrap();
    let cars = (0..2)
        .map(|k| {
            let mut slot = track.start_slots[k];
            if k == 0 {
                slot.position += off;
            }
            let e = world.spawn(&assembly, Spawn::on_slot(&slot, 0.0));
            (
                k as u32 + 1,
                CarSnapshot::of(IVec3::ZERO, &world.car_state(e).unwrap()),
            )
        })
        .collect();
    snapshot(seq, tick, last_input, cars)
}

/// Snapshot `seq` at `tick` of `cars` (id, car), absolute, inputs applied to `last_input`.
pub fn snapshot(
    seq: u32,
    tick: Tick,
    last_input: Option<Tick>,
    cars: Vec<(u32, CarSnapshot)>,
) -> ServerMessage {
    ServerMessage::Snapshot {
        seq,
        tick,
        baseline: None,
        reference: [0; 3],
        last_input,
        cars: SnapshotCars { tick, cars }.encode(IVec3::ZERO, None),
    }
}

/// The messages `c` has queued, taken and decoded (in whichever phase admits each).
pub fn sent(c: &mut NetClient) -> Vec<ClientMessage> {
    c.take_outgoing()
        .iter()
        .filter_map(|f| {
            use ConnectionPhase::*;
            [Connected, Lobby, Player, Racing]
                .into_iter()
                .find_map(|p| decode_client(f, p).ok())
        })
        .collect()
}

/// The inputs messages of [`sent`]: (first tick, frames).
pub fn inputs(c: &mut NetClient) -> Vec<(Tick, Vec<InputFrame>)> {
    sent(c)
        .into_iter()
        .filter_map(|m| match m {
            ClientMessage::Inputs { first, frames } => Some((first, frames)),
            _ => None,
        })
        .collect()
}

/// Where `c` draws its player's own car at page time `now_ms`, m.
pub fn drawn(c: &NetClient, now_ms: f64) -> DVec3 {
    let you = c.you().unwrap();
    let (_, pose) = c
        .poses(now_ms)
        .into_iter()
        .find(|(id, _)| *id == you)
        .unwrap();
    pose.position.to_world()
}
