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

/// A config with one routine `short` (a 6 s song, four clips of the default library, greedy).
fn start(port: &Path, extra_routine: Option<&str>) -> Daemon {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    for d in ["songs", "libs/small", "routines"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
    }
    click_song(&root.join("songs/click.wav"), 6.0);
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
