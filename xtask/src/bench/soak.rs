//! The soak test (`cargo xtask bench soak [--minutes N]`, and the last stage of `cargo xtask
//! bench`): a release `hempster serve` on loopback with 8 rooms of 16 `hempster bot`s racing
//! for 10 minutes, the server's resident memory sampled every 5 s and each room's tick
//! times read from `/api/rooms` shortly before the bots stop. It fails, saying which, when
//! the memory at the end is more than 10 % above the figure after the first minute (a leak
//! shows as steady growth once the rooms are warm) or a room's tick p99 is over 2 ms.

use crate::{Workspace, capture, cargo_step, step};
use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Rooms, and bots in each (a room of its own per `hempster bot --room new` process).
const ROOMS: usize = 8;
const BOTS_PER_ROOM: u32 = 16;
/// Laps the rooms are made with: more than any soak lasts, so every room races throughout.
const LAPS: u32 = 50;
const SAMPLE_EVERY: Duration = Duration::from_secs(5);
/// The memory after this long is the baseline. Runs shorter than twice this are not judged
/// on memory (their figure after half the run is printed).
const WARM: f64 = 60.0;
/// Pass marks.
const MAX_RSS_GROWTH: f64 = 0.10;
const MAX_TICK_P99_MS: f64 = 2.0;

/// The soak's length by default, minutes.
pub const DEFAULT_MINUTES: f64 = 10.0;

/// A child process killed when dropped (the test's end, passed or failed).
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// One reading of the server's memory.
struct Sample {
    /// Seconds since the bots started.
    at: f64,
    rss_kib: u64,
}

/// What the bot processes printed: each its room's code, then its summary.
struct Heard {
    codes: Vec<Option<String>>,
    summaries: Vec<Option<serde_json::Value>>,
}

impl Heard {
    fn take(&mut self, (k, line): (usize, String)) {
        match line.strip_prefix("room ") {
            Some(code) => self.codes[k] = Some(code.trim().to_string()),
            None => self.summaries[k] = serde_json::from_str(&line).ok(),
        }
    }
}

/// What `/api/rooms` says of one room's ticks since its race started.
#[derive(Default)]
struct RoomTicks {
    open: bool,
    ticks: Option<u64>,
    p50_ms: Option<f64>,
    p99_ms: Option<f64>,
    input_log_bytes: Option<u64>,
}

pub fn run(ws: &Workspace, minutes: f64) -> Result<()> {
    if !(minutes.is_finite() && minutes > 0.0) {
        bail!("--minutes must be a positive number of minutes, not {minutes}");
    }
    cargo_step(ws, &["build", "--release", "-p", "hempster"])?;
    let bin = ws.target_dir.join("release/hempster");
    step(
        &format!("soak: {ROOMS} rooms of {BOTS_PER_ROOM} bots on loopback for {minutes} min"),
        || soak(ws, &bin, minutes),
    )
}

fn soak(ws: &Workspace, bin: &Path, minutes: f64) -> Result<()> {
    let seconds = minutes * 60.0;
    let data = std::env::temp_dir().join(format!("hempster-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let result = soak_in(ws, bin, seconds, &data);
    let _ = std::fs::remove_dir_all(&data);
    result
}

fn soak_in(ws: &Workspace, bin: &Path, seconds: f64, data: &Path) -> Result<()> {
    // A room that overruns its tick says so on stderr: many lines on a busy machine.
    let log = ws.target_dir.join("soak-serve.log");
    let (server, addr) = serve(ws, bin, data, &log)?;
    let pid = server.0.id();
    println!("server: pid {pid}, http://{addr}/");

    let program = bin.to_str().context("a UTF-8 path to hempster")?;
    // The load generator shares the machine with the server: it gets only the CPU the
    // server leaves (the idle scheduling class where `chrt` has it, else `nice`), so the
    // rooms' tick times are the server's own and not the bots' preemptions.
    let lowly: &[&str] =
        if crate::succeeds(std::process::Command::new("chrt").args(["-i", "0", "true"])) {
            &["chrt", "-i", "0"]
        } else if crate::succeeds(std::process::Command::new("nice").arg("true")) {
            &["nice", "-n", "19"]
        } else {
            &[]
        };
    let mut bots = Vec::new();
    let (lines_tx, lines) = mpsc::channel::<(usize, String)>();
    for k in 0..ROOMS {
        let mut child = match lowly.split_first() {
            Some((first, rest)) => ws.command(first, rest.iter().copied().chain([program])),
            None => ws.command(program, [""; 0]),
        };
        let mut child = child
            .arg("bot")
            .args(["--room", "new", "--count", &BOTS_PER_ROOM.to_string()])
            .args([
                "--laps",
                &LAPS.to_string(),
                "--seconds",
                &seconds.to_string(),
            ])
            .args(["--url", &format!("ws://{addr}/ws")])
            .stdout(Stdio::piped())
            .spawn()
            .context("starting `hempster bot`")?;
        let out = child.stdout.take().expect("piped");
        let tx = lines_tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send((k, line));
            }
        });
        bots.push(Reaped(child));
    }
    drop(lines_tx);
    let started = Instant::now();

    // Each process says its room's code first, then its summary when it stops.
    let mut heard = Heard {
        codes: vec![None; ROOMS],
        summaries: vec![None; ROOMS],
    };

    // Sample until shortly before the bots stop, then read the rooms' tick times while
    // they still race.
    let read_at = seconds - (seconds * 0.1).min(10.0);
    let mut samples = Vec::new();
    let mut next = Duration::ZERO;
    loop {
        while let Ok(line) = lines.try_recv() {
            heard.take(line);
        }
        for (k, bot) in bots.iter_mut().enumerate() {
            if let Some(status) = bot.0.try_wait()? {
                bail!("room {}'s bots stopped early ({status})", k + 1);
            }
        }
        let at = started.elapsed();
        if at.as_secs_f64() >= read_at {
            break;
        }
        if at >= next {
            samples.push(Sample {
                at: at.as_secs_f64(),
                rss_kib: rss_kib(pid)?,
            });
            next += SAMPLE_EVERY;
        }
        std::thread::sleep(Duration::from_millis(100).min(next.saturating_sub(at)));
    }
    let rooms = http_get(addr, "/api/rooms").context("reading /api/rooms")?;
    samples.push(Sample {
        at: started.elapsed().as_secs_f64(),
        rss_kib: rss_kib(pid)?,
    });
    let cpu_s = cpu_seconds(pid).ok();
    let rooms: serde_json::Value =
        serde_json::from_str(&rooms).context("/api/rooms is not JSON")?;
    let ticks: Vec<RoomTicks> = heard
        .codes
        .iter()
        .map(|code| room_ticks(&rooms, code.as_deref()))
        .collect();

    // The bots stop at their deadline and print their summaries.
    let patience = Instant::now() + Duration::from_secs(60);
    let mut failures = Vec::new();
    for (k, bot) in bots.iter_mut().enumerate() {
        let status = loop {
            if let Some(status) = bot.0.try_wait()? {
                break Some(status);
            }
            if Instant::now() > patience {
                break None;
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        match status {
            Some(s) if s.success() => {}
            Some(s) => failures.push(format!("room {}'s bots failed ({s})", k + 1)),
            None => failures.push(format!("room {}'s bots did not stop", k + 1)),
        }
    }
    // Their pipes close as they exit: every line is in.
    while let Ok(line) = lines.recv_timeout(Duration::from_secs(1)) {
        heard.take(line);
    }
    drop(server);
    let warnings = std::fs::read_to_string(&log).unwrap_or_default();
    let Heard { codes, summaries } = heard;

    let baseline_at = WARM.min(seconds / 2.0);
    let baseline = samples
        .iter()
        .min_by(|a, b| {
            (a.at - baseline_at)
                .abs()
                .total_cmp(&(b.at - baseline_at).abs())
        })
        .context("no memory sample")?;
    let end = samples.last().context("no memory sample")?;
    let max = samples
        .iter()
        .max_by_key(|s| s.rss_kib)
        .context("no memory sample")?;
    let ratio = end.rss_kib as f64 / baseline.rss_kib as f64;
    let mib = |kib: u64| kib as f64 / 1024.0;

    println!(
        "\nsoak: {ROOMS} rooms of {BOTS_PER_ROOM} bot clients ({LAPS} laps of the ring), {:.0} s; \
         server VmRSS every {} s",
        seconds,
        SAMPLE_EVERY.as_secs()
    );
    println!(
        "{:>26} {:>10}",
        format!("after {} (t = {:.0} s)", clock(baseline_at), baseline.at),
        format!("{:.1} MiB", mib(baseline.rss_kib))
    );
    println!(
        "{:>26} {:>10}",
        format!("at the end (t = {:.0} s)", end.at),
        format!("{:.1} MiB", mib(end.rss_kib))
    );
    println!("{:>26} {:>10.3}", "end / baseline", ratio);
    println!(
        "{:>26} {:>10}",
        format!("max (t = {:.0} s)", max.at),
        format!("{:.1} MiB", mib(max.rss_kib))
    );
    // About a dozen points of the curve.
    let every = (seconds / 12.0 / SAMPLE_EVERY.as_secs_f64())
        .ceil()
        .max(1.0) as usize;
    let mut trace: Vec<String> = samples
        .iter()
        .step_by(every)
        .map(|s| format!("{} {:.1}", clock(s.at), mib(s.rss_kib)))
        .collect();
    if !(samples.len() - 1).is_multiple_of(every) {
        trace.push(format!("{} {:.1}", clock(end.at), mib(end.rss_kib)));
    }
    println!("  RSS MiB over time: {}", trace.join(", "));
    if let Some(cpu) = cpu_s {
        println!(
            "  server CPU: {cpu:.0} s in {:.0} s ({:.2} cores)",
            end.at,
            cpu / end.at.max(1.0)
        );
    }

    let logged: Option<u64> = ticks.iter().map(|t| t.input_log_bytes).sum();
    if let Some(bytes) = logged {
        println!(
            "  the races' input logs at the end: {:.2} MiB in all (part of the growth: a \
             race keeps its people's inputs)",
            bytes as f64 / (1024.0 * 1024.0)
        );
    }

    println!(
        "\n{:>5} {:>6} {:>9} {:>12} {:>12} {:>9} {:>17} {:>18}",
        "room",
        "code",
        "ticks",
        "tick p50 ms",
        "tick p99 ms",
        "finished",
        "snapshots/s a bot",
        "kbit/s down a bot"
    );
    let na = || "n/a".to_string();
    for k in 0..ROOMS {
        let t = &ticks[k];
        let s = summaries[k].as_ref();
        let field = |name: &str| s.and_then(|s| s[name].as_f64());
        println!(
            "{:>5} {:>6} {:>9} {:>12} {:>12} {:>9} {:>17} {:>18}",
            k + 1,
            codes[k].as_deref().unwrap_or("?"),
            t.ticks.map_or_else(na, |n| n.to_string()),
            t.p50_ms.map_or_else(na, |v| format!("{v:.3}")),
            t.p99_ms.map_or_else(na, |v| format!("{v:.3}")),
            field("finished").map_or_else(na, |v| v.to_string()),
            field("snapshots")
                .zip(field("bots"))
                .zip(field("seconds"))
                .map_or_else(na, |((n, b), t)| format!("{:.1}", n / b.max(1.0) / t)),
            field("kbit_per_s_down_per_bot").map_or_else(na, |v| format!("{v:.1}")),
        );
    }

    // The first minute is the rooms warming up (histories, buffers, the database): a run
    // with no time after it has no baseline to judge growth against.
    let judged = seconds >= 2.0 * WARM;
    if !judged {
        println!(
            "  (memory not judged: a run of {seconds:.0} s has no warm baseline; the check \
             needs at least {:.0} min)",
            2.0 * WARM / 60.0
        );
    }
    if judged && ratio > 1.0 + MAX_RSS_GROWTH {
        failures.push(format!(
            "the server's RSS grew {:.1} % from {} to the end ({:.1} to {:.1} MiB; at most {:.0} %)",
            (ratio - 1.0) * 100.0,
            clock(baseline_at),
            mib(baseline.rss_kib),
            mib(end.rss_kib),
            MAX_RSS_GROWTH * 100.0
        ));
    }
    for (k, t) in ticks.iter().enumerate() {
        let code = codes[k].as_deref().unwrap_or("?");
        if codes[k].is_some() && !t.open {
            failures.push(format!("room {} ({code}) was not open at the end", k + 1));
        }
        if let Some(p99) = t.p99_ms.filter(|&p| p > MAX_TICK_P99_MS) {
            failures.push(format!(
                "room {} ({code}): tick p99 {p99:.3} ms, over {MAX_TICK_P99_MS} ms",
                k + 1
            ));
        }
    }
    if ticks.iter().any(|t| t.open && t.p99_ms.is_none()) {
        println!(
            "  (n/a: this server's /api/rooms has no tick_p50_ms/tick_p99_ms/ticks: not checked)"
        );
    }
    let lines: Vec<&str> = warnings.lines().collect();
    if !lines.is_empty() {
        let overruns = lines.iter().filter(|l| l.contains("over its")).count();
        println!(
            "  the server wrote {} lines to {} ({overruns} tick overruns), first: {}",
            lines.len(),
            log.display(),
            lines[0]
        );
    }
    if !failures.is_empty() {
        bail!("the soak failed:\n  {}", failures.join("\n  "));
    }
    Ok(())
}

/// `hempster serve` on a free loopback port with its database in `data` and its warnings in
/// `log`; returns it and its address.
fn serve(ws: &Workspace, bin: &Path, data: &Path, log: &Path) -> Result<(Reaped, SocketAddr)> {
    let program = bin.to_str().context("a UTF-8 path to hempster")?;
    let help = capture(&mut ws.command(program, ["serve", "--help"]))?;
    let mut cmd = ws.command(
        program,
        ["serve", "--bind", "127.0.0.1", "--port", "0", "--no-mdns"],
    );
    cmd.arg("--data-dir").arg(data);
    // Eight rooms from one address: more than a server allows one address by default.
    if help.contains("--max-rooms-per-address") {
        cmd.args(["--max-rooms-per-address", "16"]);
    } else {
        println!("(this hempster serve has no --max-rooms-per-address: left out)");
    }
    let mut child = Reaped(
        cmd.stdout(Stdio::piped())
            .stderr(std::fs::File::create(log).context("creating the server's log")?)
            .spawn()
            .context("starting `hempster serve`")?,
    );
    // "Hempster is serving. Open one of:" then "  http://127.0.0.1:PORT/".
    let mut lines = BufReader::new(child.0.stdout.take().expect("piped")).lines();
    let addr = lines
        .by_ref()
        .map_while(Result::ok)
        .find_map(|l| {
            l.trim()
                .strip_prefix("http://")
                .and_then(|a| a.trim_end_matches('/').parse().ok())
        })
        .context("`hempster serve` printed no URL")?;
    // Keep draining its output so it never blocks on a full pipe.
    std::thread::spawn(move || lines.for_each(drop));
    Ok((child, addr))
}

/// One room's tick figures from `/api/rooms`, found by its code.
fn room_ticks(rooms: &serde_json::Value, code: Option<&str>) -> RoomTicks {
    let Some(room) = rooms
        .as_array()
        .into_iter()
        .flatten()
        .find(|r| code.is_some() && r["code"].as_str() == code)
    else {
        return RoomTicks::default();
    };
    RoomTicks {
        open: true,
        ticks: room["ticks"].as_u64(),
        p50_ms: room["tick_p50_ms"].as_f64(),
        p99_ms: room["tick_p99_ms"].as_f64(),
        input_log_bytes: room["input_log_bytes"].as_u64(),
    }
}

/// The body of `GET path` on `addr`, which must answer 200.
fn http_get(addr: SocketAddr, path: &str) -> Result<String> {
    let mut s = TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )?;
    let mut text = String::new();
    s.read_to_string(&mut text)?;
    if !text.starts_with("HTTP/1.1 200") {
        bail!("GET {path}: {}", text.lines().next().unwrap_or("no answer"));
    }
    let body = text
        .find("\r\n\r\n")
        .map(|i| text[i + 4..].to_string())
        .context("no HTTP header")?;
    Ok(body)
}

/// A process's resident set (`VmRSS` in `/proc/PID/status`), KiB.
fn rss_kib(pid: u32) -> Result<u64> {
    let path = PathBuf::from(format!("/proc/{pid}/status"));
    let status = std::fs::read_to_string(&path)
        .with_context(|| format!("reading {} (the soak needs Linux)", path.display()))?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .with_context(|| format!("no VmRSS in {}", path.display()))
}

/// The CPU time a process has used (user and system, `/proc/PID/stat`), seconds.
fn cpu_seconds(pid: u32) -> Result<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    // After the command's name in parentheses: state is field 3, utime and stime 14 and 15.
    let rest = &stat[stat.rfind(')').context("a stat line")? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: u64 = fields[11].parse::<u64>()? + fields[12].parse::<u64>()?;
    // Linux reports these in USER_HZ, 100 a second on every architecture it runs on.
    Ok(ticks as f64 / 100.0)
}

/// `m:ss`.
fn clock(seconds: f64) -> String {
    let s = seconds.round() as u64;
    format!("{}:{:02}", s / 60, s % 60)
}
