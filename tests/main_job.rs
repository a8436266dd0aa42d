//! The main command, run as a user would: `danced --robot R --song S --dry-run ...`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A click track: `secs` seconds at `bpm`, 22.05 kHz mono 16-bit.
fn click_song(dir: &Path, secs: f64, bpm: f64) -> PathBuf {
    let path = dir.join("clicks.wav");
    let rate = 22050u32;
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&path, spec).unwrap();
    let period = (60.0 / bpm * rate as f64) as usize;
    for i in 0..(secs * rate as f64) as usize {
        let k = i % period;
        let v = if k < 400 {
            (1.0 - k as f64 / 400.0) * (k as f64 * 0.3).sin() * 0.8
        } else {
            0.0
        };
        w.write_sample((v * 32000.0) as i16).unwrap();
    }
    w.finalize().unwrap();
    path
}

fn danced(cache: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_danced"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("DANCED_CACHE_DIR", cache)
        .env("DANCED_LOG", "info");
    c
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON document ({e}):\n{stdout}\nstderr:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

#[test]
fn a_dry_run_dances_the_whole_song_on_fake_servos_and_the_second_start_uses_the_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let song = click_song(tmp.path(), 6.0, 120.0);
    let cache = tmp.path().join("cache");
    let args = [
        "--robot",
        "robots/humanoid.toml",
        "--dry-run",
        "--clock",
        "lockstep",
        "--json",
    ];
    let out = danced(&cache)
        .args(args)
        .arg("--song")
        .arg(&song)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}\n{stderr}", out.status);
    let j = json_of(&out);
    assert_eq!(j["outcome"], "finished", "{j}");
    let st = &j["stats"];
    let ticks = st["ticks"].as_u64().unwrap();
    // 6 s of song at 100 Hz, plus a ramp in and a ramp out of at least a second each.
    assert!((800..2000).contains(&ticks), "ticks {ticks}");
    assert_eq!(
        st["frames_sent"].as_u64().unwrap(),
        ticks,
        "one sync write per tick on the one bus"
    );
    assert_eq!(
        st["reads"].as_u64().unwrap(),
        ticks + 1,
        "lockstep reads every tick (and once at the start)"
    );
    assert_eq!(st["bus_errors"], 0);
    assert_eq!(st["late_ticks"], 0);
    assert_eq!(
        st["tracking"].as_array().unwrap().len(),
        20,
        "one entry per joint of the humanoid"
    );
    // The fake servos end at the rest pose.
    let servos = j["servos"]
        .as_array()
        .expect("a dry run reports its fake servos");
    assert_eq!(servos.len(), 20);
    for s in servos {
        assert_eq!(s["goal"], s["rest"], "{s}");
    }
    assert!(
        !stderr.contains("from the cache"),
        "the first start plans: {stderr}"
    );

    let t = Instant::now();
    let again = danced(&cache)
        .args(args)
        .arg("--song")
        .arg(&song)
        .output()
        .unwrap();
    let _ = t;
    let stderr2 = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{stderr2}");
    assert!(
        stderr2.contains("from the cache"),
        "the second start uses the cache: {stderr2}"
    );
    let j2 = json_of(&again);
    assert_eq!(
        j2["stats"]["ticks"], j["stats"]["ticks"],
        "the same dance from the cache"
    );
    assert_eq!(j2["servos"], j["servos"]);
}

#[test]
fn sigterm_in_the_middle_of_a_song_ends_at_rest_with_torque_off() {
    let tmp = tempfile::tempdir().unwrap();
    let song = click_song(tmp.path(), 30.0, 120.0);
    let mut child = danced(&tmp.path().join("cache"))
        .args([
            "--robot",
            "robots/humanoid.toml",
            "--dry-run",
            "--clock",
            "wall",
            "--torque-off",
            "--json",
            // The quickest search: this is about the signal, not the plan.
            "--algorithm",
            "greedy",
            "--song",
        ])
        .arg(&song)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until it dances (the first frame is logged), then SIGTERM.
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("first frame") {
                let _ = tx.send(None);
            }
            all.push_str(&line);
            all.push('\n');
        }
        let _ = tx.send(Some(all));
    });
    match rx.recv_timeout(Duration::from_secs(120)).unwrap() {
        None => {}
        Some(all) => panic!("ended before its first frame:\n{all}"),
    }
    std::thread::sleep(Duration::from_millis(2500)); // into the dance: the ramp in is ~1.5 s
                                                     // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    let log = loop {
        if let Some(all) = rx.recv().unwrap() {
            break all;
        }
    };
    assert!(
        out.status.success(),
        "a SIGTERM stop is a clean stop: {:?}\n{log}",
        out.status
    );
    let j = json_of(&std::process::Output {
        status: out.status,
        stdout: out.stdout,
        stderr: log.clone().into_bytes(),
    });
    assert_eq!(j["outcome"], "stopped", "{j}");
    assert!(
        j["stats"]["last_s"].as_f64().unwrap() < 20.0,
        "stopped early in a 30 s song: {j}"
    );
    for s in j["servos"].as_array().unwrap() {
        assert_eq!(s["goal"], s["rest"], "at rest: {s}");
        assert_eq!(s["torque"], false, "torque off: {s}");
    }
}

#[test]
fn missing_or_bad_inputs_fail_with_one_clear_line() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let out = danced(&cache)
        .args(["--song", "x.wav", "--dry-run"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("--robot"), "{e}");

    let out = danced(&cache)
        .args([
            "--robot",
            "robots/humanoid.toml",
            "--song",
            "no/such/song.wav",
            "--dry-run",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("no/such/song.wav"), "names the file: {e}");

    let song = click_song(tmp.path(), 2.0, 120.0);
    let out = danced(&cache)
        .args([
            "--robot",
            "robots/humanoid.toml",
            "--dry-run",
            "--port",
            "nosuchbus=/dev/null",
            "--song",
        ])
        .arg(&song)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no bus `nosuchbus`") && e.contains("body"),
        "{e}"
    );
    assert!(repo("robots/humanoid.toml").exists());
}

#[test]
fn the_control_socket_reports_status_and_stops_the_dance() {
    use std::io::Write;
    use std::os::unix::net::UnixStream;
    let tmp = tempfile::tempdir().unwrap();
    let song = click_song(tmp.path(), 30.0, 120.0);
    let sock = tmp.path().join("danced.sock");
    let mut child = danced(&tmp.path().join("cache"))
        .args([
            "--robot",
            "robots/humanoid.toml",
            "--dry-run",
            "--clock",
            "wall",
            "--json",
            "--algorithm",
            "greedy",
            "--song",
        ])
        .arg(&song)
        .arg("--socket")
        .arg(&sock)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("first frame") {
                let _ = tx.send(None);
            }
            all.push_str(&line);
            all.push('\n');
        }
        let _ = tx.send(Some(all));
    });
    if let Some(all) = rx.recv_timeout(Duration::from_secs(120)).unwrap() {
        panic!("ended before its first frame:\n{all}");
    }
    let s = UnixStream::connect(&sock).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut w = s.try_clone().unwrap();
    let mut r = BufReader::new(s);
    let mut ask = |line: &str| -> serde_json::Value {
        w.write_all(line.as_bytes()).unwrap();
        w.write_all(b"\n").unwrap();
        let mut reply = String::new();
        r.read_line(&mut reply).unwrap();
        serde_json::from_str(&reply).unwrap_or_else(|e| panic!("{e}: {reply}"))
    };
    let st = ask(r#"{"id": 1, "cmd": "status"}"#);
    assert_eq!(st["id"], 1);
    assert_eq!(st["ok"], true, "{st}");
    assert!(
        ["ramp-in", "dancing"].contains(&st["state"].as_str().unwrap()),
        "{st}"
    );
    let play = ask(r#"{"id": 2, "cmd": "play", "routine": "demo"}"#);
    assert_eq!(play["ok"], false);
    assert_eq!(play["error"]["code"], "busy");
    let stop = ask(r#"{"id": 3, "cmd": "stop"}"#);
    assert_eq!(stop["ok"], true, "{stop}");
    let out = child.wait_with_output().unwrap();
    let log = loop {
        if let Some(all) = rx.recv().unwrap() {
            break all;
        }
    };
    assert!(out.status.success(), "{log}");
    let j = json_of(&std::process::Output {
        status: out.status,
        stdout: out.stdout,
        stderr: log.into_bytes(),
    });
    assert_eq!(j["outcome"], "stopped");
    assert!(!sock.exists(), "the socket file is removed at the end");
}

#[test]
fn the_dance_planned_is_the_dance_performed_with_default_flags() {
    let tmp = tempfile::tempdir().unwrap();
    let song = click_song(tmp.path(), 6.0, 120.0);
    // Separate caches: the main job plans for itself rather than reading the plan's entry.
    let plan = danced(&tmp.path().join("cache-plan"))
        .args([
            "plan",
            "--robot",
            "robots/humanoid.toml",
            "--json",
            "--song",
        ])
        .arg(&song)
        .output()
        .unwrap();
    assert!(
        plan.status.success(),
        "{}",
        String::from_utf8_lossy(&plan.stderr)
    );
    let plan = json_of(&plan);
    let job = danced(&tmp.path().join("cache-job"))
        .args([
            "--robot",
            "robots/humanoid.toml",
            "--dry-run",
            "--clock",
            "lockstep",
            "--json",
            "--song",
        ])
        .arg(&song)
        .output()
        .unwrap();
    assert!(
        job.status.success(),
        "{}",
        String::from_utf8_lossy(&job.stderr)
    );
    let job = json_of(&job);
    let segments = |v: &serde_json::Value| -> Vec<(u64, f64, f64)> {
        v["segments"]
            .as_array()
            .unwrap_or_else(|| panic!("no segments in {v}"))
            .iter()
            .map(|s| {
                (
                    s["figure"].as_u64().unwrap(),
                    s["start_s"].as_f64().unwrap(),
                    s["speed"].as_f64().unwrap(),
                )
            })
            .collect()
    };
    let planned = segments(&plan);
    assert!(planned.len() > 2, "{plan}");
    assert_eq!(
        planned,
        segments(&job["plan"]),
        "the main job danced another plan"
    );
    for key in ["algorithm", "seed", "score", "matched_beats", "robot"] {
        assert_eq!(plan[key], job["plan"][key], "`{key}`");
    }
}

#[test]
fn beats_from_a_file_and_a_tempo_range_are_taken_by_the_main_job() {
    let tmp = tempfile::tempdir().unwrap();
    let song = click_song(tmp.path(), 4.0, 120.0);
    let beats = tmp.path().join("clicks.beats");
    std::fs::write(&beats, "0.25\n0.75\n1.25\n1.75\n2.25\n2.75\n3.25\n").unwrap();
    let run = |extra: &[&std::ffi::OsStr]| {
        let out = danced(&tmp.path().join("cache"))
            .args([
                "--robot",
                "robots/humanoid.toml",
                "--dry-run",
                "--clock",
                "lockstep",
            ])
            .args(["--json", "--algorithm", "greedy", "--song"])
            .arg(&song)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        json_of(&out)
    };
    let j = run(&["--beats".as_ref(), beats.as_os_str()]);
    assert_eq!(j["plan"]["song_beats"], 7, "{}", j["plan"]);
    assert_eq!(j["plan"]["beats"], beats.display().to_string());
    let j = run(&["--bpm-range".as_ref(), "100-140".as_ref()]);
    assert_eq!(j["plan"]["beats"], "tracked (default, 100-140 BPM)");
    let t = j["plan"]["tempo_bpm"].as_f64().unwrap();
    assert!((100.0..=140.0).contains(&t), "tempo {t}");

    let out = danced(&tmp.path().join("cache"))
        .args([
            "--robot",
            "robots/humanoid.toml",
            "--dry-run",
            "--bpm-range",
            "90",
            "--song",
        ])
        .arg(&song)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("--bpm-range") && e.contains("LO-HI"), "{e}");
}
