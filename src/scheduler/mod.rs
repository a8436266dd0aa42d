//! The real-time tick loop: the music clock drives the servos.
//!
//! Each tick: wait for the tick's deadline on the [`MusicClock`], read the music position `t`,
//! take the pose at `t + latency` (the robot's servo lag and audio latency), and send one sync
//! write per bus; every `read_every` ticks, sync-read present positions for the tracking error
//! and to catch silent servos. Before the music: a ramp from the present pose to the first pose
//! (at least a second, longer if the joints' speed limits need it). After it, or on a stop: a
//! ramp to rest, then torque off if configured. An e-stop holds or cuts torque at the next tick.
//! A recoverable bus error leaves that servo out of the next write and is counted; a run of
//! them, or an unrecoverable error, stops the run holding where it is.
//!
//! The scheduler is generic over its clock and its buses and reads time only through the clock.
//! Nothing in the loop allocates: every buffer is sized before the first tick.

mod handle;
mod stats;

pub use handle::{Phase, SchedulerHandle, Status};
pub use stats::{JointTracking, Stats};

use crate::bus::{BusError, ServoBus};
use crate::clock::MusicClock;
use crate::retarget::{Trajectory, TrajectoryError};
use crate::robot::Robot;
use handle::{CMD_ESTOP, CMD_STOP};
use serde::Serialize;
use stats::Histogram;
use std::ops::ControlFlow;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use thiserror::Error;

/// How long a tick waits, after its goal writes, for the replies of a pending read.
const READ_POLL: std::time::Duration = std::time::Duration::from_micros(200);

/// Why a scheduler cannot be built.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SchedError {
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    #[error("the trajectory has {got} joints, the robot `{robot}` has {want}")]
    JointCount {
        robot: String,
        want: usize,
        got: usize,
    },
    #[error("robot `{robot}` has {want} buses, {got} were given")]
    BusCount {
        robot: String,
        want: usize,
        got: usize,
    },
    #[error("robot `{robot}`: joint `{joint}` names bus {bus}, which does not exist")]
    NoSuchBus {
        robot: String,
        joint: String,
        bus: usize,
    },
    #[error("{field} is {value}, expected {expected}")]
    BadSetting {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
}

/// A scheduler that could not be built, with the buses and the clock it was given, so that the
/// caller (a daemon between dances) keeps them for the next dance.
pub struct StartError<C, B> {
    pub error: SchedError,
    pub buses: Vec<B>,
    pub clock: C,
}

impl<C, B> std::fmt::Debug for StartError<C, B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StartError")
            .field("error", &self.error)
            .field("buses", &self.buses.len())
            .finish_non_exhaustive()
    }
}

impl<C, B> std::fmt::Display for StartError<C, B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

/// What an e-stop does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EStopAction {
    /// Send nothing more: every servo holds its last goal, torque on.
    Hold,
    /// Torque off on every bus.
    TorqueOff,
}

/// How a run behaves (the rate and latency come from the robot).
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Least ramp from the present pose to the first pose, seconds (never under 1 s).
    pub ramp_in_s: f64,
    /// Least ramp to rest at the end or on a stop, seconds.
    pub ramp_out_s: f64,
    /// Read present positions every this many ticks (1 in lockstep: write, then read, each tick).
    pub read_every: u32,
    /// Torque off once at rest.
    pub torque_off_at_end: bool,
    pub estop: EStopAction,
    /// Consecutive failed ticks of one servo that stop the run.
    pub max_fault_run: u32,
    /// A goal may move a joint at most this many times its speed limit over the elapsed time
    /// (a guard against clock jumps; the trajectory itself is within the limits).
    pub speed_guard: f64,
    /// While the dance runs, ask the kernel to keep the CPUs out of idle states that are slow to
    /// leave (PM QoS: 0 µs written to `/dev/cpu_dma_latency`, as real-time tools such as
    /// cyclictest do). Costs power while dancing; without it a tick can wake milliseconds late
    /// (on the development VM: 5–60 ms, a few times a minute). Best effort.
    pub cpu_latency_qos: bool,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            ramp_in_s: 1.5,
            ramp_out_s: 1.5,
            read_every: 10,
            torque_off_at_end: false,
            estop: EStopAction::Hold,
            max_fault_run: 5,
            speed_guard: 1.5,
            cpu_latency_qos: true,
        }
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Outcome {
    /// The song ended; the robot ramped to rest.
    Finished,
    /// Stopped on request (handle or signal); the robot ramped to rest.
    Stopped,
    /// E-stopped: held, or torque off.
    EStopped { action: EStopAction },
    /// A fault stopped the run, holding.
    Faulted {
        /// The joint whose servo failed, if one did (else the bus as a whole).
        joint: Option<String>,
        bus: usize,
        #[serde(serialize_with = "ser_display")]
        error: BusError,
    },
}

fn ser_display<S: serde::Serializer>(e: &BusError, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(e)
}

/// The end of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    #[serde(flatten)]
    pub outcome: Outcome,
    /// The ramp-in actually used, seconds.
    pub ramp_in_s: f64,
    pub stats: Stats,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    RampIn,
    Dance,
    /// Ramp from `from` (a pose buffer) to rest, starting at pose time `start` for `dur` s.
    RampOut {
        start: f64,
        dur: f64,
    },
}

/// Where a run is: the tick grid and the phase of the dance.
#[derive(Clone, Copy, Debug)]
struct Tick {
    /// Music time of tick 0 (the ramp in's start, less the latency).
    t0: f64,
    /// Pose time of the ramp in's start (minus its length).
    p0: f64,
    ramp_in: f64,
    /// Seconds per tick.
    dt: f64,
    /// Ticks since the start (skipped ones counted).
    k: u64,
    mode: Mode,
    /// Music time of the last tick.
    last_t: f64,
    first: bool,
}

/// The tick loop over clock `C` and buses `B`.
pub struct Scheduler<C: MusicClock, B: ServoBus> {
    robot: Robot,
    frames: Arc<Trajectory>,
    buses: Vec<B>,
    clock: C,
    cfg: Config,
    handle: SchedulerHandle,
    // Joints of each bus and their ids, in robot order.
    bus_joints: Vec<Vec<usize>>,
    bus_ids: Vec<Vec<u8>>,
    // Buffers, sized once.
    goals: Vec<(u8, i32)>,
    reads: Vec<Result<i32, BusError>>,
    /// Buses with a read of present positions on the way (see `read_bus`).
    reading: Vec<bool>,
    /// The goals of the tick each pending read was asked at, to measure tracking against.
    read_goal: Vec<f64>,
    pose: Vec<f64>,
    last_goal: Vec<f64>,
    ramp_from: Vec<f64>,
    first: Vec<f64>,
    rest: Vec<f64>,
    skip: Vec<bool>,
    fault_run: Vec<u32>,
    track_sum2: Vec<f64>,
    track_max: Vec<f64>,
    track_n: Vec<u64>,
    hist: Histogram,
    stats: Stats,
}

impl<C: MusicClock, B: ServoBus> Scheduler<C, B> {
    /// A scheduler for `robot` (joint `j` of the robot is column `j` of `frames`), one bus per
    /// entry of `robot.buses`, in that order.
    ///
    /// The trajectory is shared, not copied: a daemon hands the same `Arc` to every dance of a
    /// routine. On an error the buses and the clock come back in the [`StartError`].
    pub fn new(
        robot: &Robot,
        frames: impl Into<Arc<Trajectory>>,
        buses: Vec<B>,
        clock: C,
        cfg: Config,
    ) -> Result<Self, StartError<C, B>> {
        let frames = frames.into();
        match Self::check(robot, &frames, buses.len(), &cfg) {
            Ok(()) => Ok(Self::build(robot, frames, buses, clock, cfg)),
            Err(error) => Err(StartError {
                error,
                buses,
                clock,
            }),
        }
    }

    /// What [`Scheduler::new`] refuses: a trajectory or buses that do not fit the robot, settings
    /// out of range.
    fn check(
        robot: &Robot,
        frames: &Trajectory,
        buses: usize,
        cfg: &Config,
    ) -> Result<(), SchedError> {
        frames.check()?;
        let n = robot.joints.len();
        if frames.joints() != n {
            return Err(SchedError::JointCount {
                robot: robot.name.clone(),
                want: n,
                got: frames.joints(),
            });
        }
        if buses != robot.buses.len() {
            return Err(SchedError::BusCount {
                robot: robot.name.clone(),
                want: robot.buses.len(),
                got: buses,
            });
        }
        if !(robot.tick_hz.is_finite() && robot.tick_hz > 0.0 && robot.tick_hz <= 10_000.0) {
            return Err(SchedError::BadSetting {
                field: "tick_hz",
                value: robot.tick_hz,
                expected: "a rate in (0, 10000] Hz",
            });
        }
        if !(robot.latency_s.is_finite() && robot.latency_s.abs() < 1.0) {
            return Err(SchedError::BadSetting {
                field: "latency_s",
                value: robot.latency_s,
                expected: "under a second either way",
            });
        }
        for (field, v) in [
            ("ramp_in_s", cfg.ramp_in_s),
            ("ramp_out_s", cfg.ramp_out_s),
            ("speed_guard", cfg.speed_guard),
        ] {
            if !(v.is_finite() && (0.0..600.0).contains(&v)) {
                return Err(SchedError::BadSetting {
                    field,
                    value: v,
                    expected: "a number of seconds in [0, 600)",
                });
            }
        }
        if cfg.read_every == 0 {
            return Err(SchedError::BadSetting {
                field: "read_every",
                value: 0.0,
                expected: "at least 1 tick",
            });
        }
        if let Some(joint) = robot.joints.iter().find(|j| j.bus >= buses) {
            return Err(SchedError::NoSuchBus {
                robot: robot.name.clone(),
                joint: joint.name.clone(),
                bus: joint.bus,
            });
        }
        Ok(())
    }

    /// The scheduler, its buffers sized once, for a checked robot, trajectory and buses.
    fn build(robot: &Robot, frames: Arc<Trajectory>, buses: Vec<B>, clock: C, cfg: Config) -> Self {
        let n = robot.joints.len();
        let mut bus_joints = vec![Vec::new(); buses.len()];
        let mut bus_ids = vec![Vec::new(); buses.len()];
        for (j, joint) in robot.joints.iter().enumerate() {
            bus_joints[joint.bus].push(j);
            bus_ids[joint.bus].push(joint.id);
        }
        let widest = bus_ids.iter().map(Vec::len).max().unwrap_or(0);
        let handle = SchedulerHandle::new();
        handle
            .shared
            .duration_s
            .store(frames.duration_s().to_bits(), Ordering::Relaxed);
        let rest = robot
            .joints
            .iter()
            .map(|j| j.rest_rad.clamp(j.min_rad, j.max_rad))
            .collect();
        let n_buses = buses.len();
        Scheduler {
            frames,
            buses,
            clock,
            cfg,
            handle,
            bus_joints,
            bus_ids,
            goals: Vec::with_capacity(widest),
            reads: (0..widest).map(|_| Ok(0)).collect(),
            reading: vec![false; n_buses],
            read_goal: vec![0.0; robot.joints.len()],
            pose: vec![0.0; n],
            last_goal: vec![0.0; n],
            ramp_from: vec![0.0; n],
            first: vec![0.0; n],
            rest,
            skip: vec![false; n],
            fault_run: vec![0; n],
            track_sum2: vec![0.0; n],
            track_max: vec![0.0; n],
            track_n: vec![0; n],
            hist: Histogram::new(),
            stats: Stats::default(),
            robot: robot.clone(),
        }
    }

    /// The handle that stops, e-stops and watches this scheduler (from any thread).
    pub fn handle(&self) -> SchedulerHandle {
        self.handle.clone()
    }

    /// The clock and the buses back.
    pub fn into_parts(self) -> (C, Vec<B>) {
        (self.clock, self.buses)
    }

    pub fn buses(&self) -> &[B] {
        &self.buses
    }
    pub fn buses_mut(&mut self) -> &mut [B] {
        &mut self.buses
    }
    pub fn clock_mut(&mut self) -> &mut C {
        &mut self.clock
    }

    /// Runs the dance to its end (or stop, e-stop, fault) on this thread: the servos' start, the
    /// ramp in's length, then one [`Scheduler::tick`] after another.
    pub fn run(&mut self) -> Report {
        self.handle.shared.set_phase(Phase::Starting);
        let qos = self.cfg.cpu_latency_qos.then(CpuLatencyQos::hold);
        self.stats.cpu_latency_qos = qos.as_ref().is_some_and(CpuLatencyQos::held);
        if let Err(outcome) = self.start_servos() {
            return self.finish(outcome, 0.0);
        }
        let ramp_in = self.ramp_in_length();
        let hz = self.robot.tick_hz;
        let p0 = -ramp_in;
        let t0 = p0 - self.robot.latency_s;
        let mut tick = Tick {
            t0,
            p0,
            ramp_in,
            dt: 1.0 / hz,
            k: 0,
            mode: Mode::RampIn,
            last_t: t0 - 1.0 / hz,
            first: true,
        };
        self.clock.start(t0);
        self.handle.shared.set_phase(Phase::RampIn);
        let outcome = loop {
            if let ControlFlow::Break(o) = self.tick(&mut tick) {
                break o;
            }
        };
        let report = self.finish(outcome, ramp_in);
        drop(qos);
        report
    }

    /// The present pose (into `ramp_from`), then torque on, on every bus.
    fn start_servos(&mut self) -> Result<(), Outcome> {
        self.read_present_pose()?;
        for b in 0..self.buses.len() {
            if let Err(e) = torque(&mut self.buses[b], &self.bus_ids[b], true) {
                self.stats.bus_errors += 1;
                return Err(Outcome::Faulted {
                    joint: None,
                    bus: b,
                    error: e,
                });
            }
        }
        Ok(())
    }

    /// The ramp in from the present pose to the first frame: at least a second, slow enough for
    /// every joint's speed limit (a cosine ramp peaks at π/2 times its mean speed), and a whole
    /// number of ticks, so that the dance's frames fall on ticks. Sets `first` and `last_goal`.
    fn ramp_in_length(&mut self) -> f64 {
        let mut ramp_in = self.cfg.ramp_in_s.max(1.0);
        for (j, joint) in self.robot.joints.iter().enumerate() {
            let target = self.frames.frame(0)[j].clamp(joint.min_rad, joint.max_rad);
            self.first[j] = target;
            self.last_goal[j] = self.ramp_from[j];
            if joint.max_speed_rad_s > 0.0 {
                ramp_in = ramp_in.max(
                    std::f64::consts::FRAC_PI_2 * (target - self.ramp_from[j]).abs()
                        / joint.max_speed_rad_s,
                );
            }
        }
        let hz = self.robot.tick_hz;
        (ramp_in * hz - 1e-9).ceil() / hz
    }

    /// One tick: wait for its deadline, take the pose at the look-ahead time, keep it within the
    /// limits, write it (and read, on reading ticks), publish the status, then the next deadline.
    fn tick(&mut self, tick: &mut Tick) -> ControlFlow<Outcome> {
        let shared = self.handle.shared.clone();
        if shared.command.load(Ordering::Acquire) >= CMD_ESTOP {
            return ControlFlow::Break(self.estop());
        }
        let deadline = tick.t0 + tick.k as f64 * tick.dt;
        let t = self.wait_for(deadline);
        let cmd = shared.command.load(Ordering::Acquire);
        if cmd >= CMD_ESTOP {
            return ControlFlow::Break(self.estop());
        }
        self.record_timing(t, deadline, tick);
        let p = self.look_ahead(t);
        // A stop ramps to rest from wherever the robot is now.
        if cmd >= CMD_STOP && !matches!(tick.mode, Mode::RampOut { .. }) {
            tick.mode = self.enter_ramp_out(p);
            shared.set_phase(Phase::RampOut);
        }
        let done = self.pose_for(p, tick);
        self.guard_goals(t, tick);
        let fault = self
            .write_step()
            .and_then(|()| self.read_step(tick.k))
            .err();
        self.clock.cycle_done();
        self.publish_tick(t);
        if let Some(o) = fault {
            return ControlFlow::Break(o);
        }
        if done {
            return ControlFlow::Break(self.end_at_rest());
        }
        self.next_deadline(tick);
        ControlFlow::Continue(())
    }

    /// Waits for the tick's deadline on the clock and returns the music position. A clock may
    /// return before the deadline (an audio device that has not begun to play): wait again, so
    /// that an e-stop or a stop is seen within a wait; after 100 waits the tick goes anyway, at the
    /// position the clock has.
    fn wait_for(&mut self, deadline: f64) -> f64 {
        let mut waits = 0;
        loop {
            self.clock.wait_until(deadline);
            let t = self.clock.now();
            waits += 1;
            if t >= deadline
                || waits == 100
                || self.handle.shared.command.load(Ordering::Acquire) >= CMD_STOP
            {
                return t;
            }
        }
    }

    /// Jitter and late ticks: how late the tick at music time `t` started after its deadline.
    fn record_timing(&mut self, t: f64, deadline: f64, tick: &mut Tick) {
        let lateness = t - deadline;
        // Jitter is how late a tick starts; one that starts before its deadline did not wait for
        // the clock (it stood still), and is not a scheduling delay.
        if lateness >= 0.0 {
            self.hist.record(lateness);
        }
        if lateness > 0.5 * tick.dt {
            self.stats.late_ticks += 1;
            self.handle
                .shared
                .late_ticks
                .store(self.stats.late_ticks, Ordering::Relaxed);
        }
        if tick.first {
            self.stats.first_s = t;
            tick.first = false;
        }
    }

    /// The pose time the tick at music time `t` sends: the robot's latency (servo lag and audio
    /// latency) ahead of the music.
    fn look_ahead(&self, t: f64) -> f64 {
        t + self.robot.latency_s
    }

    /// The pose at pose time `p` into `pose`, moving on from the ramp in to the dance and from the
    /// dance to the ramp out as `p` passes them. True once the ramp out has reached rest.
    fn pose_for(&mut self, p: f64, tick: &mut Tick) -> bool {
        let n = self.robot.joints.len();
        let duration = self.frames.duration_s();
        loop {
            match tick.mode {
                Mode::RampIn => {
                    if p >= 0.0 {
                        tick.mode = Mode::Dance;
                        self.handle.shared.set_phase(Phase::Dancing);
                        continue;
                    }
                    let a = smooth((p - tick.p0) / tick.ramp_in);
                    for j in 0..n {
                        self.pose[j] = self.ramp_from[j] + (self.first[j] - self.ramp_from[j]) * a;
                    }
                    return false;
                }
                Mode::Dance => {
                    // The last frame is sent too when the tick's pose time passes the end by a
                    // rounding error only (music time plus look-ahead summed in floating point).
                    if p > duration + 1e-9 {
                        tick.mode = self.enter_ramp_out(duration.max(p - tick.dt));
                        self.handle.shared.set_phase(Phase::RampOut);
                        continue;
                    }
                    self.frames.pose_at(p, &mut self.pose);
                    return false;
                }
                Mode::RampOut { start, dur } => {
                    let x = if dur > 0.0 { (p - start) / dur } else { 1.0 };
                    let a = smooth(x);
                    for j in 0..n {
                        self.pose[j] = self.ramp_from[j] + (self.rest[j] - self.ramp_from[j]) * a;
                    }
                    return x >= 1.0;
                }
            }
        }
    }

    /// Safety on the pose about to be sent: every joint within its limits, and no faster than its
    /// speed limit times the guard over the time since the last tick (a guard against clock jumps).
    fn guard_goals(&mut self, t: f64, tick: &mut Tick) {
        let elapsed = (t - tick.last_t).max(tick.dt);
        for (j, joint) in self.robot.joints.iter().enumerate() {
            let mut g = self.pose[j].clamp(joint.min_rad, joint.max_rad);
            if joint.max_speed_rad_s > 0.0 && self.cfg.speed_guard > 0.0 {
                let step = joint.max_speed_rad_s * self.cfg.speed_guard * elapsed;
                g = g.clamp(self.last_goal[j] - step, self.last_goal[j] + step);
            }
            self.pose[j] = g;
        }
        tick.last_t = t;
    }

    /// One sync write of the pose per bus.
    fn write_step(&mut self) -> Result<(), Outcome> {
        for b in 0..self.buses.len() {
            self.write_bus(b)?;
        }
        Ok(())
    }

    /// On every `read_every`-th tick (`k` counts the ticks), one sync read of present positions
    /// per bus: the tracking error, and servos that fail.
    fn read_step(&mut self, k: u64) -> Result<(), Outcome> {
        // The replies of reads sent on earlier ticks, if they are in.
        for b in 0..self.buses.len() {
            self.collect_read(b, READ_POLL)?;
        }
        if k % self.cfg.read_every as u64 != 0 {
            return Ok(());
        }
        for b in 0..self.buses.len() {
            self.read_bus(b)?;
        }
        Ok(())
    }

    /// The tick's counters, for the report and for status requests.
    fn publish_tick(&mut self, t: f64) {
        let shared = &self.handle.shared;
        self.stats.ticks += 1;
        self.stats.last_s = t;
        shared.tick.store(self.stats.ticks, Ordering::Relaxed);
        shared.music_s.store(t.to_bits(), Ordering::Relaxed);
        shared
            .bus_errors
            .store(self.stats.bus_errors, Ordering::Relaxed);
        shared
            .frames_sent
            .store(self.stats.frames_sent, Ordering::Relaxed);
        if self.stats.ticks % (self.robot.tick_hz.ceil() as u64).max(1) == 0 {
            self.publish_jitter();
        }
    }

    /// At rest after the ramp out: torque off if configured; finished, or stopped on request.
    fn end_at_rest(&mut self) -> Outcome {
        let stopped = self.handle.shared.command.load(Ordering::Acquire) >= CMD_STOP;
        if self.cfg.torque_off_at_end {
            for b in 0..self.buses.len() {
                if let Err(e) = torque(&mut self.buses[b], &self.bus_ids[b], false) {
                    self.stats.bus_errors += 1;
                    tracing::warn!("torque off at the end failed on bus {b}: {e}");
                }
            }
        }
        if stopped {
            Outcome::Stopped
        } else {
            Outcome::Finished
        }
    }

    /// The next tick's deadline; if the clock ran more than a tick ahead, skip to the current one.
    fn next_deadline(&mut self, tick: &mut Tick) {
        let hz = self.robot.tick_hz;
        tick.k += 1;
        let now = self.clock.now();
        let behind = ((now - (tick.t0 + tick.k as f64 * tick.dt)) * hz + 1e-6).floor();
        if behind >= 1.0 {
            self.stats.skipped_ticks += behind as u64;
            tick.k += behind as u64;
        }
    }

    /// Moves to a ramp to rest from the last goals, starting at pose time `start`.
    fn enter_ramp_out(&mut self, start: f64) -> Mode {
        let mut dur = self.cfg.ramp_out_s;
        for (j, joint) in self.robot.joints.iter().enumerate() {
            self.ramp_from[j] = self.last_goal[j];
            if joint.max_speed_rad_s > 0.0 {
                dur = dur.max(
                    std::f64::consts::FRAC_PI_2 * (self.rest[j] - self.last_goal[j]).abs()
                        / joint.max_speed_rad_s,
                );
            }
        }
        Mode::RampOut { start, dur }
    }

    fn estop(&mut self) -> Outcome {
        let action = self.cfg.estop;
        if action == EStopAction::TorqueOff {
            for b in 0..self.buses.len() {
                if let Err(e) = torque(&mut self.buses[b], &self.bus_ids[b], false) {
                    self.stats.bus_errors += 1;
                    tracing::error!("e-stop: torque off failed on bus {b}: {e}");
                }
            }
        }
        Outcome::EStopped { action }
    }

    /// Reads every servo's present position into `ramp_from` (three tries per servo).
    fn read_present_pose(&mut self) -> Result<(), Outcome> {
        for b in 0..self.buses.len() {
            let m = self.bus_ids[b].len();
            if m == 0 {
                continue;
            }
            let mut got = vec![None; m];
            let mut last_err = None;
            for _try in 0..3 {
                let reads = &mut self.reads[..m];
                match self.buses[b].read_positions(&self.bus_ids[b], reads) {
                    Ok(()) => {}
                    Err(e) if e.is_recoverable() => {
                        self.stats.bus_errors += 1;
                        last_err = Some((None, e));
                        continue;
                    }
                    Err(e) => {
                        self.stats.bus_errors += 1;
                        return Err(Outcome::Faulted {
                            joint: None,
                            bus: b,
                            error: e,
                        });
                    }
                }
                self.stats.reads += 1;
                for (slot, r) in reads.iter().enumerate() {
                    match r {
                        Ok(ticks) => got[slot] = got[slot].or(Some(*ticks)),
                        Err(e) if got[slot].is_none() => {
                            self.stats.bus_errors += 1;
                            last_err = Some((Some(slot), e.clone()));
                        }
                        Err(_) => {}
                    }
                }
                if got.iter().all(Option::is_some) {
                    break;
                }
            }
            for (slot, &j) in self.bus_joints[b].iter().enumerate() {
                match got[slot] {
                    Some(ticks) => {
                        let joint = &self.robot.joints[j];
                        self.ramp_from[j] =
                            joint.from_ticks(ticks).clamp(joint.min_rad, joint.max_rad);
                    }
                    None => {
                        let error = match &last_err {
                            Some((Some(s), e)) if *s == slot => e.clone(),
                            Some((_, e)) => e.clone(),
                            None => BusError::Timeout {
                                id: self.robot.joints[j].id,
                                waited_ms: 0,
                            },
                        };
                        return Err(Outcome::Faulted {
                            joint: Some(self.robot.joints[j].name.clone()),
                            bus: b,
                            error,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Sends this tick's goals on bus `b` (leaving out servos that failed the tick before).
    fn write_bus(&mut self, b: usize) -> Result<(), Outcome> {
        self.goals.clear();
        for (slot, &j) in self.bus_joints[b].iter().enumerate() {
            if self.skip[j] {
                self.skip[j] = false;
                self.stats.skipped_goals += 1;
                continue;
            }
            let joint = &self.robot.joints[j];
            self.goals
                .push((self.bus_ids[b][slot], joint.to_ticks(self.pose[j])));
            self.last_goal[j] = self.pose[j];
        }
        if self.goals.is_empty() {
            return Ok(());
        }
        match self.buses[b].write_goals(&self.goals) {
            Ok(()) => {
                self.stats.frames_sent += 1;
                Ok(())
            }
            Err(e) => {
                self.stats.bus_errors += 1;
                let joint = self.joint_of(b, &e);
                if e.is_recoverable() {
                    if let Some(j) = joint {
                        return self.servo_failed(b, j, e);
                    }
                    return Ok(());
                }
                Err(Outcome::Faulted {
                    joint: joint.map(|j| self.robot.joints[j].name.clone()),
                    bus: b,
                    error: e,
                })
            }
        }
    }

    /// Reads present positions on bus `b`: tracking error, and servos that fail. Where the bus can
    /// (and reads are not every tick, as lockstep's write-then-read cycles need), the read is only
    /// sent here and its replies are collected by later ticks ([`Self::collect_read`]), so a USB
    /// adapter that holds replies for its latency timer never holds up a goal write.
    fn read_bus(&mut self, b: usize) -> Result<(), Outcome> {
        let m = self.bus_ids[b].len();
        if m == 0 || self.reading[b] {
            return Ok(());
        }
        for r in self.reads[..m].iter_mut() {
            *r = Ok(0);
        }
        for &j in &self.bus_joints[b] {
            self.read_goal[j] = self.last_goal[j];
        }
        let started = if self.cfg.read_every > 1 {
            self.buses[b].start_positions(&self.bus_ids[b])
        } else {
            Ok(false)
        };
        let r = match started {
            Ok(true) => {
                self.reading[b] = true;
                return Ok(());
            }
            Ok(false) => self.buses[b].read_positions(&self.bus_ids[b], &mut self.reads[..m]),
            Err(e) => Err(e),
        };
        self.absorb_read(b, r)
    }

    /// Takes the replies of bus `b`'s pending read if they are in (waiting at most `wait`).
    fn collect_read(&mut self, b: usize, wait: std::time::Duration) -> Result<(), Outcome> {
        if !self.reading[b] {
            return Ok(());
        }
        let m = self.bus_ids[b].len();
        match self.buses[b].poll_positions(&mut self.reads[..m], wait) {
            Ok(false) => Ok(()),
            Ok(true) => {
                self.reading[b] = false;
                self.absorb_read(b, Ok(()))
            }
            Err(e) => {
                self.reading[b] = false;
                self.absorb_read(b, Err(e))
            }
        }
    }

    /// Counts a finished read of bus `b` (its results in `reads`): tracking error, failures.
    fn absorb_read(&mut self, b: usize, result: Result<(), BusError>) -> Result<(), Outcome> {
        let m = self.bus_ids[b].len();
        match result {
            Ok(()) => self.stats.reads += 1,
            Err(e) => {
                self.stats.bus_errors += 1;
                if e.is_recoverable() {
                    return Ok(());
                }
                return Err(Outcome::Faulted {
                    joint: self
                        .joint_of(b, &e)
                        .map(|j| self.robot.joints[j].name.clone()),
                    bus: b,
                    error: e,
                });
            }
        }
        // Every servo failed at once: a hiccup of the bus (a late or lost reply), not of the servos.
        // Count it once and keep writing to all of them (an empty write would leave the bus without a
        // frame, and a lockstep simulator without its tick); a run of them still stops the run.
        let hiccup = m > 1
            && self.reads[..m]
                .iter()
                .all(|r| matches!(r, Err(e) if e.is_recoverable()));
        if hiccup {
            self.stats.bus_errors += 1;
            for slot in 0..m {
                let j = self.bus_joints[b][slot];
                let e = match &self.reads[slot] {
                    Err(e) => e.clone(),
                    Ok(_) => continue,
                };
                self.fault_run[j] += 1;
                if self.fault_run[j] >= self.cfg.max_fault_run {
                    return Err(Outcome::Faulted {
                        joint: None,
                        bus: b,
                        error: e,
                    });
                }
            }
            return Ok(());
        }
        for slot in 0..m {
            let j = self.bus_joints[b][slot];
            match &self.reads[slot] {
                Ok(ticks) => {
                    self.fault_run[j] = 0;
                    let err = (self.robot.joints[j].from_ticks(*ticks) - self.read_goal[j]).abs();
                    self.track_sum2[j] += err * err;
                    self.track_n[j] += 1;
                    if err > self.track_max[j] {
                        self.track_max[j] = err;
                    }
                }
                Err(e) => {
                    self.stats.bus_errors += 1;
                    let e = e.clone();
                    self.servo_failed(b, j, e)?;
                }
            }
        }
        Ok(())
    }

    /// A servo failed this tick: skip it next tick, and stop on a run of failures or a hardware error.
    fn servo_failed(&mut self, b: usize, j: usize, e: BusError) -> Result<(), Outcome> {
        self.fault_run[j] += 1;
        if !e.is_recoverable() || self.fault_run[j] >= self.cfg.max_fault_run {
            return Err(Outcome::Faulted {
                joint: Some(self.robot.joints[j].name.clone()),
                bus: b,
                error: e,
            });
        }
        self.skip[j] = true;
        Ok(())
    }

    /// The joint on bus `b` that an error names, if any.
    fn joint_of(&self, b: usize, e: &BusError) -> Option<usize> {
        let id = match e {
            BusError::Timeout { id, .. }
            | BusError::Corrupt { id, .. }
            | BusError::Hardware { id, .. } => *id,
            _ => return None,
        };
        self.bus_ids[b]
            .iter()
            .position(|&i| i == id)
            .map(|slot| self.bus_joints[b][slot])
    }

    /// Jitter so far, for status requests (a walk over the fixed histogram: no allocation).
    fn publish_jitter(&self) {
        let s = &self.handle.shared;
        s.jitter_p50_ms
            .store((self.hist.quantile(0.5) * 1e3).to_bits(), Ordering::Relaxed);
        s.jitter_p99_ms.store(
            (self.hist.quantile(0.99) * 1e3).to_bits(),
            Ordering::Relaxed,
        );
        s.jitter_max_ms
            .store((self.hist.max_s() * 1e3).to_bits(), Ordering::Relaxed);
    }

    fn finish(&mut self, outcome: Outcome, ramp_in_s: f64) -> Report {
        // The last reads' replies still on the way count too (up to their deadline).
        for b in 0..self.buses.len() {
            if self.reading[b] {
                let _ = self.collect_read(b, std::time::Duration::from_secs(1));
            }
        }
        let phase = match &outcome {
            Outcome::Finished | Outcome::Stopped => Phase::Done,
            Outcome::EStopped { .. } => Phase::EStopped,
            Outcome::Faulted { .. } => Phase::Faulted,
        };
        match &outcome {
            Outcome::Faulted { joint, bus, error } => {
                tracing::error!(
                    "stopped on a fault (holding): bus {bus}{}: {error}",
                    joint
                        .as_ref()
                        .map(|j| format!(", joint `{j}`"))
                        .unwrap_or_default()
                )
            }
            Outcome::EStopped { action } => tracing::warn!("e-stop: {action:?}"),
            _ => {}
        }
        let mut stats = self.stats.clone();
        stats.jitter_p50_ms = self.hist.quantile(0.5) * 1e3;
        stats.jitter_p99_ms = self.hist.quantile(0.99) * 1e3;
        stats.jitter_max_ms = self.hist.max_s() * 1e3;
        stats.tracking = self
            .robot
            .joints
            .iter()
            .enumerate()
            .map(|(j, joint)| JointTracking {
                joint: joint.name.clone(),
                samples: self.track_n[j],
                rms_rad: if self.track_n[j] > 0 {
                    (self.track_sum2[j] / self.track_n[j] as f64).sqrt()
                } else {
                    0.0
                },
                max_rad: self.track_max[j],
            })
            .collect();
        self.handle
            .shared
            .bus_errors
            .store(stats.bus_errors, Ordering::Relaxed);
        self.publish_jitter();
        self.handle.shared.set_phase(phase);
        Report {
            outcome,
            ramp_in_s,
            stats,
        }
    }
}

impl<C: MusicClock + 'static, B: ServoBus + 'static> Scheduler<C, B> {
    /// Runs the dance on a dedicated thread (real-time priority where the system allows it).
    /// The thread gives back the report and the scheduler (for its buses and clock).
    pub fn spawn(
        mut self,
    ) -> std::io::Result<(SchedulerHandle, std::thread::JoinHandle<(Report, Self)>)> {
        let handle = self.handle();
        let t = std::thread::Builder::new()
            .name("danced-rt".into())
            .spawn(move || {
                realtime_priority();
                let r = self.run();
                (r, self)
            })?;
        Ok((handle, t))
    }
}

/// Raises the calling thread to SCHED_FIFO where permitted; returns whether it did (a debug line
/// otherwise: the loop then runs at normal priority).
pub fn realtime_priority() -> bool {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain libc calls on the current thread with a valid sched_param.
        let ok = unsafe {
            let param = libc::sched_param { sched_priority: 50 };
            libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0
        };
        if !ok {
            tracing::debug!(
                "no real-time priority for the tick thread (needs CAP_SYS_NICE): normal priority"
            );
        }
        // Keep the pages the process has from being paged out under the tick loop (a page
        // fault there is a late tick). Best effort: without the privilege it is a debug line.
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT) } != 0 {
            tracing::debug!("mlockall: {}", std::io::Error::last_os_error());
        }
        ok
    }
    #[cfg(not(target_os = "linux"))]
    false
}

/// A held PM QoS request for zero CPU wake-up latency (`/dev/cpu_dma_latency`); the kernel drops
/// it when the file closes, on drop. Without permission it is a debug line and holds nothing.
#[derive(Debug)]
pub struct CpuLatencyQos(#[allow(dead_code)] Option<std::fs::File>);

impl CpuLatencyQos {
    pub fn hold() -> CpuLatencyQos {
        use std::io::Write;
        let held = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/cpu_dma_latency")
            .and_then(|mut f| f.write_all(&0i32.to_ne_bytes()).map(|()| f));
        match held {
            Ok(f) => CpuLatencyQos(Some(f)),
            Err(e) => {
                tracing::debug!(
                    "no CPU latency request (/dev/cpu_dma_latency: {e}): idle CPUs may wake late"
                );
                CpuLatencyQos(None)
            }
        }
    }

    /// Whether the request is in force.
    pub fn held(&self) -> bool {
        self.0.is_some()
    }
}

/// Torque on or off for `ids` (nothing to send for a bus without servos).
fn torque<B: ServoBus>(bus: &mut B, ids: &[u8], on: bool) -> Result<(), BusError> {
    if ids.is_empty() {
        return Ok(());
    }
    bus.set_torque(ids, on)
}

/// A smooth 0 → 1 ramp (half a cosine) over x in [0, 1]; its speed is zero at both ends.
fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    0.5 - 0.5 * (std::f64::consts::PI * x).cos()
}

#[cfg(test)]
mod tests;
