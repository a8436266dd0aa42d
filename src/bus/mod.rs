//! Servo buses over a byte transport.
//!
//! Contract for the scheduler: one [`ServoBus`] per serial port; goals and positions are raw ticks.
//!
//! Layers: a [`Transport`](transport::Transport) moves bytes ([`SerialTransport`](transport::SerialTransport)
//! on any serial path, [`MemoryTransport`](transport::MemoryTransport) in process); the pure codecs in
//! [`crate::protocol`] frame packets; [`DynamixelBus`](dynamixel::DynamixelBus) and
//! [`FeetechBus`](feetech::FeetechBus) implement [`ServoBus`] and [`Discover`] over any transport,
//! both a [`ProtocolBus`](request::ProtocolBus) whose request paths [`request`] writes once over
//! each protocol's [`Dialect`](request::Dialect);
//! [`fake`] has servos that answer with the device side of the codecs; [`wire`] says how fast a
//! baud can cycle; [`parallel`] runs the buses of a robot (one per port) at once. [`open`] opens
//! the bus of a robot description on its serial port.

use thiserror::Error;

pub mod dynamixel;
pub mod fake;
pub mod feetech;
mod link;
pub mod parallel;
mod pending;
pub mod request;
mod spec;
pub mod transport;
pub mod wire;

pub use link::DEFAULT_MARGIN;
pub use spec::{BusSpec, Protocol};

/// What went wrong on a bus, for one servo or for the whole bus.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BusError {
    /// A servo did not answer before the deadline. Recoverable.
    #[error("servo {id} did not answer within {waited_ms} ms")]
    Timeout { id: u8, waited_ms: u64 },
    /// A reply failed its checksum or framing. Recoverable.
    #[error("servo {id}: corrupted reply ({detail})")]
    Corrupt { id: u8, detail: String },
    /// The servo reported a hardware error (overload, overheating, voltage...). Not recoverable.
    #[error("servo {id} reports a hardware error: {detail}")]
    Hardware { id: u8, detail: String },
    /// The port is gone or failed. Not recoverable.
    #[error("port {port}: {detail}")]
    Port { port: String, detail: String },
    /// The servo answered that it refused the instruction (Dynamixel error number: instruction,
    /// data range, data length, data limit or access error). Not recoverable: the request is wrong.
    #[error("servo {id} refused the instruction: {detail}")]
    Rejected { id: u8, detail: String },
    /// The request itself is invalid (an id out of range or repeated, slices of different
    /// lengths, too many servos for one packet). Not recoverable.
    #[error("bad bus request: {detail}")]
    BadRequest { detail: String },
}

impl BusError {
    /// Whether retrying on the next tick may succeed (a timeout or a corrupted reply) rather than
    /// the bus or servo needing attention (a port gone, a hardware error).
    pub fn is_recoverable(&self) -> bool {
        matches!(self, BusError::Timeout { .. } | BusError::Corrupt { .. })
    }
}

/// A bus of servos, one sync write and one sync read per control cycle.
pub trait ServoBus: Send {
    /// Write goal positions `(id, ticks)` to many servos in one sync write.
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError>;
    /// Read present positions of `ids` in one sync read; `out[k]` is the result for `ids[k]`
    /// (a silent servo is an error in its slot, never a missing entry). The outer error is for
    /// the bus as a whole.
    fn read_positions(
        &mut self,
        ids: &[u8],
        out: &mut [Result<i32, BusError>],
    ) -> Result<(), BusError>;
    /// Torque on or off for `ids`.
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError>;
    /// Sends a read of present positions of `ids` and returns without waiting for the replies,
    /// so the bus is free for goal writes while a USB adapter holds them; collect them with
    /// [`poll_positions`](Self::poll_positions). `Ok(false)` when the bus cannot (then use
    /// [`read_positions`](Self::read_positions)): the default.
    fn start_positions(&mut self, _ids: &[u8]) -> Result<bool, BusError> {
        Ok(false)
    }
    /// Takes the replies of the read started last, waiting at most `wait`: `Ok(true)` when the
    /// read is over and `out[k]` holds the result for its `ids[k]` (a servo that did not answer by
    /// the read's deadline is a timeout), `Ok(false)` while replies are still due.
    fn poll_positions(
        &mut self,
        _out: &mut [Result<i32, BusError>],
        _wait: std::time::Duration,
    ) -> Result<bool, BusError> {
        Err(pending::none_pending())
    }
}

/// What a servo answers to a ping.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct PingInfo {
    pub id: u8,
    /// Model number (1020 for an XM430-W350, 777 for an STS3215).
    pub model: u16,
    /// Firmware version (Dynamixel: from the ping; Feetech: the major version register, `None`
    /// when the servo did not answer that read).
    pub firmware: Option<u8>,
}

/// Finding servos on a bus.
pub trait Discover {
    /// Pings one servo.
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError>;
    /// Every servo that answers, by ascending id (empty when none does).
    fn scan(&mut self) -> Result<Vec<PingInfo>, BusError>;
}

/// A bus on a serial port, of either protocol.
#[derive(Debug)]
pub enum SerialBus {
    Dynamixel(dynamixel::DynamixelBus<transport::SerialTransport>),
    Feetech(feetech::FeetechBus<transport::SerialTransport>),
}

/// Opens a serial port and the bus of `protocol` on it; reply deadlines allow for the USB
/// adapter's latency timer where sysfs tells it.
pub fn open_port(protocol: Protocol, port: &str, baud: u32) -> Result<SerialBus, BusError> {
    let t = transport::SerialTransport::open(port, baud).map_err(|e| BusError::Port {
        port: port.to_owned(),
        detail: format!("cannot open at {baud} baud: {e}"),
    })?;
    let mut bus = open_on(protocol, t, port, baud);
    if let Some(l) = transport::adapter_latency(std::path::Path::new(port)) {
        tracing::debug!(
            port,
            latency_ms = l.as_millis() as u64,
            "USB adapter latency timer"
        );
        bus.set_adapter_latency(l);
    }
    Ok(bus)
}

fn open_on(protocol: Protocol, t: transport::SerialTransport, port: &str, baud: u32) -> SerialBus {
    match protocol {
        Protocol::Dynamixel2 => SerialBus::Dynamixel(dynamixel::DynamixelBus::new(t, port, baud)),
        Protocol::FeetechSts => SerialBus::Feetech(feetech::FeetechBus::new(
            t,
            port,
            baud,
            crate::protocol::feetech::Endian::Little,
        )),
        Protocol::FeetechScs => SerialBus::Feetech(feetech::FeetechBus::new(
            t,
            port,
            baud,
            crate::protocol::feetech::Endian::Big,
        )),
    }
}

/// Opens the bus of a robot description on its port.
pub fn open(spec: &BusSpec) -> Result<SerialBus, BusError> {
    open_port(spec.protocol, &spec.port, spec.baud)
}

impl SerialBus {
    /// Sets the time allowed beyond wire time for replies (default [`DEFAULT_MARGIN`]).
    pub fn set_margin(&mut self, margin: std::time::Duration) {
        match self {
            SerialBus::Dynamixel(b) => b.set_margin(margin),
            SerialBus::Feetech(b) => b.set_margin(margin),
        }
    }

    /// Sets how long the USB adapter holds received bytes, added to every reply deadline
    /// ([`open_port`] reads it from sysfs where the port is a USB serial adapter).
    pub fn set_adapter_latency(&mut self, latency: std::time::Duration) {
        match self {
            SerialBus::Dynamixel(b) => b.set_adapter_latency(latency),
            SerialBus::Feetech(b) => b.set_adapter_latency(latency),
        }
    }
}

impl ServoBus for SerialBus {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.write_goals(goals),
            SerialBus::Feetech(b) => b.write_goals(goals),
        }
    }
    fn read_positions(
        &mut self,
        ids: &[u8],
        out: &mut [Result<i32, BusError>],
    ) -> Result<(), BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.read_positions(ids, out),
            SerialBus::Feetech(b) => b.read_positions(ids, out),
        }
    }
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.set_torque(ids, on),
            SerialBus::Feetech(b) => b.set_torque(ids, on),
        }
    }
    fn start_positions(&mut self, ids: &[u8]) -> Result<bool, BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.start_positions(ids),
            SerialBus::Feetech(b) => b.start_positions(ids),
        }
    }
    fn poll_positions(
        &mut self,
        out: &mut [Result<i32, BusError>],
        wait: std::time::Duration,
    ) -> Result<bool, BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.poll_positions(out, wait),
            SerialBus::Feetech(b) => b.poll_positions(out, wait),
        }
    }
}

impl Discover for SerialBus {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.ping(id),
            SerialBus::Feetech(b) => b.ping(id),
        }
    }
    fn scan(&mut self) -> Result<Vec<PingInfo>, BusError> {
        match self {
            SerialBus::Dynamixel(b) => b.scan(),
            SerialBus::Feetech(b) => b.scan(),
        }
    }
}
