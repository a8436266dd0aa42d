//! Control-socket benchmark: how soon an e-stop sent over the socket stops the goals reaching the
//! servos, and the round-trip time of requests.
//!
//! `cargo build --release --bins && cargo run --release --example control_bench`
//!
//! Runs the built release `danced serve` on 20 fake Dynamixel servos behind a pseudo-terminal
//! (wall clock), then: 10 times, `play`, wait until 1 s into the dance, send `estop` and measure the
//! time from sending it to the last goal the servos receive, in ticks of the robot (goal: within
//! two ticks); and 2,000 `status` round trips on one connection.

use danced::bus::fake::FakeServoSet;
use danced::robot::Protocol;
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn main() {
    let exe = std::env::current_exe().unwrap();
    let danced = exe.parent().unwrap().parent().unwrap().join("danced");
    assert!(
        danced.exists(),
        "build it first: cargo build --release --bins ({} is missing)",
        danced.display()
    );
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    std::fs::create_dir_all(root.join("routines")).unwrap();
    std::fs::write(
        root.join("danced.toml"),
        format!(
            "robot = \"{}\"\nsongs_dir = \"{}\"\nlibraries_dir = \"{}\"\n",
            repo.join("robots/humanoid.toml").display(),
            repo.join("config/songs").display(),
            repo.join("config").display()
        ),
    )
    .unwrap();
    std::fs::write(
        root.join("routines/demo.toml"),
        "song = \"demo.wav\"\nlibrary = \"library\"\nalgorithm = \"greedy\"\n",
    )
    .unwrap();

    let robot = danced::robot::load(repo.join("robots/humanoid.toml")).unwrap();
    let tick = 1.0 / robot.tick_hz;
    let set = FakeServoSet::new(Protocol::Dynamixel2, robot.joints.iter().map(|j| j.id));
    let (pty, _server) = set.open_pty().unwrap();
    let sock = root.join("d.sock");
    let mut child = Command::new(&danced)
        .args(["serve", "--clock", "wall", "--config"])
        .arg(root.join("danced.toml"))
        .arg("--port")
        .arg(&pty)
        .arg("--socket")
        .arg(&sock)
        .arg("--cache-dir")
        .arg(root.join("cache"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while UnixStream::connect(&sock).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "the daemon did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let s = UnixStream::connect(&sock).unwrap();
    let mut w = s.try_clone().unwrap();
    let mut r = BufReader::new(s);
    let mut ask = |req: &str| -> Value {
        w.write_all(req.as_bytes()).unwrap();
        w.write_all(b"\n").unwrap();
        let mut l = String::new();
        r.read_line(&mut l).unwrap();
        serde_json::from_str(&l).unwrap()
    };
    while ask(r#"{"id":0,"cmd":"status"}"#)["state"] != "idle" {
        std::thread::sleep(Duration::from_millis(20));
    }

    let mut lat_ticks = Vec::new();
    for k in 0..10 {
        assert_eq!(ask(r#"{"id":1,"cmd":"play","routine":"demo"}"#)["ok"], true);
        loop {
            let st = ask(r#"{"id":2,"cmd":"status"}"#);
            if st["state"] == "dancing" && st["music_s"].as_f64().unwrap_or(0.0) > 1.0 {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let sent = set.now();
        assert_eq!(ask(r#"{"id":3,"cmd":"estop"}"#)["ok"], true);
        std::thread::sleep(Duration::from_millis(300));
        let last = set.goals().iter().map(|g| g.at).max().unwrap();
        let lat = last.saturating_sub(sent).as_secs_f64();
        lat_ticks.push(lat / tick);
        println!(
            "e-stop {k}: last goal {:.2} ms after the request was sent ({:.2} ticks)",
            lat * 1e3,
            lat / tick
        );
        while ask(r#"{"id":4,"cmd":"status"}"#)["state"] != "estopped" {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    lat_ticks.sort_by(f64::total_cmp);
    println!(
        "e-stop over the socket to the last goal: median {:.2} ticks, max {:.2} ticks (tick {:.0} ms; goal <= 2)",
        lat_ticks[lat_ticks.len() / 2],
        lat_ticks[lat_ticks.len() - 1],
        tick * 1e3
    );

    let n = 2000;
    let t = Instant::now();
    for _ in 0..n {
        ask(r#"{"id":5,"cmd":"status"}"#);
    }
    let dt = t.elapsed().as_secs_f64();
    println!(
        "status round trip: {:.1} us mean over {n} requests ({:.0} requests/s)",
        dt / n as f64 * 1e6,
        n as f64 / dt
    );
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let _ = child.wait();
}
