//! The daemon's configuration (`config/danced.toml`) and its routines (`config/routines/*.toml`),
//! parsed in two stages: raw serde structs, then validated values with resolved paths.
//!
//! Relative paths in `danced.toml` are relative to the folder that holds it. Routines name their song
//! and motion library by a name inside the configured `songs_dir` and `libraries_dir`; a name that
//! would leave those folders (`..`, an absolute path, a symlink pointing outside) is refused.

use super::protocol::DanceRequest;
use crate::dance::{DanceError, DanceSpec, RawDanceSpec};
use crate::synth::SynthOptions;
use serde::Deserialize;
use std::path::{Component, Path, PathBuf};

/// What went wrong reading the configuration. Every variant names the file and the key.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    #[error("{file}: {source}")]
    Read {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: `{key}`: {message}")]
    Invalid {
        file: PathBuf,
        key: String,
        message: String,
    },
}

/// The library a dance given on the socket uses when it names none: `library` inside
/// `libraries_dir` (the shipped `config/library` beside `config/danced.toml`).
pub const DEFAULT_LIBRARY_NAME: &str = "library";

/// What the servos do when no dance runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Idle {
    /// Hold the rest pose with torque on.
    Hold,
    /// Turn torque off at rest.
    TorqueOff,
}

/// What `play` does while a dance runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WhilePlaying {
    /// Answer `busy` and keep dancing.
    Refuse,
    /// Ramp the running dance to rest, then start the new one.
    Replace,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    robot: PathBuf,
    #[serde(default)]
    socket: Option<PathBuf>,
    #[serde(default)]
    socket_group: Option<String>,
    #[serde(default = "default_songs")]
    songs_dir: PathBuf,
    #[serde(default = "default_libraries")]
    libraries_dir: PathBuf,
    #[serde(default = "default_routines")]
    routines_dir: PathBuf,
    #[serde(default = "default_idle")]
    idle: Idle,
    #[serde(default = "default_while")]
    while_playing: WhilePlaying,
    #[serde(default)]
    port: Option<String>,
    /// The synthesizer's options for every routine (any subset of `config/synth.toml`'s keys).
    #[serde(default)]
    synth: Option<toml::Table>,
}

fn default_songs() -> PathBuf {
    "songs".into()
}
fn default_libraries() -> PathBuf {
    ".".into()
}
fn default_routines() -> PathBuf {
    "routines".into()
}
fn default_idle() -> Idle {
    Idle::Hold
}
fn default_while() -> WhilePlaying {
    WhilePlaying::Refuse
}

/// The validated daemon configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The robot description file.
    pub robot: PathBuf,
    /// The socket path, when configured (else [`super::server::default_socket_path`]).
    pub socket: Option<PathBuf>,
    /// Group that owns the socket (mode 0660).
    pub socket_group: Option<String>,
    pub songs_dir: PathBuf,
    pub libraries_dir: PathBuf,
    pub routines_dir: PathBuf,
    pub idle: Idle,
    pub while_playing: WhilePlaying,
    /// Serial port override for the robot's (first) bus.
    pub port: Option<String>,
    /// The synthesizer's options (`[synth]`; the built-in defaults when absent).
    pub synth: SynthOptions,
}

/// A routine an operator can `play`: a named dance.
#[derive(Clone, Debug, PartialEq)]
pub struct Routine {
    pub name: String,
    /// The dance (song and library resolved inside `songs_dir` and `libraries_dir`; no robot: the
    /// daemon's).
    pub spec: DanceSpec,
    /// The routine's file, for messages.
    pub file: PathBuf,
}

/// A routine file: a name and the fields of a [`RawDanceSpec`] (`song`, `library`, `beats`,
/// `bpm_range`, `beat_method`, `algorithm`, `seed`, `fps`, `legs`), songs, beats files and
/// libraries named inside the configured folders.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRoutine {
    name: Option<String>,
    song: String,
    library: String,
    #[serde(default)]
    beats: Option<String>,
    #[serde(default)]
    bpm_range: Option<String>,
    #[serde(default)]
    beat_method: Option<String>,
    #[serde(default)]
    algorithm: Option<String>,
    #[serde(default)]
    seed: Option<u64>,
    #[serde(default)]
    fps: Option<f64>,
    #[serde(default)]
    legs: Option<String>,
}

fn read(file: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(file).map_err(|source| ConfigError::Read {
        file: file.into(),
        source,
    })
}

fn parse_toml<T: serde::de::DeserializeOwned>(file: &Path, text: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        file: file.into(),
        message: e.to_string().trim().replace('\n', " "),
    })
}

impl Config {
    /// Reads and validates `danced.toml`.
    pub fn load(file: &Path) -> Result<Config, ConfigError> {
        let raw: RawConfig = parse_toml(file, &read(file)?)?;
        let base = file.parent().unwrap_or(Path::new("."));
        let abs = |p: PathBuf| if p.is_absolute() { p } else { base.join(p) };
        let cfg = Config {
            robot: abs(raw.robot),
            socket: raw.socket.filter(|p| !p.as_os_str().is_empty()).map(abs),
            socket_group: raw.socket_group.filter(|g| !g.is_empty()),
            songs_dir: abs(raw.songs_dir),
            libraries_dir: abs(raw.libraries_dir),
            routines_dir: abs(raw.routines_dir),
            idle: raw.idle,
            while_playing: raw.while_playing,
            port: raw.port.filter(|p| !p.is_empty()),
            synth: match &raw.synth {
                None => SynthOptions::default(),
                Some(t) => {
                    let text = toml::to_string(t).map_err(|e| ConfigError::Parse {
                        file: file.into(),
                        message: e.to_string(),
                    })?;
                    SynthOptions::from_toml_str(&text, &format!("{} [synth]", file.display()))
                        .map_err(|e| ConfigError::Invalid {
                            file: file.into(),
                            key: "synth".into(),
                            message: e.to_string(),
                        })?
                }
            },
        };
        for (key, dir) in [
            ("songs_dir", &cfg.songs_dir),
            ("libraries_dir", &cfg.libraries_dir),
            ("routines_dir", &cfg.routines_dir),
        ] {
            if !dir.is_dir() {
                return Err(ConfigError::Invalid {
                    file: file.into(),
                    key: key.into(),
                    message: format!("{} is not a folder", dir.display()),
                });
            }
        }
        Ok(cfg)
    }

    /// Reads every `*.toml` in `routines_dir`, sorted by file name. Names must be unique.
    pub fn routines(&self) -> Result<Vec<Routine>, ConfigError> {
        let dir = &self.routines_dir;
        let entries = std::fs::read_dir(dir).map_err(|source| ConfigError::Read {
            file: dir.clone(),
            source,
        })?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        let mut out: Vec<Routine> = Vec::new();
        for f in files {
            let r = self.routine_from(&f, &read(&f)?)?;
            if let Some(prev) = out.iter().find(|p| p.name == r.name) {
                return Err(ConfigError::Invalid {
                    file: f.clone(),
                    key: "name".into(),
                    message: format!(
                        "routine `{}` is already defined in {}",
                        r.name,
                        prev.file.display()
                    ),
                });
            }
            out.push(r);
        }
        Ok(out)
    }

    /// Validates one routine file's text.
    pub fn routine_from(&self, file: &Path, text: &str) -> Result<Routine, ConfigError> {
        let raw: RawRoutine = parse_toml(file, text)?;
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            file: file.into(),
            key: key.into(),
            message,
        };
        let name = raw.name.unwrap_or_else(|| {
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        });
        if name.is_empty() || name.chars().any(|c| c.is_control() || c == '/') {
            return Err(invalid(
                "name",
                "expected a non-empty name without `/`".into(),
            ));
        }
        let fields = DanceRequest {
            song: Some(raw.song),
            beats: raw.beats,
            beat_method: raw.beat_method,
            bpm_range: raw.bpm_range,
            library: Some(raw.library),
            fps: raw.fps,
            algorithm: raw.algorithm,
            seed: raw.seed,
            legs: raw.legs,
        };
        let spec = self
            .dance_from(&fields)
            .map_err(|(key, message)| invalid(key, message))?;
        Ok(Routine {
            name,
            spec,
            file: file.into(),
        })
    }

    /// Validates a dance's fields as a routine file or a socket request gives them: the song, the
    /// beats file and the library resolved inside `songs_dir` and `libraries_dir` (the library
    /// `library` when none is named), the configuration's synthesizer options, no robot (the
    /// daemon's). An error names the field and what was expected.
    pub fn dance_from(&self, fields: &DanceRequest) -> Result<DanceSpec, (&'static str, String)> {
        let song = match fields.song.as_deref() {
            Some(s) => inside(&self.songs_dir, s).map_err(|m| ("song", m))?,
            None => {
                return Err((
                    "song",
                    format!(
                        "expected a song, a name inside {}",
                        self.songs_dir.display()
                    ),
                ))
            }
        };
        if !song.is_file() {
            return Err(("song", format!("{} is not a file", song.display())));
        }
        let library = inside(
            &self.libraries_dir,
            fields.library.as_deref().unwrap_or(DEFAULT_LIBRARY_NAME),
        )
        .map_err(|m| ("library", m))?;
        if !library.is_dir() {
            return Err(("library", format!("{} is not a folder", library.display())));
        }
        let beats = fields
            .beats
            .as_deref()
            .map(|b| inside(&self.songs_dir, b).map_err(|m| ("beats", m)))
            .transpose()?;
        let spec = RawDanceSpec {
            song: Some(song),
            beats,
            beat_method: fields.beat_method.clone(),
            bpm_range: fields.bpm_range.clone(),
            robot: None,
            library: Some(library),
            fps: fields.fps,
            algorithm: fields.algorithm.clone(),
            seed: fields.seed,
            legs: fields.legs.clone(),
            synth: None,
            gate: None,
        }
        .validate()
        .map_err(|e| match e {
            DanceError::Spec { field, message } => (field, message),
            e => ("song", e.to_string()),
        })?;
        Ok(DanceSpec {
            synth: self.synth.clone(),
            ..spec
        })
    }
}

/// Resolves `name` inside `dir`, refusing anything that would leave it.
pub fn inside(dir: &Path, name: &str) -> Result<PathBuf, String> {
    let rel = Path::new(name);
    if name.is_empty() {
        return Err("expected a name, got an empty string".into());
    }
    if !rel.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(format!(
            "`{name}` must be a name inside {} (no `..`, no absolute path)",
            dir.display()
        ));
    }
    let joined = dir.join(rel);
    // A symlink inside the folder must not lead outside it either.
    if let (Ok(real), Ok(root)) = (joined.canonicalize(), dir.canonicalize()) {
        if !real.starts_with(&root) {
            return Err(format!("`{name}` leads outside {}", dir.display()));
        }
    }
    Ok(joined)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (tempfile::TempDir, Config) {
        let d = tempfile::tempdir().unwrap();
        let root = d.path();
        std::fs::create_dir_all(root.join("songs")).unwrap();
        std::fs::create_dir_all(root.join("lib/dance")).unwrap();
        std::fs::create_dir_all(root.join("routines")).unwrap();
        std::fs::write(root.join("songs/a.wav"), b"x").unwrap();
        std::fs::write(root.join("secret.wav"), b"x").unwrap();
        std::fs::write(
            root.join("danced.toml"),
            "robot = \"r.toml\"\nlibraries_dir = \"lib\"\n",
        )
        .unwrap();
        let cfg = Config::load(&root.join("danced.toml")).unwrap();
        (d, cfg)
    }

    #[test]
    fn loads_with_defaults_relative_to_the_file() {
        let (d, cfg) = setup();
        assert_eq!(cfg.robot, d.path().join("r.toml"));
        assert_eq!(cfg.songs_dir, d.path().join("songs"));
        assert_eq!(cfg.idle, Idle::Hold);
        assert_eq!(cfg.while_playing, WhilePlaying::Refuse);
    }

    #[test]
    fn routine_names_stay_inside_their_folders() {
        let (d, cfg) = setup();
        let f = d.path().join("routines/x.toml");
        let ok = cfg
            .routine_from(&f, "song = \"a.wav\"\nlibrary = \"dance\"\nseed = 3\n")
            .unwrap();
        assert_eq!(ok.name, "x");
        assert_eq!(ok.spec.seed, 3);
        for bad in ["../secret.wav", "/etc/passwd", "./a.wav", ""] {
            let e = cfg
                .routine_from(&f, &format!("song = \"{bad}\"\nlibrary = \"dance\"\n"))
                .unwrap_err();
            assert!(e.to_string().contains("`song`"), "{bad}: {e}");
        }
        let e = cfg
            .routine_from(&f, "song = \"a.wav\"\nlibrary = \"../lib\"\n")
            .unwrap_err();
        assert!(e.to_string().contains("`library`"), "{e}");
    }

    #[test]
    fn a_symlink_out_of_the_folder_is_refused() {
        let (d, cfg) = setup();
        std::os::unix::fs::symlink(d.path().join("secret.wav"), d.path().join("songs/link.wav"))
            .unwrap();
        let f = d.path().join("routines/x.toml");
        let e = cfg
            .routine_from(&f, "song = \"link.wav\"\nlibrary = \"dance\"\n")
            .unwrap_err();
        assert!(e.to_string().contains("outside"), "{e}");
    }

    #[test]
    fn bad_fields_name_file_and_key() {
        let (d, cfg) = setup();
        let f = d.path().join("routines/x.toml");
        let e = cfg
            .routine_from(
                &f,
                "song = \"a.wav\"\nlibrary = \"dance\"\nalgorithm = \"best\"\n",
            )
            .unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("x.toml") && m.contains("`algorithm`") && m.contains("greedy"),
            "{m}"
        );
        let e = cfg.routine_from(&f, "library = \"dance\"\n").unwrap_err();
        assert!(e.to_string().contains("song"), "{e}");
        let e = cfg
            .routine_from(&f, "song = \"a.wav\"\nlibrary = \"dance\"\ntempo = 3\n")
            .unwrap_err();
        assert!(e.to_string().contains("tempo"), "{e}");
    }

    #[test]
    fn the_synth_table_reaches_every_routine_and_a_bad_one_is_named() {
        let (d, _) = setup();
        let file = d.path().join("danced.toml");
        std::fs::write(
            &file,
            "robot = \"r.toml\"\nlibraries_dir = \"lib\"\n[synth]\nmax_speed = 1.25\n",
        )
        .unwrap();
        let cfg = Config::load(&file).unwrap();
        assert_eq!(cfg.synth.max_speed, 1.25);
        let f = d.path().join("routines/x.toml");
        let r = cfg
            .routine_from(
                &f,
                "song = \"a.wav\"\nlibrary = \"dance\"\nbpm_range = \"80-100\"\n",
            )
            .unwrap();
        assert_eq!(r.spec.synth.max_speed, 1.25);
        let e = cfg
            .routine_from(
                &f,
                "song = \"a.wav\"\nlibrary = \"dance\"\nbpm_range = \"fast\"\n",
            )
            .unwrap_err();
        assert!(e.to_string().contains("`bpm_range`"), "{e}");
        std::fs::write(
            &file,
            "robot = \"r.toml\"\nlibraries_dir = \"lib\"\n[synth]\nmax_sped = 1\n",
        )
        .unwrap();
        let e = Config::load(&file).unwrap_err().to_string();
        assert!(e.contains("`synth`") && e.contains("max_sped"), "{e}");
    }

    #[test]
    fn duplicate_routine_names_are_refused() {
        let (d, cfg) = setup();
        for f in ["a.toml", "b.toml"] {
            std::fs::write(
                d.path().join("routines").join(f),
                "name = \"same\"\nsong = \"a.wav\"\nlibrary = \"dance\"\n",
            )
            .unwrap();
        }
        let e = cfg.routines().unwrap_err();
        assert!(e.to_string().contains("already defined"), "{e}");
    }
}
