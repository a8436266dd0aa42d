//! BVH motion capture: text in, a flat joint hierarchy and one block of channel values out. No I/O.
//!
//! Joints are stored in file order (a parent always comes before its children) with parent
//! indices; the motion is one `Vec<f32>` of `frames × channel_count` values, one row per frame, in
//! the order the `CHANNELS` lines declare them. Channels may be listed in any order and on any joint
//! (3 or 6 of them, or any other count of known channel names). Tabs, CRLF line ends and trailing
//! spaces are accepted; keywords are matched without regard to case.
//!
//! Every error carries the 1-based line number where the problem was seen; the loader in
//! [`crate::mocap`] adds the file name.

use glam::Vec3;

/// One channel of a joint: a translation or a rotation (degrees) about one axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    fn parse(s: &str) -> Option<Channel> {
        Some(match s.to_ascii_lowercase().as_str() {
            "xposition" => Channel::Xposition,
            "yposition" => Channel::Yposition,
            "zposition" => Channel::Zposition,
            "xrotation" => Channel::Xrotation,
            "yrotation" => Channel::Yrotation,
            "zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }

    /// True for the three rotation channels.
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The unit axis of the channel.
    pub fn axis(self) -> Vec3 {
        match self {
            Channel::Xposition | Channel::Xrotation => Vec3::X,
            Channel::Yposition | Channel::Yrotation => Vec3::Y,
            Channel::Zposition | Channel::Zrotation => Vec3::Z,
        }
    }
}

/// One joint of the hierarchy (`ROOT` or `JOINT`).
#[derive(Clone, Debug, PartialEq)]
pub struct BvhJoint {
    /// The name after `ROOT`/`JOINT` (the rest of that line).
    pub name: String,
    /// Index of the parent joint in [`Bvh::joints`]; `None` for a root.
    pub parent: Option<usize>,
    /// Offset from the parent's origin in the rest pose, file units.
    pub offset: Vec3,
    /// The joint's channels in file order.
    pub channels: Vec<Channel>,
    /// Index of this joint's first channel in a frame row.
    pub first_channel: usize,
    /// Offset of the `End Site` below this joint, if it has one.
    pub end_site: Option<Vec3>,
    /// Line of the `ROOT`/`JOINT` keyword.
    pub line: usize,
}

/// A parsed BVH file.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    /// All joints in file order; parents come before their children.
    pub joints: Vec<BvhJoint>,
    /// Values per frame (the sum of all joints' channel counts).
    pub channel_count: usize,
    /// Seconds per frame, as the header declares it (see [`Bvh::with_frame_time`]).
    pub frame_time_s: f64,
    /// Frame rows, `frames() × channel_count` values.
    pub motion: Vec<f32>,
}

impl Bvh {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.motion
            .len()
            .checked_div(self.channel_count)
            .unwrap_or(0)
    }

    /// The channel values of one frame.
    pub fn frame(&self, i: usize) -> &[f32] {
        &self.motion[i * self.channel_count..(i + 1) * self.channel_count]
    }

    /// Every frame row in order.
    pub fn frame_rows(&self) -> std::slice::ChunksExact<'_, f32> {
        self.motion.chunks_exact(self.channel_count.max(1))
    }

    /// Index of the joint with this exact name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The same clip with another frame time (for files whose header is wrong, e.g. CMU's salsa
    /// takes that declare 120 fps but are 60 fps).
    pub fn with_frame_time(mut self, frame_time_s: f64) -> Bvh {
        self.frame_time_s = frame_time_s;
        self
    }
}

/// What went wrong while parsing, and where.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("line {line}: {kind}")]
pub struct BvhError {
    /// 1-based line number.
    pub line: usize,
    pub kind: BvhErrorKind,
}

/// The kinds of BVH parse errors.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BvhErrorKind {
    #[error("expected {expected}, found `{found}`")]
    Expected {
        expected: &'static str,
        found: String,
    },
    #[error("the file ends early: expected {expected}")]
    UnexpectedEnd { expected: &'static str },
    #[error("`{found}` is not a number (expected {what})")]
    NotANumber { what: &'static str, found: String },
    #[error("unknown channel `{found}` (expected Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation)")]
    UnknownChannel { found: String },
    #[error("CHANNELS declares {declared} channels but lists {found}")]
    ChannelCount { declared: usize, found: usize },
    #[error("the hierarchy has no joints (expected `ROOT name {{ ... }}` after HIERARCHY)")]
    NoJoints,
    #[error("no joint has any CHANNELS: a clip needs at least one channel")]
    NoChannels,
    #[error("`Frames:` is 0: a clip needs at least one frame")]
    ZeroFrames,
    #[error("`Frame Time:` is {value}: it must be a positive number of seconds")]
    BadFrameTime { value: f64 },
    #[error("frame {frame} has {found} values, expected {expected} (one per channel)")]
    FrameWidth {
        frame: usize,
        expected: usize,
        found: usize,
    },
    #[error("`Frames:` declares {declared} frames but the file has {found}")]
    FrameCount { declared: usize, found: usize },
    #[error("`{value}` in frame {frame} is not a finite number")]
    BadValue { frame: usize, value: String },
}

fn err(line: usize, kind: BvhErrorKind) -> BvhError {
    BvhError { line, kind }
}

/// A whitespace-separated token and its line.
#[derive(Clone, Copy)]
struct Tok<'a> {
    text: &'a str,
    line: usize,
}

struct Tokens<'a> {
    lines: std::iter::Peekable<std::iter::Enumerate<std::str::Lines<'a>>>,
    current: std::vec::IntoIter<Tok<'a>>,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Tokens {
            lines: text.lines().enumerate().peekable(),
            current: Vec::new().into_iter(),
            last_line: 1,
        }
    }

    fn next(&mut self) -> Option<Tok<'a>> {
        loop {
            if let Some(t) = self.current.next() {
                return Some(t);
            }
            let (i, l) = self.lines.next()?;
            self.last_line = i + 1;
            self.current = l
                .split_ascii_whitespace()
                .map(|text| Tok { text, line: i + 1 })
                .collect::<Vec<_>>()
                .into_iter();
        }
    }

    /// The rest of the current line's tokens.
    fn rest_of_line(&mut self) -> Vec<Tok<'a>> {
        std::mem::take(&mut self.current).collect()
    }

    fn expect(&mut self, expected: &'static str) -> Result<Tok<'a>, BvhError> {
        self.next().ok_or(err(
            self.last_line,
            BvhErrorKind::UnexpectedEnd { expected },
        ))
    }

    fn keyword(&mut self, kw: &'static str, expected: &'static str) -> Result<Tok<'a>, BvhError> {
        let t = self.expect(expected)?;
        if t.text.eq_ignore_ascii_case(kw) {
            Ok(t)
        } else {
            Err(err(
                t.line,
                BvhErrorKind::Expected {
                    expected,
                    found: t.text.to_string(),
                },
            ))
        }
    }

    fn number<T: std::str::FromStr>(&mut self, what: &'static str) -> Result<T, BvhError> {
        let t = self.expect(what)?;
        t.text.parse().map_err(|_| {
            err(
                t.line,
                BvhErrorKind::NotANumber {
                    what,
                    found: t.text.to_string(),
                },
            )
        })
    }

    fn vec3(&mut self, what: &'static str) -> Result<Vec3, BvhError> {
        let (x, y, z) = (
            self.number::<f32>(what)?,
            self.number::<f32>(what)?,
            self.number::<f32>(what)?,
        );
        Ok(Vec3::new(x, y, z))
    }
}

/// Parses a whole BVH text.
pub fn parse_str(text: &str) -> Result<Bvh, BvhError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut toks = Tokens::new(text);
    toks.keyword("HIERARCHY", "`HIERARCHY`")?;
    let mut joints: Vec<BvhJoint> = Vec::new();
    let mut channel_count = 0usize;
    // Roots until MOTION.
    loop {
        let t = toks.expect("`ROOT` or `MOTION`")?;
        if t.text.eq_ignore_ascii_case("MOTION") {
            if joints.is_empty() {
                return Err(err(t.line, BvhErrorKind::NoJoints));
            }
            break;
        }
        if !t.text.eq_ignore_ascii_case("ROOT") {
            return Err(err(
                t.line,
                BvhErrorKind::Expected {
                    expected: "`ROOT` or `MOTION`",
                    found: t.text.into(),
                },
            ));
        }
        parse_joint(&mut toks, t.line, None, &mut joints, &mut channel_count)?;
    }
    if channel_count == 0 {
        return Err(err(toks.last_line, BvhErrorKind::NoChannels));
    }
    // MOTION header.
    toks.keyword("Frames:", "`Frames:`")?;
    let frames_line = toks.last_line;
    let frames: usize = toks.number("the number of frames after `Frames:`")?;
    if frames == 0 {
        return Err(err(frames_line, BvhErrorKind::ZeroFrames));
    }
    toks.keyword("Frame", "`Frame Time:`")?;
    toks.keyword("Time:", "`Frame Time:`")?;
    let ft_line = toks.last_line;
    let frame_time_s: f64 = toks.number("the seconds per frame after `Frame Time:`")?;
    if !(frame_time_s.is_finite() && frame_time_s > 0.0) {
        return Err(err(
            ft_line,
            BvhErrorKind::BadFrameTime {
                value: frame_time_s,
            },
        ));
    }
    let leftover = toks.rest_of_line();
    if let Some(t) = leftover.first() {
        return Err(err(
            t.line,
            BvhErrorKind::Expected {
                expected: "the end of the line after `Frame Time:`",
                found: t.text.into(),
            },
        ));
    }
    // Frame rows: one per non-empty line.
    // Every value takes at least two bytes of text: never reserve more than the text can hold.
    let mut motion = Vec::with_capacity(frames.saturating_mul(channel_count).min(text.len() / 2));
    let mut found = 0usize;
    for (i, l) in toks.lines {
        let line = i + 1;
        let start = motion.len();
        for v in l.split_ascii_whitespace() {
            let x: f32 = v.parse().map_err(|_| {
                err(
                    line,
                    BvhErrorKind::NotANumber {
                        what: "a channel value",
                        found: v.to_string(),
                    },
                )
            })?;
            if !x.is_finite() {
                return Err(err(
                    line,
                    BvhErrorKind::BadValue {
                        frame: found,
                        value: v.to_string(),
                    },
                ));
            }
            motion.push(x);
        }
        let width = motion.len() - start;
        if width == 0 {
            continue;
        }
        if found == frames {
            return Err(err(
                line,
                BvhErrorKind::FrameCount {
                    declared: frames,
                    found: found + 1,
                },
            ));
        }
        if width != channel_count {
            return Err(err(
                line,
                BvhErrorKind::FrameWidth {
                    frame: found,
                    expected: channel_count,
                    found: width,
                },
            ));
        }
        found += 1;
    }
    if found != frames {
        return Err(err(
            toks.last_line.max(text.lines().count()),
            BvhErrorKind::FrameCount {
                declared: frames,
                found,
            },
        ));
    }
    Ok(Bvh {
        joints,
        channel_count,
        frame_time_s,
        motion,
    })
}

/// Parses from a reader (reads it whole, then [`parse_str`]).
pub fn from_reader(mut r: impl std::io::Read) -> Result<Bvh, ReadError> {
    let mut s = String::new();
    r.read_to_string(&mut s)?;
    Ok(parse_str(&s)?)
}

/// An error of [`from_reader`]: reading failed, or the text is not valid BVH.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    #[error("reading BVH: {0}")]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Bvh(#[from] BvhError),
}

impl std::str::FromStr for Bvh {
    type Err = BvhError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_str(s)
    }
}

/// Parses `name { OFFSET .. CHANNELS .. (JOINT ..)* (End Site { OFFSET .. })? }` after `ROOT`/`JOINT`.
fn parse_joint(
    toks: &mut Tokens<'_>,
    line: usize,
    parent: Option<usize>,
    joints: &mut Vec<BvhJoint>,
    channel_count: &mut usize,
) -> Result<(), BvhError> {
    // Iterative with an explicit stack so a deeply nested (hostile) file cannot overflow ours.
    let mut stack: Vec<usize> = Vec::new();
    let mut pending = Some((line, parent));
    loop {
        if let Some((line, parent)) = pending.take() {
            let rest = toks.rest_of_line();
            let mut names: Vec<&str> = rest.iter().map(|t| t.text).collect();
            let brace_on_line = names.last() == Some(&"{");
            if brace_on_line {
                names.pop();
            }
            if names.is_empty() {
                return Err(err(
                    line,
                    BvhErrorKind::Expected {
                        expected: "a joint name",
                        found: "end of line".into(),
                    },
                ));
            }
            if !brace_on_line {
                toks.keyword("{", "`{`")?;
            }
            toks.keyword("OFFSET", "`OFFSET`")?;
            let offset = toks.vec3("an OFFSET coordinate")?;
            let t = toks.keyword("CHANNELS", "`CHANNELS`")?;
            let n: usize = toks.number("the number of channels after `CHANNELS`")?;
            let listed = toks.rest_of_line();
            if listed.len() != n {
                return Err(err(
                    t.line,
                    BvhErrorKind::ChannelCount {
                        declared: n,
                        found: listed.len(),
                    },
                ));
            }
            let channels = listed
                .iter()
                .map(|c| {
                    Channel::parse(c.text).ok_or(err(
                        c.line,
                        BvhErrorKind::UnknownChannel {
                            found: c.text.into(),
                        },
                    ))
                })
                .collect::<Result<Vec<_>, _>>()?;
            joints.push(BvhJoint {
                name: names.join(" "),
                parent,
                offset,
                channels,
                first_channel: *channel_count,
                end_site: None,
                line,
            });
            *channel_count += n;
            stack.push(joints.len() - 1);
        }
        let Some(&me) = stack.last() else {
            return Ok(());
        };
        let t = toks.expect("`JOINT`, `End Site` or `}`")?;
        if t.text.eq_ignore_ascii_case("JOINT") {
            pending = Some((t.line, Some(me)));
        } else if t.text.eq_ignore_ascii_case("End") {
            toks.keyword("Site", "`Site` after `End`")?;
            toks.keyword("{", "`{`")?;
            toks.keyword("OFFSET", "`OFFSET`")?;
            joints[me].end_site = Some(toks.vec3("an OFFSET coordinate")?);
            toks.keyword("}", "`}` closing the End Site")?;
        } else if t.text == "}" {
            stack.pop();
            if stack.is_empty() {
                return Ok(());
            }
        } else {
            return Err(err(
                t.line,
                BvhErrorKind::Expected {
                    expected: "`JOINT`, `End Site` or `}`",
                    found: t.text.into(),
                },
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Spine\n\t{\n\t\tOFFSET 0 1 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 1 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n0 1 0 0 0 0 10 0 0\n1 1 0 0 0 0 20 0 0\n";

    #[test]
    fn parses_a_small_file() {
        let b = parse_str(SMALL).unwrap();
        assert_eq!(b.joints.len(), 2);
        assert_eq!(b.joints[1].parent, Some(0));
        assert_eq!(b.joints[1].first_channel, 6);
        assert_eq!(b.joints[1].end_site, Some(Vec3::new(0.0, 1.0, 0.0)));
        assert_eq!(b.channel_count, 9);
        assert_eq!(b.frames(), 2);
        assert_eq!(b.frame(1)[6], 20.0);
        assert_eq!(b.frame_time_s, 0.5);
        assert_eq!(b.joints[0].channels[3], Channel::Zrotation);
    }

    #[test]
    fn tolerates_crlf_tabs_trailing_spaces_and_brace_on_the_name_line() {
        let t = SMALL
            .replace('\n', "  \r\n")
            .replace("ROOT Hips\r\n{", "ROOT Hips {");
        let b = parse_str(&t).unwrap();
        assert_eq!(b.joints[0].name, "Hips");
        assert_eq!(b.frames(), 2);
    }

    fn kind_of(text: &str) -> (usize, BvhErrorKind) {
        let e = parse_str(text).unwrap_err();
        (e.line, e.kind)
    }

    #[test]
    fn bad_input_names_the_line() {
        // Truncated: fewer rows than declared.
        let (l, k) = kind_of(&SMALL.replace("1 1 0 0 0 0 20 0 0\n", ""));
        assert_eq!(
            k,
            BvhErrorKind::FrameCount {
                declared: 2,
                found: 1
            }
        );
        assert_eq!(l, 19);
        // Wrong width.
        let (l, k) = kind_of(&SMALL.replace("1 1 0 0 0 0 20 0 0", "1 1 0 0 0 0 20 0"));
        assert_eq!(
            (l, k),
            (
                20,
                BvhErrorKind::FrameWidth {
                    frame: 1,
                    expected: 9,
                    found: 8
                }
            )
        );
        // Not a number.
        let (l, k) = kind_of(&SMALL.replace("20 0 0", "2x 0 0"));
        assert_eq!(l, 20);
        assert!(matches!(k, BvhErrorKind::NotANumber { .. }));
        // Zero frames.
        let (l, k) = kind_of(&SMALL.replace("Frames: 2", "Frames: 0"));
        assert_eq!((l, k), (17, BvhErrorKind::ZeroFrames));
        // Frame time zero or below.
        let (l, k) = kind_of(&SMALL.replace("Frame Time: 0.5", "Frame Time: -0.1"));
        assert_eq!((l, k), (18, BvhErrorKind::BadFrameTime { value: -0.1 }));
        // Unknown channel.
        let (l, k) = kind_of(&SMALL.replace("3 Zrotation Xrotation", "3 Zrotation Wrotation"));
        assert_eq!(
            (l, k),
            (
                9,
                BvhErrorKind::UnknownChannel {
                    found: "Wrotation".into()
                }
            )
        );
        // No joints.
        let (l, k) = kind_of("HIERARCHY\nMOTION\nFrames: 1\nFrame Time: 0.1\n\n");
        assert_eq!((l, k), (2, BvhErrorKind::NoJoints));
        // Truncated inside the hierarchy.
        let cut = SMALL.find("OFFSET 0 1 0").unwrap() + 10;
        let (_, k) = kind_of(&SMALL[..cut]);
        assert!(matches!(k, BvhErrorKind::UnexpectedEnd { .. }), "{k:?}");
        // Channel count mismatch.
        let (l, k) = kind_of(&SMALL.replace("CHANNELS 3", "CHANNELS 4"));
        assert_eq!(
            (l, k),
            (
                9,
                BvhErrorKind::ChannelCount {
                    declared: 4,
                    found: 3
                }
            )
        );
        // More rows than declared.
        let (l, k) = kind_of(&format!("{SMALL}1 1 0 0 0 0 20 0 0\n"));
        assert_eq!(
            (l, k),
            (
                21,
                BvhErrorKind::FrameCount {
                    declared: 2,
                    found: 3
                }
            )
        );
        // Non-finite value.
        let (_, k) = kind_of(&SMALL.replace("20 0 0", "inf 0 0"));
        assert!(matches!(k, BvhErrorKind::BadValue { frame: 1, .. }));
    }

    #[test]
    fn error_message_names_line_and_expectation() {
        let e =
            parse_str(&SMALL.replace("OFFSET 0 1 0\n\t\tCHANNELS", "OFFSET 0 one 0\n\t\tCHANNELS"))
                .unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("line 8:"), "{msg}");
        assert!(msg.contains("`one` is not a number"), "{msg}");
    }

    #[test]
    fn deep_nesting_does_not_overflow() {
        let mut s = String::from("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n");
        for i in 0..100_000 {
            s.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 0 0\nCHANNELS 0\n"));
        }
        s.push_str("MOTION\n");
        let e = parse_str(&s).unwrap_err();
        assert!(matches!(e.kind, BvhErrorKind::Expected { .. }), "{e}");
    }
}
