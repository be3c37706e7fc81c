//! `cargo xtask`: the build and test driver of the Hempster workspace.
//!
//! - `cargo xtask test`: the one test command (CI runs it through `.ci/run`): formatting,
//!   clippy for the host and for wasm32, the workspace tests, and the WASM determinism test.
//! - `cargo xtask bench`: the criterion tick benchmark, native vs WASM tick cost, the
//!   server under load, the browser's frame times and a soak test (`bench soak` alone).
//! - `cargo xtask tracks`: regenerates the shipped tracks from their source files.
//! - `cargo xtask cars`: regenerates the shipped cars' models from their source files.
//! - `cargo xtask run [-- ARGS]`: builds the web client and the server, runs `hempster serve`.
//! - `cargo xtask dist`: the release binary with the web client embedded, checked.
//! - `cargo xtask web`: only the web client, into `target/web`, for `hempster serve --web`.
//!
//! Every step runs in the workspace root and fails fast with a non-zero exit.

mod bench;
mod cars;
mod dist;
mod run;
mod test;
mod tracks;
mod wasm;

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::{Command, ExitCode};
use std::time::Instant;

const USAGE: &str = "usage: cargo xtask <command>

commands:
  run     build the web client and the server, then `hempster serve [-- ARGS]`
  dist    the release binary with the web client embedded (target/release/hempster)
  web     only the web client, into target/web (what `hempster serve --web` serves)
  test    formatting, clippy (host and wasm32), cargo test, WASM determinism
  bench   criterion tick benchmark, native vs WASM cost per tick, the server under load,
          then a 10-minute soak (`bench soak [--minutes N]`: only the soak)
  tracks  regenerate assets/tracks/*.glb from assets/tracks/src/*.json
  cars    regenerate assets/cars/*.glb from assets/cars/src/*.json";

fn main() -> ExitCode {
    match run_command(std::env::args().nth(1).as_deref()) {
        Ok(code) => code,
        Err(err) => {
            // The whole cause chain on one line, without the backtrace anyhow adds when
            // RUST_BACKTRACE is set: the failing step's own output is the useful part.
            eprintln!("\nerror: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_command(command: Option<&str>) -> Result<ExitCode> {
    let ws = Workspace::locate()?;
    match command {
        Some("test") => test::run(&ws)?,
        Some("bench") => bench::run(&ws)?,
        Some("tracks") => tracks::run(&ws)?,
        Some("cars") => cars::run(&ws)?,
        Some("dist") => dist::run(&ws)?,
        Some("web") => {
            wasm::ensure_target(&ws)?;
            wasm::build_web(&ws)?;
        }
        Some("run") => {
            // `cargo xtask run -- --port 9000`: everything after `run` (and a `--`) is for serve.
            let args: Vec<String> = std::env::args().skip(2).skip_while(|a| a == "--").collect();
            run::run(&ws, &args)?
        }
        _ => {
            eprintln!("{USAGE}");
            return Ok(ExitCode::from(2));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Where the workspace and its build output live.
pub struct Workspace {
    pub root: PathBuf,
    /// Asked from `cargo metadata`, so `CARGO_TARGET_DIR` and cargo config are respected.
    pub target_dir: PathBuf,
}

impl Workspace {
    /// The `.json` sources in `folder` (relative to the root), sorted: what the generators
    /// (`tracks`, `cars`) build from.
    fn sources(&self, folder: &str) -> Result<Vec<PathBuf>> {
        let dir = self.root.join(folder);
        let mut sources: Vec<_> = std::fs::read_dir(&dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .collect();
        sources.sort();
        Ok(sources)
    }

    fn locate() -> Result<Self> {
        #[derive(Deserialize)]
        struct Metadata {
            workspace_root: PathBuf,
            target_directory: PathBuf,
        }
        // From our own manifest folder, so it works whatever the caller's current folder is.
        let json = capture(
            cargo()
                .args(["metadata", "--format-version", "1", "--no-deps"])
                .current_dir(env!("CARGO_MANIFEST_DIR")),
        )?;
        let meta: Metadata = serde_json::from_str(&json).context("parsing `cargo metadata`")?;
        Ok(Workspace {
            root: meta.workspace_root,
            target_dir: meta.target_directory,
        })
    }

    /// `cargo <args>` in the workspace root.
    pub fn cargo<I, S>(&self, args: I) -> Command
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let mut cmd = cargo();
        cmd.args(args).current_dir(&self.root);
        cmd
    }

    /// `<program> <args>` in the workspace root.
    pub fn command<I, S>(&self, program: &str, args: I) -> Command
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let mut cmd = Command::new(program);
        cmd.args(args).current_dir(&self.root);
        cmd
    }
}

/// The cargo that runs us (`cargo run` sets `CARGO`), so nested builds use the same toolchain.
fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

/// Runs one named step between a header and its timing, so a CI log shows where it stopped.
pub fn step(title: &str, body: impl FnOnce() -> Result<()>) -> Result<()> {
    println!("\n==> {title}");
    let start = Instant::now();
    let result = body();
    let verdict = if result.is_ok() { "ok" } else { "FAILED" };
    println!(
        "==> {title}: {verdict} ({:.1} s)",
        start.elapsed().as_secs_f64()
    );
    result
}

/// A step that is one cargo command, titled by that command.
pub fn cargo_step(ws: &Workspace, args: &[&str]) -> Result<()> {
    step(&format!("cargo {}", args.join(" ")), || {
        exec(&mut ws.cargo(args))
    })
}

/// Runs `cmd` with inherited output; a non-zero exit is an error.
pub fn exec(cmd: &mut Command) -> Result<()> {
    let status = cmd
        .status()
        .with_context(|| format!("cannot start {}", show(cmd)))?;
    if !status.success() {
        bail!("{} failed: {status}", show(cmd));
    }
    Ok(())
}

/// Runs `cmd` and returns its stdout (stderr stays on the terminal); a non-zero exit is an error.
pub fn capture(cmd: &mut Command) -> Result<String> {
    let out = cmd
        .stderr(std::process::Stdio::inherit())
        .output()
        .with_context(|| format!("cannot start {}", show(cmd)))?;
    if !out.status.success() {
        bail!("{} failed: {}", show(cmd), out.status);
    }
    String::from_utf8(out.stdout).with_context(|| format!("{} printed non-UTF-8", show(cmd)))
}

/// Whether `cmd` starts and exits with success; its output is swallowed.
pub fn succeeds(cmd: &mut Command) -> bool {
    cmd.output().is_ok_and(|out| out.status.success())
}

fn show(cmd: &Command) -> String {
    let program = cmd.get_program().to_string_lossy();
    let program = program.rsplit('/').next().unwrap_or(&program);
    let args: Vec<_> = cmd.get_args().map(|a| a.to_string_lossy()).collect();
    format!("`{program} {}`", args.join(" "))
}
