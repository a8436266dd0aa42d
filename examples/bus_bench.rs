//! Servo bus benchmarks. Run: `cargo run --release --example bus_bench [SECONDS]`.
//!
//! 1. Codec: encode one Dynamixel sync write of 20 goals, then decode the 20 sync-read status
//!    replies (goal < 5 µs), counting heap allocations in the steady state (goal 0). The same
//!    for Feetech STS.
//! 2. Bus: a whole `DynamixelBus` cycle (write_goals + read_positions of 20 servos) over a transport
//!    that replays canned replies, counting allocations (goal 0).
//! 3. Pseudo-terminal: `DynamixelBus` on a `SerialTransport` to a fake set of 20 XM430s on the
//!    master side of a pty, complete write+read cycles per second (goal ≥ 500), and the same over
//!    the in-process `MemoryTransport`.

use danced::bus::dynamixel::DynamixelBus;
use danced::bus::fake::FakeServoSet;
use danced::bus::transport::{SerialTransport, Transport};
use danced::bus::{BusError, ServoBus};
use danced::protocol::{dynamixel as dxl, feetech as ft};
use danced::robot::Protocol;
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::io;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator, counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.load(Ordering::Relaxed)
}

const N: usize = 20;

/// Per-cycle cost over 20 batches: the mean, the median batch and the best batch (the machine
/// is shared, so the best and median batches are the least disturbed), and allocations in all.
struct Timing {
    mean_us: f64,
    median_us: f64,
    best_us: f64,
    allocs: u64,
}

fn timed(iters: usize, mut cycle: impl FnMut(usize)) -> Timing {
    let batches = 20;
    let per = iters / batches;
    let mut batch_us = Vec::with_capacity(batches);
    let a0 = allocs();
    let t0 = Instant::now();
    for b in 0..batches {
        let tb = Instant::now();
        for k in 0..per {
            cycle(b * per + k);
        }
        batch_us.push(tb.elapsed().as_secs_f64() * 1e6 / per as f64);
    }
    let mean_us = t0.elapsed().as_secs_f64() * 1e6 / (per * batches) as f64;
    let allocs = allocs() - a0;
    batch_us.sort_by(|a, b| a.partial_cmp(b).unwrap());
    Timing {
        mean_us,
        median_us: batch_us[batches / 2],
        best_us: batch_us[0],
        allocs,
    }
}

impl std::fmt::Display for Timing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:.2} µs per cycle (median batch {:.2} µs, best {:.2} µs), {} allocations",
            self.mean_us, self.median_us, self.best_us, self.allocs
        )
    }
}

fn codec_dynamixel(iters: usize) -> Timing {
    let ids: Vec<u8> = (1..=N as u8).collect();
    let mut replies = Vec::new();
    let mut one = Vec::new();
    for &id in &ids {
        dxl::status(&mut one, id, 0, &(2000 + id as i32).to_le_bytes()).unwrap();
        replies.extend_from_slice(&one);
    }
    let mut out = Vec::with_capacity(1024);
    let mut dec = dxl::Decoder::new();
    let mut positions = [0i32; N];
    let mut goals = [(0u8, 0i32); N];
    let mut cycle = |k: usize| {
        for (g, &id) in goals.iter_mut().zip(&ids) {
            *g = (id, 2048 + (k as i32 & 0xFF));
        }
        dxl::sync_write(
            &mut out,
            116,
            goals.iter().map(|&(id, g)| (id, g.to_le_bytes())),
        )
        .unwrap();
        black_box(&out);
        dec.clear();
        dec.push(black_box(&replies));
        let mut n = 0;
        while let Some(Ok(f)) = dec.next_frame() {
            let s = dxl::Status::from_frame(f).unwrap();
            positions[n] = i32::from_le_bytes([s.params[0], s.params[1], s.params[2], s.params[3]]);
            n += 1;
        }
        assert_eq!(n, N);
        black_box(&positions);
    };
    for k in 0..1000 {
        cycle(k);
    }
    timed(iters, cycle)
}

fn codec_feetech(iters: usize) -> Timing {
    let ids: Vec<u8> = (1..=N as u8).collect();
    let le = ft::Endian::Little;
    let mut replies = Vec::new();
    let mut one = Vec::new();
    for &id in &ids {
        ft::status(&mut one, id, 0, &le.word(2000 + id as u16)).unwrap();
        replies.extend_from_slice(&one);
    }
    let mut out = Vec::with_capacity(1024);
    let mut dec = ft::Decoder::new();
    let mut positions = [0i32; N];
    let mut cycle = |k: usize| {
        ft::sync_write(
            &mut out,
            42,
            ids.iter()
                .map(|&id| (id, le.position_word(2048 + (k as i32 & 0xFF)))),
        )
        .unwrap();
        black_box(&out);
        dec.clear();
        dec.push(black_box(&replies));
        let mut n = 0;
        while let Some(Ok(f)) = dec.next_frame() {
            let s = ft::Status::from_frame(f);
            positions[n] = le.position([s.params[0], s.params[1]]);
            n += 1;
        }
        assert_eq!(n, N);
        black_box(&positions);
    };
    for k in 0..1000 {
        cycle(k);
    }
    timed(iters, cycle)
}

/// Answers every Dynamixel sync read of 20 servos with canned replies, in process.
struct Replay {
    replies: Vec<u8>,
    pending: usize,
}

impl Transport for Replay {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        if bytes.get(7) == Some(&dxl::instruction::SYNC_READ) {
            self.pending = self.replies.len();
        }
        Ok(())
    }
    fn read(&mut self, buf: &mut [u8], _deadline: Instant) -> io::Result<usize> {
        let start = self.replies.len() - self.pending;
        let n = buf.len().min(self.pending);
        buf[..n].copy_from_slice(&self.replies[start..start + n]);
        self.pending -= n;
        Ok(n)
    }
    fn discard_input(&mut self) -> io::Result<()> {
        self.pending = 0;
        Ok(())
    }
}

fn bus_cycle_in_process(iters: usize) -> Timing {
    let ids: Vec<u8> = (1..=N as u8).collect();
    let mut replies = Vec::new();
    let mut one = Vec::new();
    for &id in &ids {
        dxl::status(&mut one, id, 0, &2048i32.to_le_bytes()).unwrap();
        replies.extend_from_slice(&one);
    }
    let mut bus = DynamixelBus::new(
        Replay {
            replies,
            pending: 0,
        },
        "replay",
        1_000_000,
    );
    let mut goals: Vec<(u8, i32)> = ids.iter().map(|&id| (id, 2048)).collect();
    let mut out: Vec<Result<i32, BusError>> = vec![Ok(0); N];
    let mut cycle = |k: usize, bus: &mut DynamixelBus<Replay>| {
        for g in goals.iter_mut() {
            g.1 = 2048 + (k as i32 & 0xFF);
        }
        bus.write_goals(&goals).unwrap();
        bus.read_positions(&ids, &mut out).unwrap();
        assert!(out.iter().all(|r| r == &Ok(2048)));
    };
    for k in 0..1000 {
        cycle(k, &mut bus);
    }
    timed(iters, |k| cycle(k, &mut bus))
}

struct Rate {
    cycles: usize,
    per_s: f64,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    errors: usize,
}

fn cycles_over<T: Transport>(bus: &mut DynamixelBus<T>, seconds: f64) -> Rate {
    let ids: Vec<u8> = (1..=N as u8).collect();
    bus.set_torque(&ids, true).unwrap();
    let mut goals: Vec<(u8, i32)> = ids.iter().map(|&id| (id, 2048)).collect();
    let mut out: Vec<Result<i32, BusError>> = vec![Ok(0); N];
    let mut lat = Vec::with_capacity(200_000);
    let mut errors = 0;
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < seconds {
        let c = Instant::now();
        let k = lat.len() as i32;
        for g in goals.iter_mut() {
            g.1 = 1024 + (k % 2048);
        }
        bus.write_goals(&goals).unwrap();
        bus.read_positions(&ids, &mut out).unwrap();
        errors += out.iter().filter(|r| r.is_err()).count();
        lat.push(c.elapsed().as_secs_f64() * 1e6);
    }
    let total = t0.elapsed().as_secs_f64();
    let cycles = lat.len();
    lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
    Rate {
        cycles,
        per_s: cycles as f64 / total,
        p50_us: lat[cycles / 2],
        p99_us: lat[(cycles * 99) / 100],
        max_us: *lat.last().unwrap(),
        errors,
    }
}

fn print_rate(what: &str, r: &Rate) {
    println!(
        "{what}: {:.0} cycles/s ({} cycles; per cycle p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; {} servo errors)",
        r.per_s, r.cycles, r.p50_us, r.p99_us, r.max_us, r.errors
    );
}

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let iters = 200_000;

    let t = codec_dynamixel(iters);
    println!("codec Dynamixel 2.0: sync write of {N} goals + decode of {N} sync-read replies: {t} in {iters} cycles (goal < 5 µs, 0 allocations)");
    let t = codec_feetech(iters);
    println!("codec Feetech STS:   sync write of {N} goals + decode of {N} sync-read replies: {t} in {iters} cycles");
    let t = bus_cycle_in_process(iters / 4);
    println!("DynamixelBus cycle over a replay transport (write_goals + read_positions, {N} servos): {t} in {} cycles (goal 0 allocations)", iters / 4);

    let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=N as u8);
    set.set_recording(false);
    let (path, server) = set.open_pty().expect("a pseudo-terminal");
    let t =
        SerialTransport::open(path.to_str().unwrap(), 1_000_000).expect("opening the pty slave");
    let mut bus = DynamixelBus::new(t, path.display().to_string(), 1_000_000)
        .with_margin(Duration::from_millis(100));
    let r = cycles_over(&mut bus, seconds);
    print_rate(&format!("pty ({}) to {N} fake XM430s", path.display()), &r);
    drop(bus);
    drop(server);

    set.take_goals();
    let (t, _server) = set.connect();
    let mut bus = DynamixelBus::new(t, "memory", 1_000_000).with_margin(Duration::from_millis(100));
    let r = cycles_over(&mut bus, seconds);
    print_rate(&format!("memory transport to {N} fake XM430s"), &r);
    println!(
        "wire model: the same cycle at 1 Mbaud on a real bus takes {} µs (at most {:.0} cycles/s)",
        danced::bus::wire::cycle_time(Protocol::Dynamixel2, 1_000_000, N).as_micros(),
        danced::bus::wire::max_rate(Protocol::Dynamixel2, 1_000_000, N)
    );
}
