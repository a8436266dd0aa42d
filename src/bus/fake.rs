//! Fake servos that speak the real protocols: a [`FakeServoSet`] decodes instructions with the
//! device side of [`crate::protocol`], runs them against an in-memory control table per
//! [`FakeServo`] (XM430 for Dynamixel 2.0, STS3215 for Feetech STS, the same addresses big-endian
//! for SCS), answers with status packets, and moves each servo toward its goal with a first-order
//! response. Each servo can be told to misbehave ([`Fault`]): not answer, answer corrupted, report a
//! hardware error, answer late. Every goal received is recorded with the time it arrived.
//!
//! Serve it on any [`Transport`]: [`FakeServoSet::connect`] (in-process, a [`MemoryTransport`]
//! pair), [`FakeServoSet::open_pty`] (a pseudo-terminal the host opens as a serial port), or
//! [`FakeServoSet::serve`]; or feed it bytes directly with [`FakeServoSet::respond`].
//!
//! Time is the wall clock since creation, or a manual clock ([`FakeServoSet::manual_clock`],
//! [`FakeServoSet::advance`]) for deterministic tests.
//!
//! The device model covers what setting a servo up needs: the ID and baud-rate registers (a change
//! takes effect after the status reply to the write that made it; with
//! [`FakeServoSet::set_strict_baud`] a servo hears only the line speed its register says — known on
//! a pseudo-terminal from the host's settings, or given to [`FakeServoSet::connect_at`]), the
//! return delay (each reply waits `2 µs × register`), the EEPROM (Dynamixel: refused with an access
//! error while torque is on; Feetech: written, but kept across [`FakeServoSet::power_cycle`] only
//! when the lock register 55 was 0), model numbers, position limits, operating mode, input
//! voltage, temperature and hardware error status. [`ServoConfig::factory`] is a servo as it comes
//! out of the box. [`HeldReplies`] holds every reply for a time, as a USB adapter's latency timer
//! does.

use super::transport::{LineWatch, MemoryTransport, Pty, Transport};
use crate::bus::Protocol;
use crate::protocol::{dynamixel, feetech, Frame};
use std::collections::VecDeque;
use std::io;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A hardware error a fake servo can report (mapped to each protocol's bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hazard {
    Voltage,
    Overheating,
    Overload,
}

/// How a fake servo misbehaves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Fault {
    /// Behaves.
    #[default]
    None,
    /// Ignores everything, as if unplugged.
    Silent,
    /// Answers with a wrong checksum.
    Corrupt,
    /// Reports a hardware error in every status (Dynamixel: the alert bit and Hardware Error
    /// Status; Feetech: the error byte), turns its torque off and refuses to turn it on until a
    /// reboot.
    Hardware(Hazard),
    /// Answers after this delay.
    Late(Duration),
}

/// A goal position a fake servo received.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GoalRecord {
    /// When it arrived, on the set's clock (since creation, or the manual clock).
    pub at: Duration,
    pub id: u8,
    pub goal: i32,
}

/// An instruction packet the set received (any id).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Received {
    pub at: Duration,
    pub id: u8,
    pub instruction: u8,
    pub params: Vec<u8>,
}

/// The model number the fake SCS servos report (no real SCS model is emulated; the addresses are
/// the STS3215's, big-endian).
pub const FAKE_SCS_MODEL: u16 = 0x0500;

#[derive(Clone, Copy, Debug)]
struct Layout {
    protocol: Protocol,
    table: usize,
    model: usize,
    firmware: usize,
    torque: usize,
    goal: usize,
    present: usize,
    /// Bytes of a position register.
    width: usize,
    moving: usize,
    hardware: Option<usize>,
    id: usize,
    baud: usize,
    return_delay: usize,
    mode: usize,
    min_limit: usize,
    max_limit: usize,
    voltage: usize,
    temperature: usize,
    /// Feetech's EEPROM lock register.
    lock: Option<usize>,
    /// End of the EEPROM area; below `read_only`, writes are refused.
    eeprom_end: usize,
    read_only: usize,
    bauds: [u32; 8],
}

impl Layout {
    fn of(protocol: Protocol) -> Layout {
        use dynamixel::xm430 as x;
        use feetech::sts3215 as s;
        match protocol {
            Protocol::Dynamixel2 => Layout {
                protocol,
                table: x::TABLE_SIZE,
                model: x::MODEL as usize,
                firmware: x::FIRMWARE as usize,
                torque: x::TORQUE_ENABLE as usize,
                goal: x::GOAL_POSITION as usize,
                present: x::PRESENT_POSITION as usize,
                width: 4,
                moving: x::MOVING as usize,
                hardware: Some(x::HARDWARE_ERROR as usize),
                id: x::ID as usize,
                baud: x::BAUD_RATE as usize,
                return_delay: x::RETURN_DELAY as usize,
                mode: x::OPERATING_MODE as usize,
                min_limit: x::MIN_POSITION_LIMIT as usize,
                max_limit: x::MAX_POSITION_LIMIT as usize,
                voltage: x::PRESENT_INPUT_VOLTAGE as usize,
                temperature: x::PRESENT_TEMPERATURE as usize,
                lock: None,
                eeprom_end: x::EEPROM_END as usize,
                read_only: x::ID as usize,
                bauds: x::BAUDS,
            },
            Protocol::FeetechSts | Protocol::FeetechScs => Layout {
                protocol,
                table: s::TABLE_SIZE,
                model: s::MODEL as usize,
                firmware: s::FIRMWARE_MAJOR as usize,
                torque: s::TORQUE_ENABLE as usize,
                goal: s::GOAL_POSITION as usize,
                present: s::PRESENT_POSITION as usize,
                width: 2,
                moving: s::MOVING as usize,
                hardware: Some(s::STATUS as usize),
                id: s::ID as usize,
                baud: s::BAUD_RATE as usize,
                return_delay: s::RETURN_DELAY as usize,
                mode: s::OPERATING_MODE as usize,
                min_limit: s::MIN_ANGLE as usize,
                max_limit: s::MAX_ANGLE as usize,
                voltage: s::PRESENT_VOLTAGE as usize,
                temperature: s::PRESENT_TEMPERATURE as usize,
                lock: Some(s::LOCK as usize),
                eeprom_end: s::EEPROM_END as usize,
                read_only: s::ID as usize,
                bauds: s::BAUDS,
            },
        }
    }

    fn endian(&self) -> feetech::Endian {
        match self.protocol {
            Protocol::FeetechScs => feetech::Endian::Big,
            _ => feetech::Endian::Little,
        }
    }

    fn encode_position(&self, ticks: i32, out: &mut [u8]) {
        match self.protocol {
            Protocol::Dynamixel2 => out[..4].copy_from_slice(&ticks.to_le_bytes()),
            _ => out[..2].copy_from_slice(&self.endian().position_word(ticks)),
        }
    }

    fn decode_position(&self, b: &[u8]) -> i32 {
        match self.protocol {
            Protocol::Dynamixel2 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            _ => self.endian().position([b[0], b[1]]),
        }
    }

    fn word(&self, v: u16) -> [u8; 2] {
        match self.protocol {
            Protocol::FeetechScs => v.to_be_bytes(),
            _ => v.to_le_bytes(),
        }
    }

    /// Writes a position-limit register (4 bytes on Dynamixel, a 2-byte word on Feetech).
    fn encode_limit(&self, ticks: i32, out: &mut [u8]) {
        match self.protocol {
            Protocol::Dynamixel2 => out[..4].copy_from_slice(&ticks.to_le_bytes()),
            _ => out[..2].copy_from_slice(&self.word(ticks.clamp(0, 0xFFFF) as u16)),
        }
    }

    /// The baud-rate register value for `baud`, if the protocol has one.
    fn baud_code(&self, baud: u32) -> Option<u8> {
        self.bauds.iter().position(|&b| b == baud).map(|k| k as u8)
    }
}

/// How a fake servo is set up before it is served: its id, model and the registers a host sets up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServoConfig {
    pub id: u8,
    pub model: u16,
    pub firmware: u8,
    /// The baud rate its register says (one of the protocol's standard rates).
    pub baud: u32,
    /// Return delay in microseconds (a multiple of 2 µs; the register holds `us / 2`).
    pub return_delay_us: u32,
    /// Its own position limits, in ticks.
    pub min_ticks: i32,
    pub max_ticks: i32,
    pub operating_mode: u8,
    /// Input voltage in units of 0.1 V.
    pub voltage_dv: u16,
    pub temperature_c: u8,
}

impl ServoConfig {
    /// A servo set up for a dance: `id`, the protocol's standard model, 1 Mbaud, no return delay,
    /// position control, limits 0..=4095, 12.0 V (Dynamixel) or 7.4 V (Feetech), 35 °C.
    pub fn standard(protocol: Protocol, id: u8) -> Self {
        let (model, firmware, voltage_dv, operating_mode) = match protocol {
            Protocol::Dynamixel2 => (
                dynamixel::xm430::MODEL_NUMBER,
                52,
                120,
                dynamixel::xm430::OPERATING_MODE_POSITION,
            ),
            Protocol::FeetechSts => (
                feetech::sts3215::MODEL_NUMBER,
                3,
                74,
                feetech::sts3215::OPERATING_MODE_POSITION,
            ),
            Protocol::FeetechScs => (FAKE_SCS_MODEL, 1, 74, 0),
        };
        ServoConfig {
            id,
            model,
            firmware,
            baud: 1_000_000,
            return_delay_us: 0,
            min_ticks: 0,
            max_ticks: 4095,
            operating_mode,
            voltage_dv,
            temperature_c: 35,
        }
    }

    /// A servo as it comes out of the box: id 1, 57600 baud, a 500 µs return delay (Dynamixel X
    /// series; Feetech STS servos ship at 1 Mbaud, but one that was used elsewhere may be anywhere).
    pub fn factory(protocol: Protocol) -> Self {
        ServoConfig {
            baud: 57_600,
            return_delay_us: 500,
            ..ServoConfig::standard(protocol, 1)
        }
    }
}

/// One fake servo: a control table, a position that follows the goal, a fault switch.
#[derive(Clone, Debug)]
pub struct FakeServo {
    pub id: u8,
    pub model: u16,
    pub firmware: u8,
    pub fault: Fault,
    table: Vec<u8>,
    /// The EEPROM as it comes back after a power cycle.
    saved: Vec<u8>,
    position: f64,
    goal: f64,
    last: Duration,
}

impl FakeServo {
    /// A servo of `protocol` set up as `config` says, not on any bus yet
    /// ([`FakeServoSet::plug_in`]).
    pub fn from_config(protocol: Protocol, config: &ServoConfig) -> Self {
        Self::new(&Layout::of(protocol), config)
    }

    fn new(l: &Layout, c: &ServoConfig) -> Self {
        let mut table = vec![0u8; l.table];
        table[l.model..l.model + 2].copy_from_slice(&l.word(c.model));
        table[l.firmware] = c.firmware;
        table[l.id] = c.id;
        table[l.baud] = l.baud_code(c.baud).unwrap_or(0);
        table[l.return_delay] = (c.return_delay_us / 2).min(254) as u8;
        table[l.mode] = c.operating_mode;
        l.encode_limit(c.min_ticks, &mut table[l.min_limit..]);
        l.encode_limit(c.max_ticks, &mut table[l.max_limit..]);
        match l.protocol {
            Protocol::Dynamixel2 => {
                table[l.voltage..l.voltage + 2].copy_from_slice(&c.voltage_dv.to_le_bytes())
            }
            _ => table[l.voltage] = c.voltage_dv.min(255) as u8,
        }
        table[l.temperature] = c.temperature_c;
        if let Some(lock) = l.lock {
            table[lock] = 1;
        }
        let saved = table[..l.eeprom_end].to_vec();
        let mut s = FakeServo {
            id: c.id,
            model: c.model,
            firmware: c.firmware,
            fault: Fault::None,
            table,
            saved,
            position: 2048.0,
            goal: 2048.0,
            last: Duration::ZERO,
        };
        l.encode_position(2048, &mut s.table[l.goal..]);
        s
    }

    fn torque(&self, l: &Layout) -> bool {
        self.table[l.torque] != 0
    }

    /// The baud rate its register says (`None` for a value outside the protocol's table).
    fn baud(&self, l: &Layout) -> Option<u32> {
        l.bauds.get(self.table[l.baud] as usize).copied()
    }

    fn return_delay(&self, l: &Layout) -> Duration {
        Duration::from_micros(2 * self.table[l.return_delay] as u64)
    }

    /// Advances the first-order response to `now`.
    fn update(&mut self, l: &Layout, now: Duration, tau: f64) {
        let dt = now.saturating_sub(self.last).as_secs_f64();
        self.last = now;
        if self.torque(l) && dt > 0.0 {
            let k = if tau > 0.0 { (-dt / tau).exp() } else { 0.0 };
            self.position = self.goal + (self.position - self.goal) * k;
        }
        let p = self.position.round() as i32;
        l.encode_position(p, &mut self.table[l.present..]);
        self.table[l.moving] = ((self.goal - self.position).abs() > 1.0 && self.torque(l)) as u8;
    }

    fn write(
        &mut self,
        l: &Layout,
        address: usize,
        data: &[u8],
        now: Duration,
        tau: f64,
        goals: &mut Vec<GoalRecord>,
    ) -> bool {
        if address + data.len() > self.table.len() || data.is_empty() {
            return false;
        }
        let end = address + data.len();
        if address < l.read_only {
            return false;
        }
        let eeprom = address < l.eeprom_end;
        if eeprom && l.protocol == Protocol::Dynamixel2 && self.torque(l) {
            // The EEPROM is locked while torque is on.
            return false;
        }
        self.update(l, now, tau);
        self.table[address..end].copy_from_slice(data);
        let saves = match l.lock {
            None => true,
            Some(lock) => self.table[lock] == 0,
        };
        if eeprom && saves {
            let e = end.min(l.eeprom_end);
            self.saved[address..e].copy_from_slice(&self.table[address..e]);
        }
        let covers = |a: usize, w: usize| address <= a && a + w <= address + data.len();
        if covers(l.torque, 1) && matches!(self.fault, Fault::Hardware(_)) {
            self.table[l.torque] = 0;
        }
        if covers(l.goal, l.width) {
            let g = l.decode_position(&self.table[l.goal..]);
            self.goal = g as f64;
            goals.push(GoalRecord {
                at: now,
                id: self.id,
                goal: g,
            });
        }
        true
    }

    /// Takes up what a write changed that acts only after the status reply: the id.
    fn settle(&mut self, l: &Layout) {
        self.id = self.table[l.id];
    }

    /// Power off and on: the EEPROM as saved, torque off, the EEPROM lock (Feetech) back on.
    fn power_cycle(&mut self, l: &Layout) {
        self.table[..l.eeprom_end].copy_from_slice(&self.saved);
        self.table[l.torque] = 0;
        if let Some(lock) = l.lock {
            self.table[lock] = 1;
        }
        self.goal = self.position;
        self.settle(l);
    }

    fn hazard_bits(&self, l: &Layout) -> u8 {
        let Fault::Hardware(h) = self.fault else {
            return 0;
        };
        match (l.protocol, h) {
            (Protocol::Dynamixel2, Hazard::Voltage) => dynamixel::xm430::hardware::INPUT_VOLTAGE,
            (Protocol::Dynamixel2, Hazard::Overheating) => dynamixel::xm430::hardware::OVERHEATING,
            (Protocol::Dynamixel2, Hazard::Overload) => dynamixel::xm430::hardware::OVERLOAD,
            (_, Hazard::Voltage) => feetech::error::VOLTAGE,
            (_, Hazard::Overheating) => feetech::error::OVERHEAT,
            (_, Hazard::Overload) => feetech::error::OVERLOAD,
        }
    }
}

#[derive(Debug)]
enum Clock {
    Wall(Instant),
    Manual(Duration),
}

#[derive(Debug)]
enum Codec {
    Dynamixel(dynamixel::Decoder),
    Feetech(feetech::Decoder),
}

#[derive(Debug)]
struct Inner {
    layout: Layout,
    servos: Vec<FakeServo>,
    clock: Clock,
    tau: f64,
    goals: Vec<GoalRecord>,
    received: Vec<Received>,
    /// Whether goals and instructions are recorded.
    record_instructions: bool,
    codec: Codec,
    scratch: Vec<u8>,
    /// Whether a servo hears only the line speed its baud register says.
    strict_baud: bool,
    /// The line speed of the connection being served, when known.
    line: Option<u32>,
}

/// A reply to send, after a delay.
type Reply = (Duration, Vec<u8>);

impl Inner {
    fn now(&self) -> Duration {
        match self.clock {
            Clock::Wall(t0) => t0.elapsed(),
            Clock::Manual(t) => t,
        }
    }

    fn servo(&mut self, id: u8) -> Option<&mut FakeServo> {
        self.servos.iter_mut().find(|s| s.id == id)
    }

    /// Whether servo `k` hears the host now (not silent, and at its baud rate).
    fn hears(&self, k: usize) -> bool {
        let s = &self.servos[k];
        if s.fault == Fault::Silent {
            return false;
        }
        match (self.strict_baud, self.line) {
            (true, Some(line)) => s.baud(&self.layout) == Some(line),
            _ => true,
        }
    }

    fn new_codec(&self) -> Codec {
        match self.layout.protocol {
            Protocol::Dynamixel2 => Codec::Dynamixel(dynamixel::Decoder::new()),
            _ => Codec::Feetech(feetech::Decoder::new()),
        }
    }

    /// Decodes `bytes` with `codec` (each connection has its own) and runs the instructions.
    fn process(&mut self, codec: &mut Codec, bytes: &[u8], line: Option<u32>) -> Vec<Reply> {
        self.line = line;
        let mut replies = Vec::new();
        match codec {
            Codec::Dynamixel(d) => {
                d.push(bytes);
                while let Some(r) = d.next_frame() {
                    if let Ok(frame) = r {
                        self.dynamixel(frame, &mut replies);
                    }
                }
            }
            Codec::Feetech(d) => {
                d.push(bytes);
                while let Some(r) = d.next_frame() {
                    if let Ok(frame) = r {
                        self.feetech(frame, &mut replies);
                    }
                }
            }
        }
        // Merge replies that go out back to back, so a sync read's replies are one write.
        let mut merged: Vec<Reply> = Vec::with_capacity(replies.len());
        for (delay, bytes) in replies {
            match merged.last_mut() {
                Some((_, prev)) if delay.is_zero() => prev.extend_from_slice(&bytes),
                _ => merged.push((delay, bytes)),
            }
        }
        merged
    }

    fn record(&mut self, frame: &Frame<'_>) {
        if self.record_instructions {
            let at = self.now();
            self.received.push(Received {
                at,
                id: frame.id,
                instruction: frame.instruction,
                params: frame.params.to_vec(),
            });
        }
    }

    /// Queues a status from servo `k`, applying its fault.
    fn reply(&mut self, k: usize, params: &[u8], number: u8, replies: &mut Vec<Reply>) {
        let l = self.layout;
        let s = &self.servos[k];
        let mut out = Vec::with_capacity(16 + params.len());
        let hazard = s.hazard_bits(&l);
        let encoded = match l.protocol {
            Protocol::Dynamixel2 => {
                let alert = if hazard != 0 {
                    dynamixel::error::ALERT
                } else {
                    0
                };
                dynamixel::status(&mut out, s.id, alert | number, params)
            }
            _ => feetech::status(&mut out, s.id, hazard, params),
        };
        if encoded.is_err() {
            return;
        }
        let delay = s.return_delay(&l)
            + match s.fault {
                Fault::Silent => return,
                Fault::Corrupt => {
                    let last = out.len() - 1;
                    out[last] ^= 0x5A;
                    Duration::ZERO
                }
                Fault::Late(d) => d,
                _ => Duration::ZERO,
            };
        replies.push((delay, out));
    }

    fn index(&self, id: u8) -> Option<usize> {
        (0..self.servos.len()).find(|&k| self.servos[k].id == id && self.hears(k))
    }

    /// Reads `len` bytes at `address` of servo `k` into `scratch`; false when out of the table.
    fn read_into_scratch(&mut self, k: usize, address: usize, len: usize) -> bool {
        let (l, now, tau) = (self.layout, self.now(), self.tau);
        let s = &mut self.servos[k];
        s.update(&l, now, tau);
        if let Some(hw) = l.hardware {
            s.table[hw] = s.hazard_bits(&l);
        }
        self.scratch.clear();
        match s.table.get(address..address + len) {
            Some(b) => {
                self.scratch.extend_from_slice(b);
                true
            }
            None => false,
        }
    }

    fn reply_read(&mut self, k: usize, address: usize, len: usize, replies: &mut Vec<Reply>) {
        if self.read_into_scratch(k, address, len) {
            let data = std::mem::take(&mut self.scratch);
            self.reply(k, &data, 0, replies);
            self.scratch = data;
        } else if self.layout.protocol == Protocol::Dynamixel2 {
            self.reply(k, &[], dynamixel::error::ACCESS, replies);
        }
    }

    /// Applies a write to servo `k`; an id change waits for [`Inner::settle`] (after the reply).
    fn write_unsettled(&mut self, k: usize, address: usize, data: &[u8]) -> bool {
        let (l, now, tau) = (self.layout, self.now(), self.tau);
        let mut goals = std::mem::take(&mut self.goals);
        let ok = self.servos[k].write(&l, address, data, now, tau, &mut goals);
        if !self.record_instructions {
            goals.clear();
        }
        self.goals = goals;
        ok
    }

    /// Applies a write that nobody answers (broadcast, sync write): the id changes at once.
    fn apply_write(&mut self, k: usize, address: usize, data: &[u8]) -> bool {
        let ok = self.write_unsettled(k, address, data);
        self.settle(k);
        ok
    }

    fn settle(&mut self, k: usize) {
        let l = self.layout;
        self.servos[k].settle(&l);
    }

    fn dynamixel(&mut self, frame: Frame<'_>, replies: &mut Vec<Reply>) {
        use dynamixel::Instruction as I;
        if frame.instruction == dynamixel::instruction::STATUS {
            return;
        }
        self.record(&frame);
        let unicast = self.index(frame.id);
        let instr = match dynamixel::Instruction::parse(frame) {
            Ok(i) => i,
            Err(_) => {
                if let Some(k) = unicast {
                    self.reply(k, &[], dynamixel::error::INSTRUCTION, replies);
                }
                return;
            }
        };
        match instr {
            I::Ping if frame.id == dynamixel::BROADCAST => {
                for k in 0..self.servos.len() {
                    if self.hears(k) {
                        let s = &self.servos[k];
                        let m = s.model.to_le_bytes();
                        let p = [m[0], m[1], s.firmware];
                        self.reply(k, &p, 0, replies);
                    }
                }
            }
            I::Ping => {
                if let Some(k) = unicast {
                    let s = &self.servos[k];
                    let m = s.model.to_le_bytes();
                    let p = [m[0], m[1], s.firmware];
                    self.reply(k, &p, 0, replies);
                }
            }
            I::Read { address, length } => {
                if let Some(k) = unicast {
                    self.reply_read(k, address as usize, length as usize, replies);
                }
            }
            I::Write { address, data } => {
                if frame.id == dynamixel::BROADCAST {
                    for k in 0..self.servos.len() {
                        if self.hears(k) {
                            self.apply_write(k, address as usize, data);
                        }
                    }
                } else if let Some(k) = unicast {
                    let ok = self.write_unsettled(k, address as usize, data);
                    let number = if ok { 0 } else { dynamixel::error::ACCESS };
                    self.reply(k, &[], number, replies);
                    self.settle(k);
                }
            }
            I::Reboot => {
                if let Some(k) = unicast {
                    let l = self.layout;
                    let s = &mut self.servos[k];
                    if matches!(s.fault, Fault::Hardware(_)) {
                        s.fault = Fault::None;
                    }
                    s.table[l.torque] = 0;
                    self.reply(k, &[], 0, replies);
                }
            }
            I::SyncRead {
                address,
                length,
                ids,
            } => {
                for &id in ids {
                    if let Some(k) = self.index(id) {
                        self.reply_read(k, address as usize, length as usize, replies);
                    }
                }
            }
            I::SyncWrite {
                address,
                length,
                data,
            } => {
                for chunk in data.chunks_exact(length as usize + 1) {
                    if let Some(k) = self.index(chunk[0]) {
                        self.apply_write(k, address as usize, &chunk[1..]);
                    }
                }
            }
            I::BulkRead { entries } => {
                for e in entries.chunks_exact(5) {
                    if let Some(k) = self.index(e[0]) {
                        let address = u16::from_le_bytes([e[1], e[2]]) as usize;
                        let length = u16::from_le_bytes([e[3], e[4]]) as usize;
                        self.reply_read(k, address, length, replies);
                    }
                }
            }
            I::Other { .. } => {
                if let Some(k) = unicast {
                    self.reply(k, &[], dynamixel::error::INSTRUCTION, replies);
                }
            }
        }
    }

    fn feetech(&mut self, frame: Frame<'_>, replies: &mut Vec<Reply>) {
        use feetech::Instruction as I;
        self.record(&frame);
        let unicast = self.index(frame.id);
        let Ok(instr) = feetech::Instruction::parse(frame) else {
            return;
        };
        match instr {
            I::Ping if frame.id == feetech::BROADCAST => {
                for k in 0..self.servos.len() {
                    if self.hears(k) {
                        self.reply(k, &[], 0, replies);
                    }
                }
            }
            I::Ping => {
                if let Some(k) = unicast {
                    self.reply(k, &[], 0, replies);
                }
            }
            I::Read { address, length } => {
                if let Some(k) = unicast {
                    self.reply_read(k, address as usize, length as usize, replies);
                }
            }
            I::Write { address, data } => {
                if frame.id == feetech::BROADCAST {
                    for k in 0..self.servos.len() {
                        if self.hears(k) {
                            self.apply_write(k, address as usize, data);
                        }
                    }
                } else if let Some(k) = unicast {
                    if self.write_unsettled(k, address as usize, data) {
                        self.reply(k, &[], 0, replies);
                    }
                    self.settle(k);
                }
            }
            I::SyncRead {
                address,
                length,
                ids,
            } => {
                for &id in ids {
                    if let Some(k) = self.index(id) {
                        self.reply_read(k, address as usize, length as usize, replies);
                    }
                }
            }
            I::SyncWrite {
                address,
                length,
                data,
            } => {
                for chunk in data.chunks_exact(length as usize + 1) {
                    if let Some(k) = self.index(chunk[0]) {
                        self.apply_write(k, address as usize, &chunk[1..]);
                    }
                }
            }
            I::Other { .. } => {}
        }
    }
}

/// A set of fake servos on one bus. Cheap to clone: clones share the servos.
#[derive(Clone, Debug)]
pub struct FakeServoSet {
    inner: Arc<Mutex<Inner>>,
}

impl FakeServoSet {
    /// Servos `ids` of the standard model of `protocol`: XM430-W350 (model 1020, firmware 52) for
    /// Dynamixel 2.0, STS3215 (model 777, firmware 3) for Feetech STS, [`FAKE_SCS_MODEL`] for SCS.
    /// All start at 2048 ticks with torque off and no fault; time constant 50 ms.
    /// Their registers are [`ServoConfig::standard`]; they answer at any line speed unless
    /// [`set_strict_baud`](Self::set_strict_baud) says otherwise.
    pub fn new(protocol: Protocol, ids: impl IntoIterator<Item = u8>) -> Self {
        Self::with_servos(
            protocol,
            ids.into_iter()
                .map(|id| ServoConfig::standard(protocol, id)),
        )
    }

    /// Servos set up as `configs` say (one per id; a repeated id keeps the first).
    pub fn with_servos(protocol: Protocol, configs: impl IntoIterator<Item = ServoConfig>) -> Self {
        let layout = Layout::of(protocol);
        let mut servos: Vec<FakeServo> = configs
            .into_iter()
            .map(|c| FakeServo::new(&layout, &c))
            .collect();
        servos.sort_by_key(|s| s.id);
        servos.dedup_by_key(|s| s.id);
        let codec = match protocol {
            Protocol::Dynamixel2 => Codec::Dynamixel(dynamixel::Decoder::new()),
            _ => Codec::Feetech(feetech::Decoder::new()),
        };
        let inner = Inner {
            layout,
            servos,
            clock: Clock::Wall(Instant::now()),
            tau: 0.05,
            goals: Vec::new(),
            received: Vec::new(),
            record_instructions: true,
            codec,
            scratch: Vec::with_capacity(256),
            strict_baud: false,
            line: None,
        };
        FakeServoSet {
            inner: Arc::new(Mutex::new(inner)),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The protocol the set speaks.
    pub fn protocol(&self) -> Protocol {
        self.lock().layout.protocol
    }

    /// Whether each servo hears only the line speed its baud-rate register says (as real servos
    /// do), where the connection's speed is known: a pseudo-terminal ([`open_pty`](Self::open_pty))
    /// or [`connect_at`](Self::connect_at). Off by default.
    pub fn set_strict_baud(&self, on: bool) {
        self.lock().strict_baud = on;
    }

    /// Powers every servo off and on: EEPROM values not saved are lost (a Feetech servo's writes
    /// made while its lock register was 1), torque is off, the Feetech lock is on again.
    pub fn power_cycle(&self) {
        let mut g = self.lock();
        let l = g.layout;
        for s in g.servos.iter_mut() {
            s.power_cycle(&l);
        }
    }

    /// Unplugs every servo from the bus and returns them as they are (registers kept), to be
    /// plugged in again with [`plug_in`](Self::plug_in).
    pub fn unplug(&self) -> Vec<FakeServo> {
        std::mem::take(&mut self.lock().servos)
    }

    /// Plugs `servos` in beside those on the bus; two may share an id, as two servos out of the
    /// box do (a command to that id reaches the first that hears the line).
    pub fn plug_in(&self, servos: impl IntoIterator<Item = FakeServo>) {
        let mut g = self.lock();
        g.servos.extend(servos);
        g.servos.sort_by_key(|s| s.id);
    }

    /// Writes control-table bytes of servo `id` directly (as if set up elsewhere), EEPROM saved;
    /// an id change takes effect at once. False for an unknown id or an address outside the table.
    pub fn set_register(&self, id: u8, address: usize, bytes: &[u8]) -> bool {
        let mut g = self.lock();
        let l = g.layout;
        let Some(s) = g.servo(id) else {
            return false;
        };
        let end = address + bytes.len();
        if end > s.table.len() {
            return false;
        }
        s.table[address..end].copy_from_slice(bytes);
        if address < l.eeprom_end {
            let e = end.min(l.eeprom_end);
            s.saved[address..e].copy_from_slice(&s.table[address..e]);
        }
        s.settle(&l);
        true
    }

    /// Control-table bytes of servo `id`.
    pub fn registers(&self, id: u8, address: usize, len: usize) -> Option<Vec<u8>> {
        self.lock()
            .servos
            .iter()
            .find(|s| s.id == id)
            .and_then(|s| s.table.get(address..address + len).map(<[u8]>::to_vec))
    }

    /// The baud rate servo `id`'s register says.
    pub fn baud(&self, id: u8) -> Option<u32> {
        let g = self.lock();
        let l = g.layout;
        g.servos
            .iter()
            .find(|s| s.id == id)
            .and_then(|s| s.baud(&l))
    }

    /// The ids of the servos, ascending.
    pub fn ids(&self) -> Vec<u8> {
        self.lock().servos.iter().map(|s| s.id).collect()
    }

    /// Switches to a manual clock at zero: time moves only with [`advance`](Self::advance).
    pub fn manual_clock(self) -> Self {
        self.lock().clock = Clock::Manual(Duration::ZERO);
        self
    }

    /// Moves the manual clock forward (no effect on a wall clock).
    pub fn advance(&self, dt: Duration) {
        if let Clock::Manual(t) = &mut self.lock().clock {
            *t += dt;
        }
    }

    /// The set's time now.
    pub fn now(&self) -> Duration {
        self.lock().now()
    }

    /// Sets the first-order time constant of the position response (0 = jumps to the goal).
    pub fn set_time_constant(&self, tau: Duration) {
        self.lock().tau = tau.as_secs_f64();
    }

    /// Sets the misbehaviour of servo `id` (no effect for an unknown id).
    pub fn set_fault(&self, id: u8, fault: Fault) {
        let mut g = self.lock();
        let l = g.layout;
        if let Some(s) = g.servo(id) {
            s.fault = fault;
            if matches!(fault, Fault::Hardware(_)) {
                s.table[l.torque] = 0;
            }
        }
    }

    /// The misbehaviour of servo `id`.
    pub fn fault(&self, id: u8) -> Option<Fault> {
        self.lock()
            .servos
            .iter()
            .find(|s| s.id == id)
            .map(|s| s.fault)
    }

    /// Puts servo `id` at `ticks` (its goal too), as if moved by hand before the run.
    pub fn set_position(&self, id: u8, ticks: i32) {
        let mut g = self.lock();
        let (l, now) = (g.layout, g.now());
        if let Some(s) = g.servo(id) {
            s.position = ticks as f64;
            s.goal = ticks as f64;
            s.last = now;
            l.encode_position(ticks, &mut s.table[l.goal..]);
            l.encode_position(ticks, &mut s.table[l.present..]);
        }
    }

    /// The present position of servo `id` now, in ticks.
    pub fn position(&self, id: u8) -> Option<i32> {
        let mut g = self.lock();
        let (l, now, tau) = (g.layout, g.now(), g.tau);
        g.servo(id).map(|s| {
            s.update(&l, now, tau);
            s.position.round() as i32
        })
    }

    /// The goal position of servo `id`.
    pub fn goal(&self, id: u8) -> Option<i32> {
        self.lock()
            .servos
            .iter()
            .find(|s| s.id == id)
            .map(|s| s.goal.round() as i32)
    }

    /// Whether servo `id` has torque on.
    pub fn torque(&self, id: u8) -> Option<bool> {
        let g = self.lock();
        let l = g.layout;
        g.servos.iter().find(|s| s.id == id).map(|s| s.torque(&l))
    }

    /// A control-table byte of servo `id`.
    pub fn register(&self, id: u8, address: usize) -> Option<u8> {
        self.lock()
            .servos
            .iter()
            .find(|s| s.id == id)
            .and_then(|s| s.table.get(address).copied())
    }

    /// Every goal received so far, in order of arrival.
    pub fn goals(&self) -> Vec<GoalRecord> {
        self.lock().goals.clone()
    }

    /// Every goal received so far; forgets them.
    pub fn take_goals(&self) -> Vec<GoalRecord> {
        std::mem::take(&mut self.lock().goals)
    }

    /// Every instruction packet received so far (when recording, the default).
    pub fn received(&self) -> Vec<Received> {
        self.lock().received.clone()
    }

    /// Every instruction packet received so far; forgets them.
    pub fn take_received(&self) -> Vec<Received> {
        std::mem::take(&mut self.lock().received)
    }

    /// Whether to record goals and instruction packets (on by default; off for long runs, where
    /// the records would grow without bound). Turning it off forgets what was recorded.
    pub fn set_recording(&self, on: bool) {
        let mut g = self.lock();
        g.record_instructions = on;
        g.received.clear();
        g.goals.clear();
    }

    /// Feeds bytes from the host (decoded by the set's own decoder, apart from any served
    /// connection's); returns the bytes the servos answer (late replies included,
    /// without waiting).
    pub fn respond(&self, bytes: &[u8]) -> Vec<u8> {
        let mut g = self.lock();
        let mut codec = std::mem::replace(&mut g.codec, Codec::Feetech(feetech::Decoder::new()));
        let replies = g.process(&mut codec, bytes, None);
        g.codec = codec;
        replies.into_iter().flat_map(|(_, b)| b).collect()
    }

    /// Serves the set on `transport` on a thread until the server is stopped or dropped, or the
    /// transport fails.
    pub fn serve<T: Transport + 'static>(&self, transport: T) -> FakeServer {
        self.serve_on(transport, Line::Unknown)
    }

    fn serve_on<T: Transport + 'static>(&self, mut transport: T, line: Line) -> FakeServer {
        let stop = Arc::new(AtomicBool::new(false));
        let (set, flag) = (self.clone(), stop.clone());
        let handle = std::thread::Builder::new()
            .name("fake-servos".into())
            .spawn(move || -> io::Result<()> {
                let mut buf = [0u8; 4096];
                let mut codec = set.lock().new_codec();
                while !flag.load(Ordering::Relaxed) {
                    let n = transport.read(&mut buf, Instant::now() + Duration::from_millis(20))?;
                    if n == 0 {
                        continue;
                    }
                    let baud = match &line {
                        Line::Unknown => None,
                        Line::Fixed(b) => Some(*b),
                        Line::Pty(w) => w.baud(),
                    };
                    let replies = set.lock().process(&mut codec, &buf[..n], baud);
                    for (delay, bytes) in replies {
                        if !delay.is_zero() {
                            std::thread::sleep(delay);
                        }
                        transport.write_all(&bytes)?;
                    }
                }
                Ok(())
            })
            .expect("spawning a thread");
        FakeServer {
            stop,
            handle: Some(handle),
        }
    }

    /// Serves the set on one end of an in-process pair; returns the host's end.
    pub fn connect(&self) -> (MemoryTransport, FakeServer) {
        let (host, device) = MemoryTransport::pair();
        (host, self.serve(device))
    }

    /// The same, with the line at `baud` (what a strict-baud servo hears).
    pub fn connect_at(&self, baud: u32) -> (MemoryTransport, FakeServer) {
        let (host, device) = MemoryTransport::pair();
        (host, self.serve_on(device, Line::Fixed(baud)))
    }

    /// Serves the set on a new pseudo-terminal; returns the path the host opens. The line speed
    /// is the one the host set on its end.
    pub fn open_pty(&self) -> io::Result<(PathBuf, FakeServer)> {
        self.open_pty_held(Duration::ZERO)
    }

    /// The same, every reply held `hold` before it reaches the host ([`HeldReplies`]).
    pub fn open_pty_held(&self, hold: Duration) -> io::Result<(PathBuf, FakeServer)> {
        let pty = Pty::open()?;
        let path = pty.slave_path().to_path_buf();
        let line = match pty.line_watch() {
            Ok(w) => Line::Pty(w),
            Err(_) => Line::Unknown,
        };
        let master = pty.into_master();
        let server = if hold.is_zero() {
            self.serve_on(master, line)
        } else {
            self.serve_on(HeldReplies::new(master, hold), line)
        };
        Ok((path, server))
    }
}

/// The line speed of a served connection.
enum Line {
    Unknown,
    Fixed(u32),
    Pty(LineWatch),
}

/// A device-side transport that holds every reply for a fixed time before it reaches the host, as
/// a USB serial adapter holds received bytes for its latency timer (16 ms by default on FTDI
/// chips). Requests are read and answered meanwhile: the bus itself is free.
#[derive(Debug)]
pub struct HeldReplies<T> {
    inner: T,
    hold: Duration,
    queue: VecDeque<(Instant, Vec<u8>)>,
}

impl<T: Transport> HeldReplies<T> {
    /// Holds every write to `inner` for `hold`.
    pub fn new(inner: T, hold: Duration) -> Self {
        HeldReplies {
            inner,
            hold,
            queue: VecDeque::new(),
        }
    }

    /// Writes out every reply whose time has come.
    fn release(&mut self) -> io::Result<()> {
        let now = Instant::now();
        while self.queue.front().is_some_and(|(due, _)| *due <= now) {
            let (_, bytes) = self.queue.pop_front().expect("a queued reply");
            self.inner.write_all(&bytes)?;
        }
        Ok(())
    }
}

impl<T: Transport> Transport for HeldReplies<T> {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.queue
            .push_back((Instant::now() + self.hold, bytes.to_vec()));
        self.release()
    }

    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
        loop {
            self.release()?;
            let wake = match self.queue.front() {
                Some((due, _)) => (*due).min(deadline),
                None => deadline,
            };
            let n = self.inner.read(buf, wake)?;
            if n > 0 {
                return Ok(n);
            }
            if Instant::now() >= deadline {
                self.release()?;
                return Ok(0);
            }
        }
    }

    fn discard_input(&mut self) -> io::Result<()> {
        self.inner.discard_input()
    }
}

/// A running [`FakeServoSet::serve`] thread; stops when dropped.
#[derive(Debug)]
pub struct FakeServer {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<io::Result<()>>>,
}

impl FakeServer {
    /// Stops serving (closing the device end, which the host sees as the port disappearing)
    /// and returns how the thread ended.
    pub fn stop(mut self) -> io::Result<()> {
        self.stop.store(true, Ordering::Relaxed);
        match self.handle.take().map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(io::Error::other("the fake servo thread panicked")),
            None => Ok(()),
        }
    }
}

impl Drop for FakeServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_status(protocol: Protocol, bytes: &[u8]) -> Vec<(u8, u8, Vec<u8>)> {
        let mut v = Vec::new();
        match protocol {
            Protocol::Dynamixel2 => {
                let mut d = dynamixel::Decoder::new();
                d.push(bytes);
                while let Some(r) = d.next_frame() {
                    let s = dynamixel::Status::from_frame(r.unwrap()).unwrap();
                    v.push((s.id, s.error, s.params.to_vec()));
                }
            }
            _ => {
                let mut d = feetech::Decoder::new();
                d.push(bytes);
                while let Some(r) = d.next_frame() {
                    let s = feetech::Status::from_frame(r.unwrap());
                    v.push((s.id, s.error, s.params.to_vec()));
                }
            }
        }
        v
    }

    #[test]
    fn answers_a_ping_with_the_model_and_firmware() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 2]);
        let mut out = Vec::new();
        dynamixel::ping(&mut out, dynamixel::BROADCAST);
        let replies = one_status(Protocol::Dynamixel2, &set.respond(&out));
        assert_eq!(
            replies,
            vec![(1, 0, vec![0xFC, 0x03, 52]), (2, 0, vec![0xFC, 0x03, 52])]
        );
    }

    #[test]
    fn goals_move_the_servo_with_a_first_order_response_and_are_recorded() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1]).manual_clock();
        set.set_time_constant(Duration::from_millis(100));
        let mut out = Vec::new();
        dynamixel::write(&mut out, 1, 64, &[1]).unwrap();
        set.respond(&out);
        set.advance(Duration::from_millis(5));
        dynamixel::sync_write(&mut out, 116, [(1u8, 3048i32.to_le_bytes())]).unwrap();
        set.respond(&out);
        set.advance(Duration::from_millis(100));
        // One time constant: 63.2% of the way from 2048 to 3048.
        assert_eq!(set.position(1), Some(2680));
        assert_eq!(
            set.goals(),
            vec![GoalRecord {
                at: Duration::from_millis(5),
                id: 1,
                goal: 3048
            }]
        );
        dynamixel::read(&mut out, 1, 132, 4);
        let r = one_status(Protocol::Dynamixel2, &set.respond(&out));
        assert_eq!(r[0].2, 2680i32.to_le_bytes());
    }

    #[test]
    fn recording_off_keeps_nothing_but_still_moves() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1]);
        set.set_recording(false);
        let mut out = Vec::new();
        dynamixel::sync_write(&mut out, 116, [(1u8, 100i32.to_le_bytes())]).unwrap();
        set.respond(&out);
        assert!(set.goals().is_empty() && set.received().is_empty());
        assert_eq!(set.goal(1), Some(100));
    }

    #[test]
    fn torque_off_holds_still() {
        let set = FakeServoSet::new(Protocol::FeetechSts, [3]).manual_clock();
        let mut out = Vec::new();
        feetech::sync_write(&mut out, 42, [(3u8, [0x00, 0x0C])]).unwrap();
        set.respond(&out);
        set.advance(Duration::from_secs(1));
        assert_eq!(set.position(3), Some(2048));
        assert_eq!(set.goal(3), Some(3072));
    }

    #[test]
    fn misbehaviours() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 2, 3, 4]);
        set.set_fault(1, Fault::Silent);
        set.set_fault(2, Fault::Corrupt);
        set.set_fault(3, Fault::Hardware(Hazard::Overload));
        let mut out = Vec::new();
        dynamixel::sync_read(&mut out, 132, 4, &[1, 2, 3, 4]).unwrap();
        let bytes = set.respond(&out);
        let mut d = dynamixel::Decoder::new();
        d.push(&bytes);
        let mut seen = Vec::new();
        while let Some(r) = d.next_frame() {
            seen.push(r.map(|f| (f.id, f.params[0])));
        }
        assert!(matches!(
            seen[0],
            Err(crate::protocol::ProtocolError::BadChecksum { id: 2, .. })
        ));
        assert!(seen.contains(&Ok((3, 0x80))), "{seen:?}");
        assert!(seen.contains(&Ok((4, 0))), "{seen:?}");
        assert!(!seen.iter().any(|r| matches!(r, Ok((1, _)))));
        assert_eq!(set.register(3, 70), Some(0x20));
    }

    #[test]
    fn late_replies_carry_their_delay() {
        let set = FakeServoSet::new(Protocol::FeetechSts, [1, 2]);
        set.set_fault(2, Fault::Late(Duration::from_millis(30)));
        let mut out = Vec::new();
        feetech::sync_read(&mut out, 56, 2, &[1, 2]).unwrap();
        let mut g = set.lock();
        let mut codec = g.new_codec();
        let replies = g.process(&mut codec, &out, None);
        assert_eq!(replies.len(), 2);
        assert_eq!(replies[0].0, Duration::ZERO);
        assert_eq!(replies[1].0, Duration::from_millis(30));
    }

    #[test]
    fn hardware_error_refuses_torque_until_reboot() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [5]);
        set.set_fault(5, Fault::Hardware(Hazard::Overheating));
        let mut out = Vec::new();
        dynamixel::write(&mut out, 5, 64, &[1]).unwrap();
        set.respond(&out);
        assert_eq!(set.torque(5), Some(false));
        dynamixel::reboot(&mut out, 5);
        set.respond(&out);
        assert_eq!(set.fault(5), Some(Fault::None));
        dynamixel::write(&mut out, 5, 64, &[1]).unwrap();
        set.respond(&out);
        assert_eq!(set.torque(5), Some(true));
    }
}
