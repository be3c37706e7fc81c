//! One WebSocket connection: the hello/welcome handshake, the connection's
//! [`ConnectionPhase`], and every frame checked by [`protocol::decode_client`] before
//! anything acts on it.
//!
//! Reactions to bad input, by kind: a frame that is too large, not binary, or not a message
//! of the protocol closes the connection with the reason; a well-formed message that is out
//! of place or out of range is answered with [`Refusal::Protocol`] and dropped (inputs and
//! acks that crossed the end of a race on the wire are dropped without a word); a client
//! that does not read its messages is closed when its outbox fills. None of these reach a
//! room.

use crate::AppState;

use crate::room::{
    Membership, Outbox, Owner, RoomCommand, RoomConfig, RoomHandle, RoomLimits, RoomTrack,
};
use axum::extract::ws::{CloseFrame, Message, WebSocket, close_code};
use futures_util::{SinkExt, StreamExt};
use sim_core::protocol::{
    self, ClientMessage, ConnectionPhase, MAX_CLIENT_FRAME, Notice, PROTOCOL_VERSION,
    ProtocolError, Refusal, ServerMessage,
};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use tokio::sync::oneshot;

/// Messages queued for one client before it counts as a slow consumer: a second of
/// snapshots at 60 Hz and then some.
pub const OUTBOX: usize = 128;

/// How long a closing handshake may take before the socket is dropped.
const CLOSE_GRACE: std::time::Duration = std::time::Duration::from_secs(2);

/// Longest close reason a close frame carries, bytes (RFC 6455: 125 less the code).
const MAX_CLOSE_REASON: usize = 123;

static NEXT_CLIENT: AtomicU32 = AtomicU32::new(1);
static NEXT_CONNECTION: AtomicU64 = AtomicU64::new(1);

/// Serves one upgraded connection from `peer` until it closes.
pub async fn serve(socket: WebSocket, state: AppState, peer: SocketAddr) {
    let metrics = state.metrics.clone();
    metrics.connections.inc();
    metrics.clients.inc();
    let idle = state.limits.idle_timeout;
    let (mut sink, mut stream) = socket.split();
    let (outbox, mut queue, closer) = Outbox::new(OUTBOX);
    let (close_tx, mut close_rx) = oneshot::channel::<String>();
    let (gone_tx, mut gone_rx) = oneshot::channel::<()>();

    // The writer: everything this client is sent goes through its outbox, in order, and a
    // ping a third of the idle timeout after the last, which a live client answers.
    let writer_metrics = metrics.clone();
    let writer = tokio::spawn(async move {
        let mut ping = tokio::time::interval(idle / 3);
        ping.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        ping.tick().await;
        let reason = loop {
            // A close asked for first; then everything queued goes out before the reader's
            // close, so a refusal reaches the client ahead of the close that follows it.
            let out = tokio::select! {
                biased;
                () = closer.asked() => break closer.reason(),
                message = queue.recv() => {
                    // Every sender gone: the reader has ended, perhaps with a reason.
                    let Some(message) = message else { break close_rx.try_recv().ok() };
                    match protocol::encode_server(&message) {
                        Ok(bytes) => {
                            if matches!(message, ServerMessage::Snapshot { .. }) {
                                writer_metrics.snapshot_bytes.observe(bytes.len() as f64);
                            }
                            writer_metrics.frames_out.inc();
                            writer_metrics.bytes_out.inc_by(bytes.len() as u64);
                            Message::Binary(bytes.into())
                        }
                        Err(e) => {
                            eprintln!("warning: not sent: {e}");
                            continue;
                        }
                    }
                }
                _ = ping.tick() => Message::Ping(Default::default()),
                reason = &mut close_rx => break reason.ok(),
            };
            // A client that stops reading blocks this send; a close still ends it.
            tokio::select! {
                biased;
                () = closer.asked() => break closer.reason(),
                sent = sink.send(out) => {
                    if sent.is_err() {
                        break None;
                    }
                }
            }
        };
        if let Some(reason) = reason {
            // A stuck client may not take even the close frame: give it a moment.
            let close = Message::Close(Some(CloseFrame {
                code: if reason.starts_with("frame too large") {
                    close_code::SIZE
                } else {
                    close_code::POLICY
                },
                reason: truncate(&reason, MAX_CLOSE_REASON).into(),
            }));
            let _ = tokio::time::timeout(CLOSE_GRACE, sink.send(close)).await;
        }
        let _ = tokio::time::timeout(CLOSE_GRACE, sink.close()).await;
        let _ = gone_tx.send(());
    });

    let mut connection = Connection {
        client: NEXT_CLIENT.fetch_add(1, Ordering::Relaxed),
        id: NEXT_CONNECTION.fetch_add(1, Ordering::Relaxed),
        token: None,
        peer,
        phase: ConnectionPhase::Connected,
        name: String::new(),
        room: None,
        membership: Arc::default(),
        outbox,
        state,
    };
    let mut close_reason = None;
    loop {
        // The writer ends first when it closes a slow client.
        let frame = tokio::select! {
            frame = tokio::time::timeout(idle, stream.next()) => frame,
            _ = &mut gone_rx => break,
        };
        let frame = match frame {
            Ok(Some(Ok(frame))) => frame,
            Ok(Some(Err(e))) => {
                // The frame's header already said too much: refused before its payload.
                let text = e.to_string();
                close_reason = Some(if text.contains("too long") || text.contains("too big") {
                    format!("frame too large: at most {MAX_CLIENT_FRAME} bytes")
                } else {
                    format!("bad frame: {text}")
                });
                break;
            }
            Ok(None) => break,
            Err(_) => {
                close_reason = Some(format!("idle: nothing heard for {} s", idle.as_secs()));
                break;
            }
        };
        let bytes = match frame {
            Message::Binary(bytes) => bytes,
            Message::Text(_) => {
                close_reason = Some("binary frames only".to_string());
                break;
            }
            Message::Close(_) => break,
            Message::Ping(_) | Message::Pong(_) => continue,
        };
        metrics.frames_in.inc();
        metrics.bytes_in.inc_by(bytes.len() as u64);
        connection.refresh_phase();
        match protocol::decode_client(&bytes, connection.phase) {
            Ok(message) => {
                if let Err(reason) = connection.handle(message).await {
                    close_reason = Some(reason);
                    break;
                }
            }
            Err(e) => {
                metrics.protocol_errors.inc();
                match e {
                    ProtocolError::TooLarge(..) | ProtocolError::Malformed(_) => {
                        close_reason = Some(e.to_string());
                        break;
                    }
                    // Inputs and acks sent as the race ended cross the results on the wire:
                    // the client could not know, so they are dropped without a word.
                    ProtocolError::OutOfPhase("Inputs" | "Ack", ConnectionPhase::Player) => {}
                    ProtocolError::OutOfPhase(..) | ProtocolError::Invalid(..) => {
                        connection
                            .reply(ServerMessage::Refused(Refusal::Protocol(e.to_string())))
                            .await;
                    }
                }
            }
        }
    }
    connection.leave_room().await;
    if let Some(token) = connection.token {
        connection.state.sessions.close(token, connection.id);
    }
    if let Some(reason) = close_reason {
        let _ = close_tx.send(reason);
    } else {
        drop(close_tx);
    }
    drop(connection);
    let _ = writer.await;
    // The client answers our close with its own: read until then (briefly), so the socket
    // closes without unread bytes, which would reset it and lose the close frame.
    let _ = tokio::time::timeout(CLOSE_GRACE, async {
        while let Some(Ok(_)) = stream.next().await {}
    })
    .await;
    metrics.clients.dec();
}

/// `text` cut to at most `max` bytes on a character boundary.
fn truncate(text: &str, max: usize) -> String {
    let mut end = text.len().min(max);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    text[..end].to_string()
}

struct Connection {
    client: u32,
    /// This connection's number (a client may have had several).
    id: u64,
    /// The session it holds, once welcomed.
    token: Option<u64>,
    peer: SocketAddr,
    phase: ConnectionPhase,
    name: String,
    room: Option<RoomHandle>,
    /// What the room says of this client: its car (a joiner during a race gets one after),
    /// its removal.
    membership: Arc<Membership>,
    outbox: Outbox,
    state: AppState,
}

impl Connection {
    /// A player drives while the room races, and is back in the lobby after; one the host
    /// removed is in no room.
    fn refresh_phase(&mut self) {
        if self.room.is_some() && self.membership.removed() {
            self.room = None;
            self.phase = ConnectionPhase::Lobby;
        }
        let racing = self.room.as_ref().is_some_and(RoomHandle::racing);
        let seated = self.membership.seated();
        self.phase = match self.phase {
            ConnectionPhase::Player if racing => ConnectionPhase::Racing,
            ConnectionPhase::Racing if !racing => ConnectionPhase::Player,
            // Joined during a race: a player once it is over.
            ConnectionPhase::Spectator if seated && !racing => ConnectionPhase::Player,
            phase => phase,
        };
    }

    async fn reply(&self, message: ServerMessage) {
        self.outbox.reply(message).await;
    }

    /// Acts on a checked message; an error ends the connection with that reason.
    async fn handle(&mut self, message: ClientMessage) -> Result<(), String> {
        match message {
            ClientMessage::Hello {
                version,
                name,
                session,
            } => {
                if version != PROTOCOL_VERSION {
                    self.reply(ServerMessage::Refused(Refusal::Version {
                        server: PROTOCOL_VERSION,
                    }))
                    .await;
                    return Err(format!(
                        "protocol version {version}, this server speaks {PROTOCOL_VERSION}"
                    ));
                }
                let rate = self.state.limits.hellos_per_second;
                if !self.state.sessions.allow_hello(self.peer.ip(), rate) {
                    self.state.metrics.refused_hellos.inc();
                    let why = format!("more than {rate} connections a second from your address");
                    self.reply(ServerMessage::Refused(Refusal::Limit(why.clone())))
                        .await;
                    return Err(format!("too many hellos: {why}"));
                }
                // Decoding checked that a name is left once cleaned.
                let clean = protocol::clean_name(&name).map_err(|e| e.to_string())?;
                let renamed = clean != name;
                self.name = clean;
                self.phase = ConnectionPhase::Lobby;
                let opened = self
                    .state
                    .sessions
                    .open(session, self.client, self.id, &self.outbox);
                // Back again: the same client, as the rooms know it; an older connection
                // still holding the session is closed (the newest is the person's).
                self.client = opened.client;
                self.token = Some(opened.token);
                if let Some(old) = opened.replaced {
                    old.close("replaced by a newer connection of this session");
                }
                self.reply(ServerMessage::Welcome {
                    version: PROTOCOL_VERSION,
                    client: self.client,
                    session: opened.token,
                    tick_hz: sim_core::tick::TICK_HZ as u16,
                    snapshot_hz: 60,
                })
                .await;
                if renamed {
                    self.reply(ServerMessage::Notice(Notice::Renamed {
                        name: self.name.clone(),
                    }))
                    .await;
                }
            }
            ClientMessage::ListRooms => {
                self.reply(ServerMessage::Rooms(self.state.rooms.summaries()))
                    .await;
            }
            ClientMessage::CreateRoom {
                track,
                laps,
                max_players,
                car,
            } => {
                let Some((track, max_players)) = self.room_track(&track, max_players) else {
                    self.reply(ServerMessage::Refused(Refusal::UnknownTrack))
                        .await;
                    return Ok(());
                };
                if !self.state.catalog.has_car(&car) {
                    self.reply(ServerMessage::Refused(Refusal::UnknownCar))
                        .await;
                    return Ok(());
                }
                let config = RoomConfig {
                    track,
                    laps,
                    max_players,
                    time_scale: self.state.limits.time_scale,
                    store: self.state.store.clone(),
                    archive: self.state.archive.clone(),
                    metrics: self.state.metrics.clone(),
                    max_spectators: self.state.limits.max_spectators,
                };
                let limits = RoomLimits {
                    total: self.state.limits.max_rooms,
                    per_client: self.state.limits.rooms_per_client,
                    per_address: self.state.limits.rooms_per_address,
                };
                let owner = Owner {
                    client: self.client,
                    ip: self.peer.ip(),
                };
                match self.state.rooms.create(config, limits, owner) {
                    Ok(room) => self.join(room, Some(car)).await,
                    Err(r) => self.reply(ServerMessage::Refused(r)).await,
                }
            }
            ClientMessage::JoinRoom { code, car } => {
                if !self.state.catalog.has_car(&car) {
                    self.reply(ServerMessage::Refused(Refusal::UnknownCar))
                        .await;
                    return Ok(());
                }
                match self.state.rooms.get(&code) {
                    Some(room) => self.join(room, Some(car)).await,
                    None => {
                        self.reply(ServerMessage::Refused(Refusal::NoSuchRoom))
                            .await
                    }
                }
            }
            ClientMessage::Spectate { code } => match self.state.rooms.get(&code) {
                Some(room) => self.join(room, None).await,
                None => {
                    self.reply(ServerMessage::Refused(Refusal::NoSuchRoom))
                        .await
                }
            },
            ClientMessage::Ready { ready } => {
                self.tell_room(RoomCommand::Ready {
                    client: self.client,
                    ready,
                })
                .await
            }
            ClientMessage::Start { force } => {
                self.tell_room(RoomCommand::Start {
                    client: self.client,
                    force,
                })
                .await
            }
            ClientMessage::Loaded { track } => {
                self.tell_room(RoomCommand::Loaded {
                    client: self.client,
                    track,
                })
                .await
            }
            ClientMessage::SetRoom {
                track,
                laps,
                max_players,
            } => match self.room_track(&track, max_players) {
                Some((track, max_players)) => {
                    self.tell_room(RoomCommand::SetRoom {
                        client: self.client,
                        track,
                        laps,
                        max_players,
                    })
                    .await
                }
                None => {
                    self.reply(ServerMessage::Refused(Refusal::UnknownTrack))
                        .await
                }
            },
            ClientMessage::Remove { id } => {
                self.tell_room(RoomCommand::Remove {
                    client: self.client,
                    id,
                })
                .await
            }
            ClientMessage::Chat { text } => {
                // Decoding checked that some text is left once cleaned.
                let text = protocol::clean_chat(&text).map_err(|e| e.to_string())?;
                self.tell_room(RoomCommand::Chat {
                    client: self.client,
                    text,
                })
                .await
            }
            ClientMessage::SetBots { count } => {
                self.tell_room(RoomCommand::SetBots {
                    client: self.client,
                    count,
                })
                .await
            }
            ClientMessage::Leave => {
                self.leave_room().await;
                self.phase = ConnectionPhase::Lobby;
            }
            ClientMessage::Ping { nonce } => {
                self.reply(ServerMessage::Pong {
                    nonce,
                    tick: self.state.tick(),
                })
                .await
            }
            ClientMessage::Inputs { first, frames } => {
                if let Some(room) = &self.room {
                    // Never wait on a busy room for inputs: a flood loses only its own frames.
                    let _ = room.commands.try_send(RoomCommand::Inputs {
                        client: self.client,
                        first,
                        frames,
                    });
                }
            }
            ClientMessage::Mark { tick, car, note } => {
                self.tell_room(RoomCommand::Mark {
                    client: self.client,
                    tick,
                    car,
                    note,
                })
                .await
            }
            ClientMessage::SetCar { car, paint } => {
                if !self.state.catalog.has_car(&car) {
                    self.reply(ServerMessage::Refused(Refusal::UnknownCar))
                        .await;
                    return Ok(());
                }
                self.tell_room(RoomCommand::SetCar {
                    client: self.client,
                    car,
                    paint,
                })
                .await
            }
            ClientMessage::SetAids { aids } => {
                self.tell_room(RoomCommand::SetAids {
                    client: self.client,
                    aids,
                })
                .await
            }
            ClientMessage::Ack { snapshot } => {
                if let Some(room) = &self.room {
                    // Like inputs: a busy room may lose an ack; the next one replaces it.
                    let _ = room.commands.try_send(RoomCommand::Ack {
                        client: self.client,
                        seq: snapshot,
                    });
                }
            }
        }
        Ok(())
    }

    async fn join(&mut self, room: RoomHandle, car: Option<String>) {
        let (reply, answer) = oneshot::channel();
        // A fresh seat for each room joined: an old room cannot seat this client anew.
        self.membership = Arc::default();
        let sent = room
            .commands
            .send(RoomCommand::Join {
                client: self.client,
                name: self.name.clone(),
                car,
                outbox: self.outbox.clone(),
                membership: self.membership.clone(),
                reply,
            })
            .await;
        match (sent, answer.await) {
            (Ok(()), Ok(Ok(car))) => {
                self.room = Some(room);
                // A player joining during a race watches it first (the room said so).
                self.phase = if car.is_some() {
                    ConnectionPhase::Player
                } else {
                    ConnectionPhase::Spectator
                };
            }
            (Ok(()), Ok(Err(refusal))) => self.reply(ServerMessage::Refused(refusal)).await,
            // The room closed between the lookup and the join.
            _ => {
                self.reply(ServerMessage::Refused(Refusal::NoSuchRoom))
                    .await
            }
        }
    }

    /// The catalogue's track `name`, and `max_players` kept to the server's limit and the
    /// track's grid; `None` for a track the server does not have.
    fn room_track(&self, name: &str, max_players: u8) -> Option<(RoomTrack, u8)> {
        let slots = self.state.catalog.track(name)?.grid_slots;
        let max_players = max_players
            .min(self.state.limits.max_players)
            .min(slots.min(u8::MAX as usize) as u8);
        let catalog = &self.state.catalog;
        let (track, digest) = match catalog.track_with_digest(name) {
            Some(found) => found,
            None => (catalog.track_data.get(name)?.clone(), 0),
        };
        let track = RoomTrack {
            name: name.to_string(),
            track,
            digest,
        };
        Some((track, max_players))
    }

    async fn tell_room(&self, command: RoomCommand) {
        if let Some(room) = &self.room {
            let _ = room.commands.send(command).await;
        }
    }

    async fn leave_room(&mut self) {
        if let Some(room) = self.room.take() {
            let _ = room
                .commands
                .send(RoomCommand::Leave {
                    client: self.client,
                    outbox: self.outbox.clone(),
                })
                .await;
        }
    }
}
