//! The music clock: where the song is, in seconds, as a value passed in — never a global.
//!
//! The scheduler follows a [`MusicClock`]; it never reads the wall clock itself. Four clocks:
//! - [`AudioClock`]: plays the song through the sound device; the position is what the device
//!   reports as delivered, corrected for its output latency (the default where a device works).
//! - [`WallClock`]: monotonic time since start (no sound device, or on request).
//! - [`LockstepClock`]: one tick per completed write-then-read cycle, for the simulator.
//! - [`FakeClock`]: a mock that tests move by hand ([`MockTime::advance`]) and that jumps to
//!   the time it is asked to wait for, so a test runs a whole song in no real time.
//!
//! Positions are seconds of the song, negative during the pre-roll before the music starts.

mod audio;

pub use audio::{AnchorFilter, AudioClock, AudioOptions};

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use thiserror::Error;

/// What went wrong opening a clock.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ClockError {
    /// No output device (or not the one asked for).
    #[error("no audio output device{}", .name.as_ref().map(|n| format!(" named `{n}`")).unwrap_or_default())]
    NoDevice { name: Option<String> },
    /// The device exists but no output stream could be opened on it.
    #[error("audio device `{device}`: cannot open an output stream: {detail}")]
    Stream { device: String, detail: String },
    /// The device plays, but not in real time (ALSA's `null` device and the like): not a clock.
    #[error("audio device `{device}` is not a clock: {detail}")]
    NotRealTime { device: String, detail: String },
    /// The song to play is empty or has no sample rate.
    #[error("the song has no samples to play (sample rate {sample_rate} Hz, {samples} samples)")]
    EmptySong { sample_rate: u32, samples: usize },
}

/// The music position, seconds of the song.
pub trait MusicClock: Send {
    /// Starts the music so that the position now is `at_s` (negative: a pre-roll of silence
    /// before the song). Called once, before the first [`now`](Self::now).
    fn start(&mut self, at_s: f64);
    /// The current music position, seconds; never decreases.
    fn now(&mut self) -> f64;
    /// Blocks until the music position is at least `t_s` (or returns at once if it already is).
    /// A clock whose position stands still (an audio device that has not begun to play) may
    /// return before, after a few milliseconds, so the caller can look at its commands; the
    /// scheduler then waits again.
    fn wait_until(&mut self, t_s: f64);
    /// One control cycle (goal write, then read) is complete. Only the lockstep clock cares.
    fn cycle_done(&mut self) {}
}

impl<C: MusicClock + ?Sized> MusicClock for Box<C> {
    fn start(&mut self, at_s: f64) {
        (**self).start(at_s)
    }
    fn now(&mut self) -> f64 {
        (**self).now()
    }
    fn wait_until(&mut self, t_s: f64) {
        (**self).wait_until(t_s)
    }
    fn cycle_done(&mut self) {
        (**self).cycle_done()
    }
}

/// Which clock the main job uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// The sound device's playback position (falls back to wall when there is no working device).
    Audio,
    /// Monotonic time.
    Wall,
    /// One tick per completed write-then-read cycle (the simulator).
    Lockstep,
}

// ---------------------------------------------------------------------------------------------
// Monotonic sleeping

/// Sleeps until the monotonic instant `deadline` (absolute, so no drift and no early wake).
pub(crate) fn sleep_until(deadline: Instant) {
    let now = Instant::now();
    if deadline <= now {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        // `Instant` is CLOCK_MONOTONIC on Linux: sleep to an absolute time on that clock.
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: a valid pointer to a timespec on the stack.
        if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) } == 0 {
            let d = deadline - now;
            // `time_t` and `c_long` are 32 bits on some targets: widen, whatever they are here.
            #[allow(clippy::useless_conversion)]
            let mut sec = i64::from(ts.tv_sec) + d.as_secs() as i64;
            #[allow(clippy::useless_conversion)]
            let mut nsec = i64::from(ts.tv_nsec) + i64::from(d.subsec_nanos());
            if nsec >= 1_000_000_000 {
                sec += 1;
                nsec -= 1_000_000_000;
            }
            let target = libc::timespec {
                tv_sec: sec as libc::time_t,
                tv_nsec: nsec as _,
            };
            // SAFETY: valid pointers; a null remainder is allowed with TIMER_ABSTIME.
            while unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &target,
                    std::ptr::null_mut(),
                )
            } == libc::EINTR
            {}
            return;
        }
    }
    std::thread::sleep(deadline - now);
}

// ---------------------------------------------------------------------------------------------
// Wall

/// Monotonic time since [`start`](MusicClock::start), offset to the start position.
#[derive(Debug)]
pub struct WallClock {
    origin: Option<(Instant, f64)>,
}

impl WallClock {
    /// A wall clock; it counts from the call to `start`.
    pub fn new() -> Self {
        WallClock { origin: None }
    }

    /// The monotonic instant at which the music position is `t_s` (after `start`).
    fn instant_of(&self, t_s: f64) -> Instant {
        let (i0, p0) = self.origin.unwrap_or((Instant::now(), t_s));
        let d = t_s - p0;
        if d >= 0.0 {
            i0 + Duration::from_secs_f64(d)
        } else {
            i0.checked_sub(Duration::from_secs_f64(-d)).unwrap_or(i0)
        }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl MusicClock for WallClock {
    fn start(&mut self, at_s: f64) {
        self.origin = Some((Instant::now(), at_s));
    }
    fn now(&mut self) -> f64 {
        match self.origin {
            Some((i0, p0)) => p0 + i0.elapsed().as_secs_f64(),
            None => {
                self.start(0.0);
                0.0
            }
        }
    }
    fn wait_until(&mut self, t_s: f64) {
        if self.origin.is_none() {
            self.start(0.0);
        }
        sleep_until(self.instant_of(t_s));
    }
}

// ---------------------------------------------------------------------------------------------
// Lockstep

/// The simulator's clock: the position advances by exactly one tick per completed cycle and
/// waiting never blocks (the simulator's answers pace the loop).
#[derive(Debug, Clone)]
pub struct LockstepClock {
    tick_s: f64,
    start_s: f64,
    cycles: u64,
}

impl LockstepClock {
    /// A lockstep clock with ticks of `1 / tick_hz` seconds.
    pub fn new(tick_hz: f64) -> Self {
        LockstepClock {
            tick_s: 1.0 / tick_hz,
            start_s: 0.0,
            cycles: 0,
        }
    }
    /// Completed cycles so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }
}

impl MusicClock for LockstepClock {
    fn start(&mut self, at_s: f64) {
        self.start_s = at_s;
        self.cycles = 0;
    }
    fn now(&mut self) -> f64 {
        self.start_s + self.cycles as f64 * self.tick_s
    }
    fn wait_until(&mut self, _t_s: f64) {}
    fn cycle_done(&mut self) {
        self.cycles += 1;
    }
}

// ---------------------------------------------------------------------------------------------
// Fake

/// The test side of a [`FakeClock`]: moves time for every holder.
#[derive(Debug, Clone)]
pub struct MockTime {
    bits: Arc<AtomicU64>,
}

impl MockTime {
    /// The current position, seconds.
    pub fn now(&self) -> f64 {
        f64::from_bits(self.bits.load(Ordering::SeqCst))
    }
    /// Sets the position (a clock never goes back: earlier times are ignored).
    pub fn set(&self, t_s: f64) {
        let _ = self
            .bits
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |b| {
                (t_s > f64::from_bits(b)).then_some(t_s.to_bits())
            });
    }
    /// Moves the position forward by `dt_s` (e.g. a fake bus that takes time to write).
    pub fn advance(&self, dt_s: f64) {
        let _ = self
            .bits
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |b| {
                Some((f64::from_bits(b) + dt_s.max(0.0)).to_bits())
            });
    }
}

/// A mock clock: its position is whatever the test made it; waiting jumps straight to the time
/// waited for (virtual sleeping), so a song runs at once and deterministically.
#[derive(Debug, Clone)]
pub struct FakeClock {
    time: MockTime,
    started_at: Option<f64>,
}

impl FakeClock {
    /// A fake clock at position 0 and the handle that moves it.
    pub fn new() -> (FakeClock, MockTime) {
        let time = MockTime {
            bits: Arc::new(AtomicU64::new(0f64.to_bits())),
        };
        (
            FakeClock {
                time: time.clone(),
                started_at: None,
            },
            time,
        )
    }
    /// Where `start` put the clock, if it was started.
    pub fn started_at(&self) -> Option<f64> {
        self.started_at
    }
}

impl MusicClock for FakeClock {
    fn start(&mut self, at_s: f64) {
        self.started_at = Some(at_s);
        self.time.bits.store(at_s.to_bits(), Ordering::SeqCst);
    }
    fn now(&mut self) -> f64 {
        self.time.now()
    }
    fn wait_until(&mut self, t_s: f64) {
        self.time.set(t_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fake_clock_jumps_to_waits_and_never_goes_back() {
        let (mut c, mock) = FakeClock::new();
        c.start(-1.5);
        assert_eq!(c.now(), -1.5);
        c.wait_until(-1.0);
        assert_eq!(c.now(), -1.0);
        mock.advance(0.25);
        assert_eq!(c.now(), -0.75);
        c.wait_until(-0.8); // already past: no change
        assert_eq!(c.now(), -0.75);
        mock.set(-2.0);
        assert_eq!(mock.now(), -0.75);
        assert_eq!(c.started_at(), Some(-1.5));
    }

    #[test]
    fn lockstep_advances_one_tick_per_cycle_only() {
        let mut c = LockstepClock::new(100.0);
        c.start(-1.0);
        c.wait_until(5.0);
        assert_eq!(c.now(), -1.0, "waiting does not move a lockstep clock");
        for _ in 0..250 {
            c.cycle_done();
        }
        assert!((c.now() - 1.5).abs() < 1e-12, "{}", c.now());
        assert_eq!(c.cycles(), 250);
    }

    #[test]
    fn wall_clock_waits_until_and_is_monotonic() {
        let mut c = WallClock::new();
        c.start(-0.05);
        let a = c.now();
        assert!((-0.05..0.5).contains(&a), "{a}");
        c.wait_until(-0.03);
        let b = c.now();
        assert!(b >= -0.03, "woke early: {b}");
        assert!(b >= a);
        // waiting for the past returns at once
        c.wait_until(-10.0);
        assert!(c.now() >= b);
    }
}
