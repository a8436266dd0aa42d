//! The host side of one request/reply exchange over a [`Transport`], shared by the Dynamixel and
//! Feetech buses: encode into a reused buffer, drop stale input, write, then read with a deadline.

use super::transport::Transport;
use super::wire::bytes_time;
use super::BusError;
use crate::protocol::{Decoder, Framing};
use std::time::{Duration, Instant};

/// Time allowed beyond the bytes' wire time for a reply (servo turnaround, USB adapter, OS).
pub const DEFAULT_MARGIN: Duration = Duration::from_millis(20);

#[derive(Debug)]
pub(crate) struct Link<T, F> {
    pub transport: T,
    pub port: String,
    pub baud: u32,
    pub margin: Duration,
    /// How long the USB adapter holds received bytes (its latency timer), added to every deadline.
    pub latency: Duration,
    pub decoder: Decoder<F>,
    /// The request being sent.
    pub out: Vec<u8>,
    rx: Vec<u8>,
}

impl<T: Transport, F: Framing> Link<T, F> {
    pub fn new(transport: T, port: String, baud: u32) -> Self {
        Link {
            transport,
            port,
            baud,
            margin: DEFAULT_MARGIN,
            latency: Duration::ZERO,
            decoder: Decoder::new(),
            out: Vec::with_capacity(1024),
            rx: vec![0; 1024],
        }
    }

    pub fn port_error(&self, e: std::io::Error) -> BusError {
        BusError::Port {
            port: self.port.clone(),
            detail: e.to_string(),
        }
    }

    /// Sends `out` after dropping any stale input. Returns the time it was sent.
    pub fn send(&mut self) -> Result<Instant, BusError> {
        self.decoder.clear();
        self.transport
            .discard_input()
            .map_err(|e| self.port_error(e))?;
        self.transport
            .write_all(&self.out)
            .map_err(|e| self.port_error(e))?;
        Ok(Instant::now())
    }

    /// Sends `out` and keeps what was received (the replies of a read still coming).
    pub fn send_keep(&mut self) -> Result<Instant, BusError> {
        self.transport
            .write_all(&self.out)
            .map_err(|e| self.port_error(e))?;
        Ok(Instant::now())
    }

    /// The deadline for `reply_bytes` of replies to the request just sent at `sent`.
    pub fn deadline(&self, sent: Instant, reply_bytes: usize) -> Instant {
        sent + bytes_time(self.out.len() + reply_bytes, self.baud) + self.margin + self.latency
    }

    /// Reads once into the decoder; `false` when the deadline passed with nothing read.
    pub fn fill(&mut self, deadline: Instant) -> Result<bool, BusError> {
        // Checked first, so a stream that never stops cannot keep a request waiting.
        if Instant::now() >= deadline {
            return Ok(false);
        }
        match self.transport.read(&mut self.rx, deadline) {
            Ok(0) => Ok(false),
            Ok(n) => {
                self.decoder.push(&self.rx[..n]);
                Ok(true)
            }
            Err(e) => Err(self.port_error(e)),
        }
    }
}

/// Checks that a read has one result slot per id; `Ok(false)` when there is nothing to read.
pub(crate) fn check_slots<T>(ids: &[u8], out: &[T]) -> Result<bool, BusError> {
    if ids.len() != out.len() {
        return Err(BusError::BadRequest {
            detail: format!("{} ids but {} result slots", ids.len(), out.len()),
        });
    }
    Ok(!ids.is_empty())
}

/// Checks a request's id list: no more than 253 servos, valid and unique ids. Fills `slot` with
/// id → index into `ids` (`u8::MAX` for ids not asked).
pub(crate) fn index_ids(
    ids: impl ExactSizeIterator<Item = u8>,
    slot: &mut [u8; 256],
) -> Result<(), BusError> {
    slot.fill(u8::MAX);
    if ids.len() > 253 {
        return Err(BusError::BadRequest {
            detail: format!("{} servos in one request, at most 253", ids.len()),
        });
    }
    for (k, id) in ids.enumerate() {
        if id > 252 {
            return Err(BusError::BadRequest {
                detail: format!("servo id {id} at position {k}: ids are 0..=252"),
            });
        }
        if slot[id as usize] != u8::MAX {
            return Err(BusError::BadRequest {
                detail: format!("servo id {id} appears twice in one request"),
            });
        }
        slot[id as usize] = k as u8;
    }
    Ok(())
}
