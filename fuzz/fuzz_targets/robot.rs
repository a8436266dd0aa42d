//! Fuzz target: arbitrary text into the robot description parser and validator. It gives a robot
//! that keeps the documented invariants, or an error naming the file, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match danced::robot::parse_str(text, "fuzz.toml") {
        Ok(r) => {
            assert!(
                r.tick_hz.is_finite() && r.tick_hz > 0.0,
                "tick_hz {}",
                r.tick_hz
            );
            assert!(r.latency_s.is_finite(), "latency_s {}", r.latency_s);
            assert!(!r.joints.is_empty());
            assert!(!r.buses.is_empty());
            assert_eq!(r.mapping.drives.len(), r.joints.len());
            for (i, j) in r.joints.iter().enumerate() {
                assert!(j.bus < r.buses.len(), "joint {} on bus {}", j.name, j.bus);
                assert!(j.min_rad.is_finite() && j.max_rad.is_finite() && j.min_rad < j.max_rad);
                assert!(j.rest_rad >= j.min_rad && j.rest_rad <= j.max_rad);
                assert!(j.max_speed_rad_s.is_finite() && j.max_speed_rad_s > 0.0);
                assert!(j.direction == 1 || j.direction == -1);
                assert!(j.id <= r.buses[j.bus].protocol.max_id());
                assert!(!r.joints[..i].iter().any(|o| o.bus == j.bus && o.id == j.id));
                for rad in [j.min_rad, j.rest_rad, j.max_rad] {
                    let t = j.to_ticks(rad);
                    assert!(t >= j.model.min_ticks && t <= j.model.max_ticks);
                }
            }
        }
        Err(e) => assert!(e.to_string().starts_with("fuzz.toml"), "{e}"),
    }
});
