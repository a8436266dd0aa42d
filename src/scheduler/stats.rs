//! Tick statistics: a fixed histogram of tick jitter (no allocation per tick) and the report.

use serde::Serialize;

/// Microsecond buckets of tick jitter up to 20 ms; later ticks go in the last bucket (the exact
/// maximum is kept apart).
const BUCKETS: usize = 20_001;

/// Jitter histogram, allocated once.
#[derive(Clone, Debug)]
pub(crate) struct Histogram {
    counts: Vec<u32>,
    n: u64,
    max_s: f64,
}

impl Histogram {
    pub(crate) fn new() -> Self {
        Histogram {
            counts: vec![0; BUCKETS],
            n: 0,
            max_s: 0.0,
        }
    }

    /// Records one tick's jitter, seconds (its absolute value).
    pub(crate) fn record(&mut self, jitter_s: f64) {
        let j = jitter_s.abs();
        let us = (j * 1e6).round();
        let b = if us.is_finite() {
            (us as usize).min(BUCKETS - 1)
        } else {
            BUCKETS - 1
        };
        self.counts[b] = self.counts[b].saturating_add(1);
        self.n += 1;
        if j > self.max_s {
            self.max_s = j;
        }
    }

    /// The `q` quantile (0..=1), seconds, to the microsecond (the maximum if it is past the
    /// histogram's range).
    pub(crate) fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += c as u64;
            if seen >= rank {
                return if b == BUCKETS - 1 {
                    self.max_s
                } else {
                    b as f64 * 1e-6
                };
            }
        }
        self.max_s
    }

    pub(crate) fn max_s(&self) -> f64 {
        self.max_s
    }
}

/// Tracking error of one joint: present position against the goal last sent.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointTracking {
    pub joint: String,
    /// Number of present-position readings.
    pub samples: u64,
    /// Root mean square error, radians.
    pub rms_rad: f64,
    /// Largest error, radians.
    pub max_rad: f64,
}

/// Statistics of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Control ticks run.
    pub ticks: u64,
    /// Whether the zero CPU wake-up latency request was in force during the run
    /// ([`Config::cpu_latency_qos`](super::Config::cpu_latency_qos) and the permission for it).
    pub cpu_latency_qos: bool,
    /// Ticks that started more than half a tick after their deadline.
    pub late_ticks: u64,
    /// Deadlines passed over because the clock was more than a tick ahead (counted, not run).
    pub skipped_ticks: u64,
    /// Tick jitter (how late a tick started), milliseconds.
    pub jitter_p50_ms: f64,
    pub jitter_p99_ms: f64,
    pub jitter_max_ms: f64,
    /// Sync writes that went out (one per bus per tick).
    pub frames_sent: u64,
    /// Sync reads of present positions.
    pub reads: u64,
    /// Bus errors, recoverable or not.
    pub bus_errors: u64,
    /// Servo goals left out of a write because the servo failed the tick before.
    pub skipped_goals: u64,
    /// Music position at the first and the last tick, seconds.
    pub first_s: f64,
    pub last_s: f64,
    /// Per joint, in the robot's order.
    pub tracking: Vec<JointTracking>,
}

impl std::fmt::Display for Stats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "ticks {} (late {}, skipped {}), music {:.3}..{:.3} s",
            self.ticks, self.late_ticks, self.skipped_ticks, self.first_s, self.last_s
        )?;
        writeln!(
            f,
            "tick jitter p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            self.jitter_p50_ms, self.jitter_p99_ms, self.jitter_max_ms
        )?;
        writeln!(
            f,
            "frames sent {}, reads {}, bus errors {}, skipped goals {}",
            self.frames_sent, self.reads, self.bus_errors, self.skipped_goals
        )?;
        if self.tracking.iter().any(|t| t.samples > 0) {
            writeln!(f, "tracking error (rms / max, degrees):")?;
            for t in &self.tracking {
                writeln!(
                    f,
                    "  {:<16} {:7.3} / {:7.3}  ({} readings)",
                    t.joint,
                    t.rms_rad.to_degrees(),
                    t.max_rad.to_degrees(),
                    t.samples
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut h = Histogram::new();
        for us in 1..=1000 {
            h.record(us as f64 * 1e-6);
        }
        assert!(
            (h.quantile(0.5) - 500e-6).abs() < 1.5e-6,
            "{}",
            h.quantile(0.5)
        );
        assert!(
            (h.quantile(0.99) - 990e-6).abs() < 1.5e-6,
            "{}",
            h.quantile(0.99)
        );
        assert!((h.max_s() - 1e-3).abs() < 1e-12);
        // past the range: the exact maximum
        h.record(0.5);
        assert_eq!(h.quantile(1.0), 0.5);
        assert_eq!(Histogram::new().quantile(0.99), 0.0);
    }

    #[test]
    fn negative_jitter_counts_by_magnitude() {
        let mut h = Histogram::new();
        h.record(-2e-3);
        assert!((h.quantile(0.5) - 2e-3).abs() < 1e-9);
    }
}
