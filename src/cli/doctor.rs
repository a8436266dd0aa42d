//! `danced doctor`: checks everything a first dance needs and says how to fix what is wrong.

use crate::bus::BusError;
use crate::robot::Robot;
use crate::setup::doctor::{self as dr, Finding, Status};
use crate::setup::regs::{Opener, RegisterMap, SerialOpener};
use crate::setup::Found;
use anyhow::bail;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Arguments of `danced doctor`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot description.
    #[arg(long)]
    pub robot: PathBuf,
    /// Serial port of every bus [default: each bus's port in the robot file].
    #[arg(long)]
    pub port: Option<String>,
    /// Print `{"findings": [...]}` on stdout.
    #[arg(long)]
    pub json: bool,
    /// Skip the sound output check (it plays half a second of silence).
    #[arg(long)]
    pub no_audio: bool,
    /// Milliseconds to wait for a reply beyond its time on the wire.
    #[arg(long, default_value_t = 20)]
    pub timeout_ms: u64,
    /// Where sysfs is mounted (for the USB adapter's latency timer).
    #[arg(long, default_value = "/sys", hide = true)]
    pub sysfs: PathBuf,
}

/// The findings of one bus.
fn bus_findings(robot: &Robot, b: usize, port: &str, args: &Args, out: &mut Vec<Finding>) {
    let spec = &robot.buses[b];
    let map = RegisterMap::of(spec.protocol);
    let joints: Vec<_> = robot.joints.iter().filter(|j| j.bus == b).collect();
    let port_ok = dr::port_finding(Path::new(port));
    let usable = port_ok.status != Status::Fail;
    out.push(port_ok);
    out.push(dr::latency_finding(Path::new(port), &args.sysfs));
    let robot_path = args.robot.display().to_string();
    let not_checked = |out: &mut Vec<Finding>, why: String| {
        for j in &joints {
            out.push(Finding {
                check: "present".into(),
                joint: Some(j.name.clone()),
                id: Some(j.id),
                status: Status::Fail,
                detail: format!("not checked: {why}"),
                fix: Some("fix the port first".into()),
            });
        }
    };
    if !usable {
        not_checked(out, format!("{port} cannot be used"));
        return;
    }
    let mut opener = SerialOpener {
        protocol: spec.protocol,
        port: port.to_string(),
        margin: Duration::from_millis(args.timeout_ms),
    };
    let mut bus = match opener.open(spec.baud) {
        Ok(b) => b,
        Err(e) => {
            not_checked(out, e.to_string());
            return;
        }
    };
    let mut reports = Vec::with_capacity(joints.len());
    for j in &joints {
        // One retry: a reply lost to a busy machine is not a missing servo.
        let first = dr::inspect(bus.as_mut(), &map, j.id);
        let result = match first {
            Err(e) if e.is_recoverable() => dr::inspect(bus.as_mut(), &map, j.id),
            r => r,
        };
        match result {
            Ok(r) => reports.push(Some(r)),
            Err(e @ BusError::Port { .. }) => {
                not_checked(out, e.to_string());
                return;
            }
            Err(e) => {
                tracing::debug!(joint = %j.name, error = %e, "no report");
                reports.push(None);
            }
        }
    }
    drop(bus);
    // Where the missing ones answer, if anywhere.
    let mut elsewhere: Vec<Found> = Vec::new();
    if reports.iter().any(Option::is_none) {
        let others: Vec<u32> = map
            .search_order(spec.baud)
            .into_iter()
            .filter(|&r| r != spec.baud)
            .collect();
        if let Ok(found) = crate::setup::find_all(&mut opener, &others) {
            elsewhere = found;
        }
    }
    let mut delays = Vec::with_capacity(joints.len());
    for (j, r) in joints.iter().zip(&reports) {
        let at = elsewhere.iter().find(|f| f.id == j.id);
        out.extend(dr::servo_findings(
            robot,
            j,
            r.as_ref(),
            at,
            &robot_path,
            port,
        ));
        delays.push(r.as_ref().map_or(0, |r| 2 * r.return_delay as u32));
    }
    out.push(dr::bus_timing(robot, b, &delays));
}

fn audio_finding() -> Finding {
    let pcm = crate::audio::Pcm {
        samples: vec![0.0; 24_000],
        sample_rate: 48_000,
    };
    let opts = crate::clock::AudioOptions::default();
    match crate::clock::AudioClock::open(&pcm, &opts) {
        Ok(clock) => {
            std::thread::sleep(Duration::from_millis(200));
            let ms = clock.latency_s() * 1e3;
            Finding {
                check: "audio".into(),
                joint: None,
                id: None,
                status: Status::Ok,
                detail: format!(
                    "output `{}` at {} Hz, output latency {ms:.1} ms as the device reports it (0 = not reported: measure it and put it in the robot file's latency_s)",
                    clock.device(),
                    clock.sample_rate()
                ),
                fix: None,
            }
        }
        Err(e) => Finding {
            check: "audio".into(),
            joint: None,
            id: None,
            status: Status::Warn,
            detail: format!("no usable sound output ({e}): the dance follows the wall clock, silently"),
            fix: Some("plug in a sound card or check `aplay -l`; ALSA needs libasound2 and the user in group `audio`".into()),
        },
    }
}

/// Runs `danced doctor`; an error (exit status 1) when any check failed.
pub fn run(args: Args) -> anyhow::Result<()> {
    let robot = crate::robot::load(&args.robot)?;
    let mut findings = Vec::new();
    if let Err(e) = robot.check_wire() {
        findings.push(Finding {
            check: "bus_cycle".into(),
            joint: None,
            id: None,
            status: Status::Fail,
            detail: e.to_string(),
            fix: None,
        });
    }
    for b in 0..robot.buses.len() {
        let port = args
            .port
            .clone()
            .unwrap_or_else(|| robot.buses[b].port.clone());
        bus_findings(&robot, b, &port, &args, &mut findings);
    }
    if !args.no_audio {
        findings.push(audio_finding());
    }
    findings.push(dr::cache_finding(
        crate::cache::Cache::default_dir().as_deref(),
    ));
    if args.json {
        println!("{}", serde_json::json!({ "findings": findings }));
    } else {
        let mut ok = 0;
        for f in &findings {
            if f.status == Status::Ok && f.joint.is_some() {
                ok += 1;
                continue;
            }
            let who = match (&f.joint, f.id) {
                (Some(j), Some(id)) => format!(" {j} (id {id})"),
                _ => String::new(),
            };
            let tag = match f.status {
                Status::Ok => "ok  ",
                Status::Warn => "WARN",
                Status::Fail => "FAIL",
            };
            println!("{tag} {}{who}: {}", f.check, f.detail);
            if let Some(fix) = &f.fix {
                println!("     fix: {fix}");
            }
        }
        println!("... and {ok} servo checks ok");
    }
    let fails = findings.iter().filter(|f| f.status == Status::Fail).count();
    let warns = findings.iter().filter(|f| f.status == Status::Warn).count();
    if fails > 0 {
        bail!("{fails} check(s) failed, {warns} warning(s)");
    }
    eprintln!("no check failed ({warns} warning(s))");
    Ok(())
}
