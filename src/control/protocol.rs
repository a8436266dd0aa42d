//! The wire format of the control socket, pure: one JSON object per line in each direction.
//!
//! Requests: `{"id": ANY, "cmd": "play", "routine": "NAME"}` or `{"id": ANY, "cmd": "play", "spec":
//! {"song": "NAME", ...}}` (a dance given by its fields, [`DanceRequest`]), and `stop`, `estop`,
//! `status`, `list`, `subscribe` (no arguments). Replies echo the request's `id`:
//! `{"id": ..., "ok": true, ...fields}` or `{"id": ..., "ok": false, "error": {"code", "message"}}`.
//! Events (after `subscribe`): `{"event": "started"|"finished"|"stopped"|"fault", "routine", "music_s", ...}`.
//! See `docs/protocol.md`.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// The longest request line accepted, in bytes (without the newline).
pub const MAX_LINE: usize = 64 * 1024;

/// A command from an operator.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Dance a configured routine.
    Play { routine: String },
    /// Prepare the dance these fields describe, then dance it.
    PlaySpec { spec: Box<DanceRequest> },
    /// Ramp to rest now.
    Stop,
    /// Emergency stop: hold or torque off within one tick.
    Estop,
    /// State, routine, music position and statistics.
    Status,
    /// The configured routines.
    List,
    /// Send events on this connection from now on.
    Subscribe,
}

/// A dance given on the socket by its fields: those of a routine file (see
/// [`crate::dance::RawDanceSpec`] for their meanings and defaults), the robot excepted — the daemon
/// dances the robot it was started with. Songs, beats files and libraries are names inside the
/// daemon's configured folders.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DanceRequest {
    /// The song, a name inside `songs_dir`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub song: Option<String>,
    /// Beat times to use instead of tracking them, a name inside `songs_dir`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beats: Option<String>,
    /// `default` or `paper`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beat_method: Option<String>,
    /// The tempo range of the tracker, `LO-HI` in BPM.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bpm_range: Option<String>,
    /// The motion library, a name inside `libraries_dir` (default `library`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub library: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fps: Option<f64>,
    /// `greedy`, `probabilistic` or `genetic`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub algorithm: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// `stance`, `mocap` or `dance`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub legs: Option<String>,
}

/// The daemon's state, in every reply that reports one (`status`, `play`, `stop`, `estop`,
/// `list`), from `danced serve` and from the main job alike: one enum, serialized one way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum State {
    /// Bringing the robot to rest after the daemon started, or reading the present pose before a
    /// dance.
    #[default]
    Starting,
    /// Preparing a dance given by its spec (beats, plan, trajectory) before it starts.
    Preparing,
    /// At rest, ready for a `play`.
    Idle,
    /// A `play` waits for the running dance to ramp to rest (`while_playing = "replace"`).
    Queued,
    /// Ramping from the present pose to the dance's first pose.
    RampIn,
    /// Dancing to the music.
    Dancing,
    /// Ramping to rest (the song ended, or a `stop`).
    RampOut,
    /// A `stop` was taken: the dance ramps to rest.
    Stopping,
    /// The dance is over, at rest.
    Done,
    /// Stopped by an e-stop (holding, or torque off).
    Estopped,
    /// Stopped by a fault, or a dance could not start.
    Faulted,
}

impl State {
    /// The state as it appears on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            State::Starting => "starting",
            State::Preparing => "preparing",
            State::Idle => "idle",
            State::Queued => "queued",
            State::RampIn => "ramp-in",
            State::Dancing => "dancing",
            State::RampOut => "ramp-out",
            State::Stopping => "stopping",
            State::Done => "done",
            State::Estopped => "estopped",
            State::Faulted => "faulted",
        }
    }

    /// The state of a running scheduler.
    pub fn of_phase(p: crate::scheduler::Phase) -> State {
        use crate::scheduler::Phase;
        match p {
            Phase::Starting => State::Starting,
            Phase::RampIn => State::RampIn,
            Phase::Dancing => State::Dancing,
            Phase::RampOut => State::RampOut,
            Phase::Done => State::Done,
            Phase::EStopped => State::Estopped,
            _ => State::Faulted,
        }
    }
}

impl std::fmt::Display for State {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The running dance's counters in a `status` reply.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveStats {
    pub ticks: u64,
    pub late_ticks: u64,
    pub bus_errors: u64,
    pub frames_sent: u64,
}

/// The reply to `status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusReply {
    pub state: State,
    /// The routine dancing now.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub routine: Option<String>,
    /// The song (file name) of the dance being prepared or danced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub song: Option<String>,
    /// Music position of the running dance, seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub music_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stats: Option<LiveStats>,
    /// How the last dance ended (its report and routine), `null` before the first.
    #[serde(default)]
    pub last: Option<Value>,
}

/// The reply to `play`, `stop` and `estop`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateReply {
    pub state: State,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub routine: Option<String>,
    /// The routine a `play` replaces (`while_playing = "replace"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replacing: Option<String>,
    /// The song (file name) of the dance concerned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub song: Option<String>,
    /// The song of a preparation a `stop` or `estop` cancelled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancelled: Option<String>,
}

/// One routine in a `list` reply.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoutineInfo {
    pub name: String,
    /// The song's file name.
    pub song: Option<String>,
    pub algorithm: String,
    pub seed: u64,
    /// Length of the planned dance, seconds (`null` when it could not be planned).
    pub duration_s: Option<f64>,
    /// `ready`, `dancing`, or `error: ...` (why it could not be planned).
    pub state: String,
}

/// The reply to `list`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListReply {
    pub routines: Vec<RoutineInfo>,
}

/// A reply body as the value [`ok_reply`] takes.
pub fn body<T: Serialize>(reply: &T) -> Value {
    serde_json::to_value(reply).unwrap_or(Value::Null)
}

/// A parsed request.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// Echoed in the reply (any JSON value; `null` when absent).
    pub id: Value,
    pub command: Command,
}

/// Machine-readable error codes in replies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ErrorCode {
    /// The line is not a JSON object.
    InvalidJson,
    /// The object has no `cmd`, or one this daemon does not know.
    UnknownCommand,
    /// A field is missing or of the wrong type.
    BadRequest,
    /// The line is longer than [`MAX_LINE`].
    LineTooLong,
    /// `play` names a routine that is not configured.
    UnknownRoutine,
    /// `play` while a dance runs (the daemon refuses rather than replace).
    Busy,
    /// The daemon cannot do it now (e.g. after a fault, or still planning).
    Unavailable,
    /// Anything else that went wrong inside the daemon.
    Internal,
}

impl ErrorCode {
    /// The code as it appears on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorCode::InvalidJson => "invalid_json",
            ErrorCode::UnknownCommand => "unknown_command",
            ErrorCode::BadRequest => "bad_request",
            ErrorCode::LineTooLong => "line_too_long",
            ErrorCode::UnknownRoutine => "unknown_routine",
            ErrorCode::Busy => "busy",
            ErrorCode::Unavailable => "unavailable",
            ErrorCode::Internal => "internal",
        }
    }
}

/// A request that could not be served: the code and a message for a person.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}: {message}", code.as_str())]
pub struct CtlError {
    pub code: ErrorCode,
    pub message: String,
}

impl CtlError {
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        CtlError {
            code,
            message: message.into(),
        }
    }
}

/// Parses one request line. On error, returns the request's `id` when it could be read, so the
/// reply can still echo it.
pub fn parse_request(line: &str) -> Result<Request, (Value, CtlError)> {
    let value: Value = serde_json::from_str(line).map_err(|e| {
        (
            Value::Null,
            CtlError::new(ErrorCode::InvalidJson, format!("not JSON: {e}")),
        )
    })?;
    let Value::Object(obj) = value else {
        return Err((
            Value::Null,
            CtlError::new(ErrorCode::InvalidJson, "expected a JSON object"),
        ));
    };
    let id = obj.get("id").cloned().unwrap_or(Value::Null);
    let fail = |code, msg: String| Err((id.clone(), CtlError::new(code, msg)));
    let cmd = match obj.get("cmd") {
        Some(Value::String(s)) => s.as_str(),
        Some(_) => return fail(ErrorCode::BadRequest, "field `cmd` must be a string".into()),
        None => return fail(ErrorCode::UnknownCommand, "missing field `cmd`".into()),
    };
    let command = match cmd {
        "play" => match (obj.get("routine"), obj.get("spec")) {
            (Some(_), Some(_)) => {
                return fail(
                    ErrorCode::BadRequest,
                    "`play` takes a field `routine` or a field `spec`, not both".into(),
                )
            }
            (Some(Value::String(r)), None) if !r.is_empty() => {
                Command::Play { routine: r.clone() }
            }
            (Some(_), None) => {
                return fail(
                    ErrorCode::BadRequest,
                    "field `routine` must be a non-empty string".into(),
                )
            }
            (None, Some(spec)) => match dance_request(spec) {
                Ok(spec) => Command::PlaySpec {
                    spec: Box::new(spec),
                },
                Err(m) => return fail(ErrorCode::BadRequest, m),
            },
            (None, None) => {
                return fail(
                    ErrorCode::BadRequest,
                    "`play` needs a field `routine` (a configured routine) or `spec` (a dance: song, library, ...)".into(),
                )
            }
        },
        "stop" => Command::Stop,
        "estop" => Command::Estop,
        "status" => Command::Status,
        "list" => Command::List,
        "subscribe" => Command::Subscribe,
        other => {
            return fail(
                ErrorCode::UnknownCommand,
                format!(
                    "unknown command `{}` (expected play, stop, estop, status, list or subscribe)",
                    truncate(other, 64)
                ),
            )
        }
    };
    Ok(Request { id, command })
}

/// The `spec` of a `play`: an object of [`DanceRequest`]'s fields, each of its type.
fn dance_request(spec: &Value) -> Result<DanceRequest, String> {
    let Value::Object(fields) = spec else {
        return Err(
            "field `spec` must be an object of a dance's fields (song, library, ...)".into(),
        );
    };
    if fields.contains_key("robot") {
        return Err("`spec.robot`: the daemon dances the robot it was started with; a spec cannot name another".into());
    }
    if fields.contains_key("synth") {
        return Err("`spec.synth`: the daemon's synthesizer options are its configuration's `[synth]`; a spec cannot name others".into());
    }
    // Field by field, so that a value of the wrong type is named by its field.
    for (k, v) in fields {
        let one = Value::Object(Map::from_iter([(k.clone(), v.clone())]));
        if let Err(e) = serde_json::from_value::<DanceRequest>(one) {
            let m = e.to_string();
            return Err(format!("`spec.{}`: {}", truncate(k, 64), truncate(&m, 200)));
        }
    }
    serde_json::from_value(spec.clone()).map_err(|e| {
        let m = e.to_string();
        format!("`spec`: {}", truncate(&m, 200))
    })
}

/// Serialises a request (what `dancectl` sends).
pub fn request_line(id: u64, command: &Command) -> String {
    let mut m = Map::new();
    m.insert("id".into(), Value::from(id));
    let (cmd, routine) = match command {
        Command::Play { routine } => ("play", Some(routine)),
        Command::PlaySpec { spec } => {
            m.insert("cmd".into(), Value::from("play"));
            m.insert("spec".into(), body(spec));
            return Value::Object(m).to_string();
        }
        Command::Stop => ("stop", None),
        Command::Estop => ("estop", None),
        Command::Status => ("status", None),
        Command::List => ("list", None),
        Command::Subscribe => ("subscribe", None),
    };
    m.insert("cmd".into(), Value::from(cmd));
    if let Some(r) = routine {
        m.insert("routine".into(), Value::from(r.as_str()));
    }
    Value::Object(m).to_string()
}

/// A success reply: `{"id", "ok": true}` plus the fields of `body` (which must be an object or null).
pub fn ok_reply(id: &Value, body: Value) -> String {
    let mut m = Map::new();
    m.insert("id".into(), id.clone());
    m.insert("ok".into(), Value::Bool(true));
    if let Value::Object(fields) = body {
        for (k, v) in fields {
            if k != "id" && k != "ok" {
                m.insert(k, v);
            }
        }
    }
    Value::Object(m).to_string()
}

/// An error reply.
pub fn err_reply(id: &Value, err: &CtlError) -> String {
    serde_json::json!({
        "id": id,
        "ok": false,
        "error": {"code": err.code.as_str(), "message": err.message},
    })
    .to_string()
}

/// What the daemon tells subscribers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// `started`, `finished`, `stopped`, `estop` or `fault`.
    pub event: String,
    /// The routine concerned, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub routine: Option<String>,
    /// The song (file name) of the dance concerned, if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub song: Option<String>,
    /// Music time at the event, seconds.
    pub music_s: f64,
    /// A message for a person (faults).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

fn truncate(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parses_every_command() {
        let r = parse_request(r#"{"id": 7, "cmd": "play", "routine": "salsa"}"#).unwrap();
        assert_eq!(r.id, Value::from(7));
        assert_eq!(
            r.command,
            Command::Play {
                routine: "salsa".into()
            }
        );
        for (name, c) in [
            ("stop", Command::Stop),
            ("estop", Command::Estop),
            ("status", Command::Status),
            ("list", Command::List),
            ("subscribe", Command::Subscribe),
        ] {
            let r = parse_request(&format!(r#"{{"id":"a","cmd":"{name}"}}"#)).unwrap();
            assert_eq!(r.command, c);
            assert_eq!(r.id, Value::from("a"));
        }
    }

    #[test]
    fn errors_name_the_problem_and_keep_the_id() {
        let (id, e) = parse_request("{nope").unwrap_err();
        assert_eq!((id, e.code), (Value::Null, ErrorCode::InvalidJson));
        let (_, e) = parse_request("[1,2]").unwrap_err();
        assert_eq!(e.code, ErrorCode::InvalidJson);
        let (id, e) = parse_request(r#"{"id":3,"cmd":"dance"}"#).unwrap_err();
        assert_eq!((id, e.code), (Value::from(3), ErrorCode::UnknownCommand));
        assert!(e.message.contains("dance"));
        let (_, e) = parse_request(r#"{"id":3,"cmd":"play"}"#).unwrap_err();
        assert_eq!(e.code, ErrorCode::BadRequest);
        let (_, e) = parse_request(r#"{"id":3,"cmd":"play","routine":5}"#).unwrap_err();
        assert_eq!(e.code, ErrorCode::BadRequest);
        let (_, e) = parse_request(r#"{"id":3}"#).unwrap_err();
        assert_eq!(e.code, ErrorCode::UnknownCommand);
    }

    #[test]
    fn replies_echo_the_id() {
        let ok: Value = serde_json::from_str(&ok_reply(
            &Value::from("x"),
            serde_json::json!({"state": "idle"}),
        ))
        .unwrap();
        assert_eq!(
            ok,
            serde_json::json!({"id": "x", "ok": true, "state": "idle"})
        );
        let err: Value = serde_json::from_str(&err_reply(
            &Value::from(1),
            &CtlError::new(ErrorCode::Busy, "dancing"),
        ))
        .unwrap();
        assert_eq!(
            err,
            serde_json::json!({"id": 1, "ok": false, "error": {"code": "busy", "message": "dancing"}})
        );
    }

    #[test]
    fn request_lines_round_trip() {
        for c in [
            Command::Play {
                routine: "a b".into(),
            },
            Command::Stop,
            Command::Estop,
            Command::Status,
            Command::List,
            Command::Subscribe,
        ] {
            let r = parse_request(&request_line(42, &c)).unwrap();
            assert_eq!(r.command, c);
            assert_eq!(r.id, Value::from(42));
        }
    }

    fn full_spec() -> DanceRequest {
        DanceRequest {
            song: Some("demo.wav".into()),
            beats: Some("demo.beats".into()),
            beat_method: Some("paper".into()),
            bpm_range: Some("80-100".into()),
            library: Some("library".into()),
            fps: Some(29.97),
            algorithm: Some("greedy".into()),
            seed: Some(u64::MAX),
            legs: Some("stance".into()),
        }
    }

    #[test]
    fn a_play_with_a_spec_round_trips() {
        for spec in [
            full_spec(),
            DanceRequest {
                song: Some("é ü.wav".into()),
                ..DanceRequest::default()
            },
        ] {
            let c = Command::PlaySpec {
                spec: Box::new(spec),
            };
            let line = request_line(9, &c);
            let v: Value = serde_json::from_str(&line).unwrap();
            assert_eq!(v["cmd"], "play");
            assert!(v.get("routine").is_none(), "{line}");
            let r = parse_request(&line).unwrap();
            assert_eq!(r.command, c, "{line}");
            assert_eq!(r.id, Value::from(9));
        }
        let r = parse_request(
            r#"{"id":1,"cmd":"play","spec":{"song":"demo.wav","bpm_range":"80-100","seed":3}}"#,
        )
        .unwrap();
        assert_eq!(
            r.command,
            Command::PlaySpec {
                spec: Box::new(DanceRequest {
                    song: Some("demo.wav".into()),
                    bpm_range: Some("80-100".into()),
                    seed: Some(3),
                    ..DanceRequest::default()
                })
            }
        );
    }

    #[test]
    fn a_bad_spec_is_refused_by_its_field() {
        for (line, words) in [
            (
                r#"{"id":1,"cmd":"play","spec":{"song":"a.wav","tempo":5}}"#,
                &["unknown field `tempo`", "expected one of", "`song`"][..],
            ),
            (
                r#"{"id":1,"cmd":"play","spec":{"song":"a.wav","seed":-1}}"#,
                &["`spec.seed`", "u64"][..],
            ),
            (
                r#"{"id":1,"cmd":"play","spec":{"song":5}}"#,
                &["`spec.song`", "expected a string"][..],
            ),
            (
                r#"{"id":1,"cmd":"play","spec":{"song":"a.wav","robot":"robots/x.toml"}}"#,
                &["`spec.robot`", "robot it was started with"][..],
            ),
            (
                r#"{"id":1,"cmd":"play","spec":"a.wav"}"#,
                &["`spec`", "object"][..],
            ),
            (
                r#"{"id":1,"cmd":"play","routine":"demo","spec":{}}"#,
                &["not both"][..],
            ),
        ] {
            let (id, e) = parse_request(line).unwrap_err();
            assert_eq!(
                (id, e.code),
                (Value::from(1), ErrorCode::BadRequest),
                "{line}"
            );
            for w in words {
                assert!(e.message.contains(w), "{line}: {}", e.message);
            }
        }
    }

    proptest! {
        #[test]
        fn never_panics_on_any_line(s in ".{0,200}") {
            let _ = parse_request(&s);
        }
    }
}
