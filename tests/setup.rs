//! `danced setup`, `doctor` and `calibrate` as a user runs them: the built binary on a
//! pseudo-terminal to fake servos that hear only the line speed their baud register says.

use danced::bus::fake::{FakeServo, FakeServoSet, Fault, Hazard, ServoConfig};
use danced::protocol::dynamixel::xm430;
use danced::robot::Protocol;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The built `danced` with these arguments, waiting `timeout_ms` for each reply, every stream
/// piped.
fn spawn_danced(args: &[&str], timeout_ms: u32) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_danced"))
        .args(args)
        .args(["--timeout-ms", &timeout_ms.to_string()])
        .env(
            "DANCED_CACHE_DIR",
            std::env::temp_dir().join("danced-setup-test-cache"),
        )
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Runs the built `danced` with a reply margin a loaded test machine keeps.
fn danced(args: &[&str], stdin: &str) -> Output {
    let mut child = spawn_danced(args, 100);
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn strict_pty(set: &FakeServoSet) -> (String, danced::bus::fake::FakeServer) {
    set.set_strict_baud(true);
    let (path, server) = set.open_pty().unwrap();
    (path.to_str().unwrap().to_owned(), server)
}

/// `danced doctor --json` on `robot` over `port`, without the sound checks and with an empty
/// sysfs (no USB adapter to look at).
fn doctor_json(robot: &Path, port: &str) -> Output {
    let sysfs = tempfile::tempdir().unwrap();
    danced(
        &[
            "doctor",
            "--robot",
            robot.to_str().unwrap(),
            "--port",
            port,
            "--json",
            "--no-audio",
            "--sysfs",
            sysfs.path().to_str().unwrap(),
        ],
        "",
    )
}

/// The requests the servos received other than these instructions (pings and reads: what writes
/// nothing).
fn other_than(
    received: Vec<danced::bus::fake::Received>,
    instructions: [u8; 3],
) -> Vec<danced::bus::fake::Received> {
    received
        .into_iter()
        .filter(|r| !instructions.contains(&r.instruction))
        .collect()
}

fn humanoid() -> PathBuf {
    root().join("robots/humanoid.toml")
}

#[test]
fn setup_makes_a_factory_fresh_servo_the_named_joint() {
    for (protocol, robot, joint, id) in [
        (Protocol::Dynamixel2, humanoid(), "r_el", 5u8),
        (
            Protocol::FeetechSts,
            root().join("robots/arm.toml"),
            "elbow_flex",
            3,
        ),
    ] {
        let set = FakeServoSet::with_servos(protocol, [ServoConfig::factory(protocol)]);
        let (port, _server) = strict_pty(&set);
        let robot = robot.to_str().unwrap();
        // Without --yes and without a "y", nothing is written.
        let o = danced(
            &["setup", "--robot", robot, "--port", &port, "--joint", joint],
            "n\n",
        );
        assert!(!o.status.success(), "{}", text(&o));
        assert!(text(&o).contains("nothing written"), "{}", text(&o));
        assert_eq!((set.ids(), set.baud(1)), (vec![1], Some(57_600)));
        // Confirmed on stdin.
        let o = danced(
            &["setup", "--robot", robot, "--port", &port, "--joint", joint],
            "y\n",
        );
        assert!(o.status.success(), "{}", text(&o));
        set.power_cycle();
        assert_eq!(set.ids(), vec![id], "{protocol:?}");
        assert_eq!(set.baud(id), Some(1_000_000));
        let rd = match protocol {
            Protocol::Dynamixel2 => xm430::RETURN_DELAY as usize,
            _ => danced::protocol::feetech::sts3215::RETURN_DELAY as usize,
        };
        assert_eq!(set.register(id, rd), Some(0));
        // Run again: already set up.
        let o = danced(
            &[
                "setup", "--robot", robot, "--port", &port, "--joint", joint, "--yes",
            ],
            "",
        );
        assert!(
            o.status.success() && text(&o).contains("already set up"),
            "{}",
            text(&o)
        );
    }
}

#[test]
fn setup_refuses_two_servos_on_the_bus() {
    let p = Protocol::Dynamixel2;
    let set = FakeServoSet::with_servos(p, [ServoConfig::factory(p), ServoConfig::standard(p, 9)]);
    let (port, _server) = strict_pty(&set);
    let o = danced(
        &[
            "setup",
            "--robot",
            humanoid().to_str().unwrap(),
            "--port",
            &port,
            "--joint",
            "r_el",
            "--yes",
        ],
        "",
    );
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("2 servos answered"), "{}", text(&o));
    assert_eq!(set.ids(), vec![1, 9]);
}

#[test]
fn setup_stops_at_a_feetech_servos_hardware_error_and_says_it_once() {
    let p = Protocol::FeetechSts;
    let set = FakeServoSet::with_servos(p, [ServoConfig::factory(p)]);
    set.set_fault(1, Fault::Hardware(Hazard::Overload));
    let (port, _server) = strict_pty(&set);
    let robot = root().join("robots/arm.toml");
    let o = danced(
        &[
            "setup",
            "--robot",
            robot.to_str().unwrap(),
            "--port",
            &port,
            "--joint",
            "elbow_flex",
            "--yes",
        ],
        "",
    );
    assert!(!o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        err.matches("reports a hardware error: overload").count(),
        1,
        "{err}"
    );
    assert_eq!((set.ids(), set.baud(1)), (vec![1], Some(57_600)));
}

#[test]
fn doctor_names_exactly_the_servos_that_are_wrong() {
    let p = Protocol::Dynamixel2;
    let mut configs: Vec<ServoConfig> = (1..=20)
        .filter(|&id| id != 7)
        .map(|id| ServoConfig::standard(p, id))
        .collect();
    configs[2].return_delay_us = 500; // id 3
    configs[10].model = 1060; // id 12 (id 7 is missing)
    let set = FakeServoSet::with_servos(p, configs);
    let (port, _server) = strict_pty(&set);
    let o = doctor_json(&humanoid(), &port);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let findings = doc["findings"].as_array().unwrap();
    for f in findings {
        for key in ["check", "joint", "id", "status", "detail", "fix"] {
            assert!(f.get(key).is_some(), "{key} missing in {f}");
        }
        if !f["joint"].is_null() {
            assert!(f["id"].is_u64(), "a per-servo finding without its id: {f}");
        }
    }
    let mut wrong: Vec<u64> = findings
        .iter()
        .filter(|f| f["status"] != "ok" && f["id"].is_u64())
        .map(|f| f["id"].as_u64().unwrap())
        .collect();
    wrong.sort_unstable();
    wrong.dedup();
    assert_eq!(wrong, vec![3, 7, 12], "{}", text(&o));
    let status_of = |id: u64, check: &str| {
        findings
            .iter()
            .find(|f| f["id"] == id && f["check"] == check)
            .map(|f| f["status"].as_str().unwrap().to_owned())
    };
    assert_eq!(status_of(3, "return_delay").as_deref(), Some("warn"));
    assert_eq!(status_of(7, "present").as_deref(), Some("fail"));
    assert_eq!(status_of(12, "model").as_deref(), Some("fail"));
    assert_eq!(status_of(4, "position_limits").as_deref(), Some("ok"));
    // The fixes are commands to copy: they name the port the checks ran on, not the robot file's.
    for (id, check) in [(3, "return_delay"), (7, "present")] {
        let fix = findings
            .iter()
            .find(|f| f["id"] == id && f["check"] == check)
            .and_then(|f| f["fix"].as_str())
            .unwrap_or_default();
        assert!(
            fix.contains(&format!(
                "danced setup --robot {} --port {port} --joint ",
                humanoid().display()
            )),
            "id {id} {check}: {fix}"
        );
    }
}

#[test]
fn doctor_reports_a_feetech_servos_hardware_error_not_a_missing_servo() {
    // A Feetech servo reports its hardware error bits in the error byte of every reply, reads
    // included: the servo is there, and its status register says what is wrong.
    let p = Protocol::FeetechSts;
    let set = FakeServoSet::with_servos(p, (1..=6).map(|id| ServoConfig::standard(p, id)));
    set.set_fault(4, Fault::Hardware(Hazard::Overload));
    let (port, _server) = strict_pty(&set);
    let o = doctor_json(&root().join("robots/arm.toml"), &port);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let wrong: Vec<(u64, &str)> = doc["findings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["status"] != "ok" && f["id"].is_u64())
        .map(|f| (f["id"].as_u64().unwrap(), f["check"].as_str().unwrap()))
        .collect();
    assert_eq!(wrong, vec![(4, "hardware_error")], "{}", text(&o));
    assert!(text(&o).contains("overload"), "{}", text(&o));
}

#[test]
fn calibrate_recovers_each_horns_offset_and_keeps_the_file() {
    let robot = danced::robot::load(humanoid()).unwrap();
    let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=20);
    // Offsets up to ±600 ticks, each within what keeps the joint's limits inside the servo's ticks.
    let truth: Vec<i32> = robot
        .joints
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let per_rad = 4096.0 / std::f64::consts::TAU;
            let a = 2048.0 + j.direction as f64 * j.min_rad * per_rad;
            let b = 2048.0 + j.direction as f64 * j.max_rad * per_rad;
            let (lo, hi) = (-(a.min(b).floor() as i32), 4095 - b.max(a).ceil() as i32);
            (63 * k as i32 - 600).clamp(lo, hi)
        })
        .collect();
    let odd: Vec<&str> = robot
        .joints
        .iter()
        .zip(&truth)
        .filter(|(_, t)| t.abs() > 512)
        .map(|(j, _)| j.name.as_str())
        .collect();
    assert!(!odd.is_empty());
    for (j, &off) in robot.joints.iter().zip(&truth) {
        let mut j = j.clone();
        j.zero_offset_ticks = off;
        set.set_position(j.id, j.to_ticks(j.rest_rad));
    }
    let (port, _server) = strict_pty(&set);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("my.toml");
    let o = danced(
        &[
            "calibrate",
            "--robot",
            humanoid().to_str().unwrap(),
            "--port",
            &port,
            "--pose",
            "rest",
            "--out",
            out.to_str().unwrap(),
            "--yes",
        ],
        "",
    );
    assert!(o.status.success(), "{}", text(&o));
    let cal = danced::robot::load(&out).unwrap();
    for ((j, &want), name) in cal
        .joints
        .iter()
        .zip(&truth)
        .zip(robot.joints.iter().map(|j| &j.name))
    {
        assert!(
            (j.zero_offset_ticks - want).abs() <= 1,
            "{name}: {} vs {want}",
            j.zero_offset_ticks
        );
    }
    // Each offset beyond an eighth of a turn (512 ticks) is warned about, by name.
    let err = String::from_utf8_lossy(&o.stderr);
    for name in &odd {
        assert!(err.contains(&format!("`{name}`")), "{name}: {err}");
    }
    assert_eq!(err.matches("beyond ±1/8 turn").count(), odd.len(), "{err}");
    // Comments and the rest of the file are kept.
    let before = std::fs::read_to_string(humanoid()).unwrap();
    let after = std::fs::read_to_string(&out).unwrap();
    for line in before.lines().filter(|l| l.trim_start().starts_with('#')) {
        assert!(after.contains(line), "lost {line:?}");
    }
    assert!(set.ids().iter().all(|&id| set.torque(id) == Some(false)));
}

/// The built `danced` run step by step: what it prints on stdout and stderr is gathered as it
/// comes, and each answer is written once its prompt is there. Stderr is also kept on its own:
/// the two pipes' pieces interleave in `seen` (an unbuffered stderr line is several writes).
struct Session {
    child: std::process::Child,
    stdin: Option<std::process::ChildStdin>,
    seen: std::sync::Arc<std::sync::Mutex<String>>,
    err: std::sync::Arc<std::sync::Mutex<String>>,
    readers: Vec<std::thread::JoinHandle<()>>,
}

impl Session {
    /// Runs the built `danced` with a reply margin wider than the one-shot runs' (a session
    /// searches every joint's servo in turn, so one late reply on a loaded machine is likelier).
    fn start(args: &[&str]) -> Session {
        let mut child = spawn_danced(args, 250);
        let seen = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let err_only = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let mut readers = Vec::new();
        let out: Box<dyn std::io::Read + Send> = Box::new(child.stdout.take().unwrap());
        let err: Box<dyn std::io::Read + Send> = Box::new(child.stderr.take().unwrap());
        for (mut pipe, own) in [(out, None), (err, Some(err_only.clone()))] {
            let seen = seen.clone();
            readers.push(std::thread::spawn(move || {
                let mut buf = [0u8; 1024];
                while let Ok(n @ 1..) = pipe.read(&mut buf) {
                    let text = String::from_utf8_lossy(&buf[..n]);
                    seen.lock().unwrap().push_str(&text);
                    if let Some(own) = &own {
                        own.lock().unwrap().push_str(&text);
                    }
                }
            }));
        }
        Session {
            stdin: child.stdin.take(),
            child,
            seen,
            err: err_only,
            readers,
        }
    }

    fn seen(&self) -> String {
        self.seen.lock().unwrap().clone()
    }

    /// Waits until `prompt` has been printed `n` times.
    fn wait_for(&self, prompt: &str, n: usize) {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(60);
        while self.seen().matches(prompt).count() < n {
            assert!(
                std::time::Instant::now() < until,
                "no {prompt:?} #{n} in:\n{}",
                self.seen()
            );
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    fn answer(&mut self, line: &str) {
        let stdin = self.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
    }

    /// Closes stdin and waits for the exit; the status, everything printed, and stderr alone.
    fn finish(mut self) -> (std::process::ExitStatus, String, String) {
        drop(self.stdin.take());
        let status = self.child.wait().unwrap();
        for r in self.readers.drain(..) {
            r.join().unwrap();
        }
        let err = self.err.lock().unwrap().clone();
        (status, self.seen(), err)
    }
}

#[test]
fn setup_all_takes_the_joints_one_at_a_time_and_refuses_two_on_the_bus() {
    let p = Protocol::FeetechSts;
    let robot_path = root().join("robots/arm.toml");
    let robot = danced::robot::load(&robot_path).unwrap();
    let rd = danced::protocol::feetech::sts3215::RETURN_DELAY as usize;
    let set = FakeServoSet::with_servos(p, []);
    let (port, _server) = strict_pty(&set);
    let fresh = || FakeServo::from_config(p, &ServoConfig::factory(p));
    let mut s = Session::start(&[
        "setup",
        "--robot",
        robot_path.to_str().unwrap(),
        "--port",
        &port,
        "--all",
        "--yes",
    ]);
    // `wrist_flex` finds the previous joint's servo still plugged in beside its own.
    let twice = robot.joint_index("wrist_flex").unwrap();
    let (mut done, mut left) = (Vec::new(), Vec::new());
    for (k, joint) in robot.joints.iter().enumerate() {
        s.wait_for("press enter", k + 1);
        let mut servos = set.unplug();
        if k == twice + 1 {
            // The only id 1 now is the servo that was refused: it was never set up.
            let at = servos.iter().position(|s| s.id == 1).unwrap();
            left.push(servos.remove(at));
        }
        if k == twice {
            assert_eq!(servos.len(), 1);
            assert_eq!(servos[0].id, robot.joints[k - 1].id);
            set.plug_in(servos);
        } else {
            done.append(&mut servos);
        }
        set.plug_in([fresh()]);
        set.take_received();
        assert!(
            s.seen()
                .contains(&format!("plug in `{}` (id {})", joint.name, joint.id)),
            "{}",
            s.seen()
        );
        s.answer("");
        if k == twice {
            s.wait_for("2 servos answered", 1);
            use danced::protocol::feetech::instruction::{PING, READ, SYNC_READ};
            let writes = other_than(set.take_received(), [PING, READ, SYNC_READ]);
            assert!(writes.is_empty(), "{writes:?}");
        }
    }
    let (status, out, err) = s.finish();
    done.append(&mut set.unplug());
    assert!(!status.success(), "{out}");
    assert!(err.contains("5 of 6 joints set up"), "{err}");
    assert_eq!(err.matches("2 servos answered").count(), 1, "{err}");
    // Each joint that was alone has its id, 1 Mbaud and no return delay, kept across a power cycle.
    set.plug_in(done);
    set.power_cycle();
    let want: Vec<u8> = robot
        .joints
        .iter()
        .enumerate()
        .filter(|&(k, _)| k != twice)
        .map(|(_, j)| j.id)
        .collect();
    assert_eq!(set.ids(), want, "{out}");
    for j in robot.joints.iter().filter(|j| want.contains(&j.id)) {
        assert_eq!(set.baud(j.id), Some(1_000_000), "{}", j.name);
        assert_eq!(set.register(j.id, rd), Some(0), "{}", j.name);
    }
    // The refused one is still as it came out of the box.
    set.unplug();
    set.plug_in(left);
    let factory = ServoConfig::factory(p);
    assert_eq!(set.ids(), vec![1]);
    assert_eq!(set.baud(1), Some(factory.baud));
    assert_eq!(
        set.register(1, rd),
        Some((factory.return_delay_us / 2) as u8)
    );
}

#[test]
fn guided_calibration_flips_the_joint_that_turned_the_wrong_way_and_stays_inside_the_limits() {
    use danced::protocol::dynamixel::instruction::{SYNC_WRITE, WRITE};
    // The zero pose: `r_knee` sits 0.05 rad below its upper limit, so a mounting that is the wrong
    // way round turns it the other way from the one the robot file says.
    let robot = danced::robot::load(humanoid()).unwrap();
    let set = FakeServoSet::new(Protocol::Dynamixel2, 1..=20);
    for (k, j) in robot.joints.iter().enumerate() {
        let mut j = j.clone();
        j.zero_offset_ticks = 9 * k as i32 - 90;
        set.set_position(j.id, j.to_ticks(0.0));
    }
    let start: Vec<i32> = robot
        .joints
        .iter()
        .map(|j| set.position(j.id).unwrap())
        .collect();
    let (port, _server) = strict_pty(&set);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("my.toml");
    let mut s = Session::start(&[
        "calibrate",
        "--robot",
        humanoid().to_str().unwrap(),
        "--port",
        &port,
        "--pose",
        "zero",
        "--out",
        out.to_str().unwrap(),
        "--guided",
    ]);
    s.wait_for("Continue? [y/N]", 1);
    s.answer("y");
    s.wait_for("press enter:", 1);
    s.answer("");
    let wrong = robot.joint_index("r_knee").unwrap();
    let mut asked = 0;
    for (k, j) in robot.joints.iter().enumerate() {
        asked += 1;
        s.wait_for("right way? [Y/n/s]", asked);
        let seen = s.seen();
        let last = seen.rsplit("right way?").nth(1).unwrap_or_default();
        assert!(last.contains(&format!("`{}` is turning", j.name)), "{seen}");
        s.answer(if k == wrong { "n" } else { "y" });
    }
    let (status, text, _) = s.finish();
    assert!(status.success(), "{text}");
    let cal = danced::robot::load(&out).unwrap();
    for (k, (before, after)) in robot.joints.iter().zip(&cal.joints).enumerate() {
        let want = if k == wrong {
            -before.direction
        } else {
            before.direction
        };
        assert_eq!(after.direction, want, "{}", after.name);
        // The calibrated joint reads the held pose as zero.
        assert!(after.from_ticks(start[k]).abs() < 2e-3, "{}", after.name);
    }
    // Every goal, on the joint as calibrated (the way it really turns), inside its limits and
    // within the small move of the held pose.
    let goals = set.goals();
    for j in &cal.joints {
        let mine: Vec<i32> = goals
            .iter()
            .filter(|g| g.id == j.id)
            .map(|g| g.goal)
            .collect();
        assert!(mine.len() >= 2, "{}: {mine:?}", j.name);
        for &g in &mine {
            let a = j.from_ticks(g);
            assert!(
                (j.min_rad - 1e-9..=j.max_rad + 1e-9).contains(&a),
                "{}: goal {g} is {a:.3} rad, outside {}..{}",
                j.name,
                j.min_rad,
                j.max_rad
            );
            let tick = std::f64::consts::TAU / j.model.ticks_per_rev as f64;
            assert!(a.abs() <= 0.15 + tick, "{}: goal {g} is {a:.3} rad", j.name);
        }
    }
    // Torque goes on only after a slow speed is set (Profile Velocity, 0.229 rev/min units),
    // and everything ends with the torque off.
    let mut speed = [None::<u32>; 256];
    let mut torque_on = 0;
    for r in set.received() {
        // (id, address, data) of each write, sync writes included.
        let writes: Vec<(u8, u16, &[u8])> = match r.instruction {
            WRITE if r.params.len() > 2 => vec![(
                r.id,
                u16::from_le_bytes([r.params[0], r.params[1]]),
                &r.params[2..],
            )],
            SYNC_WRITE if r.params.len() > 4 => {
                let address = u16::from_le_bytes([r.params[0], r.params[1]]);
                let len = u16::from_le_bytes([r.params[2], r.params[3]]) as usize;
                r.params[4..]
                    .chunks_exact(len + 1)
                    .map(|c| (c[0], address, &c[1..]))
                    .collect()
            }
            _ => continue,
        };
        for (id, address, data) in writes {
            if address == xm430::PROFILE_VELOCITY && data.len() == 4 {
                speed[id as usize] = Some(u32::from_le_bytes(data.try_into().unwrap()));
            }
            if address == xm430::TORQUE_ENABLE && data == [1] {
                torque_on += 1;
                let v = speed[id as usize].unwrap_or(0);
                let rad_s = v as f64 * 0.229 * std::f64::consts::TAU / 60.0;
                assert!(v > 0 && rad_s < 0.5, "id {id}: speed {v} at torque on");
            }
        }
    }
    assert_eq!(torque_on, robot.joints.len());
    // Each joint is back where it was held, with its torque off.
    for (j, &at) in robot.joints.iter().zip(&start) {
        let now = set.position(j.id).unwrap();
        assert!((now - at).abs() <= 2, "{}: at {now}, held at {at}", j.name);
        assert_eq!(set.torque(j.id), Some(false), "{}", j.name);
    }
}

#[test]
fn calibrate_latency_reports_each_bus_round_trip_and_writes_nothing() {
    use danced::protocol::dynamixel::instruction::{PING, READ, SYNC_READ};
    // Each servo waits 500 µs before it answers: a round trip cannot be shorter.
    let p = Protocol::Dynamixel2;
    let set = FakeServoSet::with_servos(
        p,
        (1..=20).map(|id| ServoConfig {
            return_delay_us: 500,
            ..ServoConfig::standard(p, id)
        }),
    );
    let (port, _server) = strict_pty(&set);
    let robot = humanoid();
    let args = [
        "calibrate",
        "--robot",
        robot.to_str().unwrap(),
        "--port",
        &port,
        "--latency",
    ];
    let o = danced(&[&args[..], &["--json"]].concat(), "");
    assert!(o.status.success(), "{}", text(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let buses = doc["buses"].as_array().unwrap();
    assert_eq!(buses.len(), 1, "{doc}");
    let bus = &buses[0];
    assert_eq!(
        (bus["bus"].as_str(), bus["servos"].as_u64()),
        (Some("body"), Some(20)),
        "{doc}"
    );
    assert_eq!(bus["errors"], 0, "{doc}");
    let ms = |k: &str, q: &str| bus[k][q].as_f64().unwrap_or(f64::NAN);
    assert!(ms("ping_ms", "p50") >= 0.5, "{doc}");
    assert!(ms("ping_ms", "p99") >= ms("ping_ms", "p50"), "{doc}");
    // One sync read: twenty replies, one after the other.
    assert!(ms("sync_read_ms", "p50") >= 20.0 * 0.5, "{doc}");
    assert!(ms("sync_read_ms", "p50") < 1_000.0, "{doc}");
    // The sound output: its latency, or why there is none.
    let audio = &doc["audio"];
    match audio["output_latency_ms"].as_f64() {
        Some(ms) => assert!(ms >= 0.0 && audio["device"].is_string(), "{doc}"),
        None => assert!(
            !audio["error"]
                .as_str()
                .unwrap_or_default()
                .trim()
                .is_empty(),
            "{doc}"
        ),
    }
    // Said in words too.
    let o = danced(&args, "");
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("bus `body` (20 servos at 1000000 baud): ping p50 "),
        "{out}"
    );
    assert!(out.contains("; 0 errors"), "{out}");
    let sound = out
        .lines()
        .find(|l| l.starts_with("sound output `") || l.starts_with("no sound output: "))
        .unwrap_or_else(|| panic!("nothing about the sound output: {out}"));
    assert!(sound.len() > "no sound output: ".len(), "{out}");
    // Only pings and reads reached the servos: nothing written, nothing moved.
    let writes = other_than(set.received(), [PING, READ, SYNC_READ]);
    assert!(writes.is_empty(), "{writes:?}");
    assert!(set.goals().is_empty());
    assert!(set.ids().iter().all(|&id| set.torque(id) == Some(false)));
}

#[test]
fn calibrate_tracking_measures_how_far_the_servos_trail_a_moving_goal_and_writes_it() {
    // The fake servos follow their goals as a first-order lag of 50 ms: on the probe's 1 Hz sine
    // that is a delay of atan(2π · 0.05) / 2π = 48.5 ms, plus the wire and half a tick.
    let p = Protocol::Dynamixel2;
    let set = FakeServoSet::new(p, 1..=20);
    let (port, _server) = strict_pty(&set);
    let robot = humanoid();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lag.toml");
    let o = danced(
        &[
            "calibrate",
            "--robot",
            robot.to_str().unwrap(),
            "--port",
            &port,
            "--latency",
            "--tracking",
            "--yes",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
        "",
    );
    assert!(o.status.success(), "{}", text(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let t = &doc["tracking"];
    let lag = t["lag_ms"].as_f64().unwrap();
    assert!((40.0..80.0).contains(&lag), "{t}");
    let joints = t["joints"].as_array().unwrap();
    // The arms and head moved, the legs held.
    let r = danced::robot::load(&robot).unwrap();
    let watched = danced::retarget::watched_joints(&r, None);
    assert_eq!(joints.len(), watched.len(), "{t}");
    for (j, &w) in joints.iter().zip(&watched) {
        assert_eq!(j["joint"].as_str(), Some(r.joints[w].name.as_str()), "{t}");
    }
    for j in joints {
        assert!(j["gain"].as_f64().unwrap() > 0.9, "{j}");
    }
    let written = danced::robot::load(&out).unwrap();
    assert!((written.tracking_lag_s * 1e3 - lag).abs() < 1e-6, "{lag}");
    let file = std::fs::read_to_string(&out).unwrap();
    let old = std::fs::read_to_string(&robot).unwrap();
    assert_eq!(
        file.lines()
            .filter(|l| !l.starts_with("tracking_lag_s"))
            .collect::<Vec<_>>(),
        old.lines().collect::<Vec<_>>(),
        "only the lag is added"
    );
    // Every goal inside the joint's limits; the legs never moved.
    for (id, ticks) in set.goals().iter().map(|g| (g.id, g.goal)) {
        let j = r.joints.iter().find(|j| j.id == id).unwrap();
        let a = j.from_ticks(ticks);
        assert!(
            a >= j.min_rad - 1e-3 && a <= j.max_rad + 1e-3,
            "{}: {a}",
            j.name
        );
        let k = r.joints.iter().position(|x| x.id == id).unwrap();
        if !watched.contains(&k) {
            assert_eq!(ticks, 2048, "{} held where it was", j.name);
        }
    }
    // Without --tracking, --latency writes nothing and refuses an --out.
    let o = danced(
        &[
            "calibrate",
            "--robot",
            robot.to_str().unwrap(),
            "--port",
            &port,
            "--latency",
            "--out",
            out.to_str().unwrap(),
        ],
        "",
    );
    assert!(!o.status.success());
    assert!(text(&o).contains("--tracking"), "{}", text(&o));
}
