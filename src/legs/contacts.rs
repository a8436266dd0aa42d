//! Foot contacts and leg phases read from a capture.
//!
//! A foot is down while it is low and slow: its height above the clip's floor under `down_h` and its
//! speed on the floor under `down_v` bring it down; over `up_h` or `up_v` it is up (hysteresis).
//! Phases shorter than `min_phase_s` are merged into their neighbours. Units are the capture's
//! (body height 1, Y up), times in seconds.
//!
//! From the contacts, each stretch of a figure is classed: `step` (a foot in the air), `turn` (both
//! feet down, the pelvis turning), `squat` (both down, the pelvis low), `weight_shift` (both down,
//! the pelvis moving sideways over the feet) or `stand`.

use crate::mocap::{BodyPart, BodyPose};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Thresholds of the contact detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOptions {
    pub down_h: f32,
    pub up_h: f32,
    pub down_v: f32,
    pub up_v: f32,
    pub min_phase_s: f64,
}

impl Default for ContactOptions {
    fn default() -> Self {
        ContactOptions {
            down_h: 0.025,
            up_h: 0.04,
            down_v: 0.35,
            up_v: 0.6,
            min_phase_s: 0.1,
        }
    }
}

/// What the legs do over a stretch of time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseKind {
    Stand,
    WeightShift,
    Step,
    Turn,
    Squat,
}

/// One stretch of a figure, seconds from the figure's start.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LegPhase {
    pub kind: PhaseKind,
    pub start_s: f64,
    pub end_s: f64,
}

/// Per frame, whether each foot (left, right) is down.
pub fn contacts(poses: &[BodyPose], frame_s: f64, o: &ContactOptions) -> Vec<[bool; 2]> {
    let n = poses.len();
    if n == 0 || frame_s.is_nan() || frame_s <= 0.0 {
        return Vec::new();
    }
    let feet = [BodyPart::LeftFoot, BodyPart::RightFoot];
    // The floor: a low percentile of the lower ankle's height over the clip.
    let mut lows: Vec<f32> = poses
        .iter()
        .map(|p| p.at(feet[0]).y.min(p.at(feet[1]).y))
        .filter(|y| y.is_finite())
        .collect();
    lows.sort_by(f32::total_cmp);
    let floor = lows.get(lows.len() / 20).copied().unwrap_or(0.0);
    let mut out = vec![[true; 2]; n];
    for (s, &part) in feet.iter().enumerate() {
        let mut down = true;
        for k in 0..n {
            let p = poses[k].at(part);
            let q = poses[if k + 1 < n {
                k + 1
            } else {
                k.saturating_sub(1)
            }]
            .at(part);
            let d = Vec3::new(p.x - q.x, 0.0, p.z - q.z).length();
            let v = d / frame_s as f32;
            let h = p.y - floor;
            if down && (h > o.up_h || v > o.up_v) {
                down = false;
            } else if !down && h < o.down_h && v < o.down_v {
                down = true;
            }
            out[k][s] = down;
        }
        // Merge phases shorter than the minimum into the phase before.
        let min = (o.min_phase_s / frame_s).ceil() as usize;
        let mut k = 0;
        while k < n {
            let mut e = k;
            while e < n && out[e][s] == out[k][s] {
                e += 1;
            }
            if e - k < min && k > 0 {
                let prev = out[k - 1][s];
                for f in out.iter_mut().take(e).skip(k) {
                    f[s] = prev;
                }
            }
            k = e;
        }
    }
    out
}

/// The leg phases of frames `start..=end` of a clip (times from `start`), given its contacts.
pub fn phases(
    poses: &[BodyPose],
    contact: &[[bool; 2]],
    start: usize,
    end: usize,
    frame_s: f64,
) -> Vec<LegPhase> {
    let end = end.min(poses.len().min(contact.len()).saturating_sub(1));
    if start > end {
        return Vec::new();
    }
    let stand_h = {
        let mut h: Vec<f32> = poses.iter().map(|p| p.at(BodyPart::Pelvis).y).collect();
        h.sort_by(f32::total_cmp);
        h.get(h.len() * 9 / 10).copied().unwrap_or(0.0)
    };
    let heading = |p: &BodyPose| {
        let l = p.at(BodyPart::LeftThigh) - p.at(BodyPart::RightThigh);
        l.z.atan2(l.x)
    };
    let side = |p: &BodyPose| {
        let (l, r) = (p.at(BodyPart::LeftFoot), p.at(BodyPart::RightFoot));
        let across = Vec3::new(l.x - r.x, 0.0, l.z - r.z).normalize_or_zero();
        let mid = (l + r) * 0.5;
        (p.at(BodyPart::Pelvis) - mid).dot(across)
    };
    // Per frame class, then runs of equal class.
    let win = ((0.25 / frame_s).round() as usize).max(1);
    let class: Vec<PhaseKind> = (start..=end)
        .map(|k| {
            if !contact[k][0] || !contact[k][1] {
                return PhaseKind::Step;
            }
            let (a, b) = (k.saturating_sub(win).max(start), (k + win).min(end));
            let mut turn = heading(&poses[b]) - heading(&poses[a]);
            turn = (turn + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            if turn.abs() > 0.35 {
                PhaseKind::Turn
            } else if stand_h - poses[k].at(BodyPart::Pelvis).y > 0.06 {
                PhaseKind::Squat
            } else if (side(&poses[b]) - side(&poses[a])).abs() > 0.03 {
                PhaseKind::WeightShift
            } else {
                PhaseKind::Stand
            }
        })
        .collect();
    let mut out: Vec<LegPhase> = Vec::new();
    for (i, &c) in class.iter().enumerate() {
        let t = i as f64 * frame_s;
        match out.last_mut() {
            Some(p) if p.kind == c => p.end_s = t,
            _ => out.push(LegPhase {
                kind: c,
                start_s: t,
                end_s: t,
            }),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn pose(lf: Vec3, rf: Vec3, pelvis: Vec3) -> BodyPose {
        let mut p = BodyPose {
            pos: [Vec3::ZERO; BodyPart::COUNT],
            rot: [Quat::IDENTITY; BodyPart::COUNT],
        };
        p.pos[BodyPart::LeftFoot.index()] = lf;
        p.pos[BodyPart::RightFoot.index()] = rf;
        p.pos[BodyPart::Pelvis.index()] = pelvis;
        p.pos[BodyPart::LeftThigh.index()] = pelvis + Vec3::new(0.05, 0.0, 0.0);
        p.pos[BodyPart::RightThigh.index()] = pelvis - Vec3::new(0.05, 0.0, 0.0);
        p
    }

    /// Two seconds at 60 fps: standing, then the left foot steps forward 0.2 over 0.4 s (up 0.06),
    /// then standing, then the pelvis sways sideways.
    fn clip() -> Vec<BodyPose> {
        (0..120)
            .map(|k| {
                let t = k as f32 / 60.0;
                let s = ((t - 0.5) / 0.4).clamp(0.0, 1.0);
                let lift = if (0.5..0.9).contains(&t) {
                    0.06 * (std::f32::consts::PI * s).sin()
                } else {
                    0.0
                };
                let lf = Vec3::new(0.1, 0.05 + lift, 0.2 * s);
                let sway = if t > 1.4 {
                    0.1 * ((t - 1.4) * 8.0).sin()
                } else {
                    0.0
                };
                pose(lf, Vec3::new(-0.1, 0.05, 0.0), Vec3::new(sway, 0.55, 0.0))
            })
            .collect()
    }

    #[test]
    fn a_step_lifts_one_foot_and_the_other_stays_down() {
        let c = contacts(&clip(), 1.0 / 60.0, &ContactOptions::default());
        assert!(c.iter().all(|f| f[1]), "the right foot never moves");
        let up: Vec<usize> = (0..120).filter(|&k| !c[k][0]).collect();
        assert!(!up.is_empty());
        let (a, b) = (up[0] as f64 / 60.0, *up.last().unwrap() as f64 / 60.0);
        assert!(a > 0.45 && a < 0.65 && b > 0.7 && b < 0.95, "{a} {b}");
        assert!(up.len() >= 6, "phases last at least 0.1 s");
    }

    #[test]
    fn phases_name_the_step_and_the_sway() {
        let poses = clip();
        let c = contacts(&poses, 1.0 / 60.0, &ContactOptions::default());
        let ph = phases(&poses, &c, 0, 119, 1.0 / 60.0);
        let kinds: Vec<PhaseKind> = ph.iter().map(|p| p.kind).collect();
        assert_eq!(kinds.first(), Some(&PhaseKind::Stand), "{ph:?}");
        assert!(
            kinds.contains(&PhaseKind::Step) && kinds.contains(&PhaseKind::WeightShift),
            "{ph:?}"
        );
        assert!(ph.windows(2).all(|w| w[0].end_s <= w[1].start_s));
        assert!(phases(&poses, &c, 50, 10, 1.0 / 60.0).is_empty());
        assert!(contacts(&[], 0.01, &ContactOptions::default()).is_empty());
    }
}
