//! Motion synthesis: a choreography that covers the song and puts dance moves on its beats
//! (owner: issue 4).

use serde::{Deserialize, Serialize};

/// One point of a segment's time warp: at song time `song_s` the figure is `local_s` seconds in
/// (at normal speed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WarpKnot {
    pub song_s: f64,
    pub local_s: f64,
}

/// One figure of the dance, played from `start_s` to `end_s` of the song.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Index in `MotionGraph::figures`.
    pub figure: usize,
    /// Song time at which the figure starts, seconds.
    pub start_s: f64,
    /// Song time at which it ends, seconds.
    pub end_s: f64,
    /// Piecewise-linear, increasing map from song time to figure time: the first knot is
    /// `(start_s, 0)`, the last `(end_s, figure duration)`. Speed between knots is the slope.
    pub warp: Vec<WarpKnot>,
}

impl Segment {
    /// Average speed (figure seconds per song second).
    pub fn speed(&self) -> f64 {
        let (a, b) = (self.warp.first(), self.warp.last());
        match (a, b) {
            (Some(a), Some(b)) if b.song_s > a.song_s => (b.local_s - a.local_s) / (b.song_s - a.song_s),
            _ => 1.0,
        }
    }

    /// Figure time at song time `t` (clamped to the segment).
    pub fn local_at(&self, t: f64) -> f64 {
        let w = &self.warp;
        if w.is_empty() {
            return 0.0;
        }
        if t <= w[0].song_s {
            return w[0].local_s;
        }
        for k in w.windows(2) {
            if t <= k[1].song_s {
                let span = k[1].song_s - k[0].song_s;
                let a = if span > 0.0 { (t - k[0].song_s) / span } else { 1.0 };
                return k[0].local_s + a * (k[1].local_s - k[0].local_s);
            }
        }
        w[w.len() - 1].local_s
    }
}

/// A dance: consecutive segments, each a figure that may follow the one before in the graph.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Choreography {
    /// Length of the song, seconds.
    pub duration_s: f64,
    /// Segments in time order; each starts where the one before ends.
    pub segments: Vec<Segment>,
}

impl Choreography {
    /// Which segment plays at song time `t`, and how far into its figure: `(segment index, figure
    /// seconds)`. Before the first segment it is the first frame, after the last the last frame;
    /// `None` only for an empty choreography.
    pub fn locate(&self, t: f64) -> Option<(usize, f64)> {
        if self.segments.is_empty() {
            return None;
        }
        let i = self.segments.partition_point(|s| s.end_s < t).min(self.segments.len() - 1);
        Some((i, self.segments[i].local_at(t)))
    }
}
