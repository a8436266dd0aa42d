//! A read of present positions whose replies are still coming: the state the buses keep between
//! [`ServoBus::start_positions`](super::ServoBus::start_positions) and
//! [`ServoBus::poll_positions`](super::ServoBus::poll_positions), so that goal writes go out while
//! a USB adapter still holds the replies (16 ms on a default FTDI latency timer). Buffers are sized
//! once for the largest bus; a read allocates nothing.

use super::BusError;
use std::time::Instant;

/// Where a pending read is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Phase {
    /// No read asked.
    Idle,
    /// Replies are coming until the deadline.
    Waiting,
    /// Every reply is in (or the deadline passed): the results wait to be taken.
    Done,
}

#[derive(Debug)]
pub(crate) struct PendingRead {
    pub phase: Phase,
    pub ids: Vec<u8>,
    /// id → index into `ids` (`u8::MAX` for ids not asked).
    pub slot: [u8; 256],
    pub results: Vec<Result<i32, BusError>>,
    /// Whether each slot has its reply, and whether it carried the alert bit.
    pub done: Vec<bool>,
    pub alert: Vec<bool>,
    pub left: usize,
    pub sent: Instant,
    pub deadline: Instant,
}

impl PendingRead {
    pub fn new() -> Self {
        PendingRead {
            phase: Phase::Idle,
            ids: Vec::with_capacity(253),
            slot: [u8::MAX; 256],
            results: Vec::with_capacity(253),
            done: Vec::with_capacity(253),
            alert: Vec::with_capacity(253),
            left: 0,
            sent: Instant::now(),
            deadline: Instant::now(),
        }
    }

    /// Starts waiting for the replies of `ids` (already checked), sent at `sent`.
    pub fn begin(&mut self, ids: &[u8], slot: &[u8; 256], sent: Instant, deadline: Instant) {
        self.ids.clear();
        self.ids.extend_from_slice(ids);
        self.slot = *slot;
        self.results.clear();
        self.results.resize(ids.len(), Ok(0));
        self.done.clear();
        self.done.resize(ids.len(), false);
        self.alert.clear();
        self.alert.resize(ids.len(), false);
        self.left = ids.len();
        self.sent = sent;
        self.deadline = deadline;
        self.phase = Phase::Waiting;
    }

    /// Takes a reply from `id`; ignored for an id not asked or already answered.
    pub fn accept(&mut self, id: u8, result: Result<i32, BusError>, alert: bool) {
        let k = self.slot[id as usize];
        if k == u8::MAX || self.done[k as usize] {
            return;
        }
        let k = k as usize;
        self.done[k] = true;
        self.alert[k] = alert && result.is_ok();
        self.results[k] = result;
        self.left -= 1;
    }

    /// Ends the wait: every slot without a reply is a timeout.
    pub fn close(&mut self) {
        let waited_ms = self.sent.elapsed().as_millis() as u64;
        for k in 0..self.ids.len() {
            if !self.done[k] {
                self.results[k] = Err(BusError::Timeout {
                    id: self.ids[k],
                    waited_ms,
                });
            }
        }
        self.phase = Phase::Done;
    }

    /// Copies the results into `out` (one slot per id asked) and goes idle.
    pub fn take(&mut self, out: &mut [Result<i32, BusError>]) -> Result<(), BusError> {
        if out.len() != self.ids.len() {
            return Err(BusError::BadRequest {
                detail: format!(
                    "{} result slots for a read of {} servos",
                    out.len(),
                    self.ids.len()
                ),
            });
        }
        for (o, r) in out.iter_mut().zip(self.results.iter_mut()) {
            *o = std::mem::replace(r, Ok(0));
        }
        self.phase = Phase::Idle;
        Ok(())
    }
}

/// The error for a poll with no read started.
pub(crate) fn none_pending() -> BusError {
    BusError::BadRequest {
        detail: "no read of present positions was started".into(),
    }
}
