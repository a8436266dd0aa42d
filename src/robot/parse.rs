//! Stage one (raw serde structs that keep every value's place in the file) and stage two (validation
//! into a [`Robot`]) of reading a robot description.
// A `RobotError` names the file, line and field of a bad robot file: it is large, and made once
// per load (never on a hot path), so it is returned by value.
#![allow(clippy::result_large_err)]

use super::{
    BusSpec, Channel, Drive, DriveTerm, Joint, Legs, LegsMode, Mapping, Protocol, Robot,
    ServoModel, AXES,
};
use crate::mocap::BodyPart;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;
use toml::Spanned;

/// A mistake in a robot description, naming the file, the line and the key.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The file could not be read.
    #[error("{file}: cannot read the robot description: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    /// Not valid TOML, a value of the wrong type, a missing field or an unknown key.
    #[error("{file}:{line}: {message}")]
    Syntax {
        file: String,
        line: usize,
        message: String,
    },
    /// Two joints share a servo id on one bus.
    #[error(
        "{file}:{line}: {key}: servo id {id} on bus `{bus}` is already used by joint `{other}`"
    )]
    DuplicateId {
        file: String,
        line: usize,
        key: String,
        bus: String,
        id: u8,
        other: String,
    },
    /// A servo id the protocol cannot address.
    #[error(
        "{file}:{line}: {key}: servo id {id} is out of range for {protocol}: expected 0..={max}"
    )]
    IdOutOfRange {
        file: String,
        line: usize,
        key: String,
        id: i64,
        protocol: &'static str,
        max: u8,
    },
    /// `min_rad` is not below `max_rad`.
    #[error("{file}:{line}: {key}: joint `{joint}` has min_rad {min} >= max_rad {max}: expected min_rad < max_rad")]
    MinNotBelowMax {
        file: String,
        line: usize,
        key: String,
        joint: String,
        min: f64,
        max: f64,
    },
    /// The rest angle is outside the joint's limits.
    #[error("{file}:{line}: {key}: joint `{joint}` rests at {rest} rad, outside its limits [{min}, {max}]")]
    RestOutsideLimits {
        file: String,
        line: usize,
        key: String,
        joint: String,
        rest: f64,
        min: f64,
        max: f64,
    },
    /// A joint names a bus that is not declared.
    #[error("{file}:{line}: {key}: unknown bus `{bus}`: expected one of {known}")]
    UnknownBus {
        file: String,
        line: usize,
        key: String,
        bus: String,
        known: String,
    },
    /// A bus names a protocol that does not exist.
    #[error("{file}:{line}: {key}: unknown protocol `{protocol}`: expected one of dynamixel2, feetech-sts, feetech-scs")]
    UnknownProtocol {
        file: String,
        line: usize,
        key: String,
        protocol: String,
    },
    /// A joint names a servo model that is not known.
    #[error("{file}:{line}: {key}: unknown servo model `{model}`: expected one of {known}")]
    UnknownServoModel {
        file: String,
        line: usize,
        key: String,
        model: String,
        known: String,
    },
    /// A drive names a body part that does not exist.
    #[error("{file}:{line}: {key}: unknown body part `{part}`: expected one of {known}")]
    UnknownBodyPart {
        file: String,
        line: usize,
        key: String,
        part: String,
        known: String,
    },
    /// A drive names an axis the body part cannot be measured along.
    #[error(
        "{file}:{line}: {key}: body part `{part}` has no axis `{axis}`: expected one of {known}"
    )]
    UnknownAxis {
        file: String,
        line: usize,
        key: String,
        part: String,
        axis: String,
        known: String,
    },
    /// Two joints or two buses share a name.
    #[error("{file}:{line}: {key}: the name `{name}` is used twice")]
    DuplicateName {
        file: String,
        line: usize,
        key: String,
        name: String,
    },
    /// A value outside what the key allows.
    #[error("{file}:{line}: {key}: got {value}, expected {expected}")]
    BadValue {
        file: String,
        line: usize,
        key: String,
        value: String,
        expected: String,
    },
    /// The file declares no joints or no buses.
    #[error("{file}: {what}: expected at least one")]
    Empty { file: String, what: &'static str },
}

/// Servo models known to robot files: (name, model number, ticks per revolution, ticks at zero, tick
/// range).
pub const SERVO_MODELS: &[(&str, u16, u32, i32, i32, i32)] = &[
    ("xm430-w350", 1020, 4096, 2048, 0, 4095),
    ("xm430-w210", 1030, 4096, 2048, 0, 4095),
    ("xl430-w250", 1060, 4096, 2048, 0, 4095),
    ("xc430-w150", 1070, 4096, 2048, 0, 4095),
    ("sts3215", 777, 4096, 2048, 0, 4095),
    ("sts3032", 777, 4096, 2048, 0, 4095),
];

/// The servo model of this name, if known.
pub fn servo_model(name: &str) -> Option<ServoModel> {
    SERVO_MODELS.iter().find(|m| m.0 == name).map(
        |&(name, model_number, ticks_per_rev, center_ticks, min_ticks, max_ticks)| ServoModel {
            name: name.to_string(),
            model_number,
            ticks_per_rev,
            center_ticks,
            min_ticks,
            max_ticks,
        },
    )
}

/// Reads and validates a robot description.
pub fn load(path: impl AsRef<Path>) -> Result<Robot, RobotError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
        file: path.display().to_string(),
        source,
    })?;
    parse_str(&text, &path.display().to_string())
}

/// Parses and validates the text of a robot description; `file_name` is used in error messages.
pub fn parse_str(text: &str, file_name: &str) -> Result<Robot, RobotError> {
    let raw: RawRobot = toml::from_str(text).map_err(|e| RobotError::Syntax {
        file: file_name.to_string(),
        line: e.span().map(|s| line_of(text, s.start)).unwrap_or(1),
        message: e.message().trim().to_string(),
    })?;
    Validator {
        text,
        file: file_name,
    }
    .robot(raw)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    name: String,
    tick_hz: Spanned<f64>,
    #[serde(default)]
    latency_s: Option<Spanned<f64>>,
    #[serde(default)]
    tracking_lag_s: Option<Spanned<f64>>,
    #[serde(default)]
    soft_margin_rad: Option<Spanned<f64>>,
    #[serde(default)]
    torque_off_at_end: bool,
    #[serde(default)]
    legs: Option<Spanned<RawLegs>>,
    #[serde(default)]
    buses: Vec<Spanned<RawBus>>,
    #[serde(default)]
    joints: Vec<Spanned<RawJoint>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLegs {
    #[serde(default)]
    mode: Option<Spanned<String>>,
    #[serde(default)]
    knee_bend_rad: Option<Spanned<f64>>,
    #[serde(default)]
    bounce_rad: Option<Spanned<f64>>,
    #[serde(default)]
    thigh_m: Option<Spanned<f64>>,
    #[serde(default)]
    shin_m: Option<Spanned<f64>>,
    #[serde(default)]
    model: Option<Spanned<String>>,
    #[serde(default)]
    hip_half_width_m: Option<Spanned<f64>>,
    #[serde(default)]
    hip_drop_m: Option<Spanned<f64>>,
    #[serde(default)]
    ankle_to_sole_m: Option<Spanned<f64>>,
    #[serde(default)]
    step_height_m: Option<Spanned<f64>>,
    #[serde(default)]
    sway: Option<Spanned<f64>>,
    #[serde(default)]
    waist_share: Option<Spanned<f64>>,
    #[serde(default)]
    double_support: Option<Spanned<f64>>,
    #[serde(default)]
    min_step_s: Option<Spanned<f64>>,
    #[serde(default)]
    support_hip_roll_rad: Option<Spanned<f64>>,
    #[serde(default)]
    support_ankle_roll_rad: Option<Spanned<f64>>,
    #[serde(default)]
    lean_rad: Option<Spanned<f64>>,
    #[serde(default)]
    step_scale: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBus {
    name: Spanned<String>,
    protocol: Spanned<String>,
    port: String,
    baud: Spanned<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    name: Spanned<String>,
    bus: Spanned<String>,
    id: Spanned<i64>,
    model: Spanned<String>,
    #[serde(default)]
    zero_offset_ticks: i32,
    #[serde(default)]
    direction: Option<Spanned<i64>>,
    min_rad: Spanned<f64>,
    max_rad: Spanned<f64>,
    max_speed_rad_s: Spanned<f64>,
    rest_rad: Spanned<f64>,
    #[serde(default)]
    drive: Vec<Spanned<RawDrive>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDrive {
    part: Spanned<String>,
    axis: Spanned<String>,
    #[serde(default)]
    scale: Option<f64>,
    #[serde(default)]
    offset_rad: f64,
}

fn line_of(text: &str, byte: usize) -> usize {
    text.as_bytes()[..byte.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The name of a body part as written in robot files.
pub(crate) fn part_name(p: BodyPart) -> &'static str {
    use BodyPart as P;
    match p {
        P::Pelvis => "pelvis",
        P::Spine => "spine",
        P::Chest => "chest",
        P::Neck => "neck",
        P::Head => "head",
        P::LeftUpperArm => "left_upper_arm",
        P::LeftForearm => "left_forearm",
        P::LeftHand => "left_hand",
        P::RightUpperArm => "right_upper_arm",
        P::RightForearm => "right_forearm",
        P::RightHand => "right_hand",
        P::LeftThigh => "left_thigh",
        P::LeftShin => "left_shin",
        P::LeftFoot => "left_foot",
        P::RightThigh => "right_thigh",
        P::RightShin => "right_shin",
        P::RightFoot => "right_foot",
    }
}

struct Validator<'a> {
    text: &'a str,
    file: &'a str,
}

impl Validator<'_> {
    fn line<T>(&self, s: &Spanned<T>) -> usize {
        line_of(self.text, s.span().start)
    }

    fn bad<T: std::fmt::Display>(&self, s: &Spanned<T>, key: String, expected: &str) -> RobotError {
        RobotError::BadValue {
            file: self.file.into(),
            line: self.line(s),
            key,
            value: s.get_ref().to_string(),
            expected: expected.into(),
        }
    }

    fn positive(&self, s: &Spanned<f64>, key: &str) -> Result<f64, RobotError> {
        let v = *s.get_ref();
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.bad(s, key.into(), "a positive number"))
        }
    }

    fn finite(&self, s: &Spanned<f64>, key: &str) -> Result<f64, RobotError> {
        let v = *s.get_ref();
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.bad(s, key.into(), "a finite number"))
        }
    }

    /// Checks a whole description, in the order its errors are reported: the robot-wide values, the
    /// legs, the buses, then each joint with its drive, then what depends on the joints.
    fn robot(&self, raw: RawRobot) -> Result<Robot, RobotError> {
        let tick_hz = self.positive(&raw.tick_hz, "tick_hz")?;
        let latency_s = match &raw.latency_s {
            Some(l) => self.finite(l, "latency_s")?,
            None => 0.0,
        };
        let soft_margin_rad = self.soft_margin(raw.soft_margin_rad.as_ref())?;
        let legs = match &raw.legs {
            Some(l) => self.legs(l.get_ref())?,
            None => Legs::default(),
        };
        self.not_empty(&raw)?;
        let buses = self.buses(&raw.buses)?;
        let (joints, drives) = self.joints(&raw.joints, &buses)?;
        self.leg_length(&legs)?;
        let tracking_lag_s = self.tracking_lag(raw.tracking_lag_s.as_ref(), &joints)?;
        Ok(Robot {
            name: raw.name,
            tick_hz,
            latency_s: latency_s + tracking_lag_s,
            tracking_lag_s,
            buses,
            joints,
            mapping: Mapping {
                drives,
                legs,
                soft_margin_rad,
            },
            torque_off_at_end: raw.torque_off_at_end,
        })
    }

    /// `soft_margin_rad`: a number >= 0, 0.05 rad when absent.
    fn soft_margin(&self, m: Option<&Spanned<f64>>) -> Result<f64, RobotError> {
        match m {
            Some(m) if !(m.get_ref().is_finite() && *m.get_ref() >= 0.0) => {
                Err(self.bad(m, "soft_margin_rad".into(), "a number >= 0"))
            }
            Some(m) => Ok(*m.get_ref()),
            None => Ok(0.05),
        }
    }

    /// At least one bus and at least one joint.
    fn not_empty(&self, raw: &RawRobot) -> Result<(), RobotError> {
        for (empty, what) in [
            (raw.buses.is_empty(), "no [[buses]]"),
            (raw.joints.is_empty(), "no [[joints]]"),
        ] {
            if empty {
                return Err(RobotError::Empty {
                    file: self.file.to_string(),
                    what,
                });
            }
        }
        Ok(())
    }

    /// The `[[buses]]`: unique names, a known protocol and a baud rate that fits a `u32`.
    fn buses(&self, raw: &[Spanned<RawBus>]) -> Result<Vec<BusSpec>, RobotError> {
        let mut buses: Vec<BusSpec> = Vec::with_capacity(raw.len());
        for (i, b) in raw.iter().enumerate() {
            let b = b.get_ref();
            let name = b.name.get_ref().clone();
            if buses.iter().any(|x| x.name == name) {
                return Err(RobotError::DuplicateName {
                    file: self.file.to_string(),
                    line: self.line(&b.name),
                    key: format!("buses[{i}].name"),
                    name,
                });
            }
            let protocol = match b.protocol.get_ref().as_str() {
                "dynamixel2" => Protocol::Dynamixel2,
                "feetech-sts" => Protocol::FeetechSts,
                "feetech-scs" => Protocol::FeetechScs,
                other => {
                    return Err(RobotError::UnknownProtocol {
                        file: self.file.to_string(),
                        line: self.line(&b.protocol),
                        key: format!("buses[{i}].protocol"),
                        protocol: other.into(),
                    })
                }
            };
            let baud = *b.baud.get_ref();
            if !(1..=u32::MAX as i64).contains(&baud) {
                return Err(self.bad(&b.baud, format!("buses[{i}].baud"), "a baud rate > 0"));
            }
            buses.push(BusSpec {
                name,
                protocol,
                port: b.port.clone(),
                baud: baud as u32,
            });
        }
        Ok(buses)
    }

    /// The `[[joints]]` with their drives, one joint at a time in file order: unique names, and
    /// unique servo ids on each bus.
    fn joints(
        &self,
        raw: &[Spanned<RawJoint>],
        buses: &[BusSpec],
    ) -> Result<(Vec<Joint>, Vec<Drive>), RobotError> {
        let mut joints: Vec<Joint> = Vec::with_capacity(raw.len());
        let mut drives = Vec::with_capacity(raw.len());
        let mut used: HashMap<(usize, u8), String> = HashMap::new();
        for (i, sj) in raw.iter().enumerate() {
            let j = sj.get_ref();
            let name = j.name.get_ref().clone();
            if joints.iter().any(|x| x.name == name) {
                return Err(RobotError::DuplicateName {
                    file: self.file.to_string(),
                    line: self.line(&j.name),
                    key: format!("joints[{i}].name"),
                    name,
                });
            }
            let (bus, id) = self.address(i, j, buses)?;
            if let Some(other) = used.insert((bus, id), name.clone()) {
                return Err(RobotError::DuplicateId {
                    file: self.file.to_string(),
                    line: self.line(&j.id),
                    key: format!("joints[{i}].id"),
                    bus: buses[bus].name.clone(),
                    id,
                    other,
                });
            }
            let joint = self.joint(i, j, name, bus, id)?;
            self.reachable(i, j, &joint)?;
            drives.push(self.drive(i, &j.drive)?);
            joints.push(joint);
        }
        Ok((joints, drives))
    }

    /// The bus (an index into `buses`) and servo id of joint `i`: a declared bus, an id its
    /// protocol can address.
    fn address(
        &self,
        i: usize,
        j: &RawJoint,
        buses: &[BusSpec],
    ) -> Result<(usize, u8), RobotError> {
        let bus = buses
            .iter()
            .position(|b| &b.name == j.bus.get_ref())
            .ok_or_else(|| RobotError::UnknownBus {
                file: self.file.to_string(),
                line: self.line(&j.bus),
                key: format!("joints[{i}].bus"),
                bus: j.bus.get_ref().clone(),
                known: buses
                    .iter()
                    .map(|b| format!("`{}`", b.name))
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        let protocol = buses[bus].protocol;
        let raw_id = *j.id.get_ref();
        if !(0..=protocol.max_id() as i64).contains(&raw_id) {
            return Err(RobotError::IdOutOfRange {
                file: self.file.to_string(),
                line: self.line(&j.id),
                key: format!("joints[{i}].id"),
                id: raw_id,
                protocol: protocol.name(),
                max: protocol.max_id(),
            });
        }
        Ok((bus, raw_id as u8))
    }

    /// Joint `i` named `name` at `id` on `bus`: a known servo model, a direction of ±1, finite
    /// limits with min below max, the rest angle within them and a positive speed limit.
    fn joint(
        &self,
        i: usize,
        j: &RawJoint,
        name: String,
        bus: usize,
        id: u8,
    ) -> Result<Joint, RobotError> {
        let file = || self.file.to_string();
        let key = |field: &str| format!("joints[{i}].{field}");
        let model = self.model(i, &j.model)?;
        let direction = match &j.direction {
            None => 1,
            Some(d) if *d.get_ref() == 1 || *d.get_ref() == -1 => *d.get_ref() as i8,
            Some(d) => return Err(self.bad(d, key("direction"), "1 or -1")),
        };
        let min = self.finite(&j.min_rad, &key("min_rad"))?;
        let max = self.finite(&j.max_rad, &key("max_rad"))?;
        let rest = self.finite(&j.rest_rad, &key("rest_rad"))?;
        let max_speed = self.positive(&j.max_speed_rad_s, &key("max_speed_rad_s"))?;
        if min >= max {
            return Err(RobotError::MinNotBelowMax {
                file: file(),
                line: self.line(&j.min_rad),
                key: key("min_rad"),
                joint: name,
                min,
                max,
            });
        }
        if !(min..=max).contains(&rest) {
            return Err(RobotError::RestOutsideLimits {
                file: file(),
                line: self.line(&j.rest_rad),
                key: key("rest_rad"),
                joint: name,
                rest,
                min,
                max,
            });
        }
        Ok(Joint {
            name,
            bus,
            id,
            model,
            zero_offset_ticks: j.zero_offset_ticks,
            direction,
            min_rad: min,
            max_rad: max,
            max_speed_rad_s: max_speed,
            rest_rad: rest,
        })
    }

    /// The servo model of joint `i`: one of [`SERVO_MODELS`].
    fn model(&self, i: usize, name: &Spanned<String>) -> Result<ServoModel, RobotError> {
        servo_model(name.get_ref()).ok_or_else(|| RobotError::UnknownServoModel {
            file: self.file.to_string(),
            line: self.line(name),
            key: format!("joints[{i}].model"),
            model: name.get_ref().clone(),
            known: SERVO_MODELS
                .iter()
                .map(|m| m.0)
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// Both limits of joint `i` must be goals the servo can reach without wrapping past its tick
    /// range.
    fn reachable(&self, i: usize, j: &RawJoint, joint: &Joint) -> Result<(), RobotError> {
        for (value, field, spanned) in [
            (joint.min_rad, "min_rad", &j.min_rad),
            (joint.max_rad, "max_rad", &j.max_rad),
        ] {
            let per_rad = joint.model.ticks_per_rev as f64 / std::f64::consts::TAU;
            let t = joint.model.center_ticks as f64
                + joint.zero_offset_ticks as f64
                + joint.direction as f64 * value * per_rad;
            if t.round() < joint.model.min_ticks as f64 || t.round() > joint.model.max_ticks as f64
            {
                let lo = joint.from_ticks(joint.model.min_ticks);
                let hi = joint.from_ticks(joint.model.max_ticks);
                let (lo, hi) = (lo.min(hi), lo.max(hi));
                return Err(self.bad(
                    spanned,
                    format!("joints[{i}].{field}"),
                    &format!(
                        "an angle the {} reaches with this zero offset and direction: [{lo:.4}, {hi:.4}] rad",
                        joint.model.name
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The drive of joint `i`: the sum of its `[[joints.drive]]` terms.
    fn drive(&self, i: usize, raw: &[Spanned<RawDrive>]) -> Result<Drive, RobotError> {
        let mut drive = Drive::default();
        for (k, st) in raw.iter().enumerate() {
            let t = st.get_ref();
            drive.terms.push(self.drive_term(i, k, t)?);
            drive.offset += t.offset_rad;
        }
        Ok(drive)
    }

    /// Term `k` of the drive of joint `i`: a known body part, an axis it is measured along, and a
    /// finite scale and offset.
    fn drive_term(&self, i: usize, k: usize, t: &RawDrive) -> Result<DriveTerm, RobotError> {
        let file = || self.file.to_string();
        let dkey = |f: &str| format!("joints[{i}].drive[{k}].{f}");
        let part = BodyPart::ALL
            .iter()
            .copied()
            .find(|p| part_name(*p) == t.part.get_ref())
            .ok_or_else(|| RobotError::UnknownBodyPart {
                file: file(),
                line: self.line(&t.part),
                key: dkey("part"),
                part: t.part.get_ref().clone(),
                known: BodyPart::ALL
                    .iter()
                    .map(|p| part_name(*p))
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        let unknown_axis = || RobotError::UnknownAxis {
            file: file(),
            line: self.line(&t.axis),
            key: dkey("axis"),
            part: part_name(part).into(),
            axis: t.axis.get_ref().clone(),
            known: match Channel::axes_of(part) {
                v if v.is_empty() => "nothing: this part drives no joint".into(),
                v => v.join(", "),
            },
        };
        let axis = AXES
            .iter()
            .find(|(n, _)| n == t.axis.get_ref())
            .map(|(_, a)| *a)
            .ok_or_else(unknown_axis)?;
        let channel = Channel::of(part, axis).ok_or_else(unknown_axis)?;
        let scale = t.scale.unwrap_or(1.0);
        if !scale.is_finite() || !t.offset_rad.is_finite() {
            return Err(self.bad(&t.axis, dkey("scale"), "finite scale and offset_rad"));
        }
        Ok(DriveTerm { channel, scale })
    }

    /// Legs that follow the mocap need a leg length to scale it by.
    fn leg_length(&self, legs: &Legs) -> Result<(), RobotError> {
        if legs.mode == LegsMode::Mocap && legs.thigh_m + legs.shin_m <= 0.0 {
            return Err(RobotError::Empty {
                file: self.file.to_string(),
                what: "legs.thigh_m + legs.shin_m",
            });
        }
        Ok(())
    }

    /// `tracking_lag_s`: seconds in [0, 1); when absent, the largest default lag of the joints'
    /// servo models.
    fn tracking_lag(&self, l: Option<&Spanned<f64>>, joints: &[Joint]) -> Result<f64, RobotError> {
        match l {
            Some(l) if !(l.get_ref().is_finite() && (0.0..1.0).contains(l.get_ref())) => {
                Err(self.bad(l, "tracking_lag_s".into(), "seconds in [0, 1)"))
            }
            Some(l) => Ok(*l.get_ref()),
            None => Ok(joints
                .iter()
                .map(|j| super::default_tracking_lag_s(&j.model.name))
                .fold(0.0, f64::max)),
        }
    }

    /// The `[legs]` table: the mode, the knee bend and bounce, the leg lengths, then the geometry
    /// of the dance mode and its gait.
    fn legs(&self, l: &RawLegs) -> Result<Legs, RobotError> {
        let mut legs = Legs::default();
        if let Some(m) = &l.mode {
            legs.mode = match m.get_ref().as_str() {
                "stance" => LegsMode::Stance,
                "mocap" => LegsMode::Mocap,
                "dance" => LegsMode::Dance,
                _ => {
                    return Err(self.bad(
                        m,
                        "legs.mode".into(),
                        "\"stance\", \"mocap\" or \"dance\"",
                    ))
                }
            };
        }
        if let Some(k) = &l.knee_bend_rad {
            legs.knee_bend_rad = *k.get_ref();
            if !(0.0..=2.5).contains(&legs.knee_bend_rad) {
                return Err(self.bad(
                    k,
                    "legs.knee_bend_rad".into(),
                    "a knee flexion in [0, 2.5] rad",
                ));
            }
        }
        if let Some(b) = &l.bounce_rad {
            legs.bounce_rad = *b.get_ref();
            if !(0.0..=1.0).contains(&legs.bounce_rad) {
                return Err(self.bad(b, "legs.bounce_rad".into(), "a knee flexion in [0, 1] rad"));
            }
        }
        if let Some(t) = &l.thigh_m {
            legs.thigh_m = self.positive(t, "legs.thigh_m")?;
        }
        if let Some(s) = &l.shin_m {
            legs.shin_m = self.positive(s, "legs.shin_m")?;
        }
        self.leg_geometry(l, &mut legs)?;
        self.gait(l, &mut legs)?;
        Ok(legs)
    }

    /// The leg geometry of the dance mode: a known model, or the robot's own lengths; either way
    /// with the hip and ankle lengths the file declares.
    fn leg_geometry(&self, l: &RawLegs, legs: &mut Legs) -> Result<(), RobotError> {
        // The leg geometry of the dance mode: a known model, or the robot's own lengths.
        if let Some(m) = &l.model {
            legs.geometry = match m.get_ref().as_str() {
                "op3" => crate::legs::ik::LegGeometry::OP3,
                _ => {
                    return Err(self.bad(
                        m,
                        "legs.model".into(),
                        "\"op3\" (or declare the lengths)",
                    ))
                }
            };
        }
        let g = &mut legs.geometry;
        if l.model.is_none() {
            g.thigh_m = legs.thigh_m;
            g.shin_m = legs.shin_m;
        }
        for (v, key, dst) in [
            (
                &l.hip_half_width_m,
                "legs.hip_half_width_m",
                &mut g.hip_half_width_m,
            ),
            (&l.hip_drop_m, "legs.hip_drop_m", &mut g.hip_drop_m),
            (
                &l.ankle_to_sole_m,
                "legs.ankle_to_sole_m",
                &mut g.ankle_to_sole_m,
            ),
        ] {
            if let Some(v) = v {
                *dst = self.positive(v, key)?;
            }
        }
        Ok(())
    }

    /// The gait of the dance mode: the foot lift, then the sway, waist share, double support and
    /// shortest step, then the stance leg's sag and the torso's lean, each in its range.
    fn gait(&self, l: &RawLegs, legs: &mut Legs) -> Result<(), RobotError> {
        if let Some(h) = &l.step_height_m {
            legs.step_height_m = *h.get_ref();
            if !(0.0..=0.08).contains(&legs.step_height_m) {
                return Err(self.bad(h, "legs.step_height_m".into(), "a foot lift in [0, 0.08] m"));
            }
        }
        for (v, key, range, dst) in [
            (&l.sway, "legs.sway", (0.0, 1.5), &mut legs.sway),
            (
                &l.waist_share,
                "legs.waist_share",
                (0.3, 1.0),
                &mut legs.waist_share,
            ),
            (
                &l.double_support,
                "legs.double_support",
                (0.2, 0.8),
                &mut legs.double_support,
            ),
            (
                &l.min_step_s,
                "legs.min_step_s",
                (0.3, 1.2),
                &mut legs.min_step_s,
            ),
            (
                &l.step_scale,
                "legs.step_scale",
                (0.0, 1.5),
                &mut legs.step_scale,
            ),
        ] {
            if let Some(v) = v {
                if !(range.0..=range.1).contains(v.get_ref()) {
                    let want = format!("a share in [{}, {}]", range.0, range.1);
                    return Err(self.bad(v, key.into(), &want));
                }
                *dst = *v.get_ref();
            }
        }
        for (v, key, limit, dst) in [
            (
                &l.support_hip_roll_rad,
                "legs.support_hip_roll_rad",
                0.2,
                &mut legs.support_hip_roll_rad,
            ),
            (
                &l.support_ankle_roll_rad,
                "legs.support_ankle_roll_rad",
                0.2,
                &mut legs.support_ankle_roll_rad,
            ),
            (&l.lean_rad, "legs.lean_rad", 0.3, &mut legs.lean_rad),
        ] {
            if let Some(v) = v {
                if !(-limit..=limit).contains(v.get_ref()) {
                    let want = format!("an angle in [-{limit}, {limit}] rad");
                    return Err(self.bad(v, key.into(), &want));
                }
                *dst = *v.get_ref();
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_count_from_one() {
        let t = "a = 1\nb = 2\nc = 3\n";
        assert_eq!(line_of(t, 0), 1);
        assert_eq!(line_of(t, 6), 2);
        assert_eq!(line_of(t, 999), 4);
    }

    #[test]
    fn every_part_name_round_trips_and_servo_models_are_known() {
        for p in BodyPart::ALL {
            let json = serde_json::to_value(p).unwrap();
            assert_eq!(
                json.as_str(),
                Some(part_name(p)),
                "the file names are the serde names"
            );
        }
        let m = servo_model("xm430-w350").unwrap();
        assert_eq!(
            (m.model_number, m.ticks_per_rev, m.center_ticks),
            (1020, 4096, 2048)
        );
        assert_eq!(servo_model("sts3215").unwrap().model_number, 777);
        assert!(servo_model("nope").is_none());
    }
}
