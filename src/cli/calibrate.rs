//! `danced calibrate`: the joints' zero offsets from a held pose, written into a copy of the robot
//! file (`--pose rest|zero --out FILE`, optionally `--guided` to confirm each joint's direction),
//! or the servo and sound latencies a show needs (`--latency`; with `--tracking` the servos' tracking
//! lag too, measured by moving the watched joints, and written as `tracking_lag_s` with `--out`),
//! or the stance leg's sag under the robot's weight (`--sag`: the robot steps in place on its own
//! feet, and the sag is written as `[legs] support_hip_roll_rad` with `--out`).

use super::setup::{confirm, wait_enter};
use crate::bus::{self, ServoBus};
use crate::robot::Robot;
use crate::setup::calibrate::{self as cal, Pose};
use crate::setup::edit::{self, JointEdit};
use crate::setup::lag;
use crate::setup::regs::{RegisterMap, Registers};
use anyhow::{bail, Context};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `danced calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot description.
    #[arg(long)]
    pub robot: PathBuf,
    /// Serial port of every bus [default: each bus's port in the robot file].
    #[arg(long)]
    pub port: Option<String>,
    /// The pose the robot is held in.
    #[arg(long, value_enum, required_unless_present_any = ["latency", "sag"])]
    pub pose: Option<Pose>,
    /// Where to write the calibrated copy of the robot file.
    #[arg(long, required_unless_present_any = ["latency", "sag"])]
    pub out: Option<PathBuf>,
    /// Move each joint a little (torque on, slowly, inside its limits) and ask whether it turned
    /// the right way; a joint that did not gets its `direction` flipped.
    #[arg(long, conflicts_with_all = ["latency", "sag"])]
    pub guided: bool,
    /// Measure the servos' round trip and the sound output's latency instead.
    #[arg(long, conflicts_with = "pose")]
    pub latency: bool,
    /// With --latency: also measure the servos' tracking lag (torque on; the arms and head swing
    /// ±0.15 rad about their rest angles for 5 s, the other joints hold where they are); with
    /// --out, write it into a copy of the robot file as `tracking_lag_s`.
    #[arg(long, requires = "latency")]
    pub tracking: bool,
    /// Measure how far the stance leg's hip roll and ankle roll sag under the robot's weight
    /// (torque on; the robot stands on the floor and steps in place as it dances, 13 s); with
    /// --out, write their sum into a copy of the robot file as `[legs] support_hip_roll_rad`.
    #[arg(long, conflicts_with_all = ["pose", "latency"])]
    pub sag: bool,
    /// The bus is the simulator in lockstep (`python3 -m sim --clock lockstep`): one physics tick
    /// per goal frame, so time is counted in ticks and nothing waits (with --tracking or --sag).
    #[arg(long)]
    pub lockstep: bool,
    /// No questions: torque goes off without asking and the pose is read at once (a jig).
    #[arg(long)]
    pub yes: bool,
    /// Print the result as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
    /// Milliseconds to wait for a reply beyond its time on the wire.
    #[arg(long, default_value_t = 20)]
    pub timeout_ms: u64,
}

fn open_buses(robot: &Robot, args: &Args) -> anyhow::Result<Vec<bus::SerialBus>> {
    robot
        .buses
        .iter()
        .map(|spec| {
            let port = args.port.clone().unwrap_or_else(|| spec.port.clone());
            let mut b = bus::open_port(spec.protocol, &port, spec.baud)
                .with_context(|| format!("bus `{}`", spec.name))?;
            b.set_margin(Duration::from_millis(args.timeout_ms));
            Ok(b)
        })
        .collect()
}

/// Runs `danced calibrate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let robot = crate::robot::load(&args.robot)?;
    if args.out.is_some() && args.latency && !args.tracking {
        bail!("--latency writes a robot file only with --tracking (the tracking lag is what it writes)");
    }
    if args.lockstep && !args.tracking && !args.sag {
        bail!("--lockstep is for the moving measurements (--tracking or --sag)");
    }
    let mut buses = open_buses(&robot, &args)?;
    if args.latency {
        return latency(&robot, &mut buses, &args);
    }
    if args.sag {
        return sag(&robot, &mut buses, &args);
    }
    let (Some(pose), Some(out)) = (args.pose, args.out.clone()) else {
        bail!("--pose and --out are needed (or --latency)");
    };
    if args.guided && args.yes {
        bail!("--guided asks about every joint: it cannot run with --yes");
    }
    // Everyone must answer before anything is written.
    let port = args
        .port
        .as_ref()
        .map(|p| format!(" --port {p}"))
        .unwrap_or_default();
    for j in &robot.joints {
        Registers::ping(&mut buses[j.bus], j.id).with_context(|| {
            format!(
                "joint `{}` (id {}) does not answer: run `danced doctor --robot {}{port}`",
                j.name,
                j.id,
                args.robot.display()
            )
        })?;
    }
    let n = robot.joints.len();
    if !args.yes
        && !confirm(&format!(
            "torque goes OFF on all {n} joints: hold the robot (or put it in its stand). Continue?"
        ))?
    {
        bail!("nothing written (confirm, or pass --yes)");
    }
    for (b, bus) in buses.iter_mut().enumerate() {
        bus.set_torque(&robot.bus_ids(b), false)
            .context("turning the torque off")?;
    }
    let what = match pose {
        Pose::Rest => "its rest pose (every joint at rest_rad)",
        Pose::Zero => "its zero pose (every joint at 0 rad)",
    };
    if !args.yes && wait_enter(&format!("hold the robot in {what} and press enter:"))?.is_none() {
        bail!("no pose confirmed: nothing written");
    }
    let mut present = Vec::with_capacity(n);
    for j in &robot.joints {
        let map = RegisterMap::of(robot.buses[j.bus].protocol);
        let b = buses[j.bus]
            .read(j.id, map.present_position)
            .with_context(|| format!("reading joint `{}`", j.name))?;
        present.push(map.ticks(&b));
    }
    let offsets = cal::offsets(&robot, pose, &present);
    let mut directions: Vec<Option<i8>> = vec![None; n];
    let mut offsets = offsets;
    if args.guided {
        for (k, j) in robot.joints.iter().enumerate() {
            let mut jj = j.clone();
            jj.zero_offset_ticks = offsets[k].new_offset;
            let protocol = robot.buses[j.bus].protocol;
            if let Some(flip) = guide(&mut buses[j.bus], protocol, &jj, present[k])? {
                if flip {
                    jj.direction = -jj.direction;
                    directions[k] = Some(jj.direction);
                    offsets[k].new_offset = cal::offset_for(&jj, pose.angle(&jj), present[k]);
                    offsets[k].suspicious =
                        offsets[k].new_offset.unsigned_abs() > jj.model.ticks_per_rev / 8;
                }
            }
        }
    }
    let mut warnings = Vec::new();
    for (o, j) in offsets.iter().zip(&robot.joints) {
        if let Some(w) = o.warning(j.model.ticks_per_rev) {
            eprintln!("warning: {w}");
            warnings.push(w);
        }
    }
    let text = std::fs::read_to_string(&args.robot)
        .with_context(|| format!("reading {}", args.robot.display()))?;
    let edits: Vec<JointEdit> = offsets
        .iter()
        .zip(&directions)
        .map(|(o, d)| JointEdit {
            joint: o.joint.clone(),
            zero_offset_ticks: o.new_offset,
            direction: *d,
        })
        .collect();
    let new =
        edit::set_joints(&text, &edits).with_context(|| format!("{}", args.robot.display()))?;
    let name = out.display().to_string();
    crate::robot::parse_str(&new, &name)
        .context("the calibrated robot file does not validate (a rest angle outside the limits with the new offsets?)")?;
    std::fs::write(&out, &new).with_context(|| format!("writing {name}"))?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({"out": name, "pose": pose, "joints": offsets, "warnings": warnings})
        );
    } else {
        for o in &offsets {
            println!(
                "{:<14} id {:3}  read {:5}  offset {:+5} (was {:+})",
                o.joint, o.id, o.present_ticks, o.new_offset, o.old_offset
            );
        }
    }
    eprintln!("wrote {name}: the held pose now reads as the {pose:?} pose");
    Ok(())
}

/// Moves one joint a little and back, asking whether it turned its positive way. `Some(true)`
/// when it turned the other way, `None` when it has no room to move or was skipped.
fn guide(
    bus: &mut bus::SerialBus,
    protocol: crate::robot::Protocol,
    joint: &crate::robot::Joint,
    present: i32,
) -> anyhow::Result<Option<bool>> {
    let map = RegisterMap::of(protocol);
    let Some((goal, step)) = cal::nudge(joint, present, 0.15) else {
        eprintln!(
            "`{}`: no room to move a little both ways inside its limits, skipped",
            joint.name
        );
        return Ok(None);
    };
    // The guided speed in the servo's units, and about what it is in rad/s.
    let (slow, slow_rad_s) = match map.protocol {
        crate::robot::Protocol::Dynamixel2 => (15, 0.36), // 0.229 rev/min units
        _ => (60, 0.09),                                  // ticks/s
    };
    bus.write(joint.id, map.speed, &map.encode(map.speed, slow))?;
    bus.write(
        joint.id,
        map.goal_position,
        &map.encode_ticks(map.goal_position, present),
    )?;
    bus.set_torque(&[joint.id], true)?;
    bus.write(
        joint.id,
        map.goal_position,
        &map.encode_ticks(map.goal_position, goal),
    )?;
    let answer = wait_enter(&format!(
        "`{}` is turning {step:.2} rad its positive way (as the robot file's axis says): right way? [Y/n/s]",
        joint.name,
    ))?;
    bus.write(
        joint.id,
        map.goal_position,
        &map.encode_ticks(map.goal_position, present),
    )?;
    back_at(bus, &map, joint.id, present, step.abs() / slow_rad_s);
    bus.set_torque(&[joint.id], false)?;
    bus.write(joint.id, map.speed, &map.encode(map.speed, 0))?;
    Ok(
        match answer.as_deref().map(str::to_ascii_lowercase).as_deref() {
            Some("n") | Some("no") => Some(true),
            Some("s") | None => None,
            _ => Some(false),
        },
    )
}

/// Waits until servo `id` reads back within a few ticks of `ticks`, for at least 0.8 s and at most
/// twice `move_s` (how long the move back takes at the guided speed) plus a second, so that torque
/// goes off where the joint was held, not part-way.
fn back_at(bus: &mut bus::SerialBus, map: &RegisterMap, id: u8, ticks: i32, move_s: f64) {
    let start = Instant::now();
    let most = Duration::from_secs_f64(2.0 * move_s + 1.0);
    let least = Duration::from_millis(800);
    loop {
        std::thread::sleep(Duration::from_millis(50));
        let here = bus.read(id, map.present_position).map(|b| map.ticks(&b));
        let arrived = matches!(here, Ok(t) if (t - ticks).abs() <= 4);
        if (arrived && start.elapsed() >= least) || start.elapsed() >= most {
            return;
        }
    }
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Servo round trips (one ping, one sync read of the bus) and the sound output's latency.
fn latency(robot: &Robot, buses: &mut [bus::SerialBus], args: &Args) -> anyhow::Result<()> {
    const ROUNDS: usize = 50;
    let mut report = Vec::new();
    for (b, bus) in buses.iter_mut().enumerate() {
        let ids = robot.bus_ids(b);
        let mut pings = Vec::with_capacity(ROUNDS * ids.len());
        let mut reads = Vec::with_capacity(ROUNDS);
        let mut out = vec![Ok(0); ids.len()];
        let mut errors = 0;
        for _ in 0..ROUNDS {
            for &id in &ids {
                let t = Instant::now();
                match Registers::ping(bus, id) {
                    Ok(_) => pings.push(t.elapsed().as_secs_f64() * 1e3),
                    Err(_) => errors += 1,
                }
            }
            let t = Instant::now();
            if bus.read_positions(&ids, &mut out).is_ok() && out.iter().all(Result::is_ok) {
                reads.push(t.elapsed().as_secs_f64() * 1e3);
            } else {
                errors += 1;
            }
        }
        let spec = &robot.buses[b];
        let row = serde_json::json!({
            "bus": spec.name, "baud": spec.baud, "servos": ids.len(),
            "ping_ms": {"p50": quantile(&mut pings, 0.5), "p99": quantile(&mut pings, 0.99)},
            "sync_read_ms": {"p50": quantile(&mut reads, 0.5), "p99": quantile(&mut reads, 0.99)},
            "errors": errors,
        });
        if !args.json {
            println!(
                "bus `{}` ({} servos at {} baud): ping p50 {:.2} ms p99 {:.2} ms; sync read of all p50 {:.2} ms p99 {:.2} ms; {errors} errors",
                spec.name, ids.len(), spec.baud,
                row["ping_ms"]["p50"].as_f64().unwrap_or(f64::NAN), row["ping_ms"]["p99"].as_f64().unwrap_or(f64::NAN),
                row["sync_read_ms"]["p50"].as_f64().unwrap_or(f64::NAN), row["sync_read_ms"]["p99"].as_f64().unwrap_or(f64::NAN),
            );
        }
        report.push(row);
    }
    let pcm = crate::audio::Pcm {
        samples: vec![0.0; 48_000],
        sample_rate: 48_000,
    };
    let audio = match crate::clock::AudioClock::open(&pcm, &crate::clock::AudioOptions::default()) {
        Ok(clock) => {
            std::thread::sleep(Duration::from_millis(300));
            serde_json::json!({"device": clock.device(), "output_latency_ms": clock.latency_s() * 1e3})
        }
        Err(e) => serde_json::json!({"error": e.to_string()}),
    };
    let tracking = if args.tracking {
        Some(tracking(robot, buses, args)?)
    } else {
        None
    };
    if args.json {
        let mut doc = serde_json::json!({"buses": report, "audio": audio});
        if let Some(t) = &tracking {
            doc["tracking"] = t.clone();
        }
        println!("{doc}");
    } else {
        match audio.get("output_latency_ms").and_then(|v| v.as_f64()) {
            Some(ms) => println!(
                "sound output `{}`: latency {ms:.1} ms as the device reports it (0: not reported; PulseAudio/PipeWire: add the server's latency)",
                audio["device"].as_str().unwrap_or("?")
            ),
            None => println!("no sound output: {}", audio["error"].as_str().unwrap_or("")),
        }
        println!(
            "the robot file's latency_s ({:.3} s) is the servos' lag plus the sound output's latency",
            robot.latency_s
        );
    }
    Ok(())
}

/// Reads where every joint is, holds it there with no speed cap and turns the torque on; returns
/// the joints' angles in rad.
fn hold_where_they_are(robot: &Robot, buses: &mut [bus::SerialBus]) -> anyhow::Result<Vec<f64>> {
    let n = robot.joints.len();
    let mut start = vec![0.0; n];
    for (b, bus) in buses.iter_mut().enumerate() {
        let ids = robot.bus_ids(b);
        let mut out = vec![Ok(0); ids.len()];
        bus.read_positions(&ids, &mut out)
            .context("reading the joints' positions")?;
        let on_bus: Vec<usize> = (0..n).filter(|&j| robot.joints[j].bus == b).collect();
        let mut goals = Vec::with_capacity(ids.len());
        for (&j, r) in on_bus.iter().zip(out) {
            let ticks = r.with_context(|| format!("reading joint `{}`", robot.joints[j].name))?;
            start[j] = robot.joints[j].from_ticks(ticks);
            goals.push((robot.joints[j].id, ticks));
        }
        let map = RegisterMap::of(robot.buses[b].protocol);
        for &id in &ids {
            bus.write(id, map.speed, &map.encode(map.speed, 0))?;
        }
        bus.write_goals(&goals)
            .context("holding the joints where they are")?;
        bus.set_torque(&ids, true)
            .context("turning the torque on")?;
    }
    Ok(start)
}

/// Moves the watched joints (arms, head) through the tracking probe ([`lag::Probe`]) and fits each
/// one's lag ([`lag::fit_lag`]); the other joints hold where they were found. Torque is on
/// throughout and stays on at the end unless the robot file turns it off after a dance. With
/// `--out`, writes a copy of the robot file with `tracking_lag_s` set to the joints' median lag.
/// Returns the JSON report.
fn tracking(
    robot: &Robot,
    buses: &mut [bus::SerialBus],
    args: &Args,
) -> anyhow::Result<serde_json::Value> {
    let n = robot.joints.len();
    let dt = 1.0 / robot.tick_hz;
    let margin = robot.mapping.soft_margin_rad;
    let watched = crate::retarget::watched_joints(robot, None);
    let probes: Vec<Option<lag::Probe>> = (0..n)
        .map(|j| {
            watched
                .contains(&j)
                .then(|| lag::Probe::of(&robot.joints[j], margin))
                .flatten()
        })
        .collect();
    if probes.iter().all(Option::is_none) {
        bail!("no joint of the robot file both follows the dancer and has room to swing 0.02 rad inside its limits");
    }
    let moving: Vec<&str> = (0..n)
        .filter(|&j| probes[j].is_some())
        .map(|j| robot.joints[j].name.as_str())
        .collect();
    if !args.yes
        && !confirm(&format!(
            "torque goes ON on all {n} joints; {} swing ±0.15 rad about their rest angles for {:.0} s, the others hold still. Continue?",
            moving.join(", "),
            lag::PROBE_FADE_S + lag::PROBE_STEADY_S + 1.0
        ))?
    {
        bail!("no tracking lag measured (confirm, or pass --yes)");
    }
    // Where every joint is now: the held joints stay there, the moving ones start from there.
    let start = hold_where_they_are(robot, buses)?;
    // To the probe's centre at a quarter of each joint's speed limit (at least 1 s), then the probe,
    // then 0.3 s held at the centre.
    let approach_s = (0..n)
        .filter_map(|j| {
            probes[j]
                .map(|p| (p.center_rad - start[j]).abs() / (0.25 * robot.joints[j].max_speed_rad_s))
        })
        .fold(1.0f64, f64::max);
    let probe_s = lag::PROBE_FADE_S + lag::PROBE_STEADY_S;
    let ticks = ((approach_s + probe_s + 0.3) / dt).ceil() as usize;
    let goal_at = |j: usize, t: f64| -> f64 {
        match probes[j] {
            None => start[j],
            Some(p) if t < approach_s => {
                let a = t / approach_s;
                start[j] + (p.center_rad - start[j]) * (3.0 * a * a - 2.0 * a * a * a)
            }
            Some(p) if t < approach_s + probe_s => p.at(t - approach_s),
            Some(p) => p.center_rad,
        }
    };
    let mut sent: Vec<Vec<(f64, f64)>> = vec![Vec::new(); n];
    let mut read: Vec<Vec<(f64, f64)>> = vec![Vec::new(); n];
    let t0 = Instant::now();
    let since = |i: Instant| i.duration_since(t0).as_secs_f64();
    let mut errors = 0usize;
    for k in 0..ticks {
        let due = k as f64 * dt;
        if !args.lockstep {
            let now = t0.elapsed().as_secs_f64();
            if due > now {
                std::thread::sleep(Duration::from_secs_f64(due - now));
            }
        }
        for (b, bus) in buses.iter_mut().enumerate() {
            let on_bus: Vec<usize> = (0..n).filter(|&j| robot.joints[j].bus == b).collect();
            let ids: Vec<u8> = on_bus.iter().map(|&j| robot.joints[j].id).collect();
            let t = if args.lockstep {
                due
            } else {
                t0.elapsed().as_secs_f64()
            };
            let angles: Vec<f64> = on_bus.iter().map(|&j| goal_at(j, t)).collect();
            let goals: Vec<(u8, i32)> = on_bus
                .iter()
                .zip(&angles)
                .map(|(&j, &a)| {
                    let jj = &robot.joints[j];
                    (jj.id, jj.to_ticks(a.clamp(jj.min_rad, jj.max_rad)))
                })
                .collect();
            let w0 = Instant::now();
            bus.write_goals(&goals)
                .context("sending the probe's goals")?;
            let ts = if args.lockstep {
                due
            } else {
                0.5 * (since(w0) + t0.elapsed().as_secs_f64())
            };
            for (&j, &(_, ticks)) in on_bus.iter().zip(&goals) {
                sent[j].push((ts, robot.joints[j].from_ticks(ticks)));
            }
            let mut out = vec![Ok(0); ids.len()];
            let r0 = Instant::now();
            let ok = bus.read_positions(&ids, &mut out).is_ok();
            let tr = if args.lockstep {
                due + dt
            } else {
                0.5 * (since(r0) + t0.elapsed().as_secs_f64())
            };
            for (&j, r) in on_bus.iter().zip(out) {
                match r {
                    Ok(ticks) if ok => read[j].push((tr, robot.joints[j].from_ticks(ticks))),
                    _ => errors += 1,
                }
            }
        }
    }
    if robot.torque_off_at_end {
        for (b, bus) in buses.iter_mut().enumerate() {
            bus.set_torque(&robot.bus_ids(b), false)?;
        }
    }
    let mut fits = Vec::new();
    let mut rows = Vec::new();
    for j in 0..n {
        if probes[j].is_none() {
            continue;
        }
        let fit = lag::fit_lag(
            &sent[j],
            &read[j],
            approach_s + lag::PROBE_FADE_S,
            lag::MAX_LAG_S,
        );
        let name = &robot.joints[j].name;
        match fit {
            Some(f) => {
                if !args.json {
                    println!(
                        "{name:<14} tracking lag {:5.1} ms  follows {:3.0}% of the swing  rms {:.4} rad",
                        f.lag_s * 1e3,
                        f.gain * 100.0,
                        f.rms_rad
                    );
                }
                fits.push(f);
                rows.push(serde_json::json!({"joint": name, "lag_ms": f.lag_s * 1e3, "gain": f.gain, "rms_rad": f.rms_rad, "samples": f.samples}));
            }
            None => {
                eprintln!("warning: `{name}`: too few positions read back to fit its lag");
                rows.push(serde_json::json!({"joint": name, "lag_ms": null}));
            }
        }
    }
    let Some(lag_s) = lag::robot_lag_s(&fits) else {
        bail!("no joint followed the probe (less than a third of its swing): is the torque on, the robot free to move?");
    };
    if !args.json {
        println!(
            "tracking lag {:.0} ms (median of {} joints; the robot file says {:.0} ms); {errors} reads failed",
            lag_s * 1e3,
            fits.len(),
            robot.tracking_lag_s * 1e3
        );
    }
    let mut doc = serde_json::json!({
        "lag_ms": lag_s * 1e3, "file_lag_ms": robot.tracking_lag_s * 1e3,
        "joints": rows, "read_errors": errors, "lockstep": args.lockstep,
    });
    if let Some(out) = &args.out {
        let name = write_robot_copy(&args.robot, out, "lag", |text| {
            edit::set_top_float(text, "tracking_lag_s", lag_s)
        })?;
        eprintln!("wrote {name}: tracking_lag_s = {lag_s:.3}");
        doc["out"] = serde_json::json!(name);
    }
    Ok(doc)
}

/// Writes `out`: the robot file `robot` as `change` edits it (the measured `what` set), checked
/// to validate first. Returns `out`'s name.
fn write_robot_copy(
    robot: &std::path::Path,
    out: &std::path::Path,
    what: &str,
    change: impl FnOnce(&str) -> Result<String, edit::EditError>,
) -> anyhow::Result<String> {
    let text =
        std::fs::read_to_string(robot).with_context(|| format!("reading {}", robot.display()))?;
    let new = change(&text).with_context(|| format!("{}", robot.display()))?;
    let name = out.display().to_string();
    crate::robot::parse_str(&new, &name)
        .with_context(|| format!("the robot file with the measured {what} does not validate"))?;
    std::fs::write(out, &new).with_context(|| format!("writing {name}"))?;
    Ok(name)
}

/// Sends one tick's goals (every joint, radians, clamped into its limits) and reads every joint
/// back: the angles read (None where a read failed) and how many reads failed.
fn send_and_read(
    robot: &Robot,
    buses: &mut [bus::SerialBus],
    angles: &[f64],
) -> anyhow::Result<(Vec<Option<f64>>, usize)> {
    let n = robot.joints.len();
    let mut read = vec![None; n];
    let mut errors = 0;
    for (b, bus) in buses.iter_mut().enumerate() {
        let on_bus: Vec<usize> = (0..n).filter(|&j| robot.joints[j].bus == b).collect();
        let goals: Vec<(u8, i32)> = on_bus
            .iter()
            .map(|&j| {
                let jj = &robot.joints[j];
                (jj.id, jj.to_ticks(angles[j].clamp(jj.min_rad, jj.max_rad)))
            })
            .collect();
        bus.write_goals(&goals).context("sending the goals")?;
        let ids: Vec<u8> = goals.iter().map(|g| g.0).collect();
        let mut out = vec![Ok(0); ids.len()];
        let ok = bus.read_positions(&ids, &mut out).is_ok();
        for (&j, r) in on_bus.iter().zip(out) {
            match r {
                Ok(ticks) if ok => read[j] = Some(robot.joints[j].from_ticks(ticks)),
                _ => errors += 1,
            }
        }
    }
    Ok((read, errors))
}

/// The stance leg's sag ([`sagm::stance_give`]): torque on, from where the joints are to the
/// probe's first pose in 2 s, then the probe ([`sagm::probe_plan`]: the robot file's dance legs
/// stepping in place, arms and head at rest), every joint read back each tick. With `--out`,
/// writes a copy of the robot file with `[legs] support_hip_roll_rad` the measured sag.
fn sag(robot: &Robot, buses: &mut [bus::SerialBus], args: &Args) -> anyhow::Result<()> {
    use crate::setup::sag as sagm;
    let legs = sagm::check_legs(robot)?;
    let roll = sagm::RollJoints::of(robot)?;
    let n = robot.joints.len();
    let dt = 1.0 / robot.tick_hz.max(1.0);
    let plan = sagm::probe_plan(legs, dt);
    const RAMP_S: f64 = 2.0;
    // The ramp to the stance takes longer where a joint starts far from it (below).
    let total_s = RAMP_S + plan.channels.len() as f64 * dt;
    if !args.yes
        && !confirm(&format!(
            "torque goes ON on all {n} joints; the robot stands on its feet and steps in place for {total_s:.0} s (a flat floor, a hand ready to catch it). Continue?"
        ))?
    {
        bail!("no sag measured (confirm, or pass --yes)");
    }
    let start = hold_where_they_are(robot, buses)?;
    let mut first = vec![0.0; n];
    sagm::pose(robot, &plan.channels[0], &mut first);
    // To the stance in RAMP_S, or longer where a joint would pass a quarter of its speed limit.
    let ramp_s = (0..n)
        .map(|j| (first[j] - start[j]).abs() / (0.25 * robot.joints[j].max_speed_rad_s))
        .filter(|s| s.is_finite())
        .fold(RAMP_S, f64::max);
    let ramp_ticks = (ramp_s / dt).ceil() as usize;
    let t0 = Instant::now();
    let wait = |k: usize| {
        if !args.lockstep {
            let due = k as f64 * dt;
            let now = t0.elapsed().as_secs_f64();
            if due > now {
                std::thread::sleep(Duration::from_secs_f64(due - now));
            }
        }
    };
    let mut goal = vec![0.0; n];
    let mut errors = 0;
    for k in 0..ramp_ticks {
        wait(k);
        let a = (k + 1) as f64 / ramp_ticks as f64;
        let s = a * a * (3.0 - 2.0 * a);
        for j in 0..n {
            goal[j] = start[j] + (first[j] - start[j]) * s;
        }
        errors += send_and_read(robot, buses, &goal)?.1;
    }
    let mut read = Vec::with_capacity(plan.channels.len());
    let mut target = vec![0.0; n];
    for (k, legs_now) in plan.channels.iter().enumerate() {
        wait(ramp_ticks + k);
        sagm::pose(robot, legs_now, &mut target);
        // No goal moves faster than its joint's speed limit.
        for j in 0..n {
            let step = robot.joints[j].max_speed_rad_s * dt;
            goal[j] += (target[j] - goal[j]).clamp(-step, step);
        }
        let (angles, e) = send_and_read(robot, buses, &goal)?;
        errors += e;
        // Read a tick after the goal was sent, in the plan's time.
        read.push(((k + 1) as f64 * dt, roll.channels(&angles)));
    }
    if robot.torque_off_at_end {
        for (b, bus) in buses.iter_mut().enumerate() {
            bus.set_torque(&robot.bus_ids(b), false)?;
        }
    }
    let give = sagm::stance_give(&plan, robot.tracking_lag_s, &read)?;
    let value = give.support_hip_roll_rad();
    let mut doc = serde_json::json!({
        "hip_roll_give_rad": give.hip_rad, "ankle_roll_give_rad": give.ankle_rad,
        "samples": give.samples, "support_hip_roll_rad": value,
        "file_support_hip_roll_rad": legs.support_hip_roll_rad,
        "read_errors": errors, "lockstep": args.lockstep,
    });
    if !args.json {
        for (leg, name) in ["left", "right"].iter().enumerate() {
            println!(
                "{name:<5} leg standing alone: hip roll gives {:.3} rad, ankle roll {:.3} rad ({} samples)",
                give.hip_rad[leg], give.ankle_rad[leg], give.samples[leg]
            );
        }
        println!(
            "the stance leg's sag {value:.3} rad (the robot file adds back {:.3}); {errors} reads failed",
            legs.support_hip_roll_rad
        );
    }
    if let Some(out) = &args.out {
        let rounded = (value * 1000.0).round() / 1000.0;
        let name = write_robot_copy(&args.robot, out, "sag", |text| {
            edit::set_table_float(text, "legs", "support_hip_roll_rad", rounded)
        })?;
        eprintln!("wrote {name}: [legs] support_hip_roll_rad = {rounded:.3}");
        doc["out"] = serde_json::json!(name);
    }
    if args.json {
        println!("{doc}");
    }
    Ok(())
}
