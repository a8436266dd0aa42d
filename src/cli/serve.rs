//! `danced serve`: the daemon. It loads its robot, pre-plans every configured routine (each a
//! [`crate::dance::DanceSpec`], prepared as the main job prepares its dance), brings the robot to its rest pose and holds it (or turns the
//! torque off, `idle = "torque-off"`), then dances one routine at a time on operators' orders from the
//! control socket (see `docs/protocol.md`).
//!
//! Threads: the tokio runtime serves the socket; one runner thread owns the buses and runs each
//! dance's scheduler (the real-time tick loop) in turn. Requests only touch atomics and channels:
//! `stop` and `estop` go straight to the running scheduler's handle, so an e-stop reaches the
//! servos at the next tick. A `play` while a dance runs is refused (`busy`) or, with
//! `while_playing = "replace"`, stops the dance (ramp to rest) and starts the new one after it.

use super::main_job::{self, AnyBus};
use crate::clock::{AudioClock, AudioOptions, ClockKind, MusicClock, WallClock};
use crate::control::config::{Config, Idle, Routine, WhilePlaying};
use crate::control::protocol::{
    body, Command, CtlError, DanceRequest, ErrorCode, Event, ListReply, RoutineInfo, State as Wire,
    StateReply, StatusReply,
};
use crate::control::server::{self, Daemon};
use crate::dance::DanceSpec;
use crate::retarget::Trajectory;
use crate::robot::Robot;
use crate::scheduler::{self, EStopAction, Outcome, Scheduler, SchedulerHandle};
use anyhow::Context;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, Weak};
use tokio::sync::{broadcast, watch};

/// Arguments of `danced serve`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The daemon's configuration.
    #[arg(long, value_name = "FILE", default_value = "config/danced.toml")]
    pub config: PathBuf,
    /// Robot description, overriding the configuration's.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Serial port of the robot's bus (`PATH` for the first bus, `NAME=PATH` for a named one).
    #[arg(long, value_name = "PATH")]
    pub port: Vec<String>,
    /// The control socket [default: the configuration's, else $XDG_RUNTIME_DIR/danced.sock or /run/danced/danced.sock].
    #[arg(long, value_name = "PATH")]
    pub socket: Option<PathBuf>,
    /// Drive in-memory fake servos instead of the robot's ports.
    #[arg(long)]
    pub dry_run: bool,
    /// The music clock of each dance (`audio` falls back to `wall` without a sound device).
    #[arg(long, value_enum, default_value = "audio")]
    pub clock: ClockKind,
    /// What an e-stop does.
    #[arg(long, value_enum, default_value = "hold")]
    pub estop: EStopAction,
    /// Cache folder (default `$XDG_CACHE_HOME/danced` or `~/.cache/danced`).
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
}

/// A routine and what was prepared for it.
struct Prepared {
    routine: Routine,
    /// The trajectory at the robot's tick rate, or why it could not be planned.
    frames: Result<Arc<Trajectory>, String>,
    /// The decoded song, for the audio clock.
    pcm: Option<Arc<crate::audio::Pcm>>,
}

/// What a dance is called in replies and events: a routine's name, its song's file name, or both.
#[derive(Clone, Debug, Default, PartialEq)]
struct Label {
    routine: Option<String>,
    song: Option<String>,
}

impl Label {
    fn of(routine: Option<&str>, spec: &DanceSpec) -> Label {
        Label {
            routine: routine.map(Into::into),
            song: spec
                .song
                .as_ref()
                .and_then(|s| s.file_name())
                .map(|s| s.to_string_lossy().into_owned()),
        }
    }
    /// For messages: the routine's name, else the song's.
    fn name(&self) -> String {
        self.routine
            .clone()
            .or_else(|| self.song.clone())
            .unwrap_or_else(|| "the dance".into())
    }
}

/// A dance ready to stream.
struct Ready {
    label: Label,
    frames: Arc<Trajectory>,
    /// The decoded song, for the audio clock.
    pcm: Option<Arc<crate::audio::Pcm>>,
}

/// A dance waiting for the dance thread (`ticket` tells a `play` from a later one).
struct Pending {
    ticket: u64,
    ready: Arc<Ready>,
}

/// A dance given by its spec, being prepared on a worker thread.
struct Preparing {
    ticket: u64,
    label: Label,
    /// Set by a `stop` or `estop`: the preparation ends at its next stage and is thrown away.
    cancel: Arc<AtomicBool>,
}

/// The preparation's progress hooks: only the cancel flag.
struct Cancel(Arc<AtomicBool>);

impl crate::dance::Progress for Cancel {
    fn cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

enum Job {
    /// Dance the queued dance with this ticket (if it is still queued).
    Play(u64),
    /// E-stop while no dance runs: torque off if so configured.
    IdleEstop,
    Shutdown,
}

#[derive(Default)]
struct Current {
    /// The dance running now, and its scheduler's handle.
    running: Option<(Label, SchedulerHandle)>,
    /// A dance waiting for the dance thread (or for the running dance to ramp out,
    /// `while_playing = "replace"`).
    queued: Option<Pending>,
    /// A dance given by its spec, being prepared.
    preparing: Option<Preparing>,
    /// How the last dance ended.
    last: Option<Value>,
    /// The daemon's state when no dance runs: starting, idle, estopped, faulted.
    idle_state: Wire,
    /// The last ticket handed out.
    tickets: u64,
}

impl Current {
    fn ticket(&mut self) -> u64 {
        self.tickets += 1;
        self.tickets
    }
    /// Calls off a dance being prepared or waiting to start; the song of a cancelled preparation.
    fn cancel(&mut self) -> Option<String> {
        self.queued = None;
        self.preparing.take().map(|p| {
            p.cancel.store(true, Ordering::Relaxed);
            p.label.name()
        })
    }
}

/// What the daemon needs to prepare a dance given on the socket.
struct Preparer {
    config: Config,
    /// The daemon's robot: every dance is retargeted onto it.
    robot: PathBuf,
    cache: Option<crate::cache::Cache>,
    /// Keep the decoded song (for the audio clock).
    audio: bool,
}

struct State {
    routines: Vec<Prepared>,
    preparer: Option<Preparer>,
    current: Mutex<Current>,
    jobs: Mutex<mpsc::Sender<Job>>,
    events: broadcast::Sender<Event>,
    while_playing: WhilePlaying,
    /// This state itself, for the preparation threads.
    me: Weak<State>,
}

impl State {
    fn lock(&self) -> std::sync::MutexGuard<'_, Current> {
        self.current.lock().unwrap_or_else(|p| p.into_inner())
    }
    fn send(&self, job: Job) -> Result<(), CtlError> {
        let tx = self.jobs.lock().unwrap_or_else(|p| p.into_inner());
        tx.send(job)
            .map_err(|_| CtlError::new(ErrorCode::Unavailable, "the dance thread has stopped"))
    }
    fn event(&self, event: &str, label: Option<&Label>, music_s: f64, message: Option<String>) {
        let _ = self.events.send(Event {
            event: event.into(),
            routine: label.and_then(|l| l.routine.clone()),
            song: label.and_then(|l| l.song.clone()),
            music_s,
            message,
        });
    }

    /// Hands a ready dance to the dance thread (or queues it behind the running one).
    fn start(&self, ready: Arc<Ready>) -> Result<Value, CtlError> {
        let label = ready.label.clone();
        let mut cur = self.lock();
        if let Some(p) = &cur.preparing {
            return Err(CtlError::new(
                ErrorCode::Busy,
                format!("`{}` is being prepared; stop it first", p.label.name()),
            ));
        }
        if let Some((running, h)) = &cur.running {
            let name = running.name();
            match self.while_playing {
                WhilePlaying::Refuse => {
                    return Err(CtlError::new(
                        ErrorCode::Busy,
                        format!("`{name}` is dancing; stop it first"),
                    ))
                }
                WhilePlaying::Replace => {
                    h.stop();
                    let ticket = cur.ticket();
                    cur.queued = Some(Pending { ticket, ready });
                    return Ok(body(&StateReply {
                        state: Wire::Queued,
                        routine: label.routine,
                        song: label.song,
                        replacing: Some(name),
                        ..StateReply::default()
                    }));
                }
            }
        }
        if cur.queued.is_some() {
            return Err(CtlError::new(
                ErrorCode::Busy,
                "a dance is already starting",
            ));
        }
        let ticket = cur.ticket();
        cur.queued = Some(Pending { ticket, ready });
        drop(cur);
        self.send(Job::Play(ticket))?;
        Ok(body(&StateReply {
            state: Wire::Starting,
            routine: label.routine,
            song: label.song,
            ..StateReply::default()
        }))
    }

    /// `play` with a spec: checks it now (an error names the field), prepares it on a worker
    /// thread, then starts it as [`State::start`] does.
    fn play_spec(&self, fields: &DanceRequest) -> Result<Value, CtlError> {
        let Some(preparer) = &self.preparer else {
            return Err(CtlError::new(
                ErrorCode::Unavailable,
                "this daemon prepares no dances",
            ));
        };
        let bad = |field: &str, message: String| {
            CtlError::new(ErrorCode::BadRequest, format!("`spec.{field}`: {message}"))
        };
        let spec = preparer
            .config
            .dance_from(fields)
            .map_err(|(field, message)| bad(field, message))?;
        if let Some(song) = &spec.song {
            crate::dance::check_song(song).map_err(|e| bad("song", e.to_string()))?;
        }
        let spec = DanceSpec {
            robot: Some(preparer.robot.clone()),
            ..spec
        };
        let label = Label::of(None, &spec);
        let mut cur = self.lock();
        if let Some(p) = &cur.preparing {
            return Err(CtlError::new(
                ErrorCode::Busy,
                format!("`{}` is being prepared; stop it first", p.label.name()),
            ));
        }
        if cur.queued.is_some() {
            return Err(CtlError::new(
                ErrorCode::Busy,
                "a dance is already starting",
            ));
        }
        let replacing = match &cur.running {
            Some((running, _)) if self.while_playing == WhilePlaying::Refuse => {
                return Err(CtlError::new(
                    ErrorCode::Busy,
                    format!("`{}` is dancing; stop it first", running.name()),
                ))
            }
            Some((running, _)) => Some(running.name()),
            None => None,
        };
        let ticket = cur.ticket();
        let cancel = Arc::new(AtomicBool::new(false));
        cur.preparing = Some(Preparing {
            ticket,
            label: label.clone(),
            cancel: cancel.clone(),
        });
        drop(cur);
        let me = self.me.clone();
        let song = label.name();
        let spawned = std::thread::Builder::new()
            .name("danced-prepare".into())
            .spawn(move || {
                let Some(state) = me.upgrade() else { return };
                let Some(preparer) = &state.preparer else {
                    return;
                };
                tracing::info!("preparing {}", spec.title());
                let res =
                    crate::dance::prepare_with(&spec, preparer.cache.as_ref(), &Cancel(cancel));
                let ready = res
                    .map_err(|e| format!("{e:#}"))
                    .and_then(|d| ready(d, &spec, preparer.audio, label.clone()));
                state.prepared(ticket, &label, ready);
            });
        if let Err(e) = spawned {
            self.lock().preparing = None;
            return Err(CtlError::new(
                ErrorCode::Internal,
                format!("cannot start preparing: {e}"),
            ));
        }
        Ok(body(&StateReply {
            state: Wire::Preparing,
            song: Some(song),
            replacing,
            ..StateReply::default()
        }))
    }

    /// A preparation ended: start its dance, unless it was cancelled meanwhile; a failure is kept
    /// in `last` and told as a `fault` event.
    fn prepared(&self, ticket: u64, label: &Label, ready: Result<Ready, String>) {
        let mut cur = self.lock();
        if cur.preparing.as_ref().map(|p| p.ticket) != Some(ticket) {
            tracing::info!("preparation of {} cancelled", label.name());
            return;
        }
        cur.preparing = None;
        match ready {
            Err(message) => {
                tracing::error!("cannot prepare {}: {message}", label.name());
                cur.last = Some(json!({
                    "song": label.song,
                    "outcome": "not-prepared",
                    "error": message,
                }));
                drop(cur);
                self.event("fault", Some(label), 0.0, Some(message));
            }
            Ok(ready) => {
                tracing::info!(
                    "{}: {:.1} s of dance",
                    label.name(),
                    ready.frames.duration_s()
                );
                // `while_playing = "replace"`: the running dance ramps to rest first.
                if let Some((_, h)) = &cur.running {
                    h.stop();
                }
                cur.queued = Some(Pending {
                    ticket,
                    ready: Arc::new(ready),
                });
                drop(cur);
                if let Err(e) = self.send(Job::Play(ticket)) {
                    tracing::error!("{e}");
                }
            }
        }
    }
}

/// A prepared dance as the dance thread streams it: its trajectory checked against the robot's
/// limits, and its song decoded when the audio clock is wanted.
fn ready(
    d: crate::dance::Dance,
    spec: &DanceSpec,
    audio: bool,
    label: Label,
) -> Result<Ready, String> {
    let frames = checked(d.trajectory)?;
    let pcm = song_pcm(d.pcm, spec, audio);
    Ok(Ready { label, frames, pcm })
}

/// A prepared trajectory, checked against the robot's limits before it may be streamed.
fn checked(trajectory: Option<Arc<Trajectory>>) -> Result<Arc<Trajectory>, String> {
    match trajectory {
        Some(t) => t.check().map(|()| t).map_err(|e| e.to_string()),
        None => Err("no trajectory for the robot".into()),
    }
}

/// The song's samples for the audio clock (the ones decoded while preparing, or decoded now when
/// the dance came from the cache); `None` when the clock is not the audio one.
fn song_pcm(
    pcm: Option<crate::audio::Pcm>,
    spec: &DanceSpec,
    audio: bool,
) -> Option<Arc<crate::audio::Pcm>> {
    if !audio {
        return None;
    }
    match (pcm, &spec.song) {
        (Some(pcm), _) => Some(Arc::new(pcm)),
        (None, Some(song)) => main_job::decode(song).ok().map(Arc::new),
        (None, None) => None,
    }
}

impl Daemon for State {
    fn handle(&self, command: &Command) -> Result<Value, CtlError> {
        match command {
            Command::Play { routine } => {
                let Some(p) = self.routines.iter().find(|p| &p.routine.name == routine) else {
                    let names: Vec<&str> = self
                        .routines
                        .iter()
                        .map(|p| p.routine.name.as_str())
                        .collect();
                    return Err(CtlError::new(
                        ErrorCode::UnknownRoutine,
                        format!("no routine `{routine}` (configured: {})", names.join(", ")),
                    ));
                };
                let frames = match &p.frames {
                    Ok(f) => f.clone(),
                    Err(e) => {
                        return Err(CtlError::new(
                            ErrorCode::Unavailable,
                            format!("routine `{routine}` could not be planned: {e}"),
                        ))
                    }
                };
                self.start(Arc::new(Ready {
                    label: Label::of(Some(routine), &p.routine.spec),
                    frames,
                    pcm: p.pcm.clone(),
                }))
            }
            Command::PlaySpec { spec } => self.play_spec(spec),
            Command::Stop => {
                let mut cur = self.lock();
                let cancelled = cur.cancel();
                match &cur.running {
                    Some((label, h)) => {
                        h.stop();
                        Ok(body(&StateReply {
                            state: Wire::Stopping,
                            routine: label.routine.clone(),
                            song: label.song.clone(),
                            cancelled,
                            ..StateReply::default()
                        }))
                    }
                    None => Ok(body(&StateReply {
                        state: cur.idle_state,
                        cancelled,
                        ..StateReply::default()
                    })),
                }
            }
            Command::Estop => {
                let mut cur = self.lock();
                let cancelled = cur.cancel();
                match &cur.running {
                    Some((label, h)) => {
                        h.estop();
                        Ok(body(&StateReply {
                            state: Wire::Estopped,
                            routine: label.routine.clone(),
                            song: label.song.clone(),
                            cancelled,
                            ..StateReply::default()
                        }))
                    }
                    None => {
                        cur.idle_state = Wire::Estopped;
                        drop(cur);
                        self.send(Job::IdleEstop)?;
                        Ok(body(&StateReply {
                            state: Wire::Estopped,
                            cancelled,
                            ..StateReply::default()
                        }))
                    }
                }
            }
            Command::Status => {
                let cur = self.lock();
                let mut v = StatusReply {
                    state: cur.idle_state,
                    last: cur.last.clone(),
                    ..StatusReply::default()
                };
                if let Some((label, h)) = &cur.running {
                    let st = h.status();
                    v = StatusReply {
                        routine: label.routine.clone(),
                        song: label.song.clone(),
                        ..main_job::status_reply(&st)
                    };
                    v.last = cur.last.clone();
                } else if let Some(p) = &cur.preparing {
                    v.state = Wire::Preparing;
                    v.song = p.label.song.clone();
                } else if let Some(p) = &cur.queued {
                    v.state = Wire::Starting;
                    v.routine = p.ready.label.routine.clone();
                    v.song = p.ready.label.song.clone();
                }
                Ok(body(&v))
            }
            Command::List => {
                let cur = self.lock();
                let dancing = cur.running.as_ref().and_then(|(l, _)| l.routine.as_deref());
                let routines: Vec<RoutineInfo> = self
                    .routines
                    .iter()
                    .map(|p| {
                        let state = match &p.frames {
                            Err(e) => format!("error: {e}"),
                            Ok(_) if dancing == Some(p.routine.name.as_str()) => "dancing".into(),
                            Ok(_) => "ready".into(),
                        };
                        RoutineInfo {
                            name: p.routine.name.clone(),
                            song: Label::of(None, &p.routine.spec).song,
                            algorithm: p.routine.spec.algorithm.name().into(),
                            seed: p.routine.spec.seed,
                            duration_s: p.frames.as_ref().map(|f| f.duration_s()).ok(),
                            state,
                        }
                    })
                    .collect();
                Ok(body(&ListReply { routines }))
            }
            Command::Subscribe => Ok(json!({})),
        }
    }

    fn events(&self) -> broadcast::Receiver<Event> {
        self.events.subscribe()
    }
}

/// Runs `danced serve` until SIGINT or SIGTERM.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg =
        Config::load(&args.config).with_context(|| format!("config {}", args.config.display()))?;
    let robot_path = args.robot.clone().unwrap_or_else(|| cfg.robot.clone());
    let mut robot = crate::robot::load(&robot_path)
        .with_context(|| format!("robot {}", robot_path.display()))?;
    let ports: Vec<String> = if args.port.is_empty() {
        cfg.port.iter().cloned().collect()
    } else {
        args.port.clone()
    };
    main_job::apply_ports(&mut robot, &ports)?;
    let routines = cfg.routines()?;
    if routines.is_empty() {
        tracing::warn!(
            "no routines in {}: nothing can be played",
            cfg.routines_dir.display()
        );
    }

    // Pre-plan every routine (cached by content: a restart is quick).
    let cache = args
        .cache_dir
        .clone()
        .or_else(crate::cache::Cache::default_dir)
        .map(crate::cache::Cache::at);
    let progress = main_job::spinner();
    let mut prepared = Vec::with_capacity(routines.len());
    for r in routines {
        progress.set_message(format!("planning routine `{}`", r.name));
        let spec = crate::dance::DanceSpec {
            robot: Some(robot_path.clone()),
            ..r.spec.clone()
        };
        let res = crate::dance::prepare(&spec, cache.as_ref());
        let (frames, pcm) = match res {
            Ok(d) => {
                let frames = checked(d.trajectory);
                if let Ok(f) = &frames {
                    tracing::info!(
                        "routine `{}`: {:.1} s of dance{}",
                        r.name,
                        f.duration_s(),
                        if d.from_cache { " (cached)" } else { "" }
                    );
                }
                (
                    frames,
                    song_pcm(d.pcm, &spec, args.clock == ClockKind::Audio),
                )
            }
            Err(e) => {
                tracing::error!("routine `{}` ({}): {e:#}", r.name, r.file.display());
                (Err(format!("{e:#}")), None)
            }
        };
        prepared.push(Prepared {
            routine: r,
            frames,
            pcm,
        });
    }
    progress.finish_and_clear();

    let buses = main_job::open_buses(&robot, args.dry_run, false)?;
    let socket_path = args
        .socket
        .clone()
        .or_else(|| cfg.socket.clone())
        .unwrap_or_else(server::default_socket_path);
    let listener = server::bind(&socket_path, cfg.socket_group.as_deref())?;

    let (tx, rx) = mpsc::channel();
    let (events, _) = broadcast::channel(64);
    let preparer = Preparer {
        config: cfg.clone(),
        robot: robot_path.clone(),
        cache: cache.clone(),
        audio: args.clock == ClockKind::Audio,
    };
    let state = Arc::new_cyclic(|me| State {
        routines: prepared,
        preparer: Some(preparer),
        current: Mutex::new(Current {
            idle_state: Wire::Starting,
            ..Current::default()
        }),
        jobs: Mutex::new(tx),
        events,
        while_playing: cfg.while_playing,
        me: me.clone(),
    });
    let sched_cfg = scheduler::Config {
        read_every: ((robot.tick_hz / 10.0).round() as u32).max(1),
        torque_off_at_end: robot.torque_off_at_end || cfg.idle == Idle::TorqueOff,
        estop: args.estop,
        ..scheduler::Config::default()
    };
    let runner = {
        let (state, robot, clock) = (state.clone(), robot.clone(), args.clock);
        let idle = cfg.idle;
        std::thread::Builder::new()
            .name("danced-rt".into())
            .spawn(move || runner(state, robot, buses, rx, sched_cfg, clock, idle))?
    };
    tracing::info!("listening on {}", socket_path.display());

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let result: anyhow::Result<()> = rt.block_on(async {
        let listener = tokio::net::UnixListener::from_std(listener)?;
        let (stop_tx, stop_rx) = watch::channel(false);
        let serving = tokio::spawn(server::serve(listener, state.clone(), stop_rx));
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        tokio::select! {
            _ = tokio::signal::ctrl_c() => tracing::info!("interrupted: stopping"),
            _ = term.recv() => tracing::info!("terminated: stopping"),
        }
        let _ = stop_tx.send(true);
        let _ = serving.await;
        Ok(())
    });
    // Stop the dance (ramp to rest), then the runner.
    {
        let mut cur = state.lock();
        cur.cancel();
        if let Some((_, h)) = &cur.running {
            h.stop();
        }
    }
    let _ = state.send(Job::Shutdown);
    let _ = runner.join();
    let _ = std::fs::remove_file(&socket_path);
    result
}

/// The dance thread: owns the buses, brings the robot to rest, then runs one dance per `play`.
fn runner(
    state: Arc<State>,
    robot: Robot,
    mut buses: Vec<AnyBus>,
    jobs: mpsc::Receiver<Job>,
    cfg: scheduler::Config,
    clock: ClockKind,
    idle: Idle,
) {
    scheduler::realtime_priority();
    // To rest: a dance of one frame, the rest pose, ramped into from wherever the robot is.
    let rest = robot.rest_pose();
    let rest_cfg = scheduler::Config {
        torque_off_at_end: idle == Idle::TorqueOff,
        ..cfg.clone()
    };
    match Trajectory::from_angles(robot.tick_hz, rest.len(), rest.clone()) {
        Ok(frames) => {
            let (report, b) = run_one(
                &state,
                &robot,
                Arc::new(frames),
                buses,
                Box::new(WallClock::new()),
                rest_cfg,
                None,
            );
            buses = b;
            if let Some((report, _)) = report {
                tracing::info!("at rest ({})", outcome_name(&report.outcome));
            }
        }
        Err(e) => tracing::error!("cannot build the rest pose: {e}"),
    }
    state.lock().idle_state = Wire::Idle;
    while let Ok(job) = jobs.recv() {
        match job {
            Job::Shutdown => break,
            Job::IdleEstop => {
                if cfg.estop == EStopAction::TorqueOff {
                    torque_off(&robot, &mut buses);
                }
            }
            Job::Play(ticket) => {
                let mut next = Some(ticket);
                while let Some(ticket) = next.take() {
                    let ready = {
                        let mut cur = state.lock();
                        match cur.queued.take_if(|p| p.ticket == ticket) {
                            Some(p) => p.ready,
                            // cancelled by a stop or an e-stop before it started
                            None => break,
                        }
                    };
                    let music: Box<dyn MusicClock> = match (clock, &ready.pcm) {
                        (ClockKind::Audio, Some(pcm)) => {
                            match AudioClock::open(pcm, &AudioOptions::default()) {
                                Ok(c) => Box::new(c),
                                Err(e) => {
                                    tracing::warn!("no usable sound output ({e}): following the wall clock, without sound");
                                    Box::new(WallClock::new())
                                }
                            }
                        }
                        _ => Box::new(WallClock::new()),
                    };
                    let label = &ready.label;
                    let (report, b) = run_one(
                        &state,
                        &robot,
                        ready.frames.clone(),
                        buses,
                        music,
                        cfg.clone(),
                        Some(label),
                    );
                    buses = b;
                    let mut cur = state.lock();
                    if let Some((report, music_s)) = report {
                        let (ev, idle_state, msg) = match &report.outcome {
                            Outcome::Finished => ("finished", Wire::Idle, None),
                            Outcome::Stopped => ("stopped", Wire::Idle, None),
                            Outcome::EStopped { .. } => ("estop", Wire::Estopped, None),
                            Outcome::Faulted { error, .. } => {
                                ("fault", Wire::Faulted, Some(error.to_string()))
                            }
                            #[allow(unreachable_patterns)]
                            _ => ("stopped", Wire::Idle, None),
                        };
                        cur.idle_state = idle_state;
                        cur.last = serde_json::to_value(&report).ok().map(|mut v| {
                            v["routine"] = json!(label.routine);
                            v["song"] = json!(label.song);
                            v
                        });
                        state.event(ev, Some(label), music_s, msg);
                    } else {
                        cur.idle_state = Wire::Faulted;
                        state.event(
                            "fault",
                            Some(label),
                            0.0,
                            Some("the dance could not start".into()),
                        );
                    }
                    // A `play` that came in while this one ramped out (replace mode).
                    next = cur.queued.as_ref().map(|p| p.ticket);
                }
            }
        }
    }
    // Shutting down: at rest already (every dance ends there); torque off if idle says so.
    if idle == Idle::TorqueOff {
        torque_off(&robot, &mut buses);
    }
}

/// Runs one dance on this thread; gives the buses back whatever happens (a dance that cannot
/// start leaves them to the next one).
fn run_one(
    state: &State,
    robot: &Robot,
    frames: Arc<Trajectory>,
    buses: Vec<AnyBus>,
    clock: Box<dyn MusicClock>,
    cfg: scheduler::Config,
    label: Option<&Label>,
) -> (Option<(scheduler::Report, f64)>, Vec<AnyBus>) {
    let mut sched = match Scheduler::new(robot, frames, buses, clock, cfg) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("cannot start the dance: {e}");
            return (None, e.buses);
        }
    };
    if let Some(label) = label {
        let mut cur = state.lock();
        cur.running = Some((label.clone(), sched.handle()));
        drop(cur);
        state.event("started", Some(label), 0.0, None);
    }
    let report = sched.run();
    let music_s = sched.handle().status().music_s;
    state.lock().running = None;
    let (_, buses) = sched.into_parts();
    (Some((report, music_s)), buses)
}

fn torque_off(robot: &Robot, buses: &mut [AnyBus]) {
    use crate::bus::ServoBus;
    for (b, bus) in buses.iter_mut().enumerate() {
        let ids = robot.bus_ids(b);
        if let Err(e) = bus.set_torque(&ids, false) {
            tracing::warn!("torque off on bus `{}`: {e}", robot.buses[b].name);
        }
    }
}

fn outcome_name(o: &Outcome) -> &'static str {
    match o {
        Outcome::Finished => "finished",
        Outcome::Stopped => "stopped",
        Outcome::EStopped { .. } => "e-stopped",
        Outcome::Faulted { .. } => "faulted",
        #[allow(unreachable_patterns)]
        _ => "ended",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dance_that_cannot_start_leaves_the_buses_to_the_next() {
        let robot =
            crate::robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/humanoid.toml"))
                .unwrap();
        let buses = main_job::open_buses(&robot, true, false).unwrap();
        let (tx, _rx) = mpsc::channel();
        let state = State {
            routines: Vec::new(),
            preparer: None,
            current: Mutex::new(Current::default()),
            jobs: Mutex::new(tx),
            events: broadcast::channel(4).0,
            while_playing: WhilePlaying::Refuse,
            me: Weak::new(),
        };
        let cfg = scheduler::Config {
            cpu_latency_qos: false,
            ramp_in_s: 0.0,
            ramp_out_s: 0.0,
            ..scheduler::Config::default()
        };
        let n = robot.joints.len();
        // A trajectory for another robot (one joint short): the scheduler refuses it.
        let wrong =
            Arc::new(Trajectory::from_angles(robot.tick_hz, n - 1, vec![0.0; n - 1]).unwrap());
        let (report, buses) = run_one(
            &state,
            &robot,
            wrong,
            buses,
            Box::new(WallClock::new()),
            cfg.clone(),
            None,
        );
        assert!(report.is_none());
        assert_eq!(buses.len(), robot.buses.len(), "the buses came back");
        let rest = Arc::new(Trajectory::from_angles(robot.tick_hz, n, robot.rest_pose()).unwrap());
        let (report, buses) = run_one(
            &state,
            &robot,
            rest,
            buses,
            Box::new(WallClock::new()),
            cfg,
            None,
        );
        let (report, _) = report.expect("the next dance starts on the same buses");
        assert_eq!(report.outcome, Outcome::Finished);
        assert!(report.stats.frames_sent > 0);
        assert_eq!(buses.len(), robot.buses.len());
    }
}
