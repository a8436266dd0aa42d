//! Foot contacts and leg phases read from a capture.
//!
//! A foot is down while it is low and slow: its height above the clip's floor under `down_h` and its
//! speed on the floor under `down_v` bring it down; over `up_h` or `up_v` it is up (hysteresis).
//! Phases shorter than `min_phase_s` are merged into their neighbours. Units are the capture's
//! (body height 1, Y up), times in seconds.
//!
//! From the contacts, each stretch of a figure is classed: `step` (a foot in the air), `turn` (both
//! feet down, the pelvis turning), `squat` (both down, the pelvis low), `weight_shift` (both down,
//! the pelvis moving sideways over the feet) or `stand`; stretches shorter than `min_phase_s` join
//! their neighbours. The analysis ([`crate::mocap::analyze`]) stores each figure's contacts and
//! phases with the figure ([`FigureLegs`]).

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

/// A stretch of time, seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Span {
    pub start_s: f64,
    pub end_s: f64,
}

/// What the analysis keeps of a figure's legs, in figure time (seconds from the figure's start at
/// normal speed).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FigureLegs {
    /// The stretches each foot (left, right) is down.
    pub down: [Vec<Span>; 2],
    /// What the legs do, in order, end to end over the figure.
    pub phases: Vec<LegPhase>,
}

impl FigureLegs {
    /// Seconds of the figure spent in each phase kind, in [`PhaseKind::ALL`]'s order.
    pub fn time_in(&self) -> [f64; 5] {
        let mut t = [0.0; 5];
        for p in &self.phases {
            t[p.kind.index()] += p.end_s - p.start_s;
        }
        t
    }
}

impl PhaseKind {
    /// Every kind, in a fixed order.
    pub const ALL: [PhaseKind; 5] = [
        PhaseKind::Stand,
        PhaseKind::WeightShift,
        PhaseKind::Step,
        PhaseKind::Turn,
        PhaseKind::Squat,
    ];
    /// Position in [`PhaseKind::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
    /// The name in JSON.
    pub fn name(self) -> &'static str {
        match self {
            PhaseKind::Stand => "stand",
            PhaseKind::WeightShift => "weight_shift",
            PhaseKind::Step => "step",
            PhaseKind::Turn => "turn",
            PhaseKind::Squat => "squat",
        }
    }
}

/// The contacts and leg phases of frames `start..=end` of a clip, given the clip's contacts
/// ([`contacts`]).
pub fn figure_legs(
    poses: &[BodyPose],
    contact: &[[bool; 2]],
    start: usize,
    end: usize,
    frame_s: f64,
    o: &ContactOptions,
) -> FigureLegs {
    let end = end.min(poses.len().min(contact.len()).saturating_sub(1));
    if start > end {
        return FigureLegs::default();
    }
    let t = |k: usize| (k - start) as f64 * frame_s;
    let mut down: [Vec<Span>; 2] = [Vec::new(), Vec::new()];
    for (foot, spans) in down.iter_mut().enumerate() {
        let mut k = start;
        while k <= end {
            if !contact[k][foot] {
                k += 1;
                continue;
            }
            let a = k;
            while k <= end && contact[k][foot] {
                k += 1;
            }
            spans.push(Span {
                start_s: t(a),
                end_s: t(k - 1),
            });
        }
    }
    FigureLegs {
        down,
        phases: phases_with(poses, contact, start, end, frame_s, o.min_phase_s),
    }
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

/// The leg phases of frames `start..=end` of a clip (times from `start`), given its contacts, end to
/// end, none shorter than the default options' `min_phase_s` unless it is the only one.
pub fn phases(
    poses: &[BodyPose],
    contact: &[[bool; 2]],
    start: usize,
    end: usize,
    frame_s: f64,
) -> Vec<LegPhase> {
    phases_with(
        poses,
        contact,
        start,
        end,
        frame_s,
        ContactOptions::default().min_phase_s,
    )
}

fn phases_with(
    poses: &[BodyPose],
    contact: &[[bool; 2]],
    start: usize,
    end: usize,
    frame_s: f64,
    min_phase_s: f64,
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
    // Runs of equal class, each phase ending where the next begins.
    let mut runs: Vec<(PhaseKind, usize, usize)> = Vec::new(); // kind, first frame, frames
    for (i, &c) in class.iter().enumerate() {
        match runs.last_mut() {
            Some(r) if r.0 == c => r.2 += 1,
            _ => runs.push((c, i, 1)),
        }
    }
    // A run shorter than the minimum joins the phase before it (the first, the one after).
    let min = ((min_phase_s / frame_s).round() as usize).max(1);
    let mut merged: Vec<(PhaseKind, usize, usize)> = Vec::new();
    for r in runs {
        let only_one = merged.len() == 1;
        if let Some(m) = merged.last_mut() {
            if m.0 == r.0 || r.2 < min {
                m.2 += r.2;
                continue;
            }
            if only_one && m.2 < min {
                (m.0, m.2) = (r.0, m.2 + r.2);
                continue;
            }
        }
        merged.push(r);
    }
    let last = class.len().saturating_sub(1) as f64 * frame_s;
    let n = merged.len();
    (0..n)
        .map(|i| LegPhase {
            kind: merged[i].0,
            start_s: merged[i].1 as f64 * frame_s,
            end_s: if i + 1 < n {
                merged[i + 1].1 as f64 * frame_s
            } else {
                last
            },
        })
        .collect()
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
        assert!(ph
            .windows(2)
            .all(|w| w[0].end_s == w[1].start_s && w[0].kind != w[1].kind));
        assert!(
            ph.iter().all(|p| p.end_s - p.start_s >= 0.1 - 1e-9),
            "{ph:?}"
        );
        assert_eq!(
            (ph[0].start_s, ph.last().unwrap().end_s),
            (0.0, 119.0 / 60.0)
        );
        let legs = figure_legs(&poses, &c, 0, 119, 1.0 / 60.0, &ContactOptions::default());
        assert_eq!(legs.phases, ph);
        assert_eq!(
            legs.down[1],
            vec![Span {
                start_s: 0.0,
                end_s: 119.0 / 60.0
            }]
        );
        assert_eq!(
            legs.down[0].len(),
            2,
            "down, lifted, down again: {:?}",
            legs.down[0]
        );
        let t = legs.time_in();
        assert!((t.iter().sum::<f64>() - 119.0 / 60.0).abs() < 1e-9);
        assert!(t[PhaseKind::Step.index()] > 0.2, "{t:?}");
        assert!(phases(&poses, &c, 50, 10, 1.0 / 60.0).is_empty());
        assert!(contacts(&[], 0.01, &ContactOptions::default()).is_empty());
    }
}
