//! The keyframe descriptions (`config/library/figures.toml`): named poses (some of them hubs),
//! and figures made of sections of keyframes in beats, repeated and mirrored; expanded here into
//! one timeline of keys per figure, on frames.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::controls::{index_of, mirrored, Pose, C, CONTROLS, N};
use super::Error;

/// The whole keyframe file, as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLibrary {
    /// Frames per second of the generated BVH files.
    pub fps: u32,
    /// A note copied into `library.toml`.
    #[serde(default)]
    pub notes: String,
    /// Named poses; `hub = true` marks the shared poses clips start, end and pass through.
    pub pose: BTreeMap<String, BTreeMap<String, toml::Value>>,
    pub figure: Vec<RawFigure>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFigure {
    pub name: String,
    pub bpm: f64,
    pub notes: String,
    pub start: String,
    pub end: String,
    /// Beats from the last section's end to the end hub.
    #[serde(default = "one")]
    pub outro: f64,
    /// Also make `NAME_half`, the figure at half time ([`RawFigure::half_time`]), after every
    /// figure of the file.
    #[serde(default)]
    pub half_time: bool,
    pub section: Vec<RawSection>,
}

impl RawFigure {
    /// The figure at half time, named `NAME_half`: every key twice as many beats in (each section
    /// twice as long, its repeats halved, rounded up, so the figure lasts about as many beats), at
    /// the same tempo. A stroke that went out on a beat and back on its "and" now goes out on one
    /// beat and back on the next: every turn of the arms and head falls on a beat, one accent a
    /// beat, which is what a slow song (or a fast one danced at half time) needs.
    pub fn half_time(&self) -> RawFigure {
        let mut f = self.clone();
        f.name = format!("{}_half", self.name);
        f.notes = format!(
            "{} At half time: every key twice as many beats in.",
            self.notes
        );
        f.half_time = false;
        f.outro = 2.0 * self.outro;
        for s in &mut f.section {
            s.beats *= 2.0;
            // Halved, but a mirrored section keeps both sides.
            let r = s.repeat;
            s.repeat = r.div_ceil(2);
            if s.mirror && r >= 2 && s.repeat % 2 == 1 {
                s.repeat += 1;
            }
            for k in &mut s.keys {
                let at = k
                    .get("at")
                    .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
                if let Some(at) = at {
                    k.insert("at".into(), toml::Value::Float(2.0 * at));
                }
            }
        }
        f
    }
}

fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSection {
    pub beats: f64,
    #[serde(default = "one_u32")]
    pub repeat: u32,
    /// Mirror every second repetition (left <-> right).
    #[serde(default)]
    pub mirror: bool,
    pub keys: Vec<BTreeMap<String, toml::Value>>,
}

fn one_u32() -> u32 {
    1
}

/// How the motion passes through a key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ease {
    /// Velocity continuous (Catmull-Rom tangents, limited so no control overshoots).
    Smooth,
    /// Velocity zero at the key.
    Stop,
    /// A dance hit: the motion comes to rest exactly on the key (on the beat) and leaves from it, so
    /// the upper body's speed has its minimum, the accent, there; a turn at the key is a dance move.
    Hit,
}

/// A key of a figure's timeline.
#[derive(Clone, Debug)]
pub struct Key {
    /// Frame of the key (the beat rounded to the nearest frame).
    pub frame: usize,
    /// Time of the key in beats from the figure's start.
    pub beat: f64,
    pub pose: Pose,
    pub ease: Ease,
    /// The hub this key is exactly at, if any.
    pub hub: Option<String>,
}

/// A named pose after validation.
#[derive(Clone, Debug)]
pub struct NamedPose {
    pub pose: Pose,
    pub hub: bool,
}

/// A figure expanded into keys.
#[derive(Clone, Debug)]
pub struct Figure {
    pub name: String,
    pub bpm: f64,
    pub notes: String,
    pub start: String,
    pub end: String,
    pub beats: f64,
    pub keys: Vec<Key>,
}

/// The validated, expanded library description.
#[derive(Clone, Debug)]
pub struct Library {
    pub fps: u32,
    pub notes: String,
    pub poses: BTreeMap<String, NamedPose>,
    pub figures: Vec<Figure>,
}

fn bad(at: String, msg: impl Into<String>) -> Error {
    Error::Figures {
        at,
        msg: msg.into(),
    }
}

fn number(v: &toml::Value, at: &str) -> Result<f64, Error> {
    match v {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(bad(
            at.to_string(),
            format!("expected a number, found {}", other.type_str()),
        )),
    }
}

fn check_range(i: usize, v: f64, at: &str) -> Result<(), Error> {
    let c = &CONTROLS[i];
    if !(v.is_finite() && v >= c.min && v <= c.max) {
        return Err(bad(
            at.to_string(),
            format!(
                "{} = {v} is outside {}..={} {} ({})",
                c.name, c.min, c.max, c.unit, c.doc
            ),
        ));
    }
    Ok(())
}

fn mirror_pose(p: &Pose) -> Pose {
    let mut out = Pose::default();
    for i in 0..N {
        let (j, s) = mirrored(i);
        out.0[j] = s * p.0[i] + 0.0; // no -0.0: it would flip atan2 downstream
    }
    out
}

/// Parses and validates the keyframe file and expands every figure into keys on frames.
pub fn load(text: &str) -> Result<Library, Error> {
    let raw: RawLibrary = toml::from_str(text).map_err(|e| Error::Toml(e.to_string()))?;
    if !(10..=240).contains(&raw.fps) {
        return Err(bad(
            "fps".into(),
            format!("expected 10..=240 frames per second, found {}", raw.fps),
        ));
    }
    let mut poses = BTreeMap::new();
    for (name, fields) in &raw.pose {
        let mut pose = Pose::default();
        let mut hub = false;
        for (k, v) in fields {
            let at = format!("pose.{name}.{k}");
            if k == "hub" {
                hub = v
                    .as_bool()
                    .ok_or_else(|| bad(at.clone(), "expected true or false"))?;
                continue;
            }
            let i = index_of(k)
                .ok_or_else(|| bad(at.clone(), "unknown control (see the README for the list)"))?;
            if i == C::Turn as usize {
                return Err(bad(at, "a pose cannot set the heading; set `turn` on keys"));
            }
            let x = number(v, &at)?;
            check_range(i, x, &at)?;
            pose.0[i] = x;
        }
        if hub && mirror_pose(&pose) != pose {
            return Err(bad(
                format!("pose.{name}"),
                "a hub pose must be left/right symmetric",
            ));
        }
        poses.insert(name.clone(), NamedPose { pose, hub });
    }
    let mut figures = Vec::new();
    let mut names = std::collections::BTreeSet::new();
    for (fi, f) in raw.figure.iter().enumerate() {
        let at = format!("figure[{fi}] ({})", f.name);
        if !names.insert(f.name.clone()) {
            return Err(bad(at, "duplicate figure name"));
        }
        if f.name.is_empty()
            || !f
                .name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        {
            return Err(bad(
                at,
                "a figure name is lowercase letters, digits and `_` (it names the file)",
            ));
        }
        figures.push(expand(f, &poses, raw.fps, &at)?);
    }
    // The half-time variants after every figure of the file, so the figures' file numbers stay.
    for (fi, f) in raw.figure.iter().enumerate().filter(|(_, f)| f.half_time) {
        let h = f.half_time();
        let at = format!("figure[{fi}] ({}, half time)", f.name);
        if !names.insert(h.name.clone()) {
            return Err(bad(at, "duplicate figure name"));
        }
        figures.push(expand(&h, &poses, raw.fps, &at)?);
    }
    if figures.is_empty() {
        return Err(bad("figure".into(), "expected at least one [[figure]]"));
    }
    Ok(Library {
        fps: raw.fps,
        notes: raw.notes.clone(),
        poses,
        figures,
    })
}

fn hub<'a>(
    poses: &'a BTreeMap<String, NamedPose>,
    name: &str,
    at: &str,
) -> Result<&'a NamedPose, Error> {
    match poses.get(name) {
        Some(p) if p.hub => Ok(p),
        Some(_) => Err(bad(
            at.to_string(),
            format!("pose `{name}` is not a hub (`hub = true`)"),
        )),
        None => Err(bad(at.to_string(), format!("no pose named `{name}`"))),
    }
}

fn expand(
    f: &RawFigure,
    poses: &BTreeMap<String, NamedPose>,
    fps: u32,
    at: &str,
) -> Result<Figure, Error> {
    if !(60.0..=200.0).contains(&f.bpm) {
        return Err(bad(
            format!("{at}.bpm"),
            format!("expected 60..=200 beats per minute, found {}", f.bpm),
        ));
    }
    let frames_per_beat = fps as f64 * 60.0 / f.bpm;
    let frame_of = |beat: f64| (beat * frames_per_beat).round() as usize;
    let start = hub(poses, &f.start, &format!("{at}.start"))?;
    let end = hub(poses, &f.end, &format!("{at}.end"))?;
    let mut keys = vec![Key {
        frame: 0,
        beat: 0.0,
        pose: start.pose,
        ease: Ease::Stop,
        hub: Some(f.start.clone()),
    }];
    let mut t0 = 0.0;
    for (si, s) in f.section.iter().enumerate() {
        let sat = format!("{at}.section[{si}]");
        if s.beats.is_nan() || s.beats <= 0.0 {
            return Err(bad(
                format!("{sat}.beats"),
                "expected a positive number of beats",
            ));
        }
        if s.repeat == 0 {
            return Err(bad(format!("{sat}.repeat"), "expected at least 1"));
        }
        if s.keys.is_empty() {
            return Err(bad(format!("{sat}.keys"), "expected at least one key"));
        }
        for r in 0..s.repeat {
            let mirror = s.mirror && r % 2 == 1;
            let sign = if mirror { -1.0 } else { 1.0 };
            let heading0 = keys.last().expect("the start key").pose.get(C::Turn);
            for (ki, k) in s.keys.iter().enumerate() {
                let kat = format!("{sat}.keys[{ki}]");
                let beat_in = number(
                    k.get("at").ok_or_else(|| {
                        bad(kat.clone(), "missing `at` (beats from the section start)")
                    })?,
                    &format!("{kat}.at"),
                )?;
                if !(beat_in > 0.0 && beat_in <= s.beats) {
                    return Err(bad(
                        format!("{kat}.at"),
                        format!(
                            "expected 0 < at <= {} (the section's beats), found {beat_in}",
                            s.beats
                        ),
                    ));
                }
                let prev = keys.last().expect("the start key");
                let heading_prev = prev.pose.get(C::Turn);
                let mut pose = prev.pose;
                let mut named = None;
                if let Some(p) = k.get("pose") {
                    let name = p
                        .as_str()
                        .ok_or_else(|| bad(format!("{kat}.pose"), "expected a pose name"))?;
                    let np = poses.get(name).ok_or_else(|| {
                        bad(format!("{kat}.pose"), format!("no pose named `{name}`"))
                    })?;
                    pose = if mirror {
                        mirror_pose(&np.pose)
                    } else {
                        np.pose
                    };
                    if np.hub {
                        named = Some(name.to_string());
                    }
                }
                pose.0[C::Turn as usize] = heading_prev;
                let mut ease = Ease::Smooth;
                for (name, v) in k {
                    let fat = format!("{kat}.{name}");
                    match name.as_str() {
                        "at" | "pose" => {}
                        "ease" => {
                            ease = match v.as_str() {
                                Some("smooth") => Ease::Smooth,
                                Some("stop") => Ease::Stop,
                                Some("hit") => Ease::Hit,
                                _ => {
                                    return Err(bad(
                                        fat,
                                        "expected \"smooth\", \"stop\" or \"hit\"",
                                    ))
                                }
                            }
                        }
                        _ => {
                            let i = index_of(name).ok_or_else(|| {
                                bad(fat.clone(), "unknown control (see the README for the list)")
                            })?;
                            let x = number(v, &fat)?;
                            check_range(i, x, &fat)?;
                            if i == C::Turn as usize {
                                pose.0[i] = heading0 + sign * x;
                            } else {
                                let (j, s) = if mirror { mirrored(i) } else { (i, 1.0) };
                                pose.0[j] = s * x + 0.0;
                                named = None;
                            }
                        }
                    }
                }
                let beat = t0 + beat_in;
                let frame = frame_of(beat);
                if frame <= prev.frame {
                    return Err(bad(format!("{kat}.at"), format!("key at beat {beat} falls on frame {frame}, not after the previous key (frame {})", prev.frame)));
                }
                keys.push(Key {
                    frame,
                    beat,
                    pose,
                    ease,
                    hub: named,
                });
            }
            t0 += s.beats;
        }
    }
    if f.outro.is_nan() || f.outro <= 0.0 {
        return Err(bad(
            format!("{at}.outro"),
            "expected a positive number of beats",
        ));
    }
    let n_keys = keys.len();
    let last_key = keys.last_mut().expect("the start key");
    if n_keys > 1 && last_key.hub.as_deref() == Some(f.end.as_str()) {
        // The figure already ends on its end hub: end there, at rest, rather than hold the pose
        // for the outro (a held pose is a run of identical frames, which blurs the cut).
        last_key.ease = Ease::Stop;
        return Ok(Figure {
            name: f.name.clone(),
            bpm: f.bpm,
            notes: f.notes.clone(),
            start: f.start.clone(),
            end: f.end.clone(),
            beats: t0,
            keys,
        });
    }
    let beats = t0 + f.outro;
    let mut last = end.pose;
    last.0[C::Turn as usize] = keys.last().expect("the start key").pose.get(C::Turn);
    let frame = frame_of(beats);
    if frame <= keys.last().expect("the start key").frame {
        return Err(bad(
            format!("{at}.outro"),
            "the end hub falls on the last key's frame",
        ));
    }
    keys.push(Key {
        frame,
        beat: beats,
        pose: last,
        ease: Ease::Stop,
        hub: Some(f.end.clone()),
    });
    Ok(Figure {
        name: f.name.clone(),
        bpm: f.bpm,
        notes: f.notes.clone(),
        start: f.start.clone(),
        end: f.end.clone(),
        beats,
        keys,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "fps = 30\n[pose.h]\nhub = true\nbounce = 2\n[pose.x]\nl_raise = 90\n";

    fn figure(section: &str) -> String {
        format!("{HEAD}[[figure]]\nname = \"f\"\nbpm = 120\nnotes = \"\"\nstart = \"h\"\nend = \"h\"\n[[figure.section]]\n{section}")
    }

    fn err(text: &str) -> String {
        load(text).expect_err("should be rejected").to_string()
    }

    #[test]
    fn a_half_time_figure_puts_every_key_twice_as_many_beats_in() {
        let text = figure(
            "beats = 2\nrepeat = 4\nkeys = [{ at = 0.5, pose = \"x\" }, { at = 1, pose = \"h\", ease = \"hit\" }, { at = 1.5, pose = \"x\" }, { at = 2, pose = \"h\" }]\n",
        )
        .replace("notes = \"\"\n", "notes = \"\"\nhalf_time = true\n");
        let lib = load(&text).unwrap();
        assert_eq!(lib.figures.len(), 2);
        let (f, h) = (&lib.figures[0], &lib.figures[1]);
        assert_eq!((h.name.as_str(), h.bpm), ("f_half", f.bpm));
        // 4 x 2 beats become 2 x 4: as long, and no key on an "and".
        assert_eq!((f.beats, h.beats), (8.0, 8.0));
        assert!(f.keys.iter().any(|k| k.beat.fract() != 0.0));
        let beats: Vec<f64> = h.keys.iter().map(|k| k.beat).collect();
        assert!(beats.iter().all(|b| b.fract() == 0.0), "{beats:?}");
        assert_eq!((h.keys[1].beat, h.keys[2].beat), (1.0, 2.0));
        assert_eq!((h.keys[1].ease, h.keys[2].ease), (Ease::Smooth, Ease::Hit));
        assert_eq!(h.keys[1].pose.get(C::LRaise), 90.0);
        // A mirrored section keeps both sides.
        let m = load(&text.replace("repeat = 4", "repeat = 2\nmirror = true")).unwrap();
        assert_eq!(m.figures[1].beats, 8.0);
        // Without the flag, no variant.
        let one = figure("beats = 2\nkeys = [{ at = 1, pose = \"x\" }]\n");
        assert_eq!(load(&one).unwrap().figures.len(), 1);
    }

    #[test]
    fn a_good_figure_expands_with_repeats_mirrors_and_turns() {
        let lib = load(&figure(
            "beats = 2\nrepeat = 2\nmirror = true\nkeys = [{ at = 1, pose = \"x\", sway = 4, turn = 90, ease = \"hit\" }, { at = 2, pose = \"h\" }]\n",
        ))
        .unwrap();
        let k = &lib.figures[0].keys;
        assert_eq!(
            k.len(),
            5,
            "start and 2 x 2 keys; the last is the end hub already"
        );
        assert_eq!(
            k.iter().map(|k| k.frame).collect::<Vec<_>>(),
            [0, 15, 30, 45, 60]
        );
        assert_eq!(k[1].pose.get(C::LRaise), 90.0);
        assert_eq!(k[1].pose.get(C::Sway), 4.0);
        assert_eq!(k[1].pose.get(C::Turn), 90.0);
        // The mirrored repetition: the right arm, the other side, turning back.
        assert_eq!(k[3].pose.get(C::RRaise), 90.0);
        assert_eq!(k[3].pose.get(C::LRaise), 0.0);
        assert_eq!(k[3].pose.get(C::Sway), -4.0);
        assert_eq!(k[3].pose.get(C::Turn), 0.0);
        assert_eq!(k[1].ease, Ease::Hit);
        assert_eq!(k[2].hub.as_deref(), Some("h"));
        assert_eq!(k[3].hub, None);
        assert_eq!((k[4].hub.as_deref(), k[4].ease), (Some("h"), Ease::Stop));
        assert_eq!(lib.figures[0].beats, 4.0);
    }

    #[test]
    fn a_figure_not_ending_on_its_hub_gets_an_outro_into_it() {
        let lib = load(&figure("beats = 2\nkeys = [{ at = 1, pose = \"x\" }]\n")).unwrap();
        let k = &lib.figures[0].keys;
        assert_eq!(k.iter().map(|k| k.frame).collect::<Vec<_>>(), [0, 15, 45]);
        assert_eq!(k[2].hub.as_deref(), Some("h"));
        assert_eq!(k[2].pose.get(C::LRaise), 0.0);
        assert_eq!(lib.figures[0].beats, 3.0);
    }

    #[test]
    fn unknown_controls_name_the_figure_section_and_key() {
        let e = err(&figure("beats = 2\nkeys = [{ at = 1, l_raize = 10 }]\n"));
        assert!(
            e.contains("figure[0] (f).section[0].keys[0].l_raize") && e.contains("unknown control"),
            "{e}"
        );
    }

    #[test]
    fn out_of_range_values_say_the_range_and_meaning() {
        let e = err(&figure("beats = 2\nkeys = [{ at = 1, l_elbow = 170 }]\n"));
        assert!(
            e.contains("l_elbow = 170 is outside 0..=150 deg") && e.contains("elbow bend"),
            "{e}"
        );
    }

    #[test]
    fn keys_must_lie_inside_their_section_and_move_forward() {
        let e = err(&figure("beats = 2\nkeys = [{ at = 3, l_raise = 10 }]\n"));
        assert!(
            e.contains(".keys[0].at") && e.contains("0 < at <= 2"),
            "{e}"
        );
        let e = err(&figure("beats = 2\nkeys = [{ at = 1 }, { at = 1.01 }]\n"));
        assert!(e.contains("not after the previous key"), "{e}");
        let e = err(&figure("beats = 2\nkeys = [{ l_raise = 10 }]\n"));
        assert!(e.contains("missing `at`"), "{e}");
    }

    #[test]
    fn hubs_must_exist_be_hubs_and_be_symmetric() {
        let e = err(&figure("beats = 2\nkeys = [{ at = 1, pose = \"nope\" }]\n"));
        assert!(e.contains("no pose named `nope`"), "{e}");
        let e =
            err(&figure("beats = 2\nkeys = [{ at = 1 }]\n").replace("end = \"h\"", "end = \"x\""));
        assert!(
            e.contains("figure[0] (f).end") && e.contains("not a hub"),
            "{e}"
        );
        let e = err(&figure("beats = 2\nkeys = [{ at = 1 }]\n")
            .replace("bounce = 2", "bounce = 2\nsway = 3"));
        assert!(e.contains("pose.h") && e.contains("symmetric"), "{e}");
    }

    #[test]
    fn bad_toml_and_bad_types_are_errors_not_panics() {
        assert!(err("fps = ").contains("figures.toml"));
        let e = err(&figure(
            "beats = 2\nkeys = [{ at = 1, l_raise = \"high\" }]\n",
        ));
        assert!(
            e.contains("l_raise") && e.contains("expected a number"),
            "{e}"
        );
        let e = err(&figure(
            "beats = 2\nkeys = [{ at = 1, ease = \"sharp\" }]\n",
        ));
        assert!(e.contains("\"smooth\", \"stop\" or \"hit\""), "{e}");
        assert!(
            err(&figure("beats = 2\nkeys = [{ at = 1 }]\n").replace("bpm = 120", "bpm = 0"))
                .contains("bpm")
        );
    }
}
