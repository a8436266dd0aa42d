//! The trackers' front end, fed the song a piece at a time: the default tracker's multi-band
//! flux, kick band and harmony copy ([`super::tracker::Onsets`]) and the committee's full-band
//! onset functions ([`super::committee::FullBandOnsets`]), computed as the samples arrive, so that
//! a song can be analysed while it is being decoded and its PCM is never held whole.
//!
//! [`FrontEnd::push`] takes the next mono samples, of any length; [`FrontEnd::finish`] gives the
//! [`Features`] the later stages work on ([`super::tracker::track_features`]). Pushing a song in
//! pieces gives exactly (bit for bit) what pushing it whole gives, and that is what
//! [`super::tracker::onset_strength`] and [`super::committee::full_band_onsets`] do: every frame
//! is computed from the same samples in the same order, once the last of its samples has arrived
//! (or, at the end of the song, with the zeros past the end), and only the samples that frames
//! still to come need are kept.

use super::committee::{upsample2, window_len, FullBandOnsets};
use super::tracker::{HannStft, Onsets, TrackerParams};

/// What the later stages of the default tracker need of a song.
#[derive(Clone, Debug, PartialEq)]
pub struct Features {
    /// The default tracker's onsets.
    pub onsets: Onsets,
    /// The committee's onset functions; `None` when the committee is off.
    pub full_band: Option<FullBandOnsets>,
    /// Samples pushed.
    pub samples: u64,
    /// Length of the song, seconds.
    pub duration_s: f64,
}

/// Box-filter and decimate by `k`, a piece at a time: the mean of every `k` samples in a row (the
/// last, shorter group summed and divided by `k` too).
#[derive(Clone, Debug)]
pub(crate) struct Decimator {
    k: usize,
    inv: f32,
    pending: Vec<f32>,
}

impl Decimator {
    pub(crate) fn new(k: usize) -> Decimator {
        let k = k.max(1);
        Decimator {
            k,
            inv: 1.0 / k as f32,
            pending: Vec::with_capacity(k),
        }
    }

    /// Appends to `out` the decimated values that `input` completes.
    pub(crate) fn push(&mut self, mut input: &[f32], out: &mut Vec<f32>) {
        if self.k == 1 {
            out.extend_from_slice(input);
            return;
        }
        if !self.pending.is_empty() {
            let need = (self.k - self.pending.len()).min(input.len());
            self.pending.extend_from_slice(&input[..need]);
            input = &input[need..];
            if self.pending.len() < self.k {
                return;
            }
            out.push(self.pending.iter().sum::<f32>() * self.inv);
            self.pending.clear();
        }
        let mut groups = input.chunks_exact(self.k);
        out.extend((&mut groups).map(|c| c.iter().sum::<f32>() * self.inv));
        self.pending.extend_from_slice(groups.remainder());
    }

    /// Appends the last, shorter group, if any.
    pub(crate) fn finish(&mut self, out: &mut Vec<f32>) {
        if !self.pending.is_empty() {
            out.push(self.pending.iter().sum::<f32>() * self.inv);
            self.pending.clear();
        }
    }
}

/// The tail of a signal that frames still to come need: samples from absolute index `start` on.
#[derive(Clone, Debug, Default)]
struct Tail {
    buf: Vec<f32>,
    start: usize,
}

impl Tail {
    /// Absolute index one past the last sample held.
    fn end(&self) -> usize {
        self.start + self.buf.len()
    }

    /// The windowed spectrum of the frame from absolute sample `from` (zeros before the signal's
    /// start and past what is held).
    fn frame<'a>(&self, stft: &'a mut HannStft, from: isize) -> &'a [Complex] {
        stft.frame(&self.buf, from - self.start as isize)
    }

    /// Forgets the samples before absolute index `keep_from` (in batches, to copy little).
    fn forget_before(&mut self, keep_from: isize) {
        let drop = (keep_from.max(0) as usize).saturating_sub(self.start);
        if drop >= 4096 && drop <= self.buf.len() {
            self.buf.drain(..drop);
            self.start += drop;
        }
    }
}

type Complex = realfft::num_complex::Complex<f32>;

/// The default tracker's front end ([`super::tracker::onset_strength`], a piece at a time).
struct TrackerFront {
    decimate: Decimator,
    x: Tail,
    hop: usize,
    n_fft: usize,
    fs: f64,
    bands: Vec<(usize, usize)>,
    n_low: usize,
    norm: f32,
    stft: HannStft,
    prev: Vec<f32>,
    cur: Vec<f32>,
    all: Vec<f32>,
    low: Vec<f32>,
    kick: Option<KickFront>,
    tonal: Option<(Decimator, Vec<f32>, f64)>,
}

/// The log compression of the band energies: `ln(1 + GAMMA e)`.
const GAMMA: f32 = 1.0e4;

impl TrackerFront {
    fn new(sample_rate: u32, p: &TrackerParams) -> TrackerFront {
        let sr = sample_rate.max(1) as usize;
        let k = ((sr as f64 / p.analysis_rate_hz).floor() as usize).max(1);
        let fs = sr as f64 / k as f64;
        let n_fft = ((fs * p.window_s).round() as usize)
            .next_power_of_two()
            .max(16);
        let hop = ((fs / p.frame_rate_hz).round() as usize).max(1);

        // Bands: a third of an octave wide from 30 Hz up, at least one FFT bin each.
        let bin_hz = fs / n_fft as f64;
        let n_bins = n_fft / 2 + 1;
        let mut edges = vec![((30.0 / bin_hz).floor() as usize).max(1)];
        let mut f = 30.0f64;
        loop {
            f *= 2f64.powf(1.0 / 3.0);
            let b = ((f / bin_hz).round() as usize).min(n_bins);
            if b > *edges.last().unwrap() {
                edges.push(b);
            }
            if b >= n_bins {
                break;
            }
        }
        let bands: Vec<(usize, usize)> = edges.windows(2).map(|w| (w[0], w[1])).collect();
        let n_low = bands
            .iter()
            .filter(|(lo, _)| (*lo as f64) * bin_hz < p.low_band_hz)
            .count()
            .max(1);
        let stft = HannStft::new(n_fft);
        let wsum: f32 = stft.window.iter().sum();
        let norm = 4.0 / (wsum * wsum); // a full-scale sine gives about 1 in its bin
        let kick = (p.phase_ratio > 0.0).then(|| KickFront::new(fs, hop, p.phase_band_hz));
        let tonal = (p.harmony_ratio > 0.0).then(|| {
            let k = ((fs / 2756.25).floor() as usize).max(1);
            (Decimator::new(k), Vec::new(), fs / k as f64)
        });
        TrackerFront {
            decimate: Decimator::new(k),
            x: Tail::default(),
            hop,
            n_fft,
            fs,
            prev: vec![0.0; bands.len()],
            cur: vec![0.0; bands.len()],
            bands,
            n_low,
            norm,
            stft,
            all: Vec::new(),
            low: Vec::new(),
            kick,
            tonal,
        }
    }

    fn push(&mut self, samples: &[f32]) {
        let from = self.x.buf.len();
        self.decimate.push(samples, &mut self.x.buf);
        self.take_new(from);
        self.frames(None);
    }

    /// Hands the decimated samples from `x.buf[from..]` to the kick band and the harmony copy.
    fn take_new(&mut self, from: usize) {
        let new = &self.x.buf[from..];
        if let Some(kick) = &mut self.kick {
            kick.push(new);
        }
        if let Some((d, tonal, _)) = &mut self.tonal {
            d.push(new, tonal);
        }
    }

    /// Computes every frame whose samples have all arrived, or, at the end (`n_frames` given), all
    /// the frames up to `n_frames`.
    fn frames(&mut self, n_frames: Option<usize>) {
        let half = self.n_fft as isize / 2;
        // The fields borrowed apart, so that the loops over the bands keep them in registers.
        let TrackerFront {
            x,
            hop,
            n_fft,
            bands,
            n_low,
            norm,
            stft,
            prev,
            cur,
            all,
            low,
            ..
        } = self;
        let (hop, n_fft, n_low, norm) = (*hop, *n_fft, *n_low, *norm);
        loop {
            let t = all.len();
            let start = (t * hop) as isize - half;
            match n_frames {
                Some(n) if t >= n => break,
                None if start + n_fft as isize > x.end() as isize => break,
                _ => {}
            }
            let spec = x.frame(stft, start);
            for (c, &(lo, hi)) in cur.iter_mut().zip(bands.iter()) {
                let e: f32 = spec[lo..hi].iter().map(|z| z.norm_sqr()).sum::<f32>() * norm
                    / (hi - lo) as f32;
                *c = (1.0 + GAMMA * e).ln();
            }
            let (mut a, mut l) = (0.0, 0.0);
            if t > 0 {
                let mut s_all = 0.0;
                let mut s_low = 0.0;
                for (bi, (&c, &p)) in cur.iter().zip(prev.iter()).enumerate() {
                    let d = (c - p).max(0.0);
                    s_all += d;
                    if bi < n_low {
                        s_low += d;
                    }
                }
                a = s_all / bands.len() as f32;
                l = s_low / n_low as f32;
            }
            all.push(a);
            low.push(l);
            std::mem::swap(prev, cur);
        }
        let next = (all.len() * hop) as isize - half;
        x.forget_before(next);
    }

    fn finish(mut self) -> Onsets {
        let from = self.x.buf.len();
        self.decimate.finish(&mut self.x.buf);
        self.take_new(from);
        let n_frames = self.x.end().div_ceil(self.hop);
        self.frames(Some(n_frames));
        let kick = self.kick.map(|k| k.finish(n_frames)).unwrap_or_default();
        let (tonal, tonal_rate) = match self.tonal {
            Some((mut d, mut tonal, rate)) => {
                d.finish(&mut tonal);
                (tonal, rate)
            }
            None => (Vec::new(), self.fs),
        };
        Onsets {
            all: self.all,
            low: self.low,
            kick,
            tonal,
            tonal_rate,
            frame_rate: self.fs / self.hop as f64,
        }
    }
}

/// [`Onsets::kick`], a piece at a time: the tracker's decimated signal (at `fs`) box-decimated to
/// about 1.4 kHz, a 128-sample Hann window centred on every frame (`hop` samples of the tracker's
/// signal apart), the power of the bins from 30 Hz to `top_hz`, and its half-wave rectified rise
/// from frame to frame.
struct KickFront {
    decimate: Decimator,
    y: Tail,
    step: f64,
    lo: usize,
    hi: usize,
    stft: HannStft,
    prev: f32,
    out: Vec<f32>,
}

/// The kick band's window, samples: 93 ms at 1378 Hz, 80-93 ms (bins of 10.8-12.5 Hz) whatever
/// the song's rate.
const KICK_FFT: usize = 128;

impl KickFront {
    fn new(fs: f64, hop: usize, top_hz: f64) -> KickFront {
        let k = ((fs / 1378.125).floor() as usize).max(1);
        let fy = fs / k as f64;
        let bin_hz = fy / KICK_FFT as f64;
        let lo = ((30.0 / bin_hz).floor() as usize).max(1);
        let hi = ((top_hz / bin_hz).ceil() as usize).clamp(lo + 1, KICK_FFT / 2 + 1);
        KickFront {
            decimate: Decimator::new(k),
            y: Tail::default(),
            step: hop as f64 / k as f64,
            lo,
            hi,
            stft: HannStft::new(KICK_FFT),
            prev: 0.0,
            out: Vec::new(),
        }
    }

    fn push(&mut self, x: &[f32]) {
        self.decimate.push(x, &mut self.y.buf);
        self.frames(None);
    }

    fn start(&self, t: usize) -> isize {
        (t as f64 * self.step).round() as isize - KICK_FFT as isize / 2
    }

    fn frames(&mut self, n_frames: Option<usize>) {
        loop {
            let t = self.out.len();
            let start = self.start(t);
            match n_frames {
                Some(n) if t >= n => break,
                None if start + KICK_FFT as isize > self.y.end() as isize => break,
                _ => {}
            }
            let spec = self.y.frame(&mut self.stft, start);
            let e: f32 = spec[self.lo..self.hi].iter().map(|z| z.norm_sqr()).sum();
            self.out
                .push(if t > 0 { (e - self.prev).max(0.0) } else { 0.0 });
            self.prev = e;
        }
        let next = self.start(self.out.len());
        self.y.forget_before(next);
    }

    fn finish(mut self, n_frames: usize) -> Vec<f32> {
        self.decimate.finish(&mut self.y.buf);
        self.frames(Some(n_frames));
        self.out.truncate(n_frames);
        self.out
    }
}

/// The committee's front end ([`super::committee::full_band_onsets`], a piece at a time).
struct FullBandFront {
    decimate: Decimator,
    x: Tail,
    sr_hz: f64,
    n_fft: usize,
    hop: usize,
    stft: HannStft,
    /// The last frame's bins and unit phasors, and the phasors of the frame before.
    x1: Vec<Complex>,
    u1: Vec<Complex>,
    u2: Vec<Complex>,
    m1s: Vec<f32>,
    cd: Vec<f32>,
    fd: Vec<f32>,
    pws: Vec<f32>,
    bin_index: Vec<f32>,
    rms1: f32,
    complex: Vec<f32>,
    flux: Vec<f32>,
    energy: Vec<f32>,
    hfc: Vec<f32>,
}

impl FullBandFront {
    fn new(sample_rate: u32, max_rate_hz: f64) -> FullBandFront {
        let k = if max_rate_hz > 0.0 {
            ((sample_rate as f64 / max_rate_hz).ceil() as usize).max(1)
        } else {
            1
        };
        let sr_hz = sample_rate.max(1) as f64 / k as f64;
        let n_fft = window_len(sr_hz.round() as u32);
        let n_bins = n_fft / 2 + 1;
        let zero = Complex::new(0.0, 0.0);
        FullBandFront {
            decimate: Decimator::new(k),
            x: Tail::default(),
            sr_hz,
            n_fft,
            hop: n_fft / 2,
            stft: HannStft::new(n_fft),
            x1: vec![zero; n_bins],
            u1: vec![zero; n_bins],
            u2: vec![zero; n_bins],
            m1s: vec![0.0; n_bins],
            cd: vec![0.0; n_bins],
            fd: vec![0.0; n_bins],
            pws: vec![0.0; n_bins],
            bin_index: (0..n_bins).map(|k| k as f32).collect(),
            rms1: 0.0,
            complex: Vec::new(),
            flux: Vec::new(),
            energy: Vec::new(),
            hfc: Vec::new(),
        }
    }

    fn push(&mut self, samples: &[f32]) {
        self.decimate.push(samples, &mut self.x.buf);
        self.frames(None);
    }

    fn frames(&mut self, n_frames: Option<usize>) {
        let half = self.n_fft as isize / 2;
        let n_bins = self.n_fft / 2 + 1;
        // The fields borrowed apart, so that the loop over the bins keeps them in registers.
        let FullBandFront {
            x,
            n_fft,
            hop,
            stft,
            x1,
            u1,
            u2,
            m1s,
            cd,
            fd,
            pws,
            bin_index,
            rms1,
            complex,
            flux,
            energy,
            hfc,
            ..
        } = self;
        loop {
            let t = complex.len();
            let start = (t * *hop) as isize - half;
            match n_frames {
                Some(n) if t >= n => break,
                None if start + *n_fft as isize > x.end() as isize => break,
                _ => {}
            }
            let spec = x.frame(stft, start);
            let (x1, u1, u2) = (&mut x1[..n_bins], &mut u1[..n_bins], &mut u2[..n_bins]);
            let (m1s, cd, fd, pws) = (
                &mut m1s[..n_bins],
                &mut cd[..n_bins],
                &mut fd[..n_bins],
                &mut pws[..n_bins],
            );
            // Per bin first (a loop the compiler vectorises), then the sums lane by lane.
            for (k, &z) in spec[..n_bins].iter().enumerate() {
                let pw = z.norm_sqr();
                let m = pw.sqrt();
                // The prediction keeps the last magnitude and continues the last phase advance:
                // |X1| e^{j(2 phi1 - phi2)} = X1 u1 conj(u2), with u the unit phasors (no
                // trigonometry).
                let predicted = x1[k] * u1[k] * u2[k].conj();
                cd[k] = (z - predicted).norm_sqr().sqrt();
                fd[k] = (m - m1s[k]).max(0.0);
                pws[k] = pw;
                u2[k] = u1[k];
                u1[k] = z * (1.0 / m.max(1e-30));
                x1[k] = z;
                m1s[k] = m;
            }
            let c = super::committee::lane_sum(cd, None);
            let f = super::committee::lane_sum(fd, None);
            let p = super::committee::lane_sum(pws, None);
            let h = super::committee::lane_sum(pws, Some(bin_index));
            let rms = (p / n_bins as f64).sqrt() as f32;
            complex.push(c as f32);
            flux.push(f as f32);
            energy.push((rms - *rms1).max(0.0));
            hfc.push(h as f32);
            *rms1 = rms;
        }
        let next = (complex.len() * *hop) as isize - half;
        x.forget_before(next);
    }

    fn finish(mut self) -> FullBandOnsets {
        self.decimate.finish(&mut self.x.buf);
        let n_frames = self.x.end().div_ceil(self.hop);
        self.frames(Some(n_frames));
        FullBandOnsets {
            complex: upsample2(&self.complex),
            flux: upsample2(&self.flux),
            energy: upsample2(&self.energy),
            hfc: upsample2(&self.hfc),
            frame_rate: 2.0 * self.sr_hz / self.hop as f64,
        }
    }
}

/// Both front ends of the default tracker, fed a song a piece at a time.
pub struct FrontEnd {
    sample_rate: u32,
    samples: u64,
    tracker: TrackerFront,
    full_band: Option<FullBandFront>,
}

impl FrontEnd {
    /// A front end for mono samples at `sample_rate` Hz (at least 1) analysed with `p`: the
    /// committee's onset functions only when `p.committee` is on.
    pub fn new(sample_rate: u32, p: &TrackerParams) -> FrontEnd {
        FrontEnd::with(sample_rate, p, p.committee)
    }

    /// [`FrontEnd::new`], with the committee's onset functions or not.
    pub(crate) fn with(sample_rate: u32, p: &TrackerParams, full_band: bool) -> FrontEnd {
        let sample_rate = sample_rate.max(1);
        FrontEnd {
            sample_rate,
            samples: 0,
            tracker: TrackerFront::new(sample_rate, p),
            full_band: full_band.then(|| FullBandFront::new(sample_rate, p.committee_rate_hz)),
        }
    }

    /// The sample rate, Hz.
    pub fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    /// Takes the next samples of the song.
    pub fn push(&mut self, samples: &[f32]) {
        self.samples += samples.len() as u64;
        self.tracker.push(samples);
        if let Some(fb) = &mut self.full_band {
            fb.push(samples);
        }
    }

    /// The onsets of everything pushed.
    pub fn finish(self) -> Features {
        Features {
            onsets: self.tracker.finish(),
            full_band: self.full_band.map(FullBandFront::finish),
            samples: self.samples,
            duration_s: self.samples as f64 / self.sample_rate as f64,
        }
    }
}

/// Samples a whole song is pushed in at a time, so that the buffers of the frames to come stay
/// small (any size gives the same result).
pub(crate) const PIECE: usize = 1 << 16;

/// [`Onsets`] of `samples`, whole.
pub(crate) fn tracker_onsets(samples: &[f32], sample_rate: u32, p: &TrackerParams) -> Onsets {
    let mut f = TrackerFront::new(sample_rate, p);
    samples.chunks(PIECE).for_each(|piece| f.push(piece));
    f.finish()
}

/// [`FullBandOnsets`] of `samples`, whole.
pub(crate) fn full_band(samples: &[f32], sample_rate: u32, max_rate_hz: f64) -> FullBandOnsets {
    let mut f = FullBandFront::new(sample_rate, max_rate_hz);
    samples.chunks(PIECE).for_each(|piece| f.push(piece));
    f.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic noise with clicks, for the front end to chew on.
    fn song(n: usize, sr: u32) -> Vec<f32> {
        let mut s = 7u64;
        let period = sr as usize / 2;
        (0..n)
            .map(|i| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let noise = ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.1;
                noise + if i % period < 300 { 0.7 } else { 0.0 }
            })
            .collect()
    }

    #[test]
    fn the_decimator_in_pieces_matches_it_whole() {
        let x = song(10_007, 8_000);
        for k in [1, 2, 3, 8] {
            let whole: Vec<f32> = x
                .chunks(k)
                .map(|c| c.iter().sum::<f32>() * (1.0 / k as f32))
                .collect();
            let mut d = Decimator::new(k);
            let mut out = Vec::new();
            for piece in x.chunks(5) {
                d.push(piece, &mut out);
            }
            d.finish(&mut out);
            assert_eq!(out, whole, "k = {k}");
        }
    }

    #[test]
    fn a_song_pushed_in_pieces_gives_exactly_what_it_gives_whole() {
        let p = TrackerParams::default();
        for sr in [8_000u32, 22_050, 44_100] {
            let x = song(sr as usize * 7 + 123, sr);
            let mut whole = FrontEnd::new(sr, &p);
            whole.push(&x);
            let whole = whole.finish();
            assert!(whole.onsets.all.len() > 600 && !whole.onsets.kick.is_empty());
            // Pieces of odd sizes: one sample, less than a hop, more than a window.
            for sizes in [&[1usize][..], &[37, 5000, 1], &[4096, 3]] {
                let mut f = FrontEnd::new(sr, &p);
                let mut at = 0;
                for &n in sizes.iter().cycle() {
                    if at >= x.len() {
                        break;
                    }
                    let to = (at + n).min(x.len());
                    f.push(&x[at..to]);
                    at = to;
                }
                assert_eq!(f.finish(), whole, "{sr} Hz in pieces of {sizes:?}");
            }
        }
    }

    #[test]
    fn nothing_pushed_gives_empty_onsets() {
        let f = FrontEnd::new(44_100, &TrackerParams::default()).finish();
        assert_eq!(f.samples, 0);
        assert!(f.onsets.all.is_empty() && f.onsets.kick.is_empty());
        assert!(f.full_band.unwrap().complex.is_empty());
    }
}
