//! Beat tracking: the seed paper's Find-Beats and the default tracker (owner: issue 2).

use serde::{Deserialize, Serialize};

/// One beat of a song.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Beat {
    /// Seconds from the start of the file.
    pub t: f64,
    /// How pronounced the beat is, in [0, 1].
    pub strength: f32,
}

/// The beats of a song. Passages with no pulse simply have no beats.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BeatTrack {
    /// Length of the song in seconds.
    pub duration_s: f64,
    /// The dominant tempo in beats per minute (0 when there is no beat at all).
    pub tempo_bpm: f64,
    /// Beats in increasing time order.
    pub beats: Vec<Beat>,
}
