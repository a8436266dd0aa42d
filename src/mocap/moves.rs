//! Dance moves: the accents of the body parts a robot follows, or their sharp velocity turns.
//!
//! Parts watched: by default the pelvis ("hips"), the hands, the elbows (forearm joints), the knees
//! (shin joints) and the feet (ankles); [`MoveParams::parts`] narrows them to the parts a robot shows
//! (a humanoid whose legs keep a stance dances its moves with the arms and head only:
//! `Robot::move_parts`). Positions are taken in the body's floor-aligned frame of each frame
//! — origin under the pelvis, X along the hip line, Y up — so turning or travelling on the spot does
//! not make every joint "move"; the pelvis itself uses its world displacement turned into that frame.
//!
//! Two measures ([`MoveMeasure`]):
//! - **Accents** (the default): local minima of the watched parts' mean speed (body heights per
//!   second, central differences, smoothed by a Gaussian of `smooth_s` = 30 ms), the moments the
//!   body a viewer watches stops or turns — the measure of a dance as performed ("AI Choreographer:
//!   Music Conditioned 3D Dance Generation with AIST++", Li et al. 2021), which the simulator takes on
//!   the robot's joints. A minimum counts when the speed rises by at least `min_rise` on both sides
//!   before the next minimum (the *rise*, the smaller of the two); its strength is the rise relative
//!   to the speed it rises to, in (0, 1]: 1 for a stop between two strokes, ½ for a stroke that
//!   slows to half its speed. A soft turn at the top of a stroke is as much an accent as a hit.
//! - **Turns**: frames where a part's velocity turns sharply (`v_in · v_out < τ`). Velocities are
//!   over a lag of `lag_s` (at least one frame): `v_in = (q[i] − q[i−k]) / (k·dt)`,
//!   `v_out = (q[i+k] − q[i]) / (k·dt)`. With τ < 0 only a reversal at speed counts (τ = −0.005 asks
//!   for e.g. two opposite velocities of 0.07 body heights per second, about 12 cm/s for a
//!   grown-up); mocap jitter and a slow turn through standstill do not. The strength is
//!   `1 − exp(−|v_out − v_in| / strength_scale)`, in [0, 1).
//!
//! Moves of any parts closer than `merge_s` are near-duplicates: only the strongest is kept (ties:
//! earliest frame, then part).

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

/// How moves are found (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MoveMeasure {
    /// Local minima of the watched parts' mean speed.
    #[default]
    Accents,
    /// Sharp velocity turns of each part.
    Turns,
}

/// What a viewer watches of a pose, for accents: coordinates written into `out` (e.g. the angles
/// of a robot's joints that follow the dancer, radians) whose mean speed's minima are the accents
/// in place of the parts' positions, and the least rise of that speed that is an accent (in the
/// coordinates' units per second).
pub struct Watch<'a> {
    pub coords: &'a (dyn Fn(&BodyPose, &mut Vec<f32>) + Sync),
    pub min_rise: f32,
}

/// The settings of move detection (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveParams {
    /// The parts whose motion makes moves.
    pub parts: PartSet,
    /// Accents or turns.
    pub measure: MoveMeasure,
    /// Accents: σ of the Gaussian that smooths the speed, seconds.
    pub smooth_s: f64,
    /// Accents: the least rise of the speed on both sides of a minimum, body heights per second.
    pub min_rise: f32,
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
    detect_moves_watching(poses, frame_time_s, params, None)
}

/// [`detect_moves`], the accents taken on what `watch` says a viewer watches (None: the parts'
/// positions).
pub fn detect_moves_watching(
    poses: &[BodyPose],
    frame_time_s: f64,
    params: &MoveParams,
    watch: Option<&Watch>,
) -> Vec<Move> {
    match params.measure {
        MoveMeasure::Accents => detect_accents(poses, frame_time_s, params, watch),
        MoveMeasure::Turns => detect_turns(poses, frame_time_s, params),
    }
}

/// The mean speed of the coordinates `watch` gives at every frame (central differences, one-sided
/// at the ends), their units per second.
fn watched_speed(poses: &[BodyPose], frame_time_s: f64, watch: &Watch) -> Vec<f32> {
    let n = poses.len();
    let mut buf = Vec::new();
    let coords: Vec<Vec<f32>> = poses
        .iter()
        .map(|p| {
            buf.clear();
            (watch.coords)(p, &mut buf);
            buf.clone()
        })
        .collect();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = ((b - a) as f64 * frame_time_s) as f32;
            let m = coords[a].len().min(coords[b].len());
            if dt <= 0.0 || m == 0 {
                return 0.0;
            }
            (0..m)
                .map(|c| (coords[b][c] - coords[a][c]).abs())
                .sum::<f32>()
                / (m as f32 * dt)
        })
        .collect()
}

fn body_frames(poses: &[BodyPose]) -> Vec<BodyFrame> {
    let mut frames = Vec::with_capacity(poses.len());
    let mut prev = None;
    for p in poses {
        let f = BodyFrame::of(p, prev);
        prev = Some(f.x);
        frames.push(f);
    }
    frames
}

/// The speed of every watched part at every frame (central differences; one-sided at the ends),
/// body heights per second, in the floor-aligned body frame: `[frame][part]`.
fn part_speeds(poses: &[BodyPose], frame_time_s: f64, parts: &[BodyPart]) -> Vec<Vec<f32>> {
    let n = poses.len();
    let frames = body_frames(poses);
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = ((b - a) as f64 * frame_time_s) as f32;
            parts
                .iter()
                .map(|&part| {
                    if dt <= 0.0 {
                        return 0.0;
                    }
                    let j = part.index();
                    let d = if part == BodyPart::Pelvis {
                        frames[i].dir(poses[b].pos[j] - poses[a].pos[j])
                    } else {
                        frames[b].local(poses[b].pos[j]) - frames[a].local(poses[a].pos[j])
                    };
                    d.length() / dt
                })
                .collect()
        })
        .collect()
}

/// `x` smoothed by a Gaussian of σ = `sigma` samples (edges held).
pub fn gaussian_smooth(x: &[f32], sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 || x.len() < 3 {
        return x.to_vec();
    }
    let r = (4.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r)
        .map(|d| (-0.5 * (d as f64 / sigma).powi(2)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    let n = x.len() as isize;
    (0..n)
        .map(|i| {
            let acc: f64 = (-r..=r)
                .map(|d| x[(i + d).clamp(0, n - 1) as usize] as f64 * k[(d + r) as usize])
                .sum();
            (acc / sum) as f32
        })
        .collect()
}

/// Local minima of `speed` with a rise of at least `min_rise` on both sides before the next
/// minimum: `(index, rise, peak)`, `peak` the lower of the two maxima the speed rises to.
pub fn speed_minima(speed: &[f32], min_rise: f32) -> Vec<(usize, f32, f32)> {
    let n = speed.len();
    if n < 3 {
        return Vec::new();
    }
    let minima: Vec<usize> = (1..n - 1)
        .filter(|&i| speed[i] < speed[i - 1] && speed[i] <= speed[i + 1])
        .collect();
    let max = |r: &[f32]| r.iter().copied().fold(f32::MIN, f32::max);
    let mut out = Vec::new();
    for (k, &i) in minima.iter().enumerate() {
        let lo = if k > 0 { minima[k - 1] } else { 0 };
        let hi = minima.get(k + 1).copied().unwrap_or(n - 1);
        let peak = max(&speed[lo..=i]).min(max(&speed[i..=hi]));
        let rise = peak - speed[i];
        if rise >= min_rise && rise > 0.0 {
            out.push((i, rise, peak));
        }
    }
    out
}

/// The accents of a clip: minima of the watched parts' mean speed (see the module docs); each is
/// credited to the part whose speed rises most around it.
fn detect_accents(
    poses: &[BodyPose],
    frame_time_s: f64,
    params: &MoveParams,
    watch: Option<&Watch>,
) -> Vec<Move> {
    let parts: Vec<BodyPart> = BodyPart::ALL
        .into_iter()
        .filter(|&p| params.parts.contains(p))
        .collect();
    if parts.is_empty() || poses.len() < 3 {
        return Vec::new();
    }
    let per_part = part_speeds(poses, frame_time_s, &parts);
    let (mean, min_rise) = match watch {
        Some(w) => (watched_speed(poses, frame_time_s, w), w.min_rise),
        None => (
            per_part
                .iter()
                .map(|v| v.iter().sum::<f32>() / v.len() as f32)
                .collect(),
            params.min_rise,
        ),
    };
    let speed = gaussian_smooth(&mean, params.smooth_s / frame_time_s);
    let cands = speed_minima(&speed, min_rise)
        .into_iter()
        .map(|(i, rise, peak)| {
            // the part that moves most within a smoothing width around the minimum
            let w = ((params.smooth_s / frame_time_s).ceil() as usize).max(1) * 2;
            let (a, b) = (i.saturating_sub(w), (i + w).min(poses.len() - 1));
            let part = (0..parts.len())
                .max_by(|&x, &y| {
                    let r = |p: usize| {
                        let hi = (a..=b).map(|f| per_part[f][p]).fold(f32::MIN, f32::max);
                        hi - per_part[i][p]
                    };
                    r(x).total_cmp(&r(y)).then(y.cmp(&x))
                })
                .map(|p| parts[p])
                .unwrap_or(parts[0]);
            Move {
                frame: i,
                part,
                strength: (rise / peak.max(1e-6)).clamp(0.0, 1.0),
                rise,
            }
        })
        .collect();
    merge(
        cands,
        ((params.merge_s / frame_time_s).round() as usize).max(1),
    )
}

/// The sharp velocity turns of a clip (see the module docs).
fn detect_turns(poses: &[BodyPose], frame_time_s: f64, params: &MoveParams) -> Vec<Move> {
    let n = poses.len();
    let k = ((params.lag_s / frame_time_s).round() as usize).max(1);
    if n < k.saturating_mul(2).saturating_add(1) {
        return Vec::new();
    }
    let frames = body_frames(poses);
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
                let change = (v_out - v_in).length();
                let strength = 1.0 - (-change / params.strength_scale).exp();
                cands.push(Move {
                    frame: i,
                    part,
                    strength,
                    rise: change,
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
        measure: MoveMeasure::Turns,
        smooth_s: 0.03,
        min_rise: 0.05,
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

    fn accents(parts: &[BodyPart]) -> MoveParams {
        MoveParams {
            parts: PartSet::of(parts),
            measure: MoveMeasure::Accents,
            ..P
        }
    }

    /// A hand that swings out and back twice a second, and a foot on another rhythm.
    fn hand_and_foot() -> Vec<BodyPose> {
        let mut poses = still(121);
        let (h, f) = (BodyPart::RightHand.index(), BodyPart::LeftFoot.index());
        for (i, p) in poses.iter_mut().enumerate() {
            let t = i as f32 / 60.0;
            p.pos[h].z += 0.2 * (std::f32::consts::TAU * t).sin();
            p.pos[f].x += 0.3 * (std::f32::consts::TAU * 0.7 * t + 1.0).sin();
        }
        poses
    }

    #[test]
    fn accents_are_the_speed_minima_of_the_watched_parts_where_a_swing_turns() {
        let poses = hand_and_foot();
        // The hand's speed is least where its swing turns: t = 0.25, 0.75, 1.25, 1.75 s.
        let m = detect_moves(&poses, 1.0 / 60.0, &accents(&[BodyPart::RightHand]));
        assert_eq!(
            m.iter().map(|m| m.frame).collect::<Vec<_>>(),
            [15, 45, 75, 105],
            "{m:?}"
        );
        assert!(m.iter().all(|m| m.part == BodyPart::RightHand));
        // It nearly comes to rest there: the speed rises from near 0, so the strength is near 1.
        assert!(m.iter().all(|m| m.strength > 0.8), "{m:?}");
        // With the foot watched too, the minima of the mean speed are elsewhere.
        let both = detect_moves(
            &poses,
            1.0 / 60.0,
            &accents(&[BodyPart::RightHand, BodyPart::LeftFoot]),
        );
        assert_ne!(
            both.iter().map(|m| m.frame).collect::<Vec<_>>(),
            [15, 45, 75, 105]
        );
    }

    #[test]
    fn a_watch_takes_the_accents_on_its_coordinates_and_ignores_the_rest() {
        let poses = hand_and_foot();
        let h = BodyPart::RightHand.index();
        // A "robot" whose one joint follows the hand's forward position (the foot drives nothing).
        let coords = move |p: &BodyPose, out: &mut Vec<f32>| out.push(3.0 * p.pos[h].z);
        let watch = Watch {
            coords: &coords,
            min_rise: 0.05,
        };
        let params = accents(&[BodyPart::RightHand, BodyPart::LeftFoot]);
        let m = detect_moves_watching(&poses, 1.0 / 60.0, &params, Some(&watch));
        assert_eq!(
            m.iter().map(|m| m.frame).collect::<Vec<_>>(),
            [15, 45, 75, 105],
            "{m:?}"
        );
        assert!(m.iter().all(|m| m.part == BodyPart::RightHand), "{m:?}");
        // The rise is in the watch's units: the joint's speed 3 × 0.2 × 2π rad/s at mid-swing,
        // near 0 at the turn (the smoothing lifts the minimum a little).
        let peak = 3.0 * 0.2 * std::f32::consts::TAU;
        assert!(
            m.iter().all(|m| m.rise > 0.7 * peak && m.rise <= peak),
            "{peak} {m:?}"
        );
        // A rise below the watch's threshold is no accent.
        let deaf = Watch {
            coords: &coords,
            min_rise: 10.0,
        };
        assert!(detect_moves_watching(&poses, 1.0 / 60.0, &params, Some(&deaf)).is_empty());
    }

    #[test]
    fn an_accent_is_as_strong_as_the_speed_falls() {
        // Speed 1, down to 0.5, back to 1: a stroke that slows to half its speed.
        let s: Vec<f32> = (0..41)
            .map(|i| 1.0 - 0.5 * (-(((i as f32) - 20.0) / 4.0).powi(2)).exp())
            .collect();
        let m = speed_minima(&s, 0.05);
        assert_eq!(m.len(), 1);
        let (i, rise, peak) = m[0];
        assert_eq!(i, 20);
        assert!((rise / peak - 0.5).abs() < 0.01, "{rise} {peak}");
        assert!(speed_minima(&s, 0.6).is_empty());
    }

    #[test]
    fn merge_keeps_the_strongest_of_a_cluster() {
        let mv = |frame, strength| Move {
            frame,
            part: BodyPart::LeftFoot,
            strength,
            rise: 0.0,
        };
        let out = merge(vec![mv(10, 0.2), mv(12, 0.9), mv(14, 0.5), mv(40, 0.1)], 9);
        assert_eq!(out, vec![mv(12, 0.9), mv(40, 0.1)]);
    }
}
