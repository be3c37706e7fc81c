//! One WebSocket connection: the hello/welcome handshake, the connection's [`Phase`], and
//! every frame checked by [`protocol::decode_client`] before anything acts on it.
//!
//! Reactions to bad input, by kind: a frame that is too large, not binary, or not a message
//! of the protocol closes the connection with the reason; a well-formed message that is out
//! of place or out of range is answered with [`Refusal::Protocol`] and dropped (inputs and
//! acks that crossed the end of a race on the wire are dropped without a word); a client
//! that does not read its messages is closed when its outbox fills. None of these reach a
//! room.

use crate::AppState;
use crate::metrics::Metrics;
use crate::room::{Outbox, RoomCommand, RoomConfig, RoomHandle};
use axum::extract::ws::{CloseFrame, Message, WebSocket, close_code};
use futures_util::{SinkExt, StreamExt};
use sim_core::protocol::{
    self, ClientMessage, PROTOCOL_VERSION, Phase, ProtocolError, Refusal, ServerMessage,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use tokio::sync::oneshot;

/// Messages queued for one client before it counts as a slow consumer: a second of
/// snapshots at 60 Hz and then some.
pub const OUTBOX: usize = 128;

/// How long a closing handshake may take before the socket is dropped.
const CLOSE_GRACE: std::time::Duration = std::time::Duration::from_secs(2);

static NEXT_CLIENT: AtomicU32 = AtomicU32::new(1);

/// Serves one upgraded connection until it closes.
pub async fn serve(socket: WebSocket, state: AppState) {
    let metrics = state.metrics.clone();
    Metrics::add(&metrics.connections, 1);
    Metrics::add(&metrics.clients, 1);
    let (mut sink, mut stream) = socket.split();
    let (outbox, mut queue, kick) = Outbox::new(OUTBOX);
    let (close_tx, mut close_rx) = oneshot::channel::<String>();
    let (gone_tx, mut gone_rx) = oneshot::channel::<()>();

    // The writer: everything this client is sent goes through its outbox, in order.
    let writer_metrics = metrics.clone();
    let writer = tokio::spawn(async move {
        let reason = loop {
            // Kicks first; then everything queued goes out before a close, so a refusal
            // reaches the client ahead of the close that follows it.
            tokio::select! {
                biased;
                _ = kick.notified() => break Some("too slow: outbox full".to_string()),
                message = queue.recv() => {
                    // Every sender gone: the reader has ended, perhaps with a reason.
                    let Some(message) = message else { break close_rx.try_recv().ok() };
                    match protocol::encode_server(&message) {
                        Ok(bytes) => {
                            if matches!(message, ServerMessage::Snapshot { .. }) {
                                writer_metrics.snapshot_bytes.observe(bytes.len() as f64);
                            }
                            Metrics::add(&writer_metrics.frames_out, 1);
                            Metrics::add(&writer_metrics.bytes_out, bytes.len() as u64);
                            // A client that stops reading blocks this send; its kick still
                            // ends the connection.
                            tokio::select! {
                                biased;
                                _ = kick.notified() => break Some("too slow: outbox full".to_string()),
                                sent = sink.send(Message::Binary(bytes.into())) => {
                                    if sent.is_err() {
                                        break None;
                                    }
                                }
                            }
                        }
                        Err(e) => eprintln!("warning: not sent: {e}"),
                    }
                }
                reason = &mut close_rx => break reason.ok(),
            }
        };
        if let Some(reason) = reason {
            // A stuck client may not take even the close frame: give it a moment.
            let close = Message::Close(Some(CloseFrame {
                code: close_code::POLICY,
                reason: reason.into(),
            }));
            let _ = tokio::time::timeout(CLOSE_GRACE, sink.send(close)).await;
        }
        let _ = tokio::time::timeout(CLOSE_GRACE, sink.close()).await;
        let _ = gone_tx.send(());
    });

    let mut connection = Connection {
        client: NEXT_CLIENT.fetch_add(1, Ordering::Relaxed),
        phase: Phase::Connected,
        name: String::new(),
        room: None,
        outbox,
        state,
    };
    let mut close_reason = None;
    loop {
        // The writer ends first when it kicks a slow client.
        let frame = tokio::select! {
            frame = stream.next() => frame,
            _ = &mut gone_rx => break,
        };
        let Some(Ok(frame)) = frame else { break };
        let bytes = match frame {
            Message::Binary(bytes) => bytes,
            Message::Text(_) => {
                close_reason = Some("binary frames only".to_string());
                break;
            }
            Message::Close(_) => break,
            Message::Ping(_) | Message::Pong(_) => continue,
        };
        Metrics::add(&metrics.frames_in, 1);
        Metrics::add(&metrics.bytes_in, bytes.len() as u64);
        connection.refresh_phase();
        match protocol::decode_client(&bytes, connection.phase) {
            Ok(message) => {
                if let Err(reason) = connection.handle(message).await {
                    close_reason = Some(reason);
                    break;
                }
            }
            Err(e) => {
                Metrics::add(&metrics.protocol_errors, 1);
                match e {
                    ProtocolError::TooLarge(..) | ProtocolError::Malformed(_) => {
                        close_reason = Some(e.to_string());
                        break;
                    }
                    // Inputs and acks sent as the race ended cross the results on the wire:
                    // the client could not know, so they are dropped without a word.
                    ProtocolError::OutOfPhase("Inputs" | "Ack", Phase::Player) => {}
                    ProtocolError::OutOfPhase(..) | ProtocolError::Invalid(..) => {
                        connection.reply(ServerMessage::Refused(Refusal::Protocol(e.to_string())));
                    }
                }
            }
        }
    }
    connection.leave_room().await;
    if let Some(reason) = close_reason {
        let _ = close_tx.send(reason);
    } else {
        drop(close_tx);
    }
    drop(connection);
    let _ = writer.await;
    metrics.clients.fetch_sub(1, Ordering::Relaxed);
}

struct Connection {
    client: u32,
    phase: Phase,
    name: String,
    room: Option<RoomHandle>,
    outbox: Outbox,
    state: AppState,
}

impl Connection {
    /// A player drives while the room races, and is back in the lobby after.
    fn refresh_phase(&mut self) {
        let racing = self.room.as_ref().is_some_and(RoomHandle::racing);
        self.phase = match self.phase {
            Phase::Player if racing => Phase::Racing,
            Phase::Racing if !racing => Phase::Player,
            phase => phase,
        };
    }

    fn reply(&self, message: ServerMessage) {
        self.outbox.send(message);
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
                    }));
                    return Err(format!(
                        "protocol version {version}, this server speaks {PROTOCOL_VERSION}"
                    ));
                }
                self.name = name;
                self.phase = Phase::Lobby;
                let token = {
                    let mut sessions = self.state.sessions.lock().expect("the session table");
                    match session.and_then(|t| sessions.get(&t).map(|&c| (t, c))) {
                        // Back again: the same client, as the rooms know it.
                        Some((token, client)) => {
                            self.client = client;
                            token
                        }
                        None => {
                            let token = session_token(self.client);
                            sessions.insert(token, self.client);
                            token
                        }
                    }
                };
                self.reply(ServerMessage::Welcome {
                    version: PROTOCOL_VERSION,
                    client: self.client,
                    session: token,
                    tick_hz: sim_core::tick::TICK_HZ as u16,
                    snapshot_hz: 60,
                });
            }
            ClientMessage::ListRooms => {
                self.reply(ServerMessage::Rooms(self.state.rooms.summaries()));
            }
            ClientMessage::CreateRoom {
                track,
                laps,
                max_players,
                car,
            } => {
                let refusal = if self.state.catalog.track(&track).is_none() {
                    Some(Refusal::UnknownTrack)
                } else if !self.state.catalog.has_car(&car) {
                    Some(Refusal::UnknownCar)
                } else {
                    None
                };
                if let Some(r) = refusal {
                    self.reply(ServerMessage::Refused(r));
                    return Ok(());
                }
                let slots = self.state.catalog.track(&track).map_or(0, |t| t.grid_slots);
                let max_players = max_players
                    .min(self.state.limits.max_players)
                    .min(slots.min(u8::MAX as usize) as u8);
                let config = RoomConfig {
                    track: self.state.catalog.track_data[&track].clone(),
                    track_name: track,
                    laps,
                    max_players,
                    time_scale: self.state.limits.time_scale,
                    store: self.state.store.clone(),
                    metrics: self.state.metrics.clone(),
                };
                match self.state.rooms.create(config, self.state.limits.max_rooms) {
                    Ok(room) => self.join(room, Some(car)).await,
                    Err(r) => self.reply(ServerMessage::Refused(r)),
                }
            }
            ClientMessage::JoinRoom { code, car } => {
                if !self.state.catalog.has_car(&car) {
                    self.reply(ServerMessage::Refused(Refusal::UnknownCar));
                    return Ok(());
                }
                match self.state.rooms.get(&code) {
                    Some(room) => self.join(room, Some(car)).await,
                    None => self.reply(ServerMessage::Refused(Refusal::NoSuchRoom)),
                }
            }
            ClientMessage::Spectate { code } => match self.state.rooms.get(&code) {
                Some(room) => self.join(room, None).await,
                None => self.reply(ServerMessage::Refused(Refusal::NoSuchRoom)),
            },
            ClientMessage::Ready { ready } => {
                self.tell_room(RoomCommand::Ready {
                    client: self.client,
                    ready,
                })
                .await
            }
            ClientMessage::Start => {
                self.tell_room(RoomCommand::Start {
                    client: self.client,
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
                self.phase = Phase::Lobby;
            }
            ClientMessage::Ping { nonce } => self.reply(ServerMessage::Pong {
                nonce,
                tick: self.state.tick(),
            }),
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
        let spectator = car.is_none();
        let sent = room
            .commands
            .send(RoomCommand::Join {
                client: self.client,
                name: self.name.clone(),
                car,
                outbox: self.outbox.clone(),
                reply,
            })
            .await;
        match (sent, answer.await) {
            (Ok(()), Ok(Ok(_))) => {
                self.room = Some(room);
                self.phase = if spectator {
                    Phase::Spectator
                } else {
                    Phase::Player
                };
            }
            (Ok(()), Ok(Err(refusal))) => self.reply(ServerMessage::Refused(refusal)),
            // The room closed between the lookup and the join.
            _ => self.reply(ServerMessage::Refused(Refusal::NoSuchRoom)),
        }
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

/// A token the client keeps to reconnect: the client id mixed with the clock and a heap
/// address, so it is not guessable from the id alone (a LAN game's secret, not a
/// cryptographic one).
fn session_token(client: u32) -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let salt = nanos ^ (Arc::as_ptr(&Arc::new(0u8)) as u64).rotate_left(32);
    crate::room::mix((u64::from(client) << 32) ^ salt)
}
