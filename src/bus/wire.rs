//! The wire-time model: bytes on the wire per control cycle (one sync write of goal positions, one
//! sync read of present positions and its replies) and the cycle rate a baud can carry, so that a
//! robot whose tick rate its buses cannot carry is refused at start, with the numbers.
//!
//! A byte is 10 bits on the wire (start, 8 data, stop). The model counts packet bytes only: it
//! assumes the servos' return delay is set to 0 and ignores adapter latency, so it is a lower bound
//! on the cycle time; [`check_buses`] therefore keeps [`HEADROOM`] of each cycle free. Buses on
//! different ports run in parallel, so each bus is checked on its own.

use crate::bus::{BusSpec, Protocol};
use std::time::Duration;
use thiserror::Error;

/// The share of a tick the bus traffic may fill; the rest is left for turnaround and latency.
pub const HEADROOM: f64 = 0.8;

/// Bytes of one control cycle: (sync write, read requests, all replies).
pub fn cycle_bytes(protocol: Protocol, n_servos: usize) -> (usize, usize, usize) {
    let n = n_servos;
    match protocol {
        // header 4, id, length 2, instruction, params, CRC 2; params: address 2, length 2, then
        // 5 bytes per servo (write) or 1 (read); a reply: 11 + 4 data bytes.
        Protocol::Dynamixel2 => (14 + 5 * n, 14 + n, 15 * n),
        // header 2, id, length, instruction, params, checksum; params: address, length, then 3 bytes
        // per servo (write) or 1 (read); a reply: 6 + 2 data bytes.
        Protocol::FeetechSts => (8 + 3 * n, 8 + n, 8 * n),
        // SCS has no sync read: one 8-byte read request per servo.
        Protocol::FeetechScs => (8 + 3 * n, 8 * n, 8 * n),
    }
}

/// How long `bytes` take on the wire at `baud`.
pub fn bytes_time(bytes: usize, baud: u32) -> Duration {
    Duration::from_nanos((bytes as u64 * 10 * 1_000_000_000).div_ceil(baud.max(1) as u64))
}

/// Wire time of one control cycle (sync write + sync read + replies) of `n_servos` at `baud`.
pub fn cycle_time(protocol: Protocol, baud: u32, n_servos: usize) -> Duration {
    let (w, r, replies) = cycle_bytes(protocol, n_servos);
    bytes_time(w + r + replies, baud)
}

/// The most control cycles per second the wire can carry.
pub fn max_rate(protocol: Protocol, baud: u32, n_servos: usize) -> f64 {
    1.0 / cycle_time(protocol, baud, n_servos).as_secs_f64()
}

/// The load of one bus of a robot.
#[derive(Clone, Debug, PartialEq)]
pub struct BusLoad {
    pub bus: String,
    pub port: String,
    pub protocol: Protocol,
    pub baud: u32,
    pub servos: usize,
    pub cycle: Duration,
    pub max_rate_hz: f64,
}

/// A robot whose tick rate a bus cannot carry.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum WireError {
    #[error(
        "bus `{bus}` ({port}, {protocol:?} at {baud} baud, {servos} servos) cannot carry {tick_hz} Hz: \
         a cycle takes {cycle_us} µs on the wire, so at most {max_hz:.1} Hz with {headroom_pct}% of each tick \
         for traffic; lower tick_hz, raise the baud or split the servos over more buses"
    )]
    TooSlow {
        bus: String,
        port: String,
        protocol: Protocol,
        baud: u32,
        servos: usize,
        tick_hz: f64,
        cycle_us: u64,
        max_hz: f64,
        headroom_pct: u32,
    },
}

/// The load of each bus, given with the number of servos on it, at `tick_hz` control cycles per
/// second; or an error naming the first bus that cannot carry that rate.
pub fn check_buses<'a>(
    tick_hz: f64,
    buses: impl IntoIterator<Item = (&'a BusSpec, usize)>,
) -> Result<Vec<BusLoad>, WireError> {
    let buses = buses.into_iter();
    let mut loads = Vec::with_capacity(buses.size_hint().0);
    for (spec, servos) in buses {
        let cycle = cycle_time(spec.protocol, spec.baud, servos);
        let max_rate_hz = HEADROOM / cycle.as_secs_f64();
        if servos > 0 && tick_hz > max_rate_hz {
            return Err(WireError::TooSlow {
                bus: spec.name.clone(),
                port: spec.port.clone(),
                protocol: spec.protocol,
                baud: spec.baud,
                servos,
                tick_hz,
                cycle_us: cycle.as_micros() as u64,
                max_hz: max_rate_hz,
                headroom_pct: (HEADROOM * 100.0).round() as u32,
            });
        }
        loads.push(BusLoad {
            bus: spec.name.clone(),
            port: spec.port.clone(),
            protocol: spec.protocol,
            baud: spec.baud,
            servos,
            cycle,
            max_rate_hz,
        });
    }
    Ok(loads)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{dynamixel, feetech};

    #[test]
    fn byte_counts_match_the_encoders() {
        let ids: Vec<u8> = (1..=20).collect();
        let mut out = Vec::new();
        let (w, r, replies) = cycle_bytes(Protocol::Dynamixel2, 20);
        dynamixel::sync_write(
            &mut out,
            116,
            ids.iter().map(|&i| (i, 2048i32.to_le_bytes())),
        )
        .unwrap();
        assert_eq!(out.len(), w);
        dynamixel::sync_read(&mut out, 132, 4, &ids).unwrap();
        assert_eq!(out.len(), r);
        dynamixel::status(&mut out, 1, 0, &[0, 8, 0, 0]).unwrap();
        assert_eq!(out.len() * 20, replies);

        assert_eq!(
            cycle_bytes(Protocol::FeetechScs, 20),
            (68, 160, 160),
            "SCS reads one servo at a time"
        );
        let (w, r, replies) = cycle_bytes(Protocol::FeetechSts, 20);
        feetech::sync_write(&mut out, 42, ids.iter().map(|&i| (i, [0, 8]))).unwrap();
        assert_eq!(out.len(), w);
        feetech::sync_read(&mut out, 56, 2, &ids).unwrap();
        assert_eq!(out.len(), r);
        feetech::status(&mut out, 1, 0, &[0, 8]).unwrap();
        assert_eq!(out.len() * 20, replies);
    }

    #[test]
    fn one_megabaud_carries_20_dynamixels_at_200_hz_but_57600_does_not() {
        // 114 + 34 + 300 = 448 bytes = 4480 bits.
        assert_eq!(
            cycle_time(Protocol::Dynamixel2, 1_000_000, 20),
            Duration::from_micros(4480)
        );
        assert!((max_rate(Protocol::Dynamixel2, 1_000_000, 20) - 223.2).abs() < 0.1);
        assert!(max_rate(Protocol::Dynamixel2, 57_600, 20) < 13.0);
    }

    fn body(baud: u32) -> BusSpec {
        BusSpec {
            name: "body".into(),
            protocol: Protocol::Dynamixel2,
            port: "/dev/ttyUSB0".into(),
            baud,
        }
    }

    #[test]
    fn refuses_a_robot_its_bus_cannot_carry_with_the_numbers() {
        let loads = check_buses(100.0, [(&body(1_000_000), 20)]).unwrap();
        assert_eq!(loads[0].servos, 20);
        let err = check_buses(100.0, [(&body(57_600), 20)]).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("bus `body`") && msg.contains("57600 baud") && msg.contains("20 servos"),
            "{msg}"
        );
        assert!(msg.contains("100 Hz"), "{msg}");
    }
}
