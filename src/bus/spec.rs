//! What a robot file says about one serial bus: its wire protocol, port and baud.

use serde::{Deserialize, Serialize};

/// The wire protocol of a servo bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    /// Dynamixel Protocol 2.0.
    Dynamixel2,
    /// Feetech STS (little-endian words), e.g. STS3215.
    FeetechSts,
    /// Feetech SCS (big-endian words).
    FeetechScs,
}

impl Protocol {
    /// The name used in robot files (`dynamixel2`, `feetech-sts`, `feetech-scs`).
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Dynamixel2 => "dynamixel2",
            Protocol::FeetechSts => "feetech-sts",
            Protocol::FeetechScs => "feetech-scs",
        }
    }

    /// The largest servo id a device may have (the broadcast id and reserved ids excluded):
    /// 252 on Dynamixel 2.0 (253 is reserved, 254 is broadcast), 253 on Feetech (254 is broadcast).
    pub fn max_id(self) -> u8 {
        match self {
            Protocol::Dynamixel2 => 252,
            Protocol::FeetechSts | Protocol::FeetechScs => 253,
        }
    }
}

/// One serial bus of the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct BusSpec {
    /// Name used by joints to refer to the bus.
    pub name: String,
    pub protocol: Protocol,
    /// Serial device path (overridable with `--port`).
    pub port: String,
    pub baud: u32,
}
