//! What the fuzz targets share: the check of a servo protocol's decoder and device side, run by
//! the `dynamixel` and `feetech` targets with their own codec.

use danced::bus::fake::FakeServoSet;
use danced::bus::Protocol;
use danced::protocol::{Decoder, Frame, Framing};

/// Feeds `data` to a decoder of framing `F`: its first byte is the chunk size less one, the rest
/// the bytes, pushed chunk by chunk. The decoder must make progress (a step budget), drain, and
/// every frame found must re-encode to itself; `parse` reads each frame as a status and an
/// instruction, `encode` writes a packet of `(id, instruction, params)` into `out` (`false` when
/// it does not fit). Then a fake servo set of `protocol` answers the bytes without panicking.
pub fn codec<F: Framing>(
    data: &[u8],
    protocol: Protocol,
    parse: impl Fn(Frame<'_>),
    encode: impl Fn(&mut Vec<u8>, u8, u8, &[u8]) -> bool,
) {
    let (chunk, bytes) = match data.split_first() {
        Some((&c, rest)) => (c as usize + 1, rest),
        None => return,
    };
    let mut d = Decoder::<F>::new();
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
            let f = Frame {
                id: frame.0,
                instruction: frame.1,
                params: &frame.2,
            };
            parse(f);
            let mut out = Vec::new();
            if encode(&mut out, frame.0, frame.1, &frame.2) {
                let mut again = Decoder::<F>::new();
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

    let set = FakeServoSet::new(protocol, [1, 2, 3]).manual_clock();
    set.set_recording(false);
    let _ = set.respond(bytes);
}

/// [`codec`] with the framing, status, instruction and packet writer of one module of
/// `danced::protocol` (`dynamixel` or `feetech`), whose names are the same in both.
#[macro_export]
macro_rules! check_codec {
    ($data:expr, $module:ident, $framing:ident, $protocol:expr) => {{
        use danced::protocol::$module::{$framing, Instruction, PacketWriter, Status};
        $crate::codec::<$framing>(
            $data,
            $protocol,
            |f| {
                let _ = Status::from_frame(f);
                let _ = Instruction::parse(f);
            },
            |out, id, instruction, params| {
                let mut w = PacketWriter::begin(out, id, instruction);
                w.bytes(params);
                w.finish().is_ok()
            },
        )
    }};
}
