//! stub: being written
pub mod bench;
pub mod blueprint;
pub mod scenario;
