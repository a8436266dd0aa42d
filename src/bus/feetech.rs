//! A [`ServoBus`](super::ServoBus) of Feetech STS (little-endian) or SCS (big-endian) servos
//! (STS3215 memory table: torque enable 40, goal position 42, present position 56, model number 3)
//! over any [`Transport`].
//!
//! One control cycle is one sync write of goals and one sync read of present positions. A silent
//! servo is a [`BusError::Timeout`] in its slot, a bad checksum a [`BusError::Corrupt`], a non-zero
//! error byte a [`BusError::Hardware`] naming its bits. No allocation in a cycle without errors.
//! The request paths are those of [`super::request`]; this is the Feetech [`Dialect`].

use super::request::{Dialect, Encoded, ProtocolBus, StatusReply};
use super::transport::Transport;
use super::{BusError, Discover, PingInfo};
use crate::protocol::feetech::{self as ft, sts3215, Endian, FeetechFraming, Status};
use crate::protocol::{Frame, ProtocolError};
use std::time::{Duration, Instant};

/// Bytes of one status reply carrying `n` data bytes.
const fn status_bytes(n: usize) -> usize {
    6 + n
}

/// Time allowed per id for a reply during a scan, beyond wire time.
pub const SCAN_MARGIN: Duration = Duration::from_millis(10);

/// A Feetech STS or SCS bus.
pub type FeetechBus<T> = ProtocolBus<T, Feetech>;

/// The Feetech STS/SCS [`Dialect`]: every frame from a servo is a status packet whose error byte
/// holds hardware error bits; positions are 2 bytes in the bus's word order. It also keeps the time
/// a scan waits for each id.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Feetech {
    endian: Endian,
    scan_margin: Duration,
}

fn hardware(id: u8, bits: u8) -> BusError {
    BusError::Hardware {
        id,
        detail: ft::error::describe(bits),
    }
}

/// Feetech addresses and lengths are one byte; the buses' own methods take them as such.
fn byte(v: u16) -> u8 {
    v as u8
}

impl Dialect for Feetech {
    type Framing = FeetechFraming;
    const PRESENT_POSITION: u16 = sts3215::PRESENT_POSITION as u16;
    const POSITION_BYTES: u16 = 2;
    const TORQUE_ENABLE: u16 = sts3215::TORQUE_ENABLE as u16;

    fn status_bytes(n: usize) -> usize {
        status_bytes(n)
    }

    fn read(out: &mut Vec<u8>, id: u8, address: u16, length: u16) {
        ft::read(out, id, byte(address), byte(length));
    }

    fn write(out: &mut Vec<u8>, id: u8, address: u16, data: &[u8]) -> Encoded {
        ft::write(out, id, byte(address), data)
    }

    fn sync_read(out: &mut Vec<u8>, address: u16, length: u16, ids: &[u8]) -> Encoded {
        ft::sync_read(out, byte(address), byte(length), ids)
    }

    fn sync_write<const N: usize>(
        out: &mut Vec<u8>,
        address: u16,
        items: impl IntoIterator<Item = (u8, [u8; N])>,
    ) -> Encoded {
        ft::sync_write(out, byte(address), items)
    }

    fn sync_write_goals(&self, out: &mut Vec<u8>, goals: &[(u8, i32)]) -> Encoded {
        let endian = self.endian;
        let goals = goals.iter().map(|&(id, g)| (id, endian.position_word(g)));
        ft::sync_write(out, sts3215::GOAL_POSITION, goals)
    }

    /// Feetech status packets are told from instructions only by who sent them: every frame reads
    /// as one.
    fn status(frame: Frame<'_>) -> Result<Option<StatusReply<'_>>, ProtocolError> {
        let st = Status::from_frame(frame);
        Ok(Some(StatusReply::new(st.id, st.error, st.params, false)))
    }

    /// The frame has the request's instruction and parameters.
    fn is_echo(f: &Frame<'_>, out: &[u8]) -> bool {
        f.instruction == out[4] && f.params == &out[5..out.len() - 1]
    }

    /// Any error bit is a hardware error.
    fn refusal(id: u8, error: u8) -> Option<BusError> {
        match error {
            0 => None,
            bits => Some(hardware(id, bits)),
        }
    }

    fn position(&self, b: &[u8]) -> i32 {
        self.endian.position([b[0], b[1]])
    }

    /// The margin, plus the adapter's latency timer.
    fn reply_margin(margin: Duration, latency: Duration) -> Duration {
        margin + latency
    }
}

impl<T: Transport> FeetechBus<T> {
    /// A bus on `transport` with words in `endian` order (STS: little, SCS: big); `port` names it
    /// in errors, `baud` sets reply deadlines.
    pub fn new(transport: T, port: impl Into<String>, baud: u32, endian: Endian) -> Self {
        let dialect = Feetech {
            endian,
            scan_margin: SCAN_MARGIN,
        };
        // SCS servos have no sync read (the vendor's SCSCL library reads them one by one).
        ProtocolBus::with_dialect(
            transport,
            port.into(),
            baud,
            dialect,
            endian == Endian::Little,
        )
    }

    /// Whether present positions are read with one sync read (the default for STS) or one read
    /// per servo (the default for SCS, which has no sync read).
    pub fn set_sync_read(&mut self, on: bool) {
        self.sync_read = on;
    }

    /// Sets the time a scan waits for each id beyond wire time (default [`SCAN_MARGIN`]).
    pub fn set_scan_margin(&mut self, margin: Duration) {
        self.dialect.scan_margin = margin;
    }

    /// How long a scan waits for each id beyond wire time: its margin and the adapter's latency
    /// timer (a USB adapter holds the reply that long).
    fn scan_wait(&self) -> Duration {
        self.dialect.scan_margin + self.link.latency
    }

    /// Reads `length` bytes at `address` of servo `id`.
    pub fn read(&mut self, id: u8, address: u8, length: u8) -> Result<Vec<u8>, BusError> {
        self.read_at(id, address.into(), length.into())
    }

    /// Reads `length` bytes at `address` of servo `id`, with the error byte of its reply: a servo
    /// with a hardware error (overload, voltage, heat) still answers the read, and says so there.
    pub fn read_with_status(
        &mut self,
        id: u8,
        address: u8,
        length: u8,
    ) -> Result<(Vec<u8>, u8), BusError> {
        self.read_with_error(id, address.into(), length.into())
    }

    /// Writes `data` at `address` of servo `id` and waits for its acknowledgement.
    pub fn write(&mut self, id: u8, address: u8, data: &[u8]) -> Result<(), BusError> {
        self.write_at(id, address.into(), data)
    }

    /// Pings `id`, then reads its model number and firmware, each reply waited for `margin`
    /// beyond wire time.
    fn ping_with(&mut self, id: u8, margin: Duration) -> Result<PingInfo, BusError> {
        ft::ping(&mut self.link.out, id);
        self.transact(id, 0, margin)?;
        // As the official SDK does: the model number is a read after the ping. A hardware error
        // in the error byte does not hide the servo.
        ft::read(&mut self.link.out, id, sts3215::MODEL, 2);
        self.transact(id, 2, margin)?;
        let model = match self.reply[..] {
            [a, b] => self.dialect.endian.read([a, b]),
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

impl<T: Transport> Discover for FeetechBus<T> {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        self.ping_with(id, self.reply_margin())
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
            match self.ping_with(id, self.scan_wait()) {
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
        let deadline = self.link.deadline(sent, 253 * status_bytes(0)) + self.scan_wait();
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
        let margin = self.scan_wait();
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
    use crate::bus::{Protocol, ServoBus};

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
    use crate::bus::{Protocol, ServoBus};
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
