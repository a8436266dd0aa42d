//! The default beat tracker: multi-band spectral-flux onset strength, a local tempo path (windowed
//! autocorrelation under a log-normal tempo prior, smoothed by Viterbi so it follows tempo changes
//! but not octave flips), beat tracking by dynamic programming in the manner of Ellis ("Beat
//! tracking by dynamic programming", 2007) against that local tempo, and a gate that removes beats
//! where the music has no pulse. By default these beats are one member of a committee
//! ([`super::committee`]) whose most corroborated member gives the answer; the gate applies to it.
//!
//! Why this method: it is a single onset function and one dynamic programme, so it runs at several
//! thousand times real time, and on music with a clear pulse it places beats within a few ms. Its
//! tightness (how strictly beat intervals hold to the local period) is 160, above Ellis's 100: on
//! the dense MIDI renders of the tuning half the looser value let the beats slip onto the
//! sixteenths mid-song. A whole-song tempo chosen first from the song's autocorrelation comb
//! ([`song_period`], `song_tempo`), which the local tempo then follows within ±20 %, is implemented
//! and measured but off by default: it confused 3:2 and 4:3 levels on songs the local comb gets
//! right (`BENCHMARKS.md`, "Beat tracking").
//!
//! Between the committee and the phase check, the metrical level may give way to another
//! member's ([`super::meter`]): a level 4:3 or 3:2 from the committee's whose bar-level periodicity
//! over the whole song is much stronger (members sharing a tempo model are not independent
//! voters, and agree on the same wrong level); and then to a member's whose chords change on its
//! beats, when the chosen list's change more between its beats than at them
//! ([`super::meter::harmony_level`], `level_switch_harmony`): a 3:2 or 4:3 level, or, for a list
//! slower than 85 BPM, the level twice as fast (a dotted-quarter pulse across the bar lines is
//! the strongest in the onsets and in the bar comb, but the harmony moves with the written beat).
//!
//! After the phase check, the octave is decided from the harmony and the half-way points. A beat
//! list slower than 78 BPM whose half-way points carry at least half the onset of its beats
//! ([`mid_onset_ratio`] ≥ 0.5: the snare on two and four between a kick on one and three, a
//! half-time feel's hats and bass between its kick and snare) is every other beat of the pulse,
//! and gets the beats it skipped (`double_below_bpm`, `double_mid_ratio`): a dancer takes a pulse
//! up to 150 BPM at its own tempo. A slow song's "and"s are soft (a ballad, a 6/8: at most 0.18
//! on the tuning halves), and a pulse near 80 BPM is left as it is (twice it is faster than a
//! dancer goes). The test runs after the phase check because the committee may take the half
//! level on the backbeat, whose half-way points are the louder kicks. And the harmony vetoes or
//! asks for a change of octave (`level_harmony_ratio`): chords and bass notes change on the beat,
//! so the half-way points are not added where the chroma would change more half-way between the
//! new beats than at them (a reggae's skank and bass on every "and" of a slow beat, whose "and"s
//! are loud), and a list whose chroma changes more half-way between its beats than at them, with
//! a committee member at half its tempo, loses every other beat (the eighths of a reggae, the
//! hi-hat louder on the "and" than on the beat), keeping the half on which the kick and the
//! harmony agree.
//!
//! The last stage is a whole-song phase check ([`off_beat_ratio`], `phase_ratio`) on the beats
//! the committee chose: when the kick drum (the linear power of 30–90 Hz, [`Onsets::kick`]) is
//! stronger half-way between the beats than at them, the beats move to where in each interval the
//! kick is (about half a beat; the "and" of a swung beat is not half-way). The onsets of
//! every band can sit on the "and" (a snare, the bass and the chords on every off-beat, as in
//! reggae and ska, with only a soft kick on the beat), and then every onset function puts the
//! beat there; the kick is what a listener hears the beat in. A log-compressed band would not do:
//! the faint leak of a bass note into it counts nearly as much as a kick. The known failure modes
//! Where the kick is even (as strong half-way as at the beats), the harmony decides instead: the
//! beats move half a beat when the chroma changes more across the midpoints than across the beats
//! ([`super::meter::harmonic_change_ratio`], `harmony_ratio`). And where the kick says the beats
//! are on the "and", it moves them only when the harmony does not say otherwise
//! (`phase_harmony_agree`: the chroma must change more across the kick's candidate beats than
//! across the beats as they are). A phrase of pushes (the kick and the bass hardest on the "and"
//! of two and four under a snare and chords that stay on the beat) can make the kick louder
//! half-way over the whole song, above all through a cheap speaker that takes the soft kick's body
//! on the beat away: the kick alone moved such songs of the generator onto the "and", while the
//! harmony measured 0.8–0.9 on them, and 1.5–16 on every tuning song the kick rightly moved. The
//! known failure modes
//! that remain are the ones the benchmark shows: 4:3 and 3:2 confusions of the metrical level, a
//! half tempo chosen for songs near 145 BPM, and off-beat locks on songs whose kick does not mark
//! the beat either.
//!
//! After the whole-song checks, the phase is decided once more bar by bar
//! ([`super::meter::sectioned_phase`], `section_phase_cost`): a stretch of bars whose harmony and
//! high band say its beats are on the "and" (a passage whose drums and bass left the beat, which
//! the committee followed) is moved half a beat, with one long beat at each end.
//!
//! Every onset function peaks some milliseconds after the attack it marks, each by its own
//! amount ([`OnsetLatency`]: from 2 ms early for the log-compressed flux to about 30 ms late for
//! the complex-domain difference and the kick band); with `TrackerParams::latency` set to
//! [`OnsetLatency::MEASURED`], the beats placed on a function, or moved to where the kick is, are
//! put back by that much (the default), so that which member the committee chose does not decide
//! whether the beats are late.
//!
//! Every stage is a plain function of slices, exposed for tests and tuning; [`track`] chains them.

use super::{Beat, BeatTrack};
use crate::audio::Pcm;
use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

/// The parameters of the default tracker. [`TrackerParams::default`] gives the tuned defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackerParams {
    /// Onset frames per second (the hop is rounded to whole samples). Default 100.
    pub frame_rate_hz: f64,
    /// The signal is box-filtered and decimated to about this rate before the STFT, Hz (a whole
    /// decimation factor). Default 5512.5: the onsets of drums and bass are all below 2.7 kHz too.
    pub analysis_rate_hz: f64,
    /// STFT window length, seconds (rounded up to a power-of-two number of samples). Default 0.046.
    pub window_s: f64,
    /// Slowest tempo considered, BPM. Default 60.
    pub min_bpm: f64,
    /// Fastest tempo considered, BPM. Default 200.
    pub max_bpm: f64,
    /// Centre of the log-normal tempo prior, BPM. Default 120.
    pub prior_bpm: f64,
    /// Width (standard deviation) of the tempo prior, in octaves. Default 1.0.
    pub prior_octaves: f64,
    /// Length of the windows the local tempo is measured over, seconds. Default 8.
    pub tempo_window_s: f64,
    /// Step between tempo windows, seconds. Default 1.
    pub tempo_hop_s: f64,
    /// Cost of changing tempo between consecutive windows, per octave of change (Viterbi). Default 1.
    pub tempo_change_cost: f64,
    /// Ellis's tightness: how strongly beat intervals are held to the local period. Default 160
    /// (100, Ellis's and librosa's value, lets the beats slip onto the sixteenths of dense songs).
    pub tightness: f64,
    /// A beat is weak when its onset is below this fraction of the song's typical beat onset. Default 0.1.
    pub gate_ratio: f64,
    /// Beats are removed where more than half of the beats within this many seconds are weak. Default 1.
    pub gate_radius_s: f64,
    /// Weight of the low bands (kick drum, bass) against all bands in the onset the beats are
    /// placed on: the kick marks the beat where a snare on the off-beat would mislead. Default 1.
    pub low_weight: f64,
    /// Centre of the tempo prior the whole song's tempo is chosen under, BPM. Default 110.
    pub song_prior_bpm: f64,
    /// Choose the song's tempo first from the whole song and let the local tempo follow it within
    /// `follow_ratio` (true), or let the local tempo range over the whole prior (false). Default false.
    pub song_tempo: bool,
    /// Width of that prior, octaves. Default 1.
    pub song_prior_octaves: f64,
    /// The whole-song comb: 0 the period's own autocorrelation, 1 with its bar and half, 2 its own
    /// times the mean of its first multiples, 3 the mean of its first four multiples.
    pub song_comb: u32,
    /// The local tempo follows the song's tempo within this factor either way. Default 1.2.
    pub follow_ratio: f64,
    /// Cost of a local tempo change per octave while following. Default 4.
    pub follow_change_cost: f64,
    /// Whole-song phase check: the beats move to where the kick is ([`Onsets::kick`]) when the kick
    /// at the half-way points exceeds that at the beats by this factor ([`off_beat_ratio`]); 0 turns
    /// the check off (and the kick band is not computed). Default 1.5 (chosen on the tuning halves: there the right beats measured at most
    /// 1.21 and the off-beat locks 1.9–38).
    pub phase_ratio: f64,
    /// The kick moves the beats only where the harmony does not say otherwise: the chroma must
    /// change more than this many times as much across the kick's half-way points as across the
    /// beats ([`super::meter::harmonic_change_ratio`]); 0 lets the kick decide alone. Default 1
    /// (more at the half-way points at all). A phrase of pushes, whose kick and bass hit hardest on
    /// the "and" while the chords and the snare stay on the beat, measured 0.8–0.9 on the
    /// generator's push songs heard through a cheap speaker (which takes away the kick's body on
    /// the beats); every song of the tuning halves the kick rightly moved measured 1.5–16.
    pub phase_harmony_agree: f64,
    /// A beat list slower than this (BPM, from its median interval) whose half-way points carry
    /// nearly as much onset as its beats ([`mid_onset_ratio`] at least `double_mid_ratio`) is
    /// half the song's pulse, and gets a beat at every half-way point; 0 turns this off. Default
    /// 78: twice that is just above the fastest tempo a dancer takes the beat at, so a level the
    /// benchmark counts only at the double is never left at its half. A slow song whose "and"s
    /// are soft (a ballad, a 6/8, the reggae's skank on the "and" below its kick) is left alone.
    pub double_below_bpm: f64,
    /// See `double_below_bpm`. Default 0.5 (measured after the phase check, on the tuning halves
    /// and the development set: the slow right answers at most 0.18 but the reggae, whose loud
    /// "and"s the harmony keeps from being beats, `level_harmony_ratio`; the half levels 0.60 and
    /// more; 0.4–0.6 give the same beats).
    pub double_mid_ratio: f64,
    /// Test the half-way points once more after the phase check (`double_below_bpm`), and check
    /// the phase of the beats that gives: the committee can choose a half level on the backbeat
    /// (the snare on two and four), whose half-way points are the kick's, which is the louder, so
    /// the test passes only once the phase check has moved the beats onto the kick. Default true
    /// (false: the test runs once, before the phase check, as it did first).
    pub double_after_phase: bool,
    /// The metrical level from the harmony: after the phase check, a beat list whose chroma
    /// changes more than this many times as much half-way between its beats as at them is twice
    /// the song's beat, and every other beat is left out (never below `min_bpm`); and the half-way
    /// points are never added (`double_below_bpm`) where the doubled list would measure as much.
    /// Halving also needs a member of the committee at half the list's tempo (within 6 %). 0
    /// turns both off. Default 1 (more at the half-way points at all; chosen on the tuning halves
    /// and the development set, where 1–1.2 change no tuning song for the worse and 1.3 mends one
    /// reggae fewer; the right answers measured at most 0.96 with a member at half their tempo,
    /// the reggae tracked at its eighths 1.02–2.29; the right reggae's doubled lists 1.10–1.45, the
    /// half levels' at most 0.91).
    pub level_harmony_ratio: f64,
    /// The metrical level from the harmony between levels that are not octaves: when the chosen
    /// list's chroma changes more than `level_harmony_ratio` times as much half-way between its
    /// beats as at them, a committee member at a level 1.2–1.8 times faster or slower whose ratio
    /// is below this takes over ([`super::meter::harmony_level`]); 0 (or `level_harmony_ratio`
    /// 0) turns it off. Default 0.9.
    pub level_switch_harmony: f64,
    /// A chosen list slower than this (BPM) whose chroma changes more between its beats than at
    /// them (`level_harmony_ratio`) also gives way, as `level_switch_harmony` says, to a member at
    /// twice its tempo; 0 turns it off. Default 85.
    pub level_switch_below_bpm: f64,
    /// Upper edge of the kick's band the phase check listens to, Hz. Default 90.
    pub phase_band_hz: f64,
    /// Upper edge of the "low" onset bands, Hz. Default 200.
    pub low_band_hz: f64,
    /// Move each beat onto the onset peak within two frames, to a fraction of a frame. Default true.
    pub refine: bool,
    /// How late each onset function peaks after the onset it marks; the beats placed on a
    /// function, or moved to where the kick is, are that much earlier ([`OnsetLatency`]).
    /// Default [`OnsetLatency::MEASURED`] (the beats on the attacks); all 0 puts them where the
    /// functions peak.
    pub latency: OnsetLatency,
    /// Added to the tracked beat times (seconds), after each onset function's latency is taken
    /// off them (`latency`). Default 0.
    pub time_offset_s: f64,
    /// Let a committee of trackers choose the beats ([`super::committee`]): the beats of this
    /// tracker are one member's. Default true.
    pub committee: bool,
    /// Slowest tempo the committee's Davies–Plumbley members consider, BPM. Default 40.
    pub committee_min_bpm: f64,
    /// Fastest tempo the committee's Davies–Plumbley members consider, BPM. Default 208.
    pub committee_max_bpm: f64,
    /// The committee's onset functions are computed on the signal box-decimated to at most this
    /// rate, Hz (0: the file's rate). Default 0.
    pub committee_rate_hz: f64,
    /// A song has a beat only when the onsets' autocorrelation at the beat period stands this many
    /// times the spread white noise gives it (1 / √frames) above zero; below, there is no pulse
    /// (noise, speech) and no beats. Default 4.
    pub min_clarity_sigmas: f64,
    /// The committee's metrical level gives way to a member's at a level 1.2–1.8 times faster or
    /// slower when that level's bar-level periodicity is this many times stronger
    /// ([`super::meter`]); 0 turns the check off. Default 1.5.
    pub level_ratio: f64,
    /// The harmony's phase check ([`super::meter::harmonic_change_ratio`]): where the kick says
    /// nothing either way, the beats move half a beat when the chroma changes this many times more
    /// half-way between the beats than at them; 0 turns it off. Default 1.5.
    pub harmony_ratio: f64,
    /// Weight of the low bands (the tracker's own [`Onsets::low`]) added to each committee
    /// member's onset function where its beats are placed ([`super::committee`]). Default 0: each
    /// member places its beats on its own onset function, as in Zapata, Davies & Gómez, and the
    /// members stay independent voters; with the low band in every member (1, the earlier
    /// default) a phrase whose kick and bass push on the "and" pulled every member onto the
    /// pushes at once (`BENCHMARKS.md`).
    pub committee_low_weight: f64,
    /// Take this member's beats instead of the committee's choice (0 is this tracker's own; for
    /// measuring the members one by one). Default none.
    pub committee_member: Option<usize>,
    /// The phase decided bar by bar after the whole-song checks ([`super::meter::sectioned_phase`]):
    /// what a change between the beats as they are and the beats moved half a beat costs, in the
    /// bars' evidence; a stretch is moved when its evidence outweighs its changes. 0 turns it off.
    /// Default 2 (chosen on the tuning halves and the development set: 1.5–2.5 change no tuning
    /// song for the worse, 1 moves right bars of D_E2M5 and D_RUNNIN, 3 mends fewer of the
    /// development set's off-beat stretches).
    pub section_phase_cost: f64,
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            frame_rate_hz: 100.0,
            analysis_rate_hz: 5512.5,
            window_s: 0.046,
            min_bpm: 60.0,
            max_bpm: 200.0,
            prior_bpm: 120.0,
            prior_octaves: 1.0,
            tempo_window_s: 8.0,
            tempo_hop_s: 1.0,
            tempo_change_cost: 1.0,
            tightness: 160.0,
            gate_ratio: 0.1,
            gate_radius_s: 1.0,
            low_weight: 1.0,
            song_prior_bpm: 110.0,
            song_prior_octaves: 1.0,
            song_comb: 2,
            song_tempo: false,
            follow_ratio: 1.2,
            follow_change_cost: 4.0,
            phase_ratio: 1.5,
            phase_harmony_agree: 1.0,
            double_below_bpm: 78.0,
            double_after_phase: true,
            level_harmony_ratio: 1.0,
            level_switch_harmony: 0.9,
            level_switch_below_bpm: 85.0,
            double_mid_ratio: 0.5,
            phase_band_hz: 90.0,
            low_band_hz: LOW_BAND_HZ,
            refine: true,
            latency: OnsetLatency::MEASURED,
            time_offset_s: 0.0,
            committee: true,
            committee_min_bpm: 40.0,
            committee_max_bpm: 208.0,
            committee_rate_hz: 0.0,
            committee_member: None,
            min_clarity_sigmas: 4.0,
            level_ratio: 1.5,
            harmony_ratio: 1.5,
            committee_low_weight: 0.0,
            section_phase_cost: 2.0,
        }
    }
}

/// How late (seconds) each onset function peaks after the attack it marks, so that the beats
/// placed on it can be put back on the attack. Measured on the tuning half of the generator's
/// songs, whose drums start at the annotated times to the sample: the median over the songs of
/// the peak of each function's mean around the beats, and of the median offset of each member's
/// beats (`BENCHMARKS.md`, "Beat tracking"). A log-compressed flux rises as soon as a centred
/// window's leading edge reaches the attack (slightly early); the complex-domain difference is
/// largest a hop after it (a frame is predicted from the two before it, and the frame after the
/// attack is predicted from the one that holds it, with the phase advance of the one before);
/// high-frequency content is the power of the frame, largest when the window is over the
/// attack's decay rather than its start; and the kick's band (30 Hz up to `phase_band_hz`) only
/// hears a kick once its pitch has fallen into the band, through a window of 93 ms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OnsetLatency {
    /// The tracker's own multi-band flux (the beats of its own member). Measured -0.002.
    pub own: f64,
    /// The committee's complex-domain difference. Measured 0.027.
    pub complex: f64,
    /// The committee's spectral flux. Measured 0.006.
    pub flux: f64,
    /// The committee's energy flux. Measured 0.009.
    pub energy: f64,
    /// The committee's high-frequency content. Measured 0.015.
    pub hfc: f64,
    /// The kick band of the phase check ([`Onsets::kick`]). Measured 0.031.
    pub kick: f64,
}

impl Default for OnsetLatency {
    /// [`OnsetLatency::MEASURED`]: a field left out of a `--tracker` override keeps its measure.
    fn default() -> Self {
        Self::MEASURED
    }
}

impl OnsetLatency {
    /// The latencies measured on the tuning half of the generator's songs (see the type).
    pub const MEASURED: OnsetLatency = OnsetLatency {
        own: -0.002,
        complex: 0.027,
        flux: 0.006,
        energy: 0.009,
        hfc: 0.015,
        kick: 0.031,
    };
}

/// Onset strength of a song, one value per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Onsets {
    /// Spectral flux summed over all bands, per frame.
    pub all: Vec<f32>,
    /// Spectral flux of the bands below [`LOW_BAND_HZ`] (kick drum, bass), per frame.
    pub low: Vec<f32>,
    /// The kick drum's body: the half-wave rectified rise of the power from 30 Hz to
    /// `phase_band_hz`, linear (not log) so that a bass note's faint leak into the band does not
    /// count as much as a kick, from a window of about 93 ms (10.8 Hz bins) per frame; empty when
    /// the phase check is off (`phase_ratio` 0).
    pub kick: Vec<f32>,
    /// The signal box-decimated to about 2.8 kHz, for the harmony's phase check
    /// ([`super::meter::harmonic_change_ratio`]); empty when `harmony_ratio` is 0.
    pub tonal: Vec<f32>,
    /// The sample rate of `tonal`, Hz.
    pub tonal_rate: f64,
    /// Frames per second (exact).
    pub frame_rate: f64,
}

/// Upper edge of the "low" onset bands, Hz.
pub const LOW_BAND_HZ: f64 = 200.0;

/// `x[start..start + window.len()]` times `window` into `buf`, zero outside `x` (`start` may be
/// negative: frames are centred on their time).
pub(crate) fn windowed_frame(x: &[f32], start: isize, window: &[f32], buf: &mut [f32]) {
    let n = window.len();
    if start >= 0 && start as usize + n <= x.len() {
        let seg = &x[start as usize..start as usize + n];
        buf.iter_mut()
            .zip(seg.iter().zip(window))
            .for_each(|(b, (x, w))| *b = x * w);
    } else {
        for (i, b) in buf.iter_mut().enumerate() {
            let j = start + i as isize;
            *b = if j >= 0 && (j as usize) < x.len() {
                x[j as usize] * window[i]
            } else {
                0.0
            };
        }
    }
}

/// A Hann-windowed real FFT of one length, with its buffers: [`HannStft::frame`] transforms the
/// `window.len()` samples of a signal from any start (zeros outside it).
pub struct HannStft {
    pub window: Vec<f32>,
    fft: std::sync::Arc<dyn realfft::RealToComplex<f32>>,
    buf: Vec<f32>,
    spec: Vec<realfft::num_complex::Complex<f32>>,
    scratch: Vec<realfft::num_complex::Complex<f32>>,
}

impl HannStft {
    pub fn new(n_fft: usize) -> HannStft {
        let window = (0..n_fft)
            .map(|i| {
                (0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n_fft as f64).cos()) as f32
            })
            .collect();
        let fft = RealFftPlanner::<f32>::new().plan_fft_forward(n_fft);
        HannStft {
            window,
            buf: fft.make_input_vec(),
            spec: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            fft,
        }
    }

    /// The spectrum (`n_fft / 2 + 1` bins) of `x[start..start + n_fft]`, windowed.
    pub fn frame(&mut self, x: &[f32], start: isize) -> &[realfft::num_complex::Complex<f32>] {
        windowed_frame(x, start, &self.window, &mut self.buf);
        self.fft
            .process_with_scratch(&mut self.buf, &mut self.spec, &mut self.scratch)
            .expect("planner lengths");
        &self.spec
    }
}

/// Multi-band spectral flux: log-compressed band energies of a Hann-windowed STFT (windows of about
/// `p.window_s` on the signal box-decimated to about `p.analysis_rate_hz`), half-wave rectified
/// frame-to-frame increase; and the kick band and the harmony's copy of the signal (see
/// [`Onsets`]). Computed by [`super::stream::FrontEnd`], which takes the song a piece at a time.
pub fn onset_strength(pcm: &Pcm, p: &TrackerParams) -> Onsets {
    super::stream::tracker_onsets(&pcm.samples, pcm.sample_rate, p)
}

/// Local beat period (in frames) for every frame of `onset`, from windowed autocorrelation under
/// the tempo prior (a metrical comb: the period, its bar and its half), smoothed across windows by
/// Viterbi.
pub fn local_period(onset: &[f32], frame_rate: f64, p: &TrackerParams) -> Vec<f64> {
    let n = onset.len();
    // Lags strictly inside the tempo range (a user's range is a promise).
    let lag_lo = ((60.0 / p.max_bpm) * frame_rate).ceil().max(2.0) as usize;
    let lag_hi = ((60.0 / p.min_bpm) * frame_rate).floor().max(lag_lo as f64) as usize;
    let prior_lag = 60.0 / p.prior_bpm * frame_rate;
    let win = ((p.tempo_window_s * frame_rate) as usize).max(2 * lag_hi + 1);
    let step = ((p.tempo_hop_s * frame_rate) as usize).max(1);
    if n == 0 || lag_hi <= lag_lo {
        return vec![prior_lag; n];
    }
    let n_lags = lag_hi - lag_lo + 1;
    let prior: Vec<f64> = (lag_lo..=lag_hi)
        .map(|l| {
            let oct = (l as f64 / prior_lag).log2() / p.prior_octaves;
            (-0.5 * oct * oct).exp()
        })
        .collect();
    let centres: Vec<usize> = (0..n.div_ceil(step))
        .map(|i| i * step + step / 2)
        .filter(|&c| c < n)
        .collect();
    let centres = if centres.is_empty() {
        vec![n / 2]
    } else {
        centres
    };
    let max_lag = 4 * lag_hi + 1;
    let fft_len = (win.min(n) + max_lag + 1).next_power_of_two();
    let mut planner = RealFftPlanner::<f32>::new();
    let fwd = planner.plan_fft_forward(fft_len);
    let inv = planner.plan_fft_inverse(fft_len);
    let mut buf = fwd.make_input_vec();
    let mut spec = fwd.make_output_vec();
    let mut emissions: Vec<Vec<f64>> = Vec::with_capacity(centres.len());
    let mut a = vec![0.0f64; max_lag + 2];
    for &c in &centres {
        let lo = c.saturating_sub(win / 2);
        let hi = (lo + win).min(n);
        let lo = hi.saturating_sub(win);
        let seg = &onset[lo..hi];
        let mean = seg.iter().sum::<f32>() / seg.len() as f32;
        buf.fill(0.0);
        buf[..seg.len()]
            .iter_mut()
            .zip(seg)
            .for_each(|(b, &v)| *b = v - mean);
        fwd.process(&mut buf, &mut spec).expect("planner lengths");
        spec.iter_mut()
            .for_each(|z| *z = realfft::num_complex::Complex::new(z.norm_sqr(), 0.0));
        inv.process(&mut spec, &mut buf).expect("planner lengths");
        let e0 = buf[0] as f64;
        if e0 <= 1e-12 {
            a.fill(0.0);
        } else {
            a.iter_mut()
                .zip(&buf)
                .for_each(|(a, &b)| *a = (b as f64 / e0).max(0.0));
        }
        // The comb: a beat period is confirmed by its bar (two, three or four beats) and its
        // half-beat; a dotted or triplet period (a syncopation) is not.
        let peak = |l: f64| -> f64 {
            let l = l.round() as usize;
            if l + 1 >= a.len() {
                0.0
            } else {
                a[l.saturating_sub(1)].max(a[l]).max(a[l + 1])
            }
        };
        let em: Vec<f64> = (lag_lo..=lag_hi)
            .zip(&prior)
            .map(|(l, pr)| {
                let t = l as f64;
                let s = a[l]
                    + 0.5 * peak(2.0 * t).max(peak(3.0 * t))
                    + 0.25 * peak(4.0 * t)
                    + 0.5 * peak(t / 2.0);
                s * pr
            })
            .collect();
        emissions.push(em);
    }
    // Viterbi over lags: maximise the sum of emissions minus the cost of tempo changes.
    let log_lag: Vec<f64> = (lag_lo..=lag_hi).map(|l| (l as f64).log2()).collect();
    let mut score = emissions[0].clone();
    let mut back: Vec<Vec<usize>> = Vec::with_capacity(centres.len());
    back.push((0..n_lags).collect());
    for em in emissions.iter().skip(1) {
        let mut next = vec![0.0; n_lags];
        let mut bp = vec![0usize; n_lags];
        for j in 0..n_lags {
            let (mut best, mut arg) = (f64::NEG_INFINITY, 0);
            for i in 0..n_lags {
                let s = score[i] - p.tempo_change_cost * (log_lag[i] - log_lag[j]).abs();
                if s > best {
                    best = s;
                    arg = i;
                }
            }
            next[j] = best + em[j];
            bp[j] = arg;
        }
        score = next;
        back.push(bp);
    }
    let mut path = vec![0usize; centres.len()];
    let mut cur = score
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|x| x.0)
        .unwrap_or(0);
    for w in (0..centres.len()).rev() {
        path[w] = cur;
        cur = back[w][cur];
    }
    // Refine each window's lag by a parabola through its neighbours, then spread to frames.
    let lag_of = |w: usize| -> f64 {
        let i = path[w];
        let e = &emissions[w];
        if i > 0 && i + 1 < n_lags {
            let (a, b, c) = (e[i - 1], e[i], e[i + 1]);
            let den = a - 2.0 * b + c;
            if den < 0.0 {
                return (lag_lo + i) as f64 + (0.5 * (a - c) / den).clamp(-0.5, 0.5);
            }
        }
        (lag_lo + i) as f64
    };
    (0..n)
        .map(|t| lag_of((t / step).min(centres.len() - 1)))
        .collect()
}

/// Ellis's dynamic programme: the frames of the beat sequence that maximises the onset strength at
/// the beats minus `tightness × ln(interval / period)²` per interval, with a period per frame.
pub fn dp_beats(onset: &[f32], period: &[f64], tightness: f64) -> Vec<usize> {
    let n = onset.len();
    if n == 0 {
        return Vec::new();
    }
    let mean = onset.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
    let var = onset
        .iter()
        .map(|&v| (v as f64 - mean).powi(2))
        .sum::<f64>()
        / n as f64;
    let sd = var.sqrt();
    if sd <= 1e-12 {
        return Vec::new();
    }
    // Local score: onsets over their spread, smoothed by a narrow Gaussian (width period / 32).
    // The period changes once per tempo window, so the kernel and the interval penalties are
    // tabulated per period.
    let mut kernel: Vec<f64> = Vec::new();
    let mut penalty: Vec<f64> = Vec::new();
    let mut tab_p = f64::NAN;
    let mut local = vec![0.0f64; n];
    for t in 0..n {
        let p = period[t];
        if p != tab_p {
            let half = (p / 16.0).ceil() as isize;
            kernel = (-half..=half)
                .map(|d| (-0.5 * (d as f64 * 32.0 / p).powi(2)).exp())
                .collect();
            tab_p = p;
        }
        let half = (kernel.len() / 2) as isize;
        let mut acc = 0.0;
        for (k, w) in kernel.iter().enumerate() {
            let j = t as isize + k as isize - half;
            if (0..n as isize).contains(&j) {
                acc += w * onset[j as usize] as f64;
            }
        }
        local[t] = acc / sd;
    }
    let mut cum = vec![0.0f64; n];
    let mut back = vec![usize::MAX; n];
    tab_p = f64::NAN;
    let (mut d_min, mut d_max) = (1usize, 1usize);
    for t in 0..n {
        let p = period[t];
        if p != tab_p {
            d_min = ((p / 2.0).round() as usize).max(1);
            d_max = ((2.0 * p).round() as usize).max(d_min);
            penalty = (0..=d_max)
                .map(|d| {
                    if d == 0 {
                        f64::INFINITY
                    } else {
                        tightness * (d as f64 / p).ln().powi(2)
                    }
                })
                .collect();
            tab_p = p;
        }
        let mut best = f64::NEG_INFINITY;
        let mut arg = usize::MAX;
        for d in d_min..=d_max.min(t) {
            let s = cum[t - d] - penalty[d];
            if s > best {
                best = s;
                arg = t - d;
            }
        }
        // A sequence may start at any frame within the first two periods.
        if arg == usize::MAX || (best < 0.0 && (t as f64) < 2.0 * p) {
            cum[t] = local[t];
        } else {
            cum[t] = local[t] + best;
            back[t] = arg;
        }
    }
    // The last beat: the best cumulative score within the final period.
    let last_p = period[n - 1].round() as usize;
    let from = n.saturating_sub(last_p.max(1));
    let mut t = (from..n)
        .max_by(|&a, &b| cum[a].total_cmp(&cum[b]))
        .unwrap_or(n - 1);
    let mut beats = vec![t];
    while back[t] != usize::MAX {
        t = back[t];
        beats.push(t);
    }
    beats.reverse();
    beats
}

/// `a / sd(a) + w × b / sd(b)`: two onset curves on a common scale.
pub(crate) fn weighted_sum(a: &[f32], b: &[f32], w: f64) -> Vec<f32> {
    let sd = |v: &[f32]| -> f32 {
        let n = v.len().max(1) as f64;
        let m = v.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = v.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n;
        if var > 1e-24 {
            var.sqrt() as f32
        } else {
            1.0
        }
    };
    let (sa, sb) = (1.0 / sd(a), w as f32 / sd(b));
    a.iter().zip(b).map(|(&x, &y)| x * sa + y * sb).collect()
}

/// The beat frame `t` moved onto the onset peak within two frames of it, to a fraction of a frame
/// by a parabola through the peak and its neighbours.
pub(crate) fn refine_peak(onset: &[f32], t: usize) -> f64 {
    let a = t.saturating_sub(2);
    let b = (t + 3).min(onset.len());
    let m = (a..b)
        .max_by(|&i, &j| onset[i].total_cmp(&onset[j]))
        .unwrap_or(t);
    if m == 0 || m + 1 >= onset.len() {
        return m as f64;
    }
    let (l, c, r) = (onset[m - 1] as f64, onset[m] as f64, onset[m + 1] as f64);
    let den = l - 2.0 * c + r;
    if den < 0.0 {
        m as f64 + (0.5 * (l - r) / den).clamp(-0.5, 0.5)
    } else {
        m as f64
    }
}

/// Onset strength at a beat: the largest raw onset within two frames of it.
fn onset_at(onset: &[f32], t: usize) -> f32 {
    let a = t.saturating_sub(2);
    let b = (t + 3).min(onset.len());
    onset[a..b].iter().copied().fold(0.0, f32::max)
}

fn quantile(mut v: Vec<f32>, q: f64) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f32::total_cmp);
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}

/// Onsets below this (log-energy increase per band, per frame) are no sound at all.
const SILENT_ONSET: f32 = 1e-3;

/// Autocorrelation of `x` with its mean removed, each lag divided by its overlap (so long lags are
/// not penalised for being long), normalised to 1 at lag 0; lags `0..=max_lag`.
pub fn autocorrelation(x: &[f32], max_lag: usize) -> Vec<f64> {
    let n = x.len();
    if n < 2 {
        return vec![0.0; max_lag + 1];
    }
    let mean = x.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
    let len = (n + max_lag + 1).next_power_of_two();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(len);
    let inv = planner.plan_fft_inverse(len);
    let mut buf = fwd.make_input_vec();
    for (b, &v) in buf.iter_mut().zip(x) {
        *b = v as f64 - mean;
    }
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut buf, &mut spec).expect("planner lengths");
    spec.iter_mut()
        .for_each(|z| *z = realfft::num_complex::Complex::new(z.norm_sqr(), 0.0));
    inv.process(&mut spec, &mut buf).expect("planner lengths");
    let e0 = buf[0] / n as f64;
    (0..=max_lag)
        .map(|l| {
            if l >= n || e0 <= 1e-18 {
                0.0
            } else {
                (buf[l] / (n - l) as f64 / e0).max(0.0)
            }
        })
        .collect()
}

/// The whole song's evidence for each beat period `lag_lo..=lag_hi` (frames): the mean of the
/// autocorrelation's peaks at the first four multiples of the period (a beat period is confirmed
/// by its bar), under a log-normal prior centred at `prior_lag` of width `prior_octaves`.
pub fn song_tempo_evidence(
    acf: &[f64],
    lag_lo: usize,
    lag_hi: usize,
    prior_lag: f64,
    prior_octaves: f64,
    comb: u32,
) -> Vec<f64> {
    let peak = |l: f64| -> f64 {
        let c = l.round() as usize;
        let w = ((l * 0.02).round() as usize).max(1);
        (c.saturating_sub(w)..=c + w)
            .filter_map(|i| acf.get(i).copied())
            .fold(0.0, f64::max)
    };
    (lag_lo..=lag_hi)
        .map(|l| {
            let t = l as f64;
            let own = peak(t);
            let multiples = (peak(2.0 * t) + peak(3.0 * t) + peak(4.0 * t)) / 3.0;
            let comb = match comb {
                0 => own,
                1 => {
                    own + 0.5 * peak(2.0 * t).max(peak(3.0 * t))
                        + 0.25 * peak(4.0 * t)
                        + 0.5 * peak(t / 2.0)
                }
                2 => own * (1.0 + multiples),
                _ => (own + 3.0 * multiples) / 4.0,
            };
            let oct = (t / prior_lag).log2() / prior_octaves.max(1e-3);
            comb * (-0.5 * oct * oct).exp()
        })
        .collect()
}

/// The song's beat period in frames (fractional, by a parabola through the best lag), from the
/// whole-song autocorrelation of `onset` ([`song_tempo_evidence`]); `None` when there is no
/// periodicity at all.
pub fn song_period(onset: &[f32], frame_rate: f64, p: &TrackerParams) -> Option<f64> {
    let lag_lo = ((60.0 / p.max_bpm) * frame_rate).ceil().max(2.0) as usize;
    let lag_hi = ((60.0 / p.min_bpm) * frame_rate).floor() as usize;
    if lag_hi < lag_lo || onset.len() < 4 * lag_lo {
        return None;
    }
    let acf = autocorrelation(onset, 4 * lag_hi + 8);
    let prior_lag = 60.0 / p.song_prior_bpm.clamp(p.min_bpm, p.max_bpm) * frame_rate;
    let ev = song_tempo_evidence(
        &acf,
        lag_lo,
        lag_hi,
        prior_lag,
        p.song_prior_octaves,
        p.song_comb,
    );
    let (i, &best) = ev.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    if best <= 1e-9 {
        return None;
    }
    let mut lag = (lag_lo + i) as f64;
    if i > 0 && i + 1 < ev.len() {
        let (a, b, c) = (ev[i - 1], ev[i], ev[i + 1]);
        let den = a - 2.0 * b + c;
        if den < 0.0 {
            lag += (0.5 * (a - c) / den).clamp(-0.5, 0.5);
        }
    }
    Some(lag.clamp(lag_lo as f64, lag_hi as f64))
}

/// The largest `onset` within `w` frames of `t`.
pub(crate) fn peak_near(onset: &[f32], t: usize, w: usize) -> f64 {
    let a = t.saturating_sub(w).min(onset.len());
    let b = (t + w + 1).min(onset.len());
    onset[a..b].iter().copied().fold(0.0, f32::max) as f64
}

/// Whole-song phase check: how much stronger the kick (`kick`) is half-way between the beats
/// than at them, each taken as the largest value within an eighth of the beat; above 1 the
/// tracker has locked onto the off-beat. Two ways of counting, the larger taken: over every beat
/// (a kick on most beats), and over the strongest of every four (a kick once a bar, as a
/// reggae one-drop's on the third beat).
pub fn off_beat_ratio(frames: &[usize], kick: &[f32]) -> f64 {
    if frames.len() < 9 {
        return 0.0;
    }
    let w = frames.windows(2).map(|w| w[1] - w[0]).sum::<usize>() / (8 * (frames.len() - 1));
    let at: Vec<f64> = frames[..frames.len() - 1]
        .iter()
        .map(|&t| peak_near(kick, t, w))
        .collect();
    let mid: Vec<f64> = frames
        .windows(2)
        .map(|p| peak_near(kick, (p[0] + p[1]) / 2, w))
        .collect();
    let ratio = |a: f64, m: f64| m / a.max(1e-12);
    let every = ratio(at.iter().sum(), mid.iter().sum());
    let bar_max = |v: &[f64]| -> f64 {
        v.chunks_exact(4)
            .map(|c| c.iter().copied().fold(0.0, f64::max))
            .sum()
    };
    every.max(ratio(bar_max(&at), bar_max(&mid)))
}

/// How much onset (`onset`, frames at `frame_rate`) the half-way points between the beats
/// `times` (seconds) carry against the beats themselves: the sums of the largest value within an
/// eighth of the interval of each; 0 with fewer than three beats or no onset at the beats.
pub fn mid_onset_ratio(times: &[f64], onset: &[f32], frame_rate: f64) -> f64 {
    if times.len() < 3 || onset.is_empty() {
        return 0.0;
    }
    let last = onset.len() - 1;
    let frame = |t: f64| ((t * frame_rate).round().max(0.0) as usize).min(last);
    let (mut at, mut mid) = (0.0, 0.0);
    for w in times.windows(2) {
        let r = ((w[1] - w[0]) * frame_rate / 8.0).round() as usize;
        at += peak_near(onset, frame(w[0]), r);
        mid += peak_near(onset, frame(0.5 * (w[0] + w[1])), r);
    }
    if at <= 1e-12 {
        0.0
    } else {
        mid / at
    }
}

/// `times` (seconds) with a beat added half-way through every interval (those up to 1.5 times
/// the median: not across a pause) when they are slower than `p.double_below_bpm` and their
/// half-way points carry at least `p.double_mid_ratio` of their onset ([`mid_onset_ratio`] on
/// all bands): then the beats are every other beat of the song's pulse. Never faster than
/// `p.max_bpm` (a user's tempo range is a promise).
fn doubled_if_half(times: Vec<f64>, on: &Onsets, p: &TrackerParams) -> Vec<f64> {
    if times.len() < 9 {
        return times;
    }
    let median = super::meter::median_lag(&times, 1.0);
    if median <= 0.0
        || 60.0 / median >= p.double_below_bpm
        || 120.0 / median > p.max_bpm
        || mid_onset_ratio(&times, &on.all, on.frame_rate) < p.double_mid_ratio
    {
        return times;
    }
    let mut out = Vec::with_capacity(2 * times.len());
    for w in times.windows(2) {
        out.push(w[0]);
        if w[1] - w[0] <= 1.5 * median {
            out.push(0.5 * (w[0] + w[1]));
        }
    }
    out.extend(times.last());
    // Not where the harmony would change more half-way between the new beats than at them (the
    // chords of a reggae skank on the "and" of a slow beat, whose "and"s are loud).
    if p.level_harmony_ratio > 0.0
        && super::meter::harmonic_change_ratio(&out, &on.tonal, on.tonal_rate)
            > p.level_harmony_ratio
    {
        return times;
    }
    out
}

/// `times` (seconds, after the phase check) with every other beat left out when the harmony
/// changes more than `p.level_harmony_ratio` times as much half-way between the beats as at them
/// ([`super::meter::harmonic_change_ratio`]) and half the tempo is not below `p.min_bpm`: then
/// the beats are the eighths of the song's beat (the phase check has already tried the half-way
/// points as the beats). Of the two halves, the one on which the kick and the harmony agree
/// best is kept: the smaller product of its kick ratio ([`off_beat_ratio`]) and its harmony ratio.
fn halved_if_double(
    times: Vec<f64>,
    on: &Onsets,
    p: &TrackerParams,
    member_intervals: &[f64],
) -> Vec<f64> {
    if p.level_harmony_ratio <= 0.0 || times.len() < 18 {
        return times;
    }
    let median = super::meter::median_lag(&times, 1.0);
    if median <= 0.0
        || 30.0 / median < p.min_bpm
        || !member_intervals
            .iter()
            .any(|&m| (m / (2.0 * median) - 1.0).abs() <= 0.06)
        || super::meter::harmonic_change_ratio(&times, &on.tonal, on.tonal_rate)
            <= p.level_harmony_ratio
    {
        return times;
    }
    let score = |h: &[f64]| -> f64 {
        let harmony = super::meter::harmonic_change_ratio(h, &on.tonal, on.tonal_rate);
        let kick = if on.kick.is_empty() {
            1.0
        } else {
            kick_ratio(h, on)
        };
        harmony.max(0.01) * kick.max(0.01)
    };
    let halves: [Vec<f64>; 2] = [0, 1].map(|k| times.iter().copied().skip(k).step_by(2).collect());
    let [h0, h1] = halves;
    if score(&h1) < score(&h0) {
        h1
    } else {
        h0
    }
}

/// [`off_beat_ratio`] of the beats `times` (seconds) on the kick ([`Onsets::kick`]).
fn kick_ratio(times: &[f64], on: &Onsets) -> f64 {
    let last = on.all.len().saturating_sub(1);
    let frames: Vec<usize> = times
        .iter()
        .map(|&t| ((t * on.frame_rate).round().max(0.0) as usize).min(last))
        .collect();
    off_beat_ratio(&frames, &on.kick)
}

/// The whole-song phase check on `times` (seconds): when the kick ([`Onsets::kick`]) is stronger
/// half-way between the beats than at them by more than `p.phase_ratio`, the beats move to the
/// fraction of each interval (between a quarter and three quarters) where the kick is strongest
/// over the whole song: the midpoint of two "and"s is not the beat when the "and" swings.
fn phase_checked(times: Vec<f64>, on: &Onsets, p: &TrackerParams) -> Vec<f64> {
    let last = on.all.len().saturating_sub(1);
    let frame = |t: f64| ((t * on.frame_rate).round().max(0.0) as usize).min(last);
    let kick = kick_ratio(&times, on);
    let at = |f: f64| times.windows(2).map(move |w| w[0] + f * (w[1] - w[0]));
    if kick <= p.phase_ratio {
        // The kick says nothing either way (within the same factor of even): the harmony decides.
        let silent_kick = p.phase_ratio > 1.0 && kick * p.phase_ratio > 1.0;
        if silent_kick
            && p.harmony_ratio > 0.0
            && super::meter::harmonic_change_ratio(&times, &on.tonal, on.tonal_rate)
                > p.harmony_ratio
        {
            // Half a beat on, to where the onsets are in the middle third of each interval (the
            // "and" of a swung beat is not half-way).
            let best = (35..=65)
                .map(|k| k as f64 / 100.0)
                .map(|f| {
                    let s: f64 = at(f).map(|t| peak_near(&on.all, frame(t), 1)).sum();
                    (f, s)
                })
                .fold((0.5, f64::MIN), |a, b| if b.1 > a.1 { b } else { a })
                .0;
            return at(best).map(|t| t - p.latency.own).collect();
        }
        return times;
    }
    // The kick says the beats are on the "and": unless the harmony changes on the beats as they
    // are (a phrase of pushes under chords that stay on the beat).
    if p.phase_harmony_agree > 0.0
        && p.harmony_ratio > 0.0
        && super::meter::harmonic_change_ratio(&times, &on.tonal, on.tonal_rate)
            <= p.phase_harmony_agree
    {
        return times;
    }
    let best = (25..=75)
        .map(|k| k as f64 / 100.0)
        .map(|f| {
            let kick: f64 = at(f).map(|t| peak_near(&on.kick, frame(t), 1)).sum();
            (f, kick)
        })
        .fold((0.5, f64::MIN), |a, b| if b.1 > a.1 { b } else { a })
        .0;
    // Where the kick band peaks is its latency after the kick.
    at(best).map(|t| t - p.latency.kick).collect()
}

/// How periodic `onset` is at the beat period of `times` (seconds): the largest autocorrelation
/// ([`autocorrelation`]) within 15 % of the median interval or of its double or triple (a tempo
/// that drifts, or beats at a level whose own lag the pattern leaves empty, as the half-beat of a
/// 6/8), in frames. About 1 / √frames for white noise, 0.15–0.5 for music with a beat.
pub fn pulse_clarity(onset: &[f32], frame_rate: f64, times: &[f64]) -> f64 {
    let mut d: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    let lag = d[d.len() / 2] * frame_rate;
    let max_lag = ((3.45 * lag).ceil() as usize).min(onset.len().saturating_sub(1));
    if lag < 1.0 || max_lag < 2 {
        return 0.0;
    }
    let acf = autocorrelation(onset, max_lag);
    [1.0, 2.0, 3.0]
        .iter()
        .map(|m| {
            let lo = ((0.85 * m * lag).floor() as usize).max(1);
            let hi = ((1.15 * m * lag).ceil() as usize).min(max_lag);
            acf.get(lo..=hi)
                .map_or(0.0, |s| s.iter().copied().fold(0.0, f64::max))
        })
        .fold(0.0, f64::max)
}

/// The default tracker on `pcm` with `p`.
pub fn track(pcm: &Pcm, p: &TrackerParams) -> BeatTrack {
    if pcm.samples.is_empty() || pcm.sample_rate == 0 {
        return BeatTrack {
            duration_s: pcm.duration_s(),
            tempo_bpm: 0.0,
            beats: Vec::new(),
            half_way_onset: None,
        };
    }
    let mut front = super::stream::FrontEnd::new(pcm.sample_rate, p);
    // In pieces, so that the front end's buffers stay small (the result is the same).
    for piece in pcm.samples.chunks(super::stream::PIECE) {
        front.push(piece);
    }
    track_features(front.finish(), p)
}

/// The default tracker's later stages with `p` (tempo, beats, committee, checks, gate) on the
/// front end's `features` of a song ([`super::stream::FrontEnd`], made with the same `p`).
pub fn track_features(features: super::stream::Features, p: &TrackerParams) -> BeatTrack {
    let duration_s = features.duration_s;
    let none = BeatTrack {
        duration_s,
        tempo_bpm: 0.0,
        beats: Vec::new(),
        half_way_onset: None,
    };
    if features.samples == 0 {
        return none;
    }
    let on = features.onsets;
    let placed = weighted_sum(&on.all, &on.low, p.low_weight);
    let period = if p.song_tempo {
        let Some(song_lag) = song_period(&placed, on.frame_rate, p) else {
            return none;
        };
        // The local tempo follows the song's within `follow_ratio`, inside the allowed range.
        let song_bpm = 60.0 * on.frame_rate / song_lag;
        let mut follow = p.clone();
        follow.min_bpm = (song_bpm / p.follow_ratio).max(p.min_bpm);
        follow.max_bpm = (song_bpm * p.follow_ratio).min(p.max_bpm);
        follow.prior_bpm = song_bpm;
        follow.prior_octaves = 0.25;
        follow.tempo_change_cost = p.follow_change_cost;
        local_period(&on.all, on.frame_rate, &follow)
    } else {
        local_period(&on.all, on.frame_rate, p)
    };
    if period.is_empty() {
        return none;
    }
    let frames = dp_beats(&placed, &period, p.tightness);
    if frames.is_empty() {
        return none;
    }
    let own: Vec<f64> = frames
        .iter()
        .map(|&t| {
            let f = if p.refine {
                refine_peak(&placed, t)
            } else {
                t as f64
            };
            f / on.frame_rate - p.latency.own
        })
        .collect();
    // The median beat interval of every committee member (s).
    let mut member_intervals = Vec::new();
    let times = if let (true, Some(full_band)) = (p.committee, &features.full_band) {
        let mut lists = super::committee::members(full_band, &on, p, own);
        member_intervals = lists
            .iter()
            .map(|l| super::meter::median_lag(l, 1.0))
            .collect();
        let i = match p.committee_member {
            Some(m) => m.min(lists.len() - 1),
            None => {
                let agreement = super::committee::agreement(&lists, 5.0);
                let chosen = super::committee::most_agreed(&lists, 5.0);
                if lists.len() < 3 {
                    chosen
                } else {
                    let by_bar = super::meter::choose_level(
                        &lists,
                        &agreement,
                        chosen,
                        &placed,
                        on.frame_rate,
                        p.level_ratio,
                    );
                    super::meter::harmony_level(
                        &lists,
                        &agreement,
                        by_bar,
                        &on.tonal,
                        on.tonal_rate,
                        p.level_harmony_ratio,
                        p.level_switch_harmony,
                        p.level_switch_below_bpm,
                    )
                }
            }
        };
        lists.swap_remove(i)
    } else {
        own
    };
    let times = if p.double_below_bpm > 0.0 && !(p.double_after_phase && p.phase_ratio > 0.0) {
        doubled_if_half(times, &on, p)
    } else {
        times
    };
    let times = if p.phase_ratio > 0.0 {
        phase_checked(times, &on, p)
    } else {
        times
    };
    let times = halved_if_double(times, &on, p, &member_intervals);
    let times = if p.double_after_phase && p.double_below_bpm > 0.0 && p.phase_ratio > 0.0 {
        let n = times.len();
        let doubled = doubled_if_half(times, &on, p);
        if doubled.len() > n {
            phase_checked(doubled, &on, p)
        } else {
            doubled
        }
    } else {
        times
    };
    let times = super::meter::sectioned_phase(
        times,
        &on,
        features.full_band.as_ref(),
        p.section_phase_cost,
    );
    if times.is_empty()
        || pulse_clarity(&on.all, on.frame_rate, &times)
            < p.min_clarity_sigmas / (on.all.len() as f64).sqrt()
    {
        return none;
    }
    let last = on.all.len().saturating_sub(1);
    let frames: Vec<usize> = times
        .iter()
        .map(|&t| ((t * on.frame_rate).round().max(0.0) as usize).min(last))
        .collect();
    // Gate: remove beats where most beats around are weak (no pulse), and everything in silence.
    let strengths: Vec<f32> = frames.iter().map(|&t| onset_at(&on.all, t)).collect();
    let typical = quantile(strengths.clone(), 0.75);
    if typical < SILENT_ONSET {
        return none;
    }
    let soft: Vec<bool> = strengths
        .iter()
        .map(|&s| (s as f64) < p.gate_ratio * typical as f64)
        .collect();
    // A soft beat between two strong ones (the kick alone under a snare on every "and") is still
    // part of the pulse; it is weak only beside another soft beat.
    let weak: Vec<bool> = (0..soft.len())
        .map(|i| soft[i] && (i == 0 || soft[i - 1] || i + 1 == soft.len() || soft[i + 1]))
        .collect();
    let radius = p.gate_radius_s * on.frame_rate;
    let top = quantile(strengths.clone(), 0.95).max(SILENT_ONSET);
    let mut beats: Vec<Beat> = Vec::with_capacity(frames.len());
    let mut lo = 0;
    let mut hi = 0;
    for (i, &t) in frames.iter().enumerate() {
        while (frames[lo] as f64) < t as f64 - radius {
            lo += 1;
        }
        while hi < frames.len() && (frames[hi] as f64) <= t as f64 + radius {
            hi += 1;
        }
        let n_weak = weak[lo..hi].iter().filter(|&&w| w).count();
        // Where most beats around are weak there is no pulse; where nothing sounds at all (the
        // edge of a silence) there is no beat either, however strong its neighbours.
        if 2 * n_weak > hi - lo || strengths[i] < SILENT_ONSET {
            continue;
        }
        let time = (times[i] + p.time_offset_s).clamp(0.0, duration_s);
        if beats.last().is_some_and(|b| b.t >= time) {
            continue;
        }
        beats.push(Beat {
            t: time,
            strength: (strengths[i] / top).clamp(0.0, 1.0),
        });
    }
    let kept: Vec<f64> = beats.iter().map(|b| b.t).collect();
    BeatTrack {
        duration_s,
        tempo_bpm: super::tempo_of(&beats),
        half_way_onset: (kept.len() >= 3).then(|| mid_onset_ratio(&kept, &on.all, on.frame_rate)),
        beats,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A click track: a short decaying noise burst plus a low thump at every time in `beats`.
    pub(crate) fn clicks(beats: &[f64], duration_s: f64, sr: u32) -> Pcm {
        let n = (duration_s * sr as f64) as usize;
        let mut samples = vec![0.0f32; n];
        let mut seed = 12345u64;
        for &b in beats {
            let s0 = (b * sr as f64).round() as usize;
            for i in 0..(sr as usize / 10) {
                if s0 + i >= n {
                    break;
                }
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let noise = ((seed >> 33) as f64 / (1u64 << 31) as f64) - 1.0;
                let t = i as f64 / sr as f64;
                let thump = (2.0 * std::f64::consts::PI * 80.0 * t).sin();
                samples[s0 + i] += (0.5 * (noise * 0.6 + thump) * (-t * 40.0).exp()) as f32;
            }
        }
        Pcm {
            samples,
            sample_rate: sr,
        }
    }

    fn grid(from: f64, to: f64, bpm: f64) -> Vec<f64> {
        let mut v = Vec::new();
        let mut t = from;
        while t < to - 1e-9 {
            v.push(t);
            t += 60.0 / bpm;
        }
        v
    }

    #[test]
    fn click_track_with_a_tempo_change_is_tracked_within_20_ms() {
        let mut reference = grid(0.5, 20.0, 100.0);
        let last = *reference.last().unwrap();
        reference.extend(grid(last + 60.0 / 128.0, 40.0, 128.0));
        let track = track(&clicks(&reference, 40.0, 22_050), &TrackerParams::default());
        let est: Vec<f64> = track.beats.iter().map(|b| b.t).collect();
        // Every reference beat after the first two seconds has an estimate within 20 ms, and there
        // are no extra beats.
        for &r in reference.iter().filter(|&&r| r > 2.0 && r < 39.0) {
            let d = est
                .iter()
                .map(|e| (e - r).abs())
                .fold(f64::INFINITY, f64::min);
            assert!(
                d <= 0.020,
                "beat {r:.3}: nearest estimate {d:.3} s away; estimates {est:?}"
            );
        }
        assert!(crate::beats::eval::f_measure_with(&reference, &est, 0.02, 2.0) > 0.98);
        assert!(track
            .beats
            .iter()
            .all(|b| (0.0..=1.0).contains(&b.strength)));
    }

    #[test]
    fn silence_gives_no_beats_and_no_tempo() {
        let track = track(
            &Pcm {
                samples: vec![0.0; 22_050 * 10],
                sample_rate: 22_050,
            },
            &TrackerParams::default(),
        );
        assert!(track.beats.is_empty());
        assert_eq!(track.tempo_bpm, 0.0);
        assert!((track.duration_s - 10.0).abs() < 1e-9);
    }

    #[test]
    fn the_phase_check_hears_a_kick_half_way_between_the_beats() {
        // A kick on every beat at 100 frames a beat; beats on the beat, then on the "and".
        let mut kick = vec![0.0f32; 2_000];
        for t in (50..2_000).step_by(100) {
            kick[t] = 1.0;
        }
        let on: Vec<usize> = (50..1_950).step_by(100).collect();
        let and: Vec<usize> = (100..1_950).step_by(100).collect();
        assert!(off_beat_ratio(&on, &kick) < 0.1);
        assert!(off_beat_ratio(&and, &kick) > 10.0);
        // A kick once a bar only (a one-drop on the third beat), and a faint one on every "and".
        let mut drop = vec![0.0f32; 2_000];
        for t in (250..2_000).step_by(400) {
            drop[t] = 1.0;
        }
        for t in (100..2_000).step_by(100) {
            drop[t] = 0.2;
        }
        assert!(off_beat_ratio(&on, &drop) < 1.0);
        assert!(off_beat_ratio(&and, &drop) > 1.5);
    }

    #[test]
    fn a_gap_without_clicks_gets_no_beats() {
        let mut reference = grid(0.5, 15.0, 120.0);
        reference.extend(grid(23.0, 35.0, 120.0));
        let track = track(&clicks(&reference, 35.0, 16_000), &TrackerParams::default());
        let inside: Vec<f64> = track
            .beats
            .iter()
            .map(|b| b.t)
            .filter(|&t| t > 15.0 + 1.0 && t < 23.0 - 0.1)
            .collect();
        assert!(inside.is_empty(), "beats in the gap: {inside:?}");
        let est: Vec<f64> = track.beats.iter().map(|b| b.t).collect();
        assert!(crate::beats::eval::f_measure(&reference, &est) > 0.95);
    }

    #[test]
    fn onset_strength_peaks_at_a_click() {
        let on = onset_strength(&clicks(&[1.0], 2.0, 44_100), &TrackerParams::default());
        let peak = on
            .all
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0;
        assert!(
            (peak as f64 / on.frame_rate - 1.0).abs() < 0.03,
            "peak at frame {peak}"
        );
        assert!(on.low[peak] > 0.0);
    }

    #[test]
    fn any_sample_rate_gives_the_same_beats() {
        let reference = grid(0.5, 12.0, 120.0);
        let at = |sr: u32| -> Vec<f64> {
            track(&clicks(&reference, 12.0, sr), &TrackerParams::default()).times()
        };
        let base = at(44_100);
        assert!(
            crate::beats::eval::f_measure_with(&reference, &base, 0.02, 2.0) > 0.95,
            "{base:?}"
        );
        for sr in [8_000, 11_025, 22_050, 48_000, 96_000, 192_000] {
            let other = at(sr);
            let f = crate::beats::eval::f_measure_with(&reference, &other, 0.02, 2.0);
            assert!(f > 0.95, "{sr} Hz: F = {f} within 20 ms; beats {other:?}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        /// Whatever the audio, the beats are in order, inside the song, with strengths in [0, 1].
        #[test]
        fn beats_are_ordered_inside_the_song_with_unit_strengths(
            seed in 0u64..1_000_000,
            secs in 0.0f64..6.0,
            sr in proptest::sample::select(vec![8_000u32, 22_050, 44_100]),
            clicks_per_s in 0.0f64..8.0,
        ) {
            let n = (secs * sr as f64) as usize;
            let mut x = seed;
            let period = if clicks_per_s > 0.1 { (sr as f64 / clicks_per_s) as usize } else { usize::MAX };
            let samples: Vec<f32> = (0..n).map(|i| {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let noise = ((x >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.05;
                noise + if i % period < 200 { 0.8 } else { 0.0 }
            }).collect();
            let pcm = Pcm { samples, sample_rate: sr };
            for t in [track(&pcm, &TrackerParams::default()), crate::beats::paper::find_beats(&pcm, &Default::default())] {
                proptest::prop_assert!(t.beats.windows(2).all(|w| w[0].t < w[1].t));
                proptest::prop_assert!(t.beats.iter().all(|b| b.t >= 0.0 && b.t <= pcm.duration_s() + 1e-9));
                proptest::prop_assert!(t.beats.iter().all(|b| (0.0..=1.0).contains(&b.strength)));
                proptest::prop_assert!(t.tempo_bpm.is_finite() && t.tempo_bpm >= 0.0);
            }
        }
    }
}
