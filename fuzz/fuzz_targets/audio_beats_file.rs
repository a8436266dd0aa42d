//! Fuzz target: arbitrary text into the `*.beats` annotation parser. It may refuse the text with
//! an error naming the line, never panic; what it accepts is in increasing time order.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(beats) = danced::beats::parse_beats_file(text) {
            assert!(beats.windows(2).all(|w| w[0].t < w[1].t));
            assert!(beats.iter().all(|b| b.t.is_finite() && b.t >= 0.0));
        }
    }
});
