//! Scheduler benchmark: the humanoid's 20 Dynamixel servos at 100 Hz over a pseudo-terminal to fake
//! servos in another process, on the wall clock, for a 60 s dance.
//!
//! `cargo run --release --example sched_bench [-- --secs 60]`
//!
//! Prints tick jitter p50/p99/max, late and skipped ticks, the lag between the music clock's time
//! of a tick and the moment its sync write has left the process, the CPU used by this process
//! (the scheduler; the fake servos run in a child process) as a share of one core, and the peak
//! resident memory — against the targets of issue 7.

use danced::bus::fake::FakeServoSet;
use danced::bus::{BusError, ServoBus};
use danced::clock::{MusicClock, WallClock};
use danced::robot::Protocol;
use danced::scheduler::{Config, Frames, Scheduler};
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

/// The fake servo side: serves `ids` on a new pty, prints its path, runs until stdin closes.
fn servo_side(ids: Vec<u8>) -> anyhow::Result<()> {
    // The fake servos stand in for hardware, which answers in hardware time: give their thread
    // (created below, inheriting it) the same real-time priority as the tick thread, so that a
    // loaded machine does not make them answer late.
    let rt = danced::scheduler::realtime_priority();
    eprintln!(
        "sched_bench: fake servos at real-time priority: {}",
        if rt { "yes" } else { "no" }
    );
    let set = FakeServoSet::new(Protocol::Dynamixel2, ids);
    set.set_recording(false);
    let (path, server) = set.open_pty()?;
    println!("{}", path.display());
    std::io::stdout().flush()?;
    let mut sink = Vec::new();
    let _ = std::io::stdin().read_to_end(&mut sink);
    drop(server);
    Ok(())
}

/// Wall clock that publishes its start (instant, music time) and the music time of its last
/// reading (the tick's `t`).
struct Published {
    inner: WallClock,
    last: Arc<AtomicU64>,
    origin: Arc<OnceLock<(Instant, f64)>>,
}

impl MusicClock for Published {
    fn start(&mut self, at_s: f64) {
        self.inner.start(at_s);
        let _ = self.origin.set((Instant::now(), at_s));
    }
    fn now(&mut self) -> f64 {
        let t = self.inner.now();
        self.last.store(t.to_bits(), Ordering::Relaxed);
        t
    }
    fn wait_until(&mut self, t_s: f64) {
        self.inner.wait_until(t_s)
    }
}

/// A bus that measures, after each sync write has left the process, how far the music clock has
/// gone since the tick read it: preallocated, no allocation per tick.
struct Timed<B> {
    bus: B,
    tick_t: Arc<AtomicU64>,
    origin: Arc<OnceLock<(Instant, f64)>>,
    lags: Vec<f64>,
    /// Longest sync write and sync read, seconds.
    max_write_s: f64,
    max_read_s: f64,
}

impl<B: ServoBus> ServoBus for Timed<B> {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        let w0 = Instant::now();
        let r = self.bus.write_goals(goals);
        let left = Instant::now();
        self.max_write_s = self.max_write_s.max((left - w0).as_secs_f64());
        if let Some(&(i0, p0)) = self.origin.get() {
            let music_at_left = p0 + left.duration_since(i0).as_secs_f64();
            let t = f64::from_bits(self.tick_t.load(Ordering::Relaxed));
            if self.lags.len() < self.lags.capacity() {
                self.lags.push(music_at_left - t);
            }
        }
        r
    }
    fn read_positions(
        &mut self,
        ids: &[u8],
        out: &mut [Result<i32, BusError>],
    ) -> Result<(), BusError> {
        let r0 = Instant::now();
        let r = self.bus.read_positions(ids, out);
        self.max_read_s = self.max_read_s.max(r0.elapsed().as_secs_f64());
        r
    }
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        self.bus.set_torque(ids, on)
    }
}

fn rusage_cpu_s() -> f64 {
    // SAFETY: getrusage fills a zeroed struct.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn peak_rss_mb() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|kb| kb.parse::<f64>().ok())
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--servos") {
        let ids = args[i + 1..]
            .iter()
            .map(|s| s.parse())
            .collect::<Result<Vec<u8>, _>>()?;
        return servo_side(ids);
    }
    let secs: f64 = match args.iter().position(|a| a == "--secs") {
        Some(i) => args
            .get(i + 1)
            .ok_or_else(|| anyhow::anyhow!("--secs N"))?
            .parse()?,
        None => 60.0,
    };

    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut robot = danced::robot::load(root.join("robots/humanoid.toml"))?;
    robot.tick_hz = 100.0;
    let ids: Vec<u8> = robot.joints.iter().map(|j| j.id).collect();

    // Fake servos in a child process, on a pty.
    let mut child = Command::new(std::env::current_exe()?)
        .arg("--servos")
        .args(ids.iter().map(|i| i.to_string()))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()?;
    let mut path = String::new();
    BufReader::new(child.stdout.take().expect("piped")).read_line(&mut path)?;
    let path = path.trim().to_string();
    robot.buses[0].port = path.clone();
    let bus = danced::bus::open(&robot.buses[0])?;

    // A 60 s dance: every joint on a slow sine inside its limits and well under its speed limit.
    let n = robot.joints.len();
    let frames_n = (secs * robot.tick_hz) as usize + 1;
    let mut angles = Vec::with_capacity(frames_n * n);
    for k in 0..frames_n {
        let t = k as f64 / robot.tick_hz;
        for (j, joint) in robot.joints.iter().enumerate() {
            let mid = joint.rest_rad.clamp(joint.min_rad, joint.max_rad);
            let amp = (0.3f64).min((joint.max_rad - mid).min(mid - joint.min_rad).max(0.0) * 0.8);
            let w = (joint.max_speed_rad_s * 0.5 / amp.max(1e-6)).min(std::f64::consts::TAU);
            angles.push(mid + amp * (w * t + j as f64).sin() * (t / 2.0).min(1.0));
        }
    }
    let frames = Frames::new(robot.tick_hz, n, angles)?;

    let tick_t = Arc::new(AtomicU64::new(0));
    let origin = Arc::new(OnceLock::new());
    let capacity = ((secs + 10.0) * robot.tick_hz) as usize;
    let timed = Timed {
        bus,
        tick_t: tick_t.clone(),
        origin: origin.clone(),
        lags: Vec::with_capacity(capacity),
        max_write_s: 0.0,
        max_read_s: 0.0,
    };
    let clock = Published {
        inner: WallClock::new(),
        last: tick_t,
        origin,
    };
    let cfg = Config::default();
    let mut sched = Scheduler::new(&robot, frames, vec![timed], clock, cfg)?;

    eprintln!(
        "sched_bench: {n} servos at {} Hz over {path}, {secs} s dance (plus ramps)...",
        robot.tick_hz
    );
    let cpu0 = rusage_cpu_s();
    let wall0 = Instant::now();
    let rt = danced::scheduler::realtime_priority();
    let rep = sched.run();
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = rusage_cpu_s() - cpu0;
    drop(child.stdin.take());
    let _ = child.wait();

    let (_, buses) = sched.into_parts();
    let bus = buses.into_iter().next().expect("one bus");
    let (max_write_ms, max_read_ms) = (bus.max_write_s * 1e3, bus.max_read_s * 1e3);
    let mut lags = bus.lags;
    let lag_n = lags.len();
    let (l50, l99, lmax) = (
        quantile(&mut lags, 0.5),
        quantile(&mut lags, 0.99),
        lags.iter().copied().fold(f64::NAN, f64::max),
    );
    let s = &rep.stats;
    println!(
        "outcome: {:?}; tick thread real-time priority (SCHED_FIFO 50): {}",
        rep.outcome,
        if rt { "yes" } else { "no (normal priority)" }
    );
    println!(
        "ticks {} over {:.1} s wall; late {}; skipped {}; frames sent {}; reads {}; bus errors {}",
        s.ticks, wall, s.late_ticks, s.skipped_ticks, s.frames_sent, s.reads, s.bus_errors
    );
    println!("tick jitter: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms   (target p99 <= 1 ms, no late tick)", s.jitter_p50_ms, s.jitter_p99_ms, s.jitter_max_ms);
    println!(
        "clock -> bytes out lag ({lag_n} writes): p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        l50 * 1e3,
        l99 * 1e3,
        lmax * 1e3
    );
    println!("CPU: {:.2}% of one core (this process: scheduler, bus, serial I/O; fake servos in a child)   (target <= 5%)", cpu / wall * 100.0);
    println!("longest sync write {max_write_ms:.3} ms, longest sync read {max_read_ms:.3} ms (20 servos, 1 Mbaud)");
    println!(
        "peak resident memory: {:.1} MB   (target <= 50 MB)",
        peak_rss_mb()
    );
    let worst = s
        .tracking
        .iter()
        .max_by(|a, b| a.rms_rad.total_cmp(&b.rms_rad));
    if let Some(w) = worst {
        println!(
            "worst tracking error: {} rms {:.2} deg, max {:.2} deg ({} readings)",
            w.joint,
            w.rms_rad.to_degrees(),
            w.max_rad.to_degrees(),
            w.samples
        );
    }
    Ok(())
}
