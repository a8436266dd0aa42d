//! The control handle: stop, e-stop and status of a running scheduler from any thread (the
//! control socket, a signal handler), through atomics only — the tick loop never waits on it.

use serde::Serialize;
use std::sync::atomic::{AtomicPtr, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;

/// Where a run is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Phase {
    /// Reading the present pose, before the first goal.
    Starting,
    /// Ramping from the present pose to the dance's first pose, before the music starts.
    RampIn,
    /// Dancing to the music.
    Dancing,
    /// Ramping to the rest pose (at the end, or after a stop).
    RampOut,
    /// Done: at rest (torque off if configured).
    Done,
    /// Stopped by an e-stop (holding, or torque off).
    EStopped,
    /// Stopped by a fault (holding).
    Faulted,
}

impl Phase {
    fn from_u8(v: u8) -> Phase {
        match v {
            0 => Phase::Starting,
            1 => Phase::RampIn,
            2 => Phase::Dancing,
            3 => Phase::RampOut,
            4 => Phase::Done,
            5 => Phase::EStopped,
            _ => Phase::Faulted,
        }
    }
    fn to_u8(self) -> u8 {
        match self {
            Phase::Starting => 0,
            Phase::RampIn => 1,
            Phase::Dancing => 2,
            Phase::RampOut => 3,
            Phase::Done => 4,
            Phase::EStopped => 5,
            Phase::Faulted => 6,
        }
    }
    /// Whether the run is over.
    pub fn is_final(self) -> bool {
        matches!(self, Phase::Done | Phase::EStopped | Phase::Faulted)
    }
}

/// What an operator asked for (a request only grows: none < stop < e-stop).
pub(crate) const CMD_NONE: u8 = 0;
pub(crate) const CMD_STOP: u8 = 1;
pub(crate) const CMD_ESTOP: u8 = 2;

/// The atomics shared by the tick loop and its handles.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    pub(crate) command: AtomicU8,
    pub(crate) phase: AtomicU8,
    pub(crate) tick: AtomicU64,
    pub(crate) music_s: AtomicU64,
    pub(crate) duration_s: AtomicU64,
    pub(crate) late_ticks: AtomicU64,
    pub(crate) bus_errors: AtomicU64,
    pub(crate) frames_sent: AtomicU64,
    /// Tick jitter so far, milliseconds (f64 bits), refreshed about once a second.
    pub(crate) jitter_p50_ms: AtomicU64,
    pub(crate) jitter_p99_ms: AtomicU64,
    pub(crate) jitter_max_ms: AtomicU64,
}

impl Shared {
    pub(crate) fn request(&self, cmd: u8) {
        self.command.fetch_max(cmd, Ordering::SeqCst);
    }
    pub(crate) fn set_phase(&self, p: Phase) {
        self.phase.store(p.to_u8(), Ordering::Release);
    }
}

/// A snapshot of a run, for status requests.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Status {
    pub phase: Phase,
    pub tick: u64,
    /// Music position at the last tick, seconds.
    pub music_s: f64,
    /// Length of the dance, seconds.
    pub duration_s: f64,
    pub late_ticks: u64,
    pub bus_errors: u64,
    pub frames_sent: u64,
    /// Tick jitter so far, milliseconds (refreshed about once a second while running).
    pub jitter_p50_ms: f64,
    pub jitter_p99_ms: f64,
    pub jitter_max_ms: f64,
    /// Whether a stop or an e-stop was requested.
    pub stop_requested: bool,
    pub estop_requested: bool,
}

/// Stops, e-stops and watches a scheduler from another thread. Cheap to clone.
#[derive(Clone, Debug)]
pub struct SchedulerHandle {
    pub(crate) shared: Arc<Shared>,
}

impl SchedulerHandle {
    pub(crate) fn new() -> Self {
        SchedulerHandle {
            shared: Arc::new(Shared::default()),
        }
    }

    /// Ramp to rest now, then end as at the end of the song.
    pub fn stop(&self) {
        self.shared.request(CMD_STOP);
    }

    /// Hold or torque off (as configured) at the next tick, and end.
    pub fn estop(&self) {
        self.shared.request(CMD_ESTOP);
    }

    /// Where the run is.
    pub fn status(&self) -> Status {
        let s = &self.shared;
        let cmd = s.command.load(Ordering::Acquire);
        Status {
            phase: Phase::from_u8(s.phase.load(Ordering::Acquire)),
            tick: s.tick.load(Ordering::Relaxed),
            music_s: f64::from_bits(s.music_s.load(Ordering::Relaxed)),
            duration_s: f64::from_bits(s.duration_s.load(Ordering::Relaxed)),
            late_ticks: s.late_ticks.load(Ordering::Relaxed),
            bus_errors: s.bus_errors.load(Ordering::Relaxed),
            frames_sent: s.frames_sent.load(Ordering::Relaxed),
            jitter_p50_ms: f64::from_bits(s.jitter_p50_ms.load(Ordering::Relaxed)),
            jitter_p99_ms: f64::from_bits(s.jitter_p99_ms.load(Ordering::Relaxed)),
            jitter_max_ms: f64::from_bits(s.jitter_max_ms.load(Ordering::Relaxed)),
            stop_requested: cmd >= CMD_STOP,
            estop_requested: cmd >= CMD_ESTOP,
        }
    }

    /// Makes SIGINT and SIGTERM stop this run cleanly (ramp to rest, torque off if configured);
    /// a second signal e-stops. Replaces the handle a previous call installed.
    pub fn stop_on_signals(&self) -> std::io::Result<()> {
        let ptr = Arc::into_raw(self.shared.clone()) as *mut Shared;
        // The previous handle's Arc is leaked on purpose: a signal may be reading it right now.
        SIGNAL_TARGET.store(ptr, Ordering::SeqCst);
        for sig in [libc::SIGINT, libc::SIGTERM] {
            // SAFETY: a zeroed sigaction with a plain handler; the handler only touches atomics.
            unsafe {
                let mut sa: libc::sigaction = std::mem::zeroed();
                sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
                sa.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut sa.sa_mask);
                if libc::sigaction(sig, &sa, std::ptr::null_mut()) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
            }
        }
        Ok(())
    }
}

static SIGNAL_TARGET: AtomicPtr<Shared> = AtomicPtr::new(std::ptr::null_mut());

extern "C" fn on_signal(_sig: libc::c_int) {
    let p = SIGNAL_TARGET.load(Ordering::SeqCst);
    if p.is_null() {
        return;
    }
    // SAFETY: the pointer came from `Arc::into_raw` and is never released.
    let shared = unsafe { &*p };
    let first = shared.command.load(Ordering::SeqCst) == CMD_NONE;
    shared.request(if first { CMD_STOP } else { CMD_ESTOP });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_only_escalate() {
        let h = SchedulerHandle::new();
        assert!(!h.status().stop_requested);
        h.estop();
        h.stop();
        let s = h.status();
        assert!(
            s.stop_requested && s.estop_requested,
            "a stop after an e-stop does not cancel it"
        );
    }

    #[test]
    fn phases_round_trip() {
        for p in [
            Phase::Starting,
            Phase::RampIn,
            Phase::Dancing,
            Phase::RampOut,
            Phase::Done,
            Phase::EStopped,
            Phase::Faulted,
        ] {
            assert_eq!(Phase::from_u8(p.to_u8()), p);
        }
    }
}
