//! `danced serve` as operators use it: the built daemon on fake servos behind a pseudo-terminal,
//! driven by the built `dancectl`, checking what the servos received.

use danced::bus::fake::FakeServoSet;
use danced::robot::Protocol;
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const DANCED: &str = env!("CARGO_BIN_EXE_danced");
const DANCECTL: &str = env!("CARGO_BIN_EXE_dancectl");

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A 120 BPM click track with a bass thump, `secs` long.
fn click_song(path: &Path, secs: f64) {
    let sr = 22050u32;
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: sr,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    let n = (secs * sr as f64) as usize;
    for i in 0..n {
        let t = i as f64 / sr as f64;
        let since = t % 0.5;
        let env = (-since * 30.0).exp();
        let s = env
            * ((2.0 * std::f64::consts::PI * 60.0 * since).sin() * 0.7
                + (i as f64 * 0.9).sin() * 0.2 * (-since * 200.0).exp());
        w.write_sample((s * 20000.0) as i16).unwrap();
    }
    w.finalize().unwrap();
}

struct Daemon {
    child: Child,
    socket: PathBuf,
    _dir: tempfile::TempDir,
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A config with one routine `short` (a 6 s song, four clips of the default library, greedy), the
/// demo song and a file named like a song that is not one beside it.
fn start(port: &Path, extra_routine: Option<&str>) -> Daemon {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    for d in ["songs", "libs/small", "routines"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
    }
    click_song(&root.join("songs/click.wav"), 6.0);
    std::fs::copy(
        repo().join("config/songs/demo.wav"),
        root.join("songs/demo.wav"),
    )
    .unwrap();
    std::fs::write(
        root.join("songs/broken.wav"),
        b"RIFF, but not a song at all",
    )
    .unwrap();
    let lib = repo().join("config/library");
    let mut bvhs: Vec<PathBuf> = std::fs::read_dir(&lib)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    bvhs.sort();
    for p in bvhs.iter().take(4) {
        std::fs::copy(p, root.join("libs/small").join(p.file_name().unwrap())).unwrap();
    }
    if lib.join("library.toml").exists() {
        std::fs::copy(
            lib.join("library.toml"),
            root.join("libs/small/library.toml"),
        )
        .unwrap();
    }
    std::fs::write(
        root.join("danced.toml"),
        format!(
            "robot = \"{}\"\nsongs_dir = \"songs\"\nlibraries_dir = \"libs\"\nroutines_dir = \"routines\"\n",
            repo().join("robots/humanoid.toml").display()
        ),
    )
    .unwrap();
    std::fs::write(
        root.join("routines/short.toml"),
        "song = \"click.wav\"\nlibrary = \"small\"\nalgorithm = \"greedy\"\n",
    )
    .unwrap();
    if let Some(text) = extra_routine {
        std::fs::write(root.join("routines/extra.toml"), text).unwrap();
    }
    let socket = root.join("run/danced.sock");
    let child = Command::new(DANCED)
        .args(["serve", "--clock", "wall", "--config"])
        .arg(root.join("danced.toml"))
        .arg("--port")
        .arg(port)
        .arg("--socket")
        .arg(&socket)
        .arg("--cache-dir")
        .arg(root.join("cache"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(root.join("stderr.log")).unwrap())
        .spawn()
        .unwrap();
    Daemon {
        child,
        socket,
        _dir: dir,
    }
}

fn ctl(d: &Daemon, args: &[&str]) -> Output {
    Command::new(DANCECTL)
        .arg("--socket")
        .arg(&d.socket)
        .args(args)
        .output()
        .unwrap()
}

fn ctl_json(d: &Daemon, args: &[&str]) -> Value {
    let mut a = vec!["--json"];
    a.extend_from_slice(args);
    let out = ctl(d, &a);
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

fn wait_for(what: &str, secs: u64, mut f: impl FnMut() -> bool) {
    let t = Instant::now();
    while !f() {
        assert!(
            t.elapsed() < Duration::from_secs(secs),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn goals_after(set: &FakeServoSet, t: Duration) -> usize {
    set.goals().iter().filter(|g| g.at > t).count()
}

#[test]
fn operators_drive_the_daemon_and_the_servos_obey() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=20);
    let robot = danced::robot::load(repo().join("robots/humanoid.toml")).unwrap();
    let rest: Vec<(u8, i32)> = robot
        .joints
        .iter()
        .map(|j| (j.id, j.to_ticks(j.rest_rad)))
        .collect();
    let tick = Duration::from_secs_f64(1.0 / robot.tick_hz);
    let (pty, _server) = set.open_pty().unwrap();
    let mut d = start(&pty, None);
    let sock = d.socket.clone();
    wait_for("the socket", 600, || UnixStream::connect(&sock).is_ok());

    // The socket is private to the daemon's user and group.
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(
        std::fs::metadata(&sock).unwrap().permissions().mode() & 0o777,
        0o660
    );

    // Idle: it brought the servos to rest and holds them.
    wait_for("idle", 60, || ctl_json(&d, &["status"])["state"] == "idle");
    for (id, ticks) in &rest {
        assert_eq!(set.goal(*id), Some(*ticks), "servo {id} not at rest");
        assert_eq!(set.torque(*id), Some(true));
    }

    let list = ctl_json(&d, &["list"]);
    assert_eq!(list["routines"][0]["name"], "short");
    assert_eq!(list["routines"][0]["state"], "ready");

    // A routine that does not exist: a clear error, exit 1, and the daemon lives on.
    let out = ctl(&d, &["play", "nope"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown_routine"));

    // Garbage on the socket gets an error reply; the same connection still works.
    {
        let s = UnixStream::connect(&sock).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut w = s.try_clone().unwrap();
        let mut r = BufReader::new(s);
        w.write_all(b"{{{ not json\n{\"id\": 7, \"cmd\": \"status\"}\n")
            .unwrap();
        let mut l = String::new();
        r.read_line(&mut l).unwrap();
        assert!(l.contains("invalid_json"), "{l}");
        l.clear();
        r.read_line(&mut l).unwrap();
        assert!(l.contains("\"id\":7") && l.contains("\"ok\":true"), "{l}");
    }

    // E-stop during the ramp-in: no goal reaches the servos two ticks after the reply.
    let before = set.goals().len();
    assert_eq!(ctl_json(&d, &["play", "short"])["ok"], true);
    wait_for("the ramp-in", 30, || set.goals().len() > before + 40);
    let busy = ctl(&d, &["play", "short"]);
    assert!(
        String::from_utf8_lossy(&busy.stderr).contains("busy"),
        "a second play while dancing must be refused"
    );
    assert_eq!(ctl_json(&d, &["estop"])["ok"], true);
    let t_reply = set.now();
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        goals_after(&set, t_reply + 2 * tick),
        0,
        "goals after the e-stop"
    );
    let st = ctl_json(&d, &["status"]);
    assert_eq!(st["state"], "estopped");
    assert_eq!(st["last"]["outcome"], "e-stopped");

    // Play again, dance a little, stop: it ramps to rest and the servos end at rest.
    let mut watcher = UnixStream::connect(&sock).unwrap();
    watcher
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    watcher
        .write_all(b"{\"id\":1,\"cmd\":\"subscribe\"}\n")
        .unwrap();
    let mut events = BufReader::new(watcher.try_clone().unwrap());
    let mut l = String::new();
    events.read_line(&mut l).unwrap();
    assert!(l.contains("subscribed"), "{l}");
    assert_eq!(ctl_json(&d, &["play", "short"])["ok"], true);
    wait_for("dancing", 30, || {
        ctl_json(&d, &["status"])["state"] == "dancing"
    });
    let st = ctl_json(&d, &["status"]);
    assert_eq!(st["routine"], "short");
    // the dance starts one look-ahead (latency plus the servos' tracking lag, under 0.1 s) before
    // the music's zero
    assert!(st["music_s"].as_f64().unwrap() > -0.1, "{st}");
    l.clear();
    events.read_line(&mut l).unwrap();
    assert!(l.contains("\"started\"") && l.contains("short"), "{l}");
    assert_eq!(ctl_json(&d, &["stop"])["ok"], true);
    wait_for("idle after the stop", 30, || {
        ctl_json(&d, &["status"])["state"] == "idle"
    });
    l.clear();
    events.read_line(&mut l).unwrap();
    assert!(l.contains("\"stopped\""), "{l}");
    for (id, ticks) in &rest {
        assert_eq!(
            set.goal(*id),
            Some(*ticks),
            "servo {id} did not end at rest"
        );
    }

    // A dance that fails to start (a servo that does not answer) leaves the daemon usable: once
    // the servo answers again, the next `play` dances on the same buses.
    set.set_fault(5, danced::bus::fake::Fault::Silent);
    assert_eq!(ctl_json(&d, &["play", "short"])["ok"], true);
    wait_for("the failed start", 60, || {
        ctl_json(&d, &["status"])["state"] == "faulted"
    });
    set.set_fault(5, danced::bus::fake::Fault::None);
    let before = set.goals().len();
    assert_eq!(ctl_json(&d, &["play", "short"])["ok"], true);
    wait_for("dancing after the failed start", 30, || {
        ctl_json(&d, &["status"])["state"] == "dancing"
    });
    assert!(set.goals().len() > before, "goals reach the servos again");
    assert_eq!(ctl_json(&d, &["stop"])["ok"], true);
    wait_for("idle after the second stop", 30, || {
        ctl_json(&d, &["status"])["state"] == "idle"
    });

    // SIGTERM: a clean exit, the socket removed.
    unsafe { libc::kill(d.child.id() as i32, libc::SIGTERM) };
    let t = Instant::now();
    let status = loop {
        if let Some(s) = d.child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "the daemon did not exit on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status}");
    assert!(!sock.exists(), "the socket file was left behind");
}

/// One request line on a fresh connection, its reply.
fn request(sock: &Path, line: &str) -> Value {
    let s = UnixStream::connect(sock).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut w = s.try_clone().unwrap();
    writeln!(w, "{line}").unwrap();
    let mut l = String::new();
    BufReader::new(s).read_line(&mut l).unwrap();
    serde_json::from_str(&l).unwrap_or_else(|e| panic!("{e}: {l}"))
}

/// Every goal after `t` within its joint's limits, and no servo moved faster than its speed limit
/// between two goals; returns how many goals were checked. `stats` is the run's report
/// (`status`'s `last.stats`): the scheduler sends the pose at the music time a tick starts, so
/// two goals to a servo are a tick apart plus how late the second tick started (at most the
/// run's largest jitter), plus a tick for each deadline passed over or goal left out.
fn goals_within_limits(
    set: &FakeServoSet,
    robot: &danced::robot::Robot,
    t: Duration,
    stats: &Value,
) -> usize {
    let count = |k: &str| {
        stats[k]
            .as_u64()
            .unwrap_or_else(|| panic!("{k} in {stats}"))
    };
    let late_s = stats["jitter_max_ms"].as_f64().expect("jitter_max_ms") / 1000.0;
    let gap_s =
        (1 + count("skipped_ticks") + count("skipped_goals")) as f64 / robot.tick_hz + late_s;
    let mut last: std::collections::HashMap<u8, f64> = std::collections::HashMap::new();
    let mut n = 0;
    for g in set.goals().iter().filter(|g| g.at > t) {
        let j = robot.joints.iter().find(|j| j.id == g.id).unwrap();
        let one_tick = (j.from_ticks(j.to_ticks(0.0) + 1) - j.from_ticks(j.to_ticks(0.0))).abs();
        let rad = j.from_ticks(g.goal);
        assert!(
            rad >= j.min_rad - one_tick && rad <= j.max_rad + one_tick,
            "{}: goal {rad:.4} rad outside [{}, {}]",
            j.name,
            j.min_rad,
            j.max_rad
        );
        if let Some(prev) = last.insert(g.id, rad) {
            let step = j.max_speed_rad_s * gap_s;
            assert!(
                (rad - prev).abs() <= step + 2.0 * one_tick,
                "{}: {:.4} rad between two goals, over its speed limit's {step:.4} in {:.1} ms",
                j.name,
                (rad - prev).abs(),
                gap_s * 1000.0
            );
        }
        n += 1;
    }
    n
}

#[test]
fn a_dance_given_by_its_spec_is_prepared_off_the_socket_then_danced() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=20);
    let robot = danced::robot::load(repo().join("robots/humanoid.toml")).unwrap();
    let (pty, _server) = set.open_pty().unwrap();
    let d = start(&pty, None);
    let sock = d.socket.clone();
    wait_for("the socket", 600, || UnixStream::connect(&sock).is_ok());
    wait_for("idle", 60, || ctl_json(&d, &["status"])["state"] == "idle");

    // An e-stop while the dance is being prepared calls the preparation off: it never dances.
    let r = ctl_json(
        &d,
        &[
            "play",
            "--song",
            "demo.wav",
            "--library",
            "small",
            "--bpm-range",
            "90-130",
        ],
    );
    assert_eq!(
        (&r["ok"], &r["state"], &r["song"]),
        (
            &Value::Bool(true),
            &Value::from("preparing"),
            &Value::from("demo.wav")
        ),
        "{r}"
    );
    // the other requests are answered while it prepares
    let st = ctl_json(&d, &["status"]);
    assert_eq!(
        (&st["state"], &st["song"]),
        (&Value::from("preparing"), &Value::from("demo.wav")),
        "{st}"
    );
    let busy = ctl(&d, &["play", "short"]);
    assert!(
        String::from_utf8_lossy(&busy.stderr).contains("busy"),
        "a play while preparing is refused"
    );
    let e = ctl_json(&d, &["estop"]);
    assert_eq!(
        (&e["state"], &e["cancelled"]),
        (&Value::from("estopped"), &Value::from("demo.wav")),
        "{e}"
    );
    let t_estop = set.now();

    // Bad specs: an error naming the field and what was expected; the daemon lives on.
    for (args, words) in [
        (
            &["play", "--song", "nope.wav", "--library", "small"][..],
            &["`spec.song`", "not a file"][..],
        ),
        (
            &["play", "--library", "small", "--seed", "3"][..],
            &["`spec.song`", "expected a song"][..],
        ),
        (
            &["play", "--song", "broken.wav", "--library", "small"][..],
            &["`spec.song`", "not a recognised audio file"][..],
        ),
        (
            &["play", "--song", "../danced.toml", "--library", "small"][..],
            &["`spec.song`", "no `..`"][..],
        ),
        (
            &[
                "play",
                "--song",
                "demo.wav",
                "--library",
                "small",
                "--bpm-range",
                "100-80",
            ][..],
            &["`spec.bpm_range`"][..],
        ),
        (
            &["play", "--song", "demo.wav", "--library", "nolib"][..],
            &["`spec.library`", "not a folder"][..],
        ),
        (
            &[
                "play",
                "--song",
                "demo.wav",
                "--library",
                "small",
                "--algorithm",
                "best",
            ][..],
            &["`spec.algorithm`", "greedy"][..],
        ),
    ] {
        let out = ctl(&d, args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("bad_request"), "{args:?}: {err}");
        for w in words {
            assert!(err.contains(w), "{args:?}: {err}");
        }
    }
    for (line, words) in [
        (
            r#"{"id":1,"cmd":"play","spec":{"song":"demo.wav","tempo":120}}"#,
            &["unknown field `tempo`", "expected one of"][..],
        ),
        (
            r#"{"id":2,"cmd":"play","spec":{"song":"demo.wav","robot":"robots/arm.toml"}}"#,
            &["`spec.robot`"][..],
        ),
        (
            r#"{"id":3,"cmd":"play","spec":{"song":"demo.wav","seed":"x"}}"#,
            &["`spec.seed`"][..],
        ),
    ] {
        let r = request(&sock, line);
        assert_eq!(
            (&r["ok"], &r["error"]["code"]),
            (&Value::Bool(false), &Value::from("bad_request")),
            "{r}"
        );
        let m = r["error"]["message"].as_str().unwrap();
        for w in words {
            assert!(m.contains(w), "{line}: {m}");
        }
    }
    let st = ctl_json(&d, &["status"]);
    assert_eq!(
        st["state"], "estopped",
        "the cancelled preparation did not start: {st}"
    );
    assert_eq!(goals_after(&set, t_estop), 0, "goals after the e-stop");

    // A routine plays after all that.
    assert_eq!(ctl_json(&d, &["play", "short"])["ok"], true);
    wait_for("the routine dancing", 30, || {
        ctl_json(&d, &["status"])["state"] == "dancing"
    });
    assert_eq!(ctl_json(&d, &["stop"])["ok"], true);
    wait_for("idle after the routine", 30, || {
        ctl_json(&d, &["status"])["state"] == "idle"
    });

    // The demo song by its spec: prepared, then danced on the same buses within the limits.
    let t0 = set.now();
    let r = ctl_json(
        &d,
        &[
            "play",
            "--song",
            "demo.wav",
            "--library",
            "small",
            "--algorithm",
            "greedy",
        ],
    );
    assert_eq!(r["state"], "preparing", "{r}");
    wait_for("the dance of the spec", 600, || {
        let st = ctl_json(&d, &["status"]);
        assert_ne!(st["last"]["outcome"], "not-prepared", "{st}");
        st["state"] == "dancing"
    });
    let st = ctl_json(&d, &["status"]);
    assert_eq!(st["song"], "demo.wav", "{st}");
    assert!(st.get("routine").is_none(), "{st}");
    assert!(
        st["duration_s"].as_f64().unwrap() > 45.0,
        "the whole demo song: {st}"
    );
    let list = ctl_json(&d, &["list"]);
    assert_eq!(list["routines"].as_array().unwrap().len(), 1, "{list}");
    assert_eq!(list["routines"][0]["name"], "short");
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(ctl_json(&d, &["stop"])["ok"], true);
    wait_for("idle after the spec's dance", 30, || {
        ctl_json(&d, &["status"])["state"] == "idle"
    });
    let st = ctl_json(&d, &["status"]);
    assert_eq!(
        (&st["last"]["song"], &st["last"]["outcome"]),
        (&Value::from("demo.wav"), &Value::from("stopped")),
        "{st}"
    );
    let n = goals_within_limits(&set, &robot, t0, &st["last"]["stats"]);
    assert!(n > 20 * 50, "the dance reached the servos: {n} goals");
}

#[test]
fn a_routine_that_escapes_its_folder_is_refused_at_start() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=20);
    let (pty, _server) = set.open_pty().unwrap();
    let mut d = start(
        &pty,
        Some("song = \"../danced.toml\"\nlibrary = \"small\"\n"),
    );
    let status = d.child.wait().unwrap();
    assert!(!status.success());
    let err = std::fs::read_to_string(d._dir.path().join("stderr.log")).unwrap();
    assert!(
        err.contains("extra.toml") && err.contains("`song`") && err.contains(".."),
        "{err}"
    );
}
