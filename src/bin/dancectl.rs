//! `dancectl`: tells a running `danced serve` what to do over its local socket.
//!
//! One request per run (`play`, `stop`, `estop`, `status`, `list`), or `watch` to print the daemon's
//! events as they come. `play` names a configured routine, or gives a dance by its fields
//! (`--song`, `--library`, ...), which the daemon prepares before it dances it. Human-readable by default, `--json` prints the daemon's reply as it is.

use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use danced::control::protocol::{request_line, Command, DanceRequest, ListReply, StatusReply};
use danced::control::server::default_socket_path;
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(
    name = "dancectl",
    version,
    about = "Controls a running `danced serve` over its local socket"
)]
struct Cli {
    /// The daemon's socket [default: $DANCED_SOCKET, $XDG_RUNTIME_DIR/danced.sock or /run/danced/danced.sock]
    #[arg(long, global = true)]
    socket: Option<PathBuf>,
    /// Print the daemon's JSON replies (and events) instead of a summary.
    #[arg(long, global = true)]
    json: bool,
    /// Seconds to wait for a reply.
    #[arg(long, global = true, default_value_t = 10.0)]
    timeout: f64,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once per run
enum Cmd {
    /// Dance a configured routine, or the dance of a song given by its fields (`--song`, ...).
    Play {
        /// A configured routine (see `list`).
        routine: Option<String>,
        #[command(flatten)]
        spec: SpecArgs,
        /// With a spec: wait while the daemon prepares the dance, then say whether it started.
        #[arg(long)]
        wait: bool,
    },
    /// Ramp to rest now.
    Stop,
    /// Emergency stop.
    Estop,
    /// Show the daemon's state.
    Status,
    /// List the configured routines.
    List,
    /// Print events (started, finished, stopped, fault) until interrupted.
    Watch,
}

/// A dance by its fields, as a routine file gives them; songs, beats files and libraries are names
/// inside the daemon's configured folders.
#[derive(Debug, Default, clap::Args)]
struct SpecArgs {
    /// The song, a name inside the daemon's `songs_dir`.
    #[arg(long, value_name = "NAME")]
    song: Option<String>,
    /// Beat times to use instead of tracking them, a name inside `songs_dir`.
    #[arg(long, value_name = "NAME")]
    beats: Option<String>,
    /// The beat tracker: default or paper.
    #[arg(long, value_name = "METHOD")]
    beat_method: Option<String>,
    /// The tempo range the tracker keeps to, `LO-HI` in BPM.
    #[arg(long, value_name = "LO-HI")]
    bpm_range: Option<String>,
    /// The motion library, a name inside the daemon's `libraries_dir` [default: library].
    #[arg(long, value_name = "NAME")]
    library: Option<String>,
    /// Frame rate of the library's clips, overriding their files.
    #[arg(long)]
    fps: Option<f64>,
    /// The search: greedy, probabilistic or genetic [default: genetic].
    #[arg(long)]
    algorithm: Option<String>,
    /// The search's seed [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    /// The legs policy: stance, mocap or dance [default: the robot file's].
    #[arg(long)]
    legs: Option<String>,
}

impl SpecArgs {
    fn request(&self) -> Option<DanceRequest> {
        let r = DanceRequest {
            song: self.song.clone(),
            beats: self.beats.clone(),
            beat_method: self.beat_method.clone(),
            bpm_range: self.bpm_range.clone(),
            library: self.library.clone(),
            fps: self.fps,
            algorithm: self.algorithm.clone(),
            seed: self.seed,
            legs: self.legs.clone(),
        };
        (r != DanceRequest::default()).then_some(r)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("dancectl: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let path = cli.socket.clone().unwrap_or_else(default_socket_path);
    let stream = UnixStream::connect(&path).with_context(|| {
        format!(
            "cannot connect to {} (is `danced serve` running?)",
            path.display()
        )
    })?;
    if !(cli.timeout.is_finite() && cli.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds");
    }
    stream.set_read_timeout(Some(Duration::from_secs_f64(cli.timeout)))?;
    let (command, watch) = match &cli.command {
        Cmd::Play { routine, spec, .. } => match (routine, spec.request()) {
            (Some(routine), None) => (
                Command::Play {
                    routine: routine.clone(),
                },
                false,
            ),
            (None, Some(spec)) => (
                Command::PlaySpec {
                    spec: Box::new(spec),
                },
                false,
            ),
            (Some(_), Some(_)) => {
                bail!("give a routine or a dance's fields (--song, ...), not both")
            }
            (None, None) => bail!("give a routine (see `dancectl list`) or a song (--song NAME)"),
        },
        Cmd::Stop => (Command::Stop, false),
        Cmd::Estop => (Command::Estop, false),
        Cmd::Status => (Command::Status, false),
        Cmd::List => (Command::List, false),
        Cmd::Watch => (Command::Subscribe, true),
    };
    let mut w = stream.try_clone()?;
    writeln!(w, "{}", request_line(1, &command)).context("sending the request")?;
    let mut lines = BufReader::new(stream).lines();
    let reply = next_reply(&mut lines, &path)?;
    let ok = reply.get("ok").and_then(Value::as_bool) == Some(true);
    if cli.json && !watch {
        println!("{reply}");
    } else if !ok {
        let err = &reply["error"];
        eprintln!(
            "dancectl: {}: {}",
            err["code"].as_str().unwrap_or("error"),
            err["message"].as_str().unwrap_or("the daemon refused")
        );
        return Ok(ExitCode::FAILURE);
    } else if !watch {
        print_human(&cli.command, &reply);
    }
    if !ok {
        return Ok(ExitCode::FAILURE);
    }
    if let Cmd::Play { wait: true, .. } = &cli.command {
        if reply["state"] == "preparing" {
            return wait_prepared(&mut w, &mut lines, &path, cli.json);
        }
    }
    if watch {
        // Events may be far apart: no read timeout while watching.
        w.set_read_timeout(None)?;
        for line in lines {
            let line = line.context("reading events")?;
            if cli.json {
                println!("{line}");
            } else if let Ok(ev) = serde_json::from_str::<Value>(&line) {
                let mut s = format!(
                    "{:>9.3} s  {}",
                    ev["music_s"].as_f64().unwrap_or(0.0),
                    ev["event"].as_str().unwrap_or("?")
                );
                if let Some(r) = ev["routine"].as_str() {
                    s += &format!("  {r}");
                }
                if let Some(m) = ev["message"].as_str() {
                    s += &format!("  ({m})");
                }
                println!("{s}");
            }
            std::io::stdout().flush().ok();
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Polls `status` while the daemon prepares the dance; success once it starts, failure (with the
/// daemon's reason) when the preparation failed or was cancelled.
fn wait_prepared(
    w: &mut UnixStream,
    lines: &mut impl Iterator<Item = std::io::Result<String>>,
    path: &std::path::Path,
    json: bool,
) -> anyhow::Result<ExitCode> {
    let mut id = 1;
    loop {
        std::thread::sleep(Duration::from_millis(200));
        id += 1;
        writeln!(w, "{}", request_line(id, &Command::Status)).context("sending the request")?;
        let st = next_reply(lines, path)?;
        let state = st["state"].as_str().unwrap_or("");
        if state == "preparing" {
            continue;
        }
        if json {
            println!("{st}");
        }
        if st["last"]["outcome"] == "not-prepared" {
            if !json {
                eprintln!(
                    "dancectl: cannot prepare the dance: {}",
                    st["last"]["error"].as_str().unwrap_or("?")
                );
            }
            return Ok(ExitCode::FAILURE);
        }
        if !json {
            println!("{state}");
        }
        return Ok(
            if matches!(
                state,
                "starting" | "ramp-in" | "dancing" | "ramp-out" | "idle"
            ) {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            },
        );
    }
}

fn next_reply(
    lines: &mut impl Iterator<Item = std::io::Result<String>>,
    path: &std::path::Path,
) -> anyhow::Result<Value> {
    loop {
        let line = match lines.next() {
            Some(l) => l.with_context(|| format!("no reply from {}", path.display()))?,
            None => bail!("{} closed the connection without replying", path.display()),
        };
        let v: Value = serde_json::from_str(&line)
            .with_context(|| format!("the daemon sent something that is not JSON: {line}"))?;
        // Skip events that may precede the reply.
        if v.get("ok").is_some() {
            return Ok(v);
        }
    }
}

fn print_human(cmd: &Cmd, reply: &Value) {
    match cmd {
        Cmd::List => {
            let list: ListReply = serde_json::from_value(reply.clone()).unwrap_or_default();
            for r in &list.routines {
                println!(
                    "{:<20} {:<30} {}",
                    r.name,
                    r.song.as_deref().unwrap_or(""),
                    r.state
                );
            }
            if list.routines.is_empty() {
                println!("(no routines configured)");
            }
        }
        Cmd::Status => {
            let Ok(st) = serde_json::from_value::<StatusReply>(reply.clone()) else {
                println!("{reply}");
                return;
            };
            match &st.routine {
                Some(r) => println!(
                    "{}: {r} at {:.1} s of {:.1} s",
                    st.state,
                    st.music_s.unwrap_or(0.0),
                    st.duration_s.unwrap_or(0.0)
                ),
                None => println!("{}", st.state),
            }
            if let Some(s) = &st.stats {
                println!(
                    "ticks {}, late {}, frames sent {}, bus errors {}",
                    s.ticks, s.late_ticks, s.frames_sent, s.bus_errors
                );
            }
            if let Some(last) = st.last.as_ref().filter(|l| l.is_object()) {
                let s = &last["stats"];
                println!(
                    "last dance: {} {} (ticks {}, late {}, jitter p99 {} ms, bus errors {})",
                    last["routine"].as_str().unwrap_or("?"),
                    last["outcome"].as_str().unwrap_or("?"),
                    s["ticks"],
                    s["late_ticks"],
                    s["jitter_p99_ms"]
                        .as_f64()
                        .map(|v| format!("{v:.3}"))
                        .unwrap_or_else(|| "?".into()),
                    s["bus_errors"]
                );
            }
        }
        _ => {
            if let Value::Object(m) = reply {
                for (k, v) in m {
                    if k == "id" || k == "ok" {
                        continue;
                    }
                    match v {
                        Value::String(s) => println!("{k}: {s}"),
                        Value::Null => {}
                        other => println!("{k}: {other}"),
                    }
                }
            }
        }
    }
}
