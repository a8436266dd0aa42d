//! Motion analysis: BVH clips into dance figures, a transition graph and dance moves (owner: issue 3).
//!
//! Conventions shared with the synthesizer and the retargeting:
//! - World space is Y up, the floor is XZ; positions are normalised so the body is 1 unit tall.
//! - A figure covers clip frames `start_frame..=end_frame`; consecutive figures of one clip share their
//!   boundary frame. Its duration is `(end_frame - start_frame) * frame_time_s`.
//! - An edge `F_i -> F_j` means the last frame of `F_i` is similar to the first frame of `F_j`.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// The semantic body parts every rig is mapped onto. The point of a part is the origin of its joint
/// (`LeftUpperArm` is the shoulder, `LeftForearm` the elbow, `LeftHand` the wrist, `LeftThigh` the
/// hip joint, `LeftShin` the knee, `LeftFoot` the ankle).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyPart {
    Pelvis,
    Spine,
    Chest,
    Neck,
    Head,
    LeftUpperArm,
    LeftForearm,
    LeftHand,
    RightUpperArm,
    RightForearm,
    RightHand,
    LeftThigh,
    LeftShin,
    LeftFoot,
    RightThigh,
    RightShin,
    RightFoot,
}

impl BodyPart {
    /// Number of body parts.
    pub const COUNT: usize = 17;
    /// Every part, in index order.
    pub const ALL: [BodyPart; BodyPart::COUNT] = [
        BodyPart::Pelvis,
        BodyPart::Spine,
        BodyPart::Chest,
        BodyPart::Neck,
        BodyPart::Head,
        BodyPart::LeftUpperArm,
        BodyPart::LeftForearm,
        BodyPart::LeftHand,
        BodyPart::RightUpperArm,
        BodyPart::RightForearm,
        BodyPart::RightHand,
        BodyPart::LeftThigh,
        BodyPart::LeftShin,
        BodyPart::LeftFoot,
        BodyPart::RightThigh,
        BodyPart::RightShin,
        BodyPart::RightFoot,
    ];

    /// Index into [`BodyPose::pos`] and [`BodyPose::rot`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Where every body part is at one instant, in world space (Y up, body height 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPose {
    /// Joint origin of each part, indexed by [`BodyPart::index`].
    pub pos: [Vec3; BodyPart::COUNT],
    /// World rotation of each part's joint frame relative to the rig's rest pose (all BVH channels
    /// zero), indexed by [`BodyPart::index`].
    pub rot: [Quat; BodyPart::COUNT],
}

impl BodyPose {
    /// Position of one part.
    pub fn at(&self, part: BodyPart) -> Vec3 {
        self.pos[part.index()]
    }
    /// Rotation of one part relative to the rest pose.
    pub fn rot_of(&self, part: BodyPart) -> Quat {
        self.rot[part.index()]
    }
}

/// One analysed motion-capture clip: the body pose at every frame.
#[derive(Clone, Debug)]
pub struct Clip {
    /// A name for messages (usually the file stem).
    pub name: String,
    /// Seconds per frame (after any override).
    pub frame_time_s: f64,
    /// The body pose of every frame, computed once by forward kinematics.
    pub poses: Vec<BodyPose>,
}

impl Clip {
    /// The pose at a fractional frame index, interpolated between the two nearest frames and clamped
    /// to the clip.
    pub fn pose_at_frame(&self, frame: f64) -> BodyPose {
        let last = self.poses.len().saturating_sub(1);
        let f = frame.clamp(0.0, last as f64);
        let i = (f.floor() as usize).min(last);
        let j = (i + 1).min(last);
        let a = (f - i as f64) as f32;
        let (p, q) = (&self.poses[i], &self.poses[j]);
        let mut out = *p;
        for k in 0..BodyPart::COUNT {
            out.pos[k] = p.pos[k].lerp(q.pos[k], a);
            out.rot[k] = p.rot[k].slerp(q.rot[k], a);
        }
        out
    }
}

/// A dance move: a body part whose velocity turns sharply at a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Move {
    /// Clip frame of the move.
    pub frame: usize,
    /// The part that moved.
    pub part: BodyPart,
    /// How pronounced the move is, in [0, 1].
    pub strength: f32,
}

/// A dance figure: a stretch of one clip between two cuts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// Index in [`MotionGraph::figures`].
    pub id: usize,
    /// Index in [`MotionGraph::clips`].
    pub clip: usize,
    /// First clip frame.
    pub start_frame: usize,
    /// Last clip frame (inclusive; shared with the next figure of the same clip).
    pub end_frame: usize,
    /// The moves inside the figure, by clip frame, in order.
    pub moves: Vec<Move>,
}

/// A transition `from -> to` and the alignment that makes the jump seamless: rotate the next figure
/// by `rot_y` radians about the vertical, then translate it by `offset_xz` on the floor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// The figure that may follow.
    pub to: usize,
    /// Rotation about Y applied to the next figure, radians.
    pub rot_y: f32,
    /// Translation on the floor applied after the rotation, body heights.
    pub offset_xz: [f32; 2],
    /// The frame distance at the jump (0 for a figure's own continuation in its clip).
    pub distance: f32,
}

/// The transition graph over all figures of a library.
#[derive(Clone, Debug, Default)]
pub struct MotionGraph {
    /// The analysed clips.
    pub clips: Vec<Clip>,
    /// All figures of all clips.
    pub figures: Vec<Figure>,
    /// Outgoing edges of each figure, indexed like `figures`.
    pub next: Vec<Vec<Edge>>,
}

impl MotionGraph {
    /// Duration of a figure at normal speed, seconds.
    pub fn duration_s(&self, figure: usize) -> f64 {
        let f = &self.figures[figure];
        (f.end_frame - f.start_frame) as f64 * self.clips[f.clip].frame_time_s
    }

    /// Times of a figure's moves from its start at normal speed, seconds.
    pub fn move_times_s(&self, figure: usize) -> impl Iterator<Item = (f64, &Move)> + '_ {
        let f = &self.figures[figure];
        let dt = self.clips[f.clip].frame_time_s;
        f.moves.iter().map(move |m| ((m.frame - f.start_frame) as f64 * dt, m))
    }

    /// The pose `local_s` seconds into a figure at normal speed (clamped to the figure).
    pub fn pose(&self, figure: usize, local_s: f64) -> BodyPose {
        let f = &self.figures[figure];
        let clip = &self.clips[f.clip];
        let frame = f.start_frame as f64 + local_s / clip.frame_time_s;
        clip.pose_at_frame(frame.clamp(f.start_frame as f64, f.end_frame as f64))
    }
}
