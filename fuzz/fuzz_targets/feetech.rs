//! Fuzzes the Feetech STS/SCS decoder, host and device side: any bytes, delivered in any
//! chunks, never panic, always drain, and every frame found re-encodes to itself. The fake servo
//! set (the device side end to end) must answer any bytes without panicking.
#![no_main]

use danced::bus::fake::FakeServoSet;
use danced::protocol::feetech::{self as ft, Instruction, PacketWriter, Status};
use danced::robot::Protocol;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (chunk, bytes) = match data.split_first() {
        Some((&c, rest)) => (c as usize + 1, rest),
        None => return,
    };
    let mut d = ft::Decoder::new();
    let mut budget = 4 * bytes.len() + 16;
    for part in bytes.chunks(chunk) {
        d.push(part);
        loop {
            budget = budget
                .checked_sub(1)
                .expect("the decoder does not make progress");
            let frame = match d.next_frame() {
                Some(Ok(f)) => (f.id, f.instruction, f.params.to_vec()),
                Some(Err(_)) => continue,
                None => break,
            };
            let f = danced::protocol::Frame {
                id: frame.0,
                instruction: frame.1,
                params: &frame.2,
            };
            let _ = Status::from_frame(f);
            let _ = Instruction::parse(f);
            let mut out = Vec::new();
            let mut w = PacketWriter::begin(&mut out, frame.0, frame.1);
            w.bytes(&frame.2);
            if w.finish().is_ok() {
                let mut again = ft::Decoder::new();
                again.push(&out);
                let g = again.next_frame().expect("a frame").expect("a valid frame");
                assert_eq!(
                    (g.id, g.instruction, g.params),
                    (frame.0, frame.1, &frame.2[..])
                );
            }
        }
    }
    while d.give_up_pending() {
        while d.next_frame().is_some() {
            budget = budget
                .checked_sub(1)
                .expect("the decoder does not make progress");
        }
    }
    assert_eq!(d.pending(), 0);

    let set = FakeServoSet::new(Protocol::FeetechSts, [1, 2, 3]).manual_clock();
    set.set_recording(false);
    let _ = set.respond(bytes);
});
