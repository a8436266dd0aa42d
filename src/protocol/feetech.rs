//! Feetech STS and SCS packets: header `FF FF`, id, LENGTH (parameters + 2), instruction (a status
//! packet has its error byte here), parameters, checksum `!(id + LENGTH + instruction + params)`.
//! STS servos (e.g. STS3215) keep 16-bit registers little-endian, SCS servos big-endian: the codec
//! moves bytes; [`Endian`] converts words.
//!
//! Host side: [`ping`], [`read`], [`write()`], [`sync_read`], [`sync_write`] encode instructions;
//! [`Status::from_frame`] reads a status packet. Device side: [`Instruction::parse`] reads an
//! instruction; [`status`] encodes the reply.

use super::{Frame, Framing, ProtocolError, Step};

const NAME: &str = "Feetech";

/// The broadcast id.
pub const BROADCAST: u8 = 0xFE;

/// Instruction bytes.
pub mod instruction {
    pub const PING: u8 = 0x01;
    pub const READ: u8 = 0x02;
    pub const WRITE: u8 = 0x03;
    pub const REG_WRITE: u8 = 0x04;
    pub const ACTION: u8 = 0x05;
    pub const RESET: u8 = 0x06;
    pub const SYNC_READ: u8 = 0x82;
    pub const SYNC_WRITE: u8 = 0x83;
}

/// Bits of a status packet's error byte (hardware errors).
pub mod error {
    pub const VOLTAGE: u8 = 0x01;
    pub const ANGLE_SENSOR: u8 = 0x02;
    pub const OVERHEAT: u8 = 0x04;
    pub const OVERCURRENT: u8 = 0x08;
    pub const OVERLOAD: u8 = 0x20;

    /// The names of the set bits, comma-separated.
    pub fn describe(bits: u8) -> String {
        let names = [
            (VOLTAGE, "voltage"),
            (ANGLE_SENSOR, "angle sensor"),
            (OVERHEAT, "overheating"),
            (OVERCURRENT, "overcurrent"),
            (OVERLOAD, "overload"),
        ];
        crate::protocol::describe_bits(bits, &names, "error byte")
    }
}

/// The STS3215 memory table (model number 777); SCS servos use the same addresses, big-endian.
pub mod sts3215 {
    pub const MODEL_NUMBER: u16 = 777;
    /// Firmware major and minor version (1 byte each).
    pub const FIRMWARE_MAJOR: u8 = 0;
    pub const FIRMWARE_MINOR: u8 = 1;
    /// Model number (2 bytes).
    pub const MODEL: u8 = 3;
    pub const ID: u8 = 5;
    pub const BAUD_RATE: u8 = 6;
    /// Return delay (1 byte, 2 µs units).
    pub const RETURN_DELAY: u8 = 7;
    /// Min/max angle limit (2 bytes each, ticks).
    pub const MIN_ANGLE: u8 = 9;
    pub const MAX_ANGLE: u8 = 11;
    pub const MAX_TEMPERATURE: u8 = 13;
    /// Max/min input voltage (1 byte each, 0.1 V units).
    pub const MAX_VOLTAGE: u8 = 14;
    pub const MIN_VOLTAGE: u8 = 15;
    /// Operating mode (1 byte; 0 = position servo).
    pub const OPERATING_MODE: u8 = 33;
    pub const OPERATING_MODE_POSITION: u8 = 0;
    /// The EEPROM area ends here; EEPROM writes are saved across power-off only while [`LOCK`] is 0.
    pub const EEPROM_END: u8 = 40;
    /// Baud rate register values, index = register value.
    pub const BAUDS: [u32; 8] = [
        1_000_000, 500_000, 250_000, 128_000, 115_200, 76_800, 57_600, 38_400,
    ];
    pub const TORQUE_ENABLE: u8 = 40;
    pub const ACCELERATION: u8 = 41;
    /// Goal position (2 bytes).
    pub const GOAL_POSITION: u8 = 42;
    pub const GOAL_TIME: u8 = 44;
    pub const GOAL_SPEED: u8 = 46;
    /// EEPROM lock (1 byte): 1 (at power-up) = EEPROM writes are lost at power-off, 0 = saved.
    pub const LOCK: u8 = 55;
    /// Present position (2 bytes).
    pub const PRESENT_POSITION: u8 = 56;
    pub const PRESENT_SPEED: u8 = 58;
    pub const PRESENT_LOAD: u8 = 60;
    /// Present voltage (1 byte, 0.1 V units).
    pub const PRESENT_VOLTAGE: u8 = 62;
    pub const PRESENT_TEMPERATURE: u8 = 63;
    pub const STATUS: u8 = 65;
    pub const MOVING: u8 = 66;
    pub const PRESENT_CURRENT: u8 = 69;
    /// Bytes of memory table the fakes model.
    pub const TABLE_SIZE: usize = 128;
}

/// Byte order of 16-bit registers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endian {
    /// STS series.
    Little,
    /// SCS series.
    Big,
}

impl Endian {
    /// The two bytes of `v`.
    pub fn word(self, v: u16) -> [u8; 2] {
        match self {
            Endian::Little => v.to_le_bytes(),
            Endian::Big => v.to_be_bytes(),
        }
    }

    /// The word in two bytes.
    pub fn read(self, b: [u8; 2]) -> u16 {
        match self {
            Endian::Little => u16::from_le_bytes(b),
            Endian::Big => u16::from_be_bytes(b),
        }
    }

    /// A position word: STS keeps the sign in bit 15 (sign and magnitude), SCS is unsigned.
    pub fn position_word(self, ticks: i32) -> [u8; 2] {
        let w = match self {
            Endian::Little if ticks < 0 => 0x8000 | (ticks.unsigned_abs().min(0x7FFF) as u16),
            Endian::Little => ticks.min(0x7FFF) as u16,
            Endian::Big => ticks.clamp(0, 0xFFFF) as u16,
        };
        self.word(w)
    }

    /// The position in a word (see [`Endian::position_word`]).
    pub fn position(self, b: [u8; 2]) -> i32 {
        let w = self.read(b);
        match self {
            Endian::Little if w & 0x8000 != 0 => -((w & 0x7FFF) as i32),
            _ => w as i32,
        }
    }
}

fn checksum(body: &[u8]) -> u8 {
    !body.iter().fold(0u8, |s, &b| s.wrapping_add(b))
}

/// Writes one packet into a buffer.
#[derive(Debug)]
pub struct PacketWriter<'a> {
    out: &'a mut Vec<u8>,
}

impl<'a> PacketWriter<'a> {
    /// Starts a packet for `id` with `instruction` (or a status packet's error byte); clears `out`.
    pub fn begin(out: &'a mut Vec<u8>, id: u8, instruction: u8) -> Self {
        out.clear();
        out.extend_from_slice(&[0xFF, 0xFF, id, 0, instruction]);
        PacketWriter { out }
    }

    /// Appends one parameter byte.
    pub fn u8(&mut self, b: u8) -> &mut Self {
        self.out.push(b);
        self
    }

    /// Appends parameter bytes.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.out.extend_from_slice(b);
        self
    }

    /// Fills in LENGTH and appends the checksum.
    pub fn finish(self) -> Result<(), ProtocolError> {
        let length = self.out.len() - 5 + 2;
        if length > 0xFF {
            return Err(ProtocolError::TooLarge {
                protocol: NAME,
                length,
                max: 0xFF,
            });
        }
        self.out[3] = length as u8;
        let c = checksum(&self.out[2..]);
        self.out.push(c);
        Ok(())
    }
}

/// `out` = a ping of `id`.
pub fn ping(out: &mut Vec<u8>, id: u8) {
    PacketWriter::begin(out, id, instruction::PING)
        .finish()
        .expect("a ping always fits");
}

/// `out` = a read of `length` bytes at `address` from `id`.
pub fn read(out: &mut Vec<u8>, id: u8, address: u8, length: u8) {
    let mut w = PacketWriter::begin(out, id, instruction::READ);
    w.u8(address).u8(length);
    w.finish().expect("a read always fits");
}

/// `out` = a write of `data` at `address` to `id`.
pub fn write(out: &mut Vec<u8>, id: u8, address: u8, data: &[u8]) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, id, instruction::WRITE);
    w.u8(address).bytes(data);
    w.finish()
}

/// `out` = one sync read of `length` bytes at `address` from each of `ids`; they answer in order.
pub fn sync_read(
    out: &mut Vec<u8>,
    address: u8,
    length: u8,
    ids: &[u8],
) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, BROADCAST, instruction::SYNC_READ);
    w.u8(address).u8(length).bytes(ids);
    w.finish()
}

/// `out` = one sync write of `N` bytes at `address`, `(id, data)` per servo (nobody answers).
pub fn sync_write<const N: usize>(
    out: &mut Vec<u8>,
    address: u8,
    items: impl IntoIterator<Item = (u8, [u8; N])>,
) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, BROADCAST, instruction::SYNC_WRITE);
    w.u8(address).u8(N as u8);
    for (id, data) in items {
        w.u8(id).bytes(&data);
    }
    w.finish()
}

/// `out` = a status packet from `id` with the `error` byte and `params` (device side).
pub fn status(out: &mut Vec<u8>, id: u8, error: u8, params: &[u8]) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, id, error);
    w.bytes(params);
    w.finish()
}

/// The Feetech packet framing.
#[derive(Debug, Clone, Copy)]
pub struct FeetechFraming;

/// A decoder of Feetech packets.
pub type Decoder = super::Decoder<FeetechFraming>;

/// Where the first possible header starts: `FF FF` not followed by a third `FF` (an id is never
/// `FF`), or a lone `FF` at the very end.
fn find_header(input: &[u8]) -> usize {
    let mut i = 0;
    while i < input.len() {
        if input[i] == 0xFF {
            match (input.get(i + 1), input.get(i + 2)) {
                (None, _) => return i,
                (Some(0xFF), Some(0xFF)) => {}
                (Some(0xFF), _) => return i,
                _ => {}
            }
        }
        i += 1;
    }
    input.len()
}

impl Framing for FeetechFraming {
    fn parse(input: &[u8], params: &mut Vec<u8>) -> Step {
        let i = find_header(input);
        let p = &input[i..];
        if p.len() < 4 {
            return Step::NeedMore { garbage: i };
        }
        let id = p[2];
        if id == 0xFD {
            return Step::Invalid {
                consumed: i + 1,
                error: ProtocolError::BadId { protocol: NAME, id },
            };
        }
        let length = p[3] as usize;
        if length < 2 {
            let error = ProtocolError::BadLength {
                protocol: NAME,
                id,
                length,
                expected: "2..=255",
            };
            return Step::Invalid {
                consumed: i + 1,
                error,
            };
        }
        let total = 4 + length;
        if p.len() < total {
            return Step::NeedMore { garbage: i };
        }
        let want = checksum(&p[2..total - 1]);
        let got = p[total - 1];
        if got != want {
            let error = ProtocolError::BadChecksum {
                protocol: NAME,
                id,
                got: got as u16,
                want: want as u16,
            };
            return Step::Invalid {
                consumed: i + 1,
                error,
            };
        }
        params.clear();
        params.extend_from_slice(&p[5..total - 1]);
        Step::Frame {
            consumed: i + total,
            id,
            instruction: p[4],
        }
    }
}

/// A status packet (host side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Status<'a> {
    pub id: u8,
    /// Hardware error bits (see [`error`]); 0 when all is well.
    pub error: u8,
    pub params: &'a [u8],
}

impl<'a> Status<'a> {
    /// The status packet in a frame. Feetech status packets are told from instructions only by
    /// context (who sent them), so every frame reads as one.
    pub fn from_frame(frame: Frame<'a>) -> Self {
        Status {
            id: frame.id,
            error: frame.instruction,
            params: frame.params,
        }
    }
}

/// An instruction packet's meaning (device side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Instruction<'a> {
    Ping,
    Read {
        address: u8,
        length: u8,
    },
    Write {
        address: u8,
        data: &'a [u8],
    },
    SyncRead {
        address: u8,
        length: u8,
        ids: &'a [u8],
    },
    /// `data` is `length + 1` bytes per servo: its id, then its bytes.
    SyncWrite {
        address: u8,
        length: u8,
        data: &'a [u8],
    },
    Other {
        instruction: u8,
        params: &'a [u8],
    },
}

fn bad(instruction: u8, params: usize, expected: &'static str) -> ProtocolError {
    ProtocolError::bad_params(NAME, instruction, params, expected)
}

impl<'a> Instruction<'a> {
    /// The instruction in a frame.
    pub fn parse(frame: Frame<'a>) -> Result<Self, ProtocolError> {
        use instruction::*;
        let p = frame.params;
        Ok(match frame.instruction {
            PING if p.is_empty() => Instruction::Ping,
            PING => return Err(bad(PING, p.len(), "0")),
            READ if p.len() == 2 && p[1] > 0 => Instruction::Read {
                address: p[0],
                length: p[1],
            },
            READ => return Err(bad(READ, p.len(), "address and length > 0")),
            WRITE if p.len() > 1 => Instruction::Write {
                address: p[0],
                data: &p[1..],
            },
            WRITE => return Err(bad(WRITE, p.len(), "an address and at least one byte")),
            SYNC_READ if p.len() > 2 && p[1] > 0 => Instruction::SyncRead {
                address: p[0],
                length: p[1],
                ids: &p[2..],
            },
            SYNC_READ => {
                return Err(bad(
                    SYNC_READ,
                    p.len(),
                    "address, length > 0 and at least one id",
                ))
            }
            SYNC_WRITE if p.len() > 2 && p[1] > 0 && (p.len() - 2) % (p[1] as usize + 1) == 0 => {
                Instruction::SyncWrite {
                    address: p[0],
                    length: p[1],
                    data: &p[2..],
                }
            }
            SYNC_WRITE => {
                return Err(bad(
                    SYNC_WRITE,
                    p.len(),
                    "address, length > 0 and (1 + length) bytes per servo",
                ))
            }
            other => Instruction::Other {
                instruction: other,
                params: p,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|b| u8::from_str_radix(b, 16).unwrap())
            .collect()
    }

    #[test]
    fn encodes_the_sdk_packets() {
        let mut out = Vec::new();
        ping(&mut out, 1);
        assert_eq!(out, hex("ff ff 01 02 01 fb"));
        read(&mut out, 1, sts3215::MODEL, 2);
        assert_eq!(out, hex("ff ff 01 04 02 03 02 f3"));
        write(
            &mut out,
            2,
            sts3215::GOAL_POSITION,
            &Endian::Little.word(2048),
        )
        .unwrap();
        assert_eq!(out, hex("ff ff 02 05 03 2a 00 08 c3"));
        sync_write(
            &mut out,
            42,
            [
                (1u8, Endian::Little.word(1024)),
                (2, Endian::Little.word(2048)),
                (3, Endian::Little.word(3072)),
            ],
        )
        .unwrap();
        assert_eq!(
            out,
            hex("ff ff fe 0d 83 2a 02 01 00 04 02 00 08 03 00 0c 27")
        );
        sync_read(&mut out, 56, 2, &[1, 2, 3]).unwrap();
        assert_eq!(out, hex("ff ff fe 07 82 38 02 01 02 03 38"));
    }

    #[test]
    fn decodes_status_and_resynchronises() {
        let mut stream = hex("00 ff 17 ff ff ff 01 04 00 09 03 ee");
        stream.extend_from_slice(&hex("ff ff 02 04 00 00 08 f0")); // bad checksum (f1)
        stream.extend_from_slice(&hex("ff ff 02 04 00 00 08 f1"));
        let mut d = Decoder::new();
        d.push(&stream);
        let f = d.next_frame().unwrap().unwrap();
        let s = Status::from_frame(f);
        assert_eq!((s.id, s.error, s.params), (1, 0, &[0x09u8, 0x03][..]));
        assert_eq!(Endian::Little.read([s.params[0], s.params[1]]), 777);
        assert!(matches!(
            d.next_frame(),
            Some(Err(ProtocolError::BadChecksum { id: 2, .. }))
        ));
        let mut found = None;
        while let Some(r) = d.next_frame() {
            if let Ok(f) = r {
                found = Some((f.id, f.params.to_vec()));
            }
        }
        assert_eq!(found, Some((2, vec![0x00, 0x08])));
    }

    #[test]
    fn rejects_bad_length() {
        let mut d = Decoder::new();
        d.push(&hex("ff ff 01 01 00 fd"));
        assert!(matches!(
            d.next_frame(),
            Some(Err(ProtocolError::BadLength { length: 1, .. }))
        ));
    }

    #[test]
    fn words_and_positions_by_endianness() {
        assert_eq!(Endian::Big.word(0x1234), [0x12, 0x34]);
        assert_eq!(Endian::Little.word(0x1234), [0x34, 0x12]);
        assert_eq!(
            Endian::Little.position(Endian::Little.position_word(-100)),
            -100
        );
        assert_eq!(Endian::Little.position_word(-1), [0x01, 0x80]);
        assert_eq!(Endian::Big.position(Endian::Big.position_word(1000)), 1000);
    }

    #[test]
    fn parses_instructions() {
        let f = Frame {
            id: 0xFE,
            instruction: instruction::SYNC_WRITE,
            params: &[42, 2, 1, 0, 4, 2, 0, 8],
        };
        assert_eq!(
            Instruction::parse(f).unwrap(),
            Instruction::SyncWrite {
                address: 42,
                length: 2,
                data: &[1, 0, 4, 2, 0, 8]
            }
        );
        let f = Frame {
            id: 0xFE,
            instruction: instruction::SYNC_WRITE,
            params: &[42, 2, 1, 0],
        };
        assert!(Instruction::parse(f).is_err());
        let f = Frame {
            id: 1,
            instruction: instruction::READ,
            params: &[56, 0],
        };
        assert!(Instruction::parse(f).is_err());
    }
}
