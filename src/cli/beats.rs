//! `danced beats SONG [--method paper|default] [--bpm-range LO-HI] [--json]`: decode a song and
//! print its beats.
//!
//! The default method analyses the song while it decodes ([`track_file`]): the decoder hands each
//! packet's samples on, and the tracker's front end ([`beats::stream::FrontEnd`]) turns them into
//! onsets as they come, on a second thread when there is a second core, so the PCM is never held
//! whole and little is left to do once the last packet is decoded.

use crate::audio::{decode_file, decode_file_to, DecodeError};
use crate::beats::stream::{Features, FrontEnd};
use crate::beats::{self, BeatTrack, Method, TrackerParams};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `danced beats`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The song: WAV, FLAC, OGG/Vorbis or MP3.
    pub song: PathBuf,
    /// Beat tracker: `default` (onsets, tempo path, dynamic programming) or `paper` (the seed
    /// paper's Find-Beats, the baseline).
    #[arg(long, value_enum, default_value_t = Method::Default)]
    pub method: Method,
    /// Hold the tempo inside this range, `LO-HI` in BPM (e.g. `80-100`), for a song whose tempo you
    /// know. The default method only; the paper's has no tempo to hold.
    #[arg(long, value_name = "LO-HI")]
    pub bpm_range: Option<beats::BpmRange>,
    /// Print one JSON document on stdout instead of a readable summary.
    #[arg(long)]
    pub json: bool,
}

/// The `--json` document.
#[derive(Debug, Serialize)]
struct Report<'a> {
    song: String,
    duration_s: f64,
    sample_rate: u32,
    method: Method,
    #[serde(skip_serializing_if = "Option::is_none")]
    bpm_range: Option<beats::BpmRange>,
    tempo_bpm: f64,
    /// The onset half-way between the beats against at them (`BeatTrack::half_way_onset`).
    #[serde(skip_serializing_if = "Option::is_none")]
    half_way_onset: Option<f64>,
    /// Seconds spent decoding and analysing.
    elapsed_s: f64,
    beats: &'a [beats::Beat],
}

/// Runs `danced beats`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let (track, sample_rate) = match args.method {
        Method::Paper => {
            let pcm = decode_file(&args.song)?;
            (beats::track_in(&pcm, args.method, None), pcm.sample_rate)
        }
        Method::Default => {
            let mut p = TrackerParams::default();
            if let Some(r) = args.bpm_range {
                r.apply(&mut p);
            }
            let threads = std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
            track_file(&args.song, &p, threads)?
        }
    };
    let elapsed_s = started.elapsed().as_secs_f64();
    tracing::debug!(elapsed_s, "beats done");
    let report = Report {
        song: args.song.display().to_string(),
        duration_s: track.duration_s,
        sample_rate,
        method: args.method,
        bpm_range: args.bpm_range,
        tempo_bpm: track.tempo_bpm,
        half_way_onset: track.half_way_onset,
        elapsed_s,
        beats: &track.beats,
    };
    let text = if args.json {
        serde_json::to_string(&report)? + "\n"
    } else {
        summary(&report, &track)
    };
    write_stdout(&text)
}

/// Samples handed to the front end's thread at a time.
const CHUNK: usize = 1 << 16;

/// The default tracker's beats (with `p`) of the song at `path`, and its sample rate: the song is
/// decoded a packet at a time and its front end fed as it comes, on a second thread when `threads`
/// (the decoder keeps one core busy, the front end the other), else in between packets. The beats
/// are exactly those of [`beats::tracker::track`] on the whole decoded song.
pub fn track_file(
    path: &Path,
    p: &TrackerParams,
    threads: bool,
) -> Result<(BeatTrack, u32), DecodeError> {
    let (features, decoded) = if threads {
        front_end_beside(path, p)
    } else {
        let mut front: Option<FrontEnd> = None;
        let decoded = decode_file_to(path, &mut |rate, samples| {
            front
                .get_or_insert_with(|| FrontEnd::new(rate, p))
                .push(samples)
        });
        (front.map(FrontEnd::finish), decoded)
    };
    let decoded = decoded?;
    let features = features.unwrap_or_else(|| FrontEnd::new(decoded.sample_rate, p).finish());
    Ok((
        beats::tracker::track_features(features, p),
        decoded.sample_rate,
    ))
}

/// Decodes `path` on this thread while another runs the front end on what it decodes, in pieces
/// of [`CHUNK`] samples (their buffers handed back to be filled again).
fn front_end_beside(
    path: &Path,
    p: &TrackerParams,
) -> (Option<Features>, Result<crate::audio::Decoded, DecodeError>) {
    let (to_front, from_decoder) = std::sync::mpsc::sync_channel::<(u32, Vec<f32>)>(2);
    let (to_decoder, spent) = std::sync::mpsc::channel::<Vec<f32>>();
    let params = p.clone();
    let front = std::thread::spawn(move || {
        let mut front: Option<FrontEnd> = None;
        for (rate, piece) in from_decoder {
            front
                .get_or_insert_with(|| FrontEnd::new(rate, &params))
                .push(&piece);
            // The decoder may have finished and gone: then nobody needs the buffer back.
            let _ = to_decoder.send(piece);
        }
        front.map(FrontEnd::finish)
    });
    let mut piece = Vec::with_capacity(CHUNK);
    let mut last_rate = 0;
    // The front end's thread only ends when this side hangs up, so a send cannot fail unless that
    // thread panicked, which the join below reports.
    let decoded = decode_file_to(path, &mut |rate, samples| {
        last_rate = rate;
        piece.extend_from_slice(samples);
        if piece.len() >= CHUNK {
            let mut next = spent
                .try_recv()
                .unwrap_or_else(|_| Vec::with_capacity(CHUNK));
            next.clear();
            let _ = to_front.send((rate, std::mem::replace(&mut piece, next)));
        }
    });
    if !piece.is_empty() {
        let _ = to_front.send((last_rate, piece));
    }
    drop(to_front);
    let features = front
        .join()
        .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
    (features, decoded)
}

/// Writes to stdout; a reader that went away (`danced beats x | head`) is not an error.
fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// The readable summary: the song, its tempo, then the beats in rows, a gap of more than two beat
/// periods (a passage with no pulse) on a line of its own.
fn summary(r: &Report<'_>, track: &BeatTrack) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {:.2} s at {} Hz, method {}",
        r.song, r.duration_s, r.sample_rate, r.method
    );
    if track.beats.is_empty() {
        let _ = writeln!(
            s,
            "no beats (no pulse found), analysed in {:.3} s",
            r.elapsed_s
        );
        return s;
    }
    let _ = writeln!(
        s,
        "{} beats, tempo {:.1} BPM, analysed in {:.3} s",
        track.beats.len(),
        r.tempo_bpm,
        r.elapsed_s
    );
    let _ = writeln!(s, "beat times in seconds (strength in brackets):");
    let period = if r.tempo_bpm > 0.0 {
        60.0 / r.tempo_bpm
    } else {
        f64::INFINITY
    };
    let mut on_line = 0;
    for (i, b) in track.beats.iter().enumerate() {
        if i > 0 && b.t - track.beats[i - 1].t > 2.0 * period {
            if on_line != 0 {
                s.push('\n');
            }
            let _ = writeln!(
                s,
                "  -- no beats from {:.2} s to {:.2} s --",
                track.beats[i - 1].t,
                b.t
            );
            on_line = 0;
        }
        let _ = write!(s, "  {:8.3} ({:.2})", b.t, b.strength);
        on_line += 1;
        if on_line == 6 {
            s.push('\n');
            on_line = 0;
        }
    }
    if on_line != 0 {
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::songgen::{render, Style};

    /// A generated song as a WAV file in `dir`, and its PCM as the decoder reads it.
    fn song_file(dir: &Path, style: &Style) -> (PathBuf, crate::audio::Pcm) {
        let path = dir.join("song.wav");
        render(5, style).write_wav(&path).unwrap();
        let pcm = decode_file(&path).unwrap();
        (path, pcm)
    }

    #[test]
    fn a_song_analysed_while_it_decodes_has_the_beats_of_the_whole_decoded_song() {
        let tmp = tempfile::tempdir().unwrap();
        for sample_rate in [22_050, 44_100] {
            let style = Style {
                duration_s: 20.0,
                sample_rate,
                ..Style::default()
            };
            let (path, pcm) = song_file(tmp.path(), &style);
            let p = TrackerParams::default();
            let whole = beats::tracker::track(&pcm, &p);
            assert!(whole.beats.len() > 20, "{} beats", whole.beats.len());
            for threads in [false, true] {
                let (streamed, rate) = track_file(&path, &p, threads).unwrap();
                assert_eq!(rate, sample_rate);
                assert_eq!(streamed, whole, "{sample_rate} Hz, threads {threads}");
            }
            // A user's tempo range is kept too.
            let mut held = p.clone();
            beats::BpmRange::new(50.0, 70.0).unwrap().apply(&mut held);
            let (streamed, _) = track_file(&path, &held, true).unwrap();
            assert_eq!(streamed, beats::tracker::track(&pcm, &held));
        }
    }

    #[test]
    fn silence_and_a_short_file_give_no_beats_and_bad_files_name_themselves() {
        let tmp = tempfile::tempdir().unwrap();
        let p = TrackerParams::default();
        let silent = Style {
            duration_s: 3.0,
            ..Style::default()
        };
        let path = tmp.path().join("quiet.wav");
        let mut w = hound::WavWriter::create(
            &path,
            hound::WavSpec {
                channels: 2,
                sample_rate: 44_100,
                bits_per_sample: 16,
                sample_format: hound::SampleFormat::Int,
            },
        )
        .unwrap();
        for _ in 0..2 * 44_100 * 3 {
            w.write_sample(0i16).unwrap();
        }
        w.finalize().unwrap();
        for threads in [false, true] {
            let (t, _) = track_file(&path, &p, threads).unwrap();
            assert!(t.beats.is_empty() && (t.duration_s - 3.0).abs() < 1e-9);
        }
        let (short, _) = song_file(tmp.path(), &silent);
        let (t, _) = track_file(&short, &p, true).unwrap();
        assert!((t.duration_s - 3.0).abs() < 0.01);
        // A truncated file, and one that is not audio at all.
        let bytes = std::fs::read(&short).unwrap();
        let cut = tmp.path().join("cut.wav");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let text = tmp.path().join("notes.wav");
        std::fs::write(&text, "not a song\n".repeat(50)).unwrap();
        for (bad, want) in [(&cut, "truncated"), (&text, "not a recognised audio file")] {
            for threads in [false, true] {
                let e = track_file(bad, &p, threads).unwrap_err().to_string();
                assert!(e.starts_with(&bad.display().to_string()), "{e}");
                assert!(e.contains(want), "{e}");
            }
        }
    }
}
