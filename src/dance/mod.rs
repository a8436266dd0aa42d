//! One dance, from a song to the robot's trajectory: the pipeline every command shares.
//!
//! A [`DanceSpec`] says which dance: the song (or a beats file), how its beats are found, the
//! motion library, the search and its seed, the robot and its legs policy, the synthesizer's
//! options. It is built in two stages, as ripgrep builds its settings: a [`RawDanceSpec`] of
//! optional values (from command-line flags, a routine file or a socket request) is validated by
//! [`RawDanceSpec::validate`], the one place where the defaults live — so the dance `danced plan`
//! previews and `danced export` writes is the dance the main job and `danced serve` perform.
//!
//! [`prepare`] runs the pipeline: decode the song, find its beats (or read them), analyse the
//! library into a motion graph, plan the choreography, retarget it onto the robot. Each stage's
//! result is cached on disk by the content of its inputs ([`crate::cache`]), so a second start of
//! the same dance reads three small entries and skips the rest.

use crate::audio::{DecodeError, Pcm};
use crate::beats::{Beat, BeatTrack, BpmRange, Method};
use crate::cache::{Cache, CacheError, Key, KeyBuilder};
use crate::legs::contacts::{FigureLegs, PhaseKind};
use crate::mocap::{AnalyzeOptions, MocapError, MotionGraph};
use crate::retarget::{RetargetOptions, Trajectory};
use crate::robot::{LegsMode, Robot, RobotError};
use crate::synth::{Algorithm, Choreography, PlanMetrics, Segment, SynthError, SynthOptions};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// The search used when none is named.
pub const DEFAULT_ALGORITHM: Algorithm = Algorithm::Genetic;
/// The seed used when none is given.
pub const DEFAULT_SEED: u64 = 0;
/// The motion library used when none is named, relative to the working directory (the shipped
/// library of a checkout; an installed service names its own).
pub const DEFAULT_LIBRARY: &str = "config/library";

/// What went wrong specifying or preparing a dance. Every variant names the file or the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DanceError {
    /// A field of the spec is missing or out of range (`field` as a routine file spells it:
    /// `bpm_range`; the command line spells it `--bpm-range`).
    #[error("`{field}`: {message}")]
    Spec {
        field: &'static str,
        message: String,
    },
    #[error("song {path}: {source}")]
    SongRead {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("song {path}: {source}")]
    Song { path: PathBuf, source: DecodeError },
    #[error("beats {path}: {message}")]
    Beats { path: PathBuf, message: String },
    #[error("robot {path}: {source}")]
    Robot {
        path: PathBuf,
        source: Box<RobotError>,
    },
    #[error("library {path}: {source}")]
    Library { path: PathBuf, source: MocapError },
    #[error("synthesizer options {path}: {message}")]
    Synth { path: PathBuf, message: String },
    #[error("planning the dance: {0}")]
    Plan(#[from] SynthError),
    #[error("cache key: {0}")]
    Cache(#[from] CacheError),
    #[error("{0}")]
    Gate(#[from] crate::legs::gate::GateError),
    /// The preparation was called off ([`Progress::cancelled`]).
    #[error("the preparation was cancelled")]
    Cancelled,
}

impl DanceError {
    /// The field of the spec this error is about, if it is one.
    pub fn field(&self) -> Option<&'static str> {
        match self {
            DanceError::Spec { field, .. } => Some(field),
            _ => None,
        }
    }
}

fn spec_err(field: &'static str, message: impl Into<String>) -> DanceError {
    DanceError::Spec {
        field,
        message: message.into(),
    }
}

/// A dance as given, every field optional (the first stage). Field names are a routine file's keys.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDanceSpec {
    /// The song file (WAV, FLAC, OGG/Vorbis, MP3).
    pub song: Option<PathBuf>,
    /// Beat times to use instead of tracking them: a `*.beats` file, or the JSON that
    /// `danced beats --json` prints.
    pub beats: Option<PathBuf>,
    /// The beat tracker (`default` or `paper`).
    pub beat_method: Option<String>,
    /// The tempo range the tracker keeps to, `LO-HI` in BPM.
    pub bpm_range: Option<String>,
    /// The robot description.
    pub robot: Option<PathBuf>,
    /// The motion library folder.
    pub library: Option<PathBuf>,
    /// Frame rate of the library's clips, overriding their files.
    pub fps: Option<f64>,
    /// `greedy`, `probabilistic` or `genetic`.
    pub algorithm: Option<String>,
    pub seed: Option<u64>,
    /// The legs policy, overriding the robot file's (`stance`, `mocap`, ...).
    pub legs: Option<String>,
    /// A TOML file of synthesizer options (see `config/synth.toml`).
    pub synth: Option<PathBuf>,
    /// The legs' physics gate: each figure's leg mode on the robot (default: the library's
    /// `gate-ROBOT.toml`, if there; see [`crate::legs::gate`]).
    pub gate: Option<PathBuf>,
}

/// Where the beats come from.
#[derive(Clone, Debug, PartialEq)]
pub enum BeatSource {
    /// Tracked from the song by `method`, its tempo within `range` when one is given.
    Track {
        method: Method,
        range: Option<BpmRange>,
    },
    /// Read from a file (`*.beats` or `danced beats --json`).
    File(PathBuf),
}

/// A validated dance (the second stage): what [`prepare`] makes.
#[derive(Clone, Debug, PartialEq)]
pub struct DanceSpec {
    /// The song; `None` only when the beats come from a file (a plan or an export without audio).
    pub song: Option<PathBuf>,
    pub beats: BeatSource,
    /// The robot the dance is retargeted onto; `None` for a plan alone.
    pub robot: Option<PathBuf>,
    pub library: PathBuf,
    pub fps: Option<f64>,
    pub algorithm: Algorithm,
    pub seed: u64,
    pub legs: Option<LegsMode>,
    pub synth: SynthOptions,
    /// The gate file named for the legs (else the library's default one, if there).
    pub gate: Option<PathBuf>,
}

impl RawDanceSpec {
    /// Fills in the defaults and checks every field.
    pub fn validate(self) -> Result<DanceSpec, DanceError> {
        let method = match self.beat_method.as_deref() {
            None => Method::default(),
            Some("default") => Method::Default,
            Some("paper") => Method::Paper,
            Some(m) => {
                return Err(spec_err(
                    "beat_method",
                    format!("`{m}`: expected default or paper"),
                ))
            }
        };
        let range = self
            .bpm_range
            .as_deref()
            .map(str::parse::<BpmRange>)
            .transpose()
            .map_err(|e| spec_err("bpm_range", e.to_string()))?;
        let beats = match self.beats {
            Some(p) => {
                if range.is_some() {
                    return Err(spec_err(
                        "bpm_range",
                        "a tempo range is for tracking the beats; the beats come from a file",
                    ));
                }
                if !p.is_file() {
                    return Err(spec_err("beats", format!("{}: no such file", p.display())));
                }
                BeatSource::File(p)
            }
            None => BeatSource::Track { method, range },
        };
        match (&self.song, &beats) {
            (Some(s), _) if !s.is_file() => {
                return Err(spec_err("song", format!("{}: no such file", s.display())))
            }
            (None, BeatSource::Track { .. }) => {
                return Err(spec_err(
                    "song",
                    "expected a song file (or a beats file to plan from)",
                ))
            }
            _ => {}
        }
        if let Some(r) = &self.robot {
            if !r.is_file() {
                return Err(spec_err("robot", format!("{}: no such file", r.display())));
            }
        }
        let library = self
            .library
            .unwrap_or_else(|| PathBuf::from(DEFAULT_LIBRARY));
        if !library.is_dir() {
            return Err(spec_err(
                "library",
                format!("{}: not a folder of BVH clips", library.display()),
            ));
        }
        if let Some(f) = self.fps {
            if !(f.is_finite() && f > 0.0 && f <= 1000.0) {
                return Err(spec_err(
                    "fps",
                    format!("{f}: expected a frame rate in (0, 1000]"),
                ));
            }
        }
        let algorithm = match self.algorithm.as_deref() {
            None => DEFAULT_ALGORITHM,
            Some(a) => a.parse().map_err(|e: String| spec_err("algorithm", e))?,
        };
        let legs = self.legs.as_deref().map(parse_legs).transpose()?;
        if let Some(g) = &self.gate {
            if !g.is_file() {
                return Err(spec_err("gate", format!("{}: no such file", g.display())));
            }
            crate::legs::gate::Gate::load(g).map_err(|e| spec_err("gate", e.to_string()))?;
        }
        let synth = match &self.synth {
            None => SynthOptions::default(),
            Some(p) => load_synth(p)?,
        };
        Ok(DanceSpec {
            song: self.song,
            beats,
            robot: self.robot,
            library,
            fps: self.fps,
            algorithm,
            seed: self.seed.unwrap_or(DEFAULT_SEED),
            legs,
            synth,
            gate: self.gate,
        })
    }
}

/// A legs mode by its name in robot files.
fn parse_legs(s: &str) -> Result<LegsMode, DanceError> {
    serde_json::from_value(serde_json::Value::String(s.to_string())).map_err(|_| {
        spec_err(
            "legs",
            format!("`{s}`: expected a legs mode: stance, mocap or dance"),
        )
    })
}

/// Synthesizer options from a TOML file (any subset of `config/synth.toml`).
pub fn load_synth(path: &Path) -> Result<SynthOptions, DanceError> {
    let text = std::fs::read_to_string(path).map_err(|e| DanceError::Synth {
        path: path.into(),
        message: e.to_string(),
    })?;
    Ok(SynthOptions::from_toml_str(
        &text,
        &path.display().to_string(),
    )?)
}

impl DanceSpec {
    /// The gate file the legs use: the one named, else the library's `gate-ROBOT.toml` when it
    /// exists (none without a robot).
    pub fn gate_file(&self) -> Option<PathBuf> {
        let robot = self.robot.as_ref()?;
        self.gate.clone().or_else(|| {
            Some(crate::legs::gate::default_path(&self.library, robot)).filter(|p| p.is_file())
        })
    }

    /// A name for the dance in reports: the song's path, else the beats file's.
    pub fn title(&self) -> String {
        match (&self.song, &self.beats) {
            (Some(s), _) => s.display().to_string(),
            (None, BeatSource::File(b)) => b.display().to_string(),
            (None, _) => String::new(),
        }
    }
}

/// A prepared dance: everything the commands report and the scheduler streams.
#[derive(Clone, Debug)]
pub struct Dance {
    pub beats: BeatTrack,
    pub plan: Choreography,
    pub metrics: PlanMetrics,
    /// The plan's score ([`crate::synth::score`]).
    pub score: f64,
    /// Seconds the search took when the plan was made (also on a cache hit).
    pub plan_s: f64,
    /// The robot, when the spec names one.
    pub robot: Option<Robot>,
    /// The robot's trajectory at its tick rate (shared, never copied, by whoever streams it).
    pub trajectory: Option<Arc<Trajectory>>,
    /// The decoded song, when it had to be decoded.
    pub pcm: Option<Pcm>,
    /// The motion graph, when the library had to be analysed.
    pub graph: Option<MotionGraph>,
    /// The legs (contacts, leg phases) of each figure the plan uses, by figure index, in figure
    /// time: the analysis', also on a cache hit.
    pub figure_legs: BTreeMap<usize, FigureLegs>,
    /// Every stage came from the cache.
    pub from_cache: bool,
}

/// Hooks for a progress display; every method has a default that does nothing.
pub trait Progress: Sync {
    /// A stage begins (`"finding the beats"`).
    fn stage(&self, _what: &str) {}
    /// The genetic search finished generation `done` of `total`.
    fn generation(&self, _done: usize, _total: usize) {}
    /// Whether to stop: checked before each stage, which then ends the preparation with
    /// [`DanceError::Cancelled`].
    fn cancelled(&self) -> bool {
        false
    }
}

/// Reports a stage to `progress`, unless the preparation was cancelled.
fn stage(progress: &dyn Progress, what: &str) -> Result<(), DanceError> {
    if progress.cancelled() {
        return Err(DanceError::Cancelled);
    }
    progress.stage(what);
    Ok(())
}

/// Checks, without decoding it, that a song file can be read and holds a format the decoder reads
/// (its header only: quick, for checking a request before its preparation starts).
pub fn check_song(path: &Path) -> Result<(), DanceError> {
    use symphonia::core::{
        formats::FormatOptions, io::MediaSourceStream, meta::MetadataOptions, probe::Hint,
    };
    let label = path.display().to_string();
    let song_err = |source| DanceError::Song {
        path: path.into(),
        source,
    };
    let file = std::fs::File::open(path).map_err(|source| DanceError::SongRead {
        path: path.into(),
        source,
    })?;
    match file.metadata() {
        Ok(m) if m.len() == 0 => return Err(song_err(DecodeError::EmptyFile { file: label })),
        Ok(_) => {}
        Err(source) => {
            return Err(DanceError::SongRead {
                path: path.into(),
                source,
            })
        }
    }
    let mut hint = Hint::new();
    if let Some(ext) = path.extension().and_then(|e| e.to_str()) {
        hint.with_extension(ext);
    }
    let mss = MediaSourceStream::new(Box::new(file), Default::default());
    // The decoder has been seen to panic on damaged headers: that is a file it cannot read.
    let probed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        symphonia::default::get_probe()
            .format(
                &hint,
                mss,
                &FormatOptions::default(),
                &MetadataOptions::default(),
            )
            .is_ok()
    }))
    .unwrap_or(false);
    if probed {
        Ok(())
    } else {
        Err(song_err(DecodeError::UnknownFormat { file: label }))
    }
}

/// No progress display.
impl Progress for () {}

/// [`prepare_with`] without a progress display.
pub fn prepare(spec: &DanceSpec, cache: Option<&Cache>) -> Result<Dance, DanceError> {
    prepare_with(spec, cache, &())
}

/// The keys of the cached stages.
struct Keys {
    beats: Key,
    plan: Key,
    trajectory: Option<Key>,
}

/// What the cache keeps of a plan: the plan, its measures and the legs of its figures (as the
/// analysis found them), so that a dance from the cache reports them without analysing the library.
#[derive(Serialize, Deserialize)]
struct PlanEntry {
    plan: Choreography,
    metrics: PlanMetrics,
    score: f64,
    plan_s: f64,
    #[serde(default)]
    figure_legs: BTreeMap<usize, FigureLegs>,
}

/// The analysis' records of the legs of the figures a plan uses.
fn legs_of(plan: &Choreography, graph: &MotionGraph) -> BTreeMap<usize, FigureLegs> {
    plan.segments
        .iter()
        .filter_map(|s| Some((s.figure, graph.figures.get(s.figure)?.legs.clone())))
        .collect()
}

fn keys(spec: &DanceSpec, song: Option<&[u8]>, robot: Option<&Robot>) -> Result<Keys, DanceError> {
    let mut beats = KeyBuilder::new("beats").bytes("song", song.unwrap_or_default());
    beats = match &spec.beats {
        BeatSource::Track { method, range } => beats
            .str("method", method.name())
            .str("range", &range.map(|r| r.to_string()).unwrap_or_default()),
        BeatSource::File(p) => beats
            .file("beats file", p)
            .map_err(|e| beats_err(p, e.to_string()))?,
    };
    let beats = beats.finish();
    // The synthesizer's options by a stable serialization of their values.
    let synth = serde_json::to_string(&spec.synth).unwrap_or_default();
    let plan = KeyBuilder::new("plan")
        .key("beats", &beats)
        .dir("library", &spec.library)
        .map_err(|e| DanceError::Library {
            path: spec.library.clone(),
            source: MocapError::NoClips {
                what: e.to_string(),
            },
        })?
        .f64("fps", spec.fps.unwrap_or(0.0))
        .str("algorithm", spec.algorithm.name())
        .u64("seed", spec.seed)
        .str("synth", &synth)
        .str("analysis", crate::mocap::ANALYSIS_VERSION);
    // The moves a plan puts on the beats are the accents of the robot's joints (`library_graph`).
    let plan = match &spec.robot {
        Some(path) => plan.file("robot", path)?,
        None => plan,
    }
    .str("legs", spec.legs.map(LegsMode::name).unwrap_or(""))
    .finish();
    let trajectory = match (&spec.robot, robot) {
        (Some(path), Some(r)) => Some(
            KeyBuilder::new("trajectory")
                .key("plan", &plan)
                .file("robot", path)?
                .f64("tick_hz", r.tick_hz)
                .str("legs", spec.legs.map(LegsMode::name).unwrap_or(""))
                .str("legs_plan", crate::legs::VERSION)
                .str(
                    "gate",
                    &spec
                        .gate_file()
                        .map_or("none".into(), |p| p.display().to_string()),
                )
                .bytes(
                    "gate file",
                    &spec
                        .gate_file()
                        .and_then(|p| std::fs::read(p).ok())
                        .unwrap_or_default(),
                )
                .finish(),
        ),
        _ => None,
    };
    Ok(Keys {
        beats,
        plan,
        trajectory,
    })
}

fn beats_err(path: &Path, message: String) -> DanceError {
    DanceError::Beats {
        path: path.into(),
        message,
    }
}

fn store(what: &str, r: Result<PathBuf, CacheError>) {
    if let Err(e) = r {
        tracing::warn!("could not cache the {what}: {e}");
    }
}

/// Prepares the dance of `spec`: each stage from `cache` when it holds it, else made now (and
/// stored). Reports stages to `progress`.
pub fn prepare_with(
    spec: &DanceSpec,
    cache: Option<&Cache>,
    progress: &dyn Progress,
) -> Result<Dance, DanceError> {
    let robot = spec
        .robot
        .as_ref()
        .map(|p| {
            crate::robot::load(p).map_err(|source| DanceError::Robot {
                path: p.clone(),
                source: Box::new(source),
            })
        })
        .transpose()?;
    let song = match &spec.song {
        Some(p) => {
            stage(progress, &format!("reading {}", p.display()))?;
            Some(std::fs::read(p).map_err(|source| DanceError::SongRead {
                path: p.clone(),
                source,
            })?)
        }
        None => None,
    };
    let keys = keys(spec, song.as_deref(), robot.as_ref())?;
    if let Some(d) = cache.and_then(|c| from_cache(c, &keys, robot.as_ref())) {
        tracing::debug!("dance {} from the cache", keys.plan);
        return Ok(d);
    }

    let pcm = match (&spec.song, song) {
        (Some(p), Some(bytes)) => {
            stage(progress, &format!("decoding {}", p.display()))?;
            let ext = p.extension().and_then(|e| e.to_str());
            let label = p.display().to_string();
            Some(
                crate::audio::decode_bytes(bytes, ext, &label).map_err(|source| {
                    DanceError::Song {
                        path: p.clone(),
                        source,
                    }
                })?,
            )
        }
        _ => None,
    };
    let track = match cache.and_then(|c| c.get_json::<BeatTrack>("beats", &keys.beats)) {
        Some(t) => t,
        None => {
            stage(progress, "finding the beats")?;
            let t = song_beats(spec, pcm.as_ref())?;
            if let Some(c) = cache {
                store("beats", c.put_json("beats", &keys.beats, &t));
            }
            t
        }
    };
    tracing::info!(
        "{} beats, {:.1} BPM, {:.1} s",
        track.beats.len(),
        track.tempo_bpm,
        track.duration_s
    );

    stage(
        progress,
        &format!("analysing the library {}", spec.library.display()),
    )?;
    let graph = library_graph(&spec.library, spec.fps, robot.as_ref(), spec.legs)?;
    let entry = match cache.and_then(|c| c.get_json::<PlanEntry>("plan", &keys.plan)) {
        Some(e)
            if e.plan
                .segments
                .iter()
                .all(|s| s.figure < graph.figures.len()) =>
        {
            e
        }
        _ => {
            stage(
                progress,
                &format!("planning the dance ({})", spec.algorithm),
            )?;
            let t = Instant::now();
            let generation = |done, total| progress.generation(done, total);
            let plan = match &robot {
                Some(r) => {
                    let judge = |p: &Choreography| {
                        performed_bas(r, spec.legs, &graph, &track, p, &spec.synth)
                    };
                    let (plan, judged) = crate::synth::plan_judged(
                        &track,
                        &graph,
                        &spec.synth,
                        spec.algorithm,
                        spec.seed,
                        &generation,
                        &judge,
                    )?;
                    if let Some(b) = judged {
                        tracing::info!("kept the plan of performed BAS {b:.3}");
                    }
                    plan
                }
                None => crate::synth::plan_with_progress(
                    &track,
                    &graph,
                    &spec.synth,
                    spec.algorithm,
                    spec.seed,
                    &generation,
                )?,
            };
            let plan_s = t.elapsed().as_secs_f64();
            let metrics = crate::synth::metrics_with(&track, &graph, &plan, &spec.synth);
            let score = crate::synth::score(&metrics, &spec.synth);
            tracing::info!("planned {} figures in {plan_s:.2} s", plan.segments.len());
            let e = PlanEntry {
                figure_legs: legs_of(&plan, &graph),
                plan,
                metrics,
                score,
                plan_s,
            };
            if let Some(c) = cache {
                store("plan", c.put_json("plan", &keys.plan, &e));
            }
            e
        }
    };

    let trajectory = match &robot {
        Some(r) => {
            stage(progress, &format!("retargeting onto {}", r.name))?;
            let t = Instant::now();
            let gate = spec
                .gate_file()
                .map(|p| crate::legs::gate::Gate::load(&p))
                .transpose()?;
            let traj = retarget(spec, r, &graph, &entry.plan, &track, gate.as_ref());
            tracing::info!(
                "retargeted {} frames in {:.2} s",
                traj.len(),
                t.elapsed().as_secs_f64()
            );
            if let (Some(c), Some(k)) = (cache, &keys.trajectory) {
                store("trajectory", c.put("trajectory", k, &traj.to_bytes()));
            }
            Some(Arc::new(traj))
        }
        None => None,
    };
    Ok(Dance {
        figure_legs: legs_of(&entry.plan, &graph),
        beats: track,
        plan: entry.plan,
        metrics: entry.metrics,
        score: entry.score,
        plan_s: entry.plan_s,
        robot,
        trajectory,
        pcm,
        graph: Some(graph),
        from_cache: false,
    })
}

/// How well the plan's arm and head accents, retargeted onto `robot` at its tick rate
/// (`retarget::watched_trajectory`), align with the song's beats: `synth::performed_bas` on the
/// beat (30 ms smoothing, σ = `bas_sigma_s`).
fn performed_bas(
    robot: &Robot,
    legs: Option<LegsMode>,
    graph: &MotionGraph,
    track: &BeatTrack,
    plan: &Choreography,
    opts: &SynthOptions,
) -> f64 {
    let (angles, joints) =
        crate::retarget::watched_trajectory(robot, graph, plan, legs, robot.tick_hz);
    crate::synth::performed_bas(
        &angles,
        joints,
        robot.tick_hz,
        &track.times(),
        PERFORMED_SMOOTH_S,
        f64::from(crate::retarget::WATCHED_MIN_RISE_RAD_S),
        opts.bas_sigma_s,
    )
    .on_beat
}

/// The smoothing of the joint speed whose minima are the performed accents, seconds (the
/// simulator's `sim.performance.SMOOTH_S`).
const PERFORMED_SMOOTH_S: f64 = 0.03;

/// The whole dance from the cache, when it holds every stage.
fn from_cache(cache: &Cache, keys: &Keys, robot: Option<&Robot>) -> Option<Dance> {
    let beats: BeatTrack = cache.get_json("beats", &keys.beats)?;
    let entry: PlanEntry = cache.get_json("plan", &keys.plan)?;
    let trajectory = match (robot, &keys.trajectory) {
        (Some(r), Some(k)) => {
            let t = Trajectory::from_bytes(&cache.get("trajectory", k)?)?;
            if t.joints() != r.joints.len() {
                return None;
            }
            Some(Arc::new(t))
        }
        _ => None,
    };
    Some(Dance {
        beats,
        plan: entry.plan,
        metrics: entry.metrics,
        score: entry.score,
        plan_s: entry.plan_s,
        robot: robot.cloned(),
        trajectory,
        pcm: None,
        graph: None,
        figure_legs: entry.figure_legs,
        from_cache: true,
    })
}

/// The plan retargeted onto the robot at its tick rate, the stance bouncing on the song's beats,
/// each figure's legs in the mode `gate` gives it (dance without one).
pub fn retarget(
    spec: &DanceSpec,
    robot: &Robot,
    graph: &MotionGraph,
    plan: &Choreography,
    track: &BeatTrack,
    gate: Option<&crate::legs::gate::Gate>,
) -> Trajectory {
    if let Some(g) = gate {
        let stem = spec
            .robot
            .as_ref()
            .and_then(|p| p.file_stem())
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        if g.robot != stem && g.robot != robot.name {
            tracing::warn!(
                "gate {} was built for the robot `{}`, not {stem}",
                g.path.display(),
                g.robot
            );
        }
    }
    let opts = RetargetOptions {
        beats: track.times(),
        half_way_onset: track.half_way_onset,
        legs: spec.legs,
        leg_modes: crate::legs::gate::segment_modes(gate, graph, plan),
        gate: gate.map_or("none".into(), |g| g.path.display().to_string()),
        ..RetargetOptions::default()
    };
    crate::retarget::trajectory_with(robot, graph, plan, &opts, robot.tick_hz)
}

/// The body parts a robot's dance moves are found on: the parts its joints follow, with the legs
/// when `legs` (else the robot file's policy) has them follow the capture (`Robot::move_parts`);
/// no robot: every part the analysis watches by default.
pub fn move_parts(robot: Option<&Robot>, legs: Option<LegsMode>) -> Vec<crate::mocap::BodyPart> {
    match robot {
        None => Vec::new(),
        Some(r) => match legs {
            Some(mode) if mode != r.mapping.legs.mode => {
                let mut r = r.clone();
                r.mapping.legs.mode = mode;
                r.move_parts()
            }
            _ => r.move_parts(),
        },
    }
}

/// The motion graph of a library folder, its dance moves found on what `robot` performs: the
/// accents of the angles of its joints that follow the dancer (`retarget::watched_angles`, with
/// the legs per `legs`, else the robot file's policy), credited to the parts of [`move_parts`]; no
/// robot: the accents of every part the analysis watches by default.
pub fn library_graph(
    library: &Path,
    fps: Option<f64>,
    robot: Option<&Robot>,
    legs: Option<LegsMode>,
) -> Result<MotionGraph, DanceError> {
    let t = Instant::now();
    let opts = AnalyzeOptions {
        fps,
        move_parts: move_parts(robot, legs),
        ..AnalyzeOptions::default()
    };
    let angles = robot.map(|r| crate::retarget::watched_angles(r, legs));
    let watch = angles.as_ref().map(|f| crate::mocap::moves::Watch {
        coords: f,
        min_rise: crate::retarget::WATCHED_MIN_RISE_RAD_S,
    });
    let g = crate::mocap::load_library_watching(&[library.to_path_buf()], &opts, watch.as_ref())
        .map_err(|source| DanceError::Library {
            path: library.into(),
            source,
        })?;
    tracing::info!(
        "library: {} clips, {} figures, analysed in {:.2} s",
        g.clips.len(),
        g.figures.len(),
        t.elapsed().as_secs_f64()
    );
    Ok(g)
}

/// The song's beats: tracked from `pcm`, or read from the spec's beats file. Their
/// [`BeatTrack::half_way_onset`] is measured on `pcm` when the tracker did not (the paper's method,
/// a beat file: the file's beats may be hand-fixed, so its own value counts only without the song).
pub fn song_beats(spec: &DanceSpec, pcm: Option<&Pcm>) -> Result<BeatTrack, DanceError> {
    let mut track = match (&spec.beats, pcm) {
        (BeatSource::Track { method, range }, Some(pcm)) => {
            crate::beats::track_in(pcm, *method, *range)
        }
        (BeatSource::Track { .. }, None) => {
            return Err(spec_err("song", "expected a song to track"))
        }
        (BeatSource::File(p), pcm) => {
            let text = std::fs::read_to_string(p).map_err(|e| beats_err(p, e.to_string()))?;
            let mut t = read_beats(&text, pcm.map(Pcm::duration_s)).map_err(|m| beats_err(p, m))?;
            if pcm.is_some() {
                t.half_way_onset = None;
            }
            t
        }
    };
    if let (None, Some(pcm)) = (track.half_way_onset, pcm) {
        track.half_way_onset = crate::beats::half_way_onset(pcm, &track.times());
    }
    Ok(track)
}

/// The JSON that `danced beats --json` prints (the fields a dance needs).
#[derive(Deserialize)]
struct BeatsJson {
    beats: Vec<Beat>,
    #[serde(default)]
    duration_s: Option<f64>,
    #[serde(default)]
    half_way_onset: Option<f64>,
}

/// Beats from the text of a `*.beats` file (strength 1) or of `danced beats --json` (with its
/// `half_way_onset` when it has one). The track lasts `song_s` when the song is known, else the
/// JSON's `duration_s`, else one beat period past the last beat.
pub fn read_beats(text: &str, song_s: Option<f64>) -> Result<BeatTrack, String> {
    let (beats, file_s, half_way_onset) = if text.trim_start().starts_with('{') {
        let j: BeatsJson = serde_json::from_str(text)
            .map_err(|e| format!("not the JSON of `danced beats --json`: {e}"))?;
        for (i, w) in j.beats.windows(2).enumerate() {
            if w[1].t.partial_cmp(&w[0].t) != Some(std::cmp::Ordering::Greater) {
                return Err(format!(
                    "beat {}: time {} is not after the previous beat {}",
                    i + 1,
                    w[1].t,
                    w[0].t
                ));
            }
        }
        if let Some((i, b)) =
            j.beats.iter().enumerate().find(|(_, b)| {
                !(b.t.is_finite() && b.t >= 0.0 && (0.0..=1.0).contains(&b.strength))
            })
        {
            return Err(format!(
                "beat {i}: expected a time >= 0 s and a strength in [0, 1], found t = {}, strength = {}",
                b.t, b.strength
            ));
        }
        if let Some(r) = j.half_way_onset.filter(|r| !(r.is_finite() && *r >= 0.0)) {
            return Err(format!("expected a half_way_onset >= 0, found {r}"));
        }
        (
            j.beats,
            j.duration_s.filter(|d| d.is_finite() && *d > 0.0),
            j.half_way_onset,
        )
    } else {
        let times = crate::beats::load_beats_file(text).map_err(|e| e.to_string())?;
        let beats = times
            .into_iter()
            .map(|t| Beat { t, strength: 1.0 })
            .collect();
        (beats, None, None)
    };
    let tempo_bpm = crate::beats::tempo_of(&beats);
    let duration_s = match (song_s, file_s) {
        (Some(s), _) | (None, Some(s)) => s,
        (None, None) => {
            let last = beats.last().map_or(0.0, |b| b.t);
            last + if tempo_bpm > 0.0 {
                60.0 / tempo_bpm
            } else {
                1.0
            }
        }
    };
    Ok(BeatTrack {
        duration_s,
        tempo_bpm,
        half_way_onset,
        beats,
    })
}

/// How the robot fares with the plan: how often its joint and speed limits bite.
#[derive(Clone, Debug, Serialize)]
pub struct RobotReport {
    pub robot: String,
    pub tick_hz: f64,
    pub frames: usize,
    /// Per joint: share of frames clamped into the joint's limits, and share changed by its speed
    /// limit.
    pub joints: Vec<JointReport>,
    /// What the legs did (mode, steps, weight shifts).
    pub legs: crate::retarget::LegsReport,
}

/// One joint of a [`RobotReport`].
#[derive(Clone, Debug, Serialize)]
pub struct JointReport {
    pub name: String,
    pub clamped_share: f64,
    pub speed_limited_share: f64,
}

impl RobotReport {
    /// The limits' statistics of a trajectory.
    pub fn of(traj: &Trajectory) -> RobotReport {
        let s = &traj.stats;
        RobotReport {
            robot: traj.robot.clone(),
            tick_hz: traj.tick_hz,
            frames: s.frames,
            joints: (0..s.joints.len())
                .map(|j| JointReport {
                    name: s.joints[j].clone(),
                    clamped_share: s.clamped_share(j),
                    speed_limited_share: s.speed_limited_share(j),
                })
                .collect(),
            legs: s.legs.clone(),
        }
    }
}

/// One segment of a [`PlanReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SegmentReport {
    pub figure: usize,
    pub start_s: f64,
    pub end_s: f64,
    pub speed: f64,
    /// What the figure's legs do in the capture, in song time (its figure times through the
    /// segment's time warp), end to end over the segment.
    pub leg_phases: Vec<PhaseReport>,
    /// What the legs do in it, with a robot: `dance`, `slowed`, `shrunk` or `stance` (the gate's
    /// verdict on its figure) in the dance legs mode, else the robot's legs mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leg_mode: Option<String>,
}

/// One leg phase of a [`SegmentReport`], in song time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PhaseReport {
    pub phase: PhaseKind,
    pub start_s: f64,
    pub end_s: f64,
}

/// Song time at figure time `local_s` of a segment: its time warp inverted (clamped to the
/// segment).
fn song_at(seg: &Segment, local_s: f64) -> f64 {
    let w = &seg.warp;
    match (w.first(), w.last()) {
        (Some(a), _) if local_s <= a.local_s => a.song_s,
        (_, Some(b)) if local_s >= b.local_s => b.song_s,
        (Some(_), Some(_)) => {
            let k = w
                .partition_point(|p| p.local_s <= local_s)
                .clamp(1, w.len() - 1);
            let (a, b) = (w[k - 1], w[k]);
            if b.local_s > a.local_s {
                a.song_s + (local_s - a.local_s) / (b.local_s - a.local_s) * (b.song_s - a.song_s)
            } else {
                a.song_s
            }
        }
        _ => seg.start_s + local_s / seg.speed().max(1e-9),
    }
}

/// The leg phases of a figure's record, placed on a segment of the song.
fn phases_in_song(seg: &Segment, legs: Option<&FigureLegs>) -> Vec<PhaseReport> {
    legs.map(|l| {
        l.phases
            .iter()
            .map(|p| PhaseReport {
                phase: p.kind,
                start_s: song_at(seg, p.start_s),
                end_s: song_at(seg, p.end_s),
            })
            .collect()
    })
    .unwrap_or_default()
}

/// The plan of a dance as `danced plan --json` prints it (and the main job's report carries).
#[derive(Clone, Debug, Serialize)]
pub struct PlanReport {
    pub song: String,
    pub algorithm: &'static str,
    pub seed: u64,
    /// Seconds the search took.
    pub elapsed_s: f64,
    pub score: f64,
    #[serde(flatten)]
    pub metrics: PlanMetrics,
    pub tempo_bpm: f64,
    pub duration_s: f64,
    /// `tracked` (with the method) or the beats file the dance used.
    pub beats: String,
    pub segments: Vec<SegmentReport>,
    /// With a robot: the gate file its legs' modes came from, `none` without one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gate: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<RobotReport>,
}

impl Dance {
    /// The plan report of this dance of `spec`.
    pub fn report(&self, spec: &DanceSpec) -> PlanReport {
        PlanReport {
            song: spec.title(),
            algorithm: spec.algorithm.name(),
            seed: spec.seed,
            elapsed_s: self.plan_s,
            score: self.score,
            metrics: self.metrics.clone(),
            tempo_bpm: self.beats.tempo_bpm,
            duration_s: self.beats.duration_s,
            beats: match &spec.beats {
                BeatSource::Track {
                    method,
                    range: None,
                } => format!("tracked ({method})"),
                BeatSource::Track {
                    method,
                    range: Some(r),
                } => format!("tracked ({method}, {r} BPM)"),
                BeatSource::File(p) => p.display().to_string(),
            },
            segments: self
                .plan
                .segments
                .iter()
                .enumerate()
                .map(|(k, s)| SegmentReport {
                    figure: s.figure,
                    start_s: s.start_s,
                    end_s: s.end_s,
                    speed: s.speed(),
                    leg_phases: phases_in_song(s, self.figure_legs.get(&s.figure)),
                    leg_mode: self
                        .trajectory
                        .as_deref()
                        .and_then(|t| t.stats.legs.segment_modes.get(k).cloned()),
                })
                .collect(),
            gate: self
                .trajectory
                .as_deref()
                .map(|t| t.stats.legs.gate.clone()),
            robot: self.trajectory.as_deref().map(RobotReport::of),
        }
    }

    /// The motion graph: the one analysed for this dance, else the library analysed now.
    pub fn graph_or_load(
        &self,
        spec: &DanceSpec,
    ) -> Result<std::borrow::Cow<'_, MotionGraph>, DanceError> {
        match &self.graph {
            Some(g) => Ok(std::borrow::Cow::Borrowed(g)),
            None => Ok(std::borrow::Cow::Owned(library_graph(
                &spec.library,
                spec.fps,
                self.robot.as_ref(),
                spec.legs,
            )?)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw() -> RawDanceSpec {
        RawDanceSpec {
            song: Some(PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/config/songs/demo.wav"
            ))),
            library: Some(PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/config/library"
            ))),
            ..RawDanceSpec::default()
        }
    }

    #[test]
    fn one_set_of_defaults() {
        let s = raw().validate().unwrap();
        assert_eq!(s.algorithm, DEFAULT_ALGORITHM);
        assert_eq!(s.seed, DEFAULT_SEED);
        assert_eq!(
            s.beats,
            BeatSource::Track {
                method: Method::Default,
                range: None
            }
        );
        assert_eq!(s.synth, SynthOptions::default());
        assert_eq!(s.legs, None);
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: [(&str, RawDanceSpec); 6] = [
            (
                "fps",
                RawDanceSpec {
                    fps: Some(0.0),
                    ..raw()
                },
            ),
            (
                "algorithm",
                RawDanceSpec {
                    algorithm: Some("best".into()),
                    ..raw()
                },
            ),
            (
                "bpm_range",
                RawDanceSpec {
                    bpm_range: Some("100-80".into()),
                    ..raw()
                },
            ),
            (
                "beat_method",
                RawDanceSpec {
                    beat_method: Some("x".into()),
                    ..raw()
                },
            ),
            (
                "legs",
                RawDanceSpec {
                    legs: Some("hop".into()),
                    ..raw()
                },
            ),
            (
                "song",
                RawDanceSpec {
                    song: None,
                    ..raw()
                },
            ),
        ];
        for (field, r) in cases {
            let e = r.validate().unwrap_err();
            assert_eq!(e.field(), Some(field), "{e}");
        }
        let r = RawDanceSpec {
            legs: Some("mocap".into()),
            bpm_range: Some("80-100".into()),
            ..raw()
        };
        let s = r.validate().unwrap();
        assert_eq!(s.legs, Some(LegsMode::Mocap));
        assert!(matches!(s.beats, BeatSource::Track { range: Some(r), .. } if r.lo == 80.0));
    }

    #[test]
    fn leg_phases_land_in_song_time_through_the_warp() {
        use crate::legs::contacts::LegPhase;
        use crate::synth::WarpKnot;
        // 2 s of figure over 10..13 s of song: the first second slow (2 song s), the next fast.
        let seg = Segment {
            figure: 0,
            start_s: 10.0,
            end_s: 13.0,
            warp: vec![
                WarpKnot {
                    song_s: 10.0,
                    local_s: 0.0,
                },
                WarpKnot {
                    song_s: 12.0,
                    local_s: 1.0,
                },
                WarpKnot {
                    song_s: 13.0,
                    local_s: 2.0,
                },
            ],
        };
        assert_eq!(song_at(&seg, 0.5), 11.0);
        assert_eq!(song_at(&seg, 1.5), 12.5);
        assert_eq!((song_at(&seg, -1.0), song_at(&seg, 3.0)), (10.0, 13.0));
        let legs = FigureLegs {
            down: [vec![], vec![]],
            phases: vec![
                LegPhase {
                    kind: PhaseKind::Stand,
                    start_s: 0.0,
                    end_s: 0.5,
                },
                LegPhase {
                    kind: PhaseKind::Step,
                    start_s: 0.5,
                    end_s: 2.0,
                },
            ],
        };
        let p = phases_in_song(&seg, Some(&legs));
        assert_eq!(
            p.iter()
                .map(|p| (p.phase, p.start_s, p.end_s))
                .collect::<Vec<_>>(),
            vec![
                (PhaseKind::Stand, 10.0, 11.0),
                (PhaseKind::Step, 11.0, 13.0)
            ]
        );
        assert!(phases_in_song(&seg, None).is_empty());
    }

    #[test]
    fn beats_files_of_both_formats() {
        let t = read_beats("# x\n0.5\t1\n1.0\t2\n1.5\n", None).unwrap();
        assert_eq!(t.times(), vec![0.5, 1.0, 1.5]);
        assert!((t.tempo_bpm - 120.0).abs() < 1e-9);
        assert!(
            (t.duration_s - 2.0).abs() < 1e-9,
            "one period past the last beat"
        );
        let j = r#"{"song":"x","duration_s":3.0,"tempo_bpm":120,"beats":[{"t":0.5,"strength":0.5},{"t":1.0,"strength":1.0}]}"#;
        let t = read_beats(j, None).unwrap();
        assert_eq!(t.beats[0].strength, 0.5);
        assert_eq!(t.duration_s, 3.0);
        assert_eq!(read_beats(j, Some(10.0)).unwrap().duration_s, 10.0);
        // JSON from before the half-way onset was measured, and with it.
        assert_eq!(t.half_way_onset, None);
        let with = j.replace("\"beats\"", "\"half_way_onset\":0.4,\"beats\"");
        assert_eq!(read_beats(&with, None).unwrap().half_way_onset, Some(0.4));
        let bad = j.replace("\"beats\"", "\"half_way_onset\":-1,\"beats\"");
        assert!(read_beats(&bad, None)
            .unwrap_err()
            .contains("half_way_onset"));
        let e = read_beats("0.5\n0.4\n", None).unwrap_err();
        assert!(e.contains("line 2"), "{e}");
        let e = read_beats(
            r#"{"beats":[{"t":1.0,"strength":1},{"t":0.5,"strength":1}]}"#,
            None,
        )
        .unwrap_err();
        assert!(e.contains("beat 1"), "{e}");
        assert!(read_beats("{", None).is_err());
    }
}
