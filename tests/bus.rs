//! Servo buses end to end: the public API over pseudo-terminals to fake servo sets, and the built
//! `danced scan` as a user runs it.

use danced::bus::dynamixel::DynamixelBus;
use danced::bus::fake::{FakeServoSet, Fault, Hazard};
use danced::bus::feetech::FeetechBus;
use danced::bus::transport::SerialTransport;
use danced::bus::{open_port, BusError, Discover, ServoBus};
use danced::protocol::feetech::Endian;
use danced::robot::Protocol;
use std::process::Command;
use std::time::Duration;

fn pty_bus(set: &FakeServoSet) -> (DynamixelBus<SerialTransport>, danced::bus::fake::FakeServer) {
    let (path, server) = set.open_pty().unwrap();
    let t = SerialTransport::open(path.to_str().unwrap(), 1_000_000).unwrap();
    (
        DynamixelBus::new(t, path.display().to_string(), 1_000_000)
            .with_margin(Duration::from_millis(300)),
        server,
    )
}

#[test]
fn twenty_dynamixels_over_a_pty_follow_their_goals() {
    let ids: Vec<u8> = (1..=20).collect();
    let set = FakeServoSet::new(Protocol::Dynamixel2, ids.clone());
    set.set_time_constant(Duration::ZERO);
    let (mut bus, _server) = pty_bus(&set);
    bus.set_torque(&ids, true).unwrap();
    let mut out = vec![Ok(0); ids.len()];
    for cycle in 0..20 {
        let goals: Vec<(u8, i32)> = ids
            .iter()
            .map(|&id| (id, 1000 + 10 * id as i32 + cycle))
            .collect();
        bus.write_goals(&goals).unwrap();
        bus.read_positions(&ids, &mut out).unwrap();
        let want: Vec<Result<i32, BusError>> = goals.iter().map(|g| Ok(g.1)).collect();
        assert_eq!(out, want, "cycle {cycle}");
    }
    // Every goal arrived once, in order, with non-decreasing arrival times.
    let goals = set.goals();
    assert_eq!(goals.len(), 20 * 20);
    assert!(goals.windows(2).all(|w| w[0].at <= w[1].at));
    assert_eq!(
        goals.last().map(|g| (g.id, g.goal)),
        Some((20, 1000 + 200 + 19))
    );
}

#[test]
fn a_servo_that_stops_answering_mid_run_is_a_timeout_in_its_slot_only() {
    let ids = [1u8, 2, 3];
    let set = FakeServoSet::new(Protocol::Dynamixel2, ids);
    let (mut bus, _server) = pty_bus(&set);
    let mut out = vec![Ok(0); 3];
    bus.read_positions(&ids, &mut out).unwrap();
    assert!(out.iter().all(|r| r.is_ok()));
    set.set_fault(2, Fault::Silent);
    bus.set_margin(Duration::from_millis(150));
    bus.read_positions(&ids, &mut out).unwrap();
    assert_eq!(out.len(), 3, "never a shorter list");
    assert_eq!(out[0], Ok(2048));
    assert!(
        matches!(out[1], Err(BusError::Timeout { id: 2, .. })),
        "{:?}",
        out[1]
    );
    assert_eq!(out[2], Ok(2048));
    set.set_fault(2, Fault::None);
    bus.read_positions(&ids, &mut out).unwrap();
    assert!(out.iter().all(|r| r.is_ok()), "it answers again: {out:?}");
}

#[test]
fn corrupted_and_hardware_error_replies_over_a_pty() {
    let ids = [1u8, 2, 3];
    let set = FakeServoSet::new(Protocol::Dynamixel2, ids);
    set.set_fault(1, Fault::Corrupt);
    set.set_fault(2, Fault::Hardware(Hazard::Overheating));
    let (mut bus, _server) = pty_bus(&set);
    let mut out = vec![Ok(0); 3];
    bus.read_positions(&ids, &mut out).unwrap();
    assert!(
        matches!(&out[0], Err(e @ BusError::Corrupt { id: 1, .. }) if e.is_recoverable()),
        "{:?}",
        out[0]
    );
    assert!(
        matches!(&out[1], Err(e @ BusError::Hardware { id: 2, detail }) if !e.is_recoverable() && detail == "overheating"),
        "{:?}",
        out[1]
    );
    assert_eq!(out[2], Ok(2048));
}

#[test]
fn a_late_reply_is_a_timeout_and_is_dropped_before_the_next_cycle() {
    let ids = [1u8, 2, 3];
    let set = FakeServoSet::new(Protocol::Dynamixel2, ids);
    set.set_fault(2, Fault::Late(Duration::from_millis(600)));
    let (mut bus, _server) = pty_bus(&set);
    bus.set_margin(Duration::from_millis(150));
    let mut out = vec![Ok(0); 3];
    bus.read_positions(&ids, &mut out).unwrap();
    assert_eq!(out[0], Ok(2048));
    assert!(
        matches!(out[1], Err(BusError::Timeout { id: 2, .. })),
        "{:?}",
        out[1]
    );
    // Servo 3 answers after the late one, so past the deadline too: a timeout, not a missing entry.
    assert!(
        matches!(out[2], Err(BusError::Timeout { id: 3, .. })),
        "{:?}",
        out[2]
    );
    // The late replies arrive while nobody reads; the next cycle drops them and reads afresh.
    std::thread::sleep(Duration::from_millis(700));
    set.set_fault(2, Fault::None);
    set.set_position(3, 100);
    bus.read_positions(&ids, &mut out).unwrap();
    assert_eq!(out, vec![Ok(2048), Ok(2048), Ok(100)]);
}

#[test]
fn a_port_that_disappears_is_an_unrecoverable_bus_error() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, [1]);
    let (mut bus, server) = pty_bus(&set);
    let mut out = vec![Ok(0); 1];
    bus.read_positions(&[1], &mut out).unwrap();
    assert_eq!(out[0], Ok(2048));
    server.stop().unwrap();
    let err = bus.read_positions(&[1], &mut out).unwrap_err();
    assert!(matches!(err, BusError::Port { .. }), "{err:?}");
    assert!(!err.is_recoverable());
}

#[test]
fn feetech_sts_over_a_pty() {
    let ids = [1u8, 2, 3];
    let set = FakeServoSet::new(Protocol::FeetechSts, ids);
    set.set_time_constant(Duration::ZERO);
    let (path, _server) = set.open_pty().unwrap();
    let t = SerialTransport::open(path.to_str().unwrap(), 1_000_000).unwrap();
    let mut bus = FeetechBus::new(t, "pty", 1_000_000, Endian::Little)
        .with_margin(Duration::from_millis(300));
    bus.set_torque(&ids, true).unwrap();
    bus.write_goals(&[(1, 1024), (2, 2048), (3, 3072)]).unwrap();
    let mut out = vec![Ok(0); 3];
    bus.read_positions(&ids, &mut out).unwrap();
    assert_eq!(out, vec![Ok(1024), Ok(2048), Ok(3072)]);
    assert_eq!(bus.ping(3).unwrap().model, 777);
}

#[test]
fn open_port_names_the_port_when_it_cannot_open() {
    let err = open_port(Protocol::Dynamixel2, "/nonexistent/ttyUSB9", 57_600).unwrap_err();
    assert!(
        matches!(&err, BusError::Port { port, .. } if port == "/nonexistent/ttyUSB9"),
        "{err:?}"
    );
    assert!(err.to_string().contains("/nonexistent/ttyUSB9"));
}

fn danced(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_danced"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn danced_scan_lists_dynamixels_as_json() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 4, 12]);
    let (path, _server) = set.open_pty().unwrap();
    let out = danced(&[
        "scan",
        "--port",
        path.to_str().unwrap(),
        "--protocol",
        "dynamixel",
        "--baud",
        "1000000",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["port"], path.to_str().unwrap());
    assert_eq!(doc["protocol"], "dynamixel");
    assert_eq!(doc["baud"], 1_000_000);
    let servos: Vec<(u64, u64, u64)> = doc["servos"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["id"].as_u64().unwrap(),
                s["model"].as_u64().unwrap(),
                s["firmware"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(servos, vec![(1, 1020, 52), (4, 1020, 52), (12, 1020, 52)]);
}

#[test]
fn danced_scan_lists_feetech_servos_for_people() {
    let set = FakeServoSet::new(Protocol::FeetechSts, [3, 6, 200]);
    let (path, _server) = set.open_pty().unwrap();
    let port = path.to_str().unwrap();
    let out = danced(&[
        "scan",
        "--port",
        port,
        "--protocol",
        "feetech",
        "--ids",
        "1-8",
        "--timeout-ms",
        "200",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(
        lines[0].contains("id   3") && lines[0].contains("777") && lines[0].contains("STS3215"),
        "{text}"
    );
    assert!(lines[1].contains("id   6"), "{text}");
}

#[test]
fn danced_scan_says_clearly_when_nothing_answers() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, [1]);
    set.set_fault(1, Fault::Silent);
    let (path, _server) = set.open_pty().unwrap();
    let out = danced(&[
        "scan",
        "--port",
        path.to_str().unwrap(),
        "--protocol",
        "dynamixel",
        "--timeout-ms",
        "5",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no servo answered")
            && err.contains(path.to_str().unwrap())
            && err.contains("57600"),
        "{err}"
    );
}

#[test]
fn danced_scan_rejects_a_bad_id_range() {
    let out = danced(&[
        "scan",
        "--port",
        "/dev/null",
        "--protocol",
        "feetech",
        "--ids",
        "5-300",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`300` is not a servo id"), "{err}");
}

#[test]
fn danced_scan_names_a_port_that_does_not_exist() {
    let out = danced(&[
        "scan",
        "--port",
        "/nonexistent/ttyUSB9",
        "--protocol",
        "feetech",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/ttyUSB9"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one clear line: {err}");
}

/// A read whose replies a slow USB adapter holds: goal writes go out meanwhile, and the replies
/// are collected later, complete.
#[test]
fn a_held_read_leaves_the_bus_free_for_goal_writes() {
    use danced::bus::fake::HeldReplies;
    use danced::bus::transport::MemoryTransport;
    for protocol in [Protocol::Dynamixel2, Protocol::FeetechSts] {
        let ids = [1u8, 2, 3];
        let set = FakeServoSet::new(protocol, ids);
        set.set_time_constant(Duration::ZERO);
        let (host, device) = MemoryTransport::pair();
        let _server = set.serve(HeldReplies::new(device, Duration::from_millis(16)));
        let margin = Duration::from_millis(200);
        let mut bus: Box<dyn ServoBus> = match protocol {
            Protocol::Dynamixel2 => {
                Box::new(DynamixelBus::new(host, "held", 1_000_000).with_margin(margin))
            }
            _ => Box::new(
                FeetechBus::new(host, "held", 1_000_000, Endian::Little).with_margin(margin),
            ),
        };
        bus.set_torque(&ids, true).unwrap();
        bus.write_goals(&[(1, 1500), (2, 1600), (3, 1700)]).unwrap();
        assert!(bus.start_positions(&ids).unwrap());
        let mut out = vec![Ok(0); 3];
        // The replies are held: the first poll finds none, and a goal write goes out meanwhile.
        assert!(
            !bus.poll_positions(&mut out, Duration::ZERO).unwrap(),
            "{protocol:?}"
        );
        bus.write_goals(&[(1, 1800), (2, 1900), (3, 2000)]).unwrap();
        let mut polls = 0;
        while !bus
            .poll_positions(&mut out, Duration::from_millis(5))
            .unwrap()
        {
            polls += 1;
            assert!(polls < 200, "the replies never came");
        }
        // The read answers for the moment it was asked (before the second goals), every servo.
        assert_eq!(out, vec![Ok(1500), Ok(1600), Ok(1700)], "{protocol:?}");
        let second: Vec<_> = set
            .goals()
            .iter()
            .filter(|g| g.goal == 1800)
            .map(|g| g.at)
            .collect();
        assert_eq!(second.len(), 1);
        // Nothing pending now: a poll says so.
        assert!(bus.poll_positions(&mut out, Duration::ZERO).is_err());
        // A blocking read still works after a pipelined one.
        bus.read_positions(&ids, &mut out).unwrap();
        assert_eq!(out, vec![Ok(1800), Ok(1900), Ok(2000)]);
    }
}

/// A USB adapter that holds every reply for its 16-ms latency timer: with the timer known, a scan,
/// a ping and a register read at the default margins wait for the held replies, on both protocols.
#[test]
fn a_slow_adapters_held_replies_are_waited_for_by_scan_ping_and_read() {
    use danced::bus::fake::HeldReplies;
    use danced::bus::transport::MemoryTransport;
    for protocol in [Protocol::Dynamixel2, Protocol::FeetechSts] {
        let ids = [3u8, 7];
        let set = FakeServoSet::new(protocol, ids);
        let (host, device) = MemoryTransport::pair();
        let _server = set.serve(HeldReplies::new(device, Duration::from_millis(16)));
        let latency = Duration::from_millis(16);
        let found: Vec<u8>;
        let model: u16;
        let id_register: Vec<u8>;
        match protocol {
            Protocol::Dynamixel2 => {
                let mut bus = DynamixelBus::new(host, "held", 1_000_000);
                bus.set_adapter_latency(latency);
                found = bus.scan().unwrap().iter().map(|p| p.id).collect();
                model = bus.ping(7).unwrap().model;
                id_register = bus.read(7, 7, 1).unwrap();
            }
            _ => {
                let mut bus = FeetechBus::new(host, "held", 1_000_000, Endian::Little);
                bus.set_adapter_latency(latency);
                found = bus.scan_ids(0..=10).unwrap().iter().map(|p| p.id).collect();
                model = bus.ping(7).unwrap().model;
                id_register = bus.read(7, 5, 1).unwrap();
            }
        }
        assert_eq!(found, ids, "{protocol:?}");
        assert!(model != 0, "{protocol:?}");
        assert_eq!(id_register, vec![7], "{protocol:?}");
    }
}

/// A dance over an adapter that holds every reply 16 ms: every tracking read still arrives, and
/// no servo is counted as failed.
#[test]
fn with_replies_held_16_ms_the_tracking_report_stays_complete() {
    use danced::bus::fake::HeldReplies;
    use danced::bus::transport::MemoryTransport;
    use danced::clock::WallClock;
    use danced::retarget::Trajectory;
    use danced::scheduler::{Config, Outcome, Scheduler};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = danced::robot::load(root.join("robots/arm.toml")).unwrap();
    let ids = robot.bus_ids(0);
    let set = FakeServoSet::new(Protocol::FeetechSts, ids.clone());
    set.set_time_constant(Duration::ZERO);
    set.set_recording(false);
    let (host, device) = MemoryTransport::pair();
    let _server = set.serve(HeldReplies::new(device, Duration::from_millis(16)));
    let mut bus = FeetechBus::new(host, "held", 1_000_000, Endian::Little)
        .with_margin(Duration::from_millis(100));
    bus.set_adapter_latency(Duration::from_millis(16));
    let n = robot.joints.len();
    let rest = robot.rest_pose();
    let ticks = 100;
    let angles: Vec<f64> = (0..ticks).flat_map(|_| rest.iter().copied()).collect();
    let frames = Trajectory::from_angles(robot.tick_hz, n, angles).unwrap();
    let cfg = Config {
        cpu_latency_qos: false,
        ramp_in_s: 0.2,
        ramp_out_s: 0.2,
        ..Config::default()
    };
    let mut s = Scheduler::new(&robot, frames, vec![bus], WallClock::new(), cfg)
        .map_err(|e| e.error)
        .unwrap();
    let rep = s.run();
    assert!(
        matches!(rep.outcome, Outcome::Finished),
        "{:?}",
        rep.outcome
    );
    assert_eq!(rep.stats.bus_errors, 0);
    // One read every 10 ticks, each collected a tick or two later (the last at the end). A machine
    // that stalls the process (late or skipped ticks) defers a read while the last one is still
    // out, or skips its tick: then at least half of them.
    let tracking_reads = rep.stats.ticks.div_ceil(10);
    let stalled = rep.stats.late_ticks + rep.stats.skipped_ticks > 0;
    let wanted = if stalled {
        tracking_reads / 2
    } else {
        tracking_reads
    };
    assert!(
        rep.stats.reads >= wanted,
        "{} reads in {} ticks ({} late, {} skipped)",
        rep.stats.reads,
        rep.stats.ticks,
        rep.stats.late_ticks,
        rep.stats.skipped_ticks
    );
    assert_eq!(rep.stats.tracking.len(), n);
    for t in &rep.stats.tracking {
        assert!(
            t.samples >= wanted && t.samples <= rep.stats.reads,
            "{}: {} samples of {} reads",
            t.joint,
            t.samples,
            rep.stats.reads
        );
        assert_eq!(t.samples, rep.stats.tracking[0].samples, "{}", t.joint);
    }
}
