//! The registers setting a servo up touches, per protocol, and a narrow trait to read and write
//! them on any bus ([`Registers`]), so the procedures in [`super`] run the same on a serial port,
//! a pseudo-terminal or fake servos in memory.

use crate::bus::dynamixel::DynamixelBus;
use crate::bus::feetech::FeetechBus;
use crate::bus::transport::Transport;
use crate::bus::{BusError, Discover, PingInfo, SerialBus};
use crate::protocol::dynamixel::xm430 as x;
use crate::protocol::feetech::{sts3215 as s, Endian};
use crate::robot::Protocol;

/// One register: address and width in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Reg {
    pub address: u16,
    pub len: u8,
}

const fn reg(address: u16, len: u8) -> Reg {
    Reg { address, len }
}

/// Where a protocol keeps what setup, doctor and calibrate read and write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RegisterMap {
    pub protocol: Protocol,
    pub model: Reg,
    pub id: Reg,
    pub baud: Reg,
    /// Return delay, in 2 µs units on both protocols.
    pub return_delay: Reg,
    pub operating_mode: Reg,
    /// The operating-mode value of position control.
    pub position_mode: u8,
    pub min_limit: Reg,
    pub max_limit: Reg,
    pub torque: Reg,
    /// Feetech's EEPROM lock (0 = EEPROM writes are saved).
    pub lock: Option<Reg>,
    /// Present input voltage and the servo's own voltage limits, 0.1 V units.
    pub voltage: Reg,
    pub min_voltage: Reg,
    pub max_voltage: Reg,
    /// Present temperature and the servo's own limit, °C.
    pub temperature: Reg,
    pub temperature_limit: Reg,
    /// Hardware error bits (Dynamixel Hardware Error Status; Feetech status).
    pub hardware_error: Reg,
    pub present_position: Reg,
    pub goal_position: Reg,
    /// The speed a goal is approached at (Dynamixel Profile Velocity; Feetech goal speed); 0 = fastest.
    pub speed: Reg,
    /// Baud rates by register value.
    pub bauds: [u32; 8],
    /// The baud rate servos of this protocol ship at.
    pub factory_baud: u32,
}

impl RegisterMap {
    /// The map of `protocol` (XM430 control table; STS3215 memory table, big-endian on SCS).
    pub fn of(protocol: Protocol) -> RegisterMap {
        match protocol {
            Protocol::Dynamixel2 => RegisterMap {
                protocol,
                model: reg(x::MODEL, 2),
                id: reg(x::ID, 1),
                baud: reg(x::BAUD_RATE, 1),
                return_delay: reg(x::RETURN_DELAY, 1),
                operating_mode: reg(x::OPERATING_MODE, 1),
                position_mode: x::OPERATING_MODE_POSITION,
                min_limit: reg(x::MIN_POSITION_LIMIT, 4),
                max_limit: reg(x::MAX_POSITION_LIMIT, 4),
                torque: reg(x::TORQUE_ENABLE, 1),
                lock: None,
                voltage: reg(x::PRESENT_INPUT_VOLTAGE, 2),
                min_voltage: reg(x::MIN_VOLTAGE_LIMIT, 2),
                max_voltage: reg(x::MAX_VOLTAGE_LIMIT, 2),
                temperature: reg(x::PRESENT_TEMPERATURE, 1),
                temperature_limit: reg(x::TEMPERATURE_LIMIT, 1),
                hardware_error: reg(x::HARDWARE_ERROR, 1),
                present_position: reg(x::PRESENT_POSITION, 4),
                goal_position: reg(x::GOAL_POSITION, 4),
                speed: reg(x::PROFILE_VELOCITY, 4),
                bauds: x::BAUDS,
                factory_baud: 57_600,
            },
            Protocol::FeetechSts | Protocol::FeetechScs => RegisterMap {
                protocol,
                model: reg(s::MODEL as u16, 2),
                id: reg(s::ID as u16, 1),
                baud: reg(s::BAUD_RATE as u16, 1),
                return_delay: reg(s::RETURN_DELAY as u16, 1),
                operating_mode: reg(s::OPERATING_MODE as u16, 1),
                position_mode: s::OPERATING_MODE_POSITION,
                min_limit: reg(s::MIN_ANGLE as u16, 2),
                max_limit: reg(s::MAX_ANGLE as u16, 2),
                torque: reg(s::TORQUE_ENABLE as u16, 1),
                lock: Some(reg(s::LOCK as u16, 1)),
                voltage: reg(s::PRESENT_VOLTAGE as u16, 1),
                min_voltage: reg(s::MIN_VOLTAGE as u16, 1),
                max_voltage: reg(s::MAX_VOLTAGE as u16, 1),
                temperature: reg(s::PRESENT_TEMPERATURE as u16, 1),
                temperature_limit: reg(s::MAX_TEMPERATURE as u16, 1),
                hardware_error: reg(s::STATUS as u16, 1),
                present_position: reg(s::PRESENT_POSITION as u16, 2),
                goal_position: reg(s::GOAL_POSITION as u16, 2),
                speed: reg(s::GOAL_SPEED as u16, 2),
                bauds: s::BAUDS,
                factory_baud: 1_000_000,
            },
        }
    }

    fn endian(&self) -> Endian {
        match self.protocol {
            Protocol::FeetechScs => Endian::Big,
            _ => Endian::Little,
        }
    }

    /// The register value of `baud`, if it is one of the protocol's standard rates.
    pub fn baud_code(&self, baud: u32) -> Option<u8> {
        self.bauds.iter().position(|&b| b == baud).map(|k| k as u8)
    }

    /// The baud rates to search, most likely first: `first`, the factory rate, then the rest.
    pub fn search_order(&self, first: u32) -> Vec<u32> {
        let mut v = vec![first, self.factory_baud];
        v.extend(self.bauds.iter().copied());
        let mut seen = Vec::with_capacity(v.len());
        v.retain(|b| {
            let new = !seen.contains(b) && self.baud_code(*b).is_some();
            seen.push(*b);
            new
        });
        v
    }

    /// A register's bytes as an unsigned value (position registers: see [`RegisterMap::ticks`]).
    pub fn value(&self, bytes: &[u8]) -> u32 {
        match bytes.len() {
            0 => 0,
            1 => bytes[0] as u32,
            2 => self.endian().read([bytes[0], bytes[1]]) as u32,
            _ => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
        }
    }

    /// The bytes of `value` for `reg`.
    pub fn encode(&self, reg: Reg, value: u32) -> Vec<u8> {
        match reg.len {
            1 => vec![value as u8],
            2 => self.endian().word(value as u16).to_vec(),
            _ => value.to_le_bytes().to_vec(),
        }
    }

    /// A position register's bytes as ticks (Dynamixel: signed 32-bit; STS: sign and magnitude).
    pub fn ticks(&self, bytes: &[u8]) -> i32 {
        match bytes.len() {
            2 => self.endian().position([bytes[0], bytes[1]]),
            4 => i32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
            _ => 0,
        }
    }

    /// The bytes of a goal position.
    pub fn encode_ticks(&self, reg: Reg, ticks: i32) -> Vec<u8> {
        match reg.len {
            2 => self.endian().position_word(ticks).to_vec(),
            _ => ticks.to_le_bytes().to_vec(),
        }
    }
}

/// Reading and writing registers of one servo, pinging, and listing who answers: what setup,
/// doctor and calibrate need of a bus.
pub trait Registers {
    /// Pings one servo (model number and firmware).
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError>;
    /// Every servo that answers a broadcast ping, by ascending id.
    fn ping_all(&mut self) -> Result<Vec<PingInfo>, BusError>;
    /// `reg.len` bytes of register `reg` of servo `id`.
    fn read(&mut self, id: u8, reg: Reg) -> Result<Vec<u8>, BusError>;
    /// Writes `data` at `reg` of servo `id`, waiting for its acknowledgement.
    fn write(&mut self, id: u8, reg: Reg, data: &[u8]) -> Result<(), BusError>;
}

impl<T: Transport> Registers for DynamixelBus<T> {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        Discover::ping(self, id)
    }
    fn ping_all(&mut self) -> Result<Vec<PingInfo>, BusError> {
        self.scan()
    }
    fn read(&mut self, id: u8, reg: Reg) -> Result<Vec<u8>, BusError> {
        DynamixelBus::read(self, id, reg.address, reg.len as u16)
    }
    fn write(&mut self, id: u8, reg: Reg, data: &[u8]) -> Result<(), BusError> {
        DynamixelBus::write(self, id, reg.address, data)
    }
}

impl<T: Transport> Registers for FeetechBus<T> {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        Discover::ping(self, id)
    }
    fn ping_all(&mut self) -> Result<Vec<PingInfo>, BusError> {
        self.ping_broadcast()
    }
    fn read(&mut self, id: u8, reg: Reg) -> Result<Vec<u8>, BusError> {
        // The error byte carries the servo's hardware error bits, which doctor reads from the
        // status register: a servo reporting one is still there and its registers still read.
        FeetechBus::read_with_status(self, id, reg.address as u8, reg.len).map(|(data, _)| data)
    }
    fn write(&mut self, id: u8, reg: Reg, data: &[u8]) -> Result<(), BusError> {
        FeetechBus::write(self, id, reg.address as u8, data)
    }
}

impl Registers for SerialBus {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        Discover::ping(self, id)
    }
    fn ping_all(&mut self) -> Result<Vec<PingInfo>, BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.ping_all(),
            SerialBus::Feetech(b) => b.ping_all(),
        }
    }
    fn read(&mut self, id: u8, reg: Reg) -> Result<Vec<u8>, BusError> {
        match self {
            SerialBus::Dynamixel(b) => Registers::read(b, id, reg),
            SerialBus::Feetech(b) => Registers::read(b, id, reg),
        }
    }
    fn write(&mut self, id: u8, reg: Reg, data: &[u8]) -> Result<(), BusError> {
        match self {
            SerialBus::Dynamixel(b) => Registers::write(b, id, reg, data),
            SerialBus::Feetech(b) => Registers::write(b, id, reg, data),
        }
    }
}

impl<R: Registers + ?Sized> Registers for Box<R> {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        (**self).ping(id)
    }
    fn ping_all(&mut self) -> Result<Vec<PingInfo>, BusError> {
        (**self).ping_all()
    }
    fn read(&mut self, id: u8, reg: Reg) -> Result<Vec<u8>, BusError> {
        (**self).read(id, reg)
    }
    fn write(&mut self, id: u8, reg: Reg, data: &[u8]) -> Result<(), BusError> {
        (**self).write(id, reg, data)
    }
}

/// Opens the bus at a baud rate (a serial port reopened, or fake servos connected at that line
/// speed), for the searches over baud rates.
pub trait Opener {
    fn open(&mut self, baud: u32) -> Result<Box<dyn Registers>, BusError>;
}

/// Opens a serial port (or pseudo-terminal) at each baud asked.
#[derive(Debug, Clone)]
pub struct SerialOpener {
    pub protocol: Protocol,
    pub port: String,
    /// Time allowed beyond wire time for each reply.
    pub margin: std::time::Duration,
}

impl Opener for SerialOpener {
    fn open(&mut self, baud: u32) -> Result<Box<dyn Registers>, BusError> {
        let mut bus = crate::bus::open_port(self.protocol, &self.port, baud)?;
        bus.set_margin(self.margin);
        if let SerialBus::Feetech(b) = &mut bus {
            b.set_scan_margin(self.margin);
        }
        Ok(Box::new(bus))
    }
}

/// Opens fake servos at each baud asked (their line speed, for servos with strict baud).
#[derive(Debug)]
pub struct FakeOpener {
    pub set: crate::bus::fake::FakeServoSet,
    /// Time allowed beyond wire time for each reply.
    pub margin: std::time::Duration,
    server: Option<crate::bus::fake::FakeServer>,
}

impl FakeOpener {
    /// An opener of `set` (made strict about baud rates, as real servos are).
    pub fn new(set: crate::bus::fake::FakeServoSet) -> Self {
        set.set_strict_baud(true);
        FakeOpener {
            set,
            margin: std::time::Duration::from_millis(30),
            server: None,
        }
    }
}

impl Opener for FakeOpener {
    fn open(&mut self, baud: u32) -> Result<Box<dyn Registers>, BusError> {
        self.server = None;
        let (t, server) = self.set.connect_at(baud);
        self.server = Some(server);
        Ok(match self.set.protocol() {
            Protocol::Dynamixel2 => {
                Box::new(DynamixelBus::new(t, "fake", baud).with_margin(self.margin))
            }
            p => {
                let endian = if p == Protocol::FeetechScs {
                    Endian::Big
                } else {
                    Endian::Little
                };
                let mut b = FeetechBus::new(t, "fake", baud, endian).with_margin(self.margin);
                b.set_scan_margin(self.margin);
                Box::new(b)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn search_order_starts_with_the_bus_then_the_factory_rate_and_has_no_repeats() {
        let m = RegisterMap::of(Protocol::Dynamixel2);
        let order = m.search_order(1_000_000);
        assert_eq!(&order[..2], &[1_000_000, 57_600]);
        assert_eq!(order.len(), 8);
        let f = RegisterMap::of(Protocol::FeetechSts);
        assert_eq!(&f.search_order(1_000_000)[..2], &[1_000_000, 500_000]);
        assert_eq!(f.baud_code(57_600), Some(6));
        assert_eq!(m.baud_code(57_600), Some(1));
        assert_eq!(m.baud_code(12_345), None);
    }

    #[test]
    fn values_and_ticks_follow_each_protocols_byte_order() {
        let scs = RegisterMap::of(Protocol::FeetechScs);
        assert_eq!(scs.value(&[0x03, 0x09]), 0x0309);
        let sts = RegisterMap::of(Protocol::FeetechSts);
        assert_eq!(sts.value(&[0x09, 0x03]), 0x0309);
        assert_eq!(sts.ticks(&sts.encode_ticks(sts.goal_position, -5)), -5);
        let d = RegisterMap::of(Protocol::Dynamixel2);
        assert_eq!(d.ticks(&d.encode_ticks(d.goal_position, -70_000)), -70_000);
        assert_eq!(d.encode(d.max_limit, 4095), vec![0xFF, 0x0F, 0, 0]);
    }
}
