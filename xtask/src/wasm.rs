//! The WASM side shared by `test` and `bench`: the tools it needs, the release build of
//! `web-client` for wasm32, and its Node.js bindings.

use crate::{Workspace, capture, cargo_step, exec, step};
use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use wasm_bindgen_cli_support::Bindgen;

pub const TARGET: &str = "wasm32-unknown-unknown";

/// The scripts use `node:` imports, `createRequire` and a global `performance`; 18 has them all.
const MIN_NODE_MAJOR: u32 = 18;

/// Installs the wasm32 target if this toolchain lacks it (a fresh machine does).
pub fn ensure_target(ws: &Workspace) -> Result<()> {
    let installed = capture(&mut ws.command("rustup", ["target", "list", "--installed"]))
        .context("rustup is needed to install the wasm32-unknown-unknown target")?;
    if !installed.lines().any(|line| line.trim() == TARGET) {
        exec(&mut ws.command("rustup", ["target", "add", TARGET]))?;
    }
    Ok(())
}

/// [`ensure_target`], and checks that Node.js is there (the WASM tests run in it).
pub fn ensure_tools(ws: &Workspace) -> Result<()> {
    ensure_target(ws)?;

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
    build_package(ws, "nodejs", "wasm-node", |b| b.nodejs(true))
}

/// The same build with browser (ES module) bindings in `<target>/wasm-web/`, for the page.
pub fn build_web_package(ws: &Workspace) -> Result<PathBuf> {
    build_package(ws, "web", "wasm-web", |b| b.web(true))
}

/// The whole web client in `<target>/web/`: the page, script and style from
/// `web-client/www/`, and the browser package under `pkg/`. The server serves this folder
/// (and `cargo xtask dist` embeds it).
pub fn build_web(ws: &Workspace) -> Result<PathBuf> {
    let pkg = build_web_package(ws)?;
    let out = ws.target_dir.join("web");
    step(&format!("assemble {}", out.display()), || {
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(out.join("pkg"))?;
        for (from, to) in [
            (ws.root.join("web-client/www"), out.clone()),
            (pkg.clone(), out.join("pkg")),
        ] {
            for entry in
                std::fs::read_dir(&from).with_context(|| format!("reading {}", from.display()))?
            {
                let path = entry?.path();
                if path.is_file() {
                    std::fs::copy(&path, to.join(path.file_name().expect("a file name")))?;
                }
            }
        }
        Ok(())
    })?;
    Ok(out)
}

fn build_package(
    ws: &Workspace,
    flavour: &str,
    folder: &str,
    mode: impl FnOnce(&mut Bindgen) -> Result<&mut Bindgen, anyhow::Error>,
) -> Result<PathBuf> {
    cargo_step(
        ws,
        &["build", "--release", "--target", TARGET, "-p", "web-client"],
    )?;

    let input = ws.target_dir.join(TARGET).join("release/web_client.wasm");
    let out_dir = ws.target_dir.join(folder);
    step(
        &format!("wasm-bindgen --target {flavour} -> {}", out_dir.display()),
        || {
            let mut bindgen = Bindgen::new();
            bindgen.input_path(&input);
            mode(&mut bindgen)?
                .typescript(false)
                .generate(&out_dir)
                .with_context(|| format!("generating bindings for {}", input.display()))
        },
    )?;
    Ok(out_dir)
}
