//! A room's lobby over real WebSockets: the start waits for every player's track (or the
//! host forces it), the host changes the next race and removes a player, and the chat
//! reaches everyone cleaned and held to its rate.

mod common;

use common::*;
use hempster::store::Store;
use hempster::{AppState, Limits};
use sim_core::protocol::{CHAT_BURST, ClientMessage, LobbyPlayer, Notice, Refusal, ServerMessage};
use std::time::Duration;

/// The test catalogue, and "short": the ring again with a grid of two.
async fn server() -> std::net::SocketAddr {
    let mut catalog = catalog();
    let mut short = (*catalog.track_data["ring"]).clone();
    short.start_slots.truncate(2);
    catalog.add_track("short".into(), short);
    let state = AppState::new(catalog, Limits::default(), Store::in_memory().unwrap());
    start_state(state).await
}

/// A lobby's fields.
#[derive(Debug)]
struct Lobby {
    track: String,
    laps: u8,
    max_players: u8,
    players: Vec<LobbyPlayer>,
    you: Option<u32>,
    starting: bool,
}

/// Messages until a lobby that `ok` accepts (lobbies merge changes, so an earlier one may
/// show only some), past chat; anything else is a failure.
async fn lobby_where(ws: &mut Ws, ok: impl Fn(&Lobby) -> bool) -> Lobby {
    loop {
        match recv(ws).await {
            ServerMessage::Lobby {
                track,
                laps,
                max_players,
                players,
                you,
                starting,
                ..
            } => {
                let l = Lobby {
                    track,
                    laps,
                    max_players,
                    players,
                    you,
                    starting,
                };
                if ok(&l) {
                    return l;
                }
            }
            ServerMessage::Chat { .. } => {}
            other => panic!("expected a lobby, got {other:?}"),
        }
    }
}

/// Ada hosting a room on the ring, Bob in it: (ada, bob, code, [Ada's, Bob's car id]).
async fn room_of_two(addr: std::net::SocketAddr) -> (Ws, Ws, String, [u32; 2]) {
    let (mut ada, _) = welcomed(addr, "Ada").await;
    send(&mut ada, &create("p917")).await;
    let (code, _, ada_id) = lobby(&mut ada).await;
    let (mut bob, _) = welcomed(addr, "Bob").await;
    send(&mut bob, &join(&code, "hatch")).await;
    let bob_id = lobby_where(&mut bob, |l| l.you.is_some())
        .await
        .you
        .unwrap();
    lobby_where(&mut ada, |l| l.players.len() == 2).await;
    (ada, bob, code, [ada_id.unwrap(), bob_id])
}

/// The next refusal, past lobbies, chat and the race's messages.
async fn refused(ws: &mut Ws) -> Refusal {
    loop {
        if let ServerMessage::Refused(r) = recv(ws).await {
            return r;
        }
    }
}

fn loaded(track: &str) -> ClientMessage {
    ClientMessage::Loaded {
        track: track.into(),
    }
}

/// Nothing but lobbies and chat arrives for `wait`: the race has not started.
async fn no_countdown(ws: &mut Ws, wait: Duration) {
    let until = tokio::time::Instant::now() + wait;
    while let Ok(m) = tokio::time::timeout_at(until, recv(ws)).await {
        assert!(
            matches!(m, ServerMessage::Lobby { .. } | ServerMessage::Chat { .. }),
            "{m:?}"
        );
    }
}

async fn countdown(ws: &mut Ws) {
    loop {
        if let ServerMessage::Countdown { .. } = recv(ws).await {
            return;
        }
    }
}

#[tokio::test]
async fn the_start_waits_until_every_player_has_loaded_the_track() {
    let addr = server().await;
    let (mut ada, mut bob, _, [_, bob_id]) = room_of_two(addr).await;
    send(&mut ada, &loaded("ring")).await;
    send(&mut ada, &ClientMessage::Start { force: false }).await;
    // Everyone sees the start waiting, and on whom.
    let l = lobby_where(&mut bob, |l| l.starting).await;
    let bob_row = l.players.iter().find(|p| p.id == bob_id).unwrap();
    assert!(!bob_row.loaded);
    assert!(l.players.iter().any(|p| p.host && p.loaded));
    // Another track loaded is not this room's.
    send(&mut bob, &loaded("short")).await;
    no_countdown(&mut ada, Duration::from_millis(600)).await;
    send(&mut bob, &loaded("ring")).await;
    countdown(&mut ada).await;
    countdown(&mut bob).await;
}

#[tokio::test]
async fn the_host_may_start_at_once_whoever_has_not_loaded_the_track() {
    let addr = server().await;
    let (mut ada, mut bob, _, _) = room_of_two(addr).await;
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    countdown(&mut ada).await;
    countdown(&mut bob).await;
}

#[tokio::test]
async fn the_host_changes_the_next_races_track_laps_and_player_limit_for_everyone() {
    let addr = server().await;
    let (mut ada, mut bob, code, _) = room_of_two(addr).await;
    send(&mut ada, &loaded("ring")).await;
    send(&mut bob, &loaded("ring")).await;
    lobby_where(&mut ada, |l| l.players.iter().all(|p| p.loaded)).await;
    // Only the host changes the room.
    let set = |track: &str, laps, max_players| ClientMessage::SetRoom {
        track: track.into(),
        laps,
        max_players,
    };
    send(&mut bob, &set("short", 5, 2)).await;
    assert_eq!(refused(&mut bob).await, Refusal::NotHost);
    send(&mut ada, &set("nowhere", 5, 2)).await;
    assert_eq!(refused(&mut ada).await, Refusal::UnknownTrack);
    // The short track's grid of two caps the limit asked for; nobody has it loaded yet.
    send(&mut ada, &set("short", 5, 8)).await;
    for ws in [&mut ada, &mut bob] {
        let l = lobby_where(ws, |l| l.track == "short").await;
        assert_eq!((l.laps, l.max_players), (5, 2));
        assert!(l.players.iter().all(|p| !p.loaded), "{l:?}");
    }
    // No seat left for an autopilot; a limit under the players seated keeps their seats.
    send(&mut ada, &ClientMessage::SetBots { count: 3 }).await;
    send(&mut ada, &set("short", 1, 1)).await;
    let l = lobby_where(&mut ada, |l| l.laps == 1).await;
    assert_eq!((l.max_players, l.players.len()), (2, 2));
    assert!(l.players.iter().all(|p| !p.bot));
    // The room list says it too.
    let api = http_get(addr, "/api/rooms").await;
    assert!(api.contains(&code) && api.contains("short"), "{api}");
    // Back on the ring, for one of three with an autopilot.
    send(&mut ada, &set("ring", 2, 3)).await;
    send(&mut ada, &ClientMessage::SetBots { count: 5 }).await;
    let l = lobby_where(&mut bob, |l| l.track == "ring" && l.players.len() == 3).await;
    assert_eq!((l.laps, l.max_players), (2, 3));
    assert_eq!(l.players.iter().filter(|p| p.bot).count(), 1);
}

#[tokio::test]
async fn the_host_removes_a_player_who_may_not_come_back() {
    let addr = server().await;
    let (mut ada, mut bob, code, [ada_id, bob_id]) = room_of_two(addr).await;
    // Bob may not remove Ada.
    send(&mut bob, &ClientMessage::Remove { id: ada_id }).await;
    assert_eq!(refused(&mut bob).await, Refusal::NotHost);
    send(&mut ada, &ClientMessage::Remove { id: bob_id }).await;
    assert_eq!(recv(&mut bob).await, ServerMessage::Notice(Notice::Removed));
    lobby_where(&mut ada, |l| l.players.len() == 1).await;
    // He is in no room now: lobby messages are out of his phase, and the room turns him
    // away.
    send(&mut bob, &ClientMessage::Ready { ready: true }).await;
    assert!(matches!(refused(&mut bob).await, Refusal::Protocol(why) if why.contains("Ready")));
    send(&mut bob, &join(&code, "hatch")).await;
    assert_eq!(refused(&mut bob).await, Refusal::Removed);
    // Not during a race (the connection's phase refuses it before the room hears it).
    let (mut cy, _) = welcomed(addr, "Cy").await;
    send(&mut cy, &join(&code, "hatch")).await;
    let cy_id = lobby_where(&mut cy, |l| l.you.is_some()).await.you.unwrap();
    send(&mut ada, &ClientMessage::Start { force: true }).await;
    countdown(&mut ada).await;
    send(&mut ada, &ClientMessage::Remove { id: cy_id }).await;
    assert!(matches!(refused(&mut ada).await, Refusal::Protocol(why) if why.contains("Remove")));
}

/// Messages until the chat lines `n` long, failing on a refusal.
async fn chat_lines(ws: &mut Ws, n: usize) -> Vec<(String, String)> {
    let mut lines = Vec::new();
    while lines.len() < n {
        match recv(ws).await {
            ServerMessage::Chat { from, text } => lines.push((from, text)),
            ServerMessage::Lobby { .. } => {}
            other => panic!("expected chat, got {other:?}"),
        }
    }
    lines
}

#[tokio::test]
async fn chat_reaches_every_member_cleaned_and_a_flood_is_held_to_its_rate() {
    let addr = server().await;
    let (mut ada, mut bob, code, _) = room_of_two(addr).await;
    let (mut cy, _) = welcomed(addr, "Cy").await;
    send(&mut cy, &ClientMessage::Spectate { code: code.clone() }).await;
    lobby_where(&mut cy, |l| l.players.len() == 2).await;
    // Markup stays text; a right-to-left override and the spaces around are cleaned off.
    let said = ClientMessage::Chat {
        text: "  <b>gg</b>\u{202e} ".into(),
    };
    send(&mut bob, &said).await;
    for ws in [&mut ada, &mut bob, &mut cy] {
        assert_eq!(
            chat_lines(ws, 1).await,
            [("Bob".to_string(), "<b>gg</b>".to_string())]
        );
    }
    // A spectator chats too.
    let hello = ClientMessage::Chat {
        text: "hello".into(),
    };
    send(&mut cy, &hello).await;
    assert_eq!(chat_lines(&mut ada, 1).await[0].0, "Cy");
    // Nothing left once cleaned is refused.
    let blank = ClientMessage::Chat {
        text: "\u{200b}\u{202e}".into(),
    };
    send(&mut ada, &blank).await;
    assert!(matches!(refused(&mut ada).await, Refusal::Protocol(why) if why.contains("chat")));
    // A flood: Ada's burst goes through, the next line is refused (the rate is far below
    // a line per few ms), and the others hear only the burst.
    for k in 0..CHAT_BURST + 1 {
        let line = ClientMessage::Chat {
            text: format!("line {k}"),
        };
        send(&mut ada, &line).await;
    }
    let mut heard = 0;
    loop {
        match recv(&mut ada).await {
            ServerMessage::Chat { .. } => heard += 1,
            ServerMessage::Lobby { .. } => {}
            ServerMessage::Refused(Refusal::Limit(why)) => {
                assert!(why.contains("chat"), "{why}");
                break;
            }
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(heard, CHAT_BURST);
    let bob_heard = chat_lines(&mut bob, 1 + CHAT_BURST as usize).await;
    assert_eq!(
        bob_heard.last().unwrap().1,
        format!("line {}", CHAT_BURST - 1)
    );
    // Whoever joins now reads the chat so far.
    let (mut dee, _) = welcomed(addr, "Dee").await;
    send(&mut dee, &join(&code, "p917")).await;
    let lines = chat_lines(&mut dee, 2 + CHAT_BURST as usize).await;
    assert_eq!(lines[0], ("Bob".to_string(), "<b>gg</b>".to_string()));
}
