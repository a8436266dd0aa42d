//! Fuzz target: arbitrary bytes into the song decoder (WAV, FLAC, OGG/Vorbis, MP3 headers and
//! packets), then, when they decode to a short song, into both beat trackers. Neither may panic
//! or hang; a decode error is an expected outcome.
#![no_main]

use danced::audio::decode_bytes;
use danced::beats::{track, Method};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for ext in [None, Some("wav"), Some("ogg"), Some("mp3"), Some("flac")] {
        if let Ok(pcm) = decode_bytes(data.to_vec(), ext, "fuzz input") {
            assert!(pcm.samples.iter().all(|s| s.is_finite()));
            if pcm.duration_s() < 20.0 {
                for method in [Method::Default, Method::Paper] {
                    let t = track(&pcm, method);
                    assert!(t.beats.windows(2).all(|w| w[0].t < w[1].t));
                }
            }
        }
    }
});
