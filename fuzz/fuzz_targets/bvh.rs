//! Fuzz target: the BVH parser, then skeleton mapping and forward kinematics on whatever parses.
//! Any input must give `Ok` or an error with a line number inside the text, never a panic or a hang.
#![no_main]

use danced::mocap::{self, bvh, fk, AnalyzeOptions, SkeletonProfile};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match bvh::parse_str(text) {
        Ok(b) => {
            assert!(b.frames() > 0 && b.frame_time_s > 0.0);
            assert_eq!(b.motion.len(), b.frames() * b.channel_count);
            if let Ok(p) = SkeletonProfile::detect(&b, &Default::default()) {
                let _ = fk::pose_of_frame(&b, &p, b.frame(0));
            }
            // The whole analysis on small clips: any result or error, no panic.
            if b.frames() <= 300 {
                let _ = mocap::analyze(vec![("fuzz".into(), b)], &AnalyzeOptions::default());
            }
        }
        Err(e) => assert!(e.line >= 1 && e.line <= text.lines().count().max(1), "{e}"),
    }
});
