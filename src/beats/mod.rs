//! Beat tracking: the times and strengths of the beats of a song, from its PCM.
//!
//! Two methods ([`Method`]): the seed paper's Find-Beats ([`paper`]), kept faithfully as the
//! baseline, and the default tracker ([`tracker`]: spectral-flux onsets, a local tempo path,
//! Ellis-style dynamic programming, no beats where there is no pulse), whose beats are one member
//! of a committee of trackers voting by mutual agreement ([`committee`]). [`track`] is pure: PCM in,
//! [`BeatTrack`] out. [`eval`] scores beats against a reference the way mir_eval does, and
//! [`parse_beats_file`] reads the `*.beats` annotation format.

use serde::{Deserialize, Serialize};

pub mod committee;
pub mod eval;
pub mod fir;
pub mod meter;
pub mod paper;
pub mod stream;
pub mod tracker;

pub use paper::PaperParams;
pub use tracker::TrackerParams;

use crate::audio::Pcm;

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
    /// How much onset the music carries half-way between the beats against at them
    /// ([`half_way_onset`]): near 1 or more where the half-way points are beats too (the beats
    /// are every other beat of the song's pulse, as a tracker takes a fast song at half tempo),
    /// low where they are the "and" of a slow song. `None` where nothing measured it (fewer than
    /// three beats, a beat file read without its song, JSON written before the field existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_way_onset: Option<f64>,
}

impl BeatTrack {
    /// The beat times, in seconds.
    pub fn times(&self) -> Vec<f64> {
        self.beats.iter().map(|b| b.t).collect()
    }
}

/// [`BeatTrack::half_way_onset`] of the beats at `times` (seconds) in `pcm`: the default
/// tracker's onset strength over all bands ([`tracker::onset_strength`]) half-way between the
/// beats against at them ([`tracker::mid_onset_ratio`], the measure the tracker doubles a slow
/// beat list by). `None` for fewer than three beats.
pub fn half_way_onset(pcm: &Pcm, times: &[f64]) -> Option<f64> {
    if times.len() < 3 {
        return None;
    }
    // The kick band and the harmony's signal are not needed.
    let p = TrackerParams {
        phase_ratio: 0.0,
        harmony_ratio: 0.0,
        ..TrackerParams::default()
    };
    let on = tracker::onset_strength(pcm, &p);
    Some(tracker::mid_onset_ratio(times, &on.all, on.frame_rate))
}

/// Which beat tracker to run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The seed paper's Find-Beats (the baseline).
    Paper,
    /// The default tracker: onsets, tempo path, dynamic programming.
    #[default]
    Default,
}

impl Method {
    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Method::Paper => "paper",
            Method::Default => "default",
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The beats of `pcm` by `method`, with that method's default parameters.
/// `BeatTrack::duration_s` is the PCM's duration.
pub fn track(pcm: &Pcm, method: Method) -> BeatTrack {
    track_in(pcm, method, None)
}

/// The beats of `pcm` by `method`, with the tempo held inside `range` when one is given (a user
/// who knows the song is 80–100 BPM). The paper's method has no tempo to hold and ignores it.
pub fn track_in(pcm: &Pcm, method: Method, range: Option<BpmRange>) -> BeatTrack {
    match method {
        Method::Paper => paper::find_beats(pcm, &PaperParams::default()),
        Method::Default => {
            let mut p = TrackerParams::default();
            if let Some(r) = range {
                r.apply(&mut p);
            }
            tracker::track(pcm, &p)
        }
    }
}

/// A tempo range a user gives, `LO-HI` in BPM (`80-100`); `LO` ≤ `HI`, both in 20–400.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BpmRange {
    /// Slowest tempo, BPM.
    pub lo: f64,
    /// Fastest tempo, BPM.
    pub hi: f64,
}

/// A `--bpm-range` that does not parse.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error(
    "expected a tempo range LO-HI in BPM with 20 <= LO <= HI <= 400 (e.g. 80-100), found {found:?}"
)]
pub struct BpmRangeError {
    /// The text given.
    pub found: String,
}

impl BpmRange {
    /// A validated range.
    pub fn new(lo: f64, hi: f64) -> Result<BpmRange, BpmRangeError> {
        if lo.is_finite()
            && hi.is_finite()
            && (20.0..=400.0).contains(&lo)
            && lo <= hi
            && hi <= 400.0
        {
            Ok(BpmRange { lo, hi })
        } else {
            Err(BpmRangeError {
                found: format!("{lo}-{hi}"),
            })
        }
    }

    /// Holds the default tracker's tempo search inside the range, its prior at the range's
    /// geometric centre.
    pub fn apply(&self, p: &mut TrackerParams) {
        p.min_bpm = self.lo;
        p.max_bpm = self.hi;
        p.prior_bpm = (self.lo * self.hi).sqrt();
        p.committee_min_bpm = self.lo;
        p.committee_max_bpm = self.hi;
    }
}

impl std::str::FromStr for BpmRange {
    type Err = BpmRangeError;
    fn from_str(s: &str) -> Result<BpmRange, BpmRangeError> {
        let bad = || BpmRangeError {
            found: s.to_string(),
        };
        let (lo, hi) = s.trim().split_once('-').ok_or_else(bad)?;
        let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
        let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
        BpmRange::new(lo, hi).map_err(|_| bad())
    }
}

impl std::fmt::Display for BpmRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}-{}", self.lo, self.hi)
    }
}

/// The dominant tempo of a beat list: 60 over the median interval between beats, each interval
/// taken as the mean over four beats when there are at least eight (beats placed on onset frames
/// alternate between two frame counts, and the median of single intervals can fall on either), 0
/// for fewer than two beats.
pub fn tempo_of(beats: &[Beat]) -> f64 {
    let t: Vec<f64> = beats.iter().map(|b| b.t).collect();
    if t.len() < 8 {
        return eval::tempo_bpm(&t);
    }
    let mut d: Vec<f64> = t.windows(5).map(|w| (w[4] - w[0]) / 4.0).collect();
    d.sort_by(f64::total_cmp);
    let m = d[d.len() / 2];
    if m > 0.0 {
        60.0 / m
    } else {
        0.0
    }
}

/// One line of a `*.beats` file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnnotatedBeat {
    /// Seconds from the start of the song.
    pub t: f64,
    /// Position in the bar, 1 for a downbeat (`None` when the line has only a time).
    pub beat_in_bar: Option<u32>,
}

/// A `*.beats` file that does not parse.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum BeatsFileError {
    /// The time field is not a finite, non-negative number.
    #[error("line {line}: expected a time in seconds (a number >= 0), found {found:?}")]
    BadTime { line: usize, found: String },
    /// The beat-in-bar field is not a positive whole number.
    #[error("line {line}: expected the beat in the bar (a whole number >= 1) after the tab, found {found:?}")]
    BadBeatInBar { line: usize, found: String },
    /// Beat times must increase.
    #[error("line {line}: beat time {t} is not after the previous beat {previous}")]
    NotIncreasing { line: usize, t: f64, previous: f64 },
}

/// Parses the `*.beats` format: one beat per line, `time_seconds<TAB>beat_in_bar` (the second
/// field optional; any whitespace separates), `#` starts a comment, blank lines are ignored.
/// Line numbers in errors count from 1.
pub fn parse_beats_file(text: &str) -> Result<Vec<AnnotatedBeat>, BeatsFileError> {
    let mut out: Vec<AnnotatedBeat> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let mut fields = content.split_whitespace();
        let time_field = fields.next().unwrap_or("");
        let t: f64 = time_field
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| BeatsFileError::BadTime {
                line,
                found: time_field.to_string(),
            })?;
        let beat_in_bar = match fields.next() {
            None => None,
            Some(f) => Some(f.parse::<u32>().ok().filter(|&b| b >= 1).ok_or_else(|| {
                BeatsFileError::BadBeatInBar {
                    line,
                    found: f.to_string(),
                }
            })?),
        };
        if let Some(prev) = out.last() {
            if t <= prev.t {
                return Err(BeatsFileError::NotIncreasing {
                    line,
                    t,
                    previous: prev.t,
                });
            }
        }
        out.push(AnnotatedBeat { t, beat_in_bar });
    }
    Ok(out)
}

/// The beat times of a `*.beats` file (see [`parse_beats_file`] for the format and the errors).
pub fn load_beats_file(text: &str) -> Result<Vec<f64>, BeatsFileError> {
    Ok(parse_beats_file(text)?.into_iter().map(|b| b.t).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bpm_range_parses_and_rejects() {
        let r: BpmRange = "80-100".parse().unwrap();
        assert_eq!((r.lo, r.hi), (80.0, 100.0));
        assert_eq!(r.to_string(), "80-100");
        for bad in ["", "80", "100-80", "0-100", "80-900", "a-b", "80-100-120"] {
            assert!(bad.parse::<BpmRange>().is_err(), "{bad:?} parsed");
        }
    }

    #[test]
    fn beats_file_parses_times_bars_and_comments() {
        let text = "# header\n0.000000\t1\n0.5\t2   # inline\n\n1.25\n";
        let beats = parse_beats_file(text).unwrap();
        assert_eq!(beats.len(), 3);
        assert_eq!(
            beats[1],
            AnnotatedBeat {
                t: 0.5,
                beat_in_bar: Some(2)
            }
        );
        assert_eq!(beats[2].beat_in_bar, None);
        assert_eq!(load_beats_file(text).unwrap(), vec![0.0, 0.5, 1.25]);
    }

    #[test]
    fn beats_file_errors_name_the_line() {
        assert_eq!(
            load_beats_file("0.0\t1\nabc\t2\n"),
            Err(BeatsFileError::BadTime {
                line: 2,
                found: "abc".into()
            })
        );
        assert_eq!(
            load_beats_file("0.0\t0\n"),
            Err(BeatsFileError::BadBeatInBar {
                line: 1,
                found: "0".into()
            })
        );
        let e = load_beats_file("1.0\t1\n0.5\t2\n").unwrap_err();
        assert!(e.to_string().starts_with("line 2:"), "{e}");
        assert!(matches!(
            load_beats_file("-1\t1"),
            Err(BeatsFileError::BadTime { line: 1, .. })
        ));
    }

    #[test]
    fn method_names_round_trip() {
        assert_eq!(serde_json::to_string(&Method::Paper).unwrap(), "\"paper\"");
        assert_eq!(
            serde_json::from_str::<Method>("\"default\"").unwrap(),
            Method::Default
        );
        assert_eq!(Method::default(), Method::Default);
    }

    #[test]
    fn tempo_is_sixty_over_the_median_interval() {
        let beats: Vec<Beat> = [0.0, 0.5, 1.0, 1.5, 3.0]
            .iter()
            .map(|&t| Beat { t, strength: 1.0 })
            .collect();
        assert!((tempo_of(&beats) - 120.0).abs() < 1e-9);
        assert_eq!(tempo_of(&beats[..1]), 0.0);
        // Intervals alternating 0.465 and 0.482 s three to one: 128 BPM, not either of them.
        let mut t = 0.0;
        let jittered: Vec<Beat> = (0..40)
            .map(|i| {
                let b = Beat { t, strength: 1.0 };
                t += if i % 4 == 3 { 0.48 } else { 0.465 };
                b
            })
            .collect();
        let tempo = tempo_of(&jittered);
        assert!((tempo - 60.0 / 0.46875).abs() < 0.1, "{tempo}");
    }

    #[test]
    fn track_reports_the_pcm_duration_for_both_methods() {
        let pcm = Pcm {
            samples: vec![0.0; 16_000 * 7],
            sample_rate: 16_000,
        };
        for m in [Method::Paper, Method::Default] {
            let t = track(&pcm, m);
            assert!((t.duration_s - 7.0).abs() < 1e-9);
            assert!(t.beats.is_empty(), "{m}: silence has no beats");
        }
    }
}
