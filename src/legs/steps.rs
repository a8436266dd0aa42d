//! Footsteps for the robot from the feet of a capture.
//!
//! Where the robot puts a foot down is where the dancer's foot stands relative to the dancer's
//! feet at that moment of the figure: its offset from the midpoint of the two feet, in the pelvis's
//! heading (forward, and outward beyond the dancer's usual half stance width), in leg lengths (the
//! dancer's pelvis height over the floor). If the dancer's foot is in the air then, its next
//! contact within [`LOOK_AHEAD_S`] is taken (where it is about to come down); the dancer's turn
//! over the robot's swing turns the robot's foot. The robot takes this scaled by its own leg
//! length, clamped to what a foot may reach ([`StepLimits`]: forward or back, outward, turning) and
//! to what one step may change. Because a place is an offset from the foot's home (under its hip),
//! not a move from the last place, a dancer who travels across the floor gives a robot whose feet
//! step out and back under it: the plan never wanders.

use super::plan::Foot;
use crate::mocap::{BodyPart, BodyPose};
use glam::Vec3;

/// Where the dancer's foot stands, relative to the dancer's feet, in leg lengths.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CaptureFoot {
    /// Ahead of the feet's midpoint, along the pelvis's heading.
    pub forward: f64,
    /// Outward of the dancer's usual half stance width (negative: inward).
    pub outward: f64,
    /// The pelvis's turn over the swing, radians, toward this foot's side positive (toes out).
    pub turn_out_rad: f64,
}

/// How far ahead a dancer's foot in the air is followed to its contact, seconds of figure time.
pub const LOOK_AHEAD_S: f64 = 1.0;

/// What a foot may reach, and what one step may change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLimits {
    /// Robot leg length the capture's offsets are scaled to, metres (hip to sole).
    pub leg_m: f64,
    /// Share of the scaled offset taken (1: the dancer's at the robot's size).
    pub scale: f64,
    /// Farthest forward or back of home, metres; also the most one step moves a foot so.
    pub forward_m: f64,
    /// Farthest outward of home, metres (never inward of it); also the most one step moves it so.
    pub outward_m: f64,
    /// Largest turn of a foot from home, radians toes out (toes in: a fifth of it); also the most
    /// one step turns it.
    pub yaw_rad: f64,
}

impl Default for StepLimits {
    fn default() -> Self {
        StepLimits {
            leg_m: 0.28,
            scale: 1.0,
            forward_m: 0.04,
            outward_m: 0.03,
            yaw_rad: 20f64.to_radians(),
        }
    }
}

/// Where a foot stands: its offset from home, metres forward and to the left, and its turn,
/// radians counter-clockwise, in the frame the robot starts in.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Place {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl StepLimits {
    /// Where `foot`, now at `from`, comes down for the dancer's foot `to` (None: it goes home).
    pub fn place(&self, foot: Foot, from: Place, to: Option<&CaptureFoot>) -> Place {
        let goal = to.map_or(Place::default(), |c| {
            let k = self.leg_m * self.scale.max(0.0);
            let sign = foot.sign();
            let x = finite(c.forward * k).clamp(-self.forward_m, self.forward_m);
            let out = finite(c.outward * k).clamp(0.0, self.outward_m);
            let turn = finite(c.turn_out_rad).clamp(-0.2 * self.yaw_rad, self.yaw_rad);
            Place {
                x,
                y: sign * out,
                yaw: sign * turn,
            }
        });
        // One step changes a place by at most the box's size.
        Place {
            x: from.x + (goal.x - from.x).clamp(-self.forward_m, self.forward_m),
            y: from.y + (goal.y - from.y).clamp(-self.outward_m, self.outward_m),
            yaw: from.yaw + (goal.yaw - from.yaw).clamp(-self.yaw_rad, self.yaw_rad),
        }
    }
}

fn finite(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

/// A clip's feet, ready to be asked where a foot stands at a frame.
#[derive(Clone, Debug)]
pub struct ClipFeet<'a> {
    poses: &'a [BodyPose],
    contact: &'a [[bool; 2]],
    frame_s: f64,
    /// The dancer's usual half stance width (the median over the clip), capture units.
    half_width: f32,
}

impl<'a> ClipFeet<'a> {
    /// `contact`: per frame, whether each foot is down ([`super::contacts::contacts`]).
    pub fn new(poses: &'a [BodyPose], contact: &'a [[bool; 2]], frame_s: f64) -> ClipFeet<'a> {
        let mut w: Vec<f32> = poses
            .iter()
            .map(|p| {
                let (l, r) = (p.at(BodyPart::LeftFoot), p.at(BodyPart::RightFoot));
                0.5 * Vec3::new(l.x - r.x, 0.0, l.z - r.z).length()
            })
            .filter(|x| x.is_finite())
            .collect();
        w.sort_by(f32::total_cmp);
        ClipFeet {
            poses,
            contact,
            frame_s,
            half_width: w.get(w.len() / 2).copied().unwrap_or(0.0),
        }
    }

    /// Where the dancer's `foot` stands at clip time `t_s` (or comes down next, if it is in the
    /// air then), with the pelvis's turn since `lift_s`.
    pub fn at(&self, foot: Foot, t_s: f64, lift_s: f64) -> Option<CaptureFoot> {
        let n = self.poses.len().min(self.contact.len());
        if n == 0 || self.frame_s.is_nan() || self.frame_s <= 0.0 || !t_s.is_finite() {
            return None;
        }
        let frame = |t: f64| ((t / self.frame_s).round().max(0.0) as usize).min(n - 1);
        let col = foot.col();
        let mut k = frame(t_s);
        let ahead = frame(t_s + LOOK_AHEAD_S);
        while k < ahead && !self.contact[k][col] {
            k += 1;
        }
        if !self.contact[k][col] {
            return None;
        }
        let p = &self.poses[k];
        let (l, r) = (p.at(BodyPart::LeftFoot), p.at(BodyPart::RightFoot));
        let mid = (l + r) * 0.5;
        let me = if foot == Foot::Left { l } else { r };
        let (left, fwd) = heading(p);
        let floor = l.y.min(r.y);
        let leg = f64::from((p.at(BodyPart::Pelvis).y - floor).max(0.1));
        let rel = Vec3::new(me.x - mid.x, 0.0, me.z - mid.z);
        let (left0, _) = heading(&self.poses[frame(lift_s.min(t_s))]);
        // Counter-clockwise seen from above (Y up) is toward the dancer's left.
        let ccw = -f64::from((left0.x * left.z - left0.z * left.x).atan2(left0.dot(left)));
        let out = CaptureFoot {
            forward: f64::from(rel.dot(fwd)) / leg,
            outward: f64::from(foot.sign() as f32 * rel.dot(left) - self.half_width) / leg,
            turn_out_rad: foot.sign() * ccw,
        };
        (out.forward.is_finite() && out.outward.is_finite() && out.turn_out_rad.is_finite())
            .then_some(out)
    }
}

/// The pelvis's left and forward directions on the floor (Y up), unit length.
fn heading(p: &BodyPose) -> (Vec3, Vec3) {
    let l = p.at(BodyPart::LeftThigh) - p.at(BodyPart::RightThigh);
    let left = Vec3::new(l.x, 0.0, l.z).normalize_or_zero();
    // forward = left x up
    (left, Vec3::new(-left.z, 0.0, left.x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn foot(forward: f64, outward: f64, turn_out_rad: f64) -> CaptureFoot {
        CaptureFoot {
            forward,
            outward,
            turn_out_rad,
        }
    }

    #[test]
    fn every_place_stays_inside_the_box_a_step_and_from_home() {
        let lim = StepLimits::default();
        let mut feet = [Place::default(); 2];
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as f64 / (1u64 << 31) as f64) * 2.0 - 1.0
        };
        for k in 0..2000 {
            let side = if k % 2 == 0 { Foot::Left } else { Foot::Right };
            let c = foot(rnd() * 0.6, rnd() * 0.6, rnd() * 1.5);
            let from = feet[side.col()];
            let to = lim.place(side, from, (k % 7 != 0).then_some(&c));
            let out = side.sign() * to.y;
            assert!(to.x.abs() <= lim.forward_m + 1e-12, "{to:?}");
            assert!((-1e-12..=lim.outward_m + 1e-12).contains(&out), "{to:?}");
            let yaw_out = side.sign() * to.yaw;
            assert!(
                (-0.2 * lim.yaw_rad - 1e-12..=lim.yaw_rad + 1e-12).contains(&yaw_out),
                "{to:?}"
            );
            assert!((to.x - from.x).abs() <= lim.forward_m + 1e-12);
            assert!((to.y - from.y).abs() <= lim.outward_m + 1e-12);
            assert!((to.yaw - from.yaw).abs() <= lim.yaw_rad + 1e-12);
            feet[side.col()] = to;
        }
    }

    #[test]
    fn a_foot_goes_where_the_dancers_stands_scaled_and_home_without_one() {
        let lim = StepLimits::default();
        // A tenth of a leg ahead and a twentieth outward: 28 mm and 14 mm on a 0.28-m leg.
        let to = lim.place(Foot::Right, Place::default(), Some(&foot(0.1, 0.05, 0.1)));
        assert!(
            (to.x - 0.028).abs() < 1e-12 && (to.y + 0.014).abs() < 1e-12,
            "{to:?}"
        );
        assert!(
            (to.yaw + 0.1).abs() < 1e-12,
            "toes out on the right is clockwise: {to:?}"
        );
        // The same foot again: the same place (an offset, not a move: no drift).
        assert_eq!(lim.place(Foot::Right, to, Some(&foot(0.1, 0.05, 0.1))), to);
        assert_eq!(lim.place(Foot::Right, to, None), Place::default());
        // Half the scale, half the step; inward of home is not taken.
        let half = StepLimits { scale: 0.5, ..lim };
        let to = half.place(Foot::Left, Place::default(), Some(&foot(-0.1, -0.2, 0.0)));
        assert!((to.x + 0.014).abs() < 1e-12 && to.y == 0.0, "{to:?}");
    }

    fn pose(l: Vec3, r: Vec3, turn: f32) -> BodyPose {
        let mut p = BodyPose {
            pos: [Vec3::ZERO; BodyPart::COUNT],
            rot: [glam::Quat::IDENTITY; BodyPart::COUNT],
        };
        let mut set = |part: BodyPart, v: Vec3| p.pos[part.index()] = v;
        let (s, c) = turn.sin_cos();
        // Facing +Z with the left to +X when not turned; the thighs 0.1 apart at pelvis height.
        let left = Vec3::new(c, 0.0, -s);
        set(BodyPart::Pelvis, Vec3::new(0.0, 0.5, 0.0));
        set(BodyPart::LeftThigh, Vec3::new(0.0, 0.5, 0.0) + left * 0.05);
        set(BodyPart::RightThigh, Vec3::new(0.0, 0.5, 0.0) - left * 0.05);
        set(BodyPart::LeftFoot, l);
        set(BodyPart::RightFoot, r);
        p
    }

    #[test]
    fn the_dancers_foot_is_read_relative_to_the_feet_in_the_pelvis_heading() {
        // Frames 0-2: feet side by side, 0.1 apart; frame 3: the left foot 0.1 ahead; frame 4:
        // the left in the air; frame 5: down again, farther out, the pelvis turned left.
        let side = pose(Vec3::new(0.05, 0.0, 0.0), Vec3::new(-0.05, 0.0, 0.0), 0.0);
        let poses = vec![
            side,
            side,
            side,
            pose(Vec3::new(0.05, 0.0, 0.1), Vec3::new(-0.05, 0.0, 0.0), 0.0),
            pose(Vec3::new(0.05, 0.1, 0.0), Vec3::new(-0.05, 0.0, 0.0), 0.0),
            pose(Vec3::new(0.1, 0.0, 0.0), Vec3::new(-0.05, 0.0, 0.0), 0.3),
        ];
        let mut contact = vec![[true, true]; 6];
        contact[4][0] = false;
        let feet = ClipFeet::new(&poses, &contact, 0.1);
        let a = feet.at(Foot::Left, 0.0, 0.0).unwrap();
        assert!(a.forward.abs() < 1e-6 && a.outward.abs() < 1e-6, "{a:?}");
        let b = feet.at(Foot::Left, 0.3, 0.0).unwrap();
        // The foot is 0.05 ahead of the midpoint; the leg is the pelvis's 0.5 over the floor.
        assert!(
            (b.forward - 0.1).abs() < 1e-6 && b.outward.abs() < 1e-6,
            "{b:?}"
        );
        let r = feet.at(Foot::Right, 0.3, 0.0).unwrap();
        assert!((r.forward + 0.1).abs() < 1e-6, "{r:?}");
        // In the air at 0.4 s: where it comes down, farther out, turned toes out.
        let c = feet.at(Foot::Left, 0.4, 0.0).unwrap();
        assert!(
            c.outward > 0.02 && (c.turn_out_rad - 0.3).abs() < 1e-5,
            "{c:?}"
        );
        assert!(feet.at(Foot::Right, 0.5, 0.0).unwrap().turn_out_rad < 0.0);
    }
}
