//! A [`ServoBus`] of Feetech STS (little-endian) or SCS (big-endian) servos (STS3215 memory table:
//! torque enable 40, goal position 42, present position 56, model number 3) over any [`Transport`].
//!
//! One control cycle is one sync write of goals and one sync read of present positions. A silent
//! servo is a [`BusError::Timeout`] in its slot, a bad checksum a [`BusError::Corrupt`], a non-zero
//! error byte a [`BusError::Hardware`] naming its bits. No allocation in a cycle without errors.

use super::link::{check_slots, index_ids, Link};
use super::pending::{none_pending, PendingRead, Phase};
use super::transport::Transport;
use super::wire::bytes_time;
use super::{BusError, Discover, PingInfo, ServoBus};
use crate::protocol::feetech::{self as ft, sts3215, Endian, FeetechFraming, Status};
use crate::protocol::ProtocolError;
use std::time::{Duration, Instant};

/// Bytes of one status reply carrying `n` data bytes.
const fn status_bytes(n: usize) -> usize {
    6 + n
}

/// Time allowed per id for a reply during a scan, beyond wire time.
pub const SCAN_MARGIN: Duration = Duration::from_millis(10);

/// A Feetech STS or SCS bus.
#[derive(Debug)]
pub struct FeetechBus<T> {
    link: Link<T, FeetechFraming>,
    endian: Endian,
    reply: Vec<u8>,
    scan_margin: Duration,
    sync_read: bool,
    pending: PendingRead,
}

fn request_error(e: ProtocolError) -> BusError {
    BusError::BadRequest {
        detail: e.to_string(),
    }
}

fn hardware(id: u8, bits: u8) -> BusError {
    BusError::Hardware {
        id,
        detail: ft::error::describe(bits),
    }
}

impl<T: Transport> FeetechBus<T> {
    /// A bus on `transport` with words in `endian` order (STS: little, SCS: big); `port` names it
    /// in errors, `baud` sets reply deadlines.
    pub fn new(transport: T, port: impl Into<String>, baud: u32, endian: Endian) -> Self {
        FeetechBus {
            link: Link::new(transport, port.into(), baud),
            endian,
            reply: Vec::with_capacity(256),
            scan_margin: SCAN_MARGIN,
            pending: PendingRead::new(),
            // SCS servos have no sync read (the vendor's SCSCL library reads them one by one).
            sync_read: endian == Endian::Little,
        }
    }

    /// Whether present positions are read with one sync read (the default for STS) or one read
    /// per servo (the default for SCS, which has no sync read).
    pub fn set_sync_read(&mut self, on: bool) {
        self.sync_read = on;
    }

    /// One read per servo, each with its own deadline.
    fn read_positions_one_by_one(&mut self, ids: &[u8], out: &mut [Result<i32, BusError>]) {
        let margin = self.link.margin;
        for (k, &id) in ids.iter().enumerate() {
            ft::read(&mut self.link.out, id, sts3215::PRESENT_POSITION, 2);
            out[k] = match self.transact(id, 2, margin) {
                Ok(0) if self.reply.len() == 2 => {
                    Ok(self.endian.position([self.reply[0], self.reply[1]]))
                }
                Ok(0) => Err(BusError::Corrupt {
                    id,
                    detail: format!(
                        "expected 2 bytes of present position, got {}",
                        self.reply.len()
                    ),
                }),
                Ok(bits) => Err(hardware(id, bits)),
                Err(e) => Err(e),
            };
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

    /// Sets the time a scan waits for each id beyond wire time (default [`SCAN_MARGIN`]).
    pub fn set_scan_margin(&mut self, margin: Duration) {
        self.scan_margin = margin;
    }

    /// The transport, e.g. to close it in a test.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.link.transport
    }

    /// Sends the request in `link.out` to servo `id` and waits for its status until `margin` past
    /// wire time; returns the error byte, with the parameters in `self.reply`.
    fn transact(&mut self, id: u8, expect: usize, margin: Duration) -> Result<u8, BusError> {
        if self.pending.phase == Phase::Waiting {
            // A request with a reply: the replies of the pending read are taken first.
            self.pump(None)?;
        }
        let sent = self.link.send()?;
        let deadline =
            sent + bytes_time(self.link.out.len() + status_bytes(expect), self.link.baud) + margin;
        // A frame identical to our request is an adapter's echo, or a servo whose error byte
        // happens to equal the instruction: keep waiting for another, and take it only if none comes.
        let mut echo: Option<u8> = None;
        loop {
            while let Some(r) = self.link.decoder.next_frame() {
                match r {
                    Ok(f) if f.id == id => {
                        let out = &self.link.out;
                        let is_echo = f.instruction == out[4] && f.params == &out[5..out.len() - 1];
                        self.reply.clear();
                        self.reply.extend_from_slice(f.params);
                        if is_echo && echo.is_none() {
                            echo = Some(f.instruction);
                            continue;
                        }
                        return Ok(Status::from_frame(f).error);
                    }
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
    pub fn read(&mut self, id: u8, address: u8, length: u8) -> Result<Vec<u8>, BusError> {
        match self.read_with_status(id, address, length)? {
            (_, bits @ 1..) => Err(hardware(id, bits)),
            (data, 0) => Ok(data),
        }
    }

    /// Reads `length` bytes at `address` of servo `id`, with the error byte of its reply: a servo
    /// with a hardware error (overload, voltage, heat) still answers the read, and says so there.
    pub fn read_with_status(
        &mut self,
        id: u8,
        address: u8,
        length: u8,
    ) -> Result<(Vec<u8>, u8), BusError> {
        ft::read(&mut self.link.out, id, address, length);
        let error = self.transact(id, length as usize, self.link.margin)?;
        if self.reply.len() != length as usize {
            return Err(BusError::Corrupt {
                id,
                detail: format!(
                    "asked for {length} bytes at {address}, got {}",
                    self.reply.len()
                ),
            });
        }
        Ok((self.reply.clone(), error))
    }

    /// Writes `data` at `address` of servo `id` and waits for its acknowledgement.
    pub fn write(&mut self, id: u8, address: u8, data: &[u8]) -> Result<(), BusError> {
        ft::write(&mut self.link.out, id, address, data).map_err(request_error)?;
        match self.transact(id, 0, self.link.margin)? {
            0 => Ok(()),
            bits => Err(hardware(id, bits)),
        }
    }

    /// Sends one sync read of present positions of `ids` and starts waiting for the replies.
    fn start_read(&mut self, ids: &[u8]) -> Result<(), BusError> {
        let mut slot = [u8::MAX; 256];
        index_ids(ids.iter().copied(), &mut slot)?;
        self.pending.phase = Phase::Idle;
        ft::sync_read(&mut self.link.out, sts3215::PRESENT_POSITION, 2, ids)
            .map_err(request_error)?;
        let sent = self.link.send()?;
        let deadline = self.link.deadline(sent, ids.len() * status_bytes(2));
        self.pending.begin(ids, &slot, sent, deadline);
        Ok(())
    }

    /// Takes the replies of the pending read as they come (see the Dynamixel bus's `pump`).
    fn pump(&mut self, until: Option<Instant>) -> Result<bool, BusError> {
        if self.pending.phase == Phase::Done {
            return Ok(true);
        }
        let endian = self.endian;
        loop {
            while self.pending.left > 0 {
                let Some(r) = self.link.decoder.next_frame() else {
                    break;
                };
                let (id, result) = match r {
                    Ok(f) => {
                        let st = Status::from_frame(f);
                        if st.error != 0 {
                            (st.id, Err(hardware(st.id, st.error)))
                        } else if st.params.len() != 2 {
                            let detail = format!(
                                "expected 2 bytes of present position, got {}",
                                st.params.len()
                            );
                            (st.id, Err(BusError::Corrupt { id: st.id, detail }))
                        } else {
                            (st.id, Ok(endian.position([st.params[0], st.params[1]])))
                        }
                    }
                    Err(
                        e @ (ProtocolError::BadChecksum { id, .. }
                        | ProtocolError::BadLength { id, .. }),
                    ) => (
                        id,
                        Err(BusError::Corrupt {
                            id,
                            detail: e.to_string(),
                        }),
                    ),
                    Err(_) => continue,
                };
                self.pending.accept(id, result, false);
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

    fn ping_with(&mut self, id: u8, margin: Duration) -> Result<PingInfo, BusError> {
        ft::ping(&mut self.link.out, id);
        self.transact(id, 0, margin)?;
        // As the official SDK does: the model number is a read after the ping. A hardware error
        // in the error byte does not hide the servo.
        ft::read(&mut self.link.out, id, sts3215::MODEL, 2);
        self.transact(id, 2, margin)?;
        let model = match self.reply[..] {
            [a, b] => self.endian.read([a, b]),
            _ => {
                return Err(BusError::Corrupt {
                    id,
                    detail: format!(
                        "model number read gave {} bytes, expected 2",
                        self.reply.len()
                    ),
                })
            }
        };
        ft::read(&mut self.link.out, id, sts3215::FIRMWARE_MAJOR, 1);
        let firmware = match self.transact(id, 1, margin) {
            Ok(_) if self.reply.len() == 1 => Some(self.reply[0]),
            _ => None,
        };
        Ok(PingInfo {
            id,
            model,
            firmware,
        })
    }
}

impl<T: Transport> ServoBus for FeetechBus<T> {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        if goals.is_empty() {
            return Ok(());
        }
        index_ids(goals.iter().map(|g| g.0), &mut [0; 256])?;
        let endian = self.endian;
        ft::sync_write(
            &mut self.link.out,
            sts3215::GOAL_POSITION,
            goals.iter().map(|&(id, g)| (id, endian.position_word(g))),
        )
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
            self.read_positions_one_by_one(ids, out);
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
        ft::sync_write(
            &mut self.link.out,
            sts3215::TORQUE_ENABLE,
            ids.iter().map(|&id| (id, [on as u8])),
        )
        .map_err(request_error)?;
        self.send_no_reply()
    }
}

impl<T: Transport> Discover for FeetechBus<T> {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        self.ping_with(id, self.link.margin)
    }

    /// Pings every id 0..=252 in turn (a Feetech broadcast ping makes every servo answer at once).
    fn scan(&mut self) -> Result<Vec<PingInfo>, BusError> {
        self.scan_ids(0..=252)
    }
}

impl<T: Transport> FeetechBus<T> {
    /// Pings `ids` in turn, each waiting the scan margin beyond wire time; the servos that answer,
    /// by ascending id.
    pub fn scan_ids(
        &mut self,
        ids: impl IntoIterator<Item = u8>,
    ) -> Result<Vec<PingInfo>, BusError> {
        let mut found = Vec::new();
        let started = Instant::now();
        for id in ids {
            if id > 252 {
                continue;
            }
            match self.ping_with(id, self.scan_margin) {
                Ok(p) => found.push(p),
                Err(e) if e.is_recoverable() => {}
                Err(e) => return Err(e),
            }
        }
        found.sort_by_key(|p| p.id);
        found.dedup_by_key(|p| p.id);
        tracing::debug!(
            elapsed_ms = started.elapsed().as_millis() as u64,
            "feetech scan done"
        );
        Ok(found)
    }

    /// One broadcast ping (every servo answers; meant for a bus with one servo, or few), then the
    /// model number and firmware of each servo that answered; by ascending id.
    pub fn ping_broadcast(&mut self) -> Result<Vec<PingInfo>, BusError> {
        ft::ping(&mut self.link.out, ft::BROADCAST);
        let sent = self.link.send()?;
        let deadline = self.link.deadline(sent, 253 * status_bytes(0)) + self.scan_margin;
        let mut ids: Vec<u8> = Vec::new();
        loop {
            while let Some(r) = self.link.decoder.next_frame() {
                if let Ok(f) = r {
                    if f.id <= 252 && !ids.contains(&f.id) {
                        ids.push(f.id);
                    }
                }
            }
            if !self.link.fill(deadline)? && !self.link.decoder.give_up_pending() {
                break;
            }
        }
        ids.sort_unstable();
        let margin = self.scan_margin;
        let mut found = Vec::with_capacity(ids.len());
        for id in ids {
            match self.ping_with(id, margin) {
                Ok(p) => found.push(p),
                Err(e) if e.is_recoverable() => {}
                Err(e) => return Err(e),
            }
        }
        Ok(found)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::fake::{FakeServoSet, Fault, Hazard};
    use crate::bus::Protocol;

    #[test]
    fn sts_and_scs_cycles_with_per_servo_results() {
        for (protocol, endian) in [
            (Protocol::FeetechSts, Endian::Little),
            (Protocol::FeetechScs, Endian::Big),
        ] {
            let set = FakeServoSet::new(protocol, 1..=4);
            set.set_time_constant(Duration::ZERO);
            let (t, _server) = set.connect();
            let mut b = FeetechBus::new(t, "memory", 1_000_000, endian)
                .with_margin(Duration::from_millis(100));
            b.set_torque(&[1, 2, 3, 4], true).unwrap();
            b.write_goals(&[(1, 100), (2, 200), (3, 300), (4, 400)])
                .unwrap();
            set.set_fault(2, Fault::Silent);
            set.set_fault(3, Fault::Corrupt);
            set.set_fault(4, Fault::Hardware(Hazard::Overheating));
            b.set_margin(Duration::from_millis(150));
            let mut out = vec![Ok(0); 4];
            b.read_positions(&[1, 2, 3, 4], &mut out).unwrap();
            assert_eq!(out[0], Ok(100), "{protocol:?}");
            assert!(
                matches!(out[1], Err(BusError::Timeout { id: 2, .. })),
                "{:?}",
                out[1]
            );
            assert!(
                matches!(out[2], Err(BusError::Corrupt { id: 3, .. })),
                "{:?}",
                out[2]
            );
            assert_eq!(
                out[3],
                Err(BusError::Hardware {
                    id: 4,
                    detail: "overheating".into()
                })
            );
        }
    }

    #[test]
    fn scs_reads_one_servo_at_a_time_and_sts_syncs() {
        for (protocol, endian, want) in [
            (Protocol::FeetechScs, Endian::Big, ft::instruction::READ),
            (
                Protocol::FeetechSts,
                Endian::Little,
                ft::instruction::SYNC_READ,
            ),
        ] {
            let set = FakeServoSet::new(protocol, [1, 2]);
            let (t, _server) = set.connect();
            let mut b = FeetechBus::new(t, "memory", 1_000_000, endian)
                .with_margin(Duration::from_millis(150));
            let mut out = vec![Ok(0); 2];
            b.read_positions(&[1, 2], &mut out).unwrap();
            assert_eq!(out, vec![Ok(2048), Ok(2048)]);
            let got: Vec<u8> = set.received().iter().map(|r| r.instruction).collect();
            assert!(
                !got.is_empty() && got.iter().all(|&i| i == want),
                "{protocol:?}: {got:?}"
            );
        }
    }

    #[test]
    fn ping_reads_the_model_and_scan_lists_who_answers() {
        let set = FakeServoSet::new(Protocol::FeetechSts, [2, 5]);
        set.set_fault(5, Fault::Hardware(Hazard::Overload));
        let (t, _server) = set.connect();
        let mut b = FeetechBus::new(t, "memory", 1_000_000, Endian::Little)
            .with_margin(Duration::from_millis(100));
        b.set_scan_margin(Duration::from_millis(100));
        assert_eq!(
            b.ping(2).unwrap(),
            PingInfo {
                id: 2,
                model: 777,
                firmware: Some(3)
            }
        );
        let found = b.scan_ids(0..=6).unwrap();
        assert_eq!(
            found.iter().map(|p| (p.id, p.model)).collect::<Vec<_>>(),
            vec![(2, 777), (5, 777)]
        );
        b.write(2, sts3215::GOAL_POSITION, &[0x00, 0x04]).unwrap();
        assert_eq!(set.goal(2), Some(1024));
        assert_eq!(
            b.read(2, sts3215::GOAL_POSITION, 2).unwrap(),
            vec![0x00, 0x04]
        );
    }
}

#[cfg(test)]
mod echo_tests {
    use super::*;
    use crate::bus::fake::{FakeServoSet, Fault, Hazard};
    use crate::bus::transport::MemoryTransport;
    use crate::bus::Protocol;
    use std::io;

    /// A half-duplex adapter that echoes every byte sent, in front of a fake servo set.
    struct Echo {
        inner: MemoryTransport,
        echo: Vec<u8>,
    }

    impl Transport for Echo {
        fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
            self.echo.extend_from_slice(bytes);
            self.inner.write_all(bytes)
        }
        fn read(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
            if self.echo.is_empty() {
                return self.inner.read(buf, deadline);
            }
            let n = buf.len().min(self.echo.len());
            buf[..n].copy_from_slice(&self.echo[..n]);
            self.echo.drain(..n);
            Ok(n)
        }
        fn discard_input(&mut self) -> io::Result<()> {
            self.echo.clear();
            self.inner.discard_input()
        }
    }

    #[test]
    fn an_echoing_adapter_is_not_taken_for_the_servo() {
        let set = FakeServoSet::new(Protocol::FeetechSts, [1]);
        set.set_time_constant(Duration::ZERO);
        let (t, _server) = set.connect();
        let mut b = FeetechBus::new(
            Echo {
                inner: t,
                echo: Vec::new(),
            },
            "echo",
            1_000_000,
            Endian::Little,
        )
        .with_margin(Duration::from_millis(200));
        assert_eq!(b.ping(1).unwrap().model, 777);
        b.write(1, sts3215::TORQUE_ENABLE, &[1]).unwrap();
        b.write_goals(&[(1, 1500)]).unwrap();
        let mut out = [Ok(0)];
        b.read_positions(&[1], &mut out).unwrap();
        assert_eq!(out[0], Ok(1500));
    }

    #[test]
    fn a_voltage_error_reply_to_a_ping_looks_like_an_echo_and_is_still_taken() {
        let set = FakeServoSet::new(Protocol::FeetechSts, [1]);
        set.set_fault(1, Fault::Hardware(Hazard::Voltage));
        let (t, _server) = set.connect();
        let mut b = FeetechBus::new(t, "memory", 1_000_000, Endian::Little)
            .with_margin(Duration::from_millis(100));
        assert_eq!(b.ping(1).unwrap().model, 777);
    }
}
