//! `cargo xtask dist`: the release binary with the web client embedded, at
//! `target/release/hempster`, ready to copy to a LAN box. It builds the web client
//! (`target/web`: the page and the WASM package), builds the server with `HEMPSTER_WEB_DIR`
//! pointing at it (the server's build script embeds every
//! file), then starts the binary from another folder and checks that it serves the WASM
//! module byte for byte without the build folder.

use crate::{Workspace, exec, step, wasm};
use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Builds the embedded release binary and returns its path.
pub fn build(ws: &Workspace) -> Result<PathBuf> {
    wasm::ensure_target(ws)?;
    let web = wasm::build_web(ws)?;
    step(
        "cargo build --release -p hempster (web client embedded)",
        || {
            exec(
                ws.cargo(["build", "--release", "-p", "hempster"])
                    .env("HEMPSTER_WEB_DIR", &web),
            )
        },
    )?;
    Ok(ws.target_dir.join("release/hempster"))
}

pub fn run(ws: &Workspace) -> Result<()> {
    let binary = build(ws)?;
    let web = ws.target_dir.join("web");
    step("the binary serves the embedded web client", || {
        verify(&binary, &web)
    })?;
    let size = std::fs::metadata(&binary)?.len();
    println!(
        "\n{} ({:.1} MiB), web client and shipped tracks inside: copy it to the LAN box and run\n  hempster serve",
        binary.display(),
        size as f64 / (1024.0 * 1024.0)
    );
    Ok(())
}

/// Starts `binary` in an empty folder, with `--web` pointing nowhere and no tracks folder
/// (it offers the tracks compiled into it), and fetches every file of `web` from it.
fn verify(binary: &Path, web: &Path) -> Result<()> {
    let scratch = std::env::temp_dir().join(format!("hempster-dist-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let mut child = Command::new(binary)
        .args(["serve", "--bind", "127.0.0.1", "--port", "0", "--no-mdns"])
        .args(["--web", "nowhere", "--data-dir"])
        .arg(scratch.join("data"))
        .current_dir(&scratch)
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", binary.display()))?;
    let result = (|| {
        let mut lines = BufReader::new(child.stdout.take().context("its output")?).lines();
        let mut addr = None;
        for line in lines.by_ref() {
            let line = line?;
            if addr.is_none() {
                addr = line
                    .trim()
                    .strip_prefix("http://")
                    .map(|a| a.trim_end_matches('/').to_string());
            }
            if line.contains("web client") {
                println!("{}", line.trim());
                if !line.contains("embedded") {
                    bail!("the binary did not embed the web client: {line}");
                }
                break;
            }
        }
        let addr = addr.context("the address it serves")?;
        let tracks = String::from_utf8(get(&addr, "/api/tracks")?)?;
        if !tracks.contains("\"ring\"") {
            bail!("/api/tracks without the ring: {tracks}");
        }
        // Every file of the build, by its path under the folder.
        let mut dirs = vec![web.to_path_buf()];
        let mut checked = 0;
        while let Some(dir) = dirs.pop() {
            for entry in std::fs::read_dir(&dir)? {
                let path = entry?.path();
                if path.is_dir() {
                    dirs.push(path);
                    continue;
                }
                let name = path.strip_prefix(web)?.to_string_lossy().replace('\\', "/");
                let want = std::fs::read(&path)?;
                let got = get(&addr, &format!("/{name}"))?;
                if got != want {
                    bail!("/{name}: {} bytes served, {} built", got.len(), want.len());
                }
                println!("/{name}: {} bytes, identical", got.len());
                checked += 1;
            }
        }
        if checked == 0 {
            bail!("no web files in {}", web.display());
        }
        // And the page itself at `/`.
        if get(&addr, "/")? != std::fs::read(web.join("index.html"))? {
            bail!("/ is not the web client's page");
        }
        Ok(())
    })();
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

/// A plain HTTP/1.1 GET; the body of a 200 answer.
fn get(addr: &str, path: &str) -> Result<Vec<u8>> {
    let mut stream = std::net::TcpStream::connect(addr)?;
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )?;
    let mut answer = Vec::new();
    stream.read_to_end(&mut answer)?;
    let split = answer
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .context("an HTTP answer")?;
    let head = String::from_utf8_lossy(&answer[..split]);
    if !head.starts_with("HTTP/1.1 200") {
        bail!("GET {path}: {}", head.lines().next().unwrap_or(""));
    }
    Ok(answer[split + 4..].to_vec())
}
