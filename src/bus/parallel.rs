//! Several buses (one per port) in one control cycle, each on its own thread, so a cycle takes as
//! long as the slowest bus rather than the sum of them ([`super::wire::check_buses`] checks each bus
//! on its own for the same reason).

use super::{BusError, ServoBus};

/// One bus's share of a control cycle: the goals to write, then the ids to read into `out`.
#[derive(Debug)]
pub struct Cycle<'a> {
    pub goals: &'a [(u8, i32)],
    pub ids: &'a [u8],
    pub out: &'a mut [Result<i32, BusError>],
}

fn one<B: ServoBus>(bus: &mut B, c: &mut Cycle<'_>) -> Result<(), BusError> {
    bus.write_goals(c.goals)?;
    bus.read_positions(c.ids, c.out)
}

/// Runs `cycles[k]` on `buses[k]`, all at once; `results[k]` is bus `k`'s outer result.
/// The three slices must have the same length (else a [`BusError::BadRequest`] for every bus).
pub fn cycle_all<B: ServoBus>(
    buses: &mut [B],
    cycles: &mut [Cycle<'_>],
    results: &mut [Result<(), BusError>],
) {
    if buses.len() != cycles.len() || buses.len() != results.len() {
        let detail = format!(
            "{} buses, {} cycles, {} result slots",
            buses.len(),
            cycles.len(),
            results.len()
        );
        for r in results.iter_mut() {
            *r = Err(BusError::BadRequest {
                detail: detail.clone(),
            });
        }
        return;
    }
    if buses.len() == 1 {
        results[0] = one(&mut buses[0], &mut cycles[0]);
        return;
    }
    std::thread::scope(|s| {
        for ((bus, c), r) in buses
            .iter_mut()
            .zip(cycles.iter_mut())
            .zip(results.iter_mut())
        {
            s.spawn(move || *r = one(bus, c));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::dynamixel::DynamixelBus;
    use crate::bus::fake::{FakeServoSet, Fault};
    use crate::bus::Protocol;
    use std::time::Duration;

    #[test]
    fn each_bus_gets_its_goals_and_its_results() {
        let a = FakeServoSet::new(Protocol::Dynamixel2, [1, 2]);
        let b = FakeServoSet::new(Protocol::Dynamixel2, [1, 3]);
        a.set_time_constant(Duration::ZERO);
        b.set_time_constant(Duration::ZERO);
        b.set_fault(3, Fault::Silent);
        let (ta, _sa) = a.connect();
        let (tb, _sb) = b.connect();
        let margin = Duration::from_millis(100);
        let mut buses = vec![
            DynamixelBus::new(ta, "a", 1_000_000).with_margin(margin),
            DynamixelBus::new(tb, "b", 1_000_000).with_margin(margin),
        ];
        for bus in buses.iter_mut() {
            bus.set_torque(&[1, 2, 3], true).unwrap();
        }
        let (mut out_a, mut out_b) = (vec![Ok(0); 2], vec![Ok(0); 2]);
        let mut cycles = [
            Cycle {
                goals: &[(1, 100), (2, 200)],
                ids: &[1, 2],
                out: &mut out_a,
            },
            Cycle {
                goals: &[(1, 300), (3, 400)],
                ids: &[1, 3],
                out: &mut out_b,
            },
        ];
        let mut results = [Ok(()), Ok(())];
        cycle_all(&mut buses, &mut cycles, &mut results);
        assert_eq!(results, [Ok(()), Ok(())]);
        assert_eq!(out_a, vec![Ok(100), Ok(200)]);
        assert_eq!(out_b[0], Ok(300));
        assert!(matches!(out_b[1], Err(BusError::Timeout { id: 3, .. })));
        assert_eq!((a.goal(1), b.goal(1)), (Some(100), Some(300)));
    }

    #[test]
    fn mismatched_slices_are_a_bad_request() {
        let a = FakeServoSet::new(Protocol::Dynamixel2, [1]);
        let (ta, _sa) = a.connect();
        let mut buses = vec![DynamixelBus::new(ta, "a", 1_000_000)];
        let mut results = [Ok(())];
        cycle_all(&mut buses, &mut [], &mut results);
        assert!(matches!(results[0], Err(BusError::BadRequest { .. })));
    }
}
