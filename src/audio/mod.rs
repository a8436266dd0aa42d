//! Music decoding: WAV, FLAC, OGG/Vorbis and MP3 into mono `f32` PCM (owner: issue 2).

/// Mono PCM audio.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pcm {
    /// Samples in [-1, 1], channels mixed down to one.
    pub samples: Vec<f32>,
    /// Samples per second.
    pub sample_rate: u32,
}

impl Pcm {
    /// Length in seconds.
    pub fn duration_s(&self) -> f64 {
        if self.sample_rate == 0 {
            0.0
        } else {
            self.samples.len() as f64 / self.sample_rate as f64
        }
    }
}
