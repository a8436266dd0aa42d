//! The servos' tracking lag, measured: how far behind a moving goal a joint follows. A joint is
//! sent a slow sine about its rest angle ([`Probe`]), its position is read back every tick, and
//! the lag is the delay that best lines the positions up with the goals ([`fit_lag`]: the least
//! squares fit of `position(t) ≈ gain · goal(t − lag) + offset` over the delays, the goals
//! interpolated between the ticks they were sent at). For a first-order position loop of time
//! constant τ driven at angular frequency ω the fitted delay is atan(ωτ)/ω (τ for a slow sine);
//! a servo that also waits before acting adds its wait. This is the delay of the turning points
//! too, which is what the scheduler's look-ahead (`tracking_lag_s`) must make up for so that a
//! stop or a turn lands on its beat.

use crate::robot::Joint;

/// The probe's frequency, Hz: one out-and-back a second, a stroke per beat at 120 BPM.
pub const PROBE_HZ: f64 = 1.0;
/// Seconds the probe's swing takes to grow from nothing to its full size (not fitted).
pub const PROBE_FADE_S: f64 = 1.0;
/// Seconds of the full swing that are fitted.
pub const PROBE_STEADY_S: f64 = 4.0;
/// The largest delay looked for, seconds.
pub const MAX_LAG_S: f64 = 0.3;
/// The largest swing of the probe about the rest angle, radians.
pub const MAX_AMPLITUDE_RAD: f64 = 0.15;

/// The goal a joint is sent while its lag is measured: `center + amplitude · fade(t) · sin(2π hz t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    pub center_rad: f64,
    pub amplitude_rad: f64,
    pub hz: f64,
}

impl Probe {
    /// The probe of `joint`: about its rest angle, as large as [`MAX_AMPLITUDE_RAD`] allows inside
    /// its limits less `margin_rad` on each side, at a peak speed of at most half its speed limit.
    /// `None` when the joint has no room to swing 0.02 rad.
    pub fn of(joint: &Joint, margin_rad: f64) -> Option<Probe> {
        let room = (joint.rest_rad - joint.min_rad - margin_rad)
            .min(joint.max_rad - margin_rad - joint.rest_rad);
        let by_speed = 0.5 * joint.max_speed_rad_s / (std::f64::consts::TAU * PROBE_HZ);
        let amplitude = MAX_AMPLITUDE_RAD.min(room).min(by_speed);
        (amplitude >= 0.02).then_some(Probe {
            center_rad: joint.rest_rad,
            amplitude_rad: amplitude,
            hz: PROBE_HZ,
        })
    }

    /// The goal at `t` seconds from the start, radians.
    pub fn at(&self, t: f64) -> f64 {
        let fade = (t / PROBE_FADE_S).clamp(0.0, 1.0);
        self.center_rad
            + self.amplitude_rad * fade * (std::f64::consts::TAU * self.hz * t.max(0.0)).sin()
    }

    /// How long the probe runs, seconds.
    pub fn duration_s(&self) -> f64 {
        PROBE_FADE_S + PROBE_STEADY_S
    }
}

/// A joint's fitted lag.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LagFit {
    /// The delay of the positions behind the goals, seconds.
    pub lag_s: f64,
    /// How much of the goal's swing the joint makes (1 = all of it).
    pub gain: f64,
    /// What the fit leaves unexplained, radians rms.
    pub rms_rad: f64,
    /// Position samples fitted.
    pub samples: usize,
}

/// `(time s, value)` samples in time order, linearly interpolated at `t` (`None` outside them).
fn interpolate(s: &[(f64, f64)], t: f64) -> Option<f64> {
    let k = s.partition_point(|&(x, _)| x <= t);
    if k == 0 || k == s.len() {
        return (k == s.len() && s.last().is_some_and(|&(x, _)| x == t)).then(|| s[k - 1].1);
    }
    let ((t0, y0), (t1, y1)) = (s[k - 1], s[k]);
    Some(if t1 > t0 {
        y0 + (y1 - y0) * (t - t0) / (t1 - t0)
    } else {
        y1
    })
}

/// The lag of positions `read` behind goals `sent` (both `(time s, radians)`, in time order, on one
/// clock), fitting the reads at or after `from_s`: the delay in `[0, max_lag_s]` (0.5 ms steps)
/// whose least squares fit `read ≈ gain · sent(t − delay) + offset` leaves the least error. `None`
/// with fewer than 20 reads to fit or goals that do not move.
pub fn fit_lag(
    sent: &[(f64, f64)],
    read: &[(f64, f64)],
    from_s: f64,
    max_lag_s: f64,
) -> Option<LagFit> {
    const STEP_S: f64 = 0.0005;
    let reads: Vec<(f64, f64)> = read.iter().copied().filter(|&(t, _)| t >= from_s).collect();
    if reads.len() < 20 || !(max_lag_s.is_finite() && max_lag_s >= 0.0) {
        return None;
    }
    let mut best: Option<LagFit> = None;
    let steps = (max_lag_s / STEP_S).round() as usize;
    for i in 0..=steps {
        let d = i as f64 * STEP_S;
        let pairs: Vec<(f64, f64)> = reads
            .iter()
            .filter_map(|&(t, y)| interpolate(sent, t - d).map(|g| (g, y)))
            .collect();
        if pairs.len() < 20 {
            continue;
        }
        let n = pairs.len() as f64;
        let (mg, my) = pairs
            .iter()
            .fold((0.0, 0.0), |(a, b), &(g, y)| (a + g / n, b + y / n));
        let (sgg, sgy) = pairs.iter().fold((0.0, 0.0), |(a, b), &(g, y)| {
            (a + (g - mg) * (g - mg), b + (g - mg) * (y - my))
        });
        if sgg <= 1e-12 {
            return None;
        }
        let gain = sgy / sgg;
        let sse: f64 = pairs
            .iter()
            .map(|&(g, y)| (y - my - gain * (g - mg)).powi(2))
            .sum();
        let rms = (sse / n).sqrt();
        if best.is_none_or(|b| rms < b.rms_rad - 1e-15) {
            best = Some(LagFit {
                lag_s: d,
                gain,
                rms_rad: rms,
                samples: pairs.len(),
            });
        }
    }
    best
}

/// The lag a robot file gets from the joints' fits: their median (the scheduler has one look-ahead
/// for all joints, and the accents a viewer sees are the watched joints' together), rounded to the
/// millisecond. Fits whose joint made less than a third of the swing are left out (a joint held
/// or blocked says nothing of its loop). `None` when no fit is left.
pub fn robot_lag_s(fits: &[LagFit]) -> Option<f64> {
    let mut lags: Vec<f64> = fits
        .iter()
        .filter(|f| f.gain > 1.0 / 3.0)
        .map(|f| f.lag_s)
        .collect();
    if lags.is_empty() {
        return None;
    }
    lags.sort_by(f64::total_cmp);
    let n = lags.len();
    let m = if n % 2 == 1 {
        lags[n / 2]
    } else {
        0.5 * (lags[n / 2 - 1] + lags[n / 2])
    };
    Some((m * 1e3).round() / 1e3)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `(time s, radians)` samples.
    type Series = Vec<(f64, f64)>;

    /// A first-order loop of time constant `tau` that acts `dead` seconds after a goal is sent,
    /// simulated at 1 ms, the goal sent every `tick` s and the position read just before the next.
    fn respond(p: &Probe, tau: f64, dead: f64, tick: f64) -> (Series, Series) {
        let (mut sent, mut read) = (Vec::new(), Vec::new());
        let dt = 0.001;
        let mut x = p.center_rad;
        let mut t = 0.0;
        let mut next_tick = 0.0;
        let mut pending: Vec<(f64, f64)> = Vec::new(); // (acts at, goal)
        let mut goal = p.center_rad;
        while t < p.duration_s() {
            if t >= next_tick - 1e-12 {
                read.push((t, x));
                let g = p.at(t);
                sent.push((t, g));
                pending.push((t + dead, g));
                next_tick += tick;
            }
            while let Some(&(at, g)) = pending.first() {
                if at > t + 1e-12 {
                    break;
                }
                goal = g;
                pending.remove(0);
            }
            x += (goal - x) * dt / tau;
            t += dt;
        }
        (sent, read)
    }

    fn probe() -> Probe {
        Probe {
            center_rad: 0.3,
            amplitude_rad: 0.15,
            hz: PROBE_HZ,
        }
    }

    #[test]
    fn a_first_order_loop_lags_by_its_phase_delay() {
        let p = probe();
        for tau in [0.02, 0.05, 0.08] {
            let (sent, read) = respond(&p, tau, 0.0, 0.01);
            let f = fit_lag(&sent, &read, PROBE_FADE_S, MAX_LAG_S).unwrap();
            let w = std::f64::consts::TAU * p.hz;
            // The goal is held a tick: half a tick more on average.
            let want = (w * tau).atan() / w + 0.005;
            assert!(
                (f.lag_s - want).abs() < 0.003,
                "tau {tau}: fitted {f:?}, want {want}"
            );
            let gain = 1.0 / (1.0 + (w * tau).powi(2)).sqrt();
            assert!((f.gain - gain).abs() < 0.02, "{f:?}, want gain {gain}");
        }
    }

    #[test]
    fn a_servo_that_waits_lags_by_its_wait_more() {
        let p = probe();
        let (sent, read) = respond(&p, 0.05, 0.0, 0.01);
        let (sent2, read2) = respond(&p, 0.05, 0.03, 0.01);
        let a = fit_lag(&sent, &read, PROBE_FADE_S, MAX_LAG_S).unwrap();
        let b = fit_lag(&sent2, &read2, PROBE_FADE_S, MAX_LAG_S).unwrap();
        assert!((b.lag_s - a.lag_s - 0.03).abs() < 0.002, "{a:?} {b:?}");
    }

    #[test]
    fn a_joint_that_does_not_follow_is_left_out() {
        let p = probe();
        let (sent, _) = respond(&p, 0.05, 0.0, 0.01);
        let held: Vec<(f64, f64)> = sent.iter().map(|&(t, _)| (t, 0.3)).collect();
        let f = fit_lag(&sent, &held, PROBE_FADE_S, MAX_LAG_S).unwrap();
        assert!(f.gain.abs() < 1e-9, "{f:?}");
        assert_eq!(robot_lag_s(&[f]), None);
        let ok = LagFit {
            lag_s: 0.0612,
            gain: 0.95,
            rms_rad: 0.001,
            samples: 400,
        };
        let ok2 = LagFit {
            lag_s: 0.0700,
            ..ok
        };
        let ok3 = LagFit {
            lag_s: 0.0500,
            ..ok
        };
        assert_eq!(robot_lag_s(&[ok, f, ok2, ok3]), Some(0.061));
        assert_eq!(robot_lag_s(&[ok, ok2]), Some(0.066));
    }

    #[test]
    fn too_few_reads_or_a_still_goal_give_no_fit() {
        let p = probe();
        let (sent, read) = respond(&p, 0.05, 0.0, 0.01);
        assert_eq!(fit_lag(&sent, &read[..10], 0.0, MAX_LAG_S), None);
        let still: Vec<(f64, f64)> = sent.iter().map(|&(t, _)| (t, 0.3)).collect();
        assert_eq!(fit_lag(&still, &read, PROBE_FADE_S, MAX_LAG_S), None);
    }

    #[test]
    fn the_probe_stays_inside_the_limits_and_under_half_the_speed_limit() {
        let mut j = crate::robot::Joint {
            name: "j".into(),
            bus: 0,
            id: 1,
            model: crate::robot::ServoModel {
                name: "xm430-w350".into(),
                model_number: 1020,
                ticks_per_rev: 4096,
                center_ticks: 2048,
                min_ticks: 0,
                max_ticks: 4095,
            },
            zero_offset_ticks: 0,
            direction: 1,
            min_rad: -1.0,
            max_rad: 0.2,
            max_speed_rad_s: 0.6,
            rest_rad: 0.1,
        };
        let p = Probe::of(&j, 0.02).unwrap();
        assert!(
            (p.amplitude_rad - 0.6 * 0.5 / std::f64::consts::TAU).abs() < 1e-12,
            "{p:?}"
        );
        let (lo, hi, top) = (0..5000).map(|k| k as f64 * 0.001).fold(
            (f64::MAX, f64::MIN, 0.0f64),
            |(lo, hi, top), t| {
                let v = (p.at(t + 0.001) - p.at(t)) / 0.001;
                (lo.min(p.at(t)), hi.max(p.at(t)), top.max(v.abs()))
            },
        );
        assert!(
            lo >= j.min_rad + 0.02 && hi <= j.max_rad - 0.02,
            "{lo} {hi}"
        );
        assert!(top <= 0.5 * j.max_speed_rad_s + 1e-3, "{top}");
        j.max_speed_rad_s = 10.0;
        let p = Probe::of(&j, 0.02).unwrap();
        assert!((p.amplitude_rad - 0.08).abs() < 1e-12, "{p:?}");
        j.rest_rad = 0.19;
        assert_eq!(Probe::of(&j, 0.02), None);
    }
}
