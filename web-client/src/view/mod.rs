//! What the picture is made of: the [`camera`], car [`mesh`]es from the car [`models`] the
//! page loaded (coarser far away, [`lod`]), the [`scenery`] read from a track's glTF, the [`sun`], the TV camera's
//! posts ([`tv`]), the [`skid`] marks the tyres lay and their [`smoke`] and dust, and the wgpu passes
//! that draw them ([`render`], WASM only).

pub mod camera;
pub mod lod;
pub mod mesh;
pub mod models;
#[cfg(target_arch = "wasm32")]
pub mod render;
pub mod scenery;
pub mod skid;
pub mod smoke;
pub mod sun;
pub mod tv;
