//! Retargeting: the human dance onto the robot's joints, within angle and speed limits.
//!
//! Three steps, all pure:
//! 1. [`Retargeter::pose_at`]: the dancer's pose at a song time (the [`Choreography`]'s segment and
//!    its time warp, [`MotionGraph::pose`]) is measured as human angles ([`Channel`]s: directions and
//!    relative rotations in the dancer's own body frames) and mapped through each joint's drive
//!    (`offset + Σ scale · channel`). Near a figure boundary the two figures cross-fade over
//!    [`RetargetOptions::blend_s`]; the edge's alignment (a turn about the vertical and a shift on the
//!    floor) leaves body-frame angles unchanged by construction, so the fade is all that remains.
//!    The legs follow the robot's legs policy (`stance`, `mocap`, or `dance`: the steps and weight
//!    shifts of [`crate::legs::plan`], planned once for the whole song).
//! 2. Limits: every goal is eased into `[min_rad, max_rad]` with the robot's soft margin.
//! 3. Speed: each joint's goal sequence is limited to `max_speed_rad_s / tick_hz` per tick with
//!    look-ahead: first the turning points of a stretch too fast to follow are moved towards each
//!    other (the swing is made smaller) but kept on their ticks ([`keep_turning_points`]: a stop or
//!    a turn the dance put on a beat stays on it; on the joints a viewer watches each stroke keeps
//!    its shape in time too, [`keep_stroke_shapes`], so it still eases into its turn on that tick
//!    instead of arriving early and waiting), then a backward pass, so a joint leaves early and
//!    arrives on time, then a forward pass from the first frame.
//!
//! [`trajectory`] does all three for every tick of a song into a [`Trajectory`]: the one type of a
//! dance's frames, which the cache stores, `danced export` writes and the scheduler streams (shared
//! behind an `Arc`, never copied): frame `k` is the goal for pose time `k / tick_hz`.

mod features;
mod output;

pub(crate) use features::planned_legs;
pub use features::Channels;

use crate::mocap::MotionGraph;
use crate::robot::{Channel, LegsMode, Robot};
use crate::synth::Choreography;
use serde::Serialize;

/// Knobs of the retargeting that are not part of the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct RetargetOptions {
    /// Length of the cross-fade centred on each figure boundary, seconds (shortened where a segment
    /// is shorter than that).
    pub blend_s: f64,
    /// Beat times of the song, seconds, for the stance's bounce (empty: no bounce).
    pub beats: Vec<f64>,
    /// The song's onset half-way between those beats against at them
    /// ([`crate::beats::BeatTrack::half_way_onset`]), for the dance legs' steps (None: not
    /// measured).
    pub half_way_onset: Option<f64>,
    /// Overrides the robot's legs mode.
    pub legs: Option<LegsMode>,
    /// In the `dance` legs mode, each segment's leg mode (the physics gate's verdict on its
    /// figure); empty, or shorter than the segments: `dance` for the rest.
    pub leg_modes: Vec<crate::legs::plan::LegMode>,
    /// Where the leg modes came from, for reports (`none`: no gate).
    pub gate: String,
}

impl Default for RetargetOptions {
    fn default() -> Self {
        RetargetOptions {
            blend_s: 0.3,
            beats: Vec::new(),
            half_way_onset: None,
            legs: None,
            leg_modes: Vec::new(),
            gate: "none".into(),
        }
    }
}

/// The segments' time spans with their leg modes (dance where `modes` says nothing).
fn leg_spans(
    choreo: &Choreography,
    modes: &[crate::legs::plan::LegMode],
) -> Vec<crate::legs::plan::ModeSpan> {
    choreo
        .segments
        .iter()
        .enumerate()
        .map(|(k, s)| crate::legs::plan::ModeSpan {
            start_s: if k == 0 { f64::NEG_INFINITY } else { s.start_s },
            end_s: if k + 1 == choreo.segments.len() {
                f64::INFINITY
            } else {
                s.end_s
            },
            mode: modes.get(k).copied().unwrap_or_default(),
        })
        .collect()
}

/// Per clip a dance's segments use, its feet's contacts (the legs' footsteps read where the dancer's
/// feet stand).
fn clip_contacts(graph: &MotionGraph, choreo: &Choreography) -> Vec<Option<Vec<[bool; 2]>>> {
    let mut out: Vec<Option<Vec<[bool; 2]>>> = vec![None; graph.clips.len()];
    let o = crate::legs::contacts::ContactOptions::default();
    for seg in &choreo.segments {
        let Some(fig) = graph.figures.get(seg.figure) else {
            continue;
        };
        if let (Some(slot), Some(clip)) = (out.get_mut(fig.clip), graph.clips.get(fig.clip)) {
            if slot.is_none() {
                *slot = Some(crate::legs::contacts::contacts(
                    &clip.poses,
                    clip.frame_time_s,
                    &o,
                ));
            }
        }
    }
    out
}

/// Where the dancer's `foot` stands at song time `t`, with the pelvis's turn since `lift` (in the
/// segment danced at `t`).
fn dancer_foot(
    graph: &MotionGraph,
    choreo: &Choreography,
    contacts: &[Option<Vec<[bool; 2]>>],
    foot: crate::legs::plan::Foot,
    t: f64,
    lift: f64,
) -> Option<crate::legs::steps::CaptureFoot> {
    let (i, _) = choreo.locate(t)?;
    let seg = &choreo.segments[i];
    let fig = graph.figures.get(seg.figure)?;
    let clip = graph.clips.get(fig.clip)?;
    let contact = contacts.get(fig.clip)?.as_ref()?;
    let at = |s: f64| fig.start_frame as f64 * clip.frame_time_s + seg.local_at(s);
    crate::legs::steps::ClipFeet::new(&clip.poses, contact, clip.frame_time_s).at(
        foot,
        at(t),
        at(lift.max(seg.start_s)),
    )
}

/// Maps the dance at any song time onto the robot's joints (raw angles, before limits).
#[derive(Clone, Debug)]
pub struct Retargeter<'a> {
    robot: &'a Robot,
    graph: &'a MotionGraph,
    choreo: &'a Choreography,
    opts: RetargetOptions,
    mocap_legs: bool,
    dance_legs: Option<crate::legs::plan::LegPlan>,
    /// How many clips' feet the legs' plan read.
    capture_clips: usize,
}

impl<'a> Retargeter<'a> {
    /// A retargeter for one robot and one dance. Segments must name figures of `graph`.
    pub fn new(
        robot: &'a Robot,
        graph: &'a MotionGraph,
        choreo: &'a Choreography,
        opts: &RetargetOptions,
    ) -> Self {
        let mut opts = opts.clone();
        opts.beats.retain(|b| b.is_finite());
        opts.beats.sort_by(f64::total_cmp);
        let mode = opts.legs.unwrap_or(robot.mapping.legs.mode);
        let contacts = if mode == LegsMode::Dance {
            clip_contacts(graph, choreo)
        } else {
            Vec::new()
        };
        let dance_legs = (mode == LegsMode::Dance).then(|| {
            let legs = &robot.mapping.legs;
            let end = choreo.segments.last().map_or(0.0, |s| s.end_s);
            let o = crate::legs::plan::DanceOptions {
                half_way_onset: opts.half_way_onset,
                ..crate::legs::plan::DanceOptions::for_robot(legs)
            };
            crate::legs::plan::LegPlan::new(
                &legs.geometry,
                legs.knee_bend_rad,
                &opts.beats,
                end,
                1.0 / robot.tick_hz.max(1.0),
                &o,
                &leg_spans(choreo, &opts.leg_modes),
                &|foot, t, lift| dancer_foot(graph, choreo, &contacts, foot, t, lift),
            )
        });
        Retargeter {
            robot,
            graph,
            choreo,
            opts,
            mocap_legs: mode == LegsMode::Mocap,
            dance_legs,
            capture_clips: contacts.iter().flatten().count(),
        }
    }

    /// The legs' plan of the dance mode (None in the other modes).
    pub fn leg_plan(&self) -> Option<&crate::legs::plan::LegPlan> {
        self.dance_legs.as_ref()
    }

    /// The human angles at song time `t`, cross-faded across figure boundaries.
    ///
    /// Each clip frame is measured exactly and the angles are interpolated between the two frames
    /// around the figure time (so a trajectory measures each frame once, see [`trajectory`]).
    pub fn channels_at(&self, t: f64) -> Channels {
        let mut out = [0.0; Channel::COUNT];
        self.channels_into(t, &mut out, &mut None);
        out
    }

    fn channels_into(&self, t: f64, out: &mut Channels, cache: &mut Option<FrameCache>) {
        let segs = &self.choreo.segments;
        let Some((i, _)) = self.choreo.locate(t) else {
            *out = [0.0; Channel::COUNT];
            return;
        };
        let dur = |k: usize| (segs[k].end_s - segs[k].start_s).max(0.0);
        let half = |a: usize, b: usize| {
            (0.5 * self.opts.blend_s)
                .min(0.5 * dur(a))
                .min(0.5 * dur(b))
                .max(0.0)
        };
        let fade = if i + 1 < segs.len() && t > segs[i].end_s - half(i, i + 1) {
            Some((i, i + 1, segs[i].end_s, half(i, i + 1)))
        } else if i > 0 && t < segs[i].start_s + half(i - 1, i) {
            Some((i - 1, i, segs[i].start_s, half(i - 1, i)))
        } else {
            None
        };
        match fade {
            Some((a, b, at, h)) if h > 0.0 => {
                let w = smoothstep((t - (at - h)) / (2.0 * h));
                let mut other = [0.0; Channel::COUNT];
                self.segment_channels(a, t, true, out, cache);
                self.segment_channels(b, t, true, &mut other, cache);
                for (x, y) in out.iter_mut().zip(other.iter()) {
                    *x += w * (y - *x);
                }
            }
            _ => self.segment_channels(i, t, false, out, cache),
        }
        if let Some(plan) = &self.dance_legs {
            features::planned_legs(&plan.at(t), out);
        } else if !self.mocap_legs {
            features::stance_legs(self.robot.mapping.legs.knee_bend_rad + self.bounce(t), out);
        }
    }

    /// The channels of segment `k` at song time `t`: its time warp, then the two clip frames around
    /// the figure time, measured and interpolated. Outside a fade the figure time is clamped to the
    /// figure. In a fade (`beyond`) the figure plays on past its ends at its first and last warp
    /// speeds, through the frames its clip has before and after it, clamped to the clip: both
    /// figures keep moving through the cross-fade, as in "Motion Graphs" (Kovar, Gleicher and
    /// Pighin, 2002), where a figure held at its end frame would halve the blend's speed at the
    /// boundary and make an accent there, off the beat.
    fn segment_channels(
        &self,
        k: usize,
        t: f64,
        beyond: bool,
        out: &mut Channels,
        cache: &mut Option<FrameCache>,
    ) {
        *out = [0.0; Channel::COUNT];
        let seg = &self.choreo.segments[k];
        let Some(fig) = self.graph.figures.get(seg.figure) else {
            return;
        };
        let Some(clip) = self.graph.clips.get(fig.clip) else {
            return;
        };
        if clip.poses.is_empty() {
            return;
        }
        let last = clip.poses.len() - 1;
        let (lo, hi) = (
            fig.start_frame.min(last) as f64,
            fig.end_frame.min(last) as f64,
        );
        let (local, from, to) = if beyond {
            (seg.local_extended(t), 0.0, last as f64)
        } else {
            (seg.local_at(t), lo, hi.max(lo))
        };
        let f = if clip.frame_time_s > 0.0 && local.is_finite() {
            (lo + local / clip.frame_time_s).clamp(from, to)
        } else {
            lo
        };
        let i = f.floor() as usize;
        let a = f - i as f64;
        *out = self.frame_channels(fig.clip, i, cache);
        if a > 1e-9 && i < last {
            let next = self.frame_channels(fig.clip, i + 1, cache);
            for (x, y) in out.iter_mut().zip(next.iter()) {
                *x += a * (y - *x);
            }
        }
    }

    /// The channels of one clip frame, measured once per cache.
    fn frame_channels(
        &self,
        clip: usize,
        frame: usize,
        cache: &mut Option<FrameCache>,
    ) -> Channels {
        let measure = || {
            let mut ch = [0.0; Channel::COUNT];
            features::measure(
                &self.graph.clips[clip].poses[frame],
                &self.robot.mapping.legs,
                self.mocap_legs,
                &mut ch,
            );
            for v in ch.iter_mut() {
                if !v.is_finite() {
                    *v = 0.0;
                }
            }
            ch
        };
        match cache {
            None => measure(),
            Some(c) => {
                let slot = c.start[clip] + frame;
                if !c.done[slot] {
                    c.slots[slot] = measure();
                    c.done[slot] = true;
                }
                c.slots[slot]
            }
        }
    }

    /// Extra knee flexion of the stance at `t`: deepest on each beat, none half-way between, faded
    /// out half a beat before the first and after the last beat.
    fn bounce(&self, t: f64) -> f64 {
        let (b, amp) = (&self.opts.beats, self.robot.mapping.legs.bounce_rad);
        if b.len() < 2 || amp == 0.0 {
            return 0.0;
        }
        let k = b.partition_point(|&x| x <= t);
        let phase = if k == 0 {
            ((b[0] - t) / (b[1] - b[0]).max(1e-6)).min(0.5)
        } else if k == b.len() {
            ((t - b[k - 1]) / (b[k - 1] - b[k - 2]).max(1e-6)).min(0.5)
        } else {
            (t - b[k - 1]) / (b[k] - b[k - 1]).max(1e-6)
        };
        amp * 0.5 * (1.0 + (std::f64::consts::TAU * phase).cos())
    }

    /// The robot's joint angles at song time `t`, in joint order, before limits: each joint's drive
    /// applied to [`Retargeter::channels_at`]. A joint without a drive holds its rest angle; an
    /// empty choreography gives the rest pose.
    pub fn pose_at(&self, t: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.robot.joints.len()];
        self.pose_into(t, &mut out);
        out
    }

    /// [`Retargeter::pose_at`] into a buffer of one value per joint.
    pub fn pose_into(&self, t: f64, out: &mut [f64]) {
        self.pose_cached(t, out, &mut None)
    }

    fn pose_cached(&self, t: f64, out: &mut [f64], cache: &mut Option<FrameCache>) {
        if self.choreo.segments.is_empty() {
            for (o, j) in out.iter_mut().zip(&self.robot.joints) {
                *o = j.rest_rad;
            }
            return;
        }
        let mut ch = [0.0; Channel::COUNT];
        self.channels_into(t, &mut ch, cache);
        for ((o, j), d) in out
            .iter_mut()
            .zip(&self.robot.joints)
            .zip(&self.robot.mapping.drives)
        {
            *o = if d.terms.is_empty() {
                j.rest_rad
            } else {
                d.angle(&ch)
            };
        }
    }
}

/// The least rise of the watched angles' mean speed on both sides of a minimum that is an accent,
/// rad/s: the simulator's threshold for the dance as performed (`sim/performance.py`).
pub const WATCHED_MIN_RISE_RAD_S: f32 = 0.05;

/// The joints of `robot` whose drives follow the dancer (arms, head, torso; the legs too when
/// `legs` — else the robot file's policy — is `mocap`), in joint order.
pub fn watched_joints(robot: &Robot, legs: Option<LegsMode>) -> Vec<usize> {
    let mocap = legs.unwrap_or(robot.mapping.legs.mode) == LegsMode::Mocap;
    robot
        .mapping
        .drives
        .iter()
        .enumerate()
        .filter(|(_, d)| {
            !d.terms.is_empty() && d.terms.iter().all(|t| mocap || !t.channel.is_leg())
        })
        .map(|(j, _)| j)
        .collect()
}

/// The angles a viewer watches of `robot` dancing a pose: each of [`watched_joints`]'s drives
/// applied to the pose's human angles and eased into the joint's limits, as the retargeting does
/// (speed limits and figure blends aside). Their mean speed's minima are the dance's accents as the
/// robot performs them (`mocap::moves::Watch`).
pub fn watched_angles(
    robot: &Robot,
    legs: Option<LegsMode>,
) -> impl Fn(&crate::mocap::BodyPose, &mut Vec<f32>) + Sync + '_ {
    let joints = watched_joints(robot, legs);
    let mocap = legs.unwrap_or(robot.mapping.legs.mode) == LegsMode::Mocap;
    move |pose, out| {
        let mut ch = [0.0; Channel::COUNT];
        features::measure(pose, &robot.mapping.legs, mocap, &mut ch);
        out.clear();
        for &j in &joints {
            let d = &robot.mapping.drives[j];
            let x = d.angle(&ch);
            let x = if x.is_finite() { x } else { 0.0 };
            let jt = &robot.joints[j];
            out.push(soft_clamp(x, jt.min_rad, jt.max_rad, robot.mapping.soft_margin_rad) as f32);
        }
    }
}

/// The angles of [`watched_joints`] (with `legs`, else the robot file's policy) over the whole
/// dance at `hz`, frame after frame: what [`trajectory_with`] sends those joints (eased into their
/// limits, strokes kept in shape within their speed limits), without the legs' plan or the other
/// joints, so a planner can afford it for several candidate plans. Returns the angles and how many
/// joints each frame holds.
pub fn watched_trajectory(
    robot: &Robot,
    graph: &MotionGraph,
    choreo: &Choreography,
    legs: Option<LegsMode>,
    hz: f64,
) -> (Vec<f64>, usize) {
    let hz = rate_or_robots(hz, robot);
    let watched = watched_joints(robot, legs);
    let w = watched.len();
    let count = frame_count(choreo, hz);
    // The legs' plan moves only the legs: the stance stands in for it.
    let mode = legs.unwrap_or(robot.mapping.legs.mode);
    let opts = RetargetOptions {
        legs: Some(if mode == LegsMode::Mocap {
            LegsMode::Mocap
        } else {
            LegsMode::Stance
        }),
        ..RetargetOptions::default()
    };
    let rt = Retargeter::new(robot, graph, choreo, &opts);
    let mut cache = Some(FrameCache::new(graph));
    let mut pose = vec![0.0; robot.joints.len()];
    let rest = robot.rest_pose();
    let margin = robot.mapping.soft_margin_rad;
    let mut out = vec![0.0; count * w];
    for k in 0..count {
        rt.pose_cached(k as f64 / hz, &mut pose, &mut cache);
        for (o, &j) in out[k * w..(k + 1) * w].iter_mut().zip(&watched) {
            let jt = &robot.joints[j];
            let x = if pose[j].is_finite() {
                pose[j]
            } else {
                rest[j]
            };
            *o = soft_clamp(x, jt.min_rad, jt.max_rad, margin);
        }
    }
    let mut column = vec![0.0; count];
    for (c, &j) in watched.iter().enumerate() {
        let step = robot.joints[j].max_speed_rad_s / hz * (1.0 - 1e-9);
        for (k, x) in column.iter_mut().enumerate() {
            *x = out[k * w + c];
        }
        keep_stroke_shapes(&mut column, step);
        for k in (0..count.saturating_sub(1)).rev() {
            column[k] = column[k]
                .max(column[k + 1] - step)
                .min(column[k + 1] + step);
        }
        for k in 1..count {
            column[k] = column[k]
                .max(column[k - 1] - step)
                .min(column[k - 1] + step);
        }
        for (k, x) in column.iter().enumerate() {
            out[k * w + c] = *x;
        }
    }
    (out, w)
}

/// `hz` where it is a rate (finite, above 0), else the robot's tick rate.
fn rate_or_robots(hz: f64, robot: &Robot) -> f64 {
    if hz.is_finite() && hz > 0.0 {
        hz
    } else {
        robot.tick_hz
    }
}

/// How many frames at `hz` cover `0..=duration_s` of the choreography (the last segment's end if
/// longer).
fn frame_count(choreo: &Choreography, hz: f64) -> usize {
    let end = choreo
        .segments
        .last()
        .map_or(0.0, |s| s.end_s)
        .max(choreo.duration_s);
    let end = if end.is_finite() { end.max(0.0) } else { 0.0 };
    (end * hz + 1e-9).floor() as usize + 1
}

/// The measured channels of every clip frame used so far, so a trajectory measures each frame once.
struct FrameCache {
    /// Index of each clip's first frame in `slots`.
    start: Vec<usize>,
    slots: Vec<Channels>,
    done: Vec<bool>,
}

impl FrameCache {
    fn new(graph: &MotionGraph) -> FrameCache {
        let mut start = Vec::with_capacity(graph.clips.len());
        let mut n = 0;
        for c in &graph.clips {
            start.push(n);
            n += c.poses.len();
        }
        FrameCache {
            start,
            slots: vec![[0.0; Channel::COUNT]; n],
            done: vec![false; n],
        }
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// An angle eased into `[lo, hi]`: unchanged inside `[lo + margin, hi - margin]`, saturating smoothly
/// (tanh) in the margin, never outside the limits.
pub fn soft_clamp(x: f64, lo: f64, hi: f64, margin: f64) -> f64 {
    let m = margin.min(0.25 * (hi - lo)).max(0.0);
    let (a, b) = (lo + m, hi - m);
    let y = if x > b && m > 0.0 {
        b + m * ((x - b) / m).tanh()
    } else if x < a && m > 0.0 {
        a - m * ((a - x) / m).tanh()
    } else {
        x
    };
    y.clamp(lo, hi)
}

/// Makes the swings of one joint's goal sequence small enough to follow at `step` radians per tick
/// without moving its turning points: every frame where the motion turns (and the first and last)
/// keeps its tick, and two neighbouring ones further apart than `step` per tick between them are
/// moved towards each other (the first and last frames stay; a turning point never passes its other
/// neighbour); the frames between are then kept inside what both can reach. Without this a speed
/// limit's backward pass cuts a fast out-and-back on its far side and the turn slides early. The
/// output stays within the input's range; the speed limit itself is left to [`limit_speed`].
pub fn keep_turning_points(g: &mut [f64], step: f64) {
    fit_swings(g, step, false);
}

/// [`keep_turning_points`] that keeps each stroke's shape in time as well. A stroke (the monotone
/// stretch between two turning points) too fast to follow is made smaller until a stroke of its
/// length eased in and out like a half sine (peak speed π/2 times the mean) fits the limit, or
/// until its own fastest tick does if it is gentler than that; and it is scaled onto the smaller
/// swing rather than clamped into it. So it still eases into every turning point on that turning
/// point's tick, and the passes of [`limit_speed`] only take the top off its fastest part. Fitting
/// the swing on average only and clamping (as [`keep_turning_points`] does) makes the limited
/// stroke a ramp at full speed that reaches the smaller swing early and waits there: the joint
/// stops (an accent) before the beat its turn was put on, and with a ramp on both sides of a turn
/// it turns round without slowing. The output stays within the input's range.
pub fn keep_stroke_shapes(g: &mut [f64], step: f64) {
    fit_swings(g, step, true);
}

/// [`keep_turning_points`] (`shape` false) or [`keep_stroke_shapes`] (true).
fn fit_swings(g: &mut [f64], step: f64, shape: bool) {
    let n = g.len();
    if n < 3 || !(step.is_finite() && step > 0.0) {
        return;
    }
    let mut ext = vec![0usize];
    let mut dir = 0.0f64;
    for k in 1..n {
        let d = g[k] - g[k - 1];
        if d.abs() <= 1e-12 {
            continue;
        }
        if dir != 0.0 && d.signum() != dir {
            ext.push(k - 1);
        }
        dir = d.signum();
    }
    if *ext.last().unwrap() != n - 1 {
        ext.push(n - 1);
    }
    if ext.len() < 3 {
        return; // monotone: the passes keep its ends
    }
    let mut y: Vec<f64> = ext.iter().map(|&i| g[i]).collect();
    let last = ext.len() - 1;
    // The swing each stretch may make is `step` times these ticks: all of its ticks (the swing
    // fits on average), or (shape) what a half-sine stroke of that length fits, at least its
    // swing over its fastest tick (a gentler stroke fits as it is).
    let ticks: Vec<f64> = ext
        .windows(2)
        .map(|w| {
            let all = (w[1] - w[0]) as f64;
            if !shape {
                return all;
            }
            let fastest = g[w[0]..=w[1]]
                .windows(2)
                .fold(0.0f64, |m, d| m.max((d[1] - d[0]).abs()));
            let own = if fastest > 1e-12 {
                (g[w[1]] - g[w[0]]).abs() / fastest
            } else {
                all
            };
            own.max(all / std::f64::consts::FRAC_PI_2).min(all)
        })
        .collect();
    for _ in 0..64 {
        let mut changed = false;
        for w in 0..last {
            let span = step * ticks[w];
            let d = y[w + 1] - y[w];
            let excess = d.abs() - span;
            if excess <= 1e-12 {
                continue;
            }
            let sg = d.signum();
            // How far each end may move towards the other without passing its other neighbour.
            let room = |i: usize, other: usize| -> f64 {
                if i == 0 || i == last {
                    0.0
                } else {
                    (y[i] - y[other]).abs()
                }
            };
            let (ra, rb) = (room(w, w.wrapping_sub(1)), room(w + 1, w + 2));
            let mut a = (excess / 2.0).min(ra);
            let b = (excess - a).min(rb);
            a = (excess - b).min(ra);
            if a + b <= 1e-12 {
                continue;
            }
            y[w] += sg * a;
            y[w + 1] -= sg * b;
            changed = true;
        }
        if !changed {
            break;
        }
    }
    for w in 0..last {
        let (a, b) = (ext[w], ext[w + 1]);
        let (ya, yb) = (y[w], y[w + 1]);
        let (oa, ob) = (g[a], g[b]);
        let moved = ya != oa || yb != ob;
        let scale = if shape && moved && (ob - oa).abs() > 1e-12 {
            Some((yb - ya) / (ob - oa))
        } else {
            None
        };
        for (k, v) in g.iter_mut().enumerate().take(b).skip(a + 1) {
            if let Some(c) = scale {
                // Within the two turning points, whatever the rounding.
                *v = (ya + (*v - oa) * c).clamp(ya.min(yb), ya.max(yb));
            }
            let (ka, kb) = ((k - a) as f64 * step, (b - k) as f64 * step);
            let lower = ya.min(yb).max((ya - ka).max(yb - kb));
            let upper = ya.max(yb).min((ya + ka).min(yb + kb));
            if lower <= upper {
                *v = v.clamp(lower, upper);
            }
        }
        g[a] = ya;
    }
    g[ext[last]] = y[last];
}

/// Limits one joint's goal sequence to `step` radians per tick, with look-ahead: the turning points
/// are kept on their ticks ([`keep_turning_points`]), a backward pass starts each move early enough
/// to arrive on time, then a forward pass holds the first frame's speed. Returns how many frames
/// differ from the input. The input must lie in `[lo, hi]`; so does the output.
pub fn limit_speed(goals: &mut [f64], step: f64) -> usize {
    let before: Vec<f64> = goals.to_vec();
    let s = step * (1.0 - 1e-9);
    keep_turning_points(goals, s);
    for k in (0..goals.len().saturating_sub(1)).rev() {
        let next = goals[k + 1];
        goals[k] = goals[k].max(next - s).min(next + s);
    }
    for k in 1..goals.len() {
        let prev = goals[k - 1];
        goals[k] = goals[k].max(prev - s).min(prev + s);
    }
    goals
        .iter()
        .zip(&before)
        .filter(|(a, b)| (*a - *b).abs() > 1e-9)
        .count()
}

/// How often the limits bit, per joint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct RetargetStats {
    /// Joint names, in joint order.
    pub joints: Vec<String>,
    /// Frames in the trajectory.
    pub frames: usize,
    /// Frames whose mapped angle was outside the joint's `[min_rad, max_rad]` (clamped), per joint.
    pub clamped: Vec<usize>,
    /// Frames the speed limit changed, per joint.
    pub speed_limited: Vec<usize>,
    /// What the legs did.
    #[serde(default)]
    pub legs: LegsReport,
}

/// What the legs did in a trajectory: their mode, and in `dance` mode the steps and weight shifts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct LegsReport {
    pub mode: String,
    /// Touchdowns of a foot that was in the air.
    pub steps: usize,
    /// Weight transfers onto a foot already down (the first of each run of steps).
    pub weight_shifts: usize,
    /// Plan samples where a leg target was out of reach and clamped.
    pub out_of_reach: usize,
    /// Each segment's leg mode: `dance`, `slowed`, `shrunk` or `stance` in the dance mode (the
    /// gate's verdict on its figure), else the robot's legs mode.
    #[serde(default)]
    pub segment_modes: Vec<String>,
    /// The gate file the leg modes came from (`none`: every figure dances).
    #[serde(default)]
    pub gate: String,
    /// Steps that put a foot down away from its home (taken from the capture's steps).
    #[serde(default)]
    pub footsteps: usize,
    /// The farthest a foot stands from its home over the dance, metres.
    #[serde(default)]
    pub farthest_from_home_m: f64,
    /// The clips whose dancer's feet the footsteps were read from.
    #[serde(default)]
    pub capture_clips: usize,
    /// The song's onset half-way between its beats against at them, as the dance legs took it
    /// (`DanceOptions::half_way_onset`; none: not measured, or not dancing).
    #[serde(default)]
    pub half_way_onset: Option<f64>,
}

impl std::fmt::Display for RetargetStats {
    /// One line per joint: `name  clamped x.x%  speed-limited y.y%`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let w = self.joints.iter().map(|n| n.len()).max().unwrap_or(0);
        for (j, name) in self.joints.iter().enumerate() {
            writeln!(
                f,
                "{name:w$}  clamped {:5.1}%  speed-limited {:5.1}%",
                100.0 * self.clamped_share(j),
                100.0 * self.speed_limited_share(j)
            )?;
        }
        Ok(())
    }
}

impl RetargetStats {
    /// Share of frames clamped on joint `j`, in [0, 1].
    pub fn clamped_share(&self, j: usize) -> f64 {
        self.clamped[j] as f64 / self.frames.max(1) as f64
    }
    /// Share of frames the speed limit changed on joint `j`, in [0, 1].
    pub fn speed_limited_share(&self, j: usize) -> f64 {
        self.speed_limited[j] as f64 / self.frames.max(1) as f64
    }
    /// The largest clamped share over all joints, and its joint.
    pub fn worst_clamped(&self) -> Option<(usize, f64)> {
        (0..self.joints.len())
            .map(|j| (j, self.clamped_share(j)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// Every tick's joint goals for a whole dance, within limits and speed limits.
///
/// Frame `k` is the goal for pose time `k / tick_hz` (seconds of song; the scheduler adds the
/// robot's latency to the music position before looking up). Frames are stored flat, one row of
/// `joints()` angles per tick, so a lookup is an index and a slice: no allocation, no search.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Trajectory {
    /// Robot name.
    pub robot: String,
    pub tick_hz: f64,
    /// Limits the trajectory was made under, per joint (radians, radians per second).
    pub names: Vec<String>,
    pub ids: Vec<u8>,
    pub min_rad: Vec<f64>,
    pub max_rad: Vec<f64>,
    pub max_speed_rad_s: Vec<f64>,
    /// The robot's rest pose: where the scheduler ramps in from and out to.
    pub rest: Vec<f64>,
    /// Not in the serialized header: [`Trajectory::to_bytes`] stores the angles as binary.
    #[serde(skip)]
    frames: Vec<f64>,
    pub stats: RetargetStats,
}

/// Why angles do not make a trajectory.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum TrajectoryError {
    #[error("trajectory: {frames} frames of {joints} joints need {want} angles, got {got}")]
    FrameSize {
        frames: usize,
        joints: usize,
        want: usize,
        got: usize,
    },
    #[error("trajectory: no frames")]
    NoFrames,
    #[error("trajectory: angle {index} (frame {frame}, joint {joint}) is {value}, expected a finite number")]
    NotFinite {
        index: usize,
        frame: usize,
        joint: usize,
        value: f64,
    },
    #[error("trajectory: tick_hz is {value}, expected a positive rate")]
    BadRate { value: f64 },
}

impl Trajectory {
    /// A trajectory of bare angles, frame `k` at song time `k / tick_hz`, `joints` angles per frame
    /// (a robot's joint order), not made by retargeting: no names beyond `joint N`, the limits the
    /// span of the angles, no speed limit recorded, the rest pose the first frame.
    pub fn from_angles(
        tick_hz: f64,
        joints: usize,
        angles: Vec<f64>,
    ) -> Result<Trajectory, TrajectoryError> {
        if !(tick_hz.is_finite() && tick_hz > 0.0) {
            return Err(TrajectoryError::BadRate { value: tick_hz });
        }
        if joints == 0 || angles.is_empty() {
            return Err(TrajectoryError::NoFrames);
        }
        if angles.len() % joints != 0 {
            let frames = angles.len() / joints + 1;
            return Err(TrajectoryError::FrameSize {
                frames,
                joints,
                want: frames * joints,
                got: angles.len(),
            });
        }
        if let Some((i, &v)) = angles.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(TrajectoryError::NotFinite {
                index: i,
                frame: i / joints,
                joint: i % joints,
                value: v,
            });
        }
        let column = |j: usize| angles.iter().skip(j).step_by(joints).copied();
        let names: Vec<String> = (0..joints).map(|j| format!("joint {j}")).collect();
        Ok(Trajectory {
            robot: String::new(),
            tick_hz,
            ids: (0..joints).map(|j| j as u8).collect(),
            min_rad: (0..joints)
                .map(|j| column(j).fold(f64::MAX, f64::min))
                .collect(),
            max_rad: (0..joints)
                .map(|j| column(j).fold(f64::MIN, f64::max))
                .collect(),
            max_speed_rad_s: vec![0.0; joints],
            rest: angles[..joints].to_vec(),
            stats: RetargetStats {
                joints: names.clone(),
                frames: angles.len() / joints,
                clamped: vec![0; joints],
                speed_limited: vec![0; joints],
                legs: LegsReport::default(),
            },
            names,
            frames: angles,
        })
    }

    /// Checks what [`Trajectory::from_angles`] checks, for a trajectory made otherwise.
    pub fn check(&self) -> Result<(), TrajectoryError> {
        if !(self.tick_hz.is_finite() && self.tick_hz > 0.0) {
            return Err(TrajectoryError::BadRate {
                value: self.tick_hz,
            });
        }
        let n = self.joints();
        if n == 0 || self.frames.is_empty() {
            return Err(TrajectoryError::NoFrames);
        }
        if self.frames.len() % n != 0 {
            let frames = self.frames.len() / n + 1;
            return Err(TrajectoryError::FrameSize {
                frames,
                joints: n,
                want: frames * n,
                got: self.frames.len(),
            });
        }
        match self.frames.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            Some((i, &v)) => Err(TrajectoryError::NotFinite {
                index: i,
                frame: i / n,
                joint: i % n,
                value: v,
            }),
            None => Ok(()),
        }
    }

    /// The pose at song time `t` into `out` (one angle per joint): exact at frame times, linear
    /// between them, clamped to the ends. No allocation (the scheduler's tick calls it).
    pub fn pose_at(&self, t: f64, out: &mut [f64]) {
        let len = self.len();
        if len == 0 {
            out.copy_from_slice(&self.rest[..out.len()]);
            return;
        }
        let x = (t * self.tick_hz).clamp(0.0, (len - 1) as f64);
        let i = (x.floor() as usize).min(len - 1);
        let a = x - i as f64;
        let j = (i + 1).min(len - 1);
        let (p, q) = (self.frame(i), self.frame(j));
        for (o, (&u, &v)) in out.iter_mut().zip(p.iter().zip(q)) {
            *o = if a == 0.0 { u } else { u + (v - u) * a };
        }
    }

    /// Number of joints per frame.
    pub fn joints(&self) -> usize {
        self.names.len()
    }
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len() / self.joints().max(1)
    }
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
    /// Song time of the last frame, seconds.
    pub fn duration_s(&self) -> f64 {
        self.len().saturating_sub(1) as f64 / self.tick_hz
    }
    /// Frame `k` (one angle per joint, radians). Panics if `k >= len()`.
    pub fn frame(&self, k: usize) -> &[f64] {
        let n = self.joints();
        &self.frames[k * n..(k + 1) * n]
    }
    /// The frame for pose time `t`: the last tick at or before `t`, the first frame before the start
    /// and the last after the end (the rest pose if the trajectory is empty). O(1).
    pub fn frame_at(&self, t: f64) -> &[f64] {
        if self.is_empty() {
            return &self.rest;
        }
        let k = (t * self.tick_hz + 1e-9).floor();
        let k = if k.is_nan() || k < 0.0 {
            0
        } else {
            (k as usize).min(self.len() - 1)
        };
        self.frame(k)
    }
    /// All frames one after the other, `joints()` angles each (the robot's joint order): the layout
    /// of [`Trajectory::from_angles`].
    pub fn angles(&self) -> &[f64] {
        &self.frames
    }
    /// [`Trajectory::angles`], by value.
    pub fn into_angles(self) -> Vec<f64> {
        self.frames
    }
    /// Iterates over the frames in order.
    pub fn frames(&self) -> impl Iterator<Item = &[f64]> {
        self.frames.chunks_exact(self.joints().max(1))
    }
}

/// The whole dance at `tick_hz` with default [`RetargetOptions`]: every tick's joint angles, eased
/// into the limits with the soft margin and speed-limited with look-ahead. Covers `0..=duration_s`
/// of the choreography (the last segment's end if longer).
pub fn trajectory(
    robot: &Robot,
    graph: &MotionGraph,
    choreo: &Choreography,
    tick_hz: f64,
) -> Trajectory {
    trajectory_with(robot, graph, choreo, &RetargetOptions::default(), tick_hz)
}

/// [`trajectory`] with options (beats for the bounce, blend length, legs override).
pub fn trajectory_with(
    robot: &Robot,
    graph: &MotionGraph,
    choreo: &Choreography,
    opts: &RetargetOptions,
    tick_hz: f64,
) -> Trajectory {
    let tick_hz = rate_or_robots(tick_hz, robot);
    let n = robot.joints.len();
    let count = frame_count(choreo, tick_hz);
    let rt = Retargeter::new(robot, graph, choreo, opts);
    let mut raw = vec![0.0; count * n];
    let mut cache = Some(FrameCache::new(graph));
    for (k, row) in raw.chunks_exact_mut(n.max(1)).enumerate().take(count) {
        rt.pose_cached(k as f64 / tick_hz, row, &mut cache);
    }
    let margin = robot.mapping.soft_margin_rad;
    let mut stats = RetargetStats {
        joints: robot.joints.iter().map(|j| j.name.clone()).collect(),
        frames: count,
        clamped: vec![0; n],
        speed_limited: vec![0; n],
        legs: LegsReport {
            mode: opts.legs.unwrap_or(robot.mapping.legs.mode).name().into(),
            steps: rt
                .leg_plan()
                .map_or(0, |p| p.touchdowns.iter().filter(|t| t.stepped).count()),
            weight_shifts: rt
                .leg_plan()
                .map_or(0, |p| p.touchdowns.iter().filter(|t| !t.stepped).count()),
            out_of_reach: rt.leg_plan().map_or(0, |p| p.clamped),
            segment_modes: (0..choreo.segments.len())
                .map(|k| match rt.leg_plan() {
                    Some(_) => opts.leg_modes.get(k).copied().unwrap_or_default().name(),
                    None => opts.legs.unwrap_or(robot.mapping.legs.mode).name(),
                })
                .map(String::from)
                .collect(),
            gate: if rt.leg_plan().is_some() {
                opts.gate.clone()
            } else {
                "none".into()
            },
            footsteps: rt.leg_plan().map_or(0, |p| {
                p.touchdowns
                    .iter()
                    .filter(|t| t.stepped && t.x_m.hypot(t.y_m) > 1e-4)
                    .count()
            }),
            farthest_from_home_m: rt.leg_plan().map_or(0.0, |p| {
                p.feet
                    .iter()
                    .flatten()
                    .fold(0.0f64, |a, f| a.max(f.x.hypot(f.y)))
            }),
            capture_clips: rt.capture_clips,
            half_way_onset: rt.leg_plan().and(opts.half_way_onset),
        },
    };
    // Limits, then speed, row by row over all joints at once (the joints are independent chains,
    // so the passes vectorise instead of waiting on one joint's previous frame).
    let (lo, hi): (Vec<f64>, Vec<f64>) =
        robot.joints.iter().map(|j| (j.min_rad, j.max_rad)).unzip();
    let rest = robot.rest_pose();
    for row in raw.chunks_exact_mut(n.max(1)) {
        for j in 0..n {
            let x = if row[j].is_finite() { row[j] } else { rest[j] };
            if x < lo[j] || x > hi[j] {
                stats.clamped[j] += 1;
            }
            row[j] = soft_clamp(x, lo[j], hi[j], margin);
        }
    }
    let step: Vec<f64> = robot
        .joints
        .iter()
        .map(|j| j.max_speed_rad_s / tick_hz * (1.0 - 1e-9))
        .collect();
    // Turning points stay on their ticks (one joint at a time), then the passes below. The
    // joints a viewer watches keep their strokes' shapes too (their accents are where the
    // dance put them); the others, the legs in stance or dance, only their turning points.
    let before = raw.clone();
    let mut column = vec![0.0; count];
    let watched = watched_joints(robot, opts.legs);
    for j in 0..n {
        for (k, c) in column.iter_mut().enumerate() {
            *c = raw[k * n + j];
        }
        if watched.contains(&j) {
            keep_stroke_shapes(&mut column, step[j]);
        } else {
            keep_turning_points(&mut column, step[j]);
        }
        for (k, c) in column.iter().enumerate() {
            raw[k * n + j] = *c;
        }
    }
    // The backward pass leaves every step within the limit, so the forward pass only guards against
    // rounding; a frame counts once however many steps moved it.
    let mut moved: Vec<bool> = raw
        .iter()
        .zip(&before)
        .map(|(a, b)| (a - b).abs() > 1e-9)
        .collect();
    for k in (0..count.saturating_sub(1)).rev() {
        let (head, tail) = raw.split_at_mut((k + 1) * n);
        let (row, next) = (&mut head[k * n..], &tail[..n]);
        let flags = &mut moved[k * n..(k + 1) * n];
        for j in 0..n {
            let v = row[j].max(next[j] - step[j]).min(next[j] + step[j]);
            flags[j] |= (v - row[j]).abs() > 1e-9;
            row[j] = v;
        }
    }
    for k in 1..count {
        let (head, tail) = raw.split_at_mut(k * n);
        let (prev, row) = (&head[(k - 1) * n..], &mut tail[..n]);
        let flags = &mut moved[k * n..(k + 1) * n];
        for j in 0..n {
            let v = row[j].max(prev[j] - step[j]).min(prev[j] + step[j]);
            flags[j] |= (v - row[j]).abs() > 1e-9;
            row[j] = v;
        }
    }
    for row in moved.chunks_exact(n.max(1)) {
        for (count, &m) in stats.speed_limited.iter_mut().zip(row) {
            *count += m as usize;
        }
    }
    Trajectory {
        robot: robot.name.clone(),
        tick_hz,
        names: stats.joints.clone(),
        ids: robot.joints.iter().map(|j| j.id).collect(),
        min_rad: robot.joints.iter().map(|j| j.min_rad).collect(),
        max_rad: robot.joints.iter().map(|j| j.max_rad).collect(),
        max_speed_rad_s: robot.joints.iter().map(|j| j.max_speed_rad_s).collect(),
        rest: robot.rest_pose(),
        frames: if n == 0 { Vec::new() } else { raw },
        stats,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watched_joints_of_the_humanoid_are_its_arms_and_head_unless_the_legs_follow_the_dancer()
    {
        let robot =
            crate::robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/humanoid.toml"))
                .unwrap();
        let names = |legs| {
            watched_joints(&robot, legs)
                .into_iter()
                .map(|j| robot.joints[j].name.clone())
                .collect::<Vec<_>>()
        };
        let upper = names(Some(LegsMode::Stance));
        assert!(upper.iter().any(|n| n == "r_el") && upper.iter().any(|n| n == "head_tilt"));
        assert!(
            upper
                .iter()
                .all(|n| !["hip", "knee", "ank"].iter().any(|w| n.contains(w))),
            "{upper:?}"
        );
        let all = names(Some(LegsMode::Mocap));
        assert!(all.iter().any(|n| n == "r_knee"), "{all:?}");
        // The angles are the drives' and keep to the limits.
        let f = watched_angles(&robot, None);
        let pose = crate::mocap::BodyPose {
            pos: [glam::Vec3::ZERO; crate::mocap::BodyPart::COUNT],
            rot: [glam::Quat::IDENTITY; crate::mocap::BodyPart::COUNT],
        };
        let mut out = Vec::new();
        f(&pose, &mut out);
        assert_eq!(out.len(), watched_joints(&robot, None).len());
        for (x, &j) in out.iter().zip(&watched_joints(&robot, None)) {
            let jt = &robot.joints[j];
            assert!(
                (jt.min_rad as f32..=jt.max_rad as f32).contains(x),
                "{}",
                jt.name
            );
        }
    }

    #[test]
    fn soft_clamp_is_identity_inside_and_never_leaves_the_limits() {
        assert_eq!(soft_clamp(0.3, -1.0, 1.0, 0.1), 0.3);
        assert!(soft_clamp(0.95, -1.0, 1.0, 0.1) < 0.95);
        assert!(soft_clamp(0.95, -1.0, 1.0, 0.1) > 0.9);
        assert!(soft_clamp(50.0, -1.0, 1.0, 0.1) <= 1.0);
        assert!(soft_clamp(-50.0, -1.0, 1.0, 0.1) >= -1.0);
        // monotonic
        let xs: Vec<f64> = (-300..300).map(|i| i as f64 * 0.01).collect();
        let ys: Vec<f64> = xs.iter().map(|&x| soft_clamp(x, -1.0, 1.0, 0.1)).collect();
        assert!(ys.windows(2).all(|w| w[1] >= w[0]));
    }

    #[test]
    fn a_turn_too_fast_to_follow_keeps_its_tick() {
        // A hump of 2 rad peaking at frame 15, at up to 0.63 rad per frame: at most 0.3 per frame.
        let g: Vec<f64> = (0..40)
            .map(|k| match k {
                10..=20 => 2.0 * (std::f64::consts::PI * (k - 10) as f64 / 10.0).sin(),
                _ => 0.0,
            })
            .collect();
        let argmax = |v: &[f64]| {
            (0..v.len())
                .max_by(|&a, &b| v[a].total_cmp(&v[b]).then(b.cmp(&a)))
                .unwrap()
        };
        let mut ours = g.clone();
        limit_speed(&mut ours, 0.3);
        assert_eq!(argmax(&ours), 15, "{ours:?}");
        assert!(ours[15] > 1.0 && ours[15] <= 2.0, "{ours:?}");
        assert!(ours.windows(2).all(|w| (w[1] - w[0]).abs() <= 0.3));
        assert!(ours.iter().all(|&v| (0.0..=2.0).contains(&v)));
        // The passes alone cut the hump on its far side and slide the turn early.
        let mut passes = g.clone();
        for k in (0..passes.len() - 1).rev() {
            passes[k] = passes[k].max(passes[k + 1] - 0.3).min(passes[k + 1] + 0.3);
        }
        assert!(argmax(&passes) < 15, "{passes:?}");
    }

    /// A joint's strokes as a viewer sees them: each tick, is it moving (more than a hundredth of
    /// the step) or still?
    fn still(g: &[f64], step: f64) -> Vec<bool> {
        g.windows(2)
            .map(|w| (w[1] - w[0]).abs() < 0.01 * step)
            .collect()
    }

    #[test]
    fn strokes_too_fast_to_follow_still_ease_into_their_turns_on_their_ticks() {
        // From 1 rad out to 2 on tick 10, then between 0 and 2 every 10 ticks (turning on ticks
        // 10, 20, ..., 70, the end on 80), each stroke a thrust that eases into its turn (a
        // quadratic ease-out, twice its mean speed at the start: 0.4 rad per tick), against a
        // limit of 0.15 rad per tick.
        let ease = |x: f64| 1.0 - (1.0 - x).powi(2);
        let g: Vec<f64> = (0..=80usize)
            .map(|k| {
                if k <= 10 {
                    return 1.0 + ease(k as f64 / 10.0);
                }
                let (p, r) = ((k - 10) / 10, ((k - 10) % 10) as f64 / 10.0);
                match (k, p % 2) {
                    (80, _) => 0.0,
                    (_, 0) => 2.0 - 2.0 * ease(r),
                    _ => 2.0 * ease(r),
                }
            })
            .collect();
        let step = 0.15;
        let turns = |v: &[f64]| -> Vec<usize> {
            (1..v.len() - 1)
                .filter(|&k| (v[k] - v[k - 1]) * (v[k + 1] - v[k]) < 0.0)
                .collect()
        };
        assert_eq!(turns(&g), (1..=7).map(|i| 10 * i).collect::<Vec<_>>());
        let mut ours = g.clone();
        keep_stroke_shapes(&mut ours, step);
        limit_speed(&mut ours, step);
        assert!(
            ours.windows(2).all(|w| (w[1] - w[0]).abs() <= step),
            "{ours:?}"
        );
        assert!(ours.iter().all(|&v| (0.0..=2.0).contains(&v)), "{ours:?}");
        // Every turn on its tick, and moving on every tick: it eases into each turn instead of
        // getting there early and waiting.
        assert_eq!(turns(&ours), turns(&g), "{ours:?}");
        assert!(still(&ours, step).iter().all(|&x| !x), "{ours:?}");
        // A smaller swing, but a swing: more than a quarter of it.
        assert!(ours[30] - ours[40] > 0.5, "{ours:?}");
        // Fitted on average and clamped into the smaller swing, the joint waits before turns,
        // and some turns slide off their ticks.
        let mut clamped = g.clone();
        limit_speed(&mut clamped, step);
        assert!(still(&clamped, step).iter().any(|&x| x), "{clamped:?}");
        assert_ne!(turns(&clamped), turns(&g), "{clamped:?}");
    }

    #[test]
    fn strokes_that_can_be_followed_keep_their_shape_exactly() {
        let mut g: Vec<f64> = (0..100).map(|k| (k as f64 * 0.1).sin()).collect();
        let before = g.clone();
        keep_stroke_shapes(&mut g, 0.2);
        assert_eq!(g, before);
    }

    #[test]
    fn turning_points_that_can_be_followed_are_left_alone() {
        let mut g: Vec<f64> = (0..100).map(|k| (k as f64 * 0.1).sin()).collect();
        let before = g.clone();
        assert_eq!(limit_speed(&mut g, 0.2), 0);
        assert_eq!(g, before);
    }

    #[test]
    fn speed_limit_arrives_on_time_instead_of_lagging() {
        // A step from 0 to 1 at frame 10, at most 0.3 per frame.
        let mut g: Vec<f64> = (0..20).map(|k| if k >= 10 { 1.0 } else { 0.0 }).collect();
        let changed = limit_speed(&mut g, 0.3);
        assert!((g[10] - 1.0).abs() < 1e-6, "arrives at the step: {g:?}");
        assert!(g[6] < 1e-6 && g[7] > 0.05, "leaves early: {g:?}");
        assert!(g.windows(2).all(|w| (w[1] - w[0]).abs() <= 0.3));
        assert_eq!(changed, 3);
    }
}
