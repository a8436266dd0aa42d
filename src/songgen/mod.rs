//! A seeded song generator with exact beats: a [`Style`] and a seed in, PCM and the beat list out.
//!
//! The music is synthesized (kick, snare, hats, bass, a chord pad and a melodic instrument, see
//! [`synth`]), so every beat time is known exactly, and the styles are chosen to be the hard cases
//! for a beat tracker: snares on the off-beat, half-time feels, triplets, shuffles and 6/8, swing,
//! reggae's one-drop (nothing on beat one, the chords on every "and"), driving eighths whose drums
//! say nothing about the phase and only the harmony marks the beat, breakbeats, tempo ramps and
//! steps, rubato and breathing tempo, drumless passages and a pad alone (no beats listed there),
//! humanized timing, a room (reverb), a cheap speaker (band-limit) and a compressor, at tempi
//! 50–190 BPM. [`suite`] lists a fixed set of such songs from seeds, each tagged as belonging to the
//! tuning or the held-out half; [`demo`] is the project's demo song.
//!
//! Everything here is pure: the same seed and style give the same samples on every machine.

pub mod demo;
pub mod synth;

pub use demo::demo;
pub use synth::Timbre;

use crate::audio::Pcm;
use crate::beats::AnnotatedBeat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use synth::Mix;

/// A rendered song and its exact beats.
#[derive(Clone, Debug)]
pub struct Song {
    /// The mix before normalisation.
    mix: Vec<f64>,
    /// Sample rate, Hz.
    pub sample_rate: u32,
    /// The beats (time, position in the bar).
    pub beats: Vec<AnnotatedBeat>,
    /// The beats as a `*.beats` file, with a header.
    pub beats_text: String,
}

impl Song {
    fn from_mix(mix: Vec<f64>, sample_rate: u32, beats: Vec<(f64, u32)>, text: String) -> Song {
        Song {
            mix,
            sample_rate,
            beats: beats
                .into_iter()
                .map(|(t, b)| AnnotatedBeat {
                    t,
                    beat_in_bar: Some(b),
                })
                .collect(),
            beats_text: text,
        }
    }

    /// The gain that puts the mix's peak at 0.89 of full scale.
    fn scale(&self) -> f64 {
        let peak = self.mix.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        0.89 / peak.max(1e-9)
    }

    /// The song as 16-bit samples, peak at 0.89 of full scale.
    pub fn samples_i16(&self) -> Vec<i16> {
        let scale = self.scale();
        self.mix
            .iter()
            .map(|x| (x * scale * 32767.0).round() as i16)
            .collect()
    }

    /// The song as PCM (the 16-bit samples, as a decoder would return them).
    pub fn pcm(&self) -> Pcm {
        Pcm {
            samples: self
                .samples_i16()
                .into_iter()
                .map(|s| s as f32 / 32768.0)
                .collect(),
            sample_rate: self.sample_rate,
        }
    }

    /// Length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.mix.len() as f64 / self.sample_rate as f64
    }

    /// The beat times, seconds.
    pub fn times(&self) -> Vec<f64> {
        self.beats.iter().map(|b| b.t).collect()
    }

    /// Writes the song as a mono 16-bit WAV.
    pub fn write_wav(&self, path: &std::path::Path) -> Result<(), hound::Error> {
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: self.sample_rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(path, spec)?;
        for s in self.samples_i16() {
            w.write_sample(s)?;
        }
        w.finalize()
    }
}

/// The groove: which drums play where, the metre and the subdivision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feel {
    /// Kick on 1 and 3, snare on 2 and 4, eighth hats.
    Rock,
    /// Kick on every beat, clap on 2 and 4, open hats on the "and".
    FourOnFloor,
    /// The snare and the bass on every "and", the kick soft on 1 and 3.
    OffbeatSnare,
    /// Kick on 1, the only snare on 3: it sounds half as fast as it is.
    HalfTime,
    /// Triplet swing: hats on the first and third triplet, walking bass.
    Shuffle,
    /// 6/8: two dotted-quarter beats a bar, three eighths each.
    SixEight,
    /// 3/4: bass on 1, chords on 2 and 3.
    Waltz,
    /// One-drop: kick and snare together on 3 only, organ chords on every "and".
    Reggae,
    /// Syncopated kicks at a fast tempo (drum and bass).
    Breakbeat,
    /// No drums at all: bass and an arpeggio.
    Drumless,
    /// Sixteenth hats, syncopated kick, snare on 2 and 4.
    Funk,
    /// Slow, sparse: kick on 1, a soft snare on 3, piano and strings.
    Ballad,
    /// Driving eighths whose drums say nothing about the phase: the kick on every eighth alike,
    /// the snare and organ stabs on every "and", the bass in eighths; only the harmony marks the
    /// beat (the bass changes note on every beat, the chord every two beats).
    HarmonyLed,
    /// A hemiola over 4/4: the kick and the bass on every third eighth (every dotted quarter,
    /// across the bar lines: eight of them in three bars), the hats on the eighths; the snare on
    /// two and four, the chords (a new one every bar), the bass's notes (the root, then the fifth
    /// from beat three) and the melody's louder notes on the beat keep the written beat, while
    /// the low band's level two thirds as fast as the beat sounds strongest.
    Hemiola,
    /// 3+3+2 in every bar: the kick and the bass on the first, fourth and seventh eighth, the
    /// snare on the second and fourth beat, the hats on the eighths.
    ThreeThreeTwo,
}

impl Feel {
    /// The feels [`suite`] cycles through for its first 48 songs, in order ([`Feel::HarmonyLed`]
    /// comes after them).
    pub const ALL: [Feel; 12] = [
        Feel::Rock,
        Feel::FourOnFloor,
        Feel::OffbeatSnare,
        Feel::HalfTime,
        Feel::Shuffle,
        Feel::SixEight,
        Feel::Waltz,
        Feel::Reggae,
        Feel::Breakbeat,
        Feel::Drumless,
        Feel::Funk,
        Feel::Ballad,
    ];

    /// Beats per bar and subdivisions per beat.
    pub fn metre(self) -> (usize, usize) {
        match self {
            Feel::SixEight => (2, 3),
            Feel::Waltz => (3, 2),
            Feel::Shuffle => (4, 3),
            _ => (4, 2),
        }
    }

    /// The tempo range (BPM of the annotated beat) [`suite`] draws from.
    pub fn tempo_range(self) -> (f64, f64) {
        match self {
            Feel::Rock => (90.0, 160.0),
            Feel::FourOnFloor => (110.0, 140.0),
            Feel::OffbeatSnare => (90.0, 180.0),
            Feel::HalfTime => (120.0, 180.0),
            Feel::Shuffle => (80.0, 140.0),
            Feel::SixEight => (50.0, 90.0),
            Feel::Waltz => (90.0, 180.0),
            Feel::Reggae => (70.0, 100.0),
            Feel::Breakbeat => (160.0, 190.0),
            Feel::Drumless => (70.0, 130.0),
            Feel::Funk => (90.0, 115.0),
            Feel::Ballad => (60.0, 75.0),
            Feel::HarmonyLed => (90.0, 150.0),
            Feel::Hemiola | Feel::ThreeThreeTwo => (140.0, 160.0),
        }
    }

    /// The name in kebab case.
    pub fn name(self) -> &'static str {
        match self {
            Feel::Rock => "rock",
            Feel::FourOnFloor => "four-on-floor",
            Feel::OffbeatSnare => "offbeat-snare",
            Feel::HalfTime => "half-time",
            Feel::Shuffle => "shuffle",
            Feel::SixEight => "six-eight",
            Feel::Waltz => "waltz",
            Feel::Reggae => "reggae",
            Feel::Breakbeat => "breakbeat",
            Feel::Drumless => "drumless",
            Feel::Funk => "funk",
            Feel::Ballad => "ballad",
            Feel::HarmonyLed => "harmony-led",
            Feel::Hemiola => "hemiola",
            Feel::ThreeThreeTwo => "three-three-two",
        }
    }
}

/// How the tempo moves over the song.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum TempoCurve {
    /// One tempo throughout.
    Steady,
    /// A linear ramp from the style's tempo to `to_bpm` over the song.
    Ramp { to_bpm: f64 },
    /// A jump to `to_bpm` at `at_s` seconds (at the next bar line).
    Step { at_s: f64, to_bpm: f64 },
    /// Rubato: the tempo swings by ±`depth` (a fraction) with period `period_s`.
    Rubato { depth: f64, period_s: f64 },
    /// Breathing: two slow sinusoids of ±`depth` / 2 each (periods 6–14 s and 20–40 s).
    Breathing { depth: f64, p1_s: f64, p2_s: f64 },
}

/// A phrase that plays another groove over the same beats and harmony.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variation {
    /// Syncopated pushes: the kick and the bass hit hardest on the "and" of two and of four (and
    /// the "and" of three every other bar), beat one only softly, so the loudest low-band onsets
    /// fall between the beats; the snare stays on two and four, the hats on the eighths.
    Push,
    /// A half-time feel: the kick on one, the only snare on three, the hats in quarters, the
    /// bass once a bar: it sounds half as fast as the beats.
    HalfTime,
    /// An off-beat-accented passage: the kick, the bass (the bar's root, repeated) and an open hat
    /// on every "and", the snare soft on two and four and nothing else of the drums on the beat,
    /// so the loudest low onsets fall between the beats; the chords and the bass note still change
    /// at the bar line and the melody's notes on the beat stay the louder, so the harmony, the
    /// melody and the soft snare keep the beat.
    Offbeat,
}

/// Everything about a song but its seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Style {
    /// The groove.
    pub feel: Feel,
    /// Tempo of the annotated beat at the start, BPM.
    pub bpm: f64,
    /// How the tempo moves.
    pub tempo: TempoCurve,
    /// Where the "and" of a straight beat falls, as a fraction of the beat (0.5 straight, 0.67
    /// a full triplet swing).
    pub swing: f64,
    /// The melodic instrument.
    pub timbre: Timbre,
    /// Drums drop out for the last four bars of every sixteen (the beats go on).
    pub breaks: bool,
    /// A passage of this many seconds of a pad alone, with no beats listed, near the middle (0: none).
    pub pad_gap_s: f64,
    /// Per-note timing noise, standard deviation in ms (the beats stay exact).
    pub humanize_ms: f64,
    /// Every other phrase of `variation_bars` bars (the second, fourth, …) plays this variation
    /// of the groove instead of the feel's own drums and bass (`None`: the feel throughout).
    pub variation: Option<Variation>,
    /// The length of the phrases that `variation` alternates with the feel, bars. Default 8.
    pub variation_bars: usize,
    /// A fermata of this many beats at the first bar line after the middle (0: none): the drums
    /// and the beat stop, a chord is held, and the groove restarts when it ends, so a fermata of
    /// a whole number of beats and a half puts the new beats half-way between the old grid's. No
    /// beats are listed inside it.
    pub fermata_beats: f64,
    /// A room: reverb time (s) and wet fraction; `None` for a dry mix.
    pub room: Option<(f64, f64)>,
    /// A cheap speaker: high-pass and low-pass corners (Hz); `None` for full range.
    pub speaker: Option<(f64, f64)>,
    /// A compressor's threshold (fraction of the peak) and ratio; `None` for none.
    pub compressor: Option<(f64, f64)>,
    /// Length, seconds.
    pub duration_s: f64,
    /// Sample rate, Hz.
    pub sample_rate: u32,
}

impl Default for Style {
    fn default() -> Self {
        Style {
            feel: Feel::Rock,
            bpm: 120.0,
            tempo: TempoCurve::Steady,
            swing: 0.5,
            timbre: Timbre::Piano,
            breaks: false,
            pad_gap_s: 0.0,
            humanize_ms: 0.0,
            variation: None,
            variation_bars: 8,
            fermata_beats: 0.0,
            room: None,
            speaker: None,
            compressor: None,
            duration_s: 30.0,
            sample_rate: 22_050,
        }
    }
}

impl TempoCurve {
    /// The tempo at time `t` for a song starting at `bpm` and `duration_s` long.
    fn bpm_at(&self, bpm: f64, t: f64, duration_s: f64) -> f64 {
        use std::f64::consts::TAU;
        match *self {
            TempoCurve::Steady => bpm,
            TempoCurve::Ramp { to_bpm } => bpm + (to_bpm - bpm) * (t / duration_s).clamp(0.0, 1.0),
            TempoCurve::Step { at_s, to_bpm } => {
                if t >= at_s {
                    to_bpm
                } else {
                    bpm
                }
            }
            TempoCurve::Rubato { depth, period_s } => {
                bpm * (1.0 + depth * (TAU * t / period_s.max(1.0)).sin())
            }
            TempoCurve::Breathing { depth, p1_s, p2_s } => {
                bpm * (1.0
                    + 0.5 * depth * (TAU * t / p1_s.max(1.0)).sin()
                    + 0.5 * depth * (TAU * t / p2_s.max(1.0) + 1.3).sin())
            }
        }
    }
}

/// A drum or instrument hit: beat in the bar, fraction of the beat, gain.
type Hit = (usize, f64, f64);

/// A hi-hat hit: beat in the bar, fraction of the beat, gain, open.
type HatHit = (usize, f64, f64, bool);

/// The drums of a [`Variation`] in a bar of `bpb` beats.
fn variation_pattern(v: Variation, bpb: usize, bar: usize) -> (Vec<Hit>, Vec<Hit>, Vec<HatHit>) {
    let mut kick = Vec::new();
    let mut snare = Vec::new();
    let mut hats = Vec::new();
    match v {
        Variation::Push => {
            kick.push((0, 0.0, 0.45));
            for b in (1..bpb).step_by(2) {
                kick.push((b, 0.5, 1.0));
                snare.push((b, 0.0, 0.7));
            }
            if bar % 2 == 1 && bpb > 2 {
                kick.push((2, 0.5, 0.85));
            }
            for b in 0..bpb {
                hats.push((b, 0.0, 0.4, false));
                hats.push((b, 0.5, 0.4, false));
            }
        }
        Variation::HalfTime => {
            kick.push((0, 0.0, 1.0));
            if bpb > 2 {
                snare.push((2, 0.0, 1.0));
            }
            for b in 0..bpb {
                hats.push((b, 0.0, 0.4, false));
            }
        }
        Variation::Offbeat => {
            for b in 0..bpb {
                kick.push((b, 0.5, if b % 2 == 0 { 1.0 } else { 0.8 }));
                hats.push((b, 0.5, 0.5, true));
            }
            for b in (1..bpb).step_by(2) {
                snare.push((b, 0.0, 0.5));
            }
        }
    }
    (kick, snare, hats)
}

/// The bass notes of a [`Variation`]: (beat, fraction, semitones above the root, gain).
fn variation_bass(v: Variation, bpb: usize) -> Vec<(usize, f64, f64, f64)> {
    match v {
        Variation::Push => {
            let mut n = vec![(0, 0.0, 0.0, 0.3)];
            for b in (1..bpb).step_by(2) {
                n.push((b, 0.5, if b == 1 { 7.0 } else { 12.0 }, 0.6));
            }
            n
        }
        Variation::HalfTime => vec![(0, 0.0, 0.0, 0.6)],
        Variation::Offbeat => (0..bpb).map(|b| (b, 0.5, 0.0, 0.55)).collect(),
    }
}

fn drum_pattern(feel: Feel, bar: usize) -> (Vec<Hit>, Vec<Hit>, Vec<HatHit>) {
    let (bpb, sub) = feel.metre();
    let mut kick = Vec::new();
    let mut snare = Vec::new();
    let mut hats = Vec::new(); // (beat, frac, gain, open)
    let eighths = |hats: &mut Vec<HatHit>, g: f64| {
        for b in 0..bpb {
            for s in 0..sub {
                hats.push((
                    b,
                    s as f64 / sub as f64,
                    if s == 0 { g } else { 0.8 * g },
                    false,
                ));
            }
        }
    };
    match feel {
        Feel::Rock => {
            kick.extend([(0, 0.0, 1.0), (2, 0.0, 0.9)]);
            if bar % 2 == 1 {
                kick.push((2, 0.5, 0.6));
            }
            snare.extend([(1, 0.0, 0.8), (3, 0.0, 0.8)]);
            eighths(&mut hats, 0.6);
        }
        Feel::FourOnFloor => {
            for b in 0..4 {
                kick.push((b, 0.0, 1.0));
                hats.push((b, 0.5, 0.6, true));
            }
            snare.extend([(1, 0.0, 0.5), (3, 0.0, 0.5)]);
        }
        Feel::OffbeatSnare => {
            kick.extend([(0, 0.0, 0.7), (2, 0.0, 0.6)]);
            for b in 0..4 {
                snare.push((b, 0.5, 1.0));
                hats.push((b, 0.0, 0.3, false));
            }
        }
        Feel::HalfTime => {
            kick.extend([(0, 0.0, 1.0), (2, 0.75, 0.5)]);
            if bar % 2 == 1 {
                kick.push((3, 0.5, 0.5));
            }
            snare.push((2, 0.0, 1.0));
            eighths(&mut hats, 0.5);
        }
        Feel::Shuffle => {
            kick.extend([(0, 0.0, 1.0), (2, 0.0, 0.9)]);
            snare.extend([(1, 0.0, 0.8), (3, 0.0, 0.8)]);
            for b in 0..4 {
                hats.push((b, 0.0, 0.6, false));
                hats.push((b, 2.0 / 3.0, 0.5, false));
            }
        }
        Feel::SixEight => {
            kick.push((0, 0.0, 1.0));
            if bar % 2 == 1 {
                kick.push((1, 2.0 / 3.0, 0.5));
            }
            snare.push((1, 0.0, 0.8));
            eighths(&mut hats, 0.5);
        }
        Feel::Waltz => {
            kick.push((0, 0.0, 1.0));
            snare.extend([(1, 0.0, 0.35), (2, 0.0, 0.35)]);
            for b in 0..3 {
                hats.push((b, 0.0, 0.4, false));
            }
        }
        Feel::Reggae => {
            kick.push((2, 0.0, 1.0));
            snare.push((2, 0.0, 0.6));
            for b in 0..4 {
                hats.push((b, 0.0, 0.3, false));
                hats.push((b, 0.5, 0.45, false));
            }
        }
        Feel::Breakbeat => {
            kick.extend([(0, 0.0, 1.0), (1, 0.5, 0.7), (2, 0.5, 0.8)]);
            snare.extend([(1, 0.0, 0.9), (3, 0.0, 0.9)]);
            if bar % 2 == 1 {
                snare.push((3, 0.75, 0.4));
            }
            eighths(&mut hats, 0.4);
        }
        Feel::Drumless => {}
        Feel::Funk => {
            kick.extend([(0, 0.0, 1.0), (1, 0.75, 0.6), (2, 0.5, 0.8)]);
            snare.extend([(1, 0.0, 0.85), (3, 0.0, 0.85), (3, 0.75, 0.3)]);
            for b in 0..4 {
                for q in 0..4 {
                    hats.push((b, q as f64 / 4.0, if q == 0 { 0.5 } else { 0.35 }, false));
                }
            }
        }
        Feel::Ballad => {
            kick.push((0, 0.0, 0.8));
            snare.push((2, 0.0, 0.4));
            for b in 0..4 {
                hats.push((b, 0.0, 0.25, false));
            }
        }
        Feel::HarmonyLed => {
            for b in 0..4 {
                kick.push((b, 0.0, 0.8));
                kick.push((b, 0.5, 0.8));
                snare.push((b, 0.5, 0.9));
                hats.push((b, 0.0, 0.35, false));
                hats.push((b, 0.5, 0.35, false));
            }
        }
        Feel::Hemiola | Feel::ThreeThreeTwo => {
            for (b, f, g) in grouped_eighths(feel, bar) {
                kick.push((b, f, g));
            }
            snare.extend([(1, 0.0, 0.8), (3, 0.0, 0.8)]);
            for b in 0..4 {
                hats.push((b, 0.0, 0.4, false));
                hats.push((b, 0.5, 0.4, false));
            }
        }
    }
    (kick, snare, hats)
}

/// Where the kick and the bass of [`Feel::Hemiola`] and [`Feel::ThreeThreeTwo`] fall in bar `bar`
/// (of four beats, in eighths): every third eighth counted from the song's start (a dotted-quarter
/// pulse across the bar lines), or the first, fourth and seventh eighth of every bar; each
/// (beat, fraction of the beat, gain).
fn grouped_eighths(feel: Feel, bar: usize) -> Vec<Hit> {
    (0..8)
        .filter(|&e| match feel {
            Feel::Hemiola => (bar * 8 + e) % 3 == 0,
            _ => e % 3 == 0,
        })
        .map(|e| (e / 2, 0.5 * (e % 2) as f64, 1.0))
        .collect()
}

/// Renders `style` with `seed`: the same pair gives the same song everywhere.
pub fn render(seed: u64, style: &Style) -> Song {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sr = style.sample_rate.clamp(8_000, 96_000);
    let duration = style.duration_s.max(1.0);
    let (bpb, sub) = style.feel.metre();
    let lead_in: f64 = rng.gen_range(0.2..1.2);
    // Beat times bar by bar, with the pad-alone gap (if any) at a bar line near the middle.
    let mut bars: Vec<Vec<f64>> = Vec::new();
    let mut gap: Option<(f64, f64)> = None;
    let mut fermata: Option<(f64, f64)> = None;
    let mut t = lead_in;
    let tail = 1.0;
    let beat_len = |t: f64| {
        60.0 / style
            .tempo
            .bpm_at(style.bpm, t, duration)
            .clamp(20.0, 400.0)
    };
    while t + bpb as f64 * beat_len(t) < duration - tail {
        if style.pad_gap_s > 0.0 && gap.is_none() && t > 0.45 * duration {
            gap = Some((t, t + style.pad_gap_s));
            t += style.pad_gap_s;
            continue;
        }
        if style.fermata_beats > 0.0 && fermata.is_none() && t > 0.5 * duration {
            let len = style.fermata_beats * beat_len(t);
            fermata = Some((t, t + len));
            t += len;
            continue;
        }
        let mut bar = Vec::with_capacity(bpb);
        for _ in 0..bpb {
            bar.push(t);
            t += beat_len(t);
        }
        bars.push(bar);
    }
    let mut flat: Vec<f64> = bars.iter().flatten().copied().collect();
    let end_t = t; // where the next beat would be
    flat.push(end_t);
    let next_beat = |bar: usize, b: usize| -> f64 {
        let i = bars[..bar].iter().map(|x| x.len()).sum::<usize>() + b + 1;
        let n = flat[i];
        // Across the gap or the fermata, the beat length continues as before it.
        for (g0, _) in gap.iter().chain(&fermata) {
            if bars[bar][b] < *g0 && n > *g0 {
                return bars[bar][b] + beat_len(bars[bar][b]);
            }
        }
        n
    };
    let mut mix = Mix::new(duration, sr, ChaCha8Rng::seed_from_u64(seed ^ 0x5EED));
    let h = style.humanize_ms * 1e-3;
    let mut jitter = {
        let mut r = ChaCha8Rng::seed_from_u64(seed.wrapping_add(7));
        let bias: Vec<f64> = (0..5).map(|_| gauss(&mut r) * 0.5 * h).collect();
        move |inst: usize| bias[inst] + gauss(&mut r) * h
    };
    let key = rng.gen_range(-5i32..=5) as f64;
    let progressions: [[f64; 4]; 4] = [
        [0.0, -4.0, 3.0, -2.0],
        [0.0, 5.0, -5.0, 0.0],
        [0.0, 3.0, 5.0, -2.0],
        [0.0, -2.0, -4.0, -5.0],
    ];
    let prog = progressions[rng.gen_range(0..4)];
    let minor = rng.gen_bool(0.5);
    let kick_hz: f64 = rng.gen_range(42.0..60.0);
    let kick_decay: f64 = rng.gen_range(0.12..0.3);
    let snare_hz: f64 = rng.gen_range(160.0..240.0);
    let swing = style.swing.clamp(0.5, 0.75);
    let mut text = format!(
        "# danced songgen seed {seed}: {} at {:.1} BPM; exact beat times (s) and beat-in-bar\n",
        style.feel.name(),
        style.bpm
    );
    if let Some((g0, g1)) = gap {
        let _ = writeln!(text, "# pad alone, no beats, {g0:.3}-{g1:.3} s");
    }
    if let Some((f0, f1)) = fermata {
        let _ = writeln!(text, "# fermata, no beats, {f0:.3}-{f1:.3} s");
    }
    let mut beats = Vec::new();
    for (bi, bar) in bars.iter().enumerate() {
        let root = 45.0 + key + prog[bi % 4];
        // A chord for each half of the bar, where the harmony moves every two beats.
        let half_root = |b: usize| 45.0 + key + prog[(2 * bi + b / 2) % 4];
        let third = if minor && bi % 4 == 0 { 3.0 } else { 4.0 };
        let chord = [root + 12.0, root + 12.0 + third, root + 19.0];
        let at = |b: usize, frac: f64| -> f64 {
            let f = if sub == 2 && (frac - 0.5).abs() < 1e-9 {
                swing
            } else {
                frac
            };
            bar[b] + f * (next_beat(bi, b) - bar[b])
        };
        let bar_len = next_beat(bi, bpb - 1) - bar[0];
        let drums_on = !(style.breaks && bi % 16 >= 12);
        let varied = style
            .variation
            .filter(|_| (bi / style.variation_bars.max(1)) % 2 == 1);
        for (b, &bt) in bar.iter().enumerate() {
            let _ = writeln!(text, "{bt:.6}\t{}", b + 1);
            beats.push((bt, b as u32 + 1));
        }
        if drums_on {
            let (kick, snare, hats) = match varied {
                Some(v) => variation_pattern(v, bpb, bi),
                None => drum_pattern(style.feel, bi),
            };
            for (b, f, g) in kick {
                let tt = at(b, f) + jitter(0);
                mix.kick_tuned(tt, g, kick_hz, kick_decay);
            }
            for (b, f, g) in snare {
                let tt = at(b, f) + jitter(1);
                mix.snare_tuned(tt, g, snare_hz);
            }
            for (b, f, g, open) in hats {
                let tt = at(b, f) + jitter(2);
                mix.hat(tt, open, g);
            }
        }
        // Bass.
        let beat_len_here = bar_len / bpb as f64;
        match style.feel {
            _ if varied.is_some() => {
                for (b, f, n, g) in variation_bass(varied.unwrap_or(Variation::Push), bpb) {
                    mix.bass(at(b, f) + jitter(3), root + n, beat_len_here * 0.4, g);
                }
            }
            Feel::OffbeatSnare | Feel::Reggae => {
                for b in 0..bpb {
                    let tt = at(b, 0.5) + jitter(3);
                    mix.bass(
                        tt,
                        root + if b % 2 == 0 { 0.0 } else { 7.0 },
                        beat_len_here * 0.35,
                        0.5,
                    );
                }
                if style.feel == Feel::OffbeatSnare {
                    mix.bass(at(0, 0.0) + jitter(3), root, beat_len_here * 0.3, 0.35);
                }
            }
            Feel::HarmonyLed => {
                // Eighths, a new note on every beat and the same note on its "and".
                let walk = [0.0, 7.0, 12.0, 7.0];
                for (b, w) in walk.iter().enumerate().take(bpb) {
                    for f in [0.0, 0.5] {
                        let n = half_root(b) + w;
                        mix.bass(at(b, f) + jitter(3), n, beat_len_here * 0.4, 0.5);
                    }
                }
            }
            Feel::Hemiola | Feel::ThreeThreeTwo => {
                // The rhythm in threes, the notes on the written beat: the root in the bar's
                // first half, the fifth in its second.
                for (b, f, _) in grouped_eighths(style.feel, bi) {
                    let n = root + if b < 2 { 0.0 } else { 7.0 };
                    mix.bass(at(b, f) + jitter(3), n, beat_len_here * 0.6, 0.55);
                }
            }
            Feel::Shuffle => {
                let walk = [0.0, 4.0, 7.0, 9.0];
                for (b, w) in walk.iter().enumerate().take(bpb) {
                    mix.bass(at(b, 0.0) + jitter(3), root + w, beat_len_here * 0.6, 0.5);
                }
            }
            Feel::Waltz => {
                mix.bass(at(0, 0.0) + jitter(3), root, beat_len_here * 0.8, 0.6);
            }
            Feel::SixEight => {
                mix.bass(at(0, 0.0) + jitter(3), root, beat_len_here * 0.9, 0.55);
                mix.bass(
                    at(1, 0.0) + jitter(3),
                    root + 7.0,
                    beat_len_here * 0.9,
                    0.45,
                );
            }
            _ => {
                for b in 0..bpb {
                    let tt = at(b, 0.0) + jitter(3);
                    mix.bass(
                        tt,
                        root + if b == 2 { 7.0 } else { 0.0 },
                        beat_len_here * 0.45,
                        0.5,
                    );
                    if matches!(style.feel, Feel::Rock | Feel::FourOnFloor | Feel::Funk) {
                        mix.bass(
                            at(b, 0.5) + jitter(3),
                            root + 12.0,
                            beat_len_here * 0.35,
                            0.35,
                        );
                    }
                }
            }
        }
        // Harmony: a pad (or strings) per bar, and the melodic instrument.
        if style.feel == Feel::HarmonyLed {
            for h in 0..2 {
                let r = half_root(2 * h);
                let c = [r + 12.0, r + 16.0, r + 19.0];
                mix.pad(at(2 * h, 0.0), &c, 2.0 * beat_len_here, 0.02, 0.3);
            }
        } else if style.timbre == Timbre::Strings {
            for &n in &chord {
                mix.note(bar[0] + jitter(4), Timbre::Strings, n, bar_len, 0.25);
            }
        } else {
            mix.pad(bar[0], &chord, bar_len, 0.3, 0.3);
        }
        let inst = if style.timbre == Timbre::Strings {
            Timbre::Piano
        } else {
            style.timbre
        };
        match style.feel {
            Feel::Reggae | Feel::OffbeatSnare | Feel::HarmonyLed => {
                // Chords on every "and" (the skank).
                for b in 0..bpb {
                    let tt = at(b, 0.5) + jitter(4);
                    let chord = if style.feel == Feel::HarmonyLed {
                        let r = half_root(b);
                        [r + 12.0, r + 16.0, r + 19.0]
                    } else {
                        chord
                    };
                    for &n in &chord {
                        mix.note(tt, Timbre::Organ, n, beat_len_here * 0.25, 0.25);
                    }
                }
            }
            Feel::Waltz => {
                for b in 1..3 {
                    let tt = at(b, 0.0) + jitter(4);
                    for &n in &chord {
                        mix.note(tt, inst, n, beat_len_here * 0.5, 0.25);
                    }
                }
            }
            _ => {
                // An arpeggio on the subdivisions, louder on the beat.
                let tones = [chord[0], chord[1], chord[2], chord[1] + 12.0];
                let mut k = bi;
                for b in 0..bpb {
                    for s in 0..sub {
                        let frac = s as f64 / sub as f64;
                        let tt = at(b, frac) + jitter(4);
                        let g = if s == 0 { 0.45 } else { 0.25 };
                        mix.note(tt, inst, tones[k % 4] + 12.0, beat_len_here / sub as f64, g);
                        k += 1;
                    }
                }
            }
        }
    }
    if let Some((f0, f1)) = fermata {
        // The held chord: the last bar's harmony, struck once.
        let r = 57.0 + key + prog[bars.iter().filter(|b| b[0] < f0).count() % 4];
        mix.pad(f0, &[r, r + 4.0, r + 7.0], f1 - f0, 0.02, 0.5);
        mix.bass(f0, r - 12.0, (f1 - f0) * 0.9, 0.5);
    }
    if let Some((g0, g1)) = gap {
        let mut c = g0;
        let mut k = 0;
        while c < g1 - 1e-9 {
            let r = 57.0 + key + prog[k % 4];
            mix.pad(c, &[r, r + 4.0, r + 7.0], 2.0, 0.8, 0.5);
            c += 2.0;
            k += 1;
        }
    }
    if let Some((rt, wet)) = style.room {
        synth::reverb(&mut mix.buf, sr, rt, wet);
    }
    if let Some((lo, hi)) = style.speaker {
        synth::band_limit(&mut mix.buf, sr, lo, hi);
    }
    if let Some((thr, ratio)) = style.compressor {
        synth::compress(&mut mix.buf, sr, thr, ratio);
    }
    beats.retain(|&(t, _)| t < duration);
    Song::from_mix(mix.buf, sr, beats, text)
}

fn gauss(r: &mut ChaCha8Rng) -> f64 {
    // Box-Muller.
    let u1: f64 = r.gen_range(1e-12..1.0);
    let u2: f64 = r.gen_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// One song of the synthetic suite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuiteSong {
    /// `sNN-feel-BPM`.
    pub name: String,
    /// The seed it renders from.
    pub seed: u64,
    /// Its style.
    pub style: Style,
    /// In the tuning half (true) or the held-out half.
    pub tune: bool,
}

/// Where [`suite`]'s songs of grooves that change on the way start: phrases of syncopated pushes
/// ([`Variation::Push`]), a fermata after which the beat restarts half a beat off the old grid
/// ([`Style::fermata_beats`]), half-time phrases ([`Variation::HalfTime`]) and pushes over a
/// breathing tempo (two sinusoids of ±4–6 % each) with humanized timing, in that order, two songs of each in turn
/// (the first in the tuning half, the second held out), 45 s each.
pub const HARD_FROM: usize = 56;

/// From this song of [`suite`] on, a fifth kind of changing groove joins the four of
/// [`HARD_FROM`] in turn: phrases of pushes heard through a cheap speaker (a high-pass at
/// 100–300 Hz), which takes the body of the soft kick on the beat away and leaves the pushes'
/// kick and bass on the "and" the loudest low sound (the songs before are unchanged).
pub const PUSH_SPEAKER_FROM: usize = 104;

/// From this song of [`suite`] on, two more kinds of changing groove take turns (two songs of
/// each, the songs before unchanged), each a passage whose drums leave the beat for a long
/// stretch: a phrase of pushes ([`Variation::Push`]) that starts half-way and lasts to the end
/// (no return to the kick on the beat), over a breathing tempo with humanized timing, through a
/// cheap speaker (a high-pass at 100–300 Hz); and a middle third
/// whose drums and bass are all on the "and" ([`Variation::Offbeat`]) between two thirds of the
/// feel's own groove.
pub const SECTION_FROM: usize = 136;

/// From this song of [`suite`] on (the songs before unchanged), two feels whose metrical level is
/// easy to mistake take turns, two songs of each, 30 s with the seed's own tempo curve and
/// colouring like the first 48: the half-time feel at 125–150 BPM ([`Feel::HalfTime`]: the kick
/// on one and the snare on three sound half as fast as the beat the hats, bass and melody mark),
/// and reggae at 70–85 BPM ([`Feel::Reggae`]: the hi-hat on every "and" louder than on the beat,
/// the bass and the chords on the "and", the kick and snare on three, so the eighths sound like
/// the beat).
pub const LEVEL_FROM: usize = 152;

/// From this song of [`suite`] on (the songs before unchanged), two grooves whose accents group
/// the eighths in threes take turns, two songs of each, 30 s at 140–160 BPM with the seed's own
/// tempo curve and colouring: the hemiola ([`Feel::Hemiola`]: the kick and bass on every dotted
/// quarter, so a level two thirds as fast as the beat, a 3:2 confusion, sounds strongest) and
/// 3+3+2 in every bar ([`Feel::ThreeThreeTwo`]).
pub const METER_FROM: usize = 184;

/// The synthetic suite: `n` songs, the first 48 cycling through [`Feel::ALL`], each with a tempo
/// curve, a timbre and colouring drawn from its seed. Rounds of twelve alternate between the tuning
/// half (rounds 0, 2, …) and the held-out half (rounds 1, 3, …), so both halves hold every feel.
/// Songs from 48 on are [`Feel::HarmonyLed`] (a hard case added later, so the first 48 stay as they
/// were), alternately in the tuning half (even) and the held-out half (odd); from [`HARD_FROM`] on,
/// grooves that change on the way (see there), likewise alternating.
pub fn suite(n: usize) -> Vec<SuiteSong> {
    (0..n)
        .map(|i| {
            let seed = 1000 + i as u64;
            let late = i >= 4 * Feel::ALL.len();
            // From `PUSH_SPEAKER_FROM` on, a fifth kind joins the four in turn; from
            // `SECTION_FROM` on, two others take turns.
            let kinds = if i >= PUSH_SPEAKER_FROM { 5 } else { 4 };
            let level = if i >= METER_FROM {
                Some(2 + ((i - METER_FROM) / 2) % 2)
            } else {
                (i >= LEVEL_FROM).then(|| ((i - LEVEL_FROM) / 2) % 2)
            };
            let hard = if level.is_some() {
                None
            } else if i >= SECTION_FROM {
                Some(5 + ((i - SECTION_FROM) / 2) % 2)
            } else {
                (i >= HARD_FROM).then(|| ((i - HARD_FROM) / 2) % kinds)
            };
            let mut h = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x51_7CC1_B727));
            let feel = match hard {
                Some(1) => [
                    Feel::Rock,
                    Feel::FourOnFloor,
                    Feel::Funk,
                    Feel::OffbeatSnare,
                ][h.gen_range(0..4)],
                Some(_) => [Feel::Rock, Feel::FourOnFloor, Feel::Funk][h.gen_range(0..3)],
                None if level == Some(0) => Feel::HalfTime,
                None if level == Some(1) => Feel::Reggae,
                None if level == Some(2) => Feel::Hemiola,
                None if level == Some(3) => Feel::ThreeThreeTwo,
                None if late => Feel::HarmonyLed,
                None => Feel::ALL[i % Feel::ALL.len()],
            };
            let mut r = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9));
            let (lo, hi) = match level {
                Some(0) => (125.0, 150.0),
                Some(1) => (70.0, 85.0),
                Some(_) => (140.0, 160.0),
                None => feel.tempo_range(),
            };
            let bpm = (r.gen_range(lo..=hi) * 10.0f64).round() / 10.0;
            let duration_s = 30.0;
            let tempo = match r.gen_range(0..10) {
                0..=3 => TempoCurve::Steady,
                4 => TempoCurve::Ramp {
                    to_bpm: (bpm * r.gen_range(0.85..1.15)).clamp(lo * 0.9, hi * 1.05),
                },
                5 => TempoCurve::Step {
                    at_s: r.gen_range(10.0..20.0),
                    to_bpm: (bpm * if r.gen_bool(0.5) { 1.12 } else { 0.9 }).clamp(45.0, 195.0),
                },
                6 => TempoCurve::Rubato {
                    depth: r.gen_range(0.03..0.08),
                    period_s: r.gen_range(6.0..16.0),
                },
                _ => TempoCurve::Breathing {
                    depth: r.gen_range(0.04..0.12),
                    p1_s: r.gen_range(6.0..14.0),
                    p2_s: r.gen_range(20.0..40.0),
                },
            };
            let swing = if feel.metre().1 == 2 && r.gen_bool(0.3) {
                r.gen_range(0.55..0.66)
            } else {
                0.5
            };
            let timbre =
                [Timbre::Piano, Timbre::Pluck, Timbre::Organ, Timbre::Strings][r.gen_range(0..4)];
            let mut style = Style {
                feel,
                bpm,
                tempo,
                swing,
                timbre,
                breaks: r.gen_bool(0.3),
                pad_gap_s: if r.gen_bool(0.15) {
                    r.gen_range(4.0..7.0)
                } else {
                    0.0
                },
                humanize_ms: if r.gen_bool(0.5) {
                    r.gen_range(3.0..15.0)
                } else {
                    0.0
                },
                room: r
                    .gen_bool(0.5)
                    .then(|| (r.gen_range(0.3..1.5), r.gen_range(0.15..0.4))),
                speaker: r
                    .gen_bool(0.4)
                    .then(|| (r.gen_range(100.0..300.0), r.gen_range(3000.0..9000.0))),
                compressor: r
                    .gen_bool(0.4)
                    .then(|| (r.gen_range(0.1..0.4), r.gen_range(2.0..6.0))),
                duration_s,
                sample_rate: if r.gen_bool(0.5) { 22_050 } else { 44_100 },
                variation: None,
                variation_bars: 8,
                fermata_beats: 0.0,
            };
            let mut label = feel.name().to_string();
            if let Some(kind) = hard {
                style.duration_s = 45.0;
                style.pad_gap_s = 0.0;
                style.breaks = false;
                match kind {
                    0 => style.variation = Some(Variation::Push),
                    1 => style.fermata_beats = [1.5, 2.5, 3.5][h.gen_range(0..3)],
                    2 => {
                        style.variation = Some(Variation::HalfTime);
                        style.bpm = (h.gen_range(90.0..140.0f64) * 10.0).round() / 10.0;
                        style.tempo = TempoCurve::Steady;
                    }
                    4 => {
                        style.variation = Some(Variation::Push);
                        style.speaker =
                            Some((h.gen_range(100.0..300.0), h.gen_range(5000.0..9000.0)));
                    }
                    5 | 6 => {
                        // The bars of the song (four beats each), roughly: lead-in and tail off.
                        let bars = ((style.duration_s - 2.2) * style.bpm / 240.0).floor() as usize;
                        if kind == 5 {
                            style.variation = Some(Variation::Push);
                            style.variation_bars = bars.div_ceil(2).max(1);
                            style.tempo = TempoCurve::Breathing {
                                depth: h.gen_range(0.08..0.12),
                                p1_s: h.gen_range(6.0..14.0),
                                p2_s: h.gen_range(20.0..40.0),
                            };
                            style.humanize_ms = h.gen_range(6.0..15.0);
                            style.speaker =
                                Some((h.gen_range(100.0..300.0), h.gen_range(5000.0..9000.0)));
                        } else {
                            style.variation = Some(Variation::Offbeat);
                            style.variation_bars = (bars / 3).max(1);
                            if matches!(style.tempo, TempoCurve::Step { .. }) {
                                style.tempo = TempoCurve::Steady;
                            }
                        }
                    }
                    _ => {
                        style.variation = Some(Variation::Push);
                        style.tempo = TempoCurve::Breathing {
                            depth: h.gen_range(0.08..0.12),
                            p1_s: h.gen_range(6.0..14.0),
                            p2_s: h.gen_range(20.0..40.0),
                        };
                        style.humanize_ms = h.gen_range(6.0..15.0);
                        style.fermata_beats = if h.gen_bool(0.5) { 2.5 } else { 0.0 };
                    }
                }
                label = format!(
                    "{}-{label}",
                    [
                        "push",
                        "fermata",
                        "half-phrase",
                        "push-breathing",
                        "push-speaker",
                        "push-late",
                        "offbeat-middle"
                    ][kind]
                );
            }
            SuiteSong {
                name: format!("s{i:02}-{label}-{}", style.bpm.round()),
                seed,
                style,
                tune: if late {
                    i % 2 == 0
                } else {
                    (i / Feel::ALL.len()) % 2 == 0
                },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn render_is_deterministic_and_the_beats_are_inside_and_increasing() {
        let style = Style {
            duration_s: 12.0,
            ..Style::default()
        };
        let a = render(7, &style);
        let b = render(7, &style);
        assert_eq!(a.samples_i16(), b.samples_i16());
        assert_eq!(a.beats, b.beats);
        assert!((a.duration_s() - 12.0).abs() < 1e-3);
        let t = a.times();
        assert!(t.windows(2).all(|w| w[0] < w[1]));
        assert!(t.iter().all(|&x| (0.0..12.0).contains(&x)));
        // 120 BPM: half-second beats.
        assert!((t[1] - t[0] - 0.5).abs() < 1e-9);
        assert_ne!(render(8, &style).samples_i16(), a.samples_i16());
    }

    #[test]
    fn a_tempo_step_changes_the_beat_interval() {
        let style = Style {
            bpm: 100.0,
            tempo: TempoCurve::Step {
                at_s: 8.0,
                to_bpm: 150.0,
            },
            duration_s: 16.0,
            ..Style::default()
        };
        let t = render(1, &style).times();
        let gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        assert!((gaps[0] - 0.6).abs() < 1e-9);
        assert!((gaps.last().unwrap() - 0.4).abs() < 1e-9);
    }

    #[test]
    fn the_pad_gap_has_no_beats() {
        let style = Style {
            pad_gap_s: 5.0,
            duration_s: 24.0,
            ..Style::default()
        };
        let song = render(3, &style);
        let t = song.times();
        let widest = t.windows(2).map(|w| w[1] - w[0]).fold(0.0f64, f64::max);
        assert!(widest > 5.0, "{widest}");
        assert!(song.beats_text.contains("pad alone"));
    }

    #[test]
    fn six_eight_has_two_beats_a_bar_and_the_suite_is_split_evenly() {
        let style = Style {
            feel: Feel::SixEight,
            bpm: 60.0,
            duration_s: 10.0,
            ..Style::default()
        };
        let song = render(2, &style);
        assert!(song.beats.iter().all(|b| b.beat_in_bar.unwrap() <= 2));
        let s = suite(48);
        assert_eq!(s.iter().filter(|x| x.tune).count(), 24);
        for f in Feel::ALL {
            assert_eq!(s.iter().filter(|x| x.tune && x.style.feel == f).count(), 2);
        }
        assert_eq!(s, suite(48), "the suite is fixed");
    }

    #[test]
    fn a_fermata_restarts_the_beat_half_a_beat_off_the_old_grid() {
        let style = Style {
            fermata_beats: 2.5,
            duration_s: 30.0,
            ..Style::default()
        };
        let song = render(4, &style);
        let t = song.times();
        let i = t
            .windows(2)
            .position(|w| w[1] - w[0] > 0.75)
            .expect("a gap");
        // 120 BPM: the gap is the last beat, then 2.5 beats, so 3.5 beats of 0.5 s.
        assert!((t[i + 1] - t[i] - 1.75).abs() < 1e-9, "{}", t[i + 1] - t[i]);
        assert!(song.beats_text.contains("fermata"));
        assert!(t[i] > 15.0 && t[i] < 20.0);
    }

    #[test]
    fn a_variation_plays_every_other_phrase() {
        let plain = Style {
            duration_s: 40.0,
            ..Style::default()
        };
        let pushed = Style {
            variation: Some(Variation::Push),
            ..plain.clone()
        };
        let (a, b) = (render(6, &plain), render(6, &pushed));
        assert_eq!(a.beats, b.beats, "the beats do not move");
        // The same mix through the first phrase (8 bars of 2 s), different in the second.
        let sr = a.sample_rate as f64;
        let first = (a.times()[31] * sr) as usize;
        let second = (a.times()[33] * sr) as usize..(a.times()[60] * sr) as usize;
        assert_eq!(a.mix[..first], b.mix[..first]);
        assert_ne!(a.mix[second.clone()], b.mix[second]);
    }

    #[test]
    fn the_suite_s_changing_grooves_are_split_evenly() {
        let s = suite(HARD_FROM + 16);
        assert_eq!(
            s[..HARD_FROM],
            suite(HARD_FROM)[..],
            "earlier songs unchanged"
        );
        let hard = &s[HARD_FROM..];
        assert_eq!(hard.iter().filter(|x| x.tune).count(), 8);
        let pushes = |tune: bool| {
            hard.iter()
                .filter(|x| x.tune == tune && x.style.variation == Some(Variation::Push))
                .count()
        };
        assert_eq!(pushes(true), pushes(false));
        assert!(hard.iter().any(|x| x.tune && x.style.fermata_beats > 0.0));
        assert!(hard.iter().any(|x| !x.tune && x.style.fermata_beats > 0.0));
        let later = suite(PUSH_SPEAKER_FROM + 10);
        assert_eq!(later[..PUSH_SPEAKER_FROM], suite(PUSH_SPEAKER_FROM)[..]);
        let speakers = later[PUSH_SPEAKER_FROM..]
            .iter()
            .filter(|x| x.style.variation == Some(Variation::Push) && x.style.speaker.is_some())
            .count();
        assert!(speakers >= 2, "{speakers} push songs through a speaker");
        let levels = suite(LEVEL_FROM + 8);
        assert_eq!(levels[..LEVEL_FROM], suite(LEVEL_FROM)[..]);
        for (k, x) in levels[LEVEL_FROM..].iter().enumerate() {
            let (feel, lo, hi) = if (k / 2) % 2 == 0 {
                (Feel::HalfTime, 125.0, 150.0)
            } else {
                (Feel::Reggae, 70.0, 85.0)
            };
            assert_eq!(x.style.feel, feel, "{}", x.name);
            assert!((lo..=hi).contains(&x.style.bpm), "{}", x.name);
            assert_eq!(x.style.variation, None, "{}", x.name);
        }
        let meters = suite(METER_FROM + 8);
        assert_eq!(meters[..METER_FROM], suite(METER_FROM)[..]);
        for (k, x) in meters[METER_FROM..].iter().enumerate() {
            let feel = [Feel::Hemiola, Feel::ThreeThreeTwo][(k / 2) % 2];
            assert_eq!(x.style.feel, feel, "{}", x.name);
            assert!((140.0..=160.0).contains(&x.style.bpm), "{}", x.name);
        }
        let sections = suite(SECTION_FROM + 8);
        assert_eq!(sections[..SECTION_FROM], suite(SECTION_FROM)[..]);
        let new = &sections[SECTION_FROM..];
        let offbeat = new
            .iter()
            .filter(|x| x.style.variation == Some(Variation::Offbeat))
            .count();
        let late = new
            .iter()
            .filter(|x| x.style.variation == Some(Variation::Push) && x.name.contains("push-late"))
            .count();
        assert_eq!((offbeat, late), (4, 4));
    }

    #[test]
    fn every_effect_keeps_the_signal_finite() {
        let style = Style {
            feel: Feel::Reggae,
            room: Some((1.0, 0.3)),
            speaker: Some((150.0, 5000.0)),
            compressor: Some((0.2, 4.0)),
            humanize_ms: 10.0,
            swing: 0.6,
            duration_s: 8.0,
            ..Style::default()
        };
        let pcm = render(5, &style).pcm();
        assert!(pcm.samples.iter().all(|x| x.is_finite() && x.abs() <= 1.0));
        assert!(pcm.samples.iter().any(|&x| x.abs() > 0.5));
    }
}
