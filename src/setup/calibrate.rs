//! Zero offsets from a held pose: with the torque off and the robot held in a known pose (its rest
//! pose, or every joint at zero), each joint's present position says where its horn sits, and so
//! the `zero_offset_ticks` that makes the held pose read as that pose ([`offsets`]). An offset
//! beyond an eighth of a turn means a horn on the wrong tooth or a joint mounted reversed.
//! [`nudge`] picks the small move that shows a joint's direction, inside its limits.

use super::regs::{RegisterMap, Registers};
use crate::bus::BusError;
use crate::robot::{Joint, Robot};
use std::f64::consts::TAU;

/// The pose the robot is held in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pose {
    /// Every joint at its `rest_rad`.
    Rest,
    /// Every joint at 0 rad.
    Zero,
}

impl Pose {
    /// The angle of `joint` in this pose.
    pub fn angle(self, joint: &Joint) -> f64 {
        match self {
            Pose::Rest => joint.rest_rad,
            Pose::Zero => 0.0,
        }
    }
}

/// One joint's calibration.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Offset {
    pub joint: String,
    pub id: u8,
    /// The position read with the joint held in the pose.
    pub present_ticks: i32,
    pub old_offset: i32,
    pub new_offset: i32,
    /// More than an eighth of a turn from the servo's centre.
    pub suspicious: bool,
}

impl Offset {
    /// The warning for a suspicious offset, naming the joint.
    pub fn warning(&self, ticks_per_rev: u32) -> Option<String> {
        self.suspicious.then(|| {
            format!(
                "joint `{}` (id {}): zero offset {:+} ticks is beyond ±1/8 turn ({} ticks): is its horn on the wrong tooth, or the servo mounted reversed (`direction`)?",
                self.joint,
                self.id,
                self.new_offset,
                ticks_per_rev / 8
            )
        })
    }
}

/// The offset that makes `present` ticks read as `angle` on `joint` (its direction kept).
pub fn offset_for(joint: &Joint, angle: f64, present: i32) -> i32 {
    let per_rad = joint.model.ticks_per_rev as f64 / TAU;
    let t =
        present as f64 - joint.model.center_ticks as f64 - joint.direction as f64 * angle * per_rad;
    t.round() as i32
}

/// Each joint's new zero offset from the positions read in `pose` (`present[k]` for
/// `robot.joints[k]`).
pub fn offsets(robot: &Robot, pose: Pose, present: &[i32]) -> Vec<Offset> {
    robot
        .joints
        .iter()
        .zip(present)
        .map(|(j, &p)| {
            let new_offset = offset_for(j, pose.angle(j), p);
            Offset {
                joint: j.name.clone(),
                id: j.id,
                present_ticks: p,
                old_offset: j.zero_offset_ticks,
                new_offset,
                suspicious: new_offset.unsigned_abs() > j.model.ticks_per_rev / 8,
            }
        })
        .collect()
}

/// The present position of each of `ids`, one read each.
pub fn read_positions(
    bus: &mut dyn Registers,
    map: &RegisterMap,
    ids: &[u8],
) -> Vec<Result<i32, BusError>> {
    ids.iter()
        .map(|&id| bus.read(id, map.present_position).map(|b| map.ticks(&b)))
        .collect()
}

/// The guided check's move of one joint: the goal (ticks, on the new offset) at most `step`
/// radians from where the joint is, its positive way, and the step taken. The check is there
/// because the joint's `direction` may be wrong, so the move fits inside the joint's limits either
/// way it turns: it is no larger than the room to the nearer limit. `None` when that room is under
/// a quarter of `step` (or the joint is outside its limits).
pub fn nudge(joint: &Joint, present: i32, step: f64) -> Option<(i32, f64)> {
    let now = joint.from_ticks(present);
    let room = (joint.max_rad - now).min(now - joint.min_rad);
    let d = step.min(room);
    if d < step / 4.0 {
        return None;
    }
    // Whole ticks toward the joint: the goal stays inside the room on both sides.
    let per_rad = joint.model.ticks_per_rev as f64 / TAU;
    let ticks = (d * per_rad).floor() as i32;
    let goal = (present + joint.direction as i32 * ticks)
        .clamp(joint.model.min_ticks, joint.model.max_ticks);
    let taken = (goal - present).abs() as f64 / per_rad;
    (taken >= step / 4.0).then_some((goal, taken))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn robot() -> Robot {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        crate::robot::load(root.join("robots/humanoid.toml")).unwrap()
    }

    #[test]
    fn a_held_rest_pose_gives_back_each_horns_offset() {
        let robot = robot();
        let truth: Vec<i32> = (0..robot.joints.len() as i32)
            .map(|k| 60 * k - 500)
            .collect();
        let present: Vec<i32> = robot
            .joints
            .iter()
            .zip(&truth)
            .map(|(j, &off)| {
                let mut j = j.clone();
                j.zero_offset_ticks = off;
                j.to_ticks(j.rest_rad)
            })
            .collect();
        let got = offsets(&robot, Pose::Rest, &present);
        for (o, &want) in got.iter().zip(&truth) {
            assert!(
                (o.new_offset - want).abs() <= 1,
                "{}: {} vs {want}",
                o.joint,
                o.new_offset
            );
            assert_eq!(o.suspicious, want.abs() > 512, "{}", o.joint);
        }
        let w = got.iter().find(|o| o.suspicious).unwrap();
        assert!(w.warning(4096).unwrap().contains(&format!("`{}`", w.joint)));
    }

    proptest! {
        #[test]
        fn a_nudge_never_leaves_the_limits(k in 0usize..20, off in -600i32..600, at in -0.2f64..1.2, step in 0.01f64..0.5) {
            let robot = robot();
            let mut j = robot.joints[k].clone();
            j.zero_offset_ticks = off;
            let a = j.min_rad + at * (j.max_rad - j.min_rad);
            let present = j.to_ticks(a);
            if let Some((goal, d)) = nudge(&j, present, step) {
                // On the joint as the file says, and mounted the other way round.
                let g = j.from_ticks(goal);
                let mirrored = 2.0 * j.from_ticks(present) - g;
                for a in [g, mirrored] {
                    prop_assert!(a >= j.min_rad - 1e-9 && a <= j.max_rad + 1e-9, "{a} outside {}..{}", j.min_rad, j.max_rad);
                }
                prop_assert!(d > 0.0 && d <= step + 1e-9, "{d}");
                prop_assert!((g - j.from_ticks(present) - d).abs() < 1e-9);
            } else {
                // No room inside the limits, or none inside the servo's ticks.
                let now = j.from_ticks(present);
                let ticks = (step * j.model.ticks_per_rev as f64 / std::f64::consts::TAU).ceil() as i32;
                let end = j.direction as i32 * ticks + present;
                prop_assert!(
                    (j.max_rad - now).min(now - j.min_rad) < step / 4.0 + 2e-3
                        || !(j.model.min_ticks..=j.model.max_ticks).contains(&end),
                    "{now} in {}..{}", j.min_rad, j.max_rad
                );
            }
        }
    }
}
