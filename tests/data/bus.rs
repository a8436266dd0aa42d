//! Golden vectors for the servo codecs: bytes on the wire recorded from the official
//! `dynamixel-sdk` 4.1.0 and `feetech-servo-sdk` 1.0.0 (`../shared/data/protocol/golden-packets.json`).
//! Our host encoders must send the same bytes (the spec-correct, stuffed ones where the SDK is
//! wrong), our fake servos must answer with the emulator's bytes, and our host decoders must read
//! the values the SDKs read.

use crate::shared;
use danced::bus::fake::FakeServoSet;
use danced::protocol::{dynamixel as dxl, feetech as ft};
use danced::robot::Protocol;
use serde_json::Value;

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn golden() -> Value {
    let p = shared("protocol/golden-packets.json");
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

fn entry<'a>(list: &'a Value, what_starts: &str) -> &'a Value {
    list.as_array()
        .unwrap()
        .iter()
        .find(|e| e["what"].as_str().unwrap().starts_with(what_starts))
        .unwrap_or_else(|| panic!("no golden entry `{what_starts}`"))
}

fn bytes(e: &Value, field: &str) -> Vec<u8> {
    hex(e[field].as_str().unwrap())
}

/// Every status packet in `bytes`, as (id, error, params).
fn dxl_statuses(bytes: &[u8]) -> Vec<(u8, u8, Vec<u8>)> {
    let mut d = dxl::Decoder::new();
    d.push(bytes);
    let mut v = Vec::new();
    while let Some(r) = d.next_frame() {
        let s = dxl::Status::from_frame(r.unwrap()).unwrap();
        v.push((s.id, s.error, s.params.to_vec()));
    }
    assert_eq!(d.pending(), 0);
    v
}

fn ft_statuses(bytes: &[u8]) -> Vec<(u8, u8, Vec<u8>)> {
    let mut d = ft::Decoder::new();
    d.push(bytes);
    let mut v = Vec::new();
    while let Some(r) = d.next_frame() {
        let s = ft::Status::from_frame(r.unwrap());
        v.push((s.id, s.error, s.params.to_vec()));
    }
    assert_eq!(d.pending(), 0);
    v
}

#[test]
fn dynamixel_host_encoders_send_the_sdk_bytes() {
    let g = golden();
    let list = &g["dynamixel_protocol_2"];
    let mut out = Vec::new();
    dxl::ping(&mut out, 1);
    assert_eq!(out, bytes(entry(list, "ping id 1"), "host_sends"));
    dxl::write(&mut out, 1, 64, &[1]).unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "write1 torque enable"), "host_sends")
    );
    dxl::write(&mut out, 2, 116, &2048u32.to_le_bytes()).unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "write4 goal position"), "host_sends")
    );
    dxl::read(&mut out, 2, 132, 4);
    assert_eq!(
        out,
        bytes(entry(list, "read4 present position"), "host_sends")
    );
    dxl::sync_write(
        &mut out,
        116,
        [
            (1u8, 1024u32.to_le_bytes()),
            (2, 2048u32.to_le_bytes()),
            (3, 3072u32.to_le_bytes()),
        ],
    )
    .unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "sync write goal position"), "host_sends")
    );
    dxl::sync_read(&mut out, 132, 4, &[1, 2, 3]).unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "sync read present position"), "host_sends")
    );
}

#[test]
fn dynamixel_stuffing_is_the_spec_and_the_sdk_unstuffed_packet_still_decodes() {
    let g = golden();
    let e = entry(&g["dynamixel_protocol_2"], "sync write id1 = 0x00FDFFFF");
    let mut out = Vec::new();
    dxl::sync_write(&mut out, 116, [(1u8, 0x00FD_FFFFu32.to_le_bytes())]).unwrap();
    assert_eq!(out, bytes(e, "host_sends"));
    let unstuffed = bytes(e, "sdk_sends_unstuffed");
    assert_ne!(out, unstuffed);
    // Both reach a fake servo as the same goal: ours by the spec, the SDK's because the decoder
    // accepts `FF FF FD` not followed by the stuffing `FD` (it cannot be a header inside a packet
    // whose CRC checks).
    for packet in [out, unstuffed] {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1]);
        assert!(
            set.respond(&packet).is_empty(),
            "nobody answers a sync write"
        );
        assert_eq!(set.goal(1), Some(0x00FD_FFFF));
    }
}

#[test]
fn dynamixel_fakes_answer_with_the_emulator_bytes_and_decode_to_the_sdk_results() {
    let g = golden();
    for e in g["dynamixel_protocol_2"].as_array().unwrap() {
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 2, 3]);
        let reply = set.respond(&bytes(e, "host_sends"));
        assert_eq!(reply, bytes(e, "servo_replies"), "{}", e["what"]);
    }
    let list = &g["dynamixel_protocol_2"];
    let ping = dxl_statuses(&bytes(entry(list, "ping id 1"), "servo_replies"));
    assert_eq!(ping, vec![(1, 0, vec![0xFC, 0x03, 0x34])]);
    assert_eq!(
        u16::from_le_bytes([0xFC, 0x03]),
        1020,
        "the SDK's (1020, 0, 0)"
    );
    let read = dxl_statuses(&bytes(
        entry(list, "read4 present position"),
        "servo_replies",
    ));
    assert_eq!(i32::from_le_bytes(read[0].2[..].try_into().unwrap()), 2048);
    let sync = dxl_statuses(&bytes(
        entry(list, "sync read present position"),
        "servo_replies",
    ));
    assert_eq!(sync.iter().map(|s| s.0).collect::<Vec<_>>(), vec![1, 2, 3]);
    assert!(sync
        .iter()
        .all(|s| s.1 == 0 && s.2 == 2048i32.to_le_bytes()));
}

#[test]
fn feetech_host_encoders_send_the_sdk_bytes() {
    let g = golden();
    let list = &g["feetech_sts"];
    let le = ft::Endian::Little;
    let mut out = Vec::new();
    let mut two = Vec::new();
    ft::ping(&mut out, 1);
    ft::read(&mut two, 1, ft::sts3215::MODEL, 2);
    out.extend_from_slice(&two);
    assert_eq!(out, bytes(entry(list, "ping id 1"), "host_sends"));
    ft::write(&mut out, 1, ft::sts3215::TORQUE_ENABLE, &[1]).unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "write1 torque enable"), "host_sends")
    );
    ft::write(&mut out, 2, ft::sts3215::GOAL_POSITION, &le.word(2048)).unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "write2 goal position"), "host_sends")
    );
    ft::read(&mut out, 2, ft::sts3215::PRESENT_POSITION, 2);
    assert_eq!(
        out,
        bytes(entry(list, "read2 present position"), "host_sends")
    );
    ft::sync_write(
        &mut out,
        42,
        [(1u8, le.word(1024)), (2, le.word(2048)), (3, le.word(3072))],
    )
    .unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "sync write goal position"), "host_sends")
    );
    ft::sync_read(&mut out, 56, 2, &[1, 2, 3]).unwrap();
    assert_eq!(
        out,
        bytes(entry(list, "sync read present position"), "host_sends")
    );
}

#[test]
fn feetech_fakes_answer_with_the_emulator_bytes_and_decode_to_the_sdk_results() {
    let g = golden();
    for e in g["feetech_sts"].as_array().unwrap() {
        let set = FakeServoSet::new(Protocol::FeetechSts, [1, 2, 3]);
        let reply = set.respond(&bytes(e, "host_sends"));
        assert_eq!(reply, bytes(e, "servo_replies"), "{}", e["what"]);
    }
    let list = &g["feetech_sts"];
    let ping = ft_statuses(&bytes(entry(list, "ping id 1"), "servo_replies"));
    assert_eq!(ping, vec![(1, 0, vec![]), (1, 0, vec![0x09, 0x03])]);
    assert_eq!(
        ft::Endian::Little.read([0x09, 0x03]),
        777,
        "the SDK's (777, 0, 0)"
    );
    let sync = ft_statuses(&bytes(
        entry(list, "sync read present position"),
        "servo_replies",
    ));
    assert_eq!(
        sync.iter()
            .map(|s| (s.0, ft::Endian::Little.position([s.2[0], s.2[1]])))
            .collect::<Vec<_>>(),
        vec![(1, 2048), (2, 2048), (3, 2048)]
    );
}
