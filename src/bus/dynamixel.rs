//! A [`ServoBus`] of Dynamixel Protocol 2.0 servos (X series control table: torque enable 64,
//! hardware error status 70, goal position 116, present position 132) over any [`Transport`].
//!
//! One control cycle is one sync write of goals and one sync read of present positions. Each
//! servo's result stands alone: a silent servo is a [`BusError::Timeout`] in its slot, a bad CRC a
//! [`BusError::Corrupt`], the alert bit a [`BusError::Hardware`] naming the bits of its Hardware
//! Error Status register (read right after the sync read). No allocation in a cycle without errors.

use super::link::{check_slots, index_ids, Link};
use super::pending::{none_pending, PendingRead, Phase};
use super::transport::Transport;
use super::{BusError, Discover, PingInfo, ServoBus};
use crate::protocol::dynamixel::{self as dxl, xm430, DynamixelFraming, Status};
use crate::protocol::ProtocolError;
use std::time::{Duration, Instant};

/// Bytes of one status reply carrying `n` data bytes.
const fn status_bytes(n: usize) -> usize {
    11 + n
}

/// A Dynamixel 2.0 bus.
#[derive(Debug)]
pub struct DynamixelBus<T> {
    link: Link<T, DynamixelFraming>,
    reply: Vec<u8>,
    pending: PendingRead,
}

fn request_error(e: ProtocolError) -> BusError {
    BusError::BadRequest {
        detail: e.to_string(),
    }
}

fn refused(id: u8, number: u8) -> BusError {
    let detail = format!("error number {number} ({})", dxl::error::describe(number));
    if number == dxl::error::CRC {
        BusError::Corrupt { id, detail }
    } else {
        BusError::Rejected { id, detail }
    }
}

impl<T: Transport> DynamixelBus<T> {
    /// A bus on `transport`; `port` names it in errors, `baud` sets reply deadlines.
    pub fn new(transport: T, port: impl Into<String>, baud: u32) -> Self {
        DynamixelBus {
            link: Link::new(transport, port.into(), baud),
            reply: Vec::with_capacity(256),
            pending: PendingRead::new(),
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

    /// Sends the request in `link.out` to one servo and waits for its status; returns the error
    /// byte, with the parameters in `self.reply`.
    fn transact(&mut self, id: u8, expect: usize) -> Result<u8, BusError> {
        if self.pending.phase == Phase::Waiting {
            // A request with a reply: the replies of the pending read are taken first.
            self.pump(None)?;
        }
        let sent = self.link.send()?;
        let deadline = self.link.deadline(sent, status_bytes(expect));
        loop {
            while let Some(r) = self.link.decoder.next_frame() {
                match r.map_err(|e| (e.clone(), e)) {
                    Ok(f) if f.instruction == dxl::instruction::STATUS && f.id == id => {
                        let st = Status::from_frame(f).map_err(|e| BusError::Corrupt {
                            id,
                            detail: e.to_string(),
                        })?;
                        self.reply.clear();
                        self.reply.extend_from_slice(st.params);
                        return Ok(st.error);
                    }
                    Ok(_) => {}
                    Err((
                        ProtocolError::BadChecksum { id: got, .. }
                        | ProtocolError::BadLength { id: got, .. },
                        e,
                    )) if got == id => {
                        return Err(BusError::Corrupt {
                            id,
                            detail: e.to_string(),
                        });
                    }
                    Err(_) => {}
                }
            }
            if !self.link.fill(deadline)? && !self.link.decoder.give_up_pending() {
                return Err(BusError::Timeout {
                    id,
                    waited_ms: sent.elapsed().as_millis() as u64,
                });
            }
        }
    }

    /// Reads `length` bytes at `address` of servo `id`.
    pub fn read(&mut self, id: u8, address: u16, length: u16) -> Result<Vec<u8>, BusError> {
        dxl::read(&mut self.link.out, id, address, length);
        let error = self.transact(id, length as usize)?;
        let number = error & !dxl::error::ALERT;
        if number != 0 {
            return Err(refused(id, number));
        }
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
    pub fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), BusError> {
        dxl::write(&mut self.link.out, id, address, data).map_err(request_error)?;
        let error = self.transact(id, 0)?;
        match error & !dxl::error::ALERT {
            0 => Ok(()),
            n => Err(refused(id, n)),
        }
    }

    /// Reboots servo `id` (clears a hardware error; torque comes back off).
    pub fn reboot(&mut self, id: u8) -> Result<(), BusError> {
        dxl::reboot(&mut self.link.out, id);
        self.transact(id, 0).map(|_| ())
    }

    /// Sends one sync read of present positions of `ids` and starts waiting for the replies.
    fn start_read(&mut self, ids: &[u8]) -> Result<(), BusError> {
        let mut slot = [u8::MAX; 256];
        index_ids(ids.iter().copied(), &mut slot)?;
        self.pending.phase = Phase::Idle;
        dxl::sync_read(&mut self.link.out, xm430::PRESENT_POSITION, 4, ids)
            .map_err(request_error)?;
        let sent = self.link.send()?;
        let deadline = self.link.deadline(sent, ids.len() * status_bytes(4));
        self.pending.begin(ids, &slot, sent, deadline);
        Ok(())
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
                let (id, result, alert) = match r {
                    Ok(f) if f.instruction == dxl::instruction::STATUS => {
                        match Status::from_frame(f) {
                            Ok(st) if st.error_number() != 0 => {
                                (st.id, Err(refused(st.id, st.error_number())), false)
                            }
                            Ok(st) if st.params.len() != 4 => {
                                let detail = format!(
                                    "expected 4 bytes of present position, got {}",
                                    st.params.len()
                                );
                                (st.id, Err(BusError::Corrupt { id: st.id, detail }), false)
                            }
                            Ok(st) => {
                                let v = i32::from_le_bytes([
                                    st.params[0],
                                    st.params[1],
                                    st.params[2],
                                    st.params[3],
                                ]);
                                (st.id, Ok(v), st.alert())
                            }
                            Err(_) => continue,
                        }
                    }
                    Ok(_) => continue,
                    Err(
                        e @ (ProtocolError::BadChecksum { id, .. }
                        | ProtocolError::BadLength { id, .. }),
                    ) => (
                        id,
                        Err(BusError::Corrupt {
                            id,
                            detail: e.to_string(),
                        }),
                        false,
                    ),
                    Err(_) => continue,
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
        for k in 0..self.pending.ids.len() {
            if self.pending.alert[k] {
                let id = self.pending.ids[k];
                self.pending.results[k] = Err(BusError::Hardware {
                    id,
                    detail: self.hardware_detail(id),
                });
            }
        }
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

    /// What the Hardware Error Status register of `id` says.
    fn hardware_detail(&mut self, id: u8) -> String {
        match self.read(id, xm430::HARDWARE_ERROR, 1) {
            Ok(b) => xm430::hardware::describe(b[0]),
            Err(e) => format!("alert bit set; hardware error status unreadable ({e})"),
        }
    }
}

impl<T: Transport> ServoBus for DynamixelBus<T> {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        if goals.is_empty() {
            return Ok(());
        }
        index_ids(goals.iter().map(|g| g.0), &mut [0; 256])?;
        dxl::sync_write(
            &mut self.link.out,
            xm430::GOAL_POSITION,
            goals.iter().map(|&(id, g)| (id, g.to_le_bytes())),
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
        self.start_read(ids)?;
        self.pump(None)?;
        self.pending.take(out)
    }

    fn start_positions(&mut self, ids: &[u8]) -> Result<bool, BusError> {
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
        let mut slot = [u8::MAX; 256];
        index_ids(ids.iter().copied(), &mut slot)?;
        dxl::sync_write(
            &mut self.link.out,
            xm430::TORQUE_ENABLE,
            ids.iter().map(|&id| (id, [on as u8])),
        )
        .map_err(request_error)?;
        self.send_no_reply()
    }
}

impl<T: Transport> Discover for DynamixelBus<T> {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        dxl::ping(&mut self.link.out, id);
        let error = self.transact(id, 3)?;
        if error & !dxl::error::ALERT != 0 {
            return Err(refused(id, error & !dxl::error::ALERT));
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
    use crate::bus::Protocol;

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
    use crate::bus::Protocol;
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
