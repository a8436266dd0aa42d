//! `danced scan`: lists the servos that answer on a port, with model numbers and firmware.

use crate::bus::{self, Discover};
use crate::robot::Protocol;
use anyhow::{bail, Context};
use std::time::Duration;

/// The protocol named on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ProtocolArg {
    /// Dynamixel Protocol 2.0.
    Dynamixel,
    /// Feetech STS (little-endian words, e.g. STS3215).
    Feetech,
    /// Feetech SCS (big-endian words).
    FeetechScs,
}

impl ProtocolArg {
    fn protocol(self) -> Protocol {
        match self {
            ProtocolArg::Dynamixel => Protocol::Dynamixel2,
            ProtocolArg::Feetech => Protocol::FeetechSts,
            ProtocolArg::FeetechScs => Protocol::FeetechScs,
        }
    }

    fn name(self) -> &'static str {
        match self {
            ProtocolArg::Dynamixel => "dynamixel",
            ProtocolArg::Feetech => "feetech",
            ProtocolArg::FeetechScs => "feetech-scs",
        }
    }

    /// The factory baud rate: 57600 for Dynamixel X servos, 1 Mbaud for Feetech STS/SCS.
    fn default_baud(self) -> u32 {
        match self {
            ProtocolArg::Dynamixel => 57_600,
            _ => 1_000_000,
        }
    }
}

/// Arguments of `danced scan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Serial port (a USB adapter such as /dev/ttyUSB0, or a pseudo-terminal).
    #[arg(long)]
    pub port: String,
    /// Wire protocol of the servos.
    #[arg(long, value_enum)]
    pub protocol: ProtocolArg,
    /// Baud rate [default: 57600 for dynamixel, 1000000 for feetech].
    #[arg(long)]
    pub baud: Option<u32>,
    /// Milliseconds to wait for a reply beyond its time on the wire (Feetech: for each id).
    #[arg(long, default_value_t = 20)]
    pub timeout_ms: u64,
    /// The ids to look for, FIRST-LAST (Feetech pings each in turn; Dynamixel pings all at once and
    /// lists those in the range).
    #[arg(long, default_value = "0-252", value_parser = parse_ids)]
    pub ids: (u8, u8),
    /// Print one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `FIRST-LAST` (or one id) within 0..=252.
fn parse_ids(s: &str) -> Result<(u8, u8), String> {
    let (a, b) = s.split_once('-').unwrap_or((s, s));
    let id = |t: &str| match t.trim().parse::<u8>() {
        Ok(v) if v <= 252 => Ok(v),
        _ => Err(format!(
            "`{t}` is not a servo id: expected 0..=252, as FIRST-LAST (e.g. 1-20)"
        )),
    };
    let (a, b) = (id(a)?, id(b)?);
    if a > b {
        return Err(format!("`{s}`: the first id is above the last"));
    }
    Ok((a, b))
}

/// A name for well-known model numbers.
fn model_name(protocol: Protocol, model: u16) -> Option<&'static str> {
    match (protocol, model) {
        (Protocol::Dynamixel2, 1020) => Some("XM430-W350"),
        (Protocol::Dynamixel2, 1030) => Some("XM430-W210"),
        (Protocol::Dynamixel2, 1060) => Some("XL430-W250"),
        (Protocol::Dynamixel2, 1120) => Some("XM540-W270"),
        (Protocol::FeetechSts, 777) => Some("STS3215"),
        _ => None,
    }
}

/// Runs `danced scan`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let protocol = args.protocol.protocol();
    let baud = args.baud.unwrap_or_else(|| args.protocol.default_baud());
    if baud == 0 {
        bail!("--baud 0: expected a baud rate such as 57600 or 1000000");
    }
    let mut bus = bus::open_port(protocol, &args.port, baud)
        .with_context(|| format!("danced scan --port {}", args.port))?;
    let margin = Duration::from_millis(args.timeout_ms);
    bus.set_margin(margin);
    let (first, last) = args.ids;
    tracing::info!(port = %args.port, protocol = args.protocol.name(), baud, first, last, "scanning");
    let servos = match &mut bus {
        bus::SerialBus::Feetech(b) => {
            b.set_scan_margin(margin);
            b.scan_ids(first..=last)
        }
        other => other.scan().map(|v| {
            v.into_iter()
                .filter(|s| (first..=last).contains(&s.id))
                .collect()
        }),
    }
    .with_context(|| format!("scanning {}", args.port))?;
    if args.json {
        let doc = serde_json::json!({
            "port": args.port,
            "protocol": args.protocol.name(),
            "baud": baud,
            "servos": servos.iter().map(|s| serde_json::json!({"id": s.id, "model": s.model, "firmware": s.firmware})).collect::<Vec<_>>(),
        });
        println!("{doc}");
    } else {
        for s in &servos {
            let name = model_name(protocol, s.model)
                .map(|n| format!(" ({n})"))
                .unwrap_or_default();
            let fw = s
                .firmware
                .map(|f| f.to_string())
                .unwrap_or_else(|| "unknown".into());
            println!("id {:3}  model {:5}{name}  firmware {fw}", s.id, s.model);
        }
    }
    if servos.is_empty() {
        bail!(
            "no servo answered on {} ({} at {baud} baud): check the power, the wiring, --protocol and --baud",
            args.port,
            args.protocol.name()
        );
    }
    eprintln!(
        "{} servo(s) answered on {} ({} at {baud} baud)",
        servos.len(),
        args.port,
        args.protocol.name()
    );
    Ok(())
}
