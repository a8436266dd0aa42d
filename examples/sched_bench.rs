//! Scheduler benchmark: the humanoid's 20 Dynamixel servos at 100 Hz over a pseudo-terminal to fake
//! servos in another process, on the wall clock, for a 60 s dance.
//!
//! `cargo run --release --example sched_bench [-- --secs 60] [--no-qos] [--hold-ms 16]`
//!
//! `--hold-ms N` holds every reply N ms before it reaches the host, as a USB serial adapter's
//! latency timer does (16 ms by default on FTDI chips), and reports the gap between goal writes as
//! the servos receive them.
//!
//! Prints tick jitter p50/p99/max, late and skipped ticks, the lag between the music clock's time
//! of a tick and the moment its sync write has left the process, the CPU used by this process
//! (the scheduler; the fake servos run in a child process) as a share of one core, and the peak
//! resident memory — against its bounds (see BENCHMARKS.md).

use danced::bus::fake::{FakeServoSet, HeldReplies};
use danced::bus::transport::{Pty, Transport};
use danced::bus::{BusError, ServoBus};
use danced::clock::{MusicClock, WallClock};
use danced::retarget::Trajectory;
use danced::robot::Protocol;
use danced::scheduler::{Config, Scheduler};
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
    let hold_ms: f64 = std::env::var("SCHED_BENCH_HOLD_MS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0);
    let pty = Pty::open()?;
    let path = pty.slave_path().to_path_buf();
    let log = Arc::new(std::sync::Mutex::new(DeviceLog::default()));
    let held = HeldReplies::new(
        pty.into_master(),
        std::time::Duration::from_secs_f64(hold_ms / 1e3),
    );
    let server = set.serve(Logged {
        inner: held,
        log: log.clone(),
        last_read_ns: 0,
    });
    println!("{}", path.display());
    std::io::stdout().flush()?;
    let mut sink = Vec::new();
    let _ = std::io::stdin().read_to_end(&mut sink);
    drop(server);
    // When each goal frame reached the servos (servo 1's goal, on the set's clock).
    for g in set.goals().iter().filter(|g| g.id == 1) {
        eprintln!("device goal {}", g.at.as_nanos());
    }
    // The device side's slow moments, for the host to line up with its own (same monotonic clock).
    let log = log.lock().expect("log");
    for &(at, n) in &log.reads {
        eprintln!("device read {at} {n}");
    }
    for &(at, d) in &log.slow_replies {
        eprintln!("device slow-reply {at} {d}");
    }
    Ok(())
}

/// A witness of the machine: a bare tick loop — a thread at the tick thread's priority and memory
/// locked, sleeping to absolute 100 Hz deadlines and doing nothing else — that prints every
/// wake-up more than 2 ms late (monotonic ns, lateness ns) when stdin closes. Its late wake-ups
/// (over half a tick) are the machine's floor for late ticks in the same minute: the hypervisor
/// or a non-preemptible kernel path, not the scheduler.
fn probe() -> anyhow::Result<()> {
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let t = std::thread::spawn(move || {
        danced::scheduler::realtime_priority();
        let mut stalls = Vec::with_capacity(100_000);
        let mut next = mono_ns() + 10_000_000;
        while !flag.load(Ordering::Relaxed) {
            let ts = libc::timespec {
                tv_sec: (next / 1_000_000_000) as libc::time_t,
                tv_nsec: (next % 1_000_000_000) as libc::c_long,
            };
            // SAFETY: an absolute monotonic sleep on a valid timespec.
            unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            let now = mono_ns();
            if now > next + 2_000_000 && stalls.len() < stalls.capacity() {
                stalls.push((next, now - next));
            }
            next += 10_000_000;
            if next < now {
                next = now + 10_000_000;
            }
        }
        stalls
    });
    let mut sink = Vec::new();
    let _ = std::io::stdin().read_to_end(&mut sink);
    stop.store(true, Ordering::Relaxed);
    for (at, late) in t.join().unwrap_or_default() {
        println!("probe stall {at} {late}");
    }
    Ok(())
}

/// CLOCK_MONOTONIC in nanoseconds: the same clock in both processes.
fn mono_ns() -> u64 {
    // SAFETY: clock_gettime fills a zeroed timespec.
    let mut ts: libc::timespec = unsafe { std::mem::zeroed() };
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[derive(Default)]
struct DeviceLog {
    /// (when a read returned bytes, how many)
    reads: Vec<(u64, usize)>,
    /// (when a reply finished, ns since the read it answers returned) for replies over 1 ms
    slow_replies: Vec<(u64, u64)>,
}

/// The fake servos' end of the pty, logging when requests arrive and how long replies take.
struct Logged<T> {
    inner: T,
    log: Arc<std::sync::Mutex<DeviceLog>>,
    last_read_ns: u64,
}

impl<T: Transport> Transport for Logged<T> {
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        let r = self.inner.write_all(bytes);
        let now = mono_ns();
        if now - self.last_read_ns > 1_000_000 {
            if let Ok(mut l) = self.log.lock() {
                l.slow_replies.push((now, now - self.last_read_ns));
            }
        }
        r
    }
    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> std::io::Result<usize> {
        let n = self.inner.read(buf, deadline)?;
        if n > 0 {
            self.last_read_ns = mono_ns();
            if let Ok(mut l) = self.log.lock() {
                if l.reads.len() < 200_000 {
                    l.reads.push((self.last_read_ns, n));
                }
            }
        }
        Ok(n)
    }
    fn discard_input(&mut self) -> std::io::Result<()> {
        self.inner.discard_input()
    }
}

/// Wall clock that publishes its start (instant, music time) and the music time of its last
/// reading (the tick's `t`).
struct Published {
    inner: WallClock,
    last: Arc<AtomicU64>,
    origin: Arc<OnceLock<(Instant, f64)>>,
    /// The deadline of the last wait, and the late ticks: (monotonic ns at the reading, lateness s).
    target: f64,
    late: Vec<(u64, f64)>,
}

impl MusicClock for Published {
    fn start(&mut self, at_s: f64) {
        self.inner.start(at_s);
        let _ = self.origin.set((Instant::now(), at_s));
    }
    fn now(&mut self) -> f64 {
        let t = self.inner.now();
        self.last.store(t.to_bits(), Ordering::Relaxed);
        // The first reading after a wait is the tick's: late by more than half a tick?
        if t - self.target > 0.005 && self.late.len() < self.late.capacity() {
            self.late.push((mono_ns(), t - self.target));
        }
        self.target = f64::INFINITY;
        t
    }
    fn wait_until(&mut self, t_s: f64) {
        self.target = t_s;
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
    /// Bus operations over 2 ms: (kind, monotonic ns at the start, duration ns).
    slow: Vec<(&'static str, u64, u64)>,
    /// When each sync write had left the process, monotonic ns.
    left_ns: Vec<u64>,
}

impl<B> Timed<B> {
    fn note(&mut self, kind: &'static str, start_ns: u64) {
        let d = mono_ns() - start_ns;
        if d > 2_000_000 && self.slow.len() < self.slow.capacity() {
            self.slow.push((kind, start_ns, d));
        }
    }
}

impl<B: ServoBus> ServoBus for Timed<B> {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        let w0 = Instant::now();
        let m0 = mono_ns();
        let r = self.bus.write_goals(goals);
        self.note("sync-write", m0);
        let left = Instant::now();
        if self.left_ns.len() < self.left_ns.capacity() {
            self.left_ns.push(mono_ns());
        }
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
        let m0 = mono_ns();
        let r = self.bus.read_positions(ids, out);
        self.note("sync-read", m0);
        self.max_read_s = self.max_read_s.max(r0.elapsed().as_secs_f64());
        r
    }
    fn start_positions(&mut self, ids: &[u8]) -> Result<bool, BusError> {
        let m0 = mono_ns();
        let r = self.bus.start_positions(ids);
        self.note("read-request", m0);
        r
    }
    fn poll_positions(
        &mut self,
        out: &mut [Result<i32, BusError>],
        wait: std::time::Duration,
    ) -> Result<bool, BusError> {
        let r0 = Instant::now();
        let m0 = mono_ns();
        let r = self.bus.poll_positions(out, wait);
        self.note("read-poll", m0);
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
    if args.iter().any(|a| a == "--probe") {
        return probe();
    }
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

    // The witness, in its own process.
    let mut witness = Command::new(std::env::current_exe()?)
        .arg("--probe")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()?;
    let mut witness_out = witness.stdout.take().expect("piped");
    let witness_log = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = witness_out.read_to_string(&mut s);
        s
    });

    // Fake servos in a child process, on a pty.
    let hold_ms: f64 = match args.iter().position(|a| a == "--hold-ms") {
        Some(i) => args
            .get(i + 1)
            .ok_or_else(|| anyhow::anyhow!("--hold-ms N"))?
            .parse()?,
        None => 0.0,
    };
    let mut child = Command::new(std::env::current_exe()?)
        .env("SCHED_BENCH_HOLD_MS", hold_ms.to_string())
        .arg("--servos")
        .args(ids.iter().map(|i| i.to_string()))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    // The device side's log, read on a thread so the child never blocks on a full pipe.
    let mut child_err = child.stderr.take().expect("piped");
    let device_log = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = child_err.read_to_string(&mut s);
        s
    });
    let mut path = String::new();
    BufReader::new(child.stdout.take().expect("piped")).read_line(&mut path)?;
    let path = path.trim().to_string();
    robot.buses[0].port = path.clone();
    let mut bus = danced::bus::open(&robot.buses[0])?;
    // The emulated adapter's latency timer, as open() reads a real one's from sysfs.
    bus.set_adapter_latency(std::time::Duration::from_secs_f64(hold_ms / 1e3));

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
    let frames = Trajectory::from_angles(robot.tick_hz, n, angles)?;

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
        slow: Vec::with_capacity(10_000),
        left_ns: Vec::with_capacity(capacity),
    };
    let clock = Published {
        inner: WallClock::new(),
        last: tick_t,
        origin,
        target: f64::INFINITY,
        late: Vec::with_capacity(10_000),
    };
    let qos = !args.iter().any(|a| a == "--no-qos");
    let cfg = Config {
        cpu_latency_qos: qos,
        ..Config::default()
    };
    let mut sched = Scheduler::new(&robot, frames, vec![timed], clock, cfg).map_err(|e| e.error)?;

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
    let device_log = device_log.join().unwrap_or_default();
    drop(witness.stdin.take());
    let _ = witness.wait();
    let witness_log = witness_log.join().unwrap_or_default();

    let (clock, buses) = sched.into_parts();
    let bus = buses.into_iter().next().expect("one bus");
    let (max_write_ms, max_read_ms) = (bus.max_write_s * 1e3, bus.max_read_s * 1e3);
    let slow = bus.slow.clone();
    let mut host_gaps: Vec<f64> = bus
        .left_ns
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64 / 1e6)
        .collect();
    let (h50, h99, hmax) = (
        quantile(&mut host_gaps, 0.5),
        quantile(&mut host_gaps, 0.99),
        host_gaps.iter().copied().fold(f64::NAN, f64::max),
    );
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
        "CPU wake-up latency request (/dev/cpu_dma_latency = 0 while dancing): {}",
        if rep.stats.cpu_latency_qos {
            "held"
        } else if qos {
            "refused (no permission)"
        } else {
            "off (--no-qos)"
        }
    );
    println!(
        "ticks {} over {:.1} s wall; late {}; skipped {}; frames sent {}; reads {}; bus errors {}",
        s.ticks, wall, s.late_ticks, s.skipped_ticks, s.frames_sent, s.reads, s.bus_errors
    );
    println!(
        "tick jitter: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms   (goal p99 <= 1 ms, no late tick)",
        s.jitter_p50_ms, s.jitter_p99_ms, s.jitter_max_ms
    );
    println!(
        "clock -> bytes out lag ({lag_n} writes): p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        l50 * 1e3,
        l99 * 1e3,
        lmax * 1e3
    );
    println!("CPU: {:.2}% of one core (this process: scheduler, bus, serial I/O; fake servos in a child)   (goal <= 5%)", cpu / wall * 100.0);
    println!("longest sync write {max_write_ms:.3} ms, longest sync read {max_read_ms:.3} ms (20 servos, 1 Mbaud)");
    println!(
        "peak resident memory: {:.1} MB   (goal <= 50 MB)",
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
    let mut goal_at: Vec<f64> = device_log
        .lines()
        .filter_map(|l| l.strip_prefix("device goal ")?.trim().parse::<f64>().ok())
        .collect();
    goal_at.sort_by(f64::total_cmp);
    let mut gaps: Vec<f64> = goal_at.windows(2).map(|w| (w[1] - w[0]) / 1e6).collect();
    let gap_n = gaps.len();
    let (g50, g99, gmax) = (
        quantile(&mut gaps, 0.5),
        quantile(&mut gaps, 0.99),
        gaps.iter().copied().fold(f64::NAN, f64::max),
    );
    println!(
        "replies held {hold_ms} ms; goal-write gap at the servos ({gap_n} gaps): p50 {g50:.3} ms, p99 {g99:.3} ms, max {gmax:.3} ms; position reads {}",
        s.reads
    );
    println!(
        "goal-write gap as the writes leave this process: p50 {h50:.3} ms, p99 {h99:.3} ms, max {hmax:.3} ms"
    );
    timeline(&clock.late, &slow, &device_log, &witness_log);
    Ok(())
}

/// Lines up each late tick with the host's slow bus operations and the device side's reads
/// before it, so a stall can be placed: in the host's wait, its write, the pty's delivery to the
/// device, the device's reply, or the delivery back.
fn timeline(late: &[(u64, f64)], slow: &[(&str, u64, u64)], device_log: &str, witness_log: &str) {
    let stalls: Vec<(u64, u64)> = witness_log
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            match f.as_slice() {
                ["probe", "stall", at, d] => Some((at.parse().ok()?, d.parse().ok()?)),
                _ => None,
            }
        })
        .collect();
    let worst = stalls.iter().map(|s| s.1).max().unwrap_or(0);
    println!(
        "witness (a bare 100 Hz real-time loop in another process, same minute): {} wake-ups over half a tick late (5 ms), {} over 2 ms, worst {:.3} ms",
        stalls.iter().filter(|s| s.1 > 5_000_000).count(),
        stalls.len(),
        worst as f64 / 1e6
    );
    // A witness stall overlapping [from, to] (monotonic ns).
    let stall_in = |from: u64, to: u64| {
        stalls
            .iter()
            .filter(|&&(at, d)| at <= to && at + d >= from)
            .map(|&(_, d)| d)
            .max()
    };
    let mut reads = Vec::new();
    let mut slow_replies = Vec::new();
    for line in device_log.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.as_slice() {
            ["device", "read", at, n] => {
                if let (Ok(at), Ok(n)) = (at.parse::<u64>(), n.parse::<usize>()) {
                    reads.push((at, n));
                }
            }
            ["device", "goal", _] => {}
            ["device", "slow-reply", at, d] => {
                if let (Ok(at), Ok(d)) = (at.parse::<u64>(), d.parse::<u64>()) {
                    slow_replies.push((at, d));
                }
            }
            _ => eprintln!("{line}"),
        }
    }
    println!(
        "late ticks {}; host bus operations over 2 ms {}; device replies over 1 ms after their request {}",
        late.len(),
        slow.len(),
        slow_replies.len()
    );
    if slow.len() > 20 {
        println!("  (the first 20 of {} slow operations)", slow.len());
    }
    for &(kind, start, d) in slow.iter().take(20) {
        // The device's first read at or after the start of this operation.
        let arrival = reads
            .iter()
            .find(|&&(at, _)| at >= start)
            .map(|&(at, _)| at);
        let replied = slow_replies
            .iter()
            .find(|&&(at, _)| at >= start && at <= start + d)
            .map(|&(_, d)| d as f64 / 1e6);
        println!(
            "  {kind} at {:.3} s took {:.3} ms; request reached the device after {}; device reply took {}; witness stall {}",
            start as f64 / 1e9,
            d as f64 / 1e6,
            arrival.map_or("-".into(), |a| format!("{:.3} ms", (a - start) as f64 / 1e6)),
            replied.map_or("< 1 ms".into(), |r| format!("{r:.3} ms")),
            stall_in(start, start + d).map_or("none".into(), |w| format!("{:.3} ms", w as f64 / 1e6)),
        );
    }
    if late.len() > 20 {
        println!("  (the first 20 of {} late ticks)", late.len());
    }
    for &(at, lateness) in late.iter().take(20) {
        let from = at.saturating_sub((lateness * 1e9) as u64 + 10_000_000);
        println!(
            "  late tick at {:.3} s: {:.3} ms late; witness stall in the 10 ms before its deadline and since: {}",
            at as f64 / 1e9,
            lateness * 1e3,
            stall_in(from, at).map_or("none".into(), |w| format!("{:.3} ms", w as f64 / 1e6)),
        );
    }
}
