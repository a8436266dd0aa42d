//! The main job: `danced --robot R --song S ...`: plan, then dance with the music.
//!
//! Prepare the dance ([`crate::dance::prepare`], each stage cached on disk by content), open
//! the buses (the robot's ports, or in-memory fake servos with `--dry-run`) and the clock, then
//! run the scheduler on its own thread until the song ends, a signal or an operator stops it.

use super::dance_args::{flag_error, DanceArgs};
use crate::bus::dynamixel::DynamixelBus;
use crate::bus::fake::{FakeServer, FakeServoSet};
use crate::bus::feetech::FeetechBus;
use crate::bus::{BusError, ServoBus};
use crate::clock::{AudioClock, AudioOptions, ClockKind, LockstepClock, MusicClock, WallClock};
use crate::protocol::feetech::Endian;
use crate::robot::Protocol;
use crate::scheduler::{self, EStopAction, Outcome, Phase, Report, Scheduler, SchedulerHandle};
use anyhow::{anyhow, bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Arguments of the main job.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub dance: DanceArgs,
    /// Serial port of the robot's bus (`PATH` for the first bus, `NAME=PATH` for a named one; repeat for more).
    #[arg(long, value_name = "PATH")]
    pub port: Vec<String>,
    /// The music clock.
    #[arg(long, value_enum, default_value = "audio")]
    pub clock: ClockKind,
    /// Drive in-memory fake servos instead of the robot's ports, and print the statistics.
    #[arg(long)]
    pub dry_run: bool,
    /// Take `stop`, `estop` and `status` from operators on this control socket.
    #[arg(long, value_name = "PATH")]
    pub socket: Option<PathBuf>,
    /// Audio output device (default: the system's default device).
    #[arg(long, value_name = "NAME")]
    pub audio_device: Option<String>,
    /// Turn the torque off once at rest (overrides the robot file).
    #[arg(long)]
    pub torque_off: bool,
    /// What an e-stop does.
    #[arg(long, value_enum, default_value = "hold")]
    pub estop: EStopAction,
    /// Print the report as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Stages of the preparation on a spinner.
struct Spinner(ProgressBar);

impl crate::dance::Progress for Spinner {
    fn stage(&self, what: &str) {
        self.0.set_message(what.to_string());
    }
}

/// Runs the main job.
pub fn run(mut args: Args) -> anyhow::Result<()> {
    let t_start = Instant::now();
    if args.dance.robot.is_none() {
        bail!("--robot FILE is required (e.g. --robot robots/humanoid.toml); see --help");
    }
    if args.dance.song.is_none() {
        bail!("--song FILE is required (e.g. --song config/songs/demo.wav); see --help");
    }
    // `--beats` named the tracker before it named a beats file.
    if let Some(m) = args.dance.beats.as_ref().and_then(|b| b.to_str()) {
        if matches!(m, "default" | "paper") && !Path::new(m).exists() {
            tracing::warn!("--beats {m}: a beats file is meant; taking it as --beat-method {m}");
            args.dance.beat_method = Some(m.to_string());
            args.dance.beats = None;
        }
    }
    let spec = args.dance.spec()?;
    // The robot and its ports first: a port that names no bus fails before the planning.
    let robot_path = spec.robot.clone().unwrap_or_default();
    let mut robot = crate::robot::load(&robot_path)
        .with_context(|| format!("robot {}", robot_path.display()))?;
    apply_ports(&mut robot, &args.port)?;
    let progress = Spinner(spinner());
    let cache = args.dance.cache();
    let prepared =
        crate::dance::prepare_with(&spec, cache.as_ref(), &progress).map_err(flag_error)?;
    progress.0.finish_and_clear();
    let plan = prepared.report(&spec);
    let Some(traj) = prepared.trajectory else {
        bail!("no robot to dance");
    };
    let frames = traj;
    tracing::info!(
        "ready in {:.2} s{}: {:.1} s of dance, {} joints at {} Hz",
        t_start.elapsed().as_secs_f64(),
        if prepared.from_cache {
            " (from the cache)"
        } else {
            ""
        },
        frames.duration_s(),
        frames.joints(),
        robot.tick_hz
    );
    let song_path = spec.song.clone().unwrap_or_default();
    let pcm = prepared.pcm;

    // Buses first (a port that does not open fails before the sound starts), then the clock.
    let clock_kind = args.clock;
    let buses = open_buses(&robot, args.dry_run, clock_kind == ClockKind::Lockstep)?;
    // The decoded song (if it was decoded) is only kept for playing it.
    let pcm = if clock_kind == ClockKind::Audio {
        pcm
    } else {
        None
    };
    let clock: Box<dyn MusicClock> = match clock_kind {
        ClockKind::Lockstep => Box::new(LockstepClock::new(robot.tick_hz)),
        ClockKind::Wall => Box::new(WallClock::new()),
        ClockKind::Audio => {
            let pcm = match pcm {
                Some(p) => p,
                None => decode(&song_path)?,
            };
            let opts = AudioOptions {
                device: args.audio_device.clone(),
                ..AudioOptions::default()
            };
            match AudioClock::open(&pcm, &opts) {
                Ok(c) => {
                    tracing::info!(
                        "playing on `{}` at {} Hz; the music is the clock",
                        c.device(),
                        c.sample_rate()
                    );
                    Box::new(c)
                }
                Err(e) => {
                    tracing::warn!("no usable sound output ({e}): following the wall clock instead, without sound");
                    Box::new(WallClock::new())
                }
            }
        }
    };

    let cfg = scheduler::Config {
        read_every: if clock_kind == ClockKind::Lockstep {
            1
        } else {
            ((robot.tick_hz / 10.0).round() as u32).max(1)
        },
        torque_off_at_end: args.torque_off || robot_torque_off(&robot),
        estop: args.estop,
        ..scheduler::Config::default()
    };
    let report = dance(
        &robot,
        frames,
        buses,
        clock,
        cfg,
        args.socket.as_deref(),
        t_start,
    )?;

    if args.json {
        let mut j = serde_json::to_value(&report.0)?;
        if let Some(obj) = j.as_object_mut() {
            if let Some(servos) = &report.1 {
                obj.insert("servos".into(), serde_json::to_value(&servos.0)?);
            }
            obj.insert("plan".into(), serde_json::to_value(&plan)?);
        }
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{}", report.0.stats);
        if let Some(servos) = &report.1 {
            print!("{servos}");
        }
    }
    match report.0.outcome {
        Outcome::Finished | Outcome::Stopped => Ok(()),
        Outcome::EStopped { action } => bail!("e-stopped ({action:?})"),
        Outcome::Faulted { joint, bus, error } => bail!(
            "stopped on a fault, holding: bus {} `{}`{}: {error}",
            bus,
            robot.buses.get(bus).map(|b| b.name.as_str()).unwrap_or("?"),
            joint.map(|j| format!(", joint `{j}`")).unwrap_or_default()
        ),
    }
}

/// The robot file's torque-off-at-end setting.
pub(crate) fn robot_torque_off(robot: &crate::robot::Robot) -> bool {
    robot.torque_off_at_end
}

/// `--port PATH` replaces the first bus's port; `--port NAME=PATH` the named bus's.
pub(crate) fn apply_ports(robot: &mut crate::robot::Robot, ports: &[String]) -> anyhow::Result<()> {
    for (k, p) in ports.iter().enumerate() {
        let (bus, path) = match p.split_once('=') {
            Some((name, path)) => {
                let i = robot
                    .buses
                    .iter()
                    .position(|b| b.name == name)
                    .ok_or_else(|| {
                        let names: Vec<_> = robot.buses.iter().map(|b| b.name.as_str()).collect();
                        anyhow!(
                            "--port {p}: the robot has no bus `{name}` (its buses: {})",
                            names.join(", ")
                        )
                    })?;
                (i, path)
            }
            None if k < robot.buses.len() => (k, p.as_str()),
            None => bail!(
                "--port {p}: the robot has only {} bus(es); name the bus with NAME=PATH",
                robot.buses.len()
            ),
        };
        robot.buses[bus].port = path.to_string();
    }
    Ok(())
}

pub(crate) fn spinner() -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    pb.set_style(
        ProgressStyle::with_template("{spinner} {elapsed:>3} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    pb.enable_steady_tick(Duration::from_millis(100));
    pb
}

pub(crate) fn decode(song: &Path) -> anyhow::Result<crate::audio::Pcm> {
    crate::audio::decode_file(song).with_context(|| format!("song {}", song.display()))
}

/// A bus of any kind: the robot's serial ports, or in-memory fake servos for a dry run.
pub struct AnyBus {
    bus: Box<dyn ServoBus>,
    /// A dry run's fake servos, their server, and (in lockstep) the time each write moves them.
    fake: Option<(FakeServoSet, FakeServer, Option<Duration>)>,
}

impl ServoBus for AnyBus {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        let r = self.bus.write_goals(goals);
        if let Some((set, _, Some(dt))) = &self.fake {
            set.advance(*dt);
        }
        r
    }
    fn read_positions(
        &mut self,
        ids: &[u8],
        out: &mut [Result<i32, BusError>],
    ) -> Result<(), BusError> {
        self.bus.read_positions(ids, out)
    }
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        self.bus.set_torque(ids, on)
    }
}

/// Where a dry run's fake servo ended.
#[derive(Debug, serde::Serialize)]
struct ServoEnd {
    bus: String,
    joint: String,
    id: u8,
    goal: Option<i32>,
    present: Option<i32>,
    /// The joint's rest pose, in ticks.
    rest: i32,
    torque: Option<bool>,
}

/// What the dry run's fake servos ended at, for the report.
pub(crate) struct ServoSummary(Vec<ServoEnd>);

impl std::fmt::Display for ServoSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at_rest = self.0.iter().filter(|s| s.goal == Some(s.rest)).count();
        let torque_on = self.0.iter().filter(|s| s.torque == Some(true)).count();
        writeln!(
            f,
            "fake servos: {} of {} at rest, torque on for {}",
            at_rest,
            self.0.len(),
            torque_on
        )
    }
}

/// How long past the wire time a lockstep read may wait for the simulator's answer.
const LOCKSTEP_MARGIN: Duration = Duration::from_millis(250);

pub(crate) fn open_buses(
    robot: &crate::robot::Robot,
    dry_run: bool,
    lockstep: bool,
) -> anyhow::Result<Vec<AnyBus>> {
    let mut out = Vec::with_capacity(robot.buses.len());
    if !dry_run {
        robot.check_wire()?;
    }
    for (b, spec) in robot.buses.iter().enumerate() {
        if !dry_run {
            let mut bus = crate::bus::open(spec).with_context(|| format!("bus `{}`", spec.name))?;
            if lockstep {
                // The simulator answers a read only after its physics step: allow it the time
                // (a loaded machine can take tens of milliseconds), rather than count it silent.
                bus.set_margin(LOCKSTEP_MARGIN);
            }
            out.push(AnyBus {
                bus: Box::new(bus),
                fake: None,
            });
            continue;
        }
        let joints: Vec<_> = robot.joints.iter().filter(|j| j.bus == b).collect();
        let mut set = FakeServoSet::new(spec.protocol, joints.iter().map(|j| j.id));
        if lockstep {
            set = set.manual_clock();
        }
        // A robot that was left at rest.
        for j in &joints {
            set.set_position(j.id, j.to_ticks(j.rest_rad.clamp(j.min_rad, j.max_rad)));
        }
        set.set_recording(false);
        let (transport, server) = set.connect();
        let name = format!("memory:{}", spec.name);
        // The fakes answer from a thread of this process: on a loaded machine that thread may
        // not run for tens of milliseconds, which is no fault of a servo's.
        let bus: Box<dyn ServoBus> = match spec.protocol {
            Protocol::Dynamixel2 => {
                Box::new(DynamixelBus::new(transport, name, spec.baud).with_margin(LOCKSTEP_MARGIN))
            }
            Protocol::FeetechSts => Box::new(
                FeetechBus::new(transport, name, spec.baud, Endian::Little)
                    .with_margin(LOCKSTEP_MARGIN),
            ),
            Protocol::FeetechScs => Box::new(
                FeetechBus::new(transport, name, spec.baud, Endian::Big)
                    .with_margin(LOCKSTEP_MARGIN),
            ),
        };
        let step = lockstep.then(|| Duration::from_secs_f64(1.0 / robot.tick_hz));
        out.push(AnyBus {
            bus,
            fake: Some((set, server, step)),
        });
    }
    Ok(out)
}

pub(crate) fn summarise(robot: &crate::robot::Robot, buses: &mut [AnyBus]) -> Option<ServoSummary> {
    let mut v = Vec::new();
    for (b, bus) in buses.iter_mut().enumerate() {
        // A round trip first, so that the fake servos have applied the last (unanswered) writes.
        let ids = robot.bus_ids(b);
        let mut out: Vec<Result<i32, BusError>> = (0..ids.len()).map(|_| Ok(0)).collect();
        let _ = bus.bus.read_positions(&ids, &mut out);
        let (set, _, _) = bus.fake.as_ref()?;
        for j in robot.joints.iter().filter(|j| j.bus == b) {
            v.push(ServoEnd {
                bus: robot.buses[b].name.clone(),
                joint: j.name.clone(),
                id: j.id,
                goal: set.goal(j.id),
                present: set.position(j.id),
                rest: j.to_ticks(j.rest_rad.clamp(j.min_rad, j.max_rad)),
                torque: set.torque(j.id),
            });
        }
    }
    Some(ServoSummary(v))
}

/// Runs the scheduler on its thread; the main thread shows progress and serves the socket.
fn dance(
    robot: &crate::robot::Robot,
    frames: std::sync::Arc<crate::retarget::Trajectory>,
    buses: Vec<AnyBus>,
    clock: Box<dyn MusicClock>,
    cfg: scheduler::Config,
    socket: Option<&Path>,
    t_start: Instant,
) -> anyhow::Result<(Report, Option<ServoSummary>)> {
    let duration = frames.duration_s();
    let sched = Scheduler::new(robot, frames, buses, clock, cfg).map_err(|e| e.error)?;
    let handle = sched.handle();
    handle
        .stop_on_signals()
        .context("installing the SIGINT/SIGTERM handlers")?;
    let socket = match socket {
        Some(p) => Some(serve_socket(p, &handle)?),
        None => None,
    };
    let (handle, join) = sched.spawn().context("starting the tick thread")?;
    let bar = ProgressBar::new((duration * 10.0).max(1.0) as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>9} [{bar:40}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut first_frame = None;
    loop {
        let st = handle.status();
        if first_frame.is_none() && st.frames_sent > 0 {
            first_frame = Some(t_start.elapsed());
            if let Some(s) = &socket {
                s.event("started", st.music_s, None);
            }
            tracing::info!(
                "first frame {:.0} ms after start",
                t_start.elapsed().as_secs_f64() * 1e3
            );
        }
        if st.phase.is_final() || join.is_finished() {
            break;
        }
        bar.set_prefix(phase_name(st.phase));
        bar.set_position((st.music_s.max(0.0) * 10.0) as u64);
        bar.set_message(format!(
            "{:6.1} / {:.1} s  late {}  errors {}",
            st.music_s, duration, st.late_ticks, st.bus_errors
        ));
        std::thread::sleep(if first_frame.is_none() {
            Duration::from_millis(1)
        } else {
            Duration::from_millis(100)
        });
    }
    let (report, mut sched) = join
        .join()
        .map_err(|_| anyhow!("the tick thread panicked"))?;
    let servos = summarise(robot, sched.buses_mut());
    bar.finish_and_clear();
    if let Some(s) = &socket {
        let (event, message) = match &report.outcome {
            Outcome::Finished => ("finished", None),
            Outcome::Stopped => ("stopped", None),
            Outcome::EStopped { .. } => ("estop", None),
            Outcome::Faulted { error, .. } => ("fault", Some(error.to_string())),
        };
        s.event(event, report.stats.last_s, message);
    }
    Ok((report, servos))
}

/// The name of a phase on the progress bar: the wire's.
pub(crate) fn phase_name(p: Phase) -> &'static str {
    crate::control::protocol::State::of_phase(p).as_str()
}

/// A `status` reply for a running scheduler.
pub(crate) fn status_reply(st: &crate::scheduler::Status) -> crate::control::protocol::StatusReply {
    use crate::control::protocol::{LiveStats, State, StatusReply};
    StatusReply {
        state: State::of_phase(st.phase),
        routine: None,
        song: None,
        music_s: Some(st.music_s),
        duration_s: Some(st.duration_s),
        stats: Some(LiveStats {
            ticks: st.tick,
            late_ticks: st.late_ticks,
            bus_errors: st.bus_errors,
            frames_sent: st.frames_sent,
        }),
        last: None,
    }
}

/// The main job's side of the control socket: one dance, no routines.
struct JobDaemon {
    handle: SchedulerHandle,
    events: tokio::sync::broadcast::Sender<crate::control::protocol::Event>,
}

impl crate::control::server::Daemon for JobDaemon {
    fn handle(
        &self,
        command: &crate::control::protocol::Command,
    ) -> Result<serde_json::Value, crate::control::protocol::CtlError> {
        use crate::control::protocol::{Command, CtlError, ErrorCode};
        match command {
            Command::Stop => self.handle.stop(),
            Command::Estop => self.handle.estop(),
            Command::Status | Command::Subscribe => {}
            Command::List => {
                return Ok(crate::control::protocol::body(
                    &crate::control::protocol::ListReply::default(),
                ))
            }
            Command::Play { .. } | Command::PlaySpec { .. } => return Err(CtlError::new(
                ErrorCode::Busy,
                "this danced runs one song from its command line; routines are for `danced serve`",
            )),
        }
        let st = self.handle.status();
        Ok(crate::control::protocol::body(&status_reply(&st)))
    }
    fn events(&self) -> tokio::sync::broadcast::Receiver<crate::control::protocol::Event> {
        self.events.subscribe()
    }
}

/// The socket while it is served: dropping it ends the server and removes the socket file.
struct SocketGuard {
    path: PathBuf,
    shutdown: tokio::sync::watch::Sender<bool>,
    events: tokio::sync::broadcast::Sender<crate::control::protocol::Event>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl SocketGuard {
    fn event(&self, event: &str, music_s: f64, message: Option<String>) {
        let _ = self.events.send(crate::control::protocol::Event {
            event: event.into(),
            routine: None,
            song: None,
            music_s,
            message,
        });
    }
}

impl Drop for SocketGuard {
    fn drop(&mut self) {
        let _ = self.shutdown.send(true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

fn serve_socket(path: &Path, handle: &SchedulerHandle) -> anyhow::Result<SocketGuard> {
    let listener = crate::control::server::bind(path, None)?;
    let (events, _) = tokio::sync::broadcast::channel(64);
    let (shutdown, rx) = tokio::sync::watch::channel(false);
    let daemon = std::sync::Arc::new(JobDaemon {
        handle: handle.clone(),
        events: events.clone(),
    });
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("the socket's runtime")?;
    let thread = std::thread::Builder::new()
        .name("danced-socket".into())
        .spawn(move || {
            rt.block_on(async move {
                match tokio::net::UnixListener::from_std(listener) {
                    Ok(l) => crate::control::server::serve(l, daemon, rx).await,
                    Err(e) => tracing::error!("control socket: {e}"),
                }
            })
        })
        .context("starting the socket thread")?;
    tracing::info!("control socket on {}", path.display());
    Ok(SocketGuard {
        path: path.to_path_buf(),
        shutdown,
        events,
        thread: Some(thread),
    })
}
