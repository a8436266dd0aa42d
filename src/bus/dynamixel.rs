//! A [`ServoBus`](super::ServoBus) of Dynamixel Protocol 2.0 servos (X series control table:
//! torque enable 64, hardware error status 70, goal position 116, present position 132) over any
//! [`Transport`].
//!
//! One control cycle is one sync write of goals and one sync read of present positions. Each
//! servo's result stands alone: a silent servo is a [`BusError::Timeout`] in its slot, a bad CRC a
//! [`BusError::Corrupt`], the alert bit a [`BusError::Hardware`] naming the bits of its Hardware
//! Error Status register (read right after the sync read). No allocation in a cycle without errors.
//! The request paths are those of [`super::request`]; this is the Dynamixel [`Dialect`].

use super::request::{Dialect, Encoded, ProtocolBus, StatusReply};
use super::transport::Transport;
use super::{BusError, Discover, PingInfo};
use crate::protocol::dynamixel::{self as dxl, xm430, DynamixelFraming, Status};
use crate::protocol::{Frame, ProtocolError};
use std::time::{Duration, Instant};

/// Bytes of one status reply carrying `n` data bytes.
const fn status_bytes(n: usize) -> usize {
    11 + n
}

/// A Dynamixel 2.0 bus.
pub type DynamixelBus<T> = ProtocolBus<T, Dynamixel2>;

/// The Dynamixel Protocol 2.0 [`Dialect`]: status packets carry instruction 0x55, an error
/// number and the alert bit; positions are 4 bytes, little-endian.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Dynamixel2;

fn refused(id: u8, number: u8) -> BusError {
    let detail = format!("error number {number} ({})", dxl::error::describe(number));
    if number == dxl::error::CRC {
        BusError::Corrupt { id, detail }
    } else {
        BusError::Rejected { id, detail }
    }
}

impl Dialect for Dynamixel2 {
    type Framing = DynamixelFraming;
    const PRESENT_POSITION: u16 = xm430::PRESENT_POSITION;
    const POSITION_BYTES: u16 = 4;
    const TORQUE_ENABLE: u16 = xm430::TORQUE_ENABLE;

    fn status_bytes(n: usize) -> usize {
        status_bytes(n)
    }

    fn read(out: &mut Vec<u8>, id: u8, address: u16, length: u16) {
        dxl::read(out, id, address, length);
    }

    fn write(out: &mut Vec<u8>, id: u8, address: u16, data: &[u8]) -> Encoded {
        dxl::write(out, id, address, data)
    }

    fn sync_read(out: &mut Vec<u8>, address: u16, length: u16, ids: &[u8]) -> Encoded {
        dxl::sync_read(out, address, length, ids)
    }

    fn sync_write<const N: usize>(
        out: &mut Vec<u8>,
        address: u16,
        items: impl IntoIterator<Item = (u8, [u8; N])>,
    ) -> Encoded {
        dxl::sync_write(out, address, items)
    }

    fn sync_write_goals(&self, out: &mut Vec<u8>, goals: &[(u8, i32)]) -> Encoded {
        let goals = goals.iter().map(|&(id, g)| (id, g.to_le_bytes()));
        dxl::sync_write(out, xm430::GOAL_POSITION, goals)
    }

    /// Only a frame with the status instruction is a status packet.
    fn status(frame: Frame<'_>) -> Result<Option<StatusReply<'_>>, ProtocolError> {
        if frame.instruction != dxl::instruction::STATUS {
            return Ok(None);
        }
        let st = Status::from_frame(frame)?;
        let alert = st.alert();
        Ok(Some(StatusReply::new(st.id, st.error, st.params, alert)))
    }

    /// An echoed request is no status packet, so it is never taken for a reply.
    fn is_echo(_frame: &Frame<'_>, _request: &[u8]) -> bool {
        false
    }

    /// The error number (the alert bit aside): a refused instruction, or a corrupted one.
    fn refusal(id: u8, error: u8) -> Option<BusError> {
        match error & !dxl::error::ALERT {
            0 => None,
            number => Some(refused(id, number)),
        }
    }

    fn position(&self, b: &[u8]) -> i32 {
        i32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }

    /// The margin, plus the adapter's latency timer.
    fn reply_margin(margin: Duration, latency: Duration) -> Duration {
        margin + latency
    }

    /// Each servo whose reply carried the alert bit gets a [`BusError::Hardware`] naming what its
    /// Hardware Error Status register says.
    fn finish_read<T: Transport>(bus: &mut DynamixelBus<T>) {
        for k in 0..bus.pending.ids.len() {
            if bus.pending.alert[k] {
                let id = bus.pending.ids[k];
                bus.pending.results[k] = Err(BusError::Hardware {
                    id,
                    detail: bus.hardware_detail(id),
                });
            }
        }
    }
}

impl<T: Transport> DynamixelBus<T> {
    /// A bus on `transport`; `port` names it in errors, `baud` sets reply deadlines.
    pub fn new(transport: T, port: impl Into<String>, baud: u32) -> Self {
        ProtocolBus::with_dialect(transport, port.into(), baud, Dynamixel2, true)
    }

    /// Reads `length` bytes at `address` of servo `id`.
    pub fn read(&mut self, id: u8, address: u16, length: u16) -> Result<Vec<u8>, BusError> {
        self.read_at(id, address, length)
    }

    /// Writes `data` at `address` of servo `id` and waits for its acknowledgement.
    pub fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), BusError> {
        self.write_at(id, address, data)
    }

    /// Reboots servo `id` (clears a hardware error; torque comes back off).
    pub fn reboot(&mut self, id: u8) -> Result<(), BusError> {
        dxl::reboot(&mut self.link.out, id);
        self.transact(id, 0, self.reply_margin()).map(|_| ())
    }

    /// What the Hardware Error Status register of `id` says.
    fn hardware_detail(&mut self, id: u8) -> String {
        match self.read(id, xm430::HARDWARE_ERROR, 1) {
            Ok(b) => xm430::hardware::describe(b[0]),
            Err(e) => format!("alert bit set; hardware error status unreadable ({e})"),
        }
    }
}

impl<T: Transport> Discover for DynamixelBus<T> {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        dxl::ping(&mut self.link.out, id);
        let error = self.transact(id, 3, self.reply_margin())?;
        if let Some(e) = Dynamixel2::refusal(id, error) {
            return Err(e);
        }
        match self.reply[..] {
            [lo, hi, fw] => Ok(PingInfo {
                id,
                model: u16::from_le_bytes([lo, hi]),
                firmware: Some(fw),
            }),
            _ => Err(BusError::Corrupt {
                id,
                detail: format!(
                    "ping reply with {} parameters, expected 3",
                    self.reply.len()
                ),
            }),
        }
    }

    /// A broadcast ping; every servo answers in turn within the deadline for 253 replies.
    fn scan(&mut self) -> Result<Vec<PingInfo>, BusError> {
        dxl::ping(&mut self.link.out, dxl::BROADCAST);
        let sent = self.link.send()?;
        let deadline = self.link.deadline(sent, 253 * status_bytes(3));
        let mut found: Vec<PingInfo> = Vec::new();
        loop {
            while let Some(r) = self.link.decoder.next_frame() {
                if let Ok(f) = r {
                    if let Ok(st) = Status::from_frame(f) {
                        if let [lo, hi, fw] = st.params[..] {
                            if !found.iter().any(|p| p.id == st.id) {
                                found.push(PingInfo {
                                    id: st.id,
                                    model: u16::from_le_bytes([lo, hi]),
                                    firmware: Some(fw),
                                });
                            }
                        }
                    }
                }
            }
            if Instant::now() >= deadline
                || (!self.link.fill(deadline)? && !self.link.decoder.give_up_pending())
            {
                break;
            }
        }
        found.sort_by_key(|p| p.id);
        Ok(found)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::fake::{FakeServoSet, Fault, Hazard};
    use crate::bus::{Protocol, ServoBus};

    fn bus(
        set: &FakeServoSet,
    ) -> (
        DynamixelBus<crate::bus::transport::MemoryTransport>,
        crate::bus::fake::FakeServer,
    ) {
        let (t, server) = set.connect();
        (
            DynamixelBus::new(t, "memory", 1_000_000).with_margin(Duration::from_millis(200)),
            server,
        )
    }

    #[test]
    fn writes_goals_and_reads_them_back() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=3);
        set.set_time_constant(Duration::ZERO);
        let (mut b, _server) = bus(&set);
        b.set_torque(&[1, 2, 3], true).unwrap();
        b.write_goals(&[(1, 1000), (2, 2000), (3, -3000)]).unwrap();
        let mut out = vec![Ok(0); 3];
        b.read_positions(&[3, 1, 2], &mut out).unwrap();
        assert_eq!(out, vec![Ok(-3000), Ok(1000), Ok(2000)]);
        assert_eq!(
            set.goals()
                .iter()
                .map(|g| (g.id, g.goal))
                .collect::<Vec<_>>(),
            vec![(1, 1000), (2, 2000), (3, -3000)]
        );
    }

    #[test]
    fn each_servo_gets_its_own_result() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=4);
        set.set_fault(2, Fault::Silent);
        set.set_fault(3, Fault::Corrupt);
        set.set_fault(4, Fault::Hardware(Hazard::Overload));
        let (mut b, _server) = bus(&set);
        b.set_margin(Duration::from_millis(150));
        let mut out = vec![Ok(0); 4];
        b.read_positions(&[1, 2, 3, 4], &mut out).unwrap();
        assert_eq!(out[0], Ok(2048));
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
        match &out[3] {
            Err(BusError::Hardware { id: 4, detail }) => assert_eq!(detail, "overload"),
            other => panic!("{other:?}"),
        }
        assert!(out[1].as_ref().unwrap_err().is_recoverable());
        assert!(out[2].as_ref().unwrap_err().is_recoverable());
        assert!(!out[3].as_ref().unwrap_err().is_recoverable());
    }

    #[test]
    fn ping_scan_read_write_reboot() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [3, 7, 9]);
        let (mut b, _server) = bus(&set);
        assert_eq!(
            b.ping(7).unwrap(),
            PingInfo {
                id: 7,
                model: 1020,
                firmware: Some(52)
            }
        );
        assert_eq!(
            b.scan().unwrap().iter().map(|p| p.id).collect::<Vec<_>>(),
            vec![3, 7, 9]
        );
        b.write(9, xm430::LED, &[1]).unwrap();
        assert_eq!(b.read(9, xm430::LED, 1).unwrap(), vec![1]);
        assert_eq!(set.register(9, xm430::LED as usize), Some(1));
        assert!(matches!(
            b.read(9, 250, 10),
            Err(BusError::Rejected { id: 9, .. })
        ));
        set.set_fault(3, Fault::Hardware(Hazard::Voltage));
        b.reboot(3).unwrap();
        assert_eq!(set.fault(3), Some(Fault::None));
        b.set_margin(Duration::from_millis(10));
        assert!(matches!(b.ping(4), Err(BusError::Timeout { id: 4, .. })));
    }

    #[test]
    fn rejects_bad_requests_without_sending() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1]);
        let (mut b, _server) = bus(&set);
        let mut out = vec![Ok(0); 1];
        assert!(matches!(
            b.read_positions(&[1, 2], &mut out),
            Err(BusError::BadRequest { .. })
        ));
        assert!(matches!(
            b.write_goals(&[(1, 0), (1, 5)]),
            Err(BusError::BadRequest { .. })
        ));
        assert!(matches!(
            b.set_torque(&[253], true),
            Err(BusError::BadRequest { .. })
        ));
        std::thread::sleep(Duration::from_millis(20));
        assert!(set.received().is_empty());
    }

    #[test]
    fn a_closed_port_is_an_unrecoverable_bus_error() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1]);
        let (mut b, server) = bus(&set);
        b.transport_mut().close();
        drop(server);
        let err = b.write_goals(&[(1, 5)]).unwrap_err();
        assert!(
            matches!(err, BusError::Port { .. }) && !err.is_recoverable(),
            "{err:?}"
        );
    }
}

#[cfg(test)]
mod props {
    use super::*;
    use crate::bus::fake::{FakeServoSet, Fault, Hazard};
    use crate::bus::{Protocol, ServoBus};
    use proptest::prelude::*;

    fn fault() -> impl Strategy<Value = Fault> {
        prop_oneof![
            4 => Just(Fault::None),
            1 => Just(Fault::Silent),
            1 => Just(Fault::Corrupt),
            1 => Just(Fault::Hardware(Hazard::Overload)),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

        /// Whatever each servo does, every id asked gets its own slot, and the slot says what that
        /// servo did: never a shorter list, never one servo's fault in another's slot.
        #[test]
        fn every_id_gets_its_own_result(faults in prop::collection::vec(fault(), 1..12), order in any::<prop::sample::Index>()) {
            let n = faults.len() as u8;
            let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=n);
            for (k, f) in faults.iter().enumerate() {
                set.set_position(k as u8 + 1, 1000 + k as i32);
                set.set_fault(k as u8 + 1, *f);
            }
            let (t, _server) = set.connect();
            let mut bus = DynamixelBus::new(t, "memory", 1_000_000).with_margin(Duration::from_millis(150));
            let mut ids: Vec<u8> = (1..=n).collect();
            let r = order.index(ids.len());
            ids.rotate_left(r);
            let mut out = vec![Ok(0); ids.len()];
            bus.read_positions(&ids, &mut out).unwrap();
            for (k, &id) in ids.iter().enumerate() {
                let f = faults[id as usize - 1];
                let ok = match (&out[k], f) {
                    (Ok(p), Fault::None) => *p == 1000 + id as i32 - 1,
                    (Err(BusError::Timeout { id: i, .. }), Fault::Silent) => *i == id,
                    (Err(BusError::Corrupt { id: i, .. }), Fault::Corrupt) => *i == id,
                    (Err(BusError::Hardware { id: i, detail }), Fault::Hardware(_)) => *i == id && detail == "overload",
                    _ => false,
                };
                prop_assert!(ok, "servo {} with {:?} got {:?}", id, f, out[k]);
            }
        }
    }
}
