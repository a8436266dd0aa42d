//! Interoperability: the third-party `dynamixel2` 0.9.1 host library drives our fake Dynamixel
//! servos over a pseudo-terminal. What works proves our device side speaks Protocol 2.0 as
//! another implementation does; the faults of that crate that made us own the codec (see
//! `danced::protocol`) are reproduced here, each next to what our bus does instead.

use danced::bus::dynamixel::DynamixelBus;
use danced::bus::fake::{FakeServoSet, Fault};
use danced::bus::transport::{Pty, SerialTransport, Transport};
use danced::bus::{BusError, ServoBus};
use danced::protocol::dynamixel as dxl;
use danced::robot::Protocol;
use dynamixel2::instructions::{BulkReadData, SyncWriteData};
use std::time::{Duration, Instant};

fn third_party_bus(
    set: &FakeServoSet,
) -> (
    dynamixel2::Bus<Vec<u8>, Vec<u8>>,
    danced::bus::fake::FakeServer,
) {
    let (path, server) = set.open_pty().unwrap();
    (dynamixel2::Bus::open(&path, 1_000_000).unwrap(), server)
}

#[test]
fn dynamixel2_pings_reads_writes_and_syncs_with_our_fake_servos() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 2, 3]);
    set.set_time_constant(Duration::ZERO);
    let (mut bus, _server) = third_party_bus(&set);

    let ping = bus.ping(2).unwrap();
    assert_eq!(
        (ping.motor_id, ping.data.model, ping.data.firmware),
        (2, 1020, 52)
    );
    let mut found: Vec<u8> = bus
        .scan()
        .unwrap()
        .into_iter()
        .map(|r| r.unwrap().motor_id)
        .collect();
    found.sort();
    assert_eq!(found, vec![1, 2, 3]);

    bus.write_u8(1, dxl::xm430::TORQUE_ENABLE, 1).unwrap();
    assert_eq!(set.torque(1), Some(true));
    bus.write_u32(1, dxl::xm430::GOAL_POSITION, 3000).unwrap();
    assert_eq!(set.goal(1), Some(3000));
    assert_eq!(
        bus.read_u32(1, dxl::xm430::PRESENT_POSITION).unwrap().data,
        3000
    );

    for id in 1..=3 {
        bus.write_u8(id, dxl::xm430::TORQUE_ENABLE, 1).unwrap();
    }
    let goals = [
        SyncWriteData {
            motor_id: 1,
            data: 1111u32,
        },
        SyncWriteData {
            motor_id: 2,
            data: 2222,
        },
        SyncWriteData {
            motor_id: 3,
            data: 3333,
        },
    ];
    bus.sync_write_u32(dxl::xm430::GOAL_POSITION, &goals)
        .unwrap();
    let read = bus
        .sync_read_u32(&[1, 2, 3], dxl::xm430::PRESENT_POSITION)
        .unwrap();
    assert_eq!(
        read.iter()
            .map(|r| (r.motor_id, r.data))
            .collect::<Vec<_>>(),
        vec![(1, 1111), (2, 2222), (3, 3333)]
    );
}

#[test]
fn fault_sync_read_returns_ok_with_fewer_entries_when_a_servo_is_silent() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 2, 3]);
    set.set_fault(2, Fault::Silent);
    let (mut bus, _server) = third_party_bus(&set);
    let read = bus
        .sync_read_u32(&[1, 2, 3], dxl::xm430::PRESENT_POSITION)
        .unwrap();
    // dynamixel2 0.9.1: Ok with a shorter list that looks like success. Worse, it waits for the
    // replies one by one, so servo 3's reply is read as servo 2's (a wrong id, dropped) and servo
    // 3 then times out: one silent servo loses the one after it too.
    assert_eq!(read.iter().map(|r| r.motor_id).collect::<Vec<_>>(), vec![1]);
    // The `_cb` variant reports errors, for both servos.
    let mut errors = 0;
    bus.sync_read_u32_cb(&[1, 2, 3], dxl::xm430::PRESENT_POSITION, |r| {
        errors += r.is_err() as usize
    })
    .unwrap();
    assert_eq!(errors, 2);

    // Ours: one result per id asked, the silent one a timeout in its slot.
    let (t, _server2) = set.connect();
    let mut ours =
        DynamixelBus::new(t, "memory", 1_000_000).with_margin(Duration::from_millis(150));
    let mut out = vec![Ok(0); 3];
    ours.read_positions(&[1, 2, 3], &mut out).unwrap();
    assert!(out[0].is_ok() && out[2].is_ok());
    assert!(matches!(out[1], Err(BusError::Timeout { id: 2, .. })));
}

#[test]
fn fault_bulk_read_of_two_servos_sends_a_malformed_packet() {
    let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 2]);
    let (mut bus, _server) = third_party_bus(&set);
    set.take_received();
    let reads = [
        BulkReadData {
            motor_id: 1,
            address: 132,
            count: 4,
        },
        BulkReadData {
            motor_id: 2,
            address: 146,
            count: 1,
        },
    ];
    let mut answered = 0;
    bus.bulk_read_cb(&reads, |_, r| answered += r.is_ok() as usize)
        .unwrap();
    let got = set
        .take_received()
        .into_iter()
        .find(|r| r.instruction == dxl::instruction::BULK_READ)
        .expect("a bulk read arrived");
    // The spec: 5 bytes per servo (id, address, length), one after the other.
    let spec = [1u8, 132, 0, 4, 0, 2, 146, 0, 1, 0];
    assert_ne!(
        got.params, spec,
        "dynamixel2 0.9.1 writes entry i at offset i, not 5 * i"
    );
    assert_eq!(
        &got.params[..6],
        &[1, 2, 146, 0, 1, 0],
        "the second entry overwrote the first from byte 1"
    );
    assert!(answered < 2, "so servo 2 was never asked properly");
}

#[test]
fn fault_default_buffers_cannot_sync_write_more_than_22_servos() {
    let ids: Vec<u8> = (1..=23).collect();
    let set = FakeServoSet::new(Protocol::Dynamixel2, ids.clone());
    let (mut bus, _server) = third_party_bus(&set);
    let goals = |n: usize| {
        ids[..n]
            .iter()
            .map(|&id| SyncWriteData {
                motor_id: id,
                data: 2000u32,
            })
            .collect::<Vec<_>>()
    };
    bus.sync_write_u32(116, goals(22)).unwrap();
    assert!(
        bus.sync_write_u32(116, goals(23)).is_err(),
        "128-byte buffers: 23 servos do not fit"
    );
    let deadline = Instant::now() + Duration::from_secs(5);
    while set.goals().len() < 22 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(set.goals().len(), 22);

    // Ours grows its buffer once and then reuses it: 23 servos (or 253) are fine.
    let (t, _server2) = set.connect();
    let mut ours = DynamixelBus::new(t, "memory", 1_000_000);
    set.take_goals();
    ours.write_goals(&ids.iter().map(|&id| (id, 1234)).collect::<Vec<_>>())
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while set.goals().len() < 23 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(set.goals().len(), 23);
}

#[test]
fn fault_byte_stuffing_misses_ff_ff_fd_after_a_third_ff() {
    // Capture what dynamixel2 sends, raw, on the device side of a pseudo-terminal.
    let pty = Pty::open().unwrap();
    let mut bus = dynamixel2::Bus::open(pty.slave_path(), 1_000_000).unwrap();
    let mut device = pty.into_master();
    let data = [0xFFu8, 0xFF, 0xFF, 0xFD, 0xFD];
    bus.sync_write(200, 5, [SyncWriteData { motor_id: 1, data }])
        .unwrap();
    let mut theirs = Vec::new();
    let mut buf = [0u8; 64];
    let deadline = Instant::now() + Duration::from_secs(2);
    while theirs.len() < 20 {
        let n = device.read(&mut buf, deadline).unwrap();
        assert!(n > 0, "timed out after {theirs:02x?}");
        theirs.extend_from_slice(&buf[..n]);
    }
    let mut ours = Vec::new();
    let mut w = dxl::PacketWriter::begin(&mut ours, dxl::BROADCAST, dxl::instruction::SYNC_WRITE);
    w.u16(200).u16(5).u8(1).bytes(&data);
    w.finish().unwrap();
    assert_eq!(
        ours.len(),
        theirs.len() + 1,
        "the spec stuffs FF FF FD inside FF FF FF FD: ours {ours:02x?}, theirs {theirs:02x?}"
    );
    // A spec-compliant device unstuffs their packet to 4 data bytes for a 5-byte write and rejects
    // it; ours arrives whole.
    let set = FakeServoSet::new(Protocol::Dynamixel2, [1]);
    set.respond(&theirs);
    assert_eq!(
        set.register(1, 204),
        Some(0),
        "their packet did not write the last byte"
    );
    set.respond(&ours);
    assert_eq!(
        (200..205)
            .map(|a| set.register(1, a).unwrap())
            .collect::<Vec<_>>(),
        data
    );
}

#[test]
fn our_bus_and_dynamixel2_agree_over_the_same_pty_kind() {
    // Both hosts, one after the other, on fresh pseudo-terminals to the same servo set.
    let set = FakeServoSet::new(Protocol::Dynamixel2, [5, 6]);
    set.set_time_constant(Duration::ZERO);
    let (path, _server) = set.open_pty().unwrap();
    let mut ours = DynamixelBus::new(
        SerialTransport::open(path.to_str().unwrap(), 1_000_000).unwrap(),
        "pty",
        1_000_000,
    )
    .with_margin(Duration::from_millis(300));
    ours.set_torque(&[5, 6], true).unwrap();
    ours.write_goals(&[(5, 100), (6, -200)]).unwrap();
    // Our read after our writes on one pty: the writes have landed before the other host reads.
    let mut out = vec![Ok(0); 2];
    ours.read_positions(&[5, 6], &mut out).unwrap();
    assert_eq!(out, vec![Ok(100), Ok(-200)]);
    drop(ours);
    let (mut theirs, _server2) = third_party_bus(&set);
    let read = theirs
        .sync_read_u32(&[5, 6], dxl::xm430::PRESENT_POSITION)
        .unwrap();
    assert_eq!(
        read.iter().map(|r| r.data as i32).collect::<Vec<_>>(),
        vec![100, -200]
    );
}
