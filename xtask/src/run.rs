//! `cargo xtask run [-- ARGS]`: builds what `cargo xtask dist` builds (the web client, WASM
//! with browser bindings, embedded in the release server), then runs `hempster serve ARGS`,
//! which prints the URLs to open.

use crate::{Workspace, dist, exec};
use anyhow::Result;

pub fn run(ws: &Workspace, args: &[String]) -> Result<()> {
    let binary = dist::build(ws)?;
    let mut serve = std::process::Command::new(binary);
    serve.arg("serve").args(args).current_dir(&ws.root);
    exec(&mut serve)
}
