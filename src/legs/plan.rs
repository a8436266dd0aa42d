//! The legs' dance for a whole song, planned offline: weight shifts and steps on the beat, the feet
//! put down where the dancer's stand ([`super::steps`]) or in place, a ZMP reference that moves
//! between the feet, the CoM path that realizes it (preview control), and the leg angles that carry
//! the waist along that path with the feet where they should be.
//!
//! Timing. Weight transfers fall on the song's beats at least [`DanceOptions::min_step_s`] apart
//! (every beat of a slow song, every other of a fast one), and each foot lifts in every
//! [`LIFT_WINDOW_BEATS`] of them. Beats slow enough to be every other beat of a fast song (a
//! tracker may take its pulse at half tempo) count the half-way points as the song's beats too
//! unless the music has no pulse there: the beat track's onset half-way between its beats is under
//! half that at them ([`DanceOptions::half_way_onset`], [`HALF_WAY_PULSE`]). Then a step is 3 of
//! the song's beats long, and touches down on a beat or half-way between two; a slow song whose
//! "and"s are soft steps on its beats. Where nothing measured the onset half-way (a beat file
//! without its song) every slow enough beat is taken as every other beat of a fast song
//! ([`song_beats`]). Between two transfers `T_k` and `T_{k+1}`, the first
//! [`DanceOptions::double_support`] share is double support, the ZMP ramping from the last support foot
//! to the new one; the rest is single support on it while the other foot swings up and comes down on
//! `T_{k+1}`, the next beat. Dancing, the foot leaves the floor before the ramp ends, once the ZMP
//! is [`LIFT_MARGIN_M`] inside the support sole: a foot left on the floor with no weight on it was
//! dragged along it. Beats farther apart than [`DanceOptions::max_step_s`] (a pause in the
//! music) end a run of steps: the weight goes back to both feet and the robot stands until the beats
//! start again.
//!
//! Geometry. The waist stays level at the stance height (knees bent by the stance's knee bend, less
//! where feet placed apart would stretch a knee straighter than [`KNEE_MIN_RAD`]). Each foot stands
//! at its place (an offset from under its hip, [`DanceOptions::footsteps`]); a swing foot rises and
//! comes down with no vertical speed and reaches its new place by [`SWING_PLACED`] of the swing,
//! landing with none across. The ZMP's transfers between the feet are smoothstep ramps
//! (minimum-jerk ones, faster in their middle, tipped the project's model over under the soft and
//! stiff sets); in single support it stays where it would be with the feet at home as far as the support foot's sole
//! allows ([`ZMP_MARGIN_M`] inside its edges): the feet's places change the body's path only where
//! a foot moved out from under it.
//!
//! Compliance. Position-controlled servos give under load: in single support the stance leg's hip
//! and ankle roll sag, the pelvis dropping on the swing side, so the body tips toward the swing foot
//! and lands it hard. The plan adds those sags back to the stance leg while it alone carries the body
//! ([`DanceOptions::support_hip_roll_rad`], [`DanceOptions::support_ankle_roll_rad`]), as the
//! "pelvis offset" of the DARwIn-OP and OP3 walking engines does; and the torso leans forward at the
//! hips ([`DanceOptions::lean_rad`], their "hip pitch offset") to bring the centre of mass over the
//! middle of the feet.
//!
//! Modes. Each stretch of the song has a [`LegMode`] ([`ModeSpan`]; the physics gate of
//! [`super::gate`] picks one per figure): `dance` as above; `slowed`, weight transfers at least
//! [`SLOW_FACTOR`] times farther apart, the extra time spent in double support (the swing lasts no
//! longer than a dance step's); `shrunk`, slowed with the swing foot's height and the sway scaled by
//! [`SHRINK_HEIGHT`] and [`SHRINK_SWAY`]; `stance`, both feet planted. A run of steps ends before a
//! stance stretch begins, its weight back on both feet by then, and the next run starts after it;
//! between the other modes the ZMP's ramps carry the change of amplitude.

use super::ik::{leg_channels, LegGeometry};
use super::steps::{CaptureFoot, Place, StepLimits};
use super::zmp::Preview;
use glam::DVec3;

/// Knobs of the legs' dance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DanceOptions {
    /// Highest point of a swing foot above the floor, metres.
    pub step_height_m: f64,
    /// Share of each step that is double support (the weight transfer), 0.2..0.8.
    pub double_support: f64,
    /// Shortest time between two weight transfers, seconds (faster beats are taken every other).
    pub min_step_s: f64,
    /// Longest time between two beats of one run of steps, seconds (a longer gap is a pause).
    pub max_step_s: f64,
    /// Sideways ZMP of a single support, from the feet's midline, as a share of half the hip width.
    pub zmp_share: f64,
    /// Share of the body's mass that moves with the waist when the feet stay (the waist is moved by the
    /// CoM displacement divided by this).
    pub waist_share: f64,
    /// Height of the CoM above the floor in the stance, metres (the cart-table's `z_c`).
    pub com_height_m: f64,
    /// Nothing moves before this song time, seconds (the ramp from the rest pose).
    pub start_s: f64,
    /// Hip roll added to the stance leg in single support (abduction), radians: what its servo
    /// gives under the body's weight (the pelvis drops on the swing side).
    pub support_hip_roll_rad: f64,
    /// Ankle roll added to the stance leg in single support, radians, for the same sag at the ankle.
    pub support_ankle_roll_rad: f64,
    /// Forward lean of the torso at the hips, radians (added to both hip pitches: the legs stay).
    pub lean_rad: f64,
    /// How the feet take the capture's steps (None: they step in place).
    pub footsteps: Option<StepLimits>,
    /// The song's onset half-way between its beats against at them
    /// ([`crate::beats::BeatTrack::half_way_onset`]): below [`HALF_WAY_PULSE`] the beats are the
    /// song's, however slow; from it up, or None (not measured), beats slow enough to be every
    /// other beat of a fast song are taken to be ([`song_beats`]).
    pub half_way_onset: Option<f64>,
}

impl Default for DanceOptions {
    fn default() -> Self {
        DanceOptions {
            step_height_m: 0.04,
            double_support: 0.35,
            min_step_s: 0.8,
            max_step_s: 1.3,
            zmp_share: 0.9,
            waist_share: 0.9,
            com_height_m: 0.245,
            start_s: 1.0,
            support_hip_roll_rad: 0.0,
            support_ankle_roll_rad: 0.0,
            lean_rad: 0.0,
            footsteps: None,
            half_way_onset: None,
        }
    }
}

impl DanceOptions {
    /// The dance options a robot file's legs ask for (the rest as [`Default`]).
    pub fn for_robot(legs: &crate::robot::Legs) -> DanceOptions {
        DanceOptions {
            step_height_m: legs.step_height_m,
            zmp_share: legs.sway,
            waist_share: legs.waist_share,
            double_support: legs.double_support,
            min_step_s: legs.min_step_s,
            support_hip_roll_rad: legs.support_hip_roll_rad,
            support_ankle_roll_rad: legs.support_ankle_roll_rad,
            lean_rad: legs.lean_rad,
            footsteps: (legs.step_scale > 0.0).then(|| StepLimits {
                leg_m: legs.geometry.hip_drop_m + legs.geometry.leg_length(),
                scale: legs.step_scale,
                ..Default::default()
            }),
            ..Default::default()
        }
    }
}

/// What the legs do over a stretch of the song, from the most to the least demanding.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum LegMode {
    /// Steps and weight transfers on the beats.
    #[default]
    Dance,
    /// Transfers [`SLOW_FACTOR`] times farther apart, the extra time in double support.
    Slowed,
    /// Slowed, with lower steps and less sway ([`SHRINK_HEIGHT`], [`SHRINK_SWAY`]).
    Shrunk,
    /// Both feet planted, the weight on both.
    Stance,
}

impl LegMode {
    /// Every mode, in the order the gate falls back through them.
    pub const ALL: [LegMode; 4] = [
        LegMode::Dance,
        LegMode::Slowed,
        LegMode::Shrunk,
        LegMode::Stance,
    ];

    pub fn name(self) -> &'static str {
        match self {
            LegMode::Dance => "dance",
            LegMode::Slowed => "slowed",
            LegMode::Shrunk => "shrunk",
            LegMode::Stance => "stance",
        }
    }

    /// The mode of this name.
    pub fn parse(s: &str) -> Option<LegMode> {
        LegMode::ALL.into_iter().find(|m| m.name() == s)
    }

    /// The next mode to fall back to (stance falls back to itself).
    pub fn fallback(self) -> LegMode {
        match self {
            LegMode::Dance => LegMode::Slowed,
            LegMode::Slowed => LegMode::Shrunk,
            LegMode::Shrunk | LegMode::Stance => LegMode::Stance,
        }
    }

    /// How many times farther apart than [`DanceOptions::min_step_s`] its transfers are.
    fn slow(self) -> f64 {
        match self {
            LegMode::Dance => 1.0,
            _ => SLOW_FACTOR,
        }
    }

    /// Its step height and sway, as shares of the dance's.
    fn scale(self) -> (f64, f64) {
        match self {
            LegMode::Shrunk => (SHRINK_HEIGHT, SHRINK_SWAY),
            _ => (1.0, 1.0),
        }
    }
}

/// Slowed and shrunk steps: transfers this many times farther apart than a dance's.
pub const SLOW_FACTOR: f64 = 2.0;
/// Shrunk steps: the swing foot's height, as a share of a dance step's.
pub const SHRINK_HEIGHT: f64 = 0.5;
/// Shrunk steps: the sideways ZMP of a single support, as a share of a dance step's.
pub const SHRINK_SWAY: f64 = 0.7;

/// The legs' mode from `start_s` to `end_s` of song time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeSpan {
    pub start_s: f64,
    pub end_s: f64,
    pub mode: LegMode,
}

/// The mode at song time `t` (dance outside every span; the first span holding `t` wins).
fn mode_at(spans: &[ModeSpan], t: f64) -> LegMode {
    spans
        .iter()
        .find(|s| s.start_s <= t && t < s.end_s)
        .map_or(LegMode::Dance, |s| s.mode)
}

/// The start of the first stance span that ends after `t` (infinity: none).
fn next_stance(spans: &[ModeSpan], t: f64) -> f64 {
    spans
        .iter()
        .filter(|s| s.mode == LegMode::Stance && s.end_s > t)
        .map(|s| s.start_s)
        .fold(f64::INFINITY, f64::min)
}

/// A side of the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Foot {
    Left,
    Right,
}

impl Foot {
    fn other(self) -> Foot {
        match self {
            Foot::Left => Foot::Right,
            Foot::Right => Foot::Left,
        }
    }
    /// +1 on the left, -1 on the right.
    pub fn sign(self) -> f64 {
        match self {
            Foot::Left => 1.0,
            Foot::Right => -1.0,
        }
    }
    /// Its column in per-foot pairs (left, right).
    pub fn col(self) -> usize {
        match self {
            Foot::Left => 0,
            Foot::Right => 1,
        }
    }
}

/// A foot coming down (or, for the first of a run, the weight going onto it) at a song time.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Touchdown {
    pub t: f64,
    pub foot: Foot,
    /// Whether the foot was in the air before (false: a weight shift onto a foot already down).
    pub stepped: bool,
    /// Where the foot stands: metres forward and to the left of its home (under its hip at the
    /// start), and its turn, radians counter-clockwise.
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

/// The legs of a whole song, one sample every `dt` from time 0.
#[derive(Clone, Debug)]
pub struct LegPlan {
    pub dt: f64,
    /// Per sample, the leg channels of the left then the right leg: hip yaw, hip roll, hip pitch,
    /// knee, ankle pitch, ankle roll (the robot's mirror-symmetric channel convention).
    pub channels: Vec<[f64; 12]>,
    /// Per sample: ZMP reference, CoM of the cart-table model and its ZMP, sideways, metres.
    pub zmp_ref: Vec<f64>,
    pub com: Vec<f64>,
    pub zmp: Vec<f64>,
    /// Per sample: ZMP reference and CoM forward, metres.
    pub zmp_ref_x: Vec<f64>,
    pub com_x: Vec<f64>,
    /// Per sample: each foot's place (left, right), its offset from home.
    pub feet: Vec<[Place; 2]>,
    /// Per sample: the height of each foot's sole above the floor (left, right), metres.
    pub lift: Vec<[f64; 2]>,
    pub touchdowns: Vec<Touchdown>,
    /// Samples where a leg target was out of reach (clamped).
    pub clamped: usize,
}

/// The weight-transfer times: beats at least `min_step_s` (times the mode's slowing) apart,
/// grouped into runs of steps. A stance span is a pause: the run before it ends on a beat whose
/// transfer back to both feet is over when the span begins.
///
/// The transfers fall on the song's beats ([`song_beats`]): where the beats are every other beat
/// of a fast song (as `o.half_way_onset` says), the half-way points too. Stepping every other
/// beat there, each foot would lift every 8 beats of the song, the whole of
/// [`LIFT_WINDOW_BEATS`], and a lift a few hundredths of a second late would leave a window
/// without one; on the song's beats a transfer at least `min_step_s` after the last is at most 3
/// of them later, so each foot lifts every 6. In `dance`,
/// two transfers after which the same foot swings (every other one) are also never more than
/// `LIFT_WINDOW_BEATS - 1` of the song's beats apart: a transfer comes early, less than
/// `min_step_s` after the last, where waiting would leave a foot down longer.
fn runs(beats: &[f64], o: &DanceOptions, end_s: f64, spans: &[ModeSpan]) -> Vec<Vec<f64>> {
    let ds = o.double_support.clamp(0.2, 0.8);
    let mut out: Vec<Vec<f64>> = Vec::new();
    let (mut last, mut prev) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut broken = false;
    // The song's beats counted from the start, and the count at the run's last two transfers.
    let mut count = 0usize;
    let mut at = [None::<usize>; 2];
    let song = song_beats(beats, o.max_step_s, o.half_way_onset);
    for &b in &song {
        if b < o.start_s || b > end_s - o.min_step_s {
            continue;
        }
        count += 1;
        let mode = mode_at(spans, b);
        // A pause in the beats themselves ends a run of steps.
        let pause = b - prev > o.max_step_s || broken;
        prev = b;
        if mode == LegMode::Stance {
            broken = true;
            continue;
        }
        // Whether waiting past this beat would leave the foot that swings next down too long.
        let due =
            mode == LegMode::Dance && at[0].is_some_and(|a| count - a >= LIFT_WINDOW_BEATS - 1);
        if !pause && !due && b - last < o.min_step_s * mode.slow() * 0.95 {
            continue;
        }
        // This transfer, were it the run's last, must be back on both feet before a stance.
        let ramp = if pause {
            0.0
        } else {
            transfer_share(ds, b - last, mode, o) * (b - last)
        };
        if b + ramp > next_stance(spans, b) {
            broken = true;
            continue;
        }
        broken = false;
        if pause || out.is_empty() {
            out.push(Vec::new());
            at = [None; 2];
        }
        out.last_mut().unwrap().push(b);
        last = b;
        at = [at[1], Some(count)];
    }
    out.retain(|r| r.len() >= 2);
    out
}

/// Each foot lifts at least once in every this many consecutive beats of the song.
pub const LIFT_WINDOW_BEATS: usize = 8;

/// The fastest song tempo the legs allow for, beats per minute: beats slower than half of it may
/// be every other beat of the song (a beat tracker takes a fast song's pulse at half tempo).
pub const FASTEST_SONG_BPM: f64 = 180.0;

/// The beat track's onset half-way between its beats against at them
/// ([`crate::beats::BeatTrack::half_way_onset`]) below which the half-way points are no beats:
/// less than half the onset of a beat is no pulse to step on. It does not tell every slow song
/// from a fast one tracked at half tempo: of the beat benchmark's tuning songs tracked at 78–92
/// BPM, the fast ones at half tempo measured 0.63–0.93 and the slow ones 0.09–1.04 (the rock,
/// funk and metal ones with their eighths as loud as their beats 0.66–1.04), so the bar sits under
/// every fast one and catches the slow songs whose "and"s are soft (0.09–0.45 there).
pub const HALF_WAY_PULSE: f64 = 0.5;

/// The song's beats: the finite `beats`, in order, and between two that are less than `pause_s`
/// apart and slower than half [`FASTEST_SONG_BPM`], the half-way point where they are every other
/// beat of the song: where `half_way_onset` is at least [`HALF_WAY_PULSE`], or where it was not
/// measured (None: such beats may be every other beat of a fast song, and are taken to be). Two
/// beats [`GAP_RATIO`] times the median interval apart or more are a beat the tracker left out
/// whatever `half_way_onset` says (it measures the beats' own half-way points): they get theirs.
pub fn song_beats(beats: &[f64], pause_s: f64, half_way_onset: Option<f64>) -> Vec<f64> {
    let halves = half_way_onset.is_none_or(|r| r >= HALF_WAY_PULSE);
    let times: Vec<f64> = beats.iter().copied().filter(|b| b.is_finite()).collect();
    let mut gaps: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&p| p <= pause_s)
        .collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps.get(gaps.len() / 2).copied().unwrap_or(f64::INFINITY);
    let mut out = Vec::with_capacity(2 * times.len());
    let mut before = f64::NEG_INFINITY;
    for b in times {
        let p = b - before;
        let slow = p <= pause_s && p * FASTEST_SONG_BPM >= 2.0 * 60.0 * 0.99;
        if slow && (halves || p >= GAP_RATIO * median) {
            out.push(before + 0.5 * p);
        }
        out.push(b);
        before = b;
    }
    out
}

/// Two beats at least this many times the median interval apart have a beat left out between them.
pub const GAP_RATIO: f64 = 1.5;

/// The share of a step of `p` seconds taken by its weight transfer: the double support's, or in the
/// slowed modes as much more as keeps the swing no longer than a dance step's at 1.5 times the
/// shortest step.
fn transfer_share(ds: f64, p: f64, mode: LegMode, o: &DanceOptions) -> f64 {
    match mode {
        LegMode::Dance | LegMode::Stance => ds,
        _ => {
            let swing = (1.0 - ds) * 1.5 * o.min_step_s;
            ds.max(1.0 - swing / p.max(1e-9)).min(0.9)
        }
    }
}

/// Per sample and foot, how much that foot alone carries the body: 1 while the other foot swings,
/// ramped over [`SUPPORT_RAMP_S`] either side of its lift-off and touchdown, else 0.
fn support_weights(lift: &[[f64; 2]], dt: f64) -> Vec<[f64; 2]> {
    let n = lift.len();
    let ramp = (SUPPORT_RAMP_S / dt).round().max(1.0) as usize;
    let mut out = vec![[0.0; 2]; n];
    for (swing, stance) in [(0, 1), (1, 0)] {
        let mut k = 0;
        while k < n {
            if lift[k][swing] <= 0.0 {
                k += 1;
                continue;
            }
            let a = k;
            while k < n && lift[k][swing] > 0.0 {
                k += 1;
            }
            let b = k; // the swing is [a, b)
            let lo = a.saturating_sub(ramp);
            let hi = (b + ramp).min(n);
            for (j, w) in out.iter_mut().enumerate().take(hi).skip(lo) {
                let up = (j as f64 - lo as f64) / (2 * ramp) as f64;
                let down = (hi as f64 - j as f64) / (2 * ramp) as f64;
                w[stance] = f64::max(w[stance], smooth(up.min(down)));
            }
        }
    }
    out
}

/// Half the time over which the stance leg takes the body's whole weight, seconds.
const SUPPORT_RAMP_S: f64 = 0.05;

/// How long the torso takes to lean forward before the first weight transfer, seconds.
const LEAN_RAMP_S: f64 = 0.5;

fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Minimum jerk from 0 to 1 (zero speed and acceleration at both ends).
fn smoother(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (6.0 * x - 15.0))
}

/// A swing foot's height over its swing `s` in 0..1, as a share of the step height: a raised
/// cosine, leaving and meeting the floor with no vertical speed. (Held high longer, up by 0.3 and
/// down from 0.55 of the swing with minimum jerk, the stance foot slid twice as far in the
/// simulator; a minimum-jerk bump 64 s³(1-s)³ slid a third farther.)
pub fn swing_height(s: f64) -> f64 {
    0.5 * (1.0 - (std::f64::consts::TAU * s.clamp(0.0, 1.0)).cos())
}

/// A swing foot's progress toward its new place over its swing `s` in 0..1 (done at
/// [`SWING_PLACED`], before it comes down: it lands with no horizontal speed).
pub fn swing_progress(s: f64) -> f64 {
    smoother(s / SWING_PLACED)
}

/// Least distance from the ZMP reference to the front or back edge of the support foot, metres.
pub const ZMP_MARGIN_M: f64 = 0.015;

/// A dancing swing foot leaves the floor once the ZMP reference is this far inside the support
/// sole's inner edge, metres (before the transfer's ramp ends).
pub const LIFT_MARGIN_M: f64 = 0.02;

/// Straightest knee of a standing leg, radians: a waist that would stretch a leg further (feet
/// placed apart while the waist sways) comes down instead.
const KNEE_MIN_RAD: f64 = 0.3;

/// Share of a swing by which the foot is over its new place.
const SWING_PLACED: f64 = 0.7;

/// Per sample, each foot's place, from its moves (lift-off sample, touchdown sample, from, to).
fn foot_places(moves: &[Vec<(usize, usize, Place, Place)>; 2], n: usize) -> Vec<[Place; 2]> {
    let mut out = vec![[Place::default(); 2]; n];
    for (col, list) in moves.iter().enumerate() {
        let mut at = Place::default();
        let mut it = list.iter().peekable();
        let mut k = 0;
        while k < n {
            match it.peek() {
                Some(&&(a, b, from, to)) if k >= a => {
                    let b = b.min(n);
                    for (j, row) in out.iter_mut().enumerate().take(b).skip(k) {
                        let u = swing_progress((j - a) as f64 / (b - a).max(1) as f64);
                        row[col] = Place {
                            x: from.x + (to.x - from.x) * u,
                            y: from.y + (to.y - from.y) * u,
                            yaw: from.yaw + (to.yaw - from.yaw) * u,
                        };
                    }
                    at = to;
                    k = b.max(k);
                    it.next();
                }
                _ => {
                    out[k][col] = at;
                    k += 1;
                }
            }
        }
    }
    out
}

impl LegPlan {
    /// The plan for a song of `end_s` seconds with these beats, sampled at `dt`, for a robot with
    /// this leg geometry standing with its knees bent by `knee_bend` radians; each stretch of the
    /// song in the mode `spans` give it (dance where none does). With [`DanceOptions::footsteps`],
    /// a foot coming down at song time `t` after lifting at `lift` goes where `dancer(foot, t,
    /// lift)` says the dancer's stands (home if nowhere), else the feet step in place.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        g: &LegGeometry,
        knee_bend: f64,
        beats: &[f64],
        end_s: f64,
        dt: f64,
        o: &DanceOptions,
        spans: &[ModeSpan],
        dancer: &dyn Fn(Foot, f64, f64) -> Option<CaptureFoot>,
    ) -> LegPlan {
        let n = ((end_s.max(0.0) / dt).ceil() as usize + 1).min(10_000_000);
        let ds = o.double_support.clamp(0.2, 0.8);
        let hw = g.hip_half_width_m;
        let mut zmp_ref = vec![0.0; n];
        let mut zmp_ref_x = vec![0.0; n];
        let mut lift = vec![[0.0; 2]; n];
        let mut touchdowns = Vec::new();
        // Each foot's moves: (lift-off sample, touchdown sample, from, to).
        let mut moves: [Vec<(usize, usize, Place, Place)>; 2] = [Vec::new(), Vec::new()];
        let idx = |t: f64| ((t / dt).round().max(0.0) as usize).min(n.saturating_sub(1));
        let mut first = Foot::Left;
        let mut place = [Place::default(); 2];
        for run in runs(beats, o, end_s, spans) {
            let m = run.len();
            let mut prev = [0.0, 0.0];
            for k in 0..m {
                let t0 = run[k];
                let p = if k + 1 < m {
                    run[k + 1] - t0
                } else {
                    run[k] - run[k - 1]
                };
                let mode = mode_at(spans, t0);
                let (height, sway) = mode.scale();
                let support = if k % 2 == 0 { first } else { first.other() };
                let last = k + 1 == m;
                // The ZMP goes over the support foot (inward of its centre by what the sway
                // leaves; front to back as near the start's as the sole allows), or for the last
                // transfer of a run back between the feet.
                let to = if last {
                    [
                        0.5 * (place[0].x + place[1].x),
                        0.5 * (place[0].y + place[1].y),
                    ]
                } else {
                    // Where it would be with the feet at home, moved only as far as the foot's
                    // move takes the sole's inner part (ZMP_MARGIN_M inside its edges) past it.
                    let f = place[support.col()];
                    let home = support.sign() * (hw + g.sole_out_m);
                    let reach = (g.sole_half_length_m - ZMP_MARGIN_M).max(0.0);
                    let side = (g.sole_half_width_m - ZMP_MARGIN_M).max(0.0);
                    let y = support.sign() * o.zmp_share * hw * sway;
                    let on = |c: f64| y.clamp(c - side, c + side);
                    [
                        0.0f64.clamp(f.x - reach, f.x + reach),
                        y + on(home + f.y) - on(home),
                    ]
                };
                let here = place[support.col()];
                touchdowns.push(Touchdown {
                    t: t0,
                    foot: support,
                    stepped: k > 0,
                    x_m: here.x,
                    y_m: here.y,
                    yaw_rad: here.yaw,
                });
                // The transfer ramp, then (but for the last) single support to the next transfer.
                let share = transfer_share(ds, p, mode, o);
                let (a, b) = (idx(t0), idx(t0 + share * p));
                for j in a..=b.max(a) {
                    let s = if b > a {
                        (j - a) as f64 / (b - a) as f64
                    } else {
                        1.0
                    };
                    let u = smooth(s);
                    zmp_ref_x[j] = prev[0] + (to[0] - prev[0]) * u;
                    zmp_ref[j] = prev[1] + (to[1] - prev[1]) * u;
                }
                let hold_end = if last { n - 1 } else { idx(run[k + 1]) };
                for j in (b + 1)..=hold_end.min(n - 1) {
                    zmp_ref_x[j] = to[0];
                    zmp_ref[j] = to[1];
                }
                if !last {
                    // The other foot swings from the end of the transfer to the next beat, to its
                    // next place: the capture's step there, or home for the run's last two.
                    let swing = support.other();
                    // Dancing, it leaves the floor once the ZMP is LIFT_MARGIN_M inside the
                    // support sole (it bears no weight then), before the ramp ends; the slowed
                    // modes keep their swings no longer than a dance step's.
                    let col = swing.col();
                    let inner = support.sign() * (g.sole_half_width_m - LIFT_MARGIN_M).max(0.0);
                    let edge =
                        support.sign() * (hw + g.sole_out_m) + place[support.col()].y - inner;
                    let inside = |j: usize| support.sign() * (zmp_ref[j] - edge) >= 0.0;
                    let early = mode == LegMode::Dance;
                    let sa = if early {
                        (a..=b).find(|&j| inside(j)).unwrap_or(b)
                    } else {
                        b
                    };
                    let (sa, sb) = (sa, idx(run[k + 1]));
                    let target = match o.footsteps {
                        Some(lim) if k + 1 < m.saturating_sub(2) => {
                            let lim = StepLimits {
                                scale: lim.scale * height,
                                ..lim
                            };
                            let to = dancer(swing, run[k + 1], sa as f64 * dt);
                            lim.place(swing, place[col], to.as_ref())
                        }
                        _ => Place::default(),
                    };
                    for (j, l) in lift.iter_mut().enumerate().take(sb).skip(sa) {
                        let s = (j - sa) as f64 / (sb - sa).max(1) as f64;
                        l[col] = o.step_height_m * height * swing_height(s);
                    }
                    moves[col].push((sa, sb, place[col], target));
                    place[col] = target;
                }
                prev = to;
            }
            first = if m % 2 == 0 { first } else { first.other() };
        }
        let feet = foot_places(&moves, n);
        let preview = Preview::new(dt, o.com_height_m, 1.6, 1e-6);
        let (com, zmp) = preview.com_path(&zmp_ref);
        let (com_x, _) = preview.com_path(&zmp_ref_x);
        let drop = g.hip_drop_m + g.hip_to_ankle(knee_bend);
        let support = support_weights(&lift, dt);
        // The lean comes in over the half second before the first transfer, and stays.
        let lean_from = touchdowns
            .first()
            .map_or(f64::INFINITY, |t| t.t - LEAN_RAMP_S);
        let mut channels = Vec::with_capacity(n);
        let mut clamped = 0;
        let share = o.waist_share.clamp(0.3, 1.0);
        let longest = g.hip_to_ankle(KNEE_MIN_RAD.min(knee_bend));
        for k in 0..n {
            let (wx, wy) = (com_x[k] / share, com[k] / share);
            // The waist comes down as far as keeps each leg's knee bent by KNEE_MIN_RAD at least.
            let mut down = drop;
            for (col, foot) in [(0, Foot::Left), (1, Foot::Right)] {
                let f = feet[k][col];
                let h = (f.x - wx).hypot(foot.sign() * hw + f.y - wy - foot.sign() * hw);
                let v = (longest * longest - h * h).max(0.0).sqrt() + g.hip_drop_m;
                down = down.min(v + lift[k][col]);
            }
            let mut row = [0.0; 12];
            for (col, foot) in [(0, Foot::Left), (1, Foot::Right)] {
                let f = feet[k][col];
                // The ankle in the waist frame, mirrored to the left side.
                let ankle = DVec3::new(f.x - wx, foot.sign() * hw + f.y - wy, -down + lift[k][col]);
                let mirrored = DVec3::new(ankle.x, ankle.y * foot.sign(), ankle.z);
                let (mut ch, ok) = leg_channels(g, mirrored, foot.sign() * f.yaw);
                clamped += usize::from(!ok);
                // What the stance leg's servos give under the whole body's weight, added back:
                // its hip and ankle roll sag toward the swing side.
                let w = support[k][col];
                ch[1] += w * o.support_hip_roll_rad;
                ch[5] -= w * o.support_ankle_roll_rad;
                ch[2] += o.lean_rad * smooth((k as f64 * dt - lean_from) / LEAN_RAMP_S);
                row[col * 6..col * 6 + 6].copy_from_slice(&ch);
            }
            channels.push(row);
        }
        LegPlan {
            dt,
            channels,
            zmp_ref,
            com,
            zmp,
            zmp_ref_x,
            com_x,
            feet,
            lift,
            touchdowns,
            clamped,
        }
    }

    /// The leg channels at song time `t`, interpolated between samples (held outside the plan).
    pub fn at(&self, t: f64) -> [f64; 12] {
        let Some(last) = self.channels.len().checked_sub(1) else {
            return [0.0; 12];
        };
        let f = (t / self.dt).clamp(0.0, last as f64);
        let i = (f.floor() as usize).min(last);
        let a = f - i as f64;
        let mut out = self.channels[i];
        if i < last && a > 0.0 {
            for (o, n) in out.iter_mut().zip(&self.channels[i + 1]) {
                *o += a * (n - *o);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plan of `beats` with the test geometry `G` (knee bend 0.6, 10-ms ticks), feet in place.
    /// The times between the plan's successive touchdowns.
    fn touchdown_gaps(plan: &LegPlan) -> Vec<f64> {
        plan.touchdowns
            .windows(2)
            .map(|w| w[1].t - w[0].t)
            .collect()
    }

    fn in_place(beats: &[f64], end_s: f64, o: &DanceOptions, spans: &[ModeSpan]) -> LegPlan {
        LegPlan::new(&G, 0.6, beats, end_s, 0.01, o, spans, &|_, _, _| None)
    }

    /// The plan for the OP3's legs following `dancer`'s feet, every figure in `dance`.
    fn following(
        beats: &[f64],
        end_s: f64,
        o: &DanceOptions,
        dancer: &dyn Fn(Foot, f64, f64) -> Option<CaptureFoot>,
    ) -> LegPlan {
        LegPlan::new(&G, 0.6, beats, end_s, 0.01, o, &[], dancer)
    }

    const G: LegGeometry = LegGeometry::OP3;

    fn beats(bpm: f64, from: f64, to: f64) -> Vec<f64> {
        let p = 60.0 / bpm;
        (0..)
            .map(|k| from + k as f64 * p)
            .take_while(|&t| t < to)
            .collect()
    }

    /// The shipped humanoid's single support keeps the body's centre of mass near the support
    /// ankle, so the stance ankle and hip carry little of its weight's moment and sag little (with
    /// it 20 mm inward, the compliant servos let the body tip past the sole's inner edge toward the
    /// swinging foot).
    #[test]
    fn the_shipped_humanoid_stands_over_its_support_ankle_in_single_support() {
        let r = crate::robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/humanoid.toml"))
            .unwrap();
        let legs = &r.mapping.legs;
        let o = DanceOptions::for_robot(legs);
        let g = legs.geometry;
        let ankle = g.hip_half_width_m + g.sole_out_m;
        // Steps 1.5, 1.2 and 0.94 s apart (every beat at 80 BPM, every other at 100 and 128).
        for bpm in [80.0, 100.0, 128.0] {
            let b = beats(bpm, 0.9, 30.0);
            let plan = LegPlan::new(
                &g,
                legs.knee_bend_rad,
                &b,
                31.0,
                0.01,
                &o,
                &[],
                &|_, _, _| None,
            );
            let mut worst = 0.0f64;
            let mut n = 0;
            for (k, l) in plan.lift.iter().enumerate() {
                for swing in [Foot::Left, Foot::Right] {
                    if l[swing.col()] > 0.5 * o.step_height_m {
                        let support = swing.other().sign() * ankle;
                        worst = worst.max((plan.com[k] - support).abs());
                        n += 1;
                    }
                }
            }
            assert!(n > 200, "{bpm} BPM: {n} samples high in a swing");
            assert!(
                worst < 0.015,
                "{bpm} BPM: the CoM {worst} m from the support ankle mid-swing"
            );
        }
    }

    #[test]
    fn without_beats_the_legs_hold_the_stance() {
        let plan = in_place(&[], 5.0, &DanceOptions::default(), &[]);
        assert!(plan.touchdowns.is_empty());
        let a = plan.at(2.0);
        assert!((a[3] - 0.6).abs() < 1e-9 && a[1].abs() < 1e-9 && (a[9] - 0.6).abs() < 1e-9);
    }

    #[test]
    fn steps_land_on_the_beats_with_the_zmp_over_the_support_foot() {
        let o = DanceOptions::default();
        let b = beats(100.0, 0.5, 20.0);
        let plan = in_place(&b, 21.0, &o, &[]);
        assert!(plan.touchdowns.len() > 12, "{}", plan.touchdowns.len());
        for td in &plan.touchdowns {
            assert!(
                b.iter().any(|x| (x - td.t).abs() < 1e-9),
                "{td:?} is not on a beat"
            );
        }
        // Feet alternate, both lift, and a lifted foot's side never carries the ZMP reference.
        let mut lifted = [false; 2];
        for (k, (lift, zmp)) in plan.lift.iter().zip(&plan.zmp_ref).enumerate() {
            for (s, up) in lifted.iter_mut().enumerate() {
                if lift[s] > 0.01 {
                    *up = true;
                    let sign = if s == 0 { 1.0 } else { -1.0 };
                    assert!(zmp * sign < 0.0, "sample {k}: ZMP on the swing side");
                }
            }
            assert!(lift[0] == 0.0 || lift[1] == 0.0, "both feet up at {k}");
        }
        assert!(lifted[0] && lifted[1]);
        // The CoM sways side to side by centimetres, within the feet.
        let (lo, hi) = plan
            .com
            .iter()
            .fold((0.0f64, 0.0f64), |(a, b), c| (a.min(*c), b.max(*c)));
        assert!(
            (0.012..0.04).contains(&hi) && (-0.04..-0.012).contains(&lo),
            "{lo} {hi}"
        );
        assert_eq!(plan.clamped, 0);
        // Double support is at least a fifth of each step: no lift in the first fifth after a beat.
        for td in &plan.touchdowns {
            let k = (td.t / 0.01).round() as usize;
            for j in k..k + 12 {
                assert!(
                    plan.lift[j][0] < 1e-3 && plan.lift[j][1] < 1e-3,
                    "lift right after {td:?}"
                );
            }
        }
    }

    #[test]
    fn the_stance_leg_gets_its_sag_back_only_while_it_stands_alone() {
        let b = beats(100.0, 0.5, 20.0);
        let plain = in_place(&b, 21.0, &DanceOptions::default(), &[]);
        let o = DanceOptions {
            support_hip_roll_rad: 0.05,
            support_ankle_roll_rad: 0.02,
            lean_rad: 0.1,
            ..Default::default()
        };
        let comp = in_place(&b, 21.0, &o, &[]);
        let (mut single, mut double) = (0, 0);
        for k in 0..plain.channels.len() {
            let (p, c) = (plain.channels[k], comp.channels[k]);
            // The lean turns the torso only: both hip pitches, nothing else; it comes in before
            // the first transfer.
            let lean = if k as f64 * 0.01 >= comp.touchdowns[0].t {
                0.1
            } else if k as f64 * 0.01 < comp.touchdowns[0].t - 0.5 {
                0.0
            } else {
                continue;
            };
            for leg in 0..2 {
                assert!(
                    (c[leg * 6 + 2] - p[leg * 6 + 2] - lean).abs() < 1e-12,
                    "{k}"
                );
            }
            let lifted = [plain.lift[k][0] > 0.01, plain.lift[k][1] > 0.01];
            for (leg, other) in [(0, 1), (1, 0)] {
                let (dh, da) = (
                    c[leg * 6 + 1] - p[leg * 6 + 1],
                    c[leg * 6 + 5] - p[leg * 6 + 5],
                );
                if lifted[other] {
                    // Well inside a swing of the other foot: the whole sag, hip out, ankle back.
                    assert!((dh - 0.05).abs() < 1e-9 && (da + 0.02).abs() < 1e-9, "{k}");
                    single += 1;
                } else if !lifted[leg]
                    && plain.lift[k.saturating_sub(20)..(k + 20).min(plain.lift.len())]
                        .iter()
                        .all(|l| l[other] == 0.0)
                {
                    assert!(dh == 0.0 && da == 0.0, "double support at {k}: {dh} {da}");
                    double += 1;
                }
            }
        }
        assert!(single > 500 && double > 500, "{single} {double}");
    }

    /// A dancing foot leaves the floor as soon as the ZMP is [`LIFT_MARGIN_M`] inside the
    /// support sole, not at the end of the weight transfer: it bears no weight from then on (on
    /// the OP3 a foot left on the floor unloaded was dragged along it, and a lift-off that came
    /// later dragged it across its last millimetres). Where the single support's ZMP is not that
    /// deep in the sole, it lifts at the end of the transfer. Double support keeps a fifth of each
    /// step, and the ZMP stays inside the support sole by [`ZMP_MARGIN_M`] while a foot is up.
    #[test]
    fn a_foot_leaves_the_floor_once_the_zmp_is_inside_the_support_sole() {
        let r = crate::robot::load(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/humanoid.toml"))
            .unwrap();
        let legs = &r.mapping.legs;
        let g = legs.geometry;
        type Dancer = fn(Foot, f64, f64) -> Option<CaptureFoot>;
        for (o, dancer, all_early) in [
            (DanceOptions::for_robot(legs), None, true),
            (stepping(), Some(salsa as Dancer), false),
        ] {
            for bpm in [80.0, 100.0, 128.0] {
                let b = beats(bpm, 0.9, 30.0);
                let dance = |f: Foot, t: f64, l: f64| dancer.and_then(|d| d(f, t, l));
                let plan = LegPlan::new(&g, legs.knee_bend_rad, &b, 31.0, 0.01, &o, &[], &dance);
                // How far inside the sole of foot `foot` the ZMP reference is at sample k, less
                // `margin`, metres.
                let inside = |k: usize, foot: Foot, margin: f64| {
                    let centre = foot.sign() * (g.hip_half_width_m + g.sole_out_m)
                        + plan.feet[k][foot.col()].y;
                    g.sole_half_width_m - margin - (plan.zmp_ref[k] - centre).abs()
                };
                let (mut early, mut late) = (0, 0);
                for foot in [Foot::Left, Foot::Right] {
                    let (col, stand) = (foot.col(), foot.other());
                    for k in 1..plan.lift.len() - 1 {
                        if plan.lift[k][col] > 0.0 {
                            assert!(inside(k, stand, ZMP_MARGIN_M) >= -1e-9, "{bpm} BPM, {k}");
                        }
                        // A lift's first sample (at zero height).
                        if plan.lift[k][col] == 0.0 && plan.lift[k + 1][col] > 0.0 {
                            let moving = (plan.zmp_ref[k + 1] - plan.zmp_ref[k]).abs() > 1e-9;
                            if moving {
                                // The ZMP has just come LIFT_MARGIN_M inside the sole.
                                assert!(
                                    inside(k - 1, stand, LIFT_MARGIN_M) < 0.0
                                        && inside(k, stand, LIFT_MARGIN_M) >= 0.0,
                                    "{bpm} BPM, {k}"
                                );
                                early += 1;
                            } else {
                                // The transfer is over and the ZMP never came that deep.
                                assert!(inside(k, stand, LIFT_MARGIN_M) < 0.0, "{bpm} BPM, {k}");
                                late += 1;
                            }
                        }
                    }
                }
                assert!(early + late > 20, "{bpm} BPM: {early} {late}");
                assert!(!all_early || late == 0, "{bpm} BPM: {late} late lifts");
                for w in plan.touchdowns.windows(2) {
                    let (a, z) = (
                        (w[0].t / 0.01).round() as usize,
                        (w[1].t / 0.01).round() as usize,
                    );
                    let both = (a..z).filter(|&k| plan.lift[k] == [0.0, 0.0]).count();
                    assert!(
                        both as f64 >= 0.2 * (z - a) as f64,
                        "{bpm} BPM, {}: {both} of {}",
                        w[0].t,
                        z - a
                    );
                }
            }
        }
    }

    #[test]
    fn fast_beats_are_stepped_every_other_and_a_pause_stands_still() {
        let o = DanceOptions::default();
        let mut b = beats(160.0, 0.5, 10.0);
        b.extend(beats(160.0, 14.0, 20.0));
        let plan = in_place(&b, 21.0, &o, &[]);
        let gaps = touchdown_gaps(&plan);
        assert!(
            gaps.iter().all(|g| *g > 0.7 || (g - 0.75).abs() < 1e-6),
            "{gaps:?}"
        );
        // In the pause (10-14 s) both feet are down and the weight comes back to the middle.
        let k = (12.5 / 0.01) as usize;
        assert!(plan.lift[k] == [0.0, 0.0] && plan.zmp_ref[k] == 0.0 && plan.com[k].abs() < 2e-3);
    }

    #[test]
    fn slow_steps_taken_every_third_beat_stay_one_run() {
        // 100 BPM with transfers at least 1.5 s apart: every third beat, 1.8 s, longer than a
        // pause between beats (1.3 s), and still one run.
        let o = DanceOptions {
            min_step_s: 1.5,
            ..Default::default()
        };
        let plan = in_place(&beats(100.0, 0.5, 20.0), 21.0, &o, &[]);
        let gaps = touchdown_gaps(&plan);
        assert!(gaps.iter().all(|g| (g - 1.8).abs() < 1e-6), "{gaps:?}");
        assert_eq!(plan.touchdowns.iter().filter(|t| !t.stepped).count(), 1);
    }

    /// Per foot, the song times at which its swings start whose top is at least `min_m` high.
    fn lift_starts(plan: &LegPlan, min_m: f64) -> [Vec<f64>; 2] {
        let mut out = [Vec::new(), Vec::new()];
        for (col, starts) in out.iter_mut().enumerate() {
            let mut k = 0;
            while k < plan.lift.len() {
                if plan.lift[k][col] <= 0.0 {
                    k += 1;
                    continue;
                }
                let a = k;
                let mut top = 0.0f64;
                while k < plan.lift.len() && plan.lift[k][col] > 0.0 {
                    top = top.max(plan.lift[k][col]);
                    k += 1;
                }
                if top >= min_m {
                    starts.push(a as f64 * plan.dt);
                }
            }
        }
        out
    }

    /// Of the windows of `per` consecutive `song` beats from the first touchdown to the last,
    /// those in which `foot`'s swings start none.
    fn windows_without_a_lift(plan: &LegPlan, song: &[f64], per: usize, col: usize) -> Vec<f64> {
        let starts = &lift_starts(plan, 0.015)[col];
        let (first, last) = (plan.touchdowns[0].t, plan.touchdowns.last().unwrap().t);
        song.iter()
            .enumerate()
            .filter(|&(i, &a)| a >= first && i + per < song.len() && song[i + per] <= last)
            .filter(|&(i, &a)| !starts.iter().any(|&t| t >= a && t < song[i + per]))
            .map(|(_, &a)| a)
            .collect()
    }

    /// A fast song danced at half tempo (its beats every other beat of the song): each foot still
    /// lifts 1.5 cm or more in every 8 of the song's beats, with a beat to spare (every 7),
    /// touching down on the song's beats with a fifth of each step in double support; the same
    /// at the song's own tempo, slow and fast, and with the feet following a dancer's.
    #[test]
    fn each_foot_lifts_in_every_eight_beats_of_the_song_also_at_half_tempo() {
        let o = DanceOptions::default();
        // (song tempo, danced tempo): half tempo for the fast songs.
        for (song_bpm, danced_bpm) in [
            (160.0, 80.0),
            (168.0, 84.0),
            (176.0, 88.0),
            (150.0, 75.0),
            (100.0, 100.0),
            (128.0, 128.0),
            (145.0, 145.0),
        ] {
            let danced = beats(danced_bpm, 0.5, 40.0);
            let song = beats(song_bpm, 0.5, 40.0);
            for plan in [
                in_place(&danced, 41.0, &o, &[]),
                following(&danced, 41.0, &stepping(), &salsa),
            ] {
                for col in 0..2 {
                    let empty = windows_without_a_lift(&plan, &song, LIFT_WINDOW_BEATS - 1, col);
                    assert!(
                        empty.is_empty(),
                        "{song_bpm} BPM danced at {danced_bpm}: foot {col} without a lift in \
                         the {} beats from {empty:?}",
                        LIFT_WINDOW_BEATS - 1
                    );
                }
                for (i, td) in plan.touchdowns.iter().enumerate() {
                    assert!(
                        song.iter().any(|x| (x - td.t).abs() < 1e-9),
                        "{td:?} is not on a beat of the song"
                    );
                    // No lift in the first fifth of the step that begins at this touchdown.
                    if let Some(next) = plan.touchdowns.get(i + 1) {
                        let (a, z) = ((td.t / 0.01).round() as usize, (next.t / 0.01) as usize);
                        for j in a..a + (0.2 * (z - a) as f64) as usize {
                            assert!(plan.lift[j] == [0.0, 0.0], "lift right after {td:?}");
                        }
                    }
                }
                assert_eq!(plan.clamped, 0, "{song_bpm} BPM danced at {danced_bpm}");
            }
        }
        // Beats every other one of the song's at 80 BPM: steps 3 of the song's beats apart, the
        // first at least `min_step_s`; at the song's tempo, every other beat as before.
        let gaps = |bpm: f64| -> Vec<f64> {
            let plan = in_place(&beats(bpm, 0.5, 40.0), 41.0, &o, &[]);
            plan.touchdowns
                .windows(2)
                .map(|w| w[1].t - w[0].t)
                .collect()
        };
        assert!(gaps(80.0).iter().all(|g| (g - 1.125).abs() < 1e-6));
        assert!(gaps(128.0).iter().all(|g| (g - 0.9375).abs() < 1e-6));
        assert!(gaps(100.0).iter().all(|g| (g - 1.2).abs() < 1e-6));
        let got = song_beats(&beats(80.0, 0.5, 3.0), o.max_step_s, None);
        assert_eq!(got, [0.5, 0.875, 1.25, 1.625, 2.0, 2.375, 2.75]);
        let pulse = song_beats(&beats(80.0, 0.5, 3.0), o.max_step_s, Some(HALF_WAY_PULSE));
        assert_eq!(pulse, got);
        let soft = song_beats(&beats(80.0, 0.5, 3.0), o.max_step_s, Some(0.3));
        assert_eq!(soft, beats(80.0, 0.5, 3.0));
        // A beat left out at 140 BPM comes back, whatever the half-way onset.
        let mut gap = beats(140.0, 0.5, 4.0);
        let left_out = gap.remove(3);
        let back = song_beats(&gap, o.max_step_s, Some(0.3));
        assert_eq!(back.len(), gap.len() + 1);
        assert!((back[3] - left_out).abs() < 1e-9);
        assert_eq!(
            song_beats(&[0.5, 1.1, 3.0, f64::NAN], 1.3, None),
            [0.5, 1.1, 3.0]
        );
    }

    /// Where the song's beats would leave a foot down longer than the window, a transfer comes
    /// before `min_step_s`: with transfers at least 2 s apart at 150 BPM (every fifth beat, each
    /// foot every tenth), every other pair is 2 beats apart, so each foot lifts every 7.
    #[test]
    fn a_transfer_comes_early_rather_than_leave_a_foot_down_a_whole_window() {
        let o = DanceOptions {
            min_step_s: 2.0,
            ..Default::default()
        };
        let b = beats(150.0, 0.5, 40.0);
        let plan = in_place(&b, 41.0, &o, &[]);
        for col in 0..2 {
            let empty = windows_without_a_lift(&plan, &b, LIFT_WINDOW_BEATS - 1, col);
            assert!(empty.is_empty(), "foot {col}: {empty:?}");
        }
        let gaps = touchdown_gaps(&plan);
        assert!(
            gaps.iter()
                .all(|g| (g - 2.0).abs() < 1e-6 || (g - 0.8).abs() < 1e-6),
            "{gaps:?}"
        );
    }

    #[test]
    fn a_stance_span_plants_both_feet_while_the_spans_around_it_step() {
        let o = DanceOptions {
            support_hip_roll_rad: 0.05,
            support_ankle_roll_rad: 0.02,
            ..Default::default()
        };
        let b = beats(100.0, 0.5, 30.0);
        let spans = [
            ModeSpan {
                start_s: 0.0,
                end_s: 10.0,
                mode: LegMode::Dance,
            },
            ModeSpan {
                start_s: 10.0,
                end_s: 16.0,
                mode: LegMode::Stance,
            },
            ModeSpan {
                start_s: 16.0,
                end_s: 31.0,
                mode: LegMode::Slowed,
            },
        ];
        let plan = in_place(&b, 31.0, &o, &spans);
        let plain = in_place(&b, 31.0, &o, &[]);
        let at = |t: f64| (t / 0.01).round() as usize;
        // Inside the stance span: no lift, the ZMP between the feet, no support sag: the soles
        // stay level (hip roll and ankle roll cancel) while the waist moves.
        for k in at(10.0)..at(16.0) {
            assert_eq!(plan.lift[k], [0.0, 0.0], "lift at {k}");
            assert_eq!(plan.zmp_ref[k], 0.0, "ZMP off the middle at {k}");
            let c = plan.channels[k];
            assert!(
                (c[1] + c[5]).abs() < 1e-9 && (c[7] + c[11]).abs() < 1e-9,
                "a sole off level at {k}"
            );
        }
        // Steps before and after it; the plan without spans steps through it.
        let lifted = |p: &LegPlan, a: f64, z: f64| {
            p.lift[at(a)..at(z)]
                .iter()
                .filter(|l| l[0] > 0.01 || l[1] > 0.01)
                .count()
        };
        assert!(lifted(&plan, 2.0, 10.0) > 100 && lifted(&plan, 16.0, 30.0) > 100);
        assert!(lifted(&plain, 10.0, 16.0) > 100);
        // The slowed span's transfers are at least twice the shortest step apart, and fewer.
        let slowed: Vec<f64> = plan
            .touchdowns
            .iter()
            .filter(|t| t.t >= 16.0)
            .map(|t| t.t)
            .collect();
        assert!(slowed.len() > 4);
        for w in slowed.windows(2) {
            assert!(w[1] - w[0] >= SLOW_FACTOR * o.min_step_s * 0.95, "{w:?}");
        }
        let plain_after = plain.touchdowns.iter().filter(|t| t.t >= 16.0).count();
        assert!(slowed.len() < plain_after, "{} {plain_after}", slowed.len());
        let longest_swing = |p: &LegPlan, a: f64, z: f64| {
            let (mut best, mut run) = (0, 0);
            for l in &p.lift[at(a)..at(z)] {
                run = if l[0] > 0.0 || l[1] > 0.0 { run + 1 } else { 0 };
                best = best.max(run);
            }
            best
        };
        assert!(longest_swing(&plan, 16.0, 30.0) <= longest_swing(&plain, 0.0, 30.0) + 1);
        assert_eq!(plan.clamped, 0);
    }

    #[test]
    fn shrunk_steps_are_lower_and_sway_less() {
        let o = DanceOptions::default();
        let b = beats(100.0, 0.5, 20.0);
        let span = |mode| {
            [ModeSpan {
                start_s: 0.0,
                end_s: 21.0,
                mode,
            }]
        };
        let slowed = in_place(&b, 21.0, &o, &span(LegMode::Slowed));
        let shrunk = in_place(&b, 21.0, &o, &span(LegMode::Shrunk));
        let top = |p: &LegPlan| p.lift.iter().flatten().fold(0.0f64, |a, b| a.max(*b));
        let sway = |p: &LegPlan| p.zmp_ref.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!((top(&shrunk) - SHRINK_HEIGHT * top(&slowed)).abs() < 1e-3);
        assert!((sway(&shrunk) - SHRINK_SWAY * sway(&slowed)).abs() < 1e-9);
        assert!(top(&shrunk) > 0.01);
    }

    /// A dancer whose left foot stands a tenth of a leg ahead and the right a tenth behind, both a
    /// twentieth outward, turned out by 0.1 rad.
    fn salsa(foot: Foot, _t: f64, _lift: f64) -> Option<CaptureFoot> {
        Some(CaptureFoot {
            forward: if foot == Foot::Left { 0.1 } else { -0.1 },
            outward: 0.05,
            turn_out_rad: 0.1,
        })
    }

    fn stepping() -> DanceOptions {
        DanceOptions {
            footsteps: Some(StepLimits::default()),
            ..Default::default()
        }
    }

    #[test]
    fn the_feet_go_where_the_dancer_stands_inside_the_box_and_come_home() {
        let o = stepping();
        let b = beats(100.0, 0.5, 20.0);
        let plan = following(&b, 25.0, &o, &salsa);
        let lim = StepLimits::default();
        let moved: Vec<&Touchdown> = plan
            .touchdowns
            .iter()
            .filter(|t| t.x_m.abs() > 0.02)
            .collect();
        assert!(moved.len() > 8, "{:?}", plan.touchdowns);
        for t in &plan.touchdowns {
            assert!(t.x_m.abs() <= lim.forward_m + 1e-12, "{t:?}");
            let out = t.foot.sign() * t.y_m;
            assert!((-1e-12..=lim.outward_m + 1e-12).contains(&out), "{t:?}");
            assert!(
                (t.foot.sign() * t.yaw_rad).abs() <= lim.yaw_rad + 1e-12,
                "{t:?}"
            );
        }
        // Left ahead, right behind; after the last beat both are home again.
        assert!(moved
            .iter()
            .all(|t| (t.foot == Foot::Left) == (t.x_m > 0.0)));
        let end = plan.feet.last().unwrap();
        assert_eq!(*end, [Place::default(); 2]);
        assert_eq!(plan.clamped, 0);
        // Feet never both in the air, and a fifth of each step at least in double support.
        for td in &plan.touchdowns {
            let k = (td.t / 0.01).round() as usize;
            for j in k..k + 12 {
                assert!(plan.lift[j] == [0.0, 0.0], "lift right after {td:?}");
            }
        }
    }

    #[test]
    fn a_foot_lands_with_no_speed_and_moves_only_in_the_air() {
        let plan = following(&beats(100.0, 0.5, 20.0), 21.0, &stepping(), &salsa);
        for col in 0..2 {
            for k in 1..plan.lift.len() - 1 {
                let (a, b) = (plan.feet[k - 1][col], plan.feet[k][col]);
                let moving = (a.x - b.x).abs() + (a.y - b.y).abs() + (a.yaw - b.yaw).abs() > 0.0;
                // A foot on the floor stays where it is.
                if moving {
                    assert!(
                        plan.lift[k][col] > 0.0 || plan.lift[k - 1][col] > 0.0,
                        "{col} {k}"
                    );
                }
            }
            // At each touchdown the last samples of the swing barely move, up or across: the
            // commanded speed tends to zero (down: under a tenth of the swing's fastest).
            let peak = plan
                .lift
                .windows(2)
                .map(|w| (w[1][col] - w[0][col]).abs() / 0.01)
                .fold(0.0f64, f64::max);
            assert!(peak > 0.1, "{peak}");
            let mut landings = 0;
            for k in 2..plan.lift.len() {
                if plan.lift[k][col] == 0.0 && plan.lift[k - 1][col] > 0.0 {
                    let v_down = (plan.lift[k - 1][col] - plan.lift[k][col]) / 0.01;
                    let (a, b) = (plan.feet[k - 2][col], plan.feet[k][col]);
                    let v_across = (a.x - b.x).hypot(a.y - b.y) / 0.02;
                    assert!(
                        v_down < 0.1 * peak && v_across < 1e-9,
                        "{col} {k}: {v_down} {v_across}"
                    );
                    landings += 1;
                }
            }
            assert!(landings > 5);
        }
    }

    #[test]
    fn the_zmp_and_the_legs_follow_the_feet() {
        let o = stepping();
        let plan = following(&beats(100.0, 0.5, 20.0), 21.0, &o, &salsa);
        let mut single = 0;
        for k in 0..plan.lift.len() {
            let f = plan.feet[k];
            // In single support the ZMP reference is on the standing foot's sole, 15 mm inside
            // its edges (the sway here puts it there with the feet at home).
            for (swing, stand) in [(0, 1), (1, 0)] {
                if plan.lift[k][swing] > 0.0 {
                    let d = (plan.zmp_ref_x[k] - f[stand].x).abs();
                    assert!(d <= G.sole_half_length_m - ZMP_MARGIN_M + 1e-12, "{k}");
                    let sign = if stand == 0 { 1.0 } else { -1.0 };
                    let centre = sign * (G.hip_half_width_m + G.sole_out_m) + f[stand].y;
                    let d = (plan.zmp_ref[k] - centre).abs();
                    assert!(d <= G.sole_half_width_m - ZMP_MARGIN_M + 1e-12, "{k}: {d}");
                    single += 1;
                }
            }
            // The legs put the ankles as far apart, front to back, as the feet are.
            let c = plan.channels[k];
            let q = |s: usize| [c[s], c[s + 1], -c[s + 2], c[s + 3], -c[s + 4], c[s + 5]];
            let (l, _) = super::super::ik::fk(&G, &q(0));
            let (r, _) = super::super::ik::fk(&G, &q(6));
            assert!(
                ((l.x - r.x) - (f[0].x - f[1].x)).abs() < 1e-6,
                "{k}: {l} {r} {f:?}"
            );
        }
        assert!(single > 500, "{single}");
    }

    #[test]
    fn a_dancer_crossing_the_floor_leaves_the_robot_where_it_started() {
        // The dancer's foot always half a leg ahead of the other: a walk across the floor.
        let walk = |_: Foot, _: f64, _: f64| {
            Some(CaptureFoot {
                forward: 0.5,
                outward: 0.0,
                turn_out_rad: 0.0,
            })
        };
        let plan = following(&beats(100.0, 0.5, 240.0), 241.0, &stepping(), &walk);
        let lim = StepLimits::default();
        for f in &plan.feet {
            let mid = 0.5 * (f[0].x + f[1].x);
            assert!(mid.abs() <= lim.forward_m + 1e-12 && f[0].x.abs() <= lim.forward_m + 1e-12);
        }
        assert_eq!(*plan.feet.last().unwrap(), [Place::default(); 2]);
    }
}
