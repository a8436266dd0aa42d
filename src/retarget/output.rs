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

    /// The trajectory as bytes, for the cache: the length of a JSON header (u32), the header (every
    /// field but the angles), then the angles (f64), little-endian.
    pub fn to_bytes(&self) -> Vec<u8> {
        let head = serde_json::to_vec(self).unwrap_or_default();
        let mut v = Vec::with_capacity(4 + head.len() + 8 * self.frames.len());
        v.extend_from_slice(&(head.len() as u32).to_le_bytes());
        v.extend_from_slice(&head);
        for a in &self.frames {
            v.extend_from_slice(&a.to_le_bytes());
        }
        v
    }

    /// The inverse of [`Trajectory::to_bytes`]; `None` for bytes that are not a whole trajectory
    /// (a header that does not parse, angles that do not fill whole frames or are not finite).
    pub fn from_bytes(b: &[u8]) -> Option<Trajectory> {
        let n = u32::from_le_bytes(b.get(..4)?.try_into().ok()?) as usize;
        let head = b.get(4..4 + n)?;
        let body = b.get(4 + n..)?;
        let mut t: Trajectory = serde_json::from_slice(head).ok()?;
        if body.len() % 8 != 0 || t.joints() == 0 || (body.len() / 8) % t.joints() != 0 {
            return None;
        }
        t.frames = body
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        let n = t.joints();
        let whole = [
            t.ids.len(),
            t.min_rad.len(),
            t.max_rad.len(),
            t.max_speed_rad_s.len(),
            t.rest.len(),
        ]
        .iter()
        .all(|&l| l == n);
        (whole
            && t.tick_hz.is_finite()
            && t.tick_hz > 0.0
            && t.frames.iter().all(|a| a.is_finite()))
        .then_some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::retarget::RetargetStats;

    #[test]
    fn bytes_round_trip_and_damage_is_refused() {
        let t = Trajectory {
            robot: "r".into(),
            tick_hz: 100.0,
            names: vec!["a".into(), "b".into()],
            ids: vec![1, 2],
            min_rad: vec![-1.0; 2],
            max_rad: vec![1.0; 2],
            max_speed_rad_s: vec![5.0; 2],
            rest: vec![0.0; 2],
            frames: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            stats: RetargetStats::default(),
        };
        let b = t.to_bytes();
        assert_eq!(Trajectory::from_bytes(&b), Some(t.clone()));
        assert_eq!(
            Trajectory::from_bytes(&b[..b.len() - 8]),
            None,
            "half a frame"
        );
        assert_eq!(Trajectory::from_bytes(&b[..3]), None);
        let mut nan = b.clone();
        let k = nan.len() - 8;
        nan[k..].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(Trajectory::from_bytes(&nan), None);
    }
}
