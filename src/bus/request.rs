//! The request paths the Dynamixel and Feetech buses share, written once over a [`Dialect`]: a
//! request to one servo (send, wait for its status until a deadline, map its error byte), reads and
//! writes of registers, sync writes of goals and torque, and the sync read of present positions
//! whose replies are taken as they come (kept between a start and a poll), or one read per servo
//! where the protocol has no sync read.
//!
//! A [`Dialect`] is what a protocol does its own way: how requests are encoded, which frames are
//! status packets, what the error byte means and how a position is spelled. [`ProtocolBus`] is the
//! bus over any dialect; [`DynamixelBus`](super::dynamixel::DynamixelBus) and
//! [`FeetechBus`](super::feetech::FeetechBus) are it with theirs.

use super::link::{check_slots, index_ids, Link};
use super::pending::{none_pending, PendingRead, Phase};
use super::transport::Transport;
use super::wire::bytes_time;
use super::{BusError, ServoBus};
use crate::protocol::{Frame, Framing, ProtocolError};
use std::time::{Duration, Instant};

mod sealed {
    /// Only the dialects of this crate.
    pub trait Sealed {}
    impl Sealed for crate::bus::dynamixel::Dynamixel2 {}
    impl Sealed for crate::bus::feetech::Feetech {}
}

/// A status packet as a bus reads it, in either protocol.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StatusReply<'a> {
    pub id: u8,
    /// The error byte.
    pub error: u8,
    pub params: &'a [u8],
    /// Whether the servo flags a hardware error to be read from its registers (Dynamixel's alert
    /// bit).
    pub alert: bool,
}

impl<'a> StatusReply<'a> {
    /// The status of `id` with error byte `error`, parameters `params` and the `alert` flag.
    pub fn new(id: u8, error: u8, params: &'a [u8], alert: bool) -> Self {
        StatusReply {
            id,
            error,
            params,
            alert,
        }
    }
}

/// What an encoder gives: the packet is in the caller's buffer, or it cannot be encoded.
pub type Encoded = Result<(), ProtocolError>;

/// What a servo protocol does its own way on a bus: the encoding of requests, which frames are
/// status packets, the meaning of the error byte and the bytes of a position. Addresses are
/// `u16` here; a protocol with one-byte addresses takes the low byte.
pub trait Dialect: sealed::Sealed + Send {
    /// The packet framing of the protocol.
    type Framing: Framing + Send;
    /// Address of the present position register.
    const PRESENT_POSITION: u16;
    /// Bytes of the present position register.
    const POSITION_BYTES: u16;
    /// Address of the torque enable register (1 byte).
    const TORQUE_ENABLE: u16;

    /// Bytes of one status reply carrying `n` data bytes.
    fn status_bytes(n: usize) -> usize;
    /// `out` = a read of `length` bytes at `address` from `id`.
    fn read(out: &mut Vec<u8>, id: u8, address: u16, length: u16);
    /// `out` = a write of `data` at `address` to `id`.
    fn write(out: &mut Vec<u8>, id: u8, address: u16, data: &[u8]) -> Encoded;
    /// `out` = one sync read of `length` bytes at `address` from each of `ids`.
    fn sync_read(out: &mut Vec<u8>, address: u16, length: u16, ids: &[u8]) -> Encoded;
    /// `out` = one sync write of `N` bytes at `address`, `(id, data)` per servo.
    fn sync_write<const N: usize>(
        out: &mut Vec<u8>,
        address: u16,
        items: impl IntoIterator<Item = (u8, [u8; N])>,
    ) -> Encoded;
    /// `out` = one sync write of goal positions `(id, ticks)`.
    fn sync_write_goals(&self, out: &mut Vec<u8>, goals: &[(u8, i32)]) -> Encoded;
    /// The status packet in `frame`: `None` for a frame that is not one, an error for a status
    /// packet that is malformed.
    fn status(frame: Frame<'_>) -> Result<Option<StatusReply<'_>>, ProtocolError>;
    /// Whether `frame` is `request` itself, as a half-duplex adapter echoes it.
    fn is_echo(frame: &Frame<'_>, request: &[u8]) -> bool;
    /// The error that the error byte `error` of servo `id` reports, if any.
    fn refusal(id: u8, error: u8) -> Option<BusError>;
    /// A present position from its [`POSITION_BYTES`](Self::POSITION_BYTES) bytes.
    fn position(&self, bytes: &[u8]) -> i32;
    /// The time a request to one servo waits for its status beyond wire time, from the bus margin
    /// and the USB adapter's latency timer.
    fn reply_margin(margin: Duration, latency: Duration) -> Duration;
    /// What is done once a read of present positions is closed (the results are in `bus.pending`),
    /// e.g. reading the hardware error of the servos that flagged one. Nothing by default.
    fn finish_read<T: Transport>(_bus: &mut ProtocolBus<T, Self>)
    where
        Self: Sized,
    {
    }
}

/// A bus of servos speaking dialect `D` over transport `T`.
#[derive(Debug)]
pub struct ProtocolBus<T, D: Dialect> {
    pub(crate) link: Link<T, D::Framing>,
    pub(crate) dialect: D,
    /// The parameters of the last status taken by [`transact`](Self::transact).
    pub(crate) reply: Vec<u8>,
    pub(crate) pending: PendingRead,
    /// Whether present positions are read with one sync read, or one read per servo.
    pub(crate) sync_read: bool,
}

/// A request the protocol cannot encode.
fn request_error(e: ProtocolError) -> BusError {
    BusError::BadRequest {
        detail: e.to_string(),
    }
}

/// A reply of servo `id` with `got` bytes where a present position of `want` bytes belongs.
fn short_position(id: u8, want: u16, got: usize) -> BusError {
    BusError::Corrupt {
        id,
        detail: format!("expected {want} bytes of present position, got {got}"),
    }
}

impl<T: Transport, D: Dialect> ProtocolBus<T, D> {
    /// A bus on `transport`; `port` names it in errors, `baud` sets reply deadlines.
    pub(crate) fn with_dialect(
        transport: T,
        port: String,
        baud: u32,
        dialect: D,
        sync_read: bool,
    ) -> Self {
        ProtocolBus {
            link: Link::new(transport, port, baud),
            dialect,
            reply: Vec::with_capacity(256),
            pending: PendingRead::new(),
            sync_read,
        }
    }

    /// Sets the time allowed beyond wire time for replies (default [`super::DEFAULT_MARGIN`]).
    pub fn set_margin(&mut self, margin: Duration) {
        self.link.margin = margin;
    }

    /// Sets how long the USB adapter holds received bytes (its latency timer; 16 ms by default on
    /// FTDI chips), added to every reply deadline.
    pub fn set_adapter_latency(&mut self, latency: Duration) {
        self.link.latency = latency;
    }

    /// The same, by value.
    pub fn with_margin(mut self, margin: Duration) -> Self {
        self.set_margin(margin);
        self
    }

    /// The transport, e.g. to close it in a test.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.link.transport
    }

    /// The time a request to one servo waits for its status beyond wire time.
    pub(crate) fn reply_margin(&self) -> Duration {
        D::reply_margin(self.link.margin, self.link.latency)
    }

    /// Sends the request in `link.out` to servo `id` and waits for its status until `margin` past
    /// wire time; returns the error byte, with the parameters in `self.reply`.
    pub(crate) fn transact(
        &mut self,
        id: u8,
        expect: usize,
        margin: Duration,
    ) -> Result<u8, BusError> {
        if self.pending.phase == Phase::Waiting {
            // A request with a reply: the replies of the pending read are taken first.
            self.pump(None)?;
        }
        let sent = self.link.send()?;
        let bytes = self.link.out.len() + D::status_bytes(expect);
        let deadline = sent + bytes_time(bytes, self.link.baud) + margin;
        // A frame identical to our request is an adapter's echo, or a servo whose error byte
        // happens to equal the instruction: keep waiting for another, and take it only if none comes.
        let mut echo: Option<u8> = None;
        loop {
            while let Some(r) = self.link.decoder.next_frame() {
                match r {
                    Ok(f) if f.id == id => match D::status(f) {
                        Ok(Some(st)) => {
                            self.reply.clear();
                            self.reply.extend_from_slice(st.params);
                            if echo.is_none() && D::is_echo(&f, &self.link.out) {
                                echo = Some(st.error);
                                continue;
                            }
                            return Ok(st.error);
                        }
                        Ok(None) => {}
                        Err(e) => {
                            return Err(BusError::Corrupt {
                                id,
                                detail: e.to_string(),
                            })
                        }
                    },
                    Ok(_) => {}
                    Err(
                        e @ (ProtocolError::BadChecksum { id: got, .. }
                        | ProtocolError::BadLength { id: got, .. }),
                    ) if got == id => {
                        return Err(BusError::Corrupt {
                            id,
                            detail: e.to_string(),
                        });
                    }
                    Err(_) => {}
                }
            }
            if !self.link.fill(deadline)? && !self.link.decoder.give_up_pending() {
                return match echo {
                    Some(error) => Ok(error),
                    None => Err(BusError::Timeout {
                        id,
                        waited_ms: sent.elapsed().as_millis() as u64,
                    }),
                };
            }
        }
    }

    /// Reads `length` bytes at `address` of servo `id`.
    pub(crate) fn read_at(
        &mut self,
        id: u8,
        address: u16,
        length: u16,
    ) -> Result<Vec<u8>, BusError> {
        D::read(&mut self.link.out, id, address, length);
        let error = self.transact(id, length as usize, self.reply_margin())?;
        if let Some(e) = D::refusal(id, error) {
            return Err(e);
        }
        self.read_reply(id, address, length)
    }

    /// Reads `length` bytes at `address` of servo `id`, with its reply's error byte as it came
    /// (a servo with a hardware error still answers, and says so there).
    pub(crate) fn read_with_error(
        &mut self,
        id: u8,
        address: u16,
        length: u16,
    ) -> Result<(Vec<u8>, u8), BusError> {
        D::read(&mut self.link.out, id, address, length);
        let error = self.transact(id, length as usize, self.reply_margin())?;
        Ok((self.read_reply(id, address, length)?, error))
    }

    /// The data of the last reply, which must be the `length` bytes asked for at `address`.
    fn read_reply(&self, id: u8, address: u16, length: u16) -> Result<Vec<u8>, BusError> {
        if self.reply.len() != length as usize {
            return Err(BusError::Corrupt {
                id,
                detail: format!(
                    "asked for {length} bytes at {address}, got {}",
                    self.reply.len()
                ),
            });
        }
        Ok(self.reply.clone())
    }

    /// Writes `data` at `address` of servo `id` and waits for its acknowledgement.
    pub(crate) fn write_at(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), BusError> {
        D::write(&mut self.link.out, id, address, data).map_err(request_error)?;
        let error = self.transact(id, 0, self.reply_margin())?;
        match D::refusal(id, error) {
            None => Ok(()),
            Some(e) => Err(e),
        }
    }

    /// One read of present position per servo, each with its own deadline.
    fn read_each(&mut self, ids: &[u8], out: &mut [Result<i32, BusError>]) {
        let margin = self.reply_margin();
        let want = D::POSITION_BYTES;
        for (k, &id) in ids.iter().enumerate() {
            D::read(&mut self.link.out, id, D::PRESENT_POSITION, want);
            out[k] = match self.transact(id, want as usize, margin) {
                Ok(error) => match D::refusal(id, error) {
                    Some(e) => Err(e),
                    None if self.reply.len() == want as usize => {
                        Ok(self.dialect.position(&self.reply))
                    }
                    None => Err(short_position(id, want, self.reply.len())),
                },
                Err(e) => Err(e),
            };
        }
    }

    /// Sends one sync read of present positions of `ids` and starts waiting for the replies.
    fn start_read(&mut self, ids: &[u8]) -> Result<(), BusError> {
        let mut slot = [u8::MAX; 256];
        index_ids(ids.iter().copied(), &mut slot)?;
        self.pending.phase = Phase::Idle;
        let (address, length) = (D::PRESENT_POSITION, D::POSITION_BYTES);
        D::sync_read(&mut self.link.out, address, length, ids).map_err(request_error)?;
        let sent = self.link.send()?;
        let deadline = self.link.deadline(
            sent,
            ids.len() * D::status_bytes(D::POSITION_BYTES as usize),
        );
        self.pending.begin(ids, &slot, sent, deadline);
        Ok(())
    }

    /// The result a frame gives a pending read: the servo, its position or error, and its alert
    /// bit; `None` for a frame that is no reply.
    fn position_reply(
        dialect: &D,
        r: Result<Frame<'_>, ProtocolError>,
    ) -> Option<(u8, Result<i32, BusError>, bool)> {
        match r {
            Ok(f) => {
                let st = D::status(f).ok()??;
                let want = D::POSITION_BYTES;
                Some(match D::refusal(st.id, st.error) {
                    Some(e) => (st.id, Err(e), false),
                    None if st.params.len() != want as usize => (
                        st.id,
                        Err(short_position(st.id, want, st.params.len())),
                        false,
                    ),
                    None => (st.id, Ok(dialect.position(st.params)), st.alert),
                })
            }
            Err(
                e @ (ProtocolError::BadChecksum { id, .. } | ProtocolError::BadLength { id, .. }),
            ) => Some((
                id,
                Err(BusError::Corrupt {
                    id,
                    detail: e.to_string(),
                }),
                false,
            )),
            Err(_) => None,
        }
    }

    /// Takes the replies of the pending read as they come, until every servo has answered, its
    /// deadline passed (then `true`: the results are ready) or `until` (then `false`; `None`
    /// waits for the deadline).
    fn pump(&mut self, until: Option<Instant>) -> Result<bool, BusError> {
        if self.pending.phase == Phase::Done {
            return Ok(true);
        }
        loop {
            while self.pending.left > 0 {
                let Some(r) = self.link.decoder.next_frame() else {
                    break;
                };
                let Some((id, result, alert)) = Self::position_reply(&self.dialect, r) else {
                    continue;
                };
                self.pending.accept(id, result, alert);
            }
            if self.pending.left == 0 {
                break;
            }
            let deadline = self.pending.deadline;
            let stop = until.map_or(deadline, |u| u.min(deadline));
            if self.link.fill(stop)? {
                continue;
            }
            if Instant::now() < deadline {
                return Ok(false);
            }
            if !self.link.decoder.give_up_pending() {
                break;
            }
        }
        self.pending.close();
        D::finish_read(self);
        Ok(true)
    }

    /// Sends a request that has no reply, keeping the replies of a pending read.
    fn send_no_reply(&mut self) -> Result<(), BusError> {
        if self.pending.phase == Phase::Waiting {
            self.link.send_keep().map(|_| ())
        } else {
            self.link.send().map(|_| ())
        }
    }
}

impl<T: Transport, D: Dialect> ServoBus for ProtocolBus<T, D> {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        if goals.is_empty() {
            return Ok(());
        }
        index_ids(goals.iter().map(|g| g.0), &mut [0; 256])?;
        self.dialect
            .sync_write_goals(&mut self.link.out, goals)
            .map_err(request_error)?;
        self.send_no_reply()
    }

    fn read_positions(
        &mut self,
        ids: &[u8],
        out: &mut [Result<i32, BusError>],
    ) -> Result<(), BusError> {
        if !check_slots(ids, out)? {
            return Ok(());
        }
        if !self.sync_read {
            index_ids(ids.iter().copied(), &mut [0; 256])?;
            self.read_each(ids, out);
            return Ok(());
        }
        self.start_read(ids)?;
        self.pump(None)?;
        self.pending.take(out)
    }

    fn start_positions(&mut self, ids: &[u8]) -> Result<bool, BusError> {
        if !self.sync_read {
            return Ok(false);
        }
        self.start_read(ids)?;
        Ok(true)
    }

    fn poll_positions(
        &mut self,
        out: &mut [Result<i32, BusError>],
        wait: Duration,
    ) -> Result<bool, BusError> {
        if self.pending.phase == Phase::Idle {
            return Err(none_pending());
        }
        if !self.pump(Some(Instant::now() + wait))? {
            return Ok(false);
        }
        self.pending.take(out).map(|()| true)
    }

    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        if ids.is_empty() {
            return Ok(());
        }
        index_ids(ids.iter().copied(), &mut [0; 256])?;
        let items = ids.iter().map(|&id| (id, [on as u8]));
        D::sync_write(&mut self.link.out, D::TORQUE_ENABLE, items).map_err(request_error)?;
        self.send_no_reply()
    }
}
