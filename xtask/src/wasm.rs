//! The WASM side shared by `test` and `bench`: the tools it needs, the release build of
//! `web-client` for wasm32, and its Node.js bindings.

use crate::{Workspace, capture, cargo_step, exec, step};
use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use wasm_bindgen_cli_support::Bindgen;

pub const TARGET: &str = "wasm32-unknown-unknown";

/// The scripts use `node:` imports, `createRequire` and a global `performance`; 18 has them all.
const MIN_NODE_MAJOR: u32 = 18;

/// Installs the wasm32 target if this toolchain lacks it (a fresh machine does) and checks
/// that Node.js is there.
pub fn ensure_tools(ws: &Workspace) -> Result<()> {
    let installed = capture(&mut ws.command("rustup", ["target", "list", "--installed"]))
        .context("rustup is needed to install the wasm32-unknown-unknown target")?;
    if !installed.lines().any(|line| line.trim() == TARGET) {
        exec(&mut ws.command("rustup", ["target", "add", TARGET]))?;
    }

    let missing = || {
        format!(
            "Node.js >= {MIN_NODE_MAJOR} (`node`) is needed to run the WASM tests; \
             install it, e.g. `apt-get install -y nodejs`"
        )
    };
    let version = capture(&mut ws.command("node", ["--version"])).with_context(missing)?;
    let major = version
        .trim()
        .trim_start_matches('v')
        .split('.')
        .next()
        .and_then(|major| major.parse::<u32>().ok());
    match major {
        Some(major) if major >= MIN_NODE_MAJOR => {
            println!("node {}", version.trim());
            Ok(())
        }
        _ => bail!("found node {}; {}", version.trim(), missing()),
    }
}

/// Builds `web-client` for wasm32 (release) and generates its Node.js bindings into
/// `<target>/wasm-node/`, which it returns; the scripts in `tests/wasm/` load it from there.
pub fn build_node_package(ws: &Workspace) -> Result<PathBuf> {
    cargo_step(
        ws,
        &["build", "--release", "--target", TARGET, "-p", "web-client"],
    )?;

    let input = ws.target_dir.join(TARGET).join("release/web_client.wasm");
    let out_dir = ws.target_dir.join("wasm-node");
    step(
        &format!("wasm-bindgen --target nodejs -> {}", out_dir.display()),
        || {
            Bindgen::new()
                .input_path(&input)
                .nodejs(true)?
                .typescript(false)
                .generate(&out_dir)
                .with_context(|| format!("generating bindings for {}", input.display()))
        },
    )?;
    Ok(out_dir)
}
