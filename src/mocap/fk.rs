//! Forward kinematics: a BVH frame's channel values to world positions and orientations.
//!
//! A joint's local transform is a translation (its `OFFSET` plus any position channels) followed by
//! its rotation channels composed in file order (`Zrotation Xrotation Yrotation` is `Rz·Rx·Ry`),
//! degrees. World space is the file's (Y up); [`pose_of_frame`] scales it so the rig's rest pose is
//! one unit tall.

use super::bvh::{Bvh, Channel};
use super::skeleton::SkeletonProfile;
use super::{BodyPart, BodyPose};
use glam::{Quat, Vec3};

/// World position and orientation of one joint, file units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointWorld {
    pub pos: Vec3,
    pub rot: Quat,
}

/// World transforms of every joint for one frame row (`values.len() == bvh.channel_count`), written
/// into `out` (cleared first), indexed like `bvh.joints`.
pub fn joint_transforms(bvh: &Bvh, values: &[f32], out: &mut Vec<JointWorld>) {
    out.clear();
    for j in &bvh.joints {
        let mut t = j.offset;
        let mut r = Quat::IDENTITY;
        for (k, c) in j.channels.iter().enumerate() {
            let v = values[j.first_channel + k];
            match c {
                Channel::Xposition => t.x += v,
                Channel::Yposition => t.y += v,
                Channel::Zposition => t.z += v,
                rot => r *= Quat::from_axis_angle(rot.axis(), v.to_radians()),
            }
        }
        let w = match j.parent {
            Some(p) => {
                let pw = out[p];
                JointWorld {
                    pos: pw.pos + pw.rot * t,
                    rot: (pw.rot * r).normalize(),
                }
            }
            None => JointWorld { pos: t, rot: r },
        };
        out.push(w);
    }
}

/// The body pose of one frame row: positions in body heights, rotations relative to the rest pose.
pub fn pose_of_frame(bvh: &Bvh, profile: &SkeletonProfile, values: &[f32]) -> BodyPose {
    let mut scratch = Vec::with_capacity(bvh.joints.len());
    pose_with(bvh, profile, values, &mut scratch)
}

fn pose_with(
    bvh: &Bvh,
    profile: &SkeletonProfile,
    values: &[f32],
    scratch: &mut Vec<JointWorld>,
) -> BodyPose {
    joint_transforms(bvh, values, scratch);
    let s = 1.0 / profile.height;
    let mut pose = BodyPose {
        pos: [Vec3::ZERO; BodyPart::COUNT],
        rot: [Quat::IDENTITY; BodyPart::COUNT],
    };
    for (k, &j) in profile.joints.iter().enumerate() {
        pose.pos[k] = scratch[j].pos * s;
        pose.rot[k] = scratch[j].rot;
    }
    pose
}

/// The body pose of every frame of a clip, computed once.
pub fn clip_poses(bvh: &Bvh, profile: &SkeletonProfile) -> Vec<BodyPose> {
    let mut scratch = Vec::with_capacity(bvh.joints.len());
    bvh.frame_rows()
        .map(|row| pose_with(bvh, profile, row, &mut scratch))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::bvh::parse_str;

    #[test]
    fn rotations_compose_in_channel_order_and_offsets_follow_the_parent() {
        // Root at (1,0,0) rotated 90° about Z then the child one unit up: +Y rotates to -X.
        let b = parse_str(
            "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT b\n{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n1 0 0 90 0 0 0 0 0\n",
        )
        .unwrap();
        let mut out = Vec::new();
        joint_transforms(&b, b.frame(0), &mut out);
        assert!((out[0].pos - Vec3::new(1.0, 0.0, 0.0)).length() < 1e-6);
        assert!(
            (out[1].pos - Vec3::new(0.0, 0.0, 0.0)).length() < 1e-6,
            "{:?}",
            out[1].pos
        );
        // Z then X: a Z·X rotation differs from X·Z; check the order is the file's.
        let b2 = parse_str(
            "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 2 Zrotation Xrotation\nJOINT b\n{\nOFFSET 0 1 0\nCHANNELS 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n90 90\n",
        )
        .unwrap();
        joint_transforms(&b2, b2.frame(0), &mut out);
        // Rz(90)·Rx(90)·(0,1,0): Rx takes +Y to +Z, Rz leaves Z alone.
        assert!((out[1].pos - Vec3::Z).length() < 1e-5, "{:?}", out[1].pos);
    }
}
