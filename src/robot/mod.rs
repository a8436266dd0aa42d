//! Robot descriptions: `robots/*.toml` parsed in two stages into a validated [`Robot`] (owner: issue 5).
//!
//! Contract for the scheduler and buses: joints are in file order; each names its bus by index into
//! [`Robot::buses`] and converts between radians at the joint and raw servo ticks.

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

/// A servo model: how raw ticks relate to radians.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoModel {
    /// Model name, e.g. `xm430-w350`, `sts3215`.
    pub name: String,
    /// The model number the servo reports on ping.
    pub model_number: u16,
    /// Ticks per full revolution (4096 for XM430 and STS3215).
    pub ticks_per_rev: u32,
    /// Tick value at the joint's zero before the joint's own offset (2048 for XM430 and STS3215).
    pub center_ticks: i32,
    /// Smallest and largest tick the servo accepts.
    pub min_ticks: i32,
    pub max_ticks: i32,
}

/// One joint of the robot, driven by one servo.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    /// Index into [`Robot::buses`].
    pub bus: usize,
    /// Servo id on its bus.
    pub id: u8,
    pub model: ServoModel,
    /// Ticks added at the joint's zero (calibration).
    pub zero_offset_ticks: i32,
    /// +1 when rising ticks turn the joint in its positive direction, −1 otherwise.
    pub direction: i8,
    pub min_rad: f64,
    pub max_rad: f64,
    /// Largest speed the joint may be commanded, radians per second.
    pub max_speed_rad_s: f64,
    pub rest_rad: f64,
}

impl Joint {
    /// Raw goal ticks for an angle in radians (rounded, clamped to the servo's tick range).
    pub fn to_ticks(&self, rad: f64) -> i32 {
        let per_rad = self.model.ticks_per_rev as f64 / std::f64::consts::TAU;
        let t = self.model.center_ticks as f64
            + self.zero_offset_ticks as f64
            + self.direction as f64 * rad * per_rad;
        (t.round() as i64).clamp(self.model.min_ticks as i64, self.model.max_ticks as i64) as i32
    }

    /// Angle in radians for raw ticks.
    pub fn from_ticks(&self, ticks: i32) -> f64 {
        let per_rad = self.model.ticks_per_rev as f64 / std::f64::consts::TAU;
        (ticks - self.model.center_ticks - self.zero_offset_ticks) as f64 / per_rad * self.direction as f64
    }
}

/// A validated robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    pub name: String,
    /// Control ticks per second.
    pub tick_hz: f64,
    /// Added to the music position to get the pose time sent at each tick (servo lag, audio latency).
    pub latency_s: f64,
    pub buses: Vec<BusSpec>,
    /// Joints in file order.
    pub joints: Vec<Joint>,
}
