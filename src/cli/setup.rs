//! `danced setup`: gives a servo straight out of the box its joint's id, the bus's baud rate and
//! a zero return delay, with that servo alone on the bus (`--all` walks through every joint).

use crate::robot::{Joint, Robot};
use crate::setup::regs::{Opener, RegisterMap, SerialOpener};
use crate::setup::{self as su, Target};
use anyhow::{bail, Context};
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::Duration;

/// Arguments of `danced setup`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot description (joint ids, the bus's baud rate).
    #[arg(long)]
    pub robot: PathBuf,
    /// Serial port [default: the joint's bus's port in the robot file].
    #[arg(long)]
    pub port: Option<String>,
    /// The joint whose servo is alone on the bus.
    #[arg(long, required_unless_present = "all", conflicts_with = "all")]
    pub joint: Option<String>,
    /// Every joint in turn, each plugged in alone when asked.
    #[arg(long)]
    pub all: bool,
    /// Write without asking (otherwise each change is confirmed on stdin).
    #[arg(long)]
    pub yes: bool,
    /// Milliseconds to wait for a reply beyond its time on the wire.
    #[arg(long, default_value_t = 20)]
    pub timeout_ms: u64,
}

/// Asks a yes/no question on stderr and reads the answer from stdin (end of input is "no").
pub(crate) fn confirm(question: &str) -> anyhow::Result<bool> {
    eprint!("{question} [y/N] ");
    std::io::stderr().flush().ok();
    let mut line = String::new();
    let n = std::io::stdin().lock().read_line(&mut line)?;
    Ok(n > 0 && matches!(line.trim().to_ascii_lowercase().as_str(), "y" | "yes"))
}

/// Shows a message and waits for a line on stdin; `None` at end of input, else the line.
pub(crate) fn wait_enter(message: &str) -> anyhow::Result<Option<String>> {
    eprint!("{message} ");
    std::io::stderr().flush().ok();
    let mut line = String::new();
    let n = std::io::stdin().lock().read_line(&mut line)?;
    Ok((n > 0).then(|| line.trim().to_string()))
}

/// The port of `joint`'s bus, or the override.
pub(crate) fn port_of<'a>(robot: &'a Robot, joint: &Joint, over: &'a Option<String>) -> &'a str {
    over.as_deref()
        .unwrap_or(robot.buses[joint.bus].port.as_str())
}

fn target(robot: &Robot, joint: &Joint) -> Target {
    Target {
        joint: joint.name.clone(),
        id: joint.id,
        baud: robot.buses[joint.bus].baud,
        return_delay: 0,
        model: joint.model.model_number,
        model_name: joint.model.name.clone(),
    }
}

/// Sets up the servo of `joint`, alone on its bus. Returns whether anything was written.
fn one(robot: &Robot, joint: &Joint, args: &Args) -> anyhow::Result<bool> {
    let spec = &robot.buses[joint.bus];
    let port = port_of(robot, joint, &args.port).to_string();
    let map = RegisterMap::of(spec.protocol);
    let mut opener = SerialOpener {
        protocol: spec.protocol,
        port: port.clone(),
        margin: Duration::from_millis(args.timeout_ms),
    };
    let t = target(robot, joint);
    let bauds = map.search_order(spec.baud);
    eprintln!(
        "looking for the servo of `{}` on {port} ({}) at {} baud rates...",
        joint.name,
        spec.protocol.name(),
        bauds.len()
    );
    let found = su::find_all(&mut opener, &bauds)?;
    let the = su::the_one(&found, &bauds)?;
    eprintln!(
        "found: id {} at {} baud, model {}",
        the.id, the.baud, the.model
    );
    let return_delay = {
        let mut bus = opener.open(the.baud)?;
        let b = bus
            .read(the.id, map.return_delay)
            .context("reading the return delay")?;
        map.value(&b) as u8
    };
    let changes = su::plan(&the, return_delay, &t)?;
    if changes.is_empty() {
        eprintln!(
            "`{}` is already set up: id {}, {} baud, return delay 0",
            joint.name, t.id, t.baud
        );
        return Ok(false);
    }
    eprintln!("to make it joint `{}`:", joint.name);
    for c in &changes {
        eprintln!("  {c}");
    }
    if !args.yes && !confirm("write these settings to the servo (torque goes off first)?")? {
        bail!("nothing written (confirm, or pass --yes)");
    }
    let a = su::apply(&mut opener, map, &the, &changes)?;
    println!(
        "`{}` set up: id {}, {} baud, return delay {} µs (checked at the new settings)",
        joint.name,
        a.id,
        a.baud,
        2 * a.return_delay as u32
    );
    Ok(true)
}

/// Runs `danced setup`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let robot = crate::robot::load(&args.robot)?;
    if let Some(name) = &args.joint {
        let Some(k) = robot.joint_index(name) else {
            let names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
            bail!(
                "--joint {name}: no such joint in {} (joints: {})",
                args.robot.display(),
                names.join(", ")
            );
        };
        one(&robot, &robot.joints[k], &args)?;
        return Ok(());
    }
    let mut done = 0;
    for joint in &robot.joints {
        let port = port_of(&robot, joint, &args.port);
        let msg = format!(
            "plug in `{}` (id {}) alone on {port} and press enter (s: skip, q: quit):",
            joint.name, joint.id
        );
        match wait_enter(&msg)?.as_deref() {
            None | Some("q") => break,
            Some("s") => continue,
            _ => {}
        }
        match one(&robot, joint, &args) {
            Ok(_) => done += 1,
            Err(e) => eprintln!("`{}`: {e:#}", joint.name),
        }
    }
    eprintln!("{done} of {} joints set up", robot.joints.len());
    if done < robot.joints.len() {
        bail!(
            "{} joints not set up: run again with --joint NAME for each",
            robot.joints.len() - done
        );
    }
    Ok(())
}
