//! `cargo xtask test`: the one test command, from toolchain setup to the WASM determinism test
//! and the browser tests.

use crate::{Workspace, capture, cargo_step, exec, step, succeeds, wasm};
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// The cargo steps, in order: cheap checks first so a formatting slip fails in seconds.
const CARGO_STEPS: &[&[&str]] = &[
    &["fmt", "--all", "--check"],
    &[
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ],
    &[
        "clippy",
        "--target",
        wasm::TARGET,
        "-p",
        "sim-core",
        "-p",
        "web-client",
        "--",
        "-D",
        "warnings",
    ],
    &["test", "--workspace"],
];

/// The determinism cases, shared with `tests/wasm/determinism.mjs`: every car in every scenario.
const CASES: &str = "tests/wasm/cases.json";

pub fn run(ws: &Workspace) -> Result<()> {
    let start = Instant::now();
    step("toolchain", || {
        ensure_lint_tools(ws)?;
        wasm::ensure_tools(ws)
    })?;
    for args in CARGO_STEPS {
        cargo_step(ws, args)?;
    }
    let package = wasm::build_node_package(ws)?;
    step("wasm determinism", || determinism(ws, &package))?;
    browser_tests(ws)?;
    println!(
        "\nall tests passed ({:.0} s)",
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The npm packages the browser tests import (`tests/e2e/package.json`).
const E2E_PACKAGES: [&str; 2] = ["playwright-core", "pngjs"];

/// What driving a browser needs: the npm packages (`npm ci` in `tests/e2e`) and Chromium;
/// the browser's path.
pub fn browser_tools(ws: &Workspace) -> Result<String> {
    step("browser test tools", || {
        let e2e = ws.root.join("tests/e2e");
        let modules = e2e.join("node_modules");
        if E2E_PACKAGES.iter().any(|p| !modules.join(p).exists()) {
            exec(
                ws.command("npm", ["ci", "--no-audit", "--no-fund"])
                    .current_dir(&e2e),
            )?;
        }
        Ok(())
    })
    .and_then(|()| ensure_chromium(ws))
}

/// The browser's path: Debian's Chromium (installed by apt when missing; `CHROMIUM` names
/// another).
fn ensure_chromium(ws: &Workspace) -> Result<String> {
    if let Ok(path) = std::env::var("CHROMIUM") {
        return Ok(path);
    }
    let path = "/usr/bin/chromium";
    if !Path::new(path).exists() {
        println!("Chromium is missing: installing Debian's package");
        let apt = |args: &[&str]| {
            exec(
                ws.command("apt-get", args)
                    .env("DEBIAN_FRONTEND", "noninteractive"),
            )
        };
        apt(&["install", "-y", "--no-install-recommends", "chromium"])
            .or_else(|_| {
                apt(&["update"])
                    .and_then(|()| apt(&["install", "-y", "--no-install-recommends", "chromium"]))
            })
            .context("the browser tests need Chromium: `apt-get install -y chromium` (as root)")?;
    }
    Ok(path.to_string())
}

/// The web client in Chromium (WebGPU on SwiftShader) against a real `hempster serve`:
/// `tests/e2e/*.test.mjs` with Node's test runner and playwright-core from npm.
fn browser_tests(ws: &Workspace) -> Result<()> {
    let chromium = browser_tools(ws)?;
    let web = wasm::build_web(ws)?;
    // `cargo test --workspace` built the server binary for its own tests; a separate
    // `cargo build -p hempster` would unify features differently and rebuild for minutes.
    let bin = ws.target_dir.join("debug/hempster");
    if !bin.exists() {
        cargo_step(ws, &["build", "-p", "hempster"])?;
    }
    step("browser tests", || {
        let tests: Vec<_> = std::fs::read_dir(ws.root.join("tests/e2e"))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.to_string_lossy().ends_with(".test.mjs"))
            .collect();
        exec(
            ws.command("node", ["--test", "--test-concurrency=1"])
                .args(&tests)
                .env("HEMPSTER_BIN", &bin)
                .env("HEMPSTER_WEB", &web)
                .env("CHROMIUM", &chromium),
        )
    })
}

fn ensure_lint_tools(ws: &Workspace) -> Result<()> {
    let has = |tool| succeeds(&mut ws.cargo([tool, "--version"]));
    if !(has("fmt") && has("clippy")) {
        exec(&mut ws.command("rustup", ["component", "add", "rustfmt", "clippy"]))?;
    }
    Ok(())
}

#[derive(Deserialize)]
struct Cases {
    ticks: u32,
    cars: Vec<String>,
    scenarios: Vec<String>,
}

/// One scenario run as the Node script reports it.
#[derive(Deserialize)]
struct WasmRun {
    car: String,
    scenario: String,
    ticks: u32,
    state_digest: Option<String>,
    error: Option<String>,
}

type Case = (String, String, u32);

/// Runs every case natively (in this process) and in WASM (Node), and compares the digests.
fn determinism(ws: &Workspace, package: &Path) -> Result<()> {
    let path = ws.root.join(CASES);
    let text = std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
    let cases: Cases = serde_json::from_str(&text).with_context(|| path.display().to_string())?;

    let script = ws.root.join("tests/wasm/determinism.mjs");
    let printed = capture(&mut ws.command("node", [script.as_os_str(), package.as_os_str()]))?;
    let mut wasm: BTreeMap<Case, Result<String, String>> = BTreeMap::new();
    for line in printed.lines().filter(|line| !line.trim().is_empty()) {
        let run: WasmRun = serde_json::from_str(line)
            .with_context(|| format!("determinism.mjs printed {line:?}"))?;
        let digest = match (run.state_digest, run.error) {
            (Some(digest), None) => Ok(digest),
            (_, error) => Err(error.unwrap_or_else(|| "no state_digest".into())),
        };
        wasm.insert((run.car, run.scenario, run.ticks), digest);
    }

    let (mut passed, mut failed) = (0, 0);
    for car in &cases.cars {
        for scenario in &cases.scenarios {
            let case = (car.clone(), scenario.clone(), cases.ticks);
            let native = native_digest(car, scenario, cases.ticks);
            let wasm = wasm.remove(&case).unwrap_or_else(|| Err("not run".into()));
            let name = format!("{car} {scenario} {}", cases.ticks);
            match (native, wasm) {
                (Ok(native), Ok(wasm)) if native == wasm => {
                    passed += 1;
                    println!("ok    {name:<24} {native}");
                }
                (native, wasm) => {
                    failed += 1;
                    let show =
                        |r: Result<String, String>| r.unwrap_or_else(|e| format!("error: {e}"));
                    println!(
                        "FAIL  {name:<24} native {} wasm {}",
                        show(native),
                        show(wasm)
                    );
                }
            }
        }
    }
    println!("wasm determinism: {passed} passed, {failed} failed");
    if failed > 0 {
        bail!("{failed} case(s) differ between native and WASM");
    }
    Ok(())
}

/// The native reference: the same sim-core code `hempster sim --json` runs.
fn native_digest(car: &str, scenario: &str, ticks: u32) -> Result<String, String> {
    #[derive(Deserialize)]
    struct Summary {
        state_digest: String,
    }
    let json = sim_core::scenario::run_builtin_json(car, scenario, ticks)?;
    serde_json::from_str::<Summary>(&json)
        .map(|summary| summary.state_digest)
        .map_err(|e| format!("summary {json:?}: {e}"))
}
