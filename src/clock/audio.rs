//! The audio clock: plays the song through cpal; the music position is the number of frames the
//! device took, dated by the output callback's timestamps and corrected for the output latency.
//!
//! The cpal stream is not `Send` on every platform, so it lives on a small thread of its own; the
//! clock shares only atomics with the callback (a sequence lock around the latest anchor
//! `(monotonic instant, music position)`), and between callbacks it extrapolates on the
//! monotonic clock.

use super::{sleep_until, ClockError, MusicClock};
use crate::audio::Pcm;
use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use rubato::{FftFixedIn, Resampler};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// How to open the audio clock.
#[derive(Clone, Debug)]
pub struct AudioOptions {
    /// Output device by name (`None`: the host's default device).
    pub device: Option<String>,
    /// How long to watch the stream before trusting it as a clock.
    pub probe: Duration,
}

impl Default for AudioOptions {
    fn default() -> Self {
        AudioOptions {
            device: None,
            probe: Duration::from_millis(250),
        }
    }
}

/// State shared between the clock and the output callback: atomics only.
struct Shared {
    /// Mono samples at the device rate.
    song: Vec<f32>,
    rate: f64,
    channels: usize,
    /// Set by `start`; until then the callback plays silence and the cursor does not move.
    playing: AtomicBool,
    /// Music position at cursor 0, seconds (bits of an f64).
    start_s: AtomicU64,
    /// Frames of the timeline handed to the device since `start`.
    cursor: AtomicU64,
    /// Frames handed to the device since the stream opened (playing or not), for the probe.
    total_frames: AtomicU64,
    /// Sequence lock around the anchor: odd while the callback writes it.
    seq: AtomicU64,
    /// Nanoseconds since `base` of the callback that set the anchor.
    anchor_ns: AtomicU64,
    /// Music position heard at that instant, seconds (f64 bits).
    anchor_pos: AtomicU64,
    /// The output latency the callback last saw, nanoseconds.
    latency_ns: AtomicU64,
    base: Instant,
}

impl Shared {
    /// Fills one device buffer and moves the anchor. Runs on the audio thread: no allocation.
    fn fill(&self, data: &mut [f32], latency: Duration) {
        let frames = data.len() / self.channels.max(1);
        self.total_frames
            .fetch_add(frames as u64, Ordering::Relaxed);
        if !self.playing.load(Ordering::Acquire) {
            data.fill(0.0);
            return;
        }
        let now = self.base.elapsed();
        let cursor = self.cursor.fetch_add(frames as u64, Ordering::AcqRel);
        let start_s = f64::from_bits(self.start_s.load(Ordering::Acquire));
        // The frame at `cursor` is heard `latency` after now: now we hear the frame `latency` earlier.
        let pos = start_s + cursor as f64 / self.rate - latency.as_secs_f64();
        self.seq.fetch_add(1, Ordering::AcqRel);
        self.anchor_ns
            .store(now.as_nanos() as u64, Ordering::Release);
        self.anchor_pos.store(pos.to_bits(), Ordering::Release);
        self.latency_ns
            .store(latency.as_nanos() as u64, Ordering::Relaxed);
        self.seq.fetch_add(1, Ordering::AcqRel);
        // Timeline sample k is song sample (start_s * rate + k): silence before 0 and after the end.
        let first = (start_s * self.rate).round() as i64 + cursor as i64;
        for (i, frame) in data.chunks_exact_mut(self.channels.max(1)).enumerate() {
            let k = first + i as i64;
            let v = if k >= 0 && (k as usize) < self.song.len() {
                self.song[k as usize]
            } else {
                0.0
            };
            frame.fill(v);
        }
    }

    /// The latest anchor, read consistently.
    fn anchor(&self) -> Option<(Duration, f64)> {
        for _ in 0..64 {
            let s1 = self.seq.load(Ordering::Acquire);
            if s1 == 0 {
                return None;
            }
            if s1 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let ns = self.anchor_ns.load(Ordering::Acquire);
            let pos = f64::from_bits(self.anchor_pos.load(Ordering::Acquire));
            if self.seq.load(Ordering::Acquire) == s1 {
                return Some((Duration::from_nanos(ns), pos));
            }
        }
        None
    }
}

/// The music position from the callbacks' anchors, without their scheduling noise.
///
/// Each callback says: at instant `T` (seconds), the position heard is `p`, so the offset of the
/// music against the monotonic clock is `p − T`. A callback that runs late (the audio thread
/// woken late, a sound server that hands out buffers in bursts) makes the offset look smaller,
/// never larger, so the estimate is the largest offset of the last [`WINDOW_S`](Self::WINDOW_S)
/// of anchors: it follows the earliest, least delayed callbacks. The device's drift against the
/// monotonic clock (tens of ppm) moves the offset by microseconds over the window; an underrun
/// that delays the music for good is followed once its anchors leave the window.
///
/// The position given out moves to a new estimate by slewing — running at most
/// [`SLEW`](Self::SLEW) faster or slower than real time — so that a correction is never a jump
/// (a jump forward is a late tick; one backward, a held pose); only a correction larger than
/// [`STEP_S`](Self::STEP_S) (the first anchor, a long underrun) is made at once.
#[derive(Debug, Clone)]
pub struct AnchorFilter {
    /// (instant, offset) of recent anchors, oldest first, in a ring.
    ring: [(f64, f64); Self::CAP],
    head: usize,
    len: usize,
    estimate: Option<f64>,
    /// The offset given out, and the instant it was given out at.
    applied: Option<(f64, f64)>,
}

impl Default for AnchorFilter {
    fn default() -> Self {
        AnchorFilter {
            ring: [(0.0, 0.0); Self::CAP],
            head: 0,
            len: 0,
            estimate: None,
            applied: None,
        }
    }
}

impl AnchorFilter {
    /// Anchors older than this (seconds) no longer count.
    pub const WINDOW_S: f64 = 2.0;
    /// Anchors kept at most (a callback every 4 ms fills two seconds).
    const CAP: usize = 512;
    /// Largest rate of a correction: the position runs at 1 ± this.
    pub const SLEW: f64 = 0.05;
    /// A correction larger than this (seconds) is made at once.
    pub const STEP_S: f64 = 0.25;

    /// A new anchor: the position heard at instant `t` is `pos` (seconds).
    pub fn push(&mut self, t: f64, pos: f64) {
        let k = (self.head + self.len) % Self::CAP;
        self.ring[k] = (t, pos - t);
        if self.len < Self::CAP {
            self.len += 1;
        } else {
            self.head = (self.head + 1) % Self::CAP;
        }
        while self.len > 1 && self.ring[self.head].0 < t - Self::WINDOW_S {
            self.head = (self.head + 1) % Self::CAP;
            self.len -= 1;
        }
        let best = (0..self.len)
            .map(|i| self.ring[(self.head + i) % Self::CAP].1)
            .fold(f64::NEG_INFINITY, f64::max);
        self.estimate = Some(best);
    }

    /// Whether an anchor has come (the device has begun to play).
    pub fn has_anchor(&self) -> bool {
        self.estimate.is_some()
    }

    /// The position at instant `t` (not earlier than the last call's), once there is an anchor.
    pub fn position(&mut self, t: f64) -> Option<f64> {
        let target = self.estimate?;
        let off = match self.applied {
            Some((at, off)) if (target - off).abs() <= Self::STEP_S => {
                let most = Self::SLEW * (t - at).max(0.0);
                off + (target - off).clamp(-most, most)
            }
            _ => target,
        };
        self.applied = Some((t, off));
        Some(t + off)
    }
}

/// Plays a song on the sound device and reports its playback position.
pub struct AudioClock {
    shared: Arc<Shared>,
    device: String,
    started: Option<f64>,
    last: f64,
    filter: AnchorFilter,
    /// The anchor last fed to the filter (its instant, nanoseconds since `base`).
    seen_ns: u64,
    stop: Option<mpsc::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl std::fmt::Debug for AudioClock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AudioClock")
            .field("device", &self.device)
            .field("rate", &self.shared.rate)
            .finish()
    }
}

impl AudioClock {
    /// Opens an output stream for `pcm` (resampled to the device rate if it differs), plays
    /// silence while it checks that the device really plays in real time, and returns a clock
    /// whose music starts at [`start`](MusicClock::start). Fails with [`ClockError`] when there is
    /// no device, no stream, or the device is not a clock (ALSA `null`, faster than real time).
    pub fn open(pcm: &Pcm, opts: &AudioOptions) -> Result<AudioClock, ClockError> {
        if pcm.sample_rate == 0 || pcm.samples.is_empty() {
            return Err(ClockError::EmptySong {
                sample_rate: pcm.sample_rate,
                samples: pcm.samples.len(),
            });
        }
        quiet_alsa();
        let host = cpal::default_host();
        let device = match &opts.device {
            None => host
                .default_output_device()
                .ok_or(ClockError::NoDevice { name: None })?,
            Some(name) => host
                .output_devices()
                .map_err(|e| ClockError::Stream {
                    device: name.clone(),
                    detail: e.to_string(),
                })?
                .find(|d| d.name().map(|n| &n == name).unwrap_or(false))
                .ok_or_else(|| ClockError::NoDevice {
                    name: Some(name.clone()),
                })?,
        };
        let name = device.name().unwrap_or_else(|_| "?".into());
        if name == "null" {
            return Err(ClockError::NotRealTime {
                device: name,
                detail: "ALSA's `null` device discards audio at any speed".into(),
            });
        }
        let stream_err = |detail: String| ClockError::Stream {
            device: name.clone(),
            detail,
        };
        let supported = device
            .default_output_config()
            .map_err(|e| stream_err(e.to_string()))?;
        let config: cpal::StreamConfig = supported.config();
        let rate = config.sample_rate.0;
        let song = resample(&pcm.samples, pcm.sample_rate, rate);
        let shared = Arc::new(Shared {
            song,
            rate: rate as f64,
            channels: config.channels as usize,
            playing: AtomicBool::new(false),
            start_s: AtomicU64::new(0f64.to_bits()),
            cursor: AtomicU64::new(0),
            total_frames: AtomicU64::new(0),
            seq: AtomicU64::new(0),
            anchor_ns: AtomicU64::new(0),
            anchor_pos: AtomicU64::new(0),
            latency_ns: AtomicU64::new(0),
            base: Instant::now(),
        });

        // The stream is built, played and dropped on its own thread.
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let (stop_tx, stop_rx) = mpsc::channel::<()>();
        let sh = shared.clone();
        let format = supported.sample_format();
        let thread = std::thread::Builder::new()
            .name("danced-audio".into())
            .spawn(move || {
                let built = build_stream(&device, &config, format, sh);
                let stream =
                    match built.and_then(|s| s.play().map(|_| s).map_err(|e| e.to_string())) {
                        Ok(s) => s,
                        Err(e) => {
                            let _ = ready_tx.send(Err(e));
                            return;
                        }
                    };
                let _ = ready_tx.send(Ok(()));
                let _ = stop_rx.recv();
                drop(stream);
            })
            .map_err(|e| stream_err(e.to_string()))?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(stream_err(e));
            }
            Err(_) => return Err(stream_err("the audio thread ended".into())),
        }
        let mut clock = AudioClock {
            shared,
            device: name.clone(),
            started: None,
            last: f64::NEG_INFINITY,
            filter: AnchorFilter::default(),
            seen_ns: 0,
            stop: Some(stop_tx),
            thread: Some(thread),
        };

        // Probe: a real device takes about `rate` frames a second (plus its buffer up front).
        let t0 = Instant::now();
        std::thread::sleep(opts.probe);
        let elapsed = t0.elapsed().as_secs_f64();
        let took = clock.shared.total_frames.load(Ordering::Relaxed);
        if let Err(why) = judge_probe(took, elapsed, rate) {
            clock.close();
            return Err(why.into_error(name));
        }
        Ok(clock)
    }

    /// The device's name.
    pub fn device(&self) -> &str {
        &self.device
    }

    /// The device's sample rate.
    pub fn sample_rate(&self) -> u32 {
        self.shared.rate as u32
    }

    /// The output latency the device last reported, seconds.
    pub fn latency_s(&self) -> f64 {
        self.shared.latency_ns.load(Ordering::Relaxed) as f64 * 1e-9
    }

    fn close(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for AudioClock {
    fn drop(&mut self) {
        self.close();
    }
}

impl MusicClock for AudioClock {
    fn start(&mut self, at_s: f64) {
        self.shared.start_s.store(at_s.to_bits(), Ordering::Release);
        self.shared.cursor.store(0, Ordering::Release);
        self.shared.playing.store(true, Ordering::Release);
        self.started = Some(at_s);
        self.last = at_s;
        self.filter = AnchorFilter::default();
        self.seen_ns = 0;
    }

    fn now(&mut self) -> f64 {
        let Some(start) = self.started else {
            return 0.0;
        };
        if let Some((at, pos)) = self.shared.anchor() {
            let ns = at.as_nanos() as u64;
            if ns != self.seen_ns {
                self.seen_ns = ns;
                self.filter.push(at.as_secs_f64(), pos);
            }
        }
        // No buffer since start yet: the music has not begun.
        let pos = self
            .filter
            .position(self.shared.base.elapsed().as_secs_f64())
            .unwrap_or(start);
        if pos > self.last {
            self.last = pos;
        }
        self.last
    }

    fn wait_until(&mut self, t_s: f64) {
        // Sleep on the monotonic clock for the remaining music time; re-check (the anchor moves).
        // Before the device has begun to play the position stands still: return after 10 ms of
        // waiting, so the caller can look at its commands (the scheduler waits again).
        let give_up = Instant::now() + Duration::from_millis(10);
        loop {
            let left = t_s - self.now();
            if left <= 0.0 {
                return;
            }
            let wake = Instant::now() + Duration::from_secs_f64(left.min(1.0));
            if wake > give_up && !self.filter.has_anchor() {
                sleep_until(give_up);
                return;
            }
            sleep_until(wake);
        }
    }
}

/// Why a probed stream is not a clock.
#[derive(Debug, PartialEq)]
enum ProbeVerdict {
    TooFast { took_s: f64, elapsed_s: f64 },
    Silent { elapsed_s: f64 },
}

impl ProbeVerdict {
    fn into_error(self, device: String) -> ClockError {
        match self {
            ProbeVerdict::TooFast { took_s, elapsed_s } => ClockError::NotRealTime {
                device,
                detail: format!("it took {took_s:.1} s of audio in {elapsed_s:.3} s"),
            },
            ProbeVerdict::Silent { elapsed_s } => ClockError::Stream {
                device,
                detail: format!("the device asked for no audio in {:.0} ms", elapsed_s * 1e3),
            },
        }
    }
}

/// A real device takes about `rate` frames a second, plus its buffer up front (allowed: one
/// second, and twice the rate); one that takes more is discarding audio (ALSA `null`), one that
/// takes none is stuck.
fn judge_probe(took_frames: u64, elapsed_s: f64, rate: u32) -> Result<(), ProbeVerdict> {
    let allowed = (elapsed_s * 2.0 + 1.0) * rate as f64;
    if took_frames as f64 > allowed {
        return Err(ProbeVerdict::TooFast {
            took_s: took_frames as f64 / rate as f64,
            elapsed_s,
        });
    }
    if took_frames == 0 {
        return Err(ProbeVerdict::Silent { elapsed_s });
    }
    Ok(())
}

/// ALSA prints its own errors on stderr (a machine without a sound card gets a screenful while
/// cpal looks for a device); we report the failure ourselves in one line, so silence them.
#[cfg(target_os = "linux")]
fn quiet_alsa() {
    use std::os::raw::{c_char, c_int};
    type Handler = unsafe extern "C" fn(*const c_char, c_int, *const c_char, c_int, *const c_char);
    extern "C" {
        // libasound, linked by cpal's ALSA backend.
        fn snd_lib_error_set_handler(handler: Option<Handler>) -> c_int;
    }
    // Ignores every argument (ALSA calls it as a variadic function; the extra arguments are unread).
    unsafe extern "C" fn ignore(
        _: *const c_char,
        _: c_int,
        _: *const c_char,
        _: c_int,
        _: *const c_char,
    ) {
    }
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: installs a handler that reads nothing; libasound keeps a plain function pointer.
    ONCE.call_once(|| unsafe {
        snd_lib_error_set_handler(Some(ignore));
    });
}

#[cfg(not(target_os = "linux"))]
fn quiet_alsa() {}

fn build_stream(
    device: &cpal::Device,
    config: &cpal::StreamConfig,
    format: cpal::SampleFormat,
    sh: Arc<Shared>,
) -> Result<cpal::Stream, String> {
    let err_fn = |e: cpal::StreamError| tracing::warn!("audio output: {e}");
    let r = match format {
        cpal::SampleFormat::F32 => device.build_output_stream(
            config,
            move |data: &mut [f32], info: &cpal::OutputCallbackInfo| sh.fill(data, latency(info)),
            err_fn,
            None,
        ),
        cpal::SampleFormat::I16 => {
            let mut buf = Vec::<f32>::new();
            device.build_output_stream(
                config,
                move |data: &mut [i16], info: &cpal::OutputCallbackInfo| {
                    convert(&sh, &mut buf, data, latency(info), |v| {
                        (v.clamp(-1.0, 1.0) * i16::MAX as f32) as i16
                    })
                },
                err_fn,
                None,
            )
        }
        cpal::SampleFormat::I32 => {
            let mut buf = Vec::<f32>::new();
            device.build_output_stream(
                config,
                move |data: &mut [i32], info: &cpal::OutputCallbackInfo| {
                    convert(&sh, &mut buf, data, latency(info), |v| {
                        (v.clamp(-1.0, 1.0) as f64 * i32::MAX as f64) as i32
                    })
                },
                err_fn,
                None,
            )
        }
        cpal::SampleFormat::U16 => {
            let mut buf = Vec::<f32>::new();
            device.build_output_stream(
                config,
                move |data: &mut [u16], info: &cpal::OutputCallbackInfo| {
                    convert(&sh, &mut buf, data, latency(info), |v| {
                        ((v.clamp(-1.0, 1.0) + 1.0) * 32767.5) as u16
                    })
                },
                err_fn,
                None,
            )
        }
        other => return Err(format!("unsupported sample format {other}")),
    };
    r.map_err(|e| e.to_string())
}

/// Fills a non-f32 buffer through a scratch f32 buffer (grown once, to the device's period).
fn convert<T: Copy>(
    sh: &Shared,
    buf: &mut Vec<f32>,
    data: &mut [T],
    lat: Duration,
    f: impl Fn(f32) -> T,
) {
    if buf.len() < data.len() {
        buf.resize(data.len(), 0.0);
    }
    let b = &mut buf[..data.len()];
    sh.fill(b, lat);
    for (o, v) in data.iter_mut().zip(b.iter()) {
        *o = f(*v);
    }
}

fn latency(info: &cpal::OutputCallbackInfo) -> Duration {
    let ts = info.timestamp();
    ts.playback
        .duration_since(&ts.callback)
        .unwrap_or(Duration::ZERO)
}

/// Resamples mono audio from `from` Hz to `to` Hz (band-limited, rubato's FFT resampler),
/// keeping it aligned: output sample k is input time k / to.
pub fn resample(samples: &[f32], from: u32, to: u32) -> Vec<f32> {
    if from == to || samples.is_empty() || from == 0 || to == 0 {
        return samples.to_vec();
    }
    let want = (samples.len() as f64 * to as f64 / from as f64).round() as usize;
    let mut r = match FftFixedIn::<f32>::new(from as usize, to as usize, 1024, 2, 1) {
        Ok(r) => r,
        Err(_) => return samples.to_vec(),
    };
    let delay = r.output_delay();
    let mut out = Vec::with_capacity(want + delay + 4096);
    let mut pos = 0;
    let mut obuf = r.output_buffer_allocate(true);
    while out.len() < want + delay {
        let need = r.input_frames_next();
        let res = if pos + need <= samples.len() {
            let chunk = [&samples[pos..pos + need]];
            pos += need;
            r.process_into_buffer(&chunk, &mut obuf, None)
        } else if pos < samples.len() {
            let chunk = [&samples[pos..]];
            pos = samples.len();
            r.process_partial_into_buffer(Some(&chunk), &mut obuf, None)
        } else {
            r.process_partial_into_buffer(None::<&[&[f32]]>, &mut obuf, None)
        };
        match res {
            Ok((_, n)) => out.extend_from_slice(&obuf[0][..n]),
            Err(_) => break,
        }
    }
    let mut v: Vec<f32> = out.into_iter().skip(delay).take(want).collect();
    v.resize(want, 0.0);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_faster_than_real_time_or_silent_is_not_a_clock() {
        // 0.25 s of probing at 48 kHz: a real device takes 12 000 frames plus its buffer.
        assert_eq!(judge_probe(12_000 + 4096, 0.25, 48_000), Ok(()));
        assert_eq!(
            judge_probe(48_000, 0.25, 48_000),
            Ok(()),
            "a one-second buffer is allowed"
        );
        assert!(matches!(
            judge_probe(5_000_000, 0.25, 48_000),
            Err(ProbeVerdict::TooFast { .. })
        ));
        assert!(matches!(
            judge_probe(0, 0.25, 48_000),
            Err(ProbeVerdict::Silent { .. })
        ));
        let e = judge_probe(5_000_000, 0.25, 48_000)
            .unwrap_err()
            .into_error("null".into());
        assert!(e.to_string().contains("`null` is not a clock"), "{e}");
    }

    #[test]
    fn the_anchor_filter_follows_the_earliest_callbacks() {
        // Callbacks every 25 ms, each late by 0–20 ms (pseudo-random), one very late; the music
        // runs 0.1 s behind the monotonic clock.
        let mut f = AnchorFilter::default();
        assert_eq!(f.position(1.0), None);
        let mut x = 7u32;
        for k in 0..400 {
            let t_true = k as f64 * 0.025;
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let late = if k == 200 {
                0.080
            } else {
                (x >> 16) as f64 / 65_536.0 * 0.020
            };
            // Heard at t_true: position t_true − 0.1; the callback runs at t_true + late.
            f.push(t_true + late, t_true - 0.1);
            if k > 100 {
                let p = f.position(t_true + late).unwrap();
                let truth = t_true + late - 0.1;
                assert!((p - truth).abs() < 0.002, "k {k}: {p} vs {truth}");
            }
        }
    }

    #[test]
    fn the_anchor_filter_follows_a_lasting_delay_within_its_window() {
        let mut f = AnchorFilter::default();
        for k in 0..200 {
            let t = k as f64 * 0.01;
            // At 1 s the music is held back 50 ms for good (an underrun).
            let pos = if t < 1.0 { t } else { t - 0.05 };
            f.push(t, pos);
        }
        // Within the window the earlier, larger offset still counts.
        assert!((f.position(2.0).unwrap() - 2.0).abs() < 1e-9);
        let (mut last_t, mut last) = (2.0, 2.0);
        for k in 200..400 {
            let t = k as f64 * 0.01;
            f.push(t, t - 0.05);
            // The correction is slewed: the position runs at 0.95..1.05 of real time.
            let p = f.position(t + 0.005).unwrap();
            let speed = (p - last) / (t + 0.005 - last_t);
            assert!(speed > 0.949 && speed < 1.051, "{speed} at {t}");
            (last_t, last) = (t + 0.005, p);
        }
        assert!((f.position(4.0).unwrap() - 3.95).abs() < 1e-9);
    }

    #[test]
    fn resampling_to_the_same_rate_changes_nothing() {
        let x: Vec<f32> = (0..1000).map(|i| (i as f32 * 0.01).sin()).collect();
        assert_eq!(resample(&x, 44100, 44100), x);
    }

    #[test]
    fn resampling_keeps_length_and_timing() {
        // A 440 Hz sine at 44.1 kHz resampled to 48 kHz is the same sine at 48 kHz.
        let (from, to) = (44100u32, 48000u32);
        let x: Vec<f32> = (0..from)
            .map(|i| (std::f64::consts::TAU * 440.0 * i as f64 / from as f64).sin() as f32)
            .collect();
        let y = resample(&x, from, to);
        assert_eq!(y.len(), to as usize);
        let worst = (2000..y.len() - 2000)
            .map(|k| {
                let want = (std::f64::consts::TAU * 440.0 * k as f64 / to as f64).sin() as f32;
                (y[k] - want).abs()
            })
            .fold(0f32, f32::max);
        assert!(worst < 0.01, "resampled sine is off by {worst}");
    }

    #[test]
    fn the_callback_counts_frames_and_plays_the_song_after_the_preroll() {
        let sh = Shared {
            song: vec![0.5; 100],
            rate: 100.0,
            channels: 2,
            playing: AtomicBool::new(false),
            start_s: AtomicU64::new(0f64.to_bits()),
            cursor: AtomicU64::new(0),
            total_frames: AtomicU64::new(0),
            seq: AtomicU64::new(0),
            anchor_ns: AtomicU64::new(0),
            anchor_pos: AtomicU64::new(0),
            latency_ns: AtomicU64::new(0),
            base: Instant::now(),
        };
        let mut buf = vec![1.0f32; 40]; // 20 frames of 2 channels
        sh.fill(&mut buf, Duration::ZERO);
        assert!(buf.iter().all(|&v| v == 0.0), "silence before start");
        assert!(sh.anchor().is_none());
        // start 0.1 s before the song: 10 frames of silence, then the song
        sh.start_s.store((-0.1f64).to_bits(), Ordering::SeqCst);
        sh.playing.store(true, Ordering::SeqCst);
        sh.fill(&mut buf, Duration::from_millis(30));
        assert!(buf[..20].iter().all(|&v| v == 0.0));
        assert!(buf[20..].iter().all(|&v| v == 0.5));
        let (_, pos) = sh.anchor().unwrap();
        assert!(
            (pos - (-0.1 - 0.03)).abs() < 1e-9,
            "heard position is corrected for latency: {pos}"
        );
        sh.fill(&mut buf, Duration::from_millis(30));
        let (_, pos) = sh.anchor().unwrap();
        assert!((pos - (-0.1 + 0.2 - 0.03)).abs() < 1e-9, "{pos}");
        assert_eq!(sh.total_frames.load(Ordering::SeqCst), 60);
    }
}
