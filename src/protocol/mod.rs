//! Servo wire protocols: pure codecs for Dynamixel Protocol 2.0 ([`dynamixel`]) and Feetech STS/SCS
//! ([`feetech`]), each with a host side (encode instructions, decode status packets) and a device side
//! (decode instructions, encode status packets) so that fake servos speak the real protocol.
//!
//! No I/O here: encoders append to a caller's `Vec<u8>` (cleared first, so a reused buffer never
//! allocates once it has grown), and a [`Decoder`] accumulates bytes from any source and yields
//! [`Frame`]s, skipping garbage and rejecting packets with a bad length or checksum, after which it
//! resynchronises on the next header.
//!
//! # Why the codec is our own and not `dynamixel2`
//!
//! The `dynamixel2` crate (0.9.1, a dependency) is a host-only library fused to its own serial port
//! type (`serial2`): it has no device side, so fake servos and the simulator could not share its code,
//! and it cannot run over an in-memory transport. It also has faults that matter to a dance tick loop:
//! `sync_read*` returns `Ok` with a shorter list when a servo does not answer (only the `_cb` variants
//! report per-servo errors) and, as it waits for the replies one id at a time, takes the next
//! servo's reply for the silent one's and drops it, so one silent servo loses two; `bulk_read` with more than one servo writes every entry at offset `i`
//! instead of `5 * i` (a malformed packet), its `Bus` needs 1024-byte buffers for more than 22 servos
//! in one sync write, and its byte stuffing misses the pattern in `FF FF FF FD` (the spec's sliding
//! window finds `FF FF FD` there). The framing itself is small (a CRC table, a stuffing state machine,
//! a header scan), so we own it, test it against the ROBOTIS e-manual and the official SDKs' bytes
//! (`tests/data/bus.rs`), and keep `dynamixel2` only as a third-party host in an interop test
//! (`tests/bus_interop.rs`) that drives our fake servos over a pseudo-terminal and reproduces those
//! faults. The Feetech protocol has no maintained Rust crate of comparable quality, so it is ours too.

use std::marker::PhantomData;
use thiserror::Error;

pub mod dynamixel;
pub mod feetech;

/// What is wrong with a packet, on decode or encode.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ProtocolError {
    /// The checksum (Dynamixel CRC-16, Feetech one-byte sum) does not match the packet.
    #[error("{protocol} packet for id {id}: bad checksum (packet says {got:#06x}, bytes give {want:#06x})")]
    BadChecksum {
        protocol: &'static str,
        id: u8,
        got: u16,
        want: u16,
    },
    /// The LENGTH field is outside what the protocol allows.
    #[error("{protocol} packet for id {id}: bad LENGTH field {length} (expected {expected})")]
    BadLength {
        protocol: &'static str,
        id: u8,
        length: usize,
        expected: &'static str,
    },
    /// The id byte is not a servo id or the broadcast id.
    #[error("{protocol} packet: bad id {id:#04x} (expected 0..=252 or broadcast 254)")]
    BadId { protocol: &'static str, id: u8 },
    /// The parameters do not fit the instruction (wrong count, zero length, ...).
    #[error(
        "{protocol} instruction {instruction:#04x}: {params} parameter bytes, expected {expected}"
    )]
    BadParams {
        protocol: &'static str,
        instruction: u8,
        params: usize,
        expected: &'static str,
    },
    /// A status packet where an instruction was expected, or the other way round.
    #[error(
        "{protocol} packet for id {id}: instruction byte {instruction:#04x}, expected {expected}"
    )]
    UnexpectedInstruction {
        protocol: &'static str,
        id: u8,
        instruction: u8,
        expected: &'static str,
    },
    /// An instruction to encode would not fit in one packet.
    #[error("{protocol} packet too large: {length} bytes of LENGTH, at most {max}")]
    TooLarge {
        protocol: &'static str,
        length: usize,
        max: usize,
    },
}

/// One decoded packet: for Dynamixel the instruction byte (`0x55` for a status packet) and the
/// unstuffed parameters (a status packet's error byte is `params[0]`); for Feetech the byte after
/// LENGTH (the instruction of a request, the error byte of a status packet) and the parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame<'a> {
    pub id: u8,
    pub instruction: u8,
    pub params: &'a [u8],
}

/// The outcome of looking for one packet at the start of a byte buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// A valid packet of `consumed` bytes (garbage before it included); its parameters were
    /// written to the caller's buffer.
    Frame {
        consumed: usize,
        id: u8,
        instruction: u8,
    },
    /// No complete packet yet; the first `garbage` bytes can never start one and may be dropped.
    NeedMore { garbage: usize },
    /// A packet header whose packet is invalid; drop `consumed` bytes (up to just past the bad
    /// header, so a packet hidden inside it is still found) and look again.
    Invalid {
        consumed: usize,
        error: ProtocolError,
    },
}

/// A packet framing: finds, checks and unpacks one packet at the start of a buffer.
pub trait Framing {
    /// Looks for a packet at the start of `input`, writing its parameters to `params` (cleared
    /// first).
    fn parse(input: &[u8], params: &mut Vec<u8>) -> Step;
}

/// A streaming packet decoder: push bytes as they arrive, take frames out.
///
/// It never allocates once its buffers have grown to the largest packet seen, never panics on any
/// bytes, and resynchronises after garbage or a bad packet.
#[derive(Debug)]
pub struct Decoder<F> {
    buf: Vec<u8>,
    start: usize,
    params: Vec<u8>,
    skipped: u64,
    _framing: PhantomData<F>,
}

impl<F: Framing> Default for Decoder<F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Framing> Decoder<F> {
    /// An empty decoder with room for a few kilobytes of input.
    pub fn new() -> Self {
        Decoder {
            buf: Vec::with_capacity(4096),
            start: 0,
            params: Vec::with_capacity(1024),
            skipped: 0,
            _framing: PhantomData,
        }
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Drops everything buffered.
    pub fn clear(&mut self) {
        self.buf.clear();
        self.start = 0;
    }

    /// Bytes buffered and not yet consumed.
    pub fn pending(&self) -> usize {
        self.buf.len() - self.start
    }

    /// How many garbage bytes (outside any packet) were dropped so far.
    pub fn skipped_bytes(&self) -> u64 {
        self.skipped
    }

    /// The next packet, `Some(Err)` for a bad packet that was dropped, or `None` when more bytes
    /// are needed.
    pub fn next_frame(&mut self) -> Option<Result<Frame<'_>, ProtocolError>> {
        let step = F::parse(&self.buf[self.start..], &mut self.params);
        match step {
            Step::Frame {
                consumed,
                id,
                instruction,
            } => {
                self.start += consumed;
                Some(Ok(Frame {
                    id,
                    instruction,
                    params: &self.params,
                }))
            }
            Step::NeedMore { garbage } => {
                self.start += garbage;
                self.skipped += garbage as u64;
                if self.start == self.buf.len() {
                    self.clear();
                }
                None
            }
            Step::Invalid { consumed, error } => {
                self.start += consumed.max(1).min(self.buf.len() - self.start);
                Some(Err(error))
            }
        }
    }

    /// Gives up on a packet that is still incomplete (its length may be corrupted, or the rest
    /// will never come): drops its first byte so that packets buffered behind it can be found.
    /// Returns whether anything was dropped.
    pub fn give_up_pending(&mut self) -> bool {
        if self.pending() == 0 {
            return false;
        }
        self.start += 1;
        self.skipped += 1;
        true
    }
}

/// The names of the set bits of a status byte, comma-separated; `fallback` names a byte with none
/// of the known bits set.
pub(crate) fn describe_bits(bits: u8, names: &[(u8, &str)], fallback: &str) -> String {
    let v: Vec<&str> = names
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
        .collect();
    if v.is_empty() {
        format!("{fallback} {bits:#04x}")
    } else {
        v.join(", ")
    }
}

impl ProtocolError {
    /// An instruction whose parameters do not have the shape it needs.
    pub(crate) fn bad_params(
        protocol: &'static str,
        instruction: u8,
        params: usize,
        expected: &'static str,
    ) -> Self {
        ProtocolError::BadParams {
            protocol,
            instruction,
            params,
            expected,
        }
    }
}

#[cfg(test)]
mod props {
    use super::*;
    use proptest::prelude::*;

    /// Bytes rich in header fragments (`FF`, `FD`, `00`), to stress the header scan.
    fn nasty() -> impl Strategy<Value = u8> {
        prop_oneof![Just(0xFFu8), Just(0xFD), Just(0x00), any::<u8>()]
    }

    /// Drains a decoder completely, giving up on stuck packets: must terminate.
    fn drain<F: Framing>(d: &mut Decoder<F>) -> Vec<(u8, u8, Vec<u8>)> {
        let mut frames = Vec::new();
        let mut steps = 0usize;
        loop {
            steps += 1;
            assert!(steps < 1_000_000, "the decoder does not make progress");
            let r = d
                .next_frame()
                .map(|r| r.map(|f| (f.id, f.instruction, f.params.to_vec())));
            match r {
                Some(Ok(f)) => frames.push(f),
                Some(Err(_)) => {}
                None => {
                    if !d.give_up_pending() {
                        return frames;
                    }
                }
            }
        }
    }

    proptest! {
        #[test]
        fn dynamixel_never_panics_and_always_drains(bytes in prop::collection::vec(nasty(), 0..600), split in 0usize..600) {
            let mut d = dynamixel::Decoder::new();
            let split = split.min(bytes.len());
            d.push(&bytes[..split]);
            while let Some(_r) = d.next_frame() {}
            d.push(&bytes[split..]);
            drain(&mut d);
            prop_assert_eq!(d.pending(), 0);
        }

        #[test]
        fn feetech_never_panics_and_always_drains(bytes in prop::collection::vec(nasty(), 0..600), split in 0usize..600) {
            let mut d = feetech::Decoder::new();
            let split = split.min(bytes.len());
            d.push(&bytes[..split]);
            while let Some(_r) = d.next_frame() {}
            d.push(&bytes[split..]);
            drain(&mut d);
            prop_assert_eq!(d.pending(), 0);
        }

        #[test]
        fn dynamixel_resynchronises_after_garbage(
            garbage in prop::collection::vec(nasty(), 0..200),
            id in 0u8..=252,
            params in prop::collection::vec(nasty(), 0..60),
        ) {
            let mut packet = Vec::new();
            dynamixel::status(&mut packet, id, 0, &params).unwrap();
            let mut d = dynamixel::Decoder::new();
            d.push(&garbage);
            d.push(&packet);
            let mut want = vec![0u8];
            want.extend_from_slice(&params);
            let frames = drain(&mut d);
            prop_assert!(frames.contains(&(id, 0x55, want)), "lost the packet after {:02x?}", garbage);
        }

        #[test]
        fn feetech_resynchronises_after_garbage(
            garbage in prop::collection::vec(0u8..0xFF, 0..200),
            trailing_ff in any::<bool>(),
            id in 0u8..=252,
            params in prop::collection::vec(nasty(), 0..60),
        ) {
            let mut packet = Vec::new();
            feetech::status(&mut packet, id, 0, &params).unwrap();
            let mut d = feetech::Decoder::new();
            d.push(&garbage);
            if trailing_ff {
                d.push(&[0xFF]);
            }
            d.push(&packet);
            let frames = drain(&mut d);
            prop_assert!(frames.contains(&(id, 0, params.clone())), "lost the packet after {:02x?}", garbage);
        }

        #[test]
        fn dynamixel_stuffing_round_trips(id in 0u8..=252, instruction in 1u8..0x55, params in prop::collection::vec(nasty(), 0..300)) {
            let mut out = Vec::new();
            let mut w = dynamixel::PacketWriter::begin(&mut out, id, instruction);
            w.bytes(&params);
            w.finish().unwrap();
            // After the header, FF FF FD appears only stuffed, as FF FF FD FD.
            let body = &out[8..out.len() - 2];
            let unstuffed = body.windows(3).enumerate().any(|(k, w)| w == [0xFF, 0xFF, 0xFD] && body.get(k + 3) != Some(&0xFD));
            prop_assert!(!unstuffed, "unstuffed pattern in {:02x?}", body);
            let mut d = dynamixel::Decoder::new();
            d.push(&out);
            let f = d.next_frame().unwrap().unwrap();
            prop_assert_eq!((f.id, f.instruction, f.params), (id, instruction, &params[..]));
        }

        #[test]
        fn a_flipped_byte_is_never_taken_for_the_packet(params in prop::collection::vec(any::<u8>(), 1..40), at in any::<prop::sample::Index>(), bit in 0u8..8) {
            let mut out = Vec::new();
            dynamixel::status(&mut out, 1, 0, &params).unwrap();
            let k = at.index(out.len());
            out[k] ^= 1 << bit;
            let mut d = dynamixel::Decoder::new();
            d.push(&out);
            let mut want = vec![0u8];
            want.extend_from_slice(&params);
            prop_assert!(!drain(&mut d).contains(&(1, 0x55, want)));
        }
    }
}
