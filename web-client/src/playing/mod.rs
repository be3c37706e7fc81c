//! What is played, as plain Rust tested natively: the local race ([`game`]), the online
//! game as the page shows sim-core's network client ([`online`]), a replay played back
//! ([`replay`]), a run of an experiment ([`study`]), the one state each gives the page
//! ([`hud`]), and the followed car's telemetry for the panel ([`telemetry`]). The page's side of each (drawing, WASM bindings) is in
//! [`crate::page`].

pub mod game;
pub mod hud;
pub mod online;
pub mod replay;
pub mod study;
pub mod telemetry;
