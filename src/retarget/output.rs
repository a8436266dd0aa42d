//! The trajectory as CSV or JSON, for `danced export` (pure: a trajectory in, text out).

use super::Trajectory;
use crate::robot::Robot;
use std::fmt::Write;

impl Trajectory {
    /// CSV: a header `t,<joint>_rad...,<joint>_ticks...`, then one row per tick: the time in
    /// seconds, every joint's angle in radians, then every joint's raw goal ticks.
    pub fn to_csv(&self, robot: &Robot) -> String {
        let mut s = String::from("t");
        for n in &self.names {
            let _ = write!(s, ",{n}_rad");
        }
        for n in &self.names {
            let _ = write!(s, ",{n}_ticks");
        }
        s.push('\n');
        for (k, f) in self.frames().enumerate() {
            let _ = write!(s, "{:.4}", k as f64 / self.tick_hz);
            for a in f {
                let _ = write!(s, ",{a:.6}");
            }
            for (a, j) in f.iter().zip(&robot.joints) {
                let _ = write!(s, ",{}", j.to_ticks(*a));
            }
            s.push('\n');
        }
        s
    }

    /// JSON: `{"robot", "tick_hz", "joints": [{"name", "id", "min_rad", "max_rad",
    /// "max_speed_rad_s"}...], "frames": [[t, angle_1, ..., angle_n]...], "stats": {...}}`.
    pub fn to_json(&self) -> serde_json::Value {
        let joints: Vec<_> = (0..self.joints())
            .map(|j| {
                serde_json::json!({
                    "name": self.names[j],
                    "id": self.ids[j],
                    "min_rad": self.min_rad[j],
                    "max_rad": self.max_rad[j],
                    "max_speed_rad_s": self.max_speed_rad_s[j],
                })
            })
            .collect();
        let frames: Vec<Vec<f64>> = self
            .frames()
            .enumerate()
            .map(|(k, f)| {
                std::iter::once(k as f64 / self.tick_hz)
                    .chain(f.iter().copied())
                    .collect()
            })
            .collect();
        serde_json::json!({
            "robot": self.robot,
            "tick_hz": self.tick_hz,
            "joints": joints,
            "frames": frames,
            "stats": self.stats,
        })
    }
}
