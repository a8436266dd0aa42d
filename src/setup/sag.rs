//! The stance leg's give under the robot's own weight, measured: how far a standing leg's roll
//! joints sag from their goals while the other foot is in the air. Position-controlled servos
//! hold a load with an error (the load over their stiffness), so the pelvis drops on the swing
//! side by what the stance hip roll and ankle roll give, and a swing foot comes down early. The
//! dance plan adds a sag back at the stance hip ([`crate::legs::plan::DanceOptions::support_hip_roll_rad`]);
//! how much depends on the robot's servos (their gain, its mass), so it is measured on the robot.
//!
//! The probe ([`probe_plan`]) is the legs' own dance, stepping in place: weight transfers
//! [`PROBE_STEP_S`] apart with the robot file's sway, step height and compensation, the arms and
//! head at rest. Every tick the goals are sent and the joints read back; in mid-swing (the swing
//! foot at least [`MID_SWING`] of its highest lift up, the stance foot alone on the floor) the
//! stance leg's hip roll and ankle roll are compared with their goals a tracking lag earlier
//! ([`stance_give`]). The sag the plan adds back is their sum ([`Give::support_hip_roll_rad`]): the
//! leg stands near vertical, so both tip the pelvis toward the swing side about the same axis, and
//! taking all of it at the hip leaves the stance ankle where the ZMP plan wants it.

use crate::legs::plan::{DanceOptions, LegPlan};
use crate::robot::{Channel, Legs, Robot, Side};
use thiserror::Error;

/// Seconds between the probe's weight transfers: a step every other beat at 100 BPM.
pub const PROBE_STEP_S: f64 = 1.2;
/// Weight transfers of the probe (each foot swings half of them, less one).
pub const PROBE_TRANSFERS: usize = 9;
/// Plan time of the probe's first transfer, seconds (the lean comes in before it).
pub const PROBE_LEAD_S: f64 = 1.5;
/// Seconds the probe stands on both feet after its last transfer.
pub const PROBE_TAIL_S: f64 = 1.5;
/// A sample counts when the swing foot is at least this share of its highest lift up.
pub const MID_SWING: f64 = 0.5;
/// Fewest samples per leg for a measurement.
pub const MIN_SAMPLES: usize = 20;

/// What the probe cannot measure.
#[derive(Debug, Error, PartialEq)]
pub enum SagError {
    #[error("no joint of the robot file follows the {side} {what} alone (a drive of one leg channel): the stance leg's give is measured at the hip roll and ankle roll")]
    NoJoint {
        side: &'static str,
        what: &'static str,
    },
    #[error("the robot file's legs do not dance (`[legs] mode`): the give is measured stepping in place, as the dance steps")]
    NotDancing,
    #[error("the {side} leg stood alone for {got} samples read back (at least {want} are needed): did the robot fall, or its reads fail?")]
    TooFew {
        side: &'static str,
        got: usize,
        want: usize,
    },
}

/// The stance leg's measured give, per leg (left, right), radians: positive is the pelvis dropping
/// on the swing side.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Give {
    /// Median of the stance hip roll's goal less its position (abduction lost).
    pub hip_rad: [f64; 2],
    /// Median of the stance ankle roll's position less its goal (the sole's outward turn gained).
    pub ankle_rad: [f64; 2],
    /// Samples measured per leg.
    pub samples: [usize; 2],
}

impl Give {
    /// The sag the plan adds back at the stance hip: the hip's and the ankle's give, the mean of the
    /// two legs.
    pub fn support_hip_roll_rad(&self) -> f64 {
        0.5 * ((self.hip_rad[0] + self.ankle_rad[0]) + (self.hip_rad[1] + self.ankle_rad[1]))
    }
}

/// The probe: the robot file's dance legs stepping in place, a weight transfer every
/// [`PROBE_STEP_S`] from [`PROBE_LEAD_S`], sampled every `dt` seconds.
pub fn probe_plan(legs: &Legs, dt: f64) -> LegPlan {
    let beats: Vec<f64> = (0..PROBE_TRANSFERS)
        .map(|k| PROBE_LEAD_S + k as f64 * PROBE_STEP_S)
        .collect();
    let end = beats.last().copied().unwrap_or(0.0) + PROBE_TAIL_S;
    let o = DanceOptions {
        // The transfers are the beats as given: no half-way points.
        half_way_onset: Some(0.0),
        max_step_s: PROBE_STEP_S + 0.1,
        footsteps: None,
        ..DanceOptions::for_robot(legs)
    };
    LegPlan::new(
        &legs.geometry,
        legs.knee_bend_rad,
        &beats,
        end,
        dt,
        &o,
        &[],
        &|_, _, _| None,
    )
}

/// The robot's joint angles for a plan's leg channels: each joint whose drive follows only leg
/// channels through it, every other joint at its rest angle.
pub fn pose(robot: &Robot, legs: &[f64; 12], out: &mut [f64]) {
    let mut ch = [0.0; Channel::COUNT];
    crate::retarget::planned_legs(legs, &mut ch);
    for ((o, j), d) in out.iter_mut().zip(&robot.joints).zip(&robot.mapping.drives) {
        let of_legs = !d.terms.is_empty() && d.terms.iter().all(|t| t.channel.is_leg());
        *o = if of_legs { d.angle(&ch) } else { j.rest_rad };
    }
}

/// The joints read back for the give: per leg (left, right), the hip roll's and the ankle roll's
/// joint, each with the scale and offset of its one-channel drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollJoints {
    /// `[leg][0 hip, 1 ankle]`: (joint index, drive scale, drive offset).
    pub joints: [[(usize, f64, f64); 2]; 2],
}

impl RollJoints {
    /// The robot's stance roll joints: for each, the joint whose drive is that leg channel alone.
    pub fn of(robot: &Robot) -> Result<RollJoints, SagError> {
        let find = |c: Channel, side: &'static str, what: &'static str| {
            robot
                .mapping
                .drives
                .iter()
                .enumerate()
                .find(|(_, d)| {
                    d.terms.len() == 1 && d.terms[0].channel == c && d.terms[0].scale != 0.0
                })
                .map(|(j, d)| (j, d.terms[0].scale, d.offset))
                .ok_or(SagError::NoJoint { side, what })
        };
        let mut joints = [[(0, 1.0, 0.0); 2]; 2];
        for (k, (side, name)) in [(Side::Left, "left"), (Side::Right, "right")]
            .into_iter()
            .enumerate()
        {
            joints[k][0] = find(Channel::HipRoll(side), name, "hip roll")?;
            joints[k][1] = find(Channel::AnkleRoll(side), name, "ankle roll")?;
        }
        Ok(RollJoints { joints })
    }

    /// The plan's channels of the roll joints from the robot's joint angles: `[hip, ankle]` per
    /// leg (None where a joint was not read).
    pub fn channels(&self, angles: &[Option<f64>]) -> [[Option<f64>; 2]; 2] {
        self.joints.map(|leg| {
            leg.map(|(j, scale, offset)| {
                angles
                    .get(j)
                    .copied()
                    .flatten()
                    .map(|a| (a - offset) / scale)
            })
        })
    }
}

/// The stance leg's give from the probe: `read` holds, per sample, the plan time it was read at
/// and the roll channels read back (`[leg][hip, ankle]`, as [`RollJoints::channels`] gives them).
/// A sample counts for a leg when in the plan that leg's foot is down and the other's is up by
/// [`MID_SWING`] of the plan's highest lift; its goals are the plan's at the read time less `lag_s`
/// (the servos' tracking lag, so a moving goal is not taken for give).
pub fn stance_give(
    plan: &LegPlan,
    lag_s: f64,
    read: &[(f64, [[Option<f64>; 2]; 2])],
) -> Result<Give, SagError> {
    let top = plan
        .lift
        .iter()
        .flat_map(|l| l.iter().copied())
        .fold(0.0f64, f64::max);
    let mut hip: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    let mut ankle: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for &(t, ch) in read {
        if !t.is_finite() || plan.dt <= 0.0 {
            continue;
        }
        let k = (t / plan.dt).round();
        if k < 0.0 || k as usize >= plan.lift.len() {
            continue;
        }
        let lift = plan.lift[k as usize];
        let goal = plan.at(t - lag_s);
        for leg in 0..2 {
            let other = 1 - leg;
            if top <= 0.0 || lift[leg] > 0.0 || lift[other] < MID_SWING * top {
                continue;
            }
            if let [Some(h), Some(a)] = ch[leg] {
                hip[leg].push(goal[leg * 6 + 1] - h);
                ankle[leg].push(a - goal[leg * 6 + 5]);
            }
        }
    }
    for (leg, side) in ["left", "right"].into_iter().enumerate() {
        if hip[leg].len() < MIN_SAMPLES {
            return Err(SagError::TooFew {
                side,
                got: hip[leg].len(),
                want: MIN_SAMPLES,
            });
        }
    }
    // Both legs hold at least MIN_SAMPLES, so neither median is empty.
    let median = |v: Vec<f64>| crate::beats::eval::median(v).unwrap_or(0.0);
    Ok(Give {
        samples: [hip[0].len(), hip[1].len()],
        hip_rad: hip.map(median),
        ankle_rad: ankle.map(median),
    })
}

/// The robot file's legs as the probe needs them: dancing.
pub fn check_legs(robot: &Robot) -> Result<&Legs, SagError> {
    let legs = &robot.mapping.legs;
    if legs.mode != crate::robot::LegsMode::Dance {
        return Err(SagError::NotDancing);
    }
    Ok(legs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn humanoid() -> Robot {
        let text = include_str!("../../robots/humanoid.toml");
        crate::robot::parse_str(text, "humanoid.toml").unwrap()
    }

    /// What a robot whose stance hip roll gives `hip` and ankle roll `ankle` reads back, `lag_s`
    /// behind the goals, for a plan: the give only where a leg stands alone.
    fn read_back(
        plan: &LegPlan,
        lag_s: f64,
        hip: [f64; 2],
        ankle: [f64; 2],
    ) -> Vec<(f64, [[Option<f64>; 2]; 2])> {
        (0..plan.channels.len())
            .map(|k| {
                let t = k as f64 * plan.dt;
                let goal = plan.at(t - lag_s);
                let lift = plan.lift[k];
                let mut ch = [[None; 2]; 2];
                for leg in 0..2 {
                    let alone = lift[leg] == 0.0 && lift[1 - leg] > 0.0;
                    let w = if alone { 1.0 } else { 0.0 };
                    ch[leg] = [
                        Some(goal[leg * 6 + 1] - w * hip[leg]),
                        Some(goal[leg * 6 + 5] + w * ankle[leg]),
                    ];
                }
                (t, ch)
            })
            .collect()
    }

    #[test]
    fn the_probe_steps_each_foot_in_place_with_the_robot_files_dance() {
        let r = humanoid();
        let plan = probe_plan(&r.mapping.legs, 0.01);
        assert_eq!(plan.touchdowns.len(), PROBE_TRANSFERS);
        let stepped = plan.touchdowns.iter().filter(|t| t.stepped).count();
        assert_eq!(stepped, PROBE_TRANSFERS - 1);
        for foot in 0..2 {
            let top = plan.lift.iter().map(|l| l[foot]).fold(0.0, f64::max);
            assert!(top > 0.03, "foot {foot} lifts {top} m");
        }
        assert!(plan.feet.iter().flatten().all(|p| p.x == 0.0 && p.y == 0.0));
        assert_eq!(plan.clamped, 0);
    }

    #[test]
    fn the_give_is_read_where_one_leg_stands_alone_and_the_lag_is_not_taken_for_it() {
        let r = humanoid();
        let plan = probe_plan(&r.mapping.legs, 0.01);
        let read = read_back(&plan, 0.065, [0.03, 0.04], [0.01, 0.02]);
        let g = stance_give(&plan, 0.065, &read).unwrap();
        for (got, want) in g
            .hip_rad
            .iter()
            .zip([0.03, 0.04])
            .chain(g.ankle_rad.iter().zip([0.01, 0.02]))
        {
            assert!((got - want).abs() < 1e-9, "{g:?}");
        }
        assert!((g.support_hip_roll_rad() - 0.05).abs() < 1e-9, "{g:?}");
        assert!(g.samples.iter().all(|&n| n >= MIN_SAMPLES), "{g:?}");
        // The same reads taken without the lag: the moving goals are off by more than the give.
        let off = stance_give(&plan, 0.0, &read).unwrap();
        assert!(off != g, "{off:?}");
        // Stiffer servos give less, and the value written follows them.
        let stiff = stance_give(
            &plan,
            0.065,
            &read_back(&plan, 0.065, [0.02, 0.02], [0.005, 0.005]),
        )
        .unwrap();
        assert!((stiff.support_hip_roll_rad() - 0.025).abs() < 1e-9);
    }

    #[test]
    fn a_leg_that_never_stood_alone_is_an_error_not_a_number() {
        let r = humanoid();
        let plan = probe_plan(&r.mapping.legs, 0.01);
        let mut read = read_back(&plan, 0.065, [0.03; 2], [0.01; 2]);
        // The right leg's reads failed (or the robot lay on the floor).
        for (_, ch) in read.iter_mut() {
            ch[1] = [None, None];
        }
        let e = stance_give(&plan, 0.065, &read).unwrap_err();
        assert!(
            matches!(
                e,
                SagError::TooFew {
                    side: "right",
                    got: 0,
                    ..
                }
            ),
            "{e}"
        );
        assert!(matches!(
            stance_give(&plan, 0.065, &[]),
            Err(SagError::TooFew { side: "left", .. })
        ));
        // Reads at times outside the plan count for nothing, and do not panic.
        let odd = vec![
            (f64::NAN, [[Some(0.0); 2]; 2]),
            (-5.0, [[Some(0.0); 2]; 2]),
            (1e9, [[Some(0.0); 2]; 2]),
        ];
        assert!(stance_give(&plan, 0.065, &odd).is_err());
    }

    #[test]
    fn the_probes_pose_moves_the_legs_and_holds_the_rest_at_rest() {
        let r = humanoid();
        let plan = probe_plan(&r.mapping.legs, 0.01);
        let roll = RollJoints::of(&r).unwrap();
        let mut out = vec![0.0; r.joints.len()];
        let k = plan.channels.len() / 2;
        pose(&r, &plan.channels[k], &mut out);
        let angles: Vec<Option<f64>> = out.iter().copied().map(Some).collect();
        let ch = roll.channels(&angles);
        for (leg, [hip, ankle]) in ch.iter().enumerate() {
            assert!((hip.unwrap() - plan.channels[k][leg * 6 + 1]).abs() < 1e-12);
            assert!((ankle.unwrap() - plan.channels[k][leg * 6 + 5]).abs() < 1e-12);
        }
        for (j, joint) in r.joints.iter().enumerate() {
            if !joint.name.contains("hip")
                && !joint.name.contains("knee")
                && !joint.name.contains("ank")
            {
                assert_eq!(out[j], joint.rest_rad, "{}", joint.name);
            }
        }
    }

    #[test]
    fn a_robot_without_a_hip_roll_joint_or_dancing_legs_is_refused() {
        let mut r = humanoid();
        assert!(check_legs(&r).is_ok());
        for d in r.mapping.drives.iter_mut() {
            if d.terms
                .iter()
                .any(|t| t.channel == Channel::HipRoll(Side::Right))
            {
                d.terms.clear();
            }
        }
        assert_eq!(
            RollJoints::of(&r),
            Err(SagError::NoJoint {
                side: "right",
                what: "hip roll"
            })
        );
        r.mapping.legs.mode = crate::robot::LegsMode::Stance;
        assert_eq!(check_legs(&r).err(), Some(SagError::NotDancing));
    }
}
