//! The skeleton and the body: the Mixamo-style joint hierarchy (metres, Y up, facing +Z, T-pose at
//! zero rotation), the keyframe interpolation, and the mapping of controls onto joint rotations —
//! arm directions in the chest frame, the torso and head split over their joints, and two-bone leg
//! inverse kinematics that keeps the feet where the controls put them.

use glam::{DQuat, DVec3, EulerRot};

use super::controls::{Pose, C, N};
use super::figures::{Ease, Key};
use super::Error;

/// One joint of the skeleton.
pub struct Joint {
    pub name: &'static str,
    /// Index of the parent in [`JOINTS`] (`None` for the root).
    pub parent: Option<usize>,
    /// Offset from the parent joint at rest, metres.
    pub offset: [f64; 3],
    /// Offset of the end site, for joints that end a chain.
    pub end: Option<[f64; 3]>,
}

/// Joint indices, in [`JOINTS`] order (depth first, the order of the BVH hierarchy).
#[allow(dead_code)] // the complete list; the toes are only named by the tests
pub mod j {
    pub const HIPS: usize = 0;
    pub const SPINE: usize = 1;
    pub const SPINE1: usize = 2;
    pub const NECK: usize = 3;
    pub const HEAD: usize = 4;
    pub const L_SHOULDER: usize = 5;
    pub const L_ARM: usize = 6;
    pub const L_FOREARM: usize = 7;
    pub const L_HAND: usize = 8;
    pub const R_SHOULDER: usize = 9;
    pub const R_ARM: usize = 10;
    pub const R_FOREARM: usize = 11;
    pub const R_HAND: usize = 12;
    pub const L_UPLEG: usize = 13;
    pub const L_LEG: usize = 14;
    pub const L_FOOT: usize = 15;
    pub const L_TOE: usize = 16;
    pub const R_UPLEG: usize = 17;
    pub const R_LEG: usize = 18;
    pub const R_FOOT: usize = 19;
    pub const R_TOE: usize = 20;
}

const fn joint(
    name: &'static str,
    parent: usize,
    offset: [f64; 3],
    end: Option<[f64; 3]>,
) -> Joint {
    Joint {
        name,
        parent: Some(parent),
        offset,
        end,
    }
}

/// Thigh and shin lengths, metres.
pub const THIGH: f64 = 0.42;
pub const SHIN: f64 = 0.41;
/// Height of the ankle above the floor with the foot flat, metres.
pub const ANKLE_HEIGHT: f64 = 0.08;
/// Height of the hips (the root) with `bounce = 0`: knees slightly bent, metres.
pub const HIPS_HEIGHT: f64 = 0.955;
/// Half the distance between the feet at their place, metres (the hip joints' spacing).
pub const FOOT_HALF_SPACING: f64 = 0.09;

/// The skeleton: about 1.69 m from the ankles' floor to the top of the head at `bounce = 0`.
pub const JOINTS: [Joint; 21] = [
    Joint {
        name: "Hips",
        parent: None,
        offset: [0.0, 0.0, 0.0],
        end: None,
    },
    joint("Spine", j::HIPS, [0.0, 0.10, 0.0], None),
    joint("Spine1", j::SPINE, [0.0, 0.15, 0.0], None),
    joint("Neck", j::SPINE1, [0.0, 0.21, 0.0], None),
    joint("Head", j::NECK, [0.0, 0.10, 0.0], Some([0.0, 0.18, 0.0])),
    joint("LeftShoulder", j::SPINE1, [0.04, 0.17, 0.0], None),
    joint("LeftArm", j::L_SHOULDER, [0.13, 0.0, 0.0], None),
    joint("LeftForeArm", j::L_ARM, [0.28, 0.0, 0.0], None),
    joint(
        "LeftHand",
        j::L_FOREARM,
        [0.25, 0.0, 0.0],
        Some([0.17, 0.0, 0.0]),
    ),
    joint("RightShoulder", j::SPINE1, [-0.04, 0.17, 0.0], None),
    joint("RightArm", j::R_SHOULDER, [-0.13, 0.0, 0.0], None),
    joint("RightForeArm", j::R_ARM, [-0.28, 0.0, 0.0], None),
    joint(
        "RightHand",
        j::R_FOREARM,
        [-0.25, 0.0, 0.0],
        Some([-0.17, 0.0, 0.0]),
    ),
    joint("LeftUpLeg", j::HIPS, [FOOT_HALF_SPACING, -0.06, 0.0], None),
    joint("LeftLeg", j::L_UPLEG, [0.0, -THIGH, 0.0], None),
    joint("LeftFoot", j::L_LEG, [0.0, -SHIN, 0.0], None),
    joint(
        "LeftToeBase",
        j::L_FOOT,
        [0.0, -0.06, 0.12],
        Some([0.0, 0.0, 0.07]),
    ),
    joint(
        "RightUpLeg",
        j::HIPS,
        [-FOOT_HALF_SPACING, -0.06, 0.0],
        None,
    ),
    joint("RightLeg", j::R_UPLEG, [0.0, -THIGH, 0.0], None),
    joint("RightFoot", j::R_LEG, [0.0, -SHIN, 0.0], None),
    joint(
        "RightToeBase",
        j::R_FOOT,
        [0.0, -0.06, 0.12],
        Some([0.0, 0.0, 0.07]),
    ),
];

/// One frame of the skeleton: the root position and every joint's local rotation.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub root: DVec3,
    pub rot: [DQuat; 21],
}

impl Frame {
    /// Every joint's Euler angles for the BVH channels `Zrotation Xrotation Yrotation`, degrees.
    pub fn euler_zxy_deg(&self) -> [[f64; 3]; 21] {
        self.rot.map(|q| {
            let (z, x, y) = q.to_euler(EulerRot::ZXY);
            [z.to_degrees(), x.to_degrees(), y.to_degrees()]
        })
    }

    /// World positions and rotations of every joint (forward kinematics).
    #[allow(dead_code)] // used by the tests' checks on the generated motion
    pub fn world(&self) -> ([DVec3; 21], [DQuat; 21]) {
        let mut pos = [DVec3::ZERO; 21];
        let mut rot = [DQuat::IDENTITY; 21];
        for (i, jt) in JOINTS.iter().enumerate() {
            match jt.parent {
                None => {
                    pos[i] = self.root + DVec3::from(jt.offset);
                    rot[i] = self.rot[i];
                }
                Some(p) => {
                    pos[i] = pos[p] + rot[p] * DVec3::from(jt.offset);
                    rot[i] = rot[p] * self.rot[i];
                }
            }
        }
        (pos, rot)
    }
}

fn rx(deg: f64) -> DQuat {
    DQuat::from_rotation_x(deg.to_radians())
}
fn ry(deg: f64) -> DQuat {
    DQuat::from_rotation_y(deg.to_radians())
}
fn rz(deg: f64) -> DQuat {
    DQuat::from_rotation_z(deg.to_radians())
}

/// `q` raised to the power `t` (the rotation about the same axis by `t` times the angle).
fn part(q: DQuat, t: f64) -> DQuat {
    DQuat::IDENTITY.slerp(q, t)
}

// A `hit` key, like a `stop`, has zero velocity: the motion comes to rest on the key and leaves from
// it. A hit that arrived and left fast (the tangents 2.5 times the secants this generator once used)
// slowed down in the middle of every segment instead, so the speed of the arms and head — what a
// viewer sees as the accents, their local minima — fell as often on the "and" as on the beat.

/// The value of every control at every frame `0..=last key frame`, by cubic Hermite segments
/// whose tangents follow each key's [`Ease`] and never overshoot the keys.
pub fn sample(keys: &[Key]) -> Vec<Pose> {
    let last = keys.last().map_or(0, |k| k.frame);
    let mut out = vec![Pose::default(); last + 1];
    for c in 0..N {
        let p: Vec<f64> = keys.iter().map(|k| k.pose.0[c]).collect();
        let f: Vec<f64> = keys.iter().map(|k| k.frame as f64).collect();
        let secant = |i: usize| (p[i + 1] - p[i]) / (f[i + 1] - f[i]);
        // The tangent of key `i` on the side of segment `seg` (`seg` is `i - 1` or `i`).
        let tangent = |i: usize, seg: usize| -> f64 {
            let s = secant(seg);
            let m = match keys[i].ease {
                Ease::Stop | Ease::Hit => 0.0,
                Ease::Smooth => {
                    if i == 0 || i + 1 == keys.len() {
                        s
                    } else if secant(i - 1) * secant(i) <= 0.0 {
                        0.0
                    } else {
                        (p[i + 1] - p[i - 1]) / (f[i + 1] - f[i - 1])
                    }
                }
            };
            if s == 0.0 || m * s < 0.0 {
                0.0
            } else {
                m.clamp(-3.0 * s.abs(), 3.0 * s.abs())
            }
        };
        for seg in 0..keys.len().saturating_sub(1) {
            let (f0, f1) = (keys[seg].frame, keys[seg + 1].frame);
            let h = (f1 - f0) as f64;
            let (m0, m1) = (tangent(seg, seg) * h, tangent(seg + 1, seg) * h);
            for (fr, slot) in out.iter_mut().enumerate().take(f1 + 1).skip(f0) {
                let t = (fr - f0) as f64 / h;
                let (t2, t3) = (t * t, t * t * t);
                let v = (2.0 * t3 - 3.0 * t2 + 1.0) * p[seg]
                    + (t3 - 2.0 * t2 + t) * m0
                    + (-2.0 * t3 + 3.0 * t2) * p[seg + 1]
                    + (t3 - t2) * m1;
                slot.0[c] = v;
            }
        }
        // Keys exactly: a hub frame must be the hub, not a rounding of it.
        for k in keys {
            out[k.frame].0[c] = k.pose.0[c];
        }
    }
    out
}

/// Why a pose could not be put on the skeleton.
#[derive(Debug)]
pub enum PoseError {
    /// The foot is out of the leg's reach from the hip.
    Unreachable { left: bool, distance_m: f64 },
}

/// The skeleton frame for one pose.
pub fn frame_of(pose: &Pose) -> Result<Frame, PoseError> {
    let v = |c: C| pose.get(c);
    let cm = |c: C| pose.get(c) / 100.0;
    let heading = ry(v(C::Turn));
    let mut rot = [DQuat::IDENTITY; 21];

    // Pelvis, torso (relative to the heading, not to the pelvis), head (relative to the chest).
    let root = heading * DVec3::new(cm(C::Sway), 0.0, cm(C::Shift))
        + DVec3::new(0.0, HIPS_HEIGHT - cm(C::Bounce), 0.0);
    let hips = ry(v(C::Turn) + v(C::HipYaw)) * rz(v(C::HipRoll));
    rot[j::HIPS] = hips;
    let chest = ry(v(C::Turn) + v(C::Twist)) * rz(-v(C::Side)) * rx(v(C::Lean));
    let torso = hips.inverse() * chest;
    rot[j::SPINE] = part(torso, 0.5);
    rot[j::SPINE1] = rot[j::SPINE].inverse() * torso;
    let head = ry(v(C::Look)) * rz(-v(C::Tilt)) * rx(v(C::Nod));
    rot[j::NECK] = part(head, 0.4);
    rot[j::HEAD] = rot[j::NECK].inverse() * head;

    // Arms: direction in the chest frame by elevation and azimuth, then the roll about the bone.
    let l_collar = rz(v(C::LShrug));
    rot[j::L_SHOULDER] = l_collar;
    rot[j::L_ARM] =
        l_collar.inverse() * ry(-v(C::LFwd)) * rz(v(C::LRaise) - 90.0) * rx(-v(C::LRoll));
    rot[j::L_FOREARM] = ry(-v(C::LElbow));
    rot[j::L_HAND] = ry(-v(C::LWrist));
    let r_collar = rz(-v(C::RShrug));
    rot[j::R_SHOULDER] = r_collar;
    rot[j::R_ARM] =
        r_collar.inverse() * ry(v(C::RFwd)) * rz(90.0 - v(C::RRaise)) * rx(-v(C::RRoll));
    rot[j::R_FOREARM] = ry(v(C::RElbow));
    rot[j::R_HAND] = ry(v(C::RWrist));

    // Legs: the ankle goes where the foot controls say, the foot stays flat (or lifted level),
    // the knee bends towards the toes.
    for (left, upleg, leg, foot, fx, fz, lift, toe) in [
        (
            true,
            j::L_UPLEG,
            j::L_LEG,
            j::L_FOOT,
            C::LFootX,
            C::LFootZ,
            C::LLift,
            C::LToeOut,
        ),
        (
            false,
            j::R_UPLEG,
            j::R_LEG,
            j::R_FOOT,
            C::RFootX,
            C::RFootZ,
            C::RLift,
            C::RToeOut,
        ),
    ] {
        let side = if left { 1.0 } else { -1.0 };
        let hip_joint = root + hips * DVec3::from(JOINTS[upleg].offset);
        let ankle = heading * DVec3::new(side * (FOOT_HALF_SPACING + cm(fx)), 0.0, cm(fz))
            + DVec3::new(0.0, ANKLE_HEIGHT + cm(lift), 0.0);
        let foot_world = ry(v(C::Turn) + side * v(toe));
        let d = ankle - hip_joint;
        let dist = d.length();
        if !(0.2..=THIGH + SHIN - 0.003).contains(&dist) {
            return Err(PoseError::Unreachable {
                left,
                distance_m: dist,
            });
        }
        let u = d / dist;
        let pole = foot_world * DVec3::Z;
        let w = (pole - u * pole.dot(u)).normalize();
        let cos_a = (THIGH * THIGH + dist * dist - SHIN * SHIN) / (2.0 * THIGH * dist);
        let a = cos_a.clamp(-1.0, 1.0).acos();
        let thigh_dir = u * a.cos() + w * a.sin();
        let knee = hip_joint + thigh_dir * THIGH;
        let shin_dir = (ankle - knee).normalize();
        // Thigh frame: local -Y along the bone, local +Z towards the knee's front.
        let y_t = -thigh_dir;
        let z_t = (w - thigh_dir * w.dot(thigh_dir)).normalize();
        let x_t = y_t.cross(z_t);
        let thigh_world = DQuat::from_mat3(&glam::DMat3::from_cols(x_t, y_t, z_t));
        let shin_local_dir = thigh_world.inverse() * shin_dir;
        let knee_local = DQuat::from_rotation_arc(DVec3::NEG_Y, shin_local_dir);
        rot[upleg] = hips.inverse() * thigh_world;
        rot[leg] = knee_local;
        rot[foot] = (thigh_world * knee_local).inverse() * foot_world;
    }
    Ok(Frame { root, rot })
}

/// Every frame of a figure, or the first frame that cannot be posed.
pub fn frames(keys: &[Key], figure: &str, frame_s: f64) -> Result<Vec<Frame>, Error> {
    sample(keys)
        .iter()
        .enumerate()
        .map(|(i, p)| {
            frame_of(p).map_err(|PoseError::Unreachable { left, distance_m }| Error::Figures {
                at: format!("figure {figure}, frame {i} ({:.2} s)", i as f64 * frame_s),
                msg: format!(
                    "the {} foot is out of reach: {distance_m:.3} m from the hip (the leg reaches 0.2..{:.3} m); \
                     lower the hips (`bounce`), or move the foot or the hips less",
                    if left { "left" } else { "right" },
                    THIGH + SHIN - 0.003
                ),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(set: &[(C, f64)]) -> Pose {
        let mut p = Pose::default();
        for &(c, x) in set {
            p.0[c as usize] = x;
        }
        p
    }

    #[test]
    fn euler_zxy_is_rz_rx_ry() {
        let q = rz(30.0) * rx(-20.0) * ry(50.0);
        let (z, x, y) = q.to_euler(EulerRot::ZXY);
        assert!(
            (z.to_degrees() - 30.0).abs() < 1e-9
                && (x.to_degrees() + 20.0).abs() < 1e-9
                && (y.to_degrees() - 50.0).abs() < 1e-9
        );
    }

    #[test]
    fn arms_point_where_the_controls_say() {
        let (pos, _) = frame_of(&pose(&[
            (C::LRaise, 0.0),
            (C::RRaise, 90.0),
            (C::RFwd, 90.0),
        ]))
        .unwrap()
        .world();
        let l = (pos[j::L_FOREARM] - pos[j::L_ARM]).normalize();
        let r = (pos[j::R_FOREARM] - pos[j::R_ARM]).normalize();
        assert!(l.abs_diff_eq(DVec3::NEG_Y, 1e-9), "left arm down: {l}");
        assert!(r.abs_diff_eq(DVec3::Z, 1e-9), "right arm forward: {r}");
    }

    #[test]
    fn roll_90_folds_the_forearm_up_from_horizontal_arms() {
        let p = pose(&[
            (C::LRaise, 90.0),
            (C::LRoll, 90.0),
            (C::LElbow, 90.0),
            (C::RRaise, 90.0),
            (C::RFwd, 90.0),
            (C::RRoll, 90.0),
            (C::RElbow, 90.0),
        ]);
        let (pos, _) = frame_of(&p).unwrap().world();
        assert!((pos[j::L_HAND] - pos[j::L_FOREARM])
            .normalize()
            .abs_diff_eq(DVec3::Y, 1e-9));
        assert!((pos[j::R_HAND] - pos[j::R_FOREARM])
            .normalize()
            .abs_diff_eq(DVec3::Y, 1e-9));
    }

    #[test]
    fn feet_stay_where_the_controls_put_them() {
        let p = pose(&[
            (C::Bounce, 8.0),
            (C::Sway, 6.0),
            (C::HipYaw, 20.0),
            (C::Turn, 40.0),
            (C::RFootZ, 15.0),
            (C::RLift, 5.0),
        ]);
        let fr = frame_of(&p).unwrap();
        let (pos, rot) = fr.world();
        let h = ry(40.0);
        let l = h * DVec3::new(FOOT_HALF_SPACING, 0.0, 0.0) + DVec3::Y * ANKLE_HEIGHT;
        let r = h * DVec3::new(-FOOT_HALF_SPACING, 0.0, 0.15) + DVec3::Y * (ANKLE_HEIGHT + 0.05);
        assert!(
            pos[j::L_FOOT].abs_diff_eq(l, 1e-9),
            "{} vs {l}",
            pos[j::L_FOOT]
        );
        assert!(
            pos[j::R_FOOT].abs_diff_eq(r, 1e-9),
            "{} vs {r}",
            pos[j::R_FOOT]
        );
        assert!(
            rot[j::L_FOOT].abs_diff_eq(h, 1e-9),
            "left foot flat, along the heading"
        );
        // The knee bends forward: the knee is in front of the hip-ankle line.
        let knee = pos[j::L_LEG];
        assert!((h.inverse() * (knee - pos[j::L_UPLEG])).z > 0.0);
    }

    #[test]
    fn a_straight_leg_out_of_reach_is_an_error() {
        assert!(frame_of(&pose(&[(C::LFootX, 25.0), (C::Sway, -10.0)])).is_err());
    }
}
