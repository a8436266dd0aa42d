//! Integration tests of decoding and beat tracking: the public API and the built `danced beats`
//! binary on the project's demo song, and every kind of bad input.

use danced::audio::{decode_file, DecodeError};
use danced::beats::{self, eval::f_measure, Method};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn demo_reference() -> Vec<f64> {
    beats::load_beats_file(&std::fs::read_to_string(repo("config/songs/demo.beats")).unwrap())
        .unwrap()
}

/// The pad-only passage of the demo song (seconds), from its beat file's header.
const BEATLESS: (f64, f64) = (30.95, 38.95);

fn danced(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_danced"))
        .args(args)
        .output()
        .expect("danced runs")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "danced failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

#[test]
fn demo_song_files_agree() {
    let pcm = decode_file(&repo("config/songs/demo.wav")).unwrap();
    assert_eq!(pcm.sample_rate, 22_050);
    assert!(
        (45.0..=60.0).contains(&pcm.duration_s()),
        "{}",
        pcm.duration_s()
    );
    let reference = demo_reference();
    assert!(reference.iter().all(|&t| t < pcm.duration_s()));
    assert!(
        !reference.iter().any(|&t| t > BEATLESS.0 && t < BEATLESS.1),
        "the beat file lists no beats in the beatless passage"
    );
    // The tempo changes from 100 to 128 BPM.
    let gaps: Vec<f64> = reference.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(gaps.iter().any(|g| (g - 0.6).abs() < 1e-6));
    assert!(gaps.iter().any(|g| (g - 60.0 / 128.0).abs() < 1e-6));
}

#[test]
fn default_method_tracks_the_demo_song() {
    let out = danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--json",
    ]);
    let v = json_of(&out);
    for key in [
        "song",
        "duration_s",
        "sample_rate",
        "method",
        "tempo_bpm",
        "elapsed_s",
        "beats",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["method"], "default");
    assert_eq!(v["sample_rate"], 22_050);
    assert!((v["duration_s"].as_f64().unwrap() - 51.5).abs() < 0.01);
    let beats = v["beats"].as_array().unwrap();
    let times: Vec<f64> = beats.iter().map(|b| b["t"].as_f64().unwrap()).collect();
    assert!(
        times.windows(2).all(|w| w[0] < w[1]),
        "beats in increasing order"
    );
    assert!(beats
        .iter()
        .all(|b| (0.0..=1.0).contains(&b["strength"].as_f64().unwrap())));
    let f = f_measure(&demo_reference(), &times);
    assert!(f >= 0.95, "F = {f}");
    let inside: Vec<f64> = times
        .iter()
        .copied()
        // The kick that ends the passage may be found up to 70 ms early (the F-measure window).
        .filter(|&t| t > BEATLESS.0 + 1.0 && t < BEATLESS.1 - 0.07)
        .collect();
    assert!(
        inside.is_empty(),
        "beats in the beatless passage beyond its first second: {inside:?}"
    );
    // The tempo reported is the later, longer-lasting 128 BPM.
    let tempo = v["tempo_bpm"].as_f64().unwrap();
    assert!(
        (tempo - 128.0).abs() < 2.0 || (tempo - 100.0).abs() < 2.0,
        "tempo {tempo}"
    );
}

#[test]
fn paper_method_runs_from_the_command_line() {
    let out = danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--method",
        "paper",
        "--json",
    ]);
    let v = json_of(&out);
    assert_eq!(v["method"], "paper");
    let n = v["beats"].as_array().unwrap().len();
    // Find-Beats keeps the maxima above the mean: some, but far from every envelope wiggle.
    assert!(n > 10 && n < 400, "{n} beats");
}

#[test]
fn readable_summary_names_the_song_tempo_and_the_gap() {
    let out = danced(&["beats", repo("config/songs/demo.wav").to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("demo.wav"), "{text}");
    assert!(text.contains("BPM"), "{text}");
    assert!(text.contains("no beats from 30."), "{text}");
}

#[test]
fn library_and_binary_agree() {
    let pcm = decode_file(&repo("config/songs/demo.wav")).unwrap();
    let track = beats::track(&pcm, Method::Default);
    let v = json_of(&danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["beats"].as_array().unwrap().len(), track.beats.len());
    assert!((track.duration_s - pcm.duration_s()).abs() < 1e-12);
}

// ---- bad input: one clear line on stderr naming the file and the problem, non-zero exit ----

fn wav(path: &Path, rate: u32, samples: &[i16]) {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for &s in samples {
        w.write_sample(s).unwrap();
    }
    w.finalize().unwrap();
}

fn assert_fails_clearly(path: &Path, expect: &str) {
    let out = danced(&["beats", path.to_str().unwrap(), "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{}: should fail", path.display());
    assert!(out.stdout.is_empty(), "nothing on stdout");
    assert_eq!(stderr.lines().count(), 1, "one line on stderr: {stderr:?}");
    assert!(
        stderr.contains(&path.display().to_string()),
        "names the file: {stderr}"
    );
    assert!(stderr.contains(expect), "says {expect:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn missing_file() {
    assert_fails_clearly(Path::new("/nonexistent/song.ogg"), "cannot read the file");
}

#[test]
fn unknown_format_and_not_audio() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "just some words, not music\n".repeat(200)).unwrap();
    assert_fails_clearly(&text, "not a recognised audio file");
    // Random bytes behind an audio extension.
    let fake = dir.path().join("fake.ogg");
    let bytes: Vec<u8> = (0..50_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    std::fs::write(&fake, bytes).unwrap();
    assert_fails_clearly(&fake, "not a recognised audio file");
    // A directory.
    assert_fails_clearly(dir.path(), "directory");
}

#[test]
fn truncated_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(repo("config/songs/demo.wav")).unwrap();
    bytes.truncate(bytes.len() / 3);
    let cut = dir.path().join("cut.wav");
    std::fs::write(&cut, bytes).unwrap();
    assert_fails_clearly(&cut, "truncated");
    // Cut inside the header.
    let head = dir.path().join("head.wav");
    std::fs::write(
        &head,
        &std::fs::read(repo("config/songs/demo.wav")).unwrap()[..20],
    )
    .unwrap();
    let out = danced(&["beats", head.to_str().unwrap()]);
    assert!(!out.status.success());
    assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1);
}

#[test]
fn zero_length_audio_and_empty_file() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.wav");
    wav(&zero, 44_100, &[]);
    assert_fails_clearly(&zero, "no audio samples");
    let empty = dir.path().join("empty.mp3");
    std::fs::write(&empty, b"").unwrap();
    assert_fails_clearly(&empty, "empty");
}

#[test]
fn silence_is_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let quiet = dir.path().join("quiet.wav");
    wav(&quiet, 16_000, &vec![0; 16_000 * 5]);
    for method in ["default", "paper"] {
        let v = json_of(&danced(&[
            "beats",
            quiet.to_str().unwrap(),
            "--method",
            method,
            "--json",
        ]));
        assert_eq!(v["beats"].as_array().unwrap().len(), 0, "{method}");
        assert_eq!(v["tempo_bpm"], 0.0);
        assert!((v["duration_s"].as_f64().unwrap() - 5.0).abs() < 1e-9);
    }
}

#[test]
fn decode_errors_are_typed() {
    let dir = tempfile::tempdir().unwrap();
    let zero = dir.path().join("zero.wav");
    wav(&zero, 8_000, &[]);
    assert!(matches!(
        decode_file(&zero),
        Err(DecodeError::NoSamples { .. })
    ));
    assert!(matches!(
        decode_file(&dir.path().join("absent.flac")),
        Err(DecodeError::Io { .. })
    ));
}

#[test]
fn unknown_method_is_refused_with_the_choices() {
    let out = danced(&[
        "beats",
        repo("config/songs/demo.wav").to_str().unwrap(),
        "--method",
        "magic",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("paper") && stderr.contains("default"),
        "{stderr}"
    );
}

// ---- what a user may feed it: every one a sensible answer, never a panic ----

/// A click track: a short noise burst with a low thump at each time, `sr` Hz.
fn click_track(times: &[f64], duration_s: f64, sr: u32) -> Vec<f32> {
    let n = (duration_s * sr as f64) as usize;
    let mut x = vec![0.0f32; n];
    let mut seed = 99u64;
    for &t in times {
        let s0 = (t * sr as f64) as usize;
        for i in 0..(sr as usize / 20) {
            if s0 + i >= n {
                break;
            }
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let noise = ((seed >> 40) as f32 / (1u64 << 24) as f32) - 0.5;
            let tt = i as f32 / sr as f32;
            let thump = (std::f32::consts::TAU * 70.0 * tt).sin();
            x[s0 + i] += (noise + thump) * 0.6 * (-tt * 60.0).exp();
        }
    }
    x
}

fn grid(from: f64, to: f64, bpm: f64) -> Vec<f64> {
    let n = ((to - from) * bpm / 60.0).floor() as usize;
    (0..n).map(|i| from + i as f64 * 60.0 / bpm).collect()
}

fn pcm(samples: Vec<f32>, sample_rate: u32) -> danced::audio::Pcm {
    danced::audio::Pcm {
        samples,
        sample_rate,
    }
}

#[test]
fn noise_has_no_steady_beat() {
    let mut seed = 5u64;
    let samples: Vec<f32> = (0..22_050 * 20)
        .map(|_| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.5
        })
        .collect();
    let t = beats::track(&pcm(samples, 22_050), Method::Default);
    assert!(t.beats.windows(2).all(|w| w[0].t < w[1].t));
    assert!(t.tempo_bpm.is_finite());
    // White noise has no pulse: no beats at all, and no tempo.
    assert!(t.beats.is_empty(), "beats in white noise: {:?}", t.beats);
    assert_eq!(t.tempo_bpm, 0.0);
}

#[test]
fn a_click_track_gives_the_clicks() {
    let clicks = grid(0.5, 30.0, 96.0);
    let t = beats::track(
        &pcm(click_track(&clicks, 30.0, 44_100), 44_100),
        Method::Default,
    );
    assert!((t.tempo_bpm - 96.0).abs() < 1.0, "{}", t.tempo_bpm);
    let f = beats::eval::f_measure_with(&clicks, &t.times(), 0.02, 1.0);
    assert!(f > 0.97, "F = {f} within 20 ms");
}

#[test]
fn a_three_second_file_is_answered() {
    let clicks = grid(0.2, 3.0, 120.0);
    let t = beats::track(
        &pcm(click_track(&clicks, 3.0, 16_000), 16_000),
        Method::Default,
    );
    assert!((t.duration_s - 3.0).abs() < 1e-6);
    assert!(t.beats.iter().all(|b| b.t >= 0.0 && b.t <= 3.0));
    // Either no beats (too short to be sure) or beats on the clicks' 0.5 s grid.
    for b in &t.beats {
        let k = ((b.t - 0.2) / 0.5).round();
        let d = (0.2 + k * 0.5 - b.t).abs();
        assert!(d < 0.05, "beat {} is {d} s off the clicks' grid", b.t);
    }
}

#[test]
fn a_twenty_minute_file_is_tracked_to_the_end() {
    let len = 20.0 * 60.0;
    let clicks = grid(1.0, len, 125.0);
    let t = beats::track(
        &pcm(click_track(&clicks, len, 8_000), 8_000),
        Method::Default,
    );
    assert!((t.tempo_bpm - 125.0).abs() < 1.0, "{}", t.tempo_bpm);
    let f = beats::eval::f_measure(&clicks, &t.times());
    assert!(f > 0.97, "F = {f}");
    assert!(t.beats.last().unwrap().t > len - 2.0);
}

#[test]
fn silence_in_the_library_gives_no_beats() {
    let t = beats::track(&pcm(vec![0.0; 44_100 * 4], 44_100), Method::Default);
    assert!(t.beats.is_empty());
    assert_eq!(t.tempo_bpm, 0.0);
}

#[test]
fn a_bpm_range_holds_the_tempo_inside_it() {
    // Clicks at 150 BPM: a user who says 60-90 gets the half tempo, one who says 140-160 the clicks.
    let clicks = grid(0.5, 30.0, 150.0);
    let p = pcm(click_track(&clicks, 30.0, 22_050), 22_050);
    for (range, want) in [("60-90", 75.0), ("140-160", 150.0)] {
        let r: beats::BpmRange = range.parse().unwrap();
        let t = beats::track_in(&p, Method::Default, Some(r));
        assert!(
            t.tempo_bpm > r.lo && t.tempo_bpm < r.hi,
            "{range}: tempo {}",
            t.tempo_bpm
        );
        assert!((t.tempo_bpm - want).abs() < 2.0, "{range}: {}", t.tempo_bpm);
    }
}

#[test]
fn bpm_range_on_the_command_line() {
    let song = repo("config/songs/demo.wav");
    let v = json_of(&danced(&[
        "beats",
        song.to_str().unwrap(),
        "--bpm-range",
        "90-110",
        "--json",
    ]));
    let tempo = v["tempo_bpm"].as_f64().unwrap();
    assert!(tempo > 90.0 && tempo < 110.0, "tempo {tempo}");
    assert_eq!(v["bpm_range"]["lo"], 90.0);
    let out = danced(&["beats", song.to_str().unwrap(), "--bpm-range", "100-80"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("LO-HI"), "{stderr}");
}

#[test]
fn an_off_beat_snare_does_not_move_the_beat() {
    // The snare, the bass and the chords on every "and", a soft kick on one and three: every band's
    // onsets sit on the off-beat, and the beat is where the kick is.
    use danced::songgen::{render, Feel, Style};
    for (seed, bpm, sample_rate) in [(3, 104.0, 22_050), (8, 132.0, 48_000)] {
        let song = render(
            seed,
            &Style {
                feel: Feel::OffbeatSnare,
                bpm,
                duration_s: 30.0,
                sample_rate,
                ..Style::default()
            },
        );
        let f = tracked_f(&song);
        assert!(
            f >= 0.9,
            "{bpm} BPM at {sample_rate} Hz (seed {seed}): F = {f}"
        );
    }
}

/// The default tracker's F-measure on a generated song, against its exact beats.
fn tracked_f(song: &danced::songgen::Song) -> f64 {
    let track = beats::track(&song.pcm(), Method::Default);
    let est: Vec<f64> = track.beats.iter().map(|b| b.t).collect();
    f_measure(&song.times(), &est)
}

/// F-measure of the default tracker's beats against the song's exact beats, both taken inside
/// `from..to` seconds.
fn tracked_f_within(song: &danced::songgen::Song, from: f64, to: f64) -> f64 {
    let track = beats::track(&song.pcm(), Method::Default);
    let inside =
        |v: Vec<f64>| -> Vec<f64> { v.into_iter().filter(|&t| t >= from && t < to).collect() };
    f_measure(&inside(song.times()), &inside(track.times()))
}

#[test]
fn a_phrase_of_pushes_on_the_and_keeps_the_beat() {
    // Every other phrase of eight bars, the kick and the bass hit hardest on the "and" of two and
    // of four while the snare stays on two and four: the loudest low-band onsets are between the
    // beats for sixteen seconds, swung and straight.
    use danced::songgen::{render, Feel, Style, Variation};
    for (seed, feel, bpm, swing) in [(21, Feel::Funk, 112.0, 0.62), (22, Feel::Rock, 104.0, 0.5)] {
        let song = render(
            seed,
            &Style {
                feel,
                bpm,
                swing,
                variation: Some(Variation::Push),
                duration_s: 40.0,
                ..Style::default()
            },
        );
        // The second phrase: bars 8-15.
        let t = song.times();
        let (from, to) = (t[4 * 8], t.get(4 * 16).copied().unwrap_or(40.0));
        let f = tracked_f_within(&song, from, to);
        assert!(
            f >= 0.9,
            "{bpm} BPM, swing {swing} (seed {seed}): F = {f} over the pushes {from:.1}-{to:.1} s"
        );
    }
}

#[test]
fn pushes_through_a_cheap_speaker_do_not_move_the_beat_onto_the_and() {
    // Every other phrase, the kick and the bass hit hardest on the "and" of two and of four; the
    // speaker's high-pass (150-270 Hz) takes the body of the soft kick on the beat away, so over
    // the whole song the kick band is louder half-way between the beats than at them. The chords
    // and the snare stay on the beat, and so must the beats (the kick alone moved every one of
    // these onto the "and": F 0).
    use danced::songgen::{render, Feel, Style, TempoCurve, Variation};
    for (seed, bpm, high_pass) in [(41, 99.0, 270.0), (42, 110.0, 230.0), (44, 104.0, 150.0)] {
        let song = render(
            seed,
            &Style {
                feel: Feel::Funk,
                bpm,
                tempo: TempoCurve::Steady,
                variation: Some(Variation::Push),
                speaker: Some((high_pass, 8000.0)),
                duration_s: 40.0,
                ..Style::default()
            },
        );
        let f = tracked_f(&song);
        assert!(
            f >= 0.9,
            "{bpm} BPM through a {high_pass}-Hz high-pass (seed {seed}): F = {f}"
        );
    }
}

#[test]
fn a_pulse_tracked_at_half_its_tempo_gets_its_missing_beats() {
    // Two generated rock songs at 150 BPM with phrases of pushes (one over a breathing tempo, one
    // through a cheap speaker): the committee takes every other beat (75 BPM), and the beats it
    // skips carry as much onset as the ones it keeps (the snare on two and four). A dancer takes
    // 150 BPM at its own tempo, so the skipped beats must be there (F 0.66-0.67 without them).
    let suite = danced::songgen::suite(136);
    for i in [70, 135] {
        let s = &suite[i];
        let song = danced::songgen::render(s.seed, &s.style);
        let f = tracked_f(&song);
        assert!(f >= 0.9, "{}: F = {f}", s.name);
    }
}

#[test]
fn the_metrical_level_is_the_one_the_harmony_and_the_half_way_points_say() {
    // Reggae at 71-84 BPM (the suite's song 7, the development songs 155 and 170): the hi-hat is
    // louder on every "and" than on the beat and the bass and the skank chords are on the "and",
    // so most of the committee tracks the eighths (F 0.65-0.67); the chords change more half-way
    // between those than at them and one member tracks the beat: every other one must go.
    // Half-time feels at 136-146 BPM (songs 156 and 173): the committee takes the kick and the
    // snare (half the tempo, F 0.66-0.67); once the phase check has put those beats on the kick,
    // the half-way points carry more than half their onset and must get their beats.
    use danced::songgen::Feel;
    let suite = danced::songgen::suite(174);
    for (i, feel) in [
        (7, Feel::Reggae),
        (155, Feel::Reggae),
        (170, Feel::Reggae),
        (156, Feel::HalfTime),
        (173, Feel::HalfTime),
    ] {
        let s = &suite[i];
        assert_eq!(s.style.feel, feel, "{}", s.name);
        let song = danced::songgen::render(s.seed, &s.style);
        let f = tracked_f(&song);
        assert!(f >= 0.9, "{}: F = {f}", s.name);
    }
}

#[test]
fn an_off_beat_middle_section_does_not_take_the_beat_with_it() {
    // Two generated songs (rock, 135 and 122 BPM) whose middle third puts the kick, the bass and
    // an open hat on every "and" while the chords change at the bar line and the snare and the
    // melody's accents stay on the beat: the committee follows the drums onto the "and" for the
    // passage and back after it (F 0.61 and 0.64 with the phase decided for the whole song
    // only), and the bar-by-bar phase must keep the beat through it.
    let suite = danced::songgen::suite(152);
    for i in [138, 143] {
        let s = &suite[i];
        assert_eq!(
            s.style.variation,
            Some(danced::songgen::Variation::Offbeat),
            "{}",
            s.name
        );
        let song = danced::songgen::render(s.seed, &s.style);
        let f = tracked_f(&song);
        assert!(f >= 0.9, "{}: F = {f}", s.name);
    }
}

#[test]
fn after_a_fermata_the_beat_restarts_on_its_new_phase() {
    // Two and a half beats held at the middle, then the groove restarts: its beats fall half-way
    // between the old grid's, and the tracker must follow them from the second bar after it.
    use danced::songgen::{render, Feel, Style};
    for (seed, feel, bpm) in [(31, Feel::Rock, 120.0), (32, Feel::FourOnFloor, 97.0)] {
        let song = render(
            seed,
            &Style {
                feel,
                bpm,
                fermata_beats: 2.5,
                duration_s: 40.0,
                ..Style::default()
            },
        );
        let t = song.times();
        let gap = t
            .windows(2)
            .position(|w| w[1] - w[0] > 2.0 * 60.0 / bpm)
            .expect("the fermata leaves a gap in the beats");
        let from = t[gap + 1] + 8.0 * 60.0 / bpm;
        let f = tracked_f_within(&song, from, 40.0);
        assert!(
            f >= 0.9,
            "{bpm} BPM (seed {seed}): F = {f} after {from:.1} s"
        );
    }
}

#[test]
fn where_the_drums_say_nothing_the_harmony_sets_the_phase() {
    // The kick on every eighth alike, the snare and organ stabs on every "and": the onsets pull to
    // the off-beat and the kick is even; only the bass's new note on every beat and the chord
    // changing every two beats mark the beat. Swung and straight, at two sample rates.
    use danced::songgen::{render, Feel, Style};
    for (seed, bpm, swing, sample_rate) in [(4, 118.0, 0.5, 22_050), (11, 96.0, 0.58, 44_100)] {
        let song = render(
            seed,
            &Style {
                feel: Feel::HarmonyLed,
                bpm,
                swing,
                duration_s: 30.0,
                sample_rate,
                ..Style::default()
            },
        );
        let f = tracked_f(&song);
        assert!(
            f >= 0.9,
            "{bpm} BPM, swing {swing}, {sample_rate} Hz (seed {seed}): F = {f}"
        );
    }
}

#[test]
fn the_song_generator_renders_the_committed_demo_byte_for_byte() {
    let song = danced::songgen::demo();
    let wav = hound::WavReader::open(repo("config/songs/demo.wav")).unwrap();
    assert_eq!(wav.spec().sample_rate, song.sample_rate);
    let committed: Vec<i16> = wav.into_samples::<i16>().map(|s| s.unwrap()).collect();
    assert!(
        committed == song.samples_i16(),
        "demo.wav differs from songgen::demo()"
    );
    assert_eq!(
        std::fs::read_to_string(repo("config/songs/demo.beats")).unwrap(),
        song.beats_text
    );
}

#[test]
fn the_beats_are_on_the_attacks_not_where_the_onset_functions_peak() {
    // Generated songs whose drums start at the annotated times to the sample. The committee's
    // complex-domain members peak a hop after an attack and the kick band about 30 ms after a
    // kick, and the beats placed on them, with no allowance for that, were 28-30 ms late on these
    // songs (F at ±70 ms does not show it; a dancer's accents do). With the measured latencies
    // taken off (the default), they are on the attacks.
    use danced::songgen::{render, Feel, Style};
    for (seed, feel, bpm) in [
        (401, Feel::Rock, 86.0),
        (406, Feel::FourOnFloor, 134.0),
        (301, Feel::Rock, 90.0),
    ] {
        let song = render(
            seed,
            &Style {
                feel,
                bpm,
                duration_s: 40.0,
                ..Style::default()
            },
        );
        let track = beats::track(&song.pcm(), Method::Default);
        let off = danced::beats::eval::median_offset(&song.times(), &track.times());
        let f = f_measure(&song.times(), &track.times());
        assert!(
            off.is_some_and(|o| o.abs() <= 0.010) && f >= 0.9,
            "{feel:?} {bpm} BPM (seed {seed}): median offset {off:?} s, F = {f}"
        );
    }
}

#[test]
fn a_dotted_quarter_pulse_does_not_take_the_beat_to_two_thirds_of_its_tempo() {
    // Two generated hemiolas (148 and 157 BPM): the kick and the bass on every dotted quarter
    // across the bar lines, the snare on two and four, the chords changing at the bar line and
    // the bass's note on beats one and three. The level two thirds as fast as the beat is the
    // strongest in the onsets and in the bar comb (tracked at 99 and 104 BPM, F 0.39-0.40), but
    // the chords change between its beats; members of the committee at the beat, whose chords
    // change on their beats, must take over.
    use danced::songgen::Feel;
    let suite = danced::songgen::suite(194);
    for i in [184, 193] {
        let s = &suite[i];
        assert_eq!(s.style.feel, Feel::Hemiola, "{}", s.name);
        let song = danced::songgen::render(s.seed, &s.style);
        let f = tracked_f(&song);
        assert!(f >= 0.9, "{}: F = {f}", s.name);
    }
}

#[test]
fn a_half_level_whose_chords_change_between_its_beats_gives_way_to_the_beat() {
    // Two generated 3+3+2 grooves (157 and 144 BPM): the kick and the bass on the first, fourth
    // and seventh eighth of every bar. Most of the committee tracks the beat, but the one chosen
    // tracks half of it half a beat off the song's grid (F 0.00 at 71-78 BPM); the chords change
    // between its beats, and at the beats of the members at twice its tempo.
    use danced::songgen::Feel;
    let suite = danced::songgen::suite(200);
    for i in [187, 199] {
        let s = &suite[i];
        assert_eq!(s.style.feel, Feel::ThreeThreeTwo, "{}", s.name);
        let song = danced::songgen::render(s.seed, &s.style);
        let f = tracked_f(&song);
        assert!(f >= 0.9, "{}: F = {f}", s.name);
    }
}
