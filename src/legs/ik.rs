//! Closed-form inverse kinematics of a 6-joint humanoid leg (hip yaw, hip roll, hip pitch, knee,
//! ankle pitch, ankle roll) with a spherical hip and a spherical ankle, as on the ROBOTIS OP3.
//!
//! The method is the one of Kajita, Hirukawa, Harada and Yokoi, "Introduction to Humanoid Robotics"
//! (the analytic leg solution): the knee from the hip–ankle distance by the law of cosines, the ankle
//! roll and pitch from the hip seen in the foot frame, then hip yaw, roll and pitch from what rotation
//! remains. Frames: x forward, y left, z up; lengths in metres, angles in radians.
//!
//! Angles are returned for the left leg in the axes +z (yaw), +x (roll), +y (pitch, knee, ankle
//! pitch), +x (ankle roll). A right leg is solved as the left leg of the mirrored body (y negated),
//! so its angles come out mirror-symmetric, the convention of the robot's leg channels.

use glam::{DMat3, DVec3};

/// Leg geometry of a humanoid, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegGeometry {
    /// Half the distance between the two hip centres (where the hip axes meet).
    pub hip_half_width_m: f64,
    /// How far the hip centres are below the waist frame's origin.
    pub hip_drop_m: f64,
    /// Hip centre to knee axis.
    pub thigh_m: f64,
    /// Knee axis to ankle centre.
    pub shin_m: f64,
    /// Ankle centre down to the sole.
    pub ankle_to_sole_m: f64,
    /// Sole centre outward of the ankle centre (sideways), and its half length and half width: the
    /// foot's rectangle on the floor.
    pub sole_out_m: f64,
    pub sole_half_length_m: f64,
    pub sole_half_width_m: f64,
}

impl LegGeometry {
    /// The ROBOTIS OP3 (its published URDF, as in the reference MuJoCo model): hips 70 mm apart,
    /// 28.5 mm below the body link, thigh 110.15 mm, shin 110 mm, ankle centre 31 mm above the sole.
    pub const OP3: LegGeometry = LegGeometry {
        hip_half_width_m: 0.035,
        hip_drop_m: 0.0285,
        thigh_m: 0.11015,
        shin_m: 0.11,
        ankle_to_sole_m: 0.031,
        sole_out_m: 0.0125,
        sole_half_length_m: 0.057,
        sole_half_width_m: 0.038,
    };

    /// Hip centre to sole, leg straight.
    pub fn leg_length(&self) -> f64 {
        self.thigh_m + self.shin_m + self.ankle_to_sole_m
    }

    /// The left hip centre in the waist frame (the right one is its mirror).
    pub fn hip(&self) -> DVec3 {
        DVec3::new(0.0, self.hip_half_width_m, -self.hip_drop_m)
    }

    /// Hip centre to ankle centre distance with the knee bent by `knee` radians.
    pub fn hip_to_ankle(&self, knee: f64) -> f64 {
        let (a, b) = (self.thigh_m, self.shin_m);
        (a * a + b * b + 2.0 * a * b * knee.cos()).sqrt()
    }
}

/// The six angles of one leg: hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll (axes
/// in the module's docs).
pub type LegAngles = [f64; 6];

fn rx(a: f64) -> DMat3 {
    DMat3::from_rotation_x(a)
}
fn ry(a: f64) -> DMat3 {
    DMat3::from_rotation_y(a)
}
fn rz(a: f64) -> DMat3 {
    DMat3::from_rotation_z(a)
}

/// Forward kinematics of the left leg: the ankle centre and the foot's rotation in the waist frame.
pub fn fk(g: &LegGeometry, q: &LegAngles) -> (DVec3, DMat3) {
    let thigh = rz(q[0]) * rx(q[1]) * ry(q[2]);
    let knee = g.hip() + thigh * DVec3::new(0.0, 0.0, -g.thigh_m);
    let shin = thigh * ry(q[3]);
    let ankle = knee + shin * DVec3::new(0.0, 0.0, -g.shin_m);
    (ankle, shin * ry(q[4]) * rx(q[5]))
}

/// Whether the solution reached its target (false: clamped to the nearest reachable pose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solution {
    pub q: LegAngles,
    pub reached: bool,
}

/// The left leg's angles that put the ankle centre at `ankle` with the foot turned by `foot` (both in
/// the waist frame). Out of reach (farther than the straight leg, or nearer than the knee can fold)
/// the ankle is pulled along the hip–ankle line to the nearest reachable distance.
pub fn ik(g: &LegGeometry, ankle: DVec3, foot: DMat3) -> Solution {
    let (a, b) = (g.thigh_m, g.shin_m);
    let hip = g.hip();
    // The hip seen from the ankle, in the foot frame.
    let mut r = foot.transpose() * (hip - ankle);
    let c = r.length();
    let (lo, hi) = ((a - b).abs().max(0.2 * (a + b)), a + b);
    let reached = (lo..=hi).contains(&c);
    if !reached {
        let dir = r.try_normalize().unwrap_or(DVec3::Z);
        r = dir * c.clamp(lo, hi);
    }
    let c = r.length();
    let c5 = ((c * c - a * a - b * b) / (2.0 * a * b)).clamp(-1.0, 1.0);
    let knee = c5.acos();
    let q6a = ((a / c) * (std::f64::consts::PI - knee).sin())
        .clamp(-1.0, 1.0)
        .asin();
    let mut q7 = r.y.atan2(r.z);
    if q7 > std::f64::consts::FRAC_PI_2 {
        q7 -= std::f64::consts::PI;
    } else if q7 < -std::f64::consts::FRAC_PI_2 {
        q7 += std::f64::consts::PI;
    }
    let q6 = -r.x.atan2(r.z.signum() * (r.y * r.y + r.z * r.z).sqrt()) - q6a;
    // What remains for the hip: Rz(yaw) Rx(roll) Ry(pitch).
    let m = foot * rx(-q7) * ry(-q6 - knee);
    // glam is column-major: m.col(j)[i] is row i, column j.
    let e = |i: usize, j: usize| m.col(j)[i];
    let q2 = (-e(0, 1)).atan2(e(1, 1));
    let (s2, c2) = q2.sin_cos();
    let q3 = e(2, 1).atan2(-e(0, 1) * s2 + e(1, 1) * c2);
    let q4 = (-e(2, 0)).atan2(e(2, 2));
    Solution {
        q: [q2, q3, q4, knee, q6, q7],
        reached,
    }
}

/// The leg channels of one side (hip yaw toes-out, hip roll leg-out, hip flexion, knee flexion,
/// ankle pitch, ankle roll sole-out) for an ankle target and foot yaw given in the waist frame of
/// that side's mirror: `ankle_left_frame.y` positive is outward for either leg.
pub fn leg_channels(g: &LegGeometry, ankle: DVec3, foot_yaw_out: f64) -> ([f64; 6], bool) {
    let s = ik(g, ankle, rz(foot_yaw_out));
    let [yaw, roll, pitch, knee, ap, ar] = s.q;
    ([yaw, roll, -pitch, knee, -ap, ar], s.reached)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const G: LegGeometry = LegGeometry::OP3;

    #[test]
    fn straight_down_is_the_stance_of_the_same_knee_bend() {
        let d = G.hip_to_ankle(0.6);
        let ankle = G.hip() - DVec3::Z * d;
        let (ch, ok) = leg_channels(&G, ankle, 0.0);
        assert!(ok);
        let [yaw, roll, pitch, knee, ap, ar] = ch;
        assert!(
            yaw.abs() < 1e-9 && roll.abs() < 1e-9 && ar.abs() < 1e-9,
            "{ch:?}"
        );
        assert!((knee - 0.6).abs() < 1e-9, "{ch:?}");
        // Equal thigh and shin would give exactly half each; the OP3's are 0.15 mm apart.
        assert!(
            (pitch - 0.3).abs() < 2e-3 && (ap - 0.3).abs() < 2e-3,
            "{ch:?}"
        );
        assert!(
            (pitch + ap - knee).abs() < 1e-9,
            "the sole stays flat: {ch:?}"
        );
    }

    #[test]
    fn foot_outward_rolls_the_hip_out_and_the_ankle_back() {
        let ankle = G.hip() + DVec3::new(0.0, 0.02, -0.2);
        let ([_, roll, _, _, _, ar], ok) = leg_channels(&G, ankle, 0.0);
        assert!(ok && roll > 0.05 && (ar + roll).abs() < 1e-9, "{roll} {ar}");
        let ankle = G.hip() + DVec3::new(0.03, 0.0, -0.2);
        let ([_, _, pitch, knee, ap, _], _) = leg_channels(&G, ankle, 0.0);
        assert!(
            pitch > knee / 2.0 && ap < knee / 2.0,
            "foot forward: {pitch} {knee} {ap}"
        );
    }

    #[test]
    fn out_of_reach_is_clamped_to_the_straight_leg_not_nan() {
        let s = ik(&G, G.hip() - DVec3::Z * 0.5, DMat3::IDENTITY);
        assert!(!s.reached);
        assert!(s.q.iter().all(|x| x.is_finite()));
        assert!(s.q[3].abs() < 1e-6, "knee straight: {:?}", s.q);
        let (p, _) = fk(&G, &s.q);
        assert!((p - (G.hip() - DVec3::Z * (G.thigh_m + G.shin_m))).length() < 1e-9);
        let s = ik(&G, G.hip(), DMat3::IDENTITY); // the ankle at the hip itself
        assert!(!s.reached && s.q.iter().all(|x| x.is_finite()));
    }

    proptest! {
        #[test]
        fn fk_of_ik_is_the_target_within_reach(
            x in -0.06f64..0.06, y in -0.04f64..0.06, z in -0.2f64..-0.15, yaw in -0.4f64..0.4,
        ) {
            let ankle = G.hip() + DVec3::new(x, y, z);
            let foot = rz(yaw);
            let s = ik(&G, ankle, foot);
            prop_assert!(s.reached);
            let (p, r) = fk(&G, &s.q);
            prop_assert!((p - ankle).length() < 1e-9, "{p} vs {ankle}");
            let dr = (r - foot).to_cols_array().iter().map(|v| v.abs()).fold(0.0, f64::max);
            prop_assert!(dr < 1e-9, "rotation off by {dr}");
        }

        #[test]
        fn ik_of_fk_gives_back_the_angles(
            q0 in -0.4f64..0.4, q1 in -0.3f64..0.3, q2 in -1.0f64..0.3, q3 in 0.1f64..1.8,
            q4 in -0.8f64..0.5, q5 in -0.3f64..0.3,
        ) {
            let q = [q0, q1, q2, q3, q4, q5];
            let (p, r) = fk(&G, &q);
            let s = ik(&G, p, r);
            for k in 0..6 {
                prop_assert!((s.q[k] - q[k]).abs() < 1e-7, "{k}: {:?} vs {:?}", s.q, q);
            }
        }
    }
}
