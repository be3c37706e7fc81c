//! What crosses the network between a client and the server, and what each side keeps of
//! it.
//!
//! - [`protocol`]: the message enums of each direction, the handshake and the limits.
//! - [`snapshot`]: a car's quantized state and its delta coding against a baseline.
//! - [`prediction`]: the client's own car, predicted and reconciled with the server.
//! - [`interpolation`]: the buffers a client draws the other cars from.
//! - [`input_log`]: a race's record of the inputs people applied, coded as changes.
//! - [`client`]: the network client of the page, the bot and the load test, socket-free.
//! - `fixtures`: a client in a room and the server's messages to give it, for tests (its
//!   own, and with the `fixtures` feature other crates').

pub mod client;
#[cfg(any(test, feature = "fixtures"))]
pub mod fixtures;
pub mod input_log;
pub mod interpolation;
pub mod prediction;
pub mod protocol;
pub mod snapshot;
