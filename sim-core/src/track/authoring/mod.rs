//! Making tracks, apart from loading them: the generator that builds the shipped tracks
//! from their sources, the look it gives each surface, and the `.glb` writer. The
//! simulation never runs any of it; `cargo xtask tracks` and the tests do.
//!
//! - [`generate`]: a closed centreline or a flat pad, from `assets/tracks/src/*.json`.
//! - [`look`]: each surface's glTF material and its tiling textures.
//! - [`scenery`]: what stands round a track, drawn and never collided with.
//! - [`glb`]: writing a [`Track`](super::Track) and its scenery as a binary glTF.

pub mod generate;
pub mod glb;
pub mod look;
pub mod scenery;
