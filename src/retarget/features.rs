//! The human angles ([`Channel`]s) measured on one [`BodyPose`]: directions and relative rotations
//! in the dancer's own body frames, so neither where the dancer stands or faces, nor the rig's rest
//! pose or bone lengths change them. Definitions: `robots/README.md`.

use crate::mocap::{BodyPart as P, BodyPose};
use crate::robot::{Channel, Legs, Side};
use glam::{DMat3, DQuat, DVec3, EulerRot};
use std::f64::consts::PI;

/// How far the arm pitch leans towards 0 near the T-pose, where pitch is undefined (the shoulder's
/// gimbal point): `pitch = atan2(x, -z + K·y²)` in the arm's side frame.
const PITCH_BIAS: f64 = 0.15;

/// One value per [`Channel`], indexed by [`Channel::index`].
pub type Channels = [f64; Channel::COUNT];

/// An orthonormal body frame: forward, left, up (world vectors).
#[derive(Clone, Copy, Debug)]
struct Frame {
    fwd: DVec3,
    left: DVec3,
    up: DVec3,
}

impl Frame {
    /// A frame from an up direction and a rough left direction (made orthogonal to up).
    fn new(up: DVec3, left_rough: DVec3) -> Frame {
        let up = up.try_normalize().unwrap_or(DVec3::Y);
        let l = left_rough - up * left_rough.dot(up);
        let left = l
            .try_normalize()
            .unwrap_or_else(|| up.any_orthonormal_vector());
        Frame {
            fwd: left.cross(up),
            left,
            up,
        }
    }

    /// A world vector in this frame's coordinates (x forward, y left, z up).
    fn local(&self, v: DVec3) -> DVec3 {
        DVec3::new(v.dot(self.fwd), v.dot(self.left), v.dot(self.up))
    }

    fn quat(&self) -> DQuat {
        DQuat::from_mat3(&DMat3::from_cols(self.fwd, self.left, self.up))
    }
}

fn p(pose: &BodyPose, part: P) -> DVec3 {
    pose.at(part).as_dvec3()
}

fn q(pose: &BodyPose, part: P) -> DQuat {
    let r = pose.rot_of(part);
    DQuat::from_xyzw(r.x as f64, r.y as f64, r.z as f64, r.w as f64).normalize()
}

fn angle_between(a: DVec3, b: DVec3) -> f64 {
    match (a.try_normalize(), b.try_normalize()) {
        (Some(a), Some(b)) => a.dot(b).clamp(-1.0, 1.0).acos(),
        _ => 0.0,
    }
}

/// The chest frame: up from the spine to the neck, left from the right shoulder to the left.
fn chest_frame(pose: &BodyPose) -> Frame {
    let up = p(pose, P::Neck) - p(pose, P::Spine);
    let up = if up.length_squared() > 1e-12 {
        up
    } else {
        p(pose, P::Neck) - p(pose, P::Pelvis)
    };
    let left = p(pose, P::LeftUpperArm) - p(pose, P::RightUpperArm);
    let left = if left.length_squared() > 1e-12 {
        left
    } else {
        p(pose, P::LeftThigh) - p(pose, P::RightThigh)
    };
    Frame::new(up, left)
}

/// The pelvis heading frame: world up, left from the right hip to the left, on the floor.
fn pelvis_frame(pose: &BodyPose) -> Frame {
    let left = p(pose, P::LeftThigh) - p(pose, P::RightThigh);
    let left = if (left - DVec3::Y * left.y).length_squared() > 1e-12 {
        left
    } else {
        chest_frame(pose).left
    };
    Frame::new(DVec3::Y, left)
}

/// Shoulder pitch, roll and elevation of one upper arm (see [`Channel::ArmPitch`]).
pub(crate) fn arm_angles(d_local: DVec3, side: Side) -> (f64, f64, f64) {
    let d = DVec3::new(d_local.x, d_local.y * side.sign(), d_local.z)
        .try_normalize()
        .unwrap_or(DVec3::NEG_Z);
    let elevation = (-d.z).clamp(-1.0, 1.0).acos();
    let mut pitch = d.x.atan2(-d.z + PITCH_BIAS * d.y * d.y);
    // Put the branch cut behind and above the shoulder, where a human arm rarely goes.
    if pitch < -0.75 * PI {
        pitch += 2.0 * PI;
    }
    let u = DVec3::new(pitch.sin(), 0.0, -pitch.cos());
    let roll = d.dot(u).atan2(d.y);
    (pitch, roll, elevation)
}

/// Hip and ankle angles for an ankle target `a` (relative to the hip, in the pelvis frame mirrored
/// to the left side, in units of the robot's leg length `l1 + l2`): (hip pitch, hip roll, knee,
/// ankle pitch, ankle roll), soles flat.
pub(crate) fn leg_ik(a: DVec3, l1: f64, l2: f64) -> [f64; 5] {
    let len = l1 + l2;
    let a = a * len;
    let d = a.length().clamp(0.45 * len, len);
    let dir = a.try_normalize().unwrap_or(DVec3::NEG_Z);
    let roll = dir.y.atan2(-dir.z);
    let fwd = dir.x.atan2((dir.y * dir.y + dir.z * dir.z).sqrt());
    let knee = PI
        - ((l1 * l1 + l2 * l2 - d * d) / (2.0 * l1 * l2))
            .clamp(-1.0, 1.0)
            .acos();
    let a1 = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d))
        .clamp(-1.0, 1.0)
        .acos();
    let hip_pitch = fwd + a1;
    [hip_pitch, roll, knee, knee - hip_pitch, -roll]
}

/// Measures every non-leg channel of `pose` into `out`, and the leg channels too when `mocap_legs`
/// (the stance leaves them to [`stance_legs`]).
pub(crate) fn measure(pose: &BodyPose, legs: &Legs, mocap_legs: bool, out: &mut Channels) {
    let chest = chest_frame(pose);
    for side in [Side::Left, Side::Right] {
        let (sh, el, ha) = match side {
            Side::Left => (P::LeftUpperArm, P::LeftForearm, P::LeftHand),
            Side::Right => (P::RightUpperArm, P::RightForearm, P::RightHand),
        };
        let upper = p(pose, el) - p(pose, sh);
        let fore = p(pose, ha) - p(pose, el);
        let (pitch, roll, elev) = arm_angles(chest.local(upper), side);
        out[Channel::ArmPitch(side).index()] = pitch;
        out[Channel::ArmRoll(side).index()] = roll;
        out[Channel::ArmElevation(side).index()] = elev;
        out[Channel::Elbow(side).index()] = angle_between(upper, fore);
    }

    // Head against the chest: the head's rotation beyond the chest's, in the chest's axes.
    let cq = chest.quat();
    let rel = cq.inverse() * (q(pose, P::Head) * q(pose, P::Chest).inverse()) * cq;
    let (yaw, pitch, _roll) = rel.to_euler(EulerRot::ZYX);
    out[Channel::HeadPan.index()] = yaw;
    out[Channel::HeadTilt.index()] = -pitch;

    // Torso: the chest against the pelvis heading.
    let pelvis = pelvis_frame(pose);
    let torso_up = (p(pose, P::Neck) - p(pose, P::Pelvis))
        .try_normalize()
        .unwrap_or(DVec3::Y);
    let up_l = pelvis.local(torso_up);
    let left_l = pelvis.local(chest.left);
    out[Channel::ChestYaw.index()] = (-left_l.x).atan2(left_l.y);
    out[Channel::ChestPitch.index()] = up_l.x.atan2(up_l.z);
    out[Channel::ChestRoll.index()] = up_l.y.atan2(up_l.z);

    if mocap_legs {
        mocap_legs_into(pose, &pelvis, legs, out);
    }
}

fn mocap_legs_into(pose: &BodyPose, pelvis: &Frame, legs: &Legs, out: &mut Channels) {
    let parts = [
        (Side::Left, P::LeftThigh, P::LeftShin, P::LeftFoot),
        (Side::Right, P::RightThigh, P::RightShin, P::RightFoot),
    ];
    let mut target = [DVec3::ZERO; 2];
    for (k, &(_, hip, knee, ankle)) in parts.iter().enumerate() {
        let (h, kn, an) = (p(pose, hip), p(pose, knee), p(pose, ankle));
        let len = (kn - h).length() + (an - kn).length();
        target[k] = if len > 1e-9 {
            pelvis.local(an - h) / len
        } else {
            DVec3::NEG_Z
        };
    }
    // Keep the pelvis over the feet: take out the feet's common offset on the floor.
    let mean = (target[0] + target[1]) * 0.5;
    for t in &mut target {
        t.x -= mean.x;
        t.y -= mean.y;
    }
    for (k, &(side, _, _, ankle)) in parts.iter().enumerate() {
        let a = DVec3::new(target[k].x, target[k].y * side.sign(), target[k].z);
        let [hp, hr, kn, ap, ar] = leg_ik(a, legs.thigh_m, legs.shin_m);
        // Hip turn: the foot's rotation beyond the pelvis's, about the vertical.
        let rel = q(pose, ankle) * q(pose, P::Pelvis).inverse();
        let (yaw, _, _) = rel.to_euler(EulerRot::YXZ);
        out[Channel::HipYaw(side).index()] = side.sign() * yaw;
        out[Channel::HipRoll(side).index()] = hr;
        out[Channel::HipPitch(side).index()] = hp;
        out[Channel::Knee(side).index()] = kn;
        out[Channel::AnklePitch(side).index()] = ap;
        out[Channel::AnkleRoll(side).index()] = ar;
    }
}

/// The stance: knees bent by `knee` radians, hips and ankles half each, soles flat, feet under the
/// hips, no turn.
pub(crate) fn stance_legs(knee: f64, out: &mut Channels) {
    for side in [Side::Left, Side::Right] {
        out[Channel::HipYaw(side).index()] = 0.0;
        out[Channel::HipRoll(side).index()] = 0.0;
        out[Channel::HipPitch(side).index()] = 0.5 * knee;
        out[Channel::Knee(side).index()] = knee;
        out[Channel::AnklePitch(side).index()] = 0.5 * knee;
        out[Channel::AnkleRoll(side).index()] = 0.0;
    }
}

/// The legs of a plan: per leg (left, then right) hip yaw, hip roll, hip pitch, knee, ankle pitch,
/// ankle roll, in the channels' conventions.
pub(crate) fn planned_legs(legs: &[f64; 12], out: &mut Channels) {
    for (k, side) in [Side::Left, Side::Right].into_iter().enumerate() {
        let l = &legs[k * 6..k * 6 + 6];
        out[Channel::HipYaw(side).index()] = l[0];
        out[Channel::HipRoll(side).index()] = l[1];
        out[Channel::HipPitch(side).index()] = l[2];
        out[Channel::Knee(side).index()] = l[3];
        out[Channel::AnklePitch(side).index()] = l[4];
        out[Channel::AnkleRoll(side).index()] = l[5];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn arm_angles_of_the_reference_directions() {
        for side in [Side::Left, Side::Right] {
            let s = side.sign();
            let (p, r, e) = arm_angles(DVec3::new(0.0, s, 0.0), side);
            assert!(
                close(p, 0.0) && close(r, 0.0) && close(e, FRAC_PI_2),
                "T-pose: {p} {r} {e}"
            );
            let (p, r, e) = arm_angles(DVec3::NEG_Z, side);
            assert!(
                close(p, 0.0) && close(r, FRAC_PI_2) && close(e, 0.0),
                "down: {p} {r} {e}"
            );
            let (p, r, _) = arm_angles(DVec3::X, side);
            assert!(
                close(p, FRAC_PI_2) && close(r, FRAC_PI_2),
                "forward: {p} {r}"
            );
            let (p, r, e) = arm_angles(DVec3::Z, side);
            assert!(
                close(p, PI) && close(r, FRAC_PI_2) && close(e, PI),
                "up: {p} {r} {e}"
            );
            let (p, _, _) = arm_angles(DVec3::new(-1.0, 0.0, 0.0), side);
            assert!(close(p, -FRAC_PI_2), "back: {p}");
        }
    }

    #[test]
    fn arm_angles_reproduce_the_direction_away_from_the_gimbal_point() {
        // Any direction whose pitch is well defined is rebuilt exactly from (pitch, roll).
        for &(x, y, z) in &[
            (0.3, 0.2, -0.9),
            (0.7, -0.3, 0.2),
            (-0.4, 0.5, -0.6),
            (0.2, 0.1, 0.9),
        ] {
            let d = DVec3::new(x, y, z).normalize();
            let (p, r, _) = arm_angles(d, Side::Left);
            let u = DVec3::new(p.sin(), 0.0, -p.cos());
            let back = DVec3::Y * r.cos() + u * r.sin();
            assert!(
                (back - d).length() < 0.05 * (1.0 + y.abs() * 4.0),
                "{d} -> ({p}, {r}) -> {back}"
            );
        }
    }

    #[test]
    fn leg_ik_keeps_soles_flat_and_a_straight_down_target_under_the_hip() {
        let [hp, hr, kn, ap, ar] = leg_ik(DVec3::new(0.0, 0.0, -0.9), 0.11, 0.11);
        assert!(close(hr, 0.0) && close(ar, 0.0));
        assert!(
            kn > 0.3 && (hp - kn / 2.0).abs() < 1e-9 && (ap - kn / 2.0).abs() < 1e-9,
            "{hp} {kn} {ap}"
        );
        // Foot forward: the hip flexes more than half the knee.
        let [hp2, _, kn2, ap2, _] = leg_ik(DVec3::new(0.3, 0.0, -0.85), 0.11, 0.11);
        assert!(hp2 > kn2 / 2.0 && close(ap2, kn2 - hp2));
        // Foot out to the side: the hip rolls outward and the ankle takes it back.
        let [_, hr3, _, _, ar3] = leg_ik(DVec3::new(0.0, 0.2, -0.9), 0.11, 0.11);
        assert!(hr3 > 0.1 && close(ar3, -hr3));
    }
}
