//! `danced beats SONG [--method paper|default] [--bpm-range LO-HI] [--json]`: decode a song and
//! print its beats.

use crate::audio::decode_file;
use crate::beats::{self, BeatTrack, Method};
use serde::Serialize;
use std::path::PathBuf;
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
    /// Seconds spent decoding and analysing.
    elapsed_s: f64,
    beats: &'a [beats::Beat],
}

/// Runs `danced beats`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let pcm = decode_file(&args.song)?;
    let decoded = started.elapsed().as_secs_f64();
    let track = beats::track_in(&pcm, args.method, args.bpm_range);
    let elapsed_s = started.elapsed().as_secs_f64();
    tracing::debug!(
        decode_s = decoded,
        analysis_s = elapsed_s - decoded,
        "beats done"
    );
    let report = Report {
        song: args.song.display().to_string(),
        duration_s: track.duration_s,
        sample_rate: pcm.sample_rate,
        method: args.method,
        bpm_range: args.bpm_range,
        tempo_bpm: track.tempo_bpm,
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
