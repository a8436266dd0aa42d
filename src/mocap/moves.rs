//! Dance moves: frames where a body part's velocity turns sharply (`v_in · v_out < τ`).
//!
//! Parts watched: by default the pelvis ("hips"), the hands, the elbows (forearm joints), the knees
//! (shin joints) and the feet (ankles); [`MoveParams::parts`] narrows them to the parts a robot shows
//! (a humanoid whose legs keep a stance dances its moves with the arms and head only:
//! `Robot::move_parts`). Positions are taken in the body's floor-aligned frame of each frame
//! — origin under the pelvis, X along the hip line, Y up — so turning or travelling on the spot does
//! not make every joint "move"; the pelvis itself uses its world displacement turned into that frame.
//! Velocities are in body heights per second over a lag of `lag_s` (at least one frame):
//! `v_in = (q[i] − q[i−k]) / (k·dt)`, `v_out = (q[i+k] − q[i]) / (k·dt)`. With τ < 0 only a reversal
//! at speed counts (the default `τ = −0.005` asks for e.g. two opposite velocities of 0.07 body heights per second,
//! about 12 cm/s for a grown-up); mocap jitter and a slow turn through standstill do not.
//! The strength is `1 − exp(−|v_out − v_in| / strength_scale)`, in [0, 1). Moves of any parts closer
//! than `merge_s` are near-duplicates: only the strongest is kept (ties: earliest frame, then part).

use super::{BodyPart, BodyPose, Move};
use glam::Vec3;
use std::collections::BTreeSet;

/// The parts whose velocity turns are moves.
pub const MOVE_PARTS: [BodyPart; 9] = [
    BodyPart::Pelvis,
    BodyPart::LeftHand,
    BodyPart::RightHand,
    BodyPart::LeftForearm,
    BodyPart::RightForearm,
    BodyPart::LeftShin,
    BodyPart::RightShin,
    BodyPart::LeftFoot,
    BodyPart::RightFoot,
];

/// A set of body parts (a bit per [`BodyPart`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PartSet(u32);

impl PartSet {
    /// The parts of [`MOVE_PARTS`].
    pub fn default_parts() -> PartSet {
        PartSet::of(&MOVE_PARTS)
    }
    /// The given parts.
    pub fn of(parts: &[BodyPart]) -> PartSet {
        PartSet(parts.iter().fold(0, |m, p| m | 1 << p.index()))
    }
    pub fn contains(self, p: BodyPart) -> bool {
        self.0 & (1 << p.index()) != 0
    }
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
}

impl Default for PartSet {
    fn default() -> Self {
        PartSet::default_parts()
    }
}

/// The settings of move detection (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveParams {
    /// The parts whose velocity turns are moves.
    pub parts: PartSet,
    /// Threshold on `v_in · v_out`, (body heights per second)².
    pub tau: f32,
    /// Lag of the velocity estimate, seconds.
    pub lag_s: f64,
    /// Window within which moves are merged, seconds.
    pub merge_s: f64,
    /// Velocity change, body heights per second, that gives strength `1 − 1/e`.
    pub strength_scale: f32,
}

/// The floor-aligned body frame of a pose: origin under the pelvis, `x` along the hip line.
#[derive(Clone, Copy)]
struct BodyFrame {
    origin: Vec3,
    x: Vec3,
    z: Vec3,
}

impl BodyFrame {
    fn of(p: &BodyPose, previous: Option<Vec3>) -> BodyFrame {
        let pelvis = p.at(BodyPart::Pelvis);
        let line = p.at(BodyPart::RightThigh) - p.at(BodyPart::LeftThigh);
        let flat = Vec3::new(line.x, 0.0, line.z);
        let x = if flat.length_squared() > 1e-8 {
            flat.normalize()
        } else {
            previous.unwrap_or(Vec3::X)
        };
        BodyFrame {
            origin: Vec3::new(pelvis.x, 0.0, pelvis.z),
            x,
            z: x.cross(Vec3::Y),
        }
    }
    fn dir(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.x), v.y, v.dot(self.z))
    }
    fn local(&self, p: Vec3) -> Vec3 {
        self.dir(p - self.origin)
    }
}

/// The moves of a clip, in frame order.
pub fn detect_moves(poses: &[BodyPose], frame_time_s: f64, params: &MoveParams) -> Vec<Move> {
    let n = poses.len();
    let k = ((params.lag_s / frame_time_s).round() as usize).max(1);
    if n < k.saturating_mul(2).saturating_add(1) {
        return Vec::new();
    }
    let mut frames = Vec::with_capacity(n);
    let mut prev = None;
    for p in poses {
        let f = BodyFrame::of(p, prev);
        prev = Some(f.x);
        frames.push(f);
    }
    let scale = 1.0 / (k as f32 * frame_time_s as f32);
    let mut cands: Vec<Move> = Vec::new();
    let parts: Vec<BodyPart> = BodyPart::ALL
        .into_iter()
        .filter(|&p| params.parts.contains(p))
        .collect();
    for i in k..n - k {
        for &part in &parts {
            let j = part.index();
            let (v_in, v_out) = if part == BodyPart::Pelvis {
                let f = &frames[i];
                (
                    f.dir(poses[i].pos[j] - poses[i - k].pos[j]) * scale,
                    f.dir(poses[i + k].pos[j] - poses[i].pos[j]) * scale,
                )
            } else {
                let q0 = frames[i - k].local(poses[i - k].pos[j]);
                let q1 = frames[i].local(poses[i].pos[j]);
                let q2 = frames[i + k].local(poses[i + k].pos[j]);
                ((q1 - q0) * scale, (q2 - q1) * scale)
            };
            if v_in.dot(v_out) < params.tau {
                let strength = 1.0 - (-(v_out - v_in).length() / params.strength_scale).exp();
                cands.push(Move {
                    frame: i,
                    part,
                    strength,
                });
            }
        }
    }
    merge(
        cands,
        ((params.merge_s / frame_time_s).round() as usize).max(1),
    )
}

/// Keeps the strongest move of every cluster closer than `window` frames; result in frame order.
pub fn merge(mut cands: Vec<Move>, window: usize) -> Vec<Move> {
    cands.sort_by(|a, b| {
        b.strength
            .total_cmp(&a.strength)
            .then(a.frame.cmp(&b.frame))
            .then(a.part.cmp(&b.part))
    });
    let mut taken: BTreeSet<usize> = BTreeSet::new();
    let mut out = Vec::new();
    for m in cands {
        let lo = m.frame.saturating_sub(window - 1);
        if taken
            .range(lo..m.frame.saturating_add(window))
            .next()
            .is_none()
        {
            taken.insert(m.frame);
            out.push(m);
        }
    }
    out.sort_by_key(|m| m.frame);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn still(n: usize) -> Vec<BodyPose> {
        let mut p = BodyPose {
            pos: [Vec3::ZERO; BodyPart::COUNT],
            rot: [Quat::IDENTITY; BodyPart::COUNT],
        };
        for (k, part) in BodyPart::ALL.iter().enumerate() {
            p.pos[k] = Vec3::new(k as f32 * 0.01, 0.5 + k as f32 * 0.02, 0.0);
            let _ = part;
        }
        p.pos[BodyPart::LeftThigh.index()] = Vec3::new(-0.1, 0.5, 0.0);
        p.pos[BodyPart::RightThigh.index()] = Vec3::new(0.1, 0.5, 0.0);
        vec![p; n]
    }

    const P: MoveParams = MoveParams {
        parts: PartSet(
            1 << 0 | 1 << 7 | 1 << 10 | 1 << 6 | 1 << 9 | 1 << 12 | 1 << 15 | 1 << 13 | 1 << 16,
        ),
        tau: -0.02,
        lag_s: 0.05,
        merge_s: 0.15,
        strength_scale: 1.0,
    };

    #[test]
    fn a_hand_that_hits_and_returns_is_one_move_at_the_turn() {
        let mut poses = still(121);
        let h = BodyPart::RightHand.index();
        for (i, p) in poses.iter_mut().enumerate() {
            // Out at 1 body height per second for 0.5 s, then straight back.
            let t = i as f32 / 60.0;
            let x = if t <= 0.5 { t } else { 1.0 - t };
            p.pos[h].z += x.max(0.0);
        }
        let m = detect_moves(&poses, 1.0 / 60.0, &P);
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!(m[0].frame, 30);
        assert_eq!(m[0].part, BodyPart::RightHand);
        assert!(m[0].strength > 0.8, "{}", m[0].strength);
    }

    #[test]
    fn the_default_parts_are_the_move_parts_and_others_are_not_watched() {
        assert_eq!(P.parts, PartSet::default_parts());
        let mut poses = still(121);
        let h = BodyPart::RightHand.index();
        let f = BodyPart::LeftFoot.index();
        for (i, p) in poses.iter_mut().enumerate() {
            let t = i as f32 / 60.0;
            p.pos[h].z += if t <= 0.5 { t } else { 1.0 - t }; // a hand turns at 0.5 s
            p.pos[f].x += if t <= 1.0 { t } else { 2.0 - t }; // a foot turns at 1.0 s
        }
        let all = detect_moves(&poses, 1.0 / 60.0, &P);
        assert_eq!(all.iter().map(|m| m.frame).collect::<Vec<_>>(), [30, 60]);
        let arms = MoveParams {
            parts: PartSet::of(&[BodyPart::LeftHand, BodyPart::RightHand]),
            ..P
        };
        let m = detect_moves(&poses, 1.0 / 60.0, &arms);
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!((m[0].frame, m[0].part), (30, BodyPart::RightHand));
        let none = MoveParams {
            parts: PartSet::of(&[]),
            ..P
        };
        assert!(detect_moves(&poses, 1.0 / 60.0, &none).is_empty());
    }

    #[test]
    fn turning_on_the_spot_is_not_a_move() {
        let base = still(121);
        let poses: Vec<BodyPose> = base
            .iter()
            .enumerate()
            .map(|(i, p)| {
                // Swing left and right about the vertical, reversing every half second.
                let t = i as f32 / 60.0;
                let a = (t * std::f32::consts::TAU).sin() * 1.5;
                let q = Quat::from_rotation_y(a);
                let mut out = *p;
                out.pos.iter_mut().for_each(|x| *x = q * *x);
                out
            })
            .collect();
        assert!(detect_moves(&poses, 1.0 / 60.0, &P).is_empty());
    }

    #[test]
    fn merge_keeps_the_strongest_of_a_cluster() {
        let mv = |frame, strength| Move {
            frame,
            part: BodyPart::LeftFoot,
            strength,
        };
        let out = merge(vec![mv(10, 0.2), mv(12, 0.9), mv(14, 0.5), mv(40, 0.1)], 9);
        assert_eq!(out, vec![mv(12, 0.9), mv(40, 0.1)]);
    }
}
