//! The flags that say which dance, shared by `plan`, `export` and the main job: one struct, so the
//! three take the same flags, and one set of defaults (in [`crate::dance`]).

use crate::cache::Cache;
use crate::dance::{DanceError, DanceSpec, RawDanceSpec};
use std::path::PathBuf;

/// Which dance (flags shared by `plan`, `export` and the main job).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct DanceArgs {
    /// The song to dance to (WAV, FLAC, OGG/Vorbis, MP3).
    #[arg(long, value_name = "FILE")]
    pub song: Option<PathBuf>,
    /// Use these beats instead of tracking them: a `*.beats` file (one time in seconds per line) or
    /// the JSON that `danced beats --json` prints.
    #[arg(long, value_name = "FILE")]
    pub beats: Option<PathBuf>,
    /// Beat tracker: `default` or `paper` [default: default].
    #[arg(long, value_name = "METHOD", alias = "method", value_parser = ["default", "paper"])]
    pub beat_method: Option<String>,
    /// Keep the tracked tempo within LO-HI beats per minute (e.g. 80-100).
    #[arg(long, value_name = "LO-HI")]
    pub bpm_range: Option<String>,
    /// Robot description (`robots/*.toml`).
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Motion library: a folder of BVH clips [default: config/library].
    #[arg(long, value_name = "DIR")]
    pub library: Option<PathBuf>,
    /// Frames per second of the clips, overriding their `Frame Time`.
    #[arg(long, value_name = "N")]
    pub fps: Option<f64>,
    /// The search that builds the dance: greedy, probabilistic or genetic [default: genetic].
    #[arg(long, value_name = "A")]
    pub algorithm: Option<String>,
    /// Seed of the random choices: the same seed gives the same dance [default: 0].
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// What the legs do, overriding the robot file (`stance`, `mocap`).
    #[arg(long, value_name = "MODE")]
    pub legs: Option<String>,
    /// The synthesizer's weights and limits, a TOML file (see `config/synth.toml`) [default: the
    /// built-in values, which `config/synth.toml` repeats].
    #[arg(long, value_name = "FILE", alias = "config")]
    pub synth: Option<PathBuf>,
    /// The legs' physics gate: each figure's leg mode on this robot, built by `python3 -m sim gate`
    /// [default: the library's `gate-ROBOT.toml`, if there; without one every figure dances].
    #[arg(long, value_name = "FILE")]
    pub gate: Option<PathBuf>,
    /// Cache folder [default: $DANCED_CACHE_DIR, else $XDG_CACHE_HOME/danced or ~/.cache/danced].
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Neither read nor write the cache.
    #[arg(long)]
    pub no_cache: bool,
}

impl DanceArgs {
    /// The flags as the first stage of a [`DanceSpec`].
    pub fn raw(&self) -> RawDanceSpec {
        RawDanceSpec {
            song: self.song.clone(),
            beats: self.beats.clone(),
            beat_method: self.beat_method.clone(),
            bpm_range: self.bpm_range.clone(),
            robot: self.robot.clone(),
            library: self.library.clone(),
            fps: self.fps,
            algorithm: self.algorithm.clone(),
            seed: self.seed,
            legs: self.legs.clone(),
            synth: self.synth.clone(),
            gate: self.gate.clone(),
        }
    }

    /// The validated spec; an error names the flag.
    pub fn spec(&self) -> anyhow::Result<DanceSpec> {
        self.raw().validate().map_err(flag_error)
    }

    /// The cache these flags ask for.
    pub fn cache(&self) -> Option<Cache> {
        if self.no_cache {
            return None;
        }
        self.cache_dir
            .clone()
            .or_else(Cache::default_dir)
            .map(Cache::at)
    }
}

/// A spec error as the command line spells the field (`--bpm-range`).
pub fn flag_error(e: DanceError) -> anyhow::Error {
    match e {
        DanceError::Spec { field, message } => {
            anyhow::anyhow!("--{}: {message}", field.replace('_', "-"))
        }
        e => e.into(),
    }
}
