//! `cargo xtask run [-- ARGS]`: builds the web client (WASM, browser bindings) and the
//! server in release mode, then runs `hempster serve ARGS`, which prints the URLs to open.

use crate::{Workspace, cargo_step, exec, wasm};
use anyhow::Result;

pub fn run(ws: &Workspace, args: &[String]) -> Result<()> {
    wasm::ensure_target(ws)?;
    wasm::build_web_package(ws)?;
    cargo_step(ws, &["build", "--release", "-p", "hempster"])?;
    let binary = ws.target_dir.join("release/hempster");
    let mut serve = std::process::Command::new(binary);
    serve.arg("serve").args(args).current_dir(&ws.root);
    exec(&mut serve)
}
