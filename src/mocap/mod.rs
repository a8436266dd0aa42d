//! Motion analysis: BVH clips into dance figures, a transition graph and dance moves.
//!
//! Conventions shared with the synthesizer and the retargeting:
//! - World space is Y up, the floor is XZ; positions are normalised so the body is 1 unit tall.
//! - A figure covers clip frames `start_frame..=end_frame`; consecutive figures of one clip share their
//!   boundary frame. Its duration is `(end_frame - start_frame) * frame_time_s`.
//! - An edge `F_i -> F_j` means the last frame of `F_i` is similar to the first frame of `F_j`.
//! - A figure's `moves` are those with `start_frame <= frame < end_frame` (the clip's last figure also
//!   takes a move on the clip's last frame), so a boundary move is counted once.
//! - A figure's `legs` are its feet's contacts and leg phases, found on the whole clip (the floor is
//!   the clip's) and cut to the figure, in seconds from the figure's start.
//!
//! The pieces, each usable alone:
//! - [`bvh::parse_str`] (or [`bvh::from_reader`]): text to [`bvh::Bvh`], errors with line numbers.
//! - [`SkeletonProfile::detect`]`(&bvh, &overrides)`: which joint is which [`BodyPart`], and the rig's
//!   height (see [`skeleton`] for the recognised naming conventions).
//! - [`fk::pose_of_frame`]`(&bvh, &profile, bvh.frame(i))`: one frame's [`BodyPose`] (world space, Y up,
//!   body height 1, rotations relative to the rest pose); [`fk::joint_transforms`] for every joint in
//!   file units; [`fk::clip_poses`] for a whole clip.
//! - [`frame_distance`] / [`align`]: the similarity metric on any two point sets (see [`distance`]).
//! - [`moves::detect_moves`]: the moves of a sequence of poses.
//! - [`analyze`] (parsed clips) and [`load_library`] (files and directories, with `library.toml`):
//!   the whole analysis under [`AnalyzeOptions`]; [`graph`] says how figures and edges are made.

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
    /// How deep it is, in the measure's own units per second: for an accent, the rise of the
    /// watched speed on both sides of its minimum (rad/s on a robot's joint angles, else body
    /// heights per second); for a turn, the velocity change (body heights per second).
    #[serde(default)]
    pub rise: f32,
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
    /// Its feet's contacts and its leg phases (stand, weight shift, step, turn, squat), in figure
    /// time, read from the capture ([`crate::legs::contacts`]).
    #[serde(default)]
    pub legs: crate::legs::contacts::FigureLegs,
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
        f.moves
            .iter()
            .map(move |m| ((m.frame - f.start_frame) as f64 * dt, m))
    }

    /// The pose `local_s` seconds into a figure at normal speed (clamped to the figure).
    pub fn pose(&self, figure: usize, local_s: f64) -> BodyPose {
        let f = &self.figures[figure];
        let clip = &self.clips[f.clip];
        let frame = f.start_frame as f64 + local_s / clip.frame_time_s;
        clip.pose_at_frame(frame.clamp(f.start_frame as f64, f.end_frame as f64))
    }
}

pub mod bvh;
pub mod distance;
pub mod fk;
pub mod graph;
pub mod moves;
pub mod skeleton;

pub use distance::{align, frame_distance, Alignment};
pub use skeleton::{SkeletonOverrides, SkeletonProfile};

use std::path::{Path, PathBuf};

/// Changes whenever the analysis of the same clips gives other figures or other figure records
/// (part of the keys of cached plans, which carry their figures' records).
pub const ANALYSIS_VERSION: &str = "figures-with-leg-phases-1";

/// Settings of the analysis. Every field has a default; in TOML or JSON any subset may be given
/// (unknown fields are refused).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalyzeOptions {
    /// Frames per second of every clip, overriding the files' `Frame Time` (and `library.toml`).
    pub fps: Option<f64>,
    /// Seconds per frame of every clip; the same as `fps` said the other way (give one of them).
    pub frame_time_s: Option<f64>,
    /// ε: two frames are similar when their frame distance (RMS per body-part point after the best
    /// floor alignment, body heights) is below this. Default 0.035 (about 6 cm on a grown-up).
    pub epsilon: f32,
    /// Minimum figure length, seconds: no pair of one clip closer in time than this is similar, and
    /// no cut makes a figure shorter than this. Default 0.5.
    pub min_figure_s: f64,
    /// How dance moves are found: `accents` (minima of the watched parts' mean speed, the
    /// measure of a dance as performed) or `turns` (sharp velocity turns). Default `accents`.
    pub move_measure: moves::MoveMeasure,
    /// Accents: σ of the Gaussian that smooths the parts' speed, seconds. Default 0.03.
    pub accent_smooth_s: f64,
    /// Accents: the least rise of the speed on both sides of a minimum, body heights per second.
    /// Default 0.05.
    pub accent_min_rise: f32,
    /// Turns: τ of the move test `v_in · v_out < τ`, (body heights per second)². Default −0.005.
    pub tau: f32,
    /// Turns: lag of the velocity estimate, seconds (at least one frame). Default 0.05.
    pub move_lag_s: f64,
    /// Moves closer than this, seconds, are merged into the strongest. Default 0.15.
    pub move_merge_s: f64,
    /// Turns: velocity change, body heights per second, for move strength `1 − 1/e`. Default 1.
    pub move_strength_scale: f32,
    /// Body part → joint name overrides for rigs whose names are not recognised.
    pub skeleton: SkeletonOverrides,
    /// The body parts whose velocity turns are moves (empty: the default
    /// [`moves::MOVE_PARTS`]); a robot's are `Robot::move_parts()`, the parts its joints follow.
    pub move_parts: Vec<BodyPart>,
    /// Keep only the largest strongly connected component of the graph (no dead ends). Default false.
    pub largest_scc_only: bool,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        AnalyzeOptions {
            fps: None,
            frame_time_s: None,
            epsilon: 0.035,
            min_figure_s: 0.5,
            move_measure: moves::MoveMeasure::Accents,
            accent_smooth_s: 0.03,
            accent_min_rise: 0.05,
            tau: -0.005,
            move_lag_s: 0.05,
            move_merge_s: 0.15,
            move_strength_scale: 1.0,
            skeleton: SkeletonOverrides::new(),
            move_parts: Vec::new(),
            largest_scc_only: false,
        }
    }
}

impl AnalyzeOptions {
    /// The move-detection settings.
    pub fn move_params(&self) -> moves::MoveParams {
        moves::MoveParams {
            parts: if self.move_parts.is_empty() {
                moves::PartSet::default_parts()
            } else {
                moves::PartSet::of(&self.move_parts)
            },
            measure: self.move_measure,
            smooth_s: self.accent_smooth_s,
            min_rise: self.accent_min_rise,
            tau: self.tau,
            lag_s: self.move_lag_s,
            merge_s: self.move_merge_s,
            strength_scale: self.move_strength_scale,
        }
    }

    /// The frame-time override, if any.
    pub fn frame_time_override(&self) -> Result<Option<f64>, MocapError> {
        match (self.fps, self.frame_time_s) {
            (Some(_), Some(_)) => Err(bad("fps", "give either fps or frame_time_s, not both")),
            (Some(f), None) if f.is_finite() && f > 0.0 => Ok(Some(1.0 / f)),
            (None, Some(t)) if t.is_finite() && t > 0.0 => Ok(Some(t)),
            (Some(_), None) => Err(bad("fps", "a positive number of frames per second")),
            (None, Some(_)) => Err(bad("frame_time_s", "a positive number of seconds")),
            (None, None) => Ok(None),
        }
    }

    fn validate(&self) -> Result<(), MocapError> {
        self.frame_time_override()?;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.epsilon as f64) {
            return Err(bad("epsilon", "a positive distance in body heights"));
        }
        if !(self.min_figure_s.is_finite() && self.min_figure_s >= 0.0) {
            return Err(bad("min_figure_s", "zero or a positive number of seconds"));
        }
        if !(self.accent_smooth_s.is_finite() && self.accent_smooth_s >= 0.0) {
            return Err(bad(
                "accent_smooth_s",
                "zero or a positive number of seconds",
            ));
        }
        if !(self.accent_min_rise.is_finite() && self.accent_min_rise >= 0.0) {
            return Err(bad(
                "accent_min_rise",
                "zero or a positive speed in body heights per second",
            ));
        }
        if !self.tau.is_finite() {
            return Err(bad("tau", "a finite number"));
        }
        if !pos(self.move_lag_s) {
            return Err(bad("move_lag_s", "a positive number of seconds"));
        }
        if !(self.move_merge_s.is_finite() && self.move_merge_s >= 0.0) {
            return Err(bad("move_merge_s", "zero or a positive number of seconds"));
        }
        if !pos(self.move_strength_scale as f64) {
            return Err(bad(
                "move_strength_scale",
                "a positive speed in body heights per second",
            ));
        }
        Ok(())
    }
}

fn bad(field: &'static str, expected: &'static str) -> MocapError {
    MocapError::BadOption { field, expected }
}

/// Errors of loading and analysing a motion library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MocapError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}:{}: {}", path.display(), source.line, source.kind)]
    Bvh {
        path: PathBuf,
        source: bvh::BvhError,
    },
    #[error("{}: {message}", path.display())]
    Config { path: PathBuf, message: String },
    #[error("clip `{clip}`: {source}")]
    Skeleton {
        clip: String,
        source: skeleton::ProfileError,
    },
    #[error("clip `{clip}` has {frames} frame(s): a clip needs at least 2")]
    TooShort { clip: String, frames: usize },
    #[error("no clips to analyse{}", if what.is_empty() { String::new() } else { format!(" ({what})") })]
    NoClips { what: String },
    #[error("option `{field}`: expected {expected}")]
    BadOption {
        field: &'static str,
        expected: &'static str,
    },
}

/// The per-library settings file `library.toml` in a motion directory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LibraryConfig {
    /// Frames per second of the clips (overrides the files' `Frame Time`).
    pub fps: Option<f64>,
    /// Body part → joint name overrides.
    pub skeleton: SkeletonOverrides,
}

/// One clip to analyse: its name, its parsed BVH and any skeleton overrides of its own (applied under
/// the options' overrides).
pub struct ClipInput {
    pub name: String,
    pub bvh: bvh::Bvh,
    pub skeleton: SkeletonOverrides,
}

/// Analyses parsed clips into a motion graph (see [`graph`] for how).
pub fn analyze(
    clips: Vec<(String, bvh::Bvh)>,
    options: &AnalyzeOptions,
) -> Result<MotionGraph, MocapError> {
    analyze_inputs(
        clips
            .into_iter()
            .map(|(name, bvh)| ClipInput {
                name,
                bvh,
                skeleton: SkeletonOverrides::new(),
            })
            .collect(),
        options,
    )
    .map(|(g, _)| g)
}

/// [`analyze`] with per-clip overrides, also returning the search statistics.
pub fn analyze_inputs(
    inputs: Vec<ClipInput>,
    options: &AnalyzeOptions,
) -> Result<(MotionGraph, graph::SearchStats), MocapError> {
    analyze_inputs_watching(inputs, options, None)
}

/// [`analyze_inputs`], the accents taken on what `watch` says a viewer watches (a robot's joints,
/// `retarget::watched_angles`; None: the move parts' positions).
pub fn analyze_inputs_watching(
    inputs: Vec<ClipInput>,
    options: &AnalyzeOptions,
    watch: Option<&moves::Watch>,
) -> Result<(MotionGraph, graph::SearchStats), MocapError> {
    options.validate()?;
    if inputs.is_empty() {
        return Err(MocapError::NoClips {
            what: String::new(),
        });
    }
    let ft = options.frame_time_override()?;
    let params = options.move_params();
    let prepared: Vec<Result<(Clip, Vec<Move>), MocapError>> = {
        use rayon::prelude::*;
        inputs
            .into_par_iter()
            .map(|input| {
                let mut overrides = input.skeleton;
                overrides.extend(options.skeleton.clone());
                let profile =
                    SkeletonProfile::detect(&input.bvh, &overrides).map_err(|source| {
                        MocapError::Skeleton {
                            clip: input.name.clone(),
                            source,
                        }
                    })?;
                if input.bvh.frames() < 2 {
                    return Err(MocapError::TooShort {
                        clip: input.name,
                        frames: input.bvh.frames(),
                    });
                }
                let frame_time_s = ft.unwrap_or(input.bvh.frame_time_s);
                let poses = fk::clip_poses(&input.bvh, &profile);
                let moves = moves::detect_moves_watching(&poses, frame_time_s, &params, watch);
                Ok((
                    Clip {
                        name: input.name,
                        frame_time_s,
                        poses,
                    },
                    moves,
                ))
            })
            .collect()
    };
    let (mut clips, mut clip_moves) = (Vec::new(), Vec::new());
    for p in prepared {
        let (c, m) = p?;
        clips.push(c);
        clip_moves.push(m);
    }
    let frames = graph::LibraryFrames::new(&clips, options.min_figure_s);
    let pairs = graph::similar_pairs(&frames, options.epsilon);
    let minima = graph::local_minima(&frames, &pairs);
    let (mut g, mut stats) = graph::build(
        clips,
        &frames,
        &minima,
        options.min_figure_s,
        options.epsilon,
        &clip_moves,
    );
    stats.similar_pairs = pairs.len();
    if options.largest_scc_only {
        g = g.restricted_to(&g.largest_scc());
    }
    let t = std::time::Instant::now();
    add_legs(&mut g, &crate::legs::contacts::ContactOptions::default());
    stats.legs_s = t.elapsed().as_secs_f64();
    Ok((g, stats))
}

/// Finds each clip's foot contacts and stores each figure's contacts and leg phases with it.
pub fn add_legs(g: &mut MotionGraph, o: &crate::legs::contacts::ContactOptions) {
    use crate::legs::contacts;
    let clip_contacts: Vec<Vec<[bool; 2]>> = {
        use rayon::prelude::*;
        g.clips
            .par_iter()
            .map(|c| contacts::contacts(&c.poses, c.frame_time_s, o))
            .collect()
    };
    for f in &mut g.figures {
        let c = &g.clips[f.clip];
        f.legs = contacts::figure_legs(
            &c.poses,
            &clip_contacts[f.clip],
            f.start_frame,
            f.end_frame,
            c.frame_time_s,
            o,
        );
    }
}

/// Reads and parses one BVH file.
pub fn read_bvh(path: &Path) -> Result<bvh::Bvh, MocapError> {
    let text = std::fs::read_to_string(path).map_err(|source| MocapError::Io {
        path: path.into(),
        source,
    })?;
    bvh::parse_str(&text).map_err(|source| MocapError::Bvh {
        path: path.into(),
        source,
    })
}

/// The clips named by files and directories: a directory means all its `*.bvh` (sorted by name)
/// under the settings of its `library.toml`, if it has one.
pub fn load_inputs(paths: &[PathBuf]) -> Result<Vec<ClipInput>, MocapError> {
    let mut out = Vec::new();
    for path in paths {
        let meta = std::fs::metadata(path).map_err(|source| MocapError::Io {
            path: path.clone(),
            source,
        })?;
        if meta.is_dir() {
            let cfg_path = path.join("library.toml");
            let cfg: LibraryConfig = if cfg_path.exists() {
                let text = std::fs::read_to_string(&cfg_path).map_err(|source| MocapError::Io {
                    path: cfg_path.clone(),
                    source,
                })?;
                toml::from_str(&text).map_err(|e| MocapError::Config {
                    path: cfg_path.clone(),
                    message: e.to_string(),
                })?
            } else {
                LibraryConfig::default()
            };
            if let Some(fps) = cfg.fps {
                if !(fps.is_finite() && fps > 0.0) {
                    return Err(MocapError::Config {
                        path: cfg_path,
                        message: format!(
                            "fps = {fps}: expected a positive number of frames per second"
                        ),
                    });
                }
            }
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|source| MocapError::Io {
                    path: path.clone(),
                    source,
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("bvh"))
                })
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(MocapError::NoClips {
                    what: format!("no *.bvh in {}", path.display()),
                });
            }
            for f in files {
                let mut bvh = read_bvh(&f)?;
                if let Some(fps) = cfg.fps {
                    bvh = bvh.with_frame_time(1.0 / fps);
                }
                out.push(ClipInput {
                    name: clip_name(&f),
                    bvh,
                    skeleton: cfg.skeleton.clone(),
                });
            }
        } else {
            out.push(ClipInput {
                name: clip_name(path),
                bvh: read_bvh(path)?,
                skeleton: SkeletonOverrides::new(),
            });
        }
    }
    Ok(out)
}

fn clip_name(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// Loads BVH files and directories (see [`load_inputs`]) and analyses them.
pub fn load_library(
    paths: &[PathBuf],
    options: &AnalyzeOptions,
) -> Result<MotionGraph, MocapError> {
    if paths.is_empty() {
        return Err(MocapError::NoClips {
            what: "no files or directories given".into(),
        });
    }
    analyze_inputs(load_inputs(paths)?, options).map(|(g, _)| g)
}

/// [`load_library`], the accents taken on what `watch` says a viewer watches.
pub fn load_library_watching(
    paths: &[PathBuf],
    options: &AnalyzeOptions,
    watch: Option<&moves::Watch>,
) -> Result<MotionGraph, MocapError> {
    if paths.is_empty() {
        return Err(MocapError::NoClips {
            what: "no files or directories given".into(),
        });
    }
    analyze_inputs_watching(load_inputs(paths)?, options, watch).map(|(g, _)| g)
}
