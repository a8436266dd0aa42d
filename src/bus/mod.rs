//! Servo buses over a byte transport (owner: issue 6).
//!
//! Contract for the scheduler: one [`ServoBus`] per serial port; goals and positions are raw ticks.

use thiserror::Error;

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
    fn read_positions(&mut self, ids: &[u8], out: &mut [Result<i32, BusError>]) -> Result<(), BusError>;
    /// Torque on or off for `ids`.
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError>;
}
