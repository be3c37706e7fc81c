//! What the server's integration tests share: the in-process server on port 0 and a
//! WebSocket client that speaks the protocol.
#![allow(dead_code)] // each test file uses its own share of these

use futures_util::{SinkExt, StreamExt};
use hempster::catalog::Catalog;
use hempster::{AppState, Limits};
use sim_core::protocol::{
    ClientMessage, LobbyPlayer, PROTOCOL_VERSION, ServerMessage, decode_server, encode_client,
};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::Message;

pub type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The ring and the built-in cars (loading every shipped track would cost seconds a test).
pub fn catalog() -> Catalog {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/tracks/ring.glb");
    let bytes = std::fs::read(path).unwrap();
    let (ring, _) = sim_core::track::glb::read("ring", &bytes).unwrap();
    let mut catalog = Catalog::default();
    catalog.add_track("ring".into(), ring);
    catalog
        .track_files
        .insert("ring".into(), bytes::Bytes::from(bytes));
    catalog.add_builtin_cars();
    catalog
}

pub async fn start(limits: Limits) -> SocketAddr {
    serve_on(
        tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap(),
        limits,
    )
}

/// A server whose sockets have small kernel send buffers (accepted sockets inherit the
/// listener's), so a client that stops reading backs up into the server within a few
/// hundred messages rather than megabytes.
pub fn start_with_small_buffers() -> SocketAddr {
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_send_buffer_size(8192).unwrap();
    socket.bind("127.0.0.1:0".parse().unwrap()).unwrap();
    serve_on(socket.listen(64).unwrap(), Limits::default())
}

pub fn serve_on(listener: tokio::net::TcpListener, limits: Limits) -> SocketAddr {
    let store = hempster::store::Store::in_memory().unwrap();
    serve_state(listener, AppState::new(catalog(), limits, store))
}

/// Serves `state` as it is (a test's own store, budget or limits).
pub fn serve_state(listener: tokio::net::TcpListener, state: AppState) -> SocketAddr {
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move {
        hempster::listener::serve(listener, state, std::future::pending())
            .await
            .unwrap()
    });
    addr
}

/// [`serve_state`] on a free loopback port.
pub async fn start_state(state: AppState) -> SocketAddr {
    serve_state(
        tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap(),
        state,
    )
}

pub async fn connect(addr: SocketAddr) -> Ws {
    let (ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws"))
        .await
        .expect("the server accepts the upgrade");
    ws
}

pub async fn send(ws: &mut Ws, msg: &ClientMessage) {
    ws.send(Message::Binary(encode_client(msg).into()))
        .await
        .unwrap();
}

/// The next protocol message (5 s at most).
pub async fn recv(ws: &mut Ws) -> ServerMessage {
    loop {
        let frame = tokio::time::timeout(Duration::from_secs(5), ws.next())
            .await
            .expect("a message within 5 s")
            .expect("the connection is open")
            .expect("a frame");
        match frame {
            Message::Binary(bytes) => return decode_server(&bytes).expect("a server message"),
            Message::Ping(_) | Message::Pong(_) => continue,
            other => panic!("unexpected frame {other:?}"),
        }
    }
}

/// Waits for the server to close: the close reason (empty when it just dropped).
pub async fn closed(ws: &mut Ws) -> String {
    loop {
        match tokio::time::timeout(Duration::from_secs(5), ws.next())
            .await
            .expect("closed within 5 s")
        {
            Some(Ok(Message::Close(frame))) => {
                return frame.map(|f| f.reason.to_string()).unwrap_or_default();
            }
            Some(Ok(_)) => continue,
            Some(Err(_)) | None => return String::new(),
        }
    }
}

pub fn hello(name: &str) -> ClientMessage {
    ClientMessage::Hello {
        version: PROTOCOL_VERSION,
        name: name.into(),
        session: None,
    }
}

/// Connected and welcomed: (socket, client id).
pub async fn welcomed(addr: SocketAddr, name: &str) -> (Ws, u32) {
    let mut ws = connect(addr).await;
    send(&mut ws, &hello(name)).await;
    match recv(&mut ws).await {
        ServerMessage::Welcome {
            version,
            client,
            tick_hz,
            snapshot_hz,
            ..
        } => {
            assert_eq!((version, tick_hz, snapshot_hz), (PROTOCOL_VERSION, 120, 60));
            (ws, client)
        }
        other => panic!("expected a welcome, got {other:?}"),
    }
}

/// The next lobby message: (code, players, you).
pub async fn lobby(ws: &mut Ws) -> (String, Vec<LobbyPlayer>, Option<u32>) {
    match recv(ws).await {
        ServerMessage::Lobby {
            code, players, you, ..
        } => (code, players, you),
        other => panic!("expected a lobby, got {other:?}"),
    }
}

/// A room on the ring for at most 4 players, `laps` long.
pub fn create_laps(car: &str, laps: u8) -> ClientMessage {
    ClientMessage::CreateRoom {
        track: "ring".into(),
        laps,
        max_players: 4,
        car: car.into(),
    }
}

pub fn create(car: &str) -> ClientMessage {
    create_laps(car, 3)
}

pub fn join(code: &str, car: &str) -> ClientMessage {
    ClientMessage::JoinRoom {
        code: code.into(),
        car: car.into(),
    }
}

pub async fn http_get(addr: SocketAddr, path: &str) -> String {
    String::from_utf8_lossy(&exchange(addr, "GET", path, &[]).await).into_owned()
}

/// Sends one request, `body` after its head, over a plain connection that closes after it;
/// the whole response.
async fn exchange(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> Vec<u8> {
    let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    let mut head = format!("{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n");
    if method != "GET" {
        head += &format!(
            "Content-Type: application/octet-stream\r\nContent-Length: {}\r\n",
            body.len()
        );
    }
    stream
        .write_all(format!("{head}\r\n").as_bytes())
        .await
        .unwrap();
    // A server refusing a large body early may close before it is all written.
    let _ = stream.write_all(body).await;
    let mut out = Vec::new();
    let _ = stream.read_to_end(&mut out).await;
    out
}

/// `hempster serve` as a process of its own, killed when dropped.
pub struct Server(pub std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `hempster serve` on a free loopback port without mDNS, from the workspace root, with
/// `args` after those; returns it and the address it prints ("Hempster is serving. Open one
/// of:" then "  http://127.0.0.1:PORT/").
pub fn serve_process<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (Server, SocketAddr) {
    use std::io::BufRead;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_hempster"))
        .args(["serve", "--bind", "127.0.0.1", "--port", "0", "--no-mdns"])
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("the hempster binary");
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let addr = lines
        .by_ref()
        .map_while(Result::ok)
        .find_map(|l| {
            l.trim()
                .strip_prefix("http://")
                .and_then(|a| a.trim_end_matches('/').parse().ok())
        })
        .expect("the URL it serves");
    // Keep draining its output so it never blocks on a full pipe.
    std::thread::spawn(move || lines.for_each(drop));
    (Server(child), addr)
}

/// `method path` with `body`; the whole response as text (the status line first).
pub async fn http_request(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> String {
    String::from_utf8_lossy(&exchange(addr, method, path, body).await).into_owned()
}

/// The body of an HTTP response as JSON.
pub fn json_body(response: &str) -> serde_json::Value {
    let body = response.split("\r\n\r\n").nth(1).unwrap_or_default();
    serde_json::from_str(body).unwrap_or_else(|e| panic!("{e}: {response}"))
}

/// `GET path` as raw bytes: the head and the body.
pub async fn http_get_bytes(addr: SocketAddr, path: &str) -> (String, Vec<u8>) {
    let out = exchange(addr, "GET", path, &[]).await;
    let split = out
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a head");
    let head = String::from_utf8_lossy(&out[..split]).into_owned();
    (head, out[split + 4..].to_vec())
}
