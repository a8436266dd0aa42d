//! The physics gate: which leg mode each figure of a library is danced in on one robot.
//!
//! A gate file is built once per library and robot by the simulator (`python3 -m sim gate`): it
//! dances every clip of the library open loop, its figures in order, and gives each figure the first
//! mode of [`LegMode::ALL`] (dance, slowed, shrunk, stance) in which the body stays up with margin.
//! A figure that tips the body over in every mode is danced in stance and marked `stands = false`:
//! never dropped. This module reads the file and gives each segment of a choreography its figure's
//! mode; figures the file does not name dance.
//!
//! ```toml
//! robot = "humanoid"            # the robot file's name the gate was built for
//! [[figure]]
//! key = "01_fist_pump:0-15"     # clip name, first and last clip frame (see figure_key)
//! mode = "dance"                # dance | slowed | shrunk | stance
//! stands = true                 # false: it fell in every mode (danced in stance)
//! max_tilt_deg = 8.2            # measures of the mode it got (optional, for reports)
//! ```

use super::plan::LegMode;
use crate::mocap::MotionGraph;
use crate::synth::{Choreography, Segment};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A gate file that cannot be used: the file, where in it, and what was expected.
#[derive(Debug, thiserror::Error)]
#[error("gate {path}: {message}")]
pub struct GateError {
    pub path: PathBuf,
    pub message: String,
}

/// The leg modes of a library's figures on one robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Gate {
    /// Where it was read from.
    pub path: PathBuf,
    /// The robot it was built for (a robot file's name).
    pub robot: String,
    /// Each figure's mode by [`figure_key`].
    modes: HashMap<String, LegMode>,
}

#[derive(serde::Deserialize)]
struct RawGate {
    robot: Option<String>,
    #[serde(default)]
    figure: Vec<RawFigure>,
}

#[derive(serde::Deserialize)]
struct RawFigure {
    key: Option<String>,
    mode: Option<String>,
}

impl Gate {
    /// Reads a gate file.
    pub fn load(path: &Path) -> Result<Gate, GateError> {
        let text = std::fs::read_to_string(path).map_err(|e| GateError {
            path: path.into(),
            message: e.to_string(),
        })?;
        Gate::from_toml_str(&text, path)
    }

    /// A gate from the text of a gate file (`path` for messages).
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Gate, GateError> {
        let err = |message: String| GateError {
            path: path.into(),
            message,
        };
        let raw: RawGate = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        let line_of = |needle: &str| {
            text.lines()
                .position(|l| l.contains(needle))
                .map_or(String::new(), |k| format!("line {}: ", k + 1))
        };
        let robot = raw.robot.ok_or_else(|| {
            err("`robot`: missing (the robot file's name it was built for)".into())
        })?;
        let mut modes = HashMap::new();
        for (k, f) in raw.figure.into_iter().enumerate() {
            let key = f.key.ok_or_else(|| {
                err(format!(
                    "[[figure]] number {}: `key` missing (expected CLIP:FIRST-LAST)",
                    k + 1
                ))
            })?;
            let mode = f.mode.ok_or_else(|| {
                err(format!(
                    "{}figure {key}: `mode` missing (expected dance, slowed, shrunk or stance)",
                    line_of(&key)
                ))
            })?;
            let m = LegMode::parse(&mode).ok_or_else(|| {
                err(format!(
                    "{}figure {key}: `mode` = {mode:?}: expected dance, slowed, shrunk or stance",
                    line_of(&format!("\"{mode}\""))
                ))
            })?;
            if modes.insert(key.clone(), m).is_some() {
                return Err(err(format!("{}figure {key}: named twice", line_of(&key))));
            }
        }
        Ok(Gate {
            path: path.into(),
            robot,
            modes,
        })
    }

    /// The mode of the figure with this key, if the gate names it.
    pub fn mode(&self, key: &str) -> Option<LegMode> {
        self.modes.get(key).copied()
    }

    /// How many figures it names.
    pub fn len(&self) -> usize {
        self.modes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.modes.is_empty()
    }
}

/// The gate file a robot file uses with a library when none is named: `gate-ROBOT.toml` in the
/// library folder, ROBOT the robot file's name without `.toml`.
pub fn default_path(library: &Path, robot_file: &Path) -> PathBuf {
    let stem = robot_file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("robot");
    library.join(format!("gate-{stem}.toml"))
}

/// A figure's name in gate files: its clip's name and its first and last clip frame,
/// `01_fist_pump:0-15`.
pub fn figure_key(graph: &MotionGraph, figure: usize) -> String {
    match graph.figures.get(figure) {
        Some(f) => format!(
            "{}:{}-{}",
            graph.clips.get(f.clip).map_or("?", |c| c.name.as_str()),
            f.start_frame,
            f.end_frame
        ),
        None => format!("?:{figure}"),
    }
}

/// Each segment's leg mode: its figure's in the gate, else dance.
pub fn segment_modes(
    gate: Option<&Gate>,
    graph: &MotionGraph,
    choreo: &Choreography,
) -> Vec<LegMode> {
    choreo
        .segments
        .iter()
        .map(|s| {
            gate.and_then(|g| g.mode(&figure_key(graph, s.figure)))
                .unwrap_or_default()
        })
        .collect()
}

/// A clip danced as it was captured, from its figure `from` (0: the first) on: its figures in order,
/// each at its own speed, the first starting at `lead_s` (the pose before it held). `None` for a
/// clip the graph does not have, or one with no figure `from`.
pub fn clip_choreography(
    graph: &MotionGraph,
    clip: usize,
    from: usize,
    lead_s: f64,
) -> Option<Choreography> {
    let mut t = lead_s.max(0.0);
    let mut segments = Vec::new();
    let figures = graph
        .figures
        .iter()
        .enumerate()
        .filter(|(_, f)| f.clip == clip);
    for (k, f) in figures.skip(from) {
        let d = graph.duration_s(k);
        segments.push(Segment::at_own_speed(f.id, t, d));
        t += d;
    }
    (!segments.is_empty()).then_some(Choreography {
        duration_s: t + lead_s.max(0.0),
        segments,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gate_gives_its_figures_their_modes_and_names_bad_lines() {
        let g = Gate::from_toml_str(
            "robot = \"humanoid\"\n[[figure]]\nkey = \"a:0-10\"\nmode = \"slowed\"\nstands = true\n\
             [[figure]]\nkey = \"a:10-20\"\nmode = \"stance\"\nstands = false\n",
            Path::new("g.toml"),
        )
        .unwrap();
        assert_eq!(g.mode("a:0-10"), Some(LegMode::Slowed));
        assert_eq!(g.mode("a:10-20"), Some(LegMode::Stance));
        assert_eq!(g.mode("b:0-10"), None);
        let e = Gate::from_toml_str(
            "robot = \"humanoid\"\n[[figure]]\nkey = \"a:0-10\"\nmode = \"hop\"\n",
            Path::new("g.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("g.toml") && e.contains("line 4") && e.contains("hop"),
            "{e}"
        );
        let e = Gate::from_toml_str("[[figure]]\nkey = \"a:0-10\"\n", Path::new("g.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`robot`"), "{e}");
        let e = Gate::from_toml_str("robot = 3", Path::new("g.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("g.toml") && e.contains("line 1"), "{e}");
    }

    #[test]
    fn the_default_gate_sits_in_the_library_named_after_the_robot() {
        assert_eq!(
            default_path(
                Path::new("config/library"),
                Path::new("robots/humanoid.toml")
            ),
            Path::new("config/library/gate-humanoid.toml")
        );
    }
}
