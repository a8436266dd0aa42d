//! Robot descriptions: `robots/*.toml` parsed in two stages into a validated [`Robot`].
//!
//! Contract for the scheduler and buses: joints are in file order; each names its bus by index into
//! [`Robot::buses`] and converts between radians at the joint and raw servo ticks.
//!
//! Parsing is two stages, as in ripgrep: [`parse_str`] first deserialises the file into raw serde
//! structs (every value keeps its place in the file), then validates them into a [`Robot`]: ids unique
//! on a bus, `min_rad < max_rad`, the rest angle inside the limits, every bus, servo model and body
//! part known. Each mistake is one [`RobotError`] naming the file, the line and the key. The schema is
//! documented in `robots/README.md`.

mod parse;

pub use parse::{load, parse_str, servo_model, RobotError, SERVO_MODELS};

use crate::bus::wire::{check_buses, BusLoad, WireError};
pub use crate::bus::{BusSpec, Protocol};
use crate::mocap::BodyPart;
use serde::{Deserialize, Serialize};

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
        (ticks - self.model.center_ticks - self.zero_offset_ticks) as f64 / per_rad
            * self.direction as f64
    }
}

/// A validated robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    pub name: String,
    /// Control ticks per second.
    pub tick_hz: f64,
    /// Added to the music position to get the pose time sent at each tick, seconds: the whole
    /// look-ahead, the file's `latency_s` (the audio output latency the clock does not see) plus
    /// [`Robot::tracking_lag_s`], so the scheduler sends each pose early enough for the body to reach
    /// it on time.
    pub latency_s: f64,
    /// The part of `latency_s` that makes up for the servos following a moving goal late: their
    /// position loop's lag (the file's `tracking_lag_s`, else the slowest joint's
    /// [`default_tracking_lag_s`]).
    pub tracking_lag_s: f64,
    pub buses: Vec<BusSpec>,
    /// Joints in file order.
    pub joints: Vec<Joint>,
    /// How the human dance drives the joints (one entry per joint, in joint order), what the legs do
    /// and the soft margin kept inside the limits. Read by `danced::retarget`.
    pub mapping: Mapping,
    /// Whether the scheduler turns the torque off after the ramp-out at the end of a dance (`false`
    /// keeps the robot holding its rest pose: the default, so a humanoid does not fold up).
    pub torque_off_at_end: bool,
}

/// The tracking lag of a servo model's position loop, seconds: how far behind a moving goal the joint
/// follows (and so how late its stops and turns come). Fitted in the simulator on the reference OP3
/// (`python3 -m sim bench-perform`): an XM430 (position gain 19–21 N m/rad, motor damping 0.85–1.08
/// N m s/rad, so a first-order lag of damping / gain ≈ 50 ms, plus a tick of the goal's arrival and
/// the body's inertia) reaches the goals' stops 65 ms after them in the median. An STS3215 on the
/// arm model (11 N m/rad, 0.4 N m s/rad) by the same model: 45 ms. Unknown models: 0. A robot's own
/// lag is measured by `danced calibrate --latency --tracking` (`crate::setup::lag`), which writes
/// the file's `tracking_lag_s`: on the simulated reference OP3 its 1 Hz probe reads 60 ms, under
/// the `soft` perturbation 104 ms (`python3 -m sim lag`).
pub fn default_tracking_lag_s(model: &str) -> f64 {
    match model {
        m if m.starts_with("xm430") || m.starts_with("xl430") || m.starts_with("xc430") => 0.065,
        m if m.starts_with("sts") => 0.045,
        _ => 0.0,
    }
}

impl Robot {
    /// The rest angle of every joint, in joint order (radians): where a dance ramps in from and out to.
    pub fn rest_pose(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.rest_rad).collect()
    }

    /// The servo ids on bus `b`, in joint order.
    pub fn bus_ids(&self, b: usize) -> Vec<u8> {
        self.joints
            .iter()
            .filter(|j| j.bus == b)
            .map(|j| j.id)
            .collect()
    }

    /// The load of each bus at the robot's tick rate, or an error naming the first bus whose wire
    /// cannot carry it (see [`crate::bus::wire::check_buses`]).
    pub fn check_wire(&self) -> Result<Vec<BusLoad>, WireError> {
        let servos = |b: usize| self.joints.iter().filter(|j| j.bus == b).count();
        check_buses(
            self.tick_hz,
            self.buses
                .iter()
                .enumerate()
                .map(|(b, spec)| (spec, servos(b))),
        )
    }

    /// The index of the joint with this name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The body parts whose moves this robot shows: the points its joints follow (an arm's pitch,
    /// roll or elevation follows the elbow and the hand, an elbow the hand, the head and the chest the
    /// head), and the pelvis, knees and feet when the legs follow the capture (`mocap`; in `stance`
    /// and `dance` the legs follow the beats, not the dancer's legs). The
    /// motion analysis finds a robot's dance moves on these parts only (`AnalyzeOptions::move_parts`),
    /// so the synthesizer puts on the beats what the robot performs. In `BodyPart` order.
    pub fn move_parts(&self) -> Vec<BodyPart> {
        use BodyPart as P;
        let mut set = [false; BodyPart::COUNT];
        let mut add = |p: BodyPart| set[p.index()] = true;
        let legs = self.mapping.legs.mode == LegsMode::Mocap;
        for d in &self.mapping.drives {
            for term in &d.terms {
                let side = |s: Side, l: BodyPart, r: BodyPart| if s == Side::Left { l } else { r };
                match term.channel {
                    Channel::ArmPitch(s) | Channel::ArmRoll(s) | Channel::ArmElevation(s) => {
                        add(side(s, P::LeftForearm, P::RightForearm));
                        add(side(s, P::LeftHand, P::RightHand));
                    }
                    Channel::Elbow(s) => add(side(s, P::LeftHand, P::RightHand)),
                    Channel::HeadPan
                    | Channel::HeadTilt
                    | Channel::ChestYaw
                    | Channel::ChestPitch
                    | Channel::ChestRoll => add(P::Head),
                    c if c.is_leg() && legs => {
                        add(P::Pelvis);
                        for p in [P::LeftShin, P::RightShin, P::LeftFoot, P::RightFoot] {
                            add(p);
                        }
                    }
                    _ => {}
                }
            }
        }
        BodyPart::ALL
            .into_iter()
            .filter(|p| set[p.index()])
            .collect()
    }
}

/// How the human dance drives a robot's joints.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Mapping {
    /// One drive per joint, in joint order.
    pub drives: Vec<Drive>,
    /// What the legs do (`[legs]` in the file).
    pub legs: Legs,
    /// Width of the zone inside each joint's limits where a goal is eased (softly saturated) towards the
    /// limit instead of stopping dead at it, radians. Goals never leave `[min_rad, max_rad]`.
    pub soft_margin_rad: f64,
}

/// How one joint follows the human: `angle = offset + Σ scale · channel`. A joint with no terms holds
/// its rest angle.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Drive {
    pub terms: Vec<DriveTerm>,
    /// Radians added to the sum.
    pub offset: f64,
}

impl Drive {
    /// The joint's angle for the human angles `ch` (indexed by [`Channel::index`]): `offset + Σ
    /// scale · channel`.
    pub fn angle(&self, ch: &[f64; Channel::COUNT]) -> f64 {
        self.offset
            + self
                .terms
                .iter()
                .map(|t| t.scale * ch[t.channel.index()])
                .sum::<f64>()
    }
}

/// One term of a [`Drive`]: a measured human angle times a scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveTerm {
    pub channel: Channel,
    pub scale: f64,
}

/// The legs policy of a humanoid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Legs {
    pub mode: LegsMode,
    /// Knee flexion of the stance, radians (hips and ankles take half each, so the feet stay flat
    /// and under the hips).
    pub knee_bend_rad: f64,
    /// Extra knee flexion at each beat in stance mode, radians (0 = no bounce). Needs the beat
    /// times in `RetargetOptions::beats`.
    pub bounce_rad: f64,
    /// Thigh and shin lengths of the robot, metres (leg inverse kinematics in mocap mode).
    pub thigh_m: f64,
    pub shin_m: f64,
    /// The leg geometry the dance mode's inverse kinematics is for (`model = "op3"`, or declared
    /// lengths).
    pub geometry: crate::legs::ik::LegGeometry,
    /// Highest point of a stepping foot above the floor in dance mode, metres.
    pub step_height_m: f64,
    /// Sideways ZMP of a single support in dance mode, as a share of half the hip width.
    pub sway: f64,
    /// Share of the body's mass that moves with the waist (the waist moves by the CoM path over it).
    pub waist_share: f64,
    /// Share of each step in double support in dance mode.
    pub double_support: f64,
    /// Shortest time between two weight transfers in dance mode, seconds (faster beats are taken
    /// every other, or every third...).
    pub min_step_s: f64,
    /// Hip roll (abduction) added to the stance leg in single support in dance mode, radians: what
    /// its servo gives under the body's weight, the pelvis dropping on the swing side.
    pub support_hip_roll_rad: f64,
    /// Ankle roll added to the stance leg in single support in dance mode, radians, for the same
    /// sag at the ankle.
    pub support_ankle_roll_rad: f64,
    /// Forward lean of the torso at the hips in dance mode, radians: puts the centre of mass over
    /// the middle of the feet when the torso's mass sits behind the hips.
    pub lean_rad: f64,
    /// Share of the capture's steps (scaled to the leg length) the feet take in dance mode,
    /// within the reachable box of [`crate::legs::steps::StepLimits`]; 0 steps in place.
    pub step_scale: f64,
}

impl Default for Legs {
    fn default() -> Self {
        Legs {
            mode: LegsMode::Stance,
            knee_bend_rad: 0.6,
            bounce_rad: 0.0,
            thigh_m: 0.11,
            shin_m: 0.11,
            geometry: crate::legs::ik::LegGeometry::OP3,
            step_height_m: 0.04,
            sway: 0.9,
            waist_share: 0.9,
            double_support: 0.35,
            min_step_s: 0.8,
            support_hip_roll_rad: 0.0,
            support_ankle_roll_rad: 0.0,
            lean_rad: 0.0,
            step_scale: 0.0,
        }
    }
}

/// What the legs do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LegsMode {
    /// Feet planted, knees slightly bent, an optional bounce on the beat (the default).
    Stance,
    /// Leg motion from the capture, with the pelvis kept over the feet.
    Mocap,
    /// Weight shifts and steps on the beat, balanced offline (ZMP preview control), the legs by
    /// inverse kinematics of the robot's leg geometry (`danced::legs`).
    Dance,
}

impl LegsMode {
    pub fn name(self) -> &'static str {
        match self {
            LegsMode::Stance => "stance",
            LegsMode::Mocap => "mocap",
            LegsMode::Dance => "dance",
        }
    }
}

/// Which way a human angle is measured (the second half of a [`Channel`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    Pitch,
    Roll,
    Yaw,
    Elevation,
    Flex,
    Pan,
    Tilt,
}

/// A human angle measured on the dancer, in radians, that a joint can follow. Arm and leg channels
/// are mirror-symmetric: the same number on both sides means mirrored poses. All of them are
/// measured from directions and relative rotations in the dancer's own body frames, so they do not
/// depend on where the dancer stands or faces, on the rig's rest pose or on its bone lengths. See
/// `robots/README.md` for the exact definitions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Upper arm swing in the chest frame, OP3 order (pitch about the shoulder axis, then roll): 0
    /// with the arm down or out sideways, +π/2 forward, π overhead, −π/2 backward.
    ArmPitch(Side),
    /// Upper arm roll after the pitch: 0 out sideways (T-pose), +π/2 down, negative raised above the
    /// shoulder.
    ArmRoll(Side),
    /// Angle between the upper arm and the chest's down direction: 0 down, π/2 level, π overhead.
    ArmElevation(Side),
    /// Elbow flexion: angle between upper arm and forearm, 0 straight.
    Elbow(Side),
    /// Head turn against the chest, positive to the dancer's left.
    HeadPan,
    /// Head nod against the chest, positive looking up.
    HeadTilt,
    /// Chest twist against the pelvis about the vertical, positive to the dancer's left.
    ChestYaw,
    /// Chest lean against the pelvis, positive forward.
    ChestPitch,
    /// Chest lean against the pelvis, positive to the dancer's left.
    ChestRoll,
    /// Hip turn (toes outward positive), from the legs policy.
    HipYaw(Side),
    /// Hip abduction (leg outward positive), from the legs policy.
    HipRoll(Side),
    /// Hip flexion (thigh forward positive), from the legs policy.
    HipPitch(Side),
    /// Knee flexion, from the legs policy.
    Knee(Side),
    /// Ankle pitch that keeps the sole flat (toes up against the shin positive), from the legs policy.
    AnklePitch(Side),
    /// Ankle roll that keeps the sole flat (sole turned outward positive), from the legs policy.
    AnkleRoll(Side),
}

/// Left or right.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// +1 on the left, −1 on the right (the dancer's left is the +Y of its body frame).
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
}

impl Channel {
    /// The channel measured on `part` along `axis`, if there is one.
    pub fn of(part: BodyPart, axis: Axis) -> Option<Channel> {
        use BodyPart as P;
        let side = match part {
            P::LeftUpperArm | P::LeftForearm | P::LeftThigh | P::LeftShin | P::LeftFoot => {
                Side::Left
            }
            _ => Side::Right,
        };
        Some(match (part, axis) {
            (P::LeftUpperArm | P::RightUpperArm, Axis::Pitch) => Channel::ArmPitch(side),
            (P::LeftUpperArm | P::RightUpperArm, Axis::Roll) => Channel::ArmRoll(side),
            (P::LeftUpperArm | P::RightUpperArm, Axis::Elevation) => Channel::ArmElevation(side),
            (P::LeftForearm | P::RightForearm, Axis::Flex) => Channel::Elbow(side),
            (P::Head, Axis::Pan) => Channel::HeadPan,
            (P::Head, Axis::Tilt) => Channel::HeadTilt,
            (P::Chest, Axis::Yaw) => Channel::ChestYaw,
            (P::Chest, Axis::Pitch) => Channel::ChestPitch,
            (P::Chest, Axis::Roll) => Channel::ChestRoll,
            (P::LeftThigh | P::RightThigh, Axis::Yaw) => Channel::HipYaw(side),
            (P::LeftThigh | P::RightThigh, Axis::Roll) => Channel::HipRoll(side),
            (P::LeftThigh | P::RightThigh, Axis::Pitch) => Channel::HipPitch(side),
            (P::LeftShin | P::RightShin, Axis::Flex) => Channel::Knee(side),
            (P::LeftFoot | P::RightFoot, Axis::Pitch) => Channel::AnklePitch(side),
            (P::LeftFoot | P::RightFoot, Axis::Roll) => Channel::AnkleRoll(side),
            _ => return None,
        })
    }

    /// The axes a body part can be measured along (for error messages).
    pub fn axes_of(part: BodyPart) -> Vec<&'static str> {
        AXES.iter()
            .filter(|(_, a)| Channel::of(part, *a).is_some())
            .map(|(n, _)| *n)
            .collect()
    }

    /// Whether the legs policy computes this channel (rather than the dancer's arms, head and chest).
    pub fn is_leg(self) -> bool {
        matches!(
            self,
            Channel::HipYaw(_)
                | Channel::HipRoll(_)
                | Channel::HipPitch(_)
                | Channel::Knee(_)
                | Channel::AnklePitch(_)
                | Channel::AnkleRoll(_)
        )
    }

    /// A dense index in `0..Channel::COUNT`.
    pub fn index(self) -> usize {
        let s = |side: Side| match side {
            Side::Left => 0,
            Side::Right => 1,
        };
        match self {
            Channel::ArmPitch(x) => s(x),
            Channel::ArmRoll(x) => 2 + s(x),
            Channel::ArmElevation(x) => 4 + s(x),
            Channel::Elbow(x) => 6 + s(x),
            Channel::HeadPan => 8,
            Channel::HeadTilt => 9,
            Channel::ChestYaw => 10,
            Channel::ChestPitch => 11,
            Channel::ChestRoll => 12,
            Channel::HipYaw(x) => 13 + s(x),
            Channel::HipRoll(x) => 15 + s(x),
            Channel::HipPitch(x) => 17 + s(x),
            Channel::Knee(x) => 19 + s(x),
            Channel::AnklePitch(x) => 21 + s(x),
            Channel::AnkleRoll(x) => 23 + s(x),
        }
    }

    /// Number of channels.
    pub const COUNT: usize = 25;
}

/// Axis names as written in robot files.
pub(crate) const AXES: [(&str, Axis); 7] = [
    ("pitch", Axis::Pitch),
    ("roll", Axis::Roll),
    ("yaw", Axis::Yaw),
    ("elevation", Axis::Elevation),
    ("flex", Axis::Flex),
    ("pan", Axis::Pan),
    ("tilt", Axis::Tilt),
];
