//! Dynamixel Protocol 2.0 packets: header `FF FF FD 00`, id, LENGTH (little-endian, counts the
//! instruction, the stuffed parameters and the CRC), instruction, parameters, CRC-16 (poly 0x8005).
//! Byte stuffing: inside the instruction's parameters, `FF FF FD` is followed by an extra `FD`.
//!
//! Host side: [`ping`], [`read`], [`write()`], [`sync_read`], [`sync_write`], [`reboot`] encode
//! instructions; [`Status::from_frame`] reads a status packet. Device side: [`Instruction::parse`]
//! reads an instruction; [`status`] encodes the reply. [`Framing`](DynamixelFraming) finds packets.

use super::{Frame, Framing, ProtocolError, Step};

const NAME: &str = "Dynamixel 2.0";

/// The packet header.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// The broadcast id (every servo executes; only ping and sync/bulk read are answered).
pub const BROADCAST: u8 = 0xFE;
/// Largest LENGTH field this codec accepts or writes (a sync write to 253 servos of 8 bytes fits,
/// with room for stuffing).
pub const MAX_LENGTH: usize = 4096;

/// Instruction bytes.
pub mod instruction {
    pub const PING: u8 = 0x01;
    pub const READ: u8 = 0x02;
    pub const WRITE: u8 = 0x03;
    pub const REG_WRITE: u8 = 0x04;
    pub const ACTION: u8 = 0x05;
    pub const FACTORY_RESET: u8 = 0x06;
    pub const REBOOT: u8 = 0x08;
    pub const CLEAR: u8 = 0x10;
    pub const STATUS: u8 = 0x55;
    pub const SYNC_READ: u8 = 0x82;
    pub const SYNC_WRITE: u8 = 0x83;
    pub const BULK_READ: u8 = 0x92;
    pub const BULK_WRITE: u8 = 0x93;
}

/// Error numbers in the low 7 bits of a status packet's error byte.
pub mod error {
    /// The alert bit: the servo has a hardware error; read its Hardware Error Status register.
    pub const ALERT: u8 = 0x80;
    pub const RESULT_FAIL: u8 = 1;
    pub const INSTRUCTION: u8 = 2;
    pub const CRC: u8 = 3;
    pub const DATA_RANGE: u8 = 4;
    pub const DATA_LENGTH: u8 = 5;
    pub const DATA_LIMIT: u8 = 6;
    pub const ACCESS: u8 = 7;

    /// What an error number means, as the e-manual names it.
    pub fn describe(number: u8) -> &'static str {
        match number {
            0 => "no error",
            RESULT_FAIL => "result fail",
            INSTRUCTION => "instruction error",
            CRC => "CRC error (the servo received a corrupted packet)",
            DATA_RANGE => "data range error",
            DATA_LENGTH => "data length error",
            DATA_LIMIT => "data limit error",
            ACCESS => "access error",
            _ => "unknown error",
        }
    }
}

/// The XM430 control table (X series, e.g. XM430-W350, model number 1020): register addresses.
pub mod xm430 {
    pub const MODEL_NUMBER: u16 = 1020;
    /// Model number register (2 bytes).
    pub const MODEL: u16 = 0;
    /// Firmware version (1 byte).
    pub const FIRMWARE: u16 = 6;
    pub const ID: u16 = 7;
    pub const BAUD_RATE: u16 = 8;
    /// Return Delay Time (1 byte, 2 µs units; factory 250 = 500 µs).
    pub const RETURN_DELAY: u16 = 9;
    /// Operating Mode (1 byte; 3 = position control, 4 = extended position, 16 = PWM).
    pub const OPERATING_MODE: u16 = 11;
    pub const OPERATING_MODE_POSITION: u8 = 3;
    pub const TEMPERATURE_LIMIT: u16 = 31;
    /// Max/Min Voltage Limit (2 bytes each, 0.1 V units).
    pub const MAX_VOLTAGE_LIMIT: u16 = 32;
    pub const MIN_VOLTAGE_LIMIT: u16 = 34;
    /// Max/Min Position Limit (4 bytes each, ticks).
    pub const MAX_POSITION_LIMIT: u16 = 48;
    pub const MIN_POSITION_LIMIT: u16 = 52;
    /// The EEPROM area ends here: writes below it are refused (access error) while torque is on.
    pub const EEPROM_END: u16 = 64;
    /// Profile Velocity (4 bytes, 0.229 rev/min units; 0 = as fast as it can).
    pub const PROFILE_VELOCITY: u16 = 112;
    /// Baud Rate register values, index = register value.
    pub const BAUDS: [u32; 8] = [
        9_600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000,
    ];
    pub const TORQUE_ENABLE: u16 = 64;
    pub const LED: u16 = 65;
    pub const STATUS_RETURN_LEVEL: u16 = 68;
    /// Hardware Error Status (1 byte), bits in [`hardware`].
    pub const HARDWARE_ERROR: u16 = 70;
    /// Goal Position (4 bytes, signed).
    pub const GOAL_POSITION: u16 = 116;
    pub const MOVING: u16 = 122;
    pub const PRESENT_CURRENT: u16 = 126;
    pub const PRESENT_VELOCITY: u16 = 128;
    /// Present Position (4 bytes, signed).
    pub const PRESENT_POSITION: u16 = 132;
    /// Present Input Voltage (2 bytes, 0.1 V units).
    pub const PRESENT_INPUT_VOLTAGE: u16 = 144;
    pub const PRESENT_TEMPERATURE: u16 = 146;
    /// Bytes of control table the fakes model.
    pub const TABLE_SIZE: usize = 256;

    /// Bits of the Hardware Error Status register.
    pub mod hardware {
        pub const INPUT_VOLTAGE: u8 = 0x01;
        pub const OVERHEATING: u8 = 0x04;
        pub const MOTOR_ENCODER: u8 = 0x08;
        pub const ELECTRICAL_SHOCK: u8 = 0x10;
        pub const OVERLOAD: u8 = 0x20;

        /// The names of the set bits, comma-separated.
        pub fn describe(bits: u8) -> String {
            let names = [
                (INPUT_VOLTAGE, "input voltage"),
                (OVERHEATING, "overheating"),
                (MOTOR_ENCODER, "motor encoder"),
                (ELECTRICAL_SHOCK, "electrical shock"),
                (OVERLOAD, "overload"),
            ];
            crate::protocol::describe_bits(bits, &names, "hardware error status")
        }
    }
}

const CRC_TABLE: [u16; 256] = {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// The Protocol 2.0 CRC-16 (polynomial 0x8005, initial value 0, not reflected) of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0u16, |crc, &b| {
        (crc << 8) ^ CRC_TABLE[(((crc >> 8) as u8) ^ b) as usize]
    })
}

/// Byte-stuffing state: how much of `FF FF FD` the bytes so far end with (3 = all of it).
#[derive(Clone, Copy, Debug, Default)]
struct Stuffing(u8);

impl Stuffing {
    fn feed(&mut self, b: u8) {
        self.0 = match (self.0, b) {
            (0, 0xFF) => 1,
            (1 | 2, 0xFF) => 2,
            (2, 0xFD) => 3,
            _ => 0,
        };
    }
}

/// Writes one packet into a buffer, stuffing the parameters as they come.
#[derive(Debug)]
pub struct PacketWriter<'a> {
    out: &'a mut Vec<u8>,
    stuffing: Stuffing,
}

impl<'a> PacketWriter<'a> {
    /// Starts a packet for `id` with `instruction` (clears `out`).
    pub fn begin(out: &'a mut Vec<u8>, id: u8, instruction: u8) -> Self {
        out.clear();
        out.extend_from_slice(&[0xFF, 0xFF, 0xFD, 0x00, id, 0, 0, instruction]);
        PacketWriter {
            out,
            stuffing: Stuffing::default(),
        }
    }

    /// Appends one parameter byte.
    pub fn u8(&mut self, b: u8) -> &mut Self {
        self.out.push(b);
        self.stuffing.feed(b);
        if self.stuffing.0 == 3 {
            self.out.push(0xFD);
            self.stuffing = Stuffing::default();
        }
        self
    }

    /// Appends a little-endian 16-bit parameter.
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends parameter bytes.
    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        if bytes.len() >= 2 && !bytes.contains(&0xFD) {
            // No FD, so nothing to stuff; the state after is set by the last two bytes alone.
            self.out.extend_from_slice(bytes);
            self.stuffing = Stuffing::default();
            self.stuffing.feed(bytes[bytes.len() - 2]);
            self.stuffing.feed(bytes[bytes.len() - 1]);
            return self;
        }
        for &b in bytes {
            self.u8(b);
        }
        self
    }

    /// Fills in LENGTH and appends the CRC.
    pub fn finish(self) -> Result<(), ProtocolError> {
        let length = self.out.len() - 8 + 3;
        if length > MAX_LENGTH {
            return Err(ProtocolError::TooLarge {
                protocol: NAME,
                length,
                max: MAX_LENGTH,
            });
        }
        self.out[5..7].copy_from_slice(&(length as u16).to_le_bytes());
        let crc = crc16(self.out);
        self.out.extend_from_slice(&crc.to_le_bytes());
        Ok(())
    }
}

/// `out` = a ping of `id` ([`BROADCAST`] pings every servo; each answers in turn).
pub fn ping(out: &mut Vec<u8>, id: u8) {
    PacketWriter::begin(out, id, instruction::PING)
        .finish()
        .expect("a ping always fits");
}

/// `out` = a read of `length` bytes at `address` from `id`.
pub fn read(out: &mut Vec<u8>, id: u8, address: u16, length: u16) {
    let mut w = PacketWriter::begin(out, id, instruction::READ);
    w.u16(address).u16(length);
    w.finish().expect("a read always fits");
}

/// `out` = a write of `data` at `address` to `id`.
pub fn write(out: &mut Vec<u8>, id: u8, address: u16, data: &[u8]) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, id, instruction::WRITE);
    w.u16(address).bytes(data);
    w.finish()
}

/// `out` = a reboot of `id` (clears a hardware error; torque comes back off).
pub fn reboot(out: &mut Vec<u8>, id: u8) {
    PacketWriter::begin(out, id, instruction::REBOOT)
        .finish()
        .expect("a reboot always fits");
}

/// `out` = one sync read of `length` bytes at `address` from each of `ids`; they answer in order.
pub fn sync_read(
    out: &mut Vec<u8>,
    address: u16,
    length: u16,
    ids: &[u8],
) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, BROADCAST, instruction::SYNC_READ);
    w.u16(address).u16(length).bytes(ids);
    w.finish()
}

/// `out` = one sync write of `N` bytes at `address`, `(id, data)` per servo (nobody answers).
pub fn sync_write<const N: usize>(
    out: &mut Vec<u8>,
    address: u16,
    items: impl IntoIterator<Item = (u8, [u8; N])>,
) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, BROADCAST, instruction::SYNC_WRITE);
    w.u16(address).u16(N as u16);
    for (id, data) in items {
        w.u8(id).bytes(&data);
    }
    w.finish()
}

/// `out` = a status packet from `id` with `error` and `params` (device side).
pub fn status(out: &mut Vec<u8>, id: u8, error: u8, params: &[u8]) -> Result<(), ProtocolError> {
    let mut w = PacketWriter::begin(out, id, instruction::STATUS);
    w.u8(error).bytes(params);
    w.finish()
}

/// The Protocol 2.0 packet framing.
#[derive(Debug, Clone, Copy)]
pub struct DynamixelFraming;

/// A decoder of Protocol 2.0 packets.
pub type Decoder = super::Decoder<DynamixelFraming>;

/// Where the first (possibly partial, at the end) header starts.
fn find_header(input: &[u8]) -> usize {
    if input.starts_with(&HEADER) {
        return 0;
    }
    let mut i = 0;
    while i < input.len() {
        let n = (input.len() - i).min(4);
        if input[i..i + n] == HEADER[..n] {
            return i;
        }
        i += 1;
    }
    input.len()
}

impl Framing for DynamixelFraming {
    fn parse(input: &[u8], params: &mut Vec<u8>) -> Step {
        let i = find_header(input);
        let p = &input[i..];
        if p.len() < 7 {
            return Step::NeedMore { garbage: i };
        }
        let id = p[4];
        if id == 0xFD || id == 0xFF {
            return Step::Invalid {
                consumed: i + 1,
                error: ProtocolError::BadId { protocol: NAME, id },
            };
        }
        let length = u16::from_le_bytes([p[5], p[6]]) as usize;
        if !(3..=MAX_LENGTH).contains(&length) {
            let error = ProtocolError::BadLength {
                protocol: NAME,
                id,
                length,
                expected: "3..=4096",
            };
            return Step::Invalid {
                consumed: i + 1,
                error,
            };
        }
        let total = 7 + length;
        if p.len() < total {
            return Step::NeedMore { garbage: i };
        }
        let got = u16::from_le_bytes([p[total - 2], p[total - 1]]);
        let want = crc16(&p[..total - 2]);
        if got != want {
            return Step::Invalid {
                consumed: i + 1,
                error: ProtocolError::BadChecksum {
                    protocol: NAME,
                    id,
                    got,
                    want,
                },
            };
        }
        params.clear();
        let body = &p[8..total - 2];
        if !body.contains(&0xFD) {
            params.extend_from_slice(body);
            return Step::Frame {
                consumed: i + total,
                id,
                instruction: p[7],
            };
        }
        let mut stuffing = Stuffing::default();
        for &b in body {
            if stuffing.0 == 3 && b == 0xFD {
                stuffing = Stuffing::default();
                continue;
            }
            params.push(b);
            stuffing.feed(b);
        }
        Step::Frame {
            consumed: i + total,
            id,
            instruction: p[7],
        }
    }
}

/// A status packet (host side).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Status<'a> {
    pub id: u8,
    /// The error byte: alert bit 0x80 and an error number (see [`error`]).
    pub error: u8,
    pub params: &'a [u8],
}

impl<'a> Status<'a> {
    /// The status packet in a frame, or an error if the frame is an instruction.
    pub fn from_frame(frame: Frame<'a>) -> Result<Self, ProtocolError> {
        if frame.instruction != instruction::STATUS {
            return Err(ProtocolError::UnexpectedInstruction {
                protocol: NAME,
                id: frame.id,
                instruction: frame.instruction,
                expected: "0x55 (status)",
            });
        }
        match frame.params.split_first() {
            Some((&error, params)) => Ok(Status {
                id: frame.id,
                error,
                params,
            }),
            None => Err(ProtocolError::BadParams {
                protocol: NAME,
                instruction: 0x55,
                params: 0,
                expected: "an error byte",
            }),
        }
    }

    /// Whether the alert bit (a hardware error) is set.
    pub fn alert(&self) -> bool {
        self.error & error::ALERT != 0
    }

    /// The error number (0 = none).
    pub fn error_number(&self) -> u8 {
        self.error & !error::ALERT
    }
}

/// An instruction packet's meaning (device side). Borrowed slices point into the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Instruction<'a> {
    Ping,
    Read {
        address: u16,
        length: u16,
    },
    Write {
        address: u16,
        data: &'a [u8],
    },
    Reboot,
    SyncRead {
        address: u16,
        length: u16,
        ids: &'a [u8],
    },
    /// `data` is `length + 1` bytes per servo: its id, then its bytes.
    SyncWrite {
        address: u16,
        length: u16,
        data: &'a [u8],
    },
    /// `entries` is 5 bytes per servo: id, address (2), length (2).
    BulkRead {
        entries: &'a [u8],
    },
    /// Any other instruction (reg write, action, factory reset, ...), unparsed.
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
        let word = |k: usize| u16::from_le_bytes([p[k], p[k + 1]]);
        Ok(match frame.instruction {
            PING if p.is_empty() => Instruction::Ping,
            PING => return Err(bad(PING, p.len(), "0")),
            READ if p.len() == 4 => Instruction::Read {
                address: word(0),
                length: word(2),
            },
            READ => return Err(bad(READ, p.len(), "4")),
            WRITE if p.len() > 2 => Instruction::Write {
                address: word(0),
                data: &p[2..],
            },
            WRITE => return Err(bad(WRITE, p.len(), "an address and at least one byte")),
            REBOOT if p.is_empty() => Instruction::Reboot,
            REBOOT => return Err(bad(REBOOT, p.len(), "0")),
            SYNC_READ if p.len() > 4 && word(2) > 0 => Instruction::SyncRead {
                address: word(0),
                length: word(2),
                ids: &p[4..],
            },
            SYNC_READ => {
                return Err(bad(
                    SYNC_READ,
                    p.len(),
                    "address, length > 0 and at least one id",
                ))
            }
            SYNC_WRITE
                if p.len() > 4 && word(2) > 0 && (p.len() - 4) % (word(2) as usize + 1) == 0 =>
            {
                Instruction::SyncWrite {
                    address: word(0),
                    length: word(2),
                    data: &p[4..],
                }
            }
            SYNC_WRITE => {
                return Err(bad(
                    SYNC_WRITE,
                    p.len(),
                    "address, length > 0 and (1 + length) bytes per servo",
                ))
            }
            BULK_READ if !p.is_empty() && p.len() % 5 == 0 => Instruction::BulkRead { entries: p },
            BULK_READ => return Err(bad(BULK_READ, p.len(), "5 bytes per servo")),
            STATUS => {
                return Err(ProtocolError::UnexpectedInstruction {
                    protocol: NAME,
                    id: frame.id,
                    instruction: STATUS,
                    expected: "an instruction",
                })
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

    fn decode_one(bytes: &[u8]) -> (u8, u8, Vec<u8>) {
        let mut d = Decoder::new();
        d.push(bytes);
        let f = d.next_frame().expect("a frame").expect("a valid frame");
        (f.id, f.instruction, f.params.to_vec())
    }

    // Examples from the ROBOTIS e-manual (Protocol 2.0 page).
    #[test]
    fn ping_matches_the_e_manual() {
        let mut out = Vec::new();
        ping(&mut out, 1);
        assert_eq!(out, hex("FF FF FD 00 01 03 00 01 19 4E"));
        // The reply of an XM430 (model 1030 in the manual's example, firmware 38).
        let (id, inst, params) = decode_one(&hex("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"));
        assert_eq!((id, inst), (1, 0x55));
        assert_eq!(params, [0x00, 0x06, 0x04, 0x26]);
    }

    #[test]
    fn read_and_write_match_the_e_manual() {
        let mut out = Vec::new();
        read(&mut out, 1, 132, 4);
        assert_eq!(out, hex("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"));
        write(&mut out, 1, 116, &[0x00, 0x02, 0x00, 0x00]).unwrap();
        assert_eq!(out, hex("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"));
        let (_, _, params) = decode_one(&hex("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"));
        assert_eq!(params, [0x00, 0xA6, 0x00, 0x00, 0x00]);
    }

    #[test]
    fn sync_and_reboot_match_the_e_manual() {
        let mut out = Vec::new();
        sync_read(&mut out, 132, 4, &[1, 2]).unwrap();
        assert_eq!(out, hex("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"));
        sync_write(
            &mut out,
            116,
            [(1u8, 150u32.to_le_bytes()), (2, 170u32.to_le_bytes())],
        )
        .unwrap();
        assert_eq!(
            out,
            hex("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")
        );
        reboot(&mut out, 1);
        assert_eq!(out, hex("FF FF FD 00 01 03 00 08 2F 4E"));
    }

    #[test]
    fn stuffing_round_trips_and_counts_in_length() {
        let mut out = Vec::new();
        sync_write(&mut out, 116, [(1u8, 0x00FD_FFFFu32.to_le_bytes())]).unwrap();
        assert_eq!(
            out,
            hex("ff ff fd 00 fe 0d 00 83 74 00 04 00 01 ff ff fd fd 00 62 86")
        );
        let (_, _, params) = decode_one(&out);
        assert_eq!(params, [0x74, 0, 4, 0, 1, 0xFF, 0xFF, 0xFD, 0x00]);
        // The sliding window finds FF FF FD inside FF FF FF FD.
        write(&mut out, 3, 0, &[0xFF, 0xFF, 0xFF, 0xFD, 0xFD]).unwrap();
        assert_eq!(
            &out[8..out.len() - 2],
            &[0, 0, 0xFF, 0xFF, 0xFF, 0xFD, 0xFD, 0xFD]
        );
        let (_, _, params) = decode_one(&out);
        assert_eq!(params, [0, 0, 0xFF, 0xFF, 0xFF, 0xFD, 0xFD]);
    }

    #[test]
    fn resynchronises_after_garbage_and_a_bad_packet() {
        let mut good = Vec::new();
        status(&mut good, 7, 0, &[1, 2, 3, 4]).unwrap();
        let mut corrupt = good.clone();
        corrupt[10] ^= 0x40;
        let mut stream = vec![0x00, 0xFF, 0x13, 0xFF, 0xFF, 0xFD];
        stream.extend_from_slice(&corrupt);
        stream.extend_from_slice(&[0xFF, 0xFF]);
        stream.extend_from_slice(&good);
        let mut d = Decoder::new();
        d.push(&stream);
        let mut results = Vec::new();
        while let Some(r) = d.next_frame() {
            results.push(r.map(|f| (f.id, f.params.to_vec())));
        }
        // The stray partial headers hide nothing; the corrupt packet is reported; the good one is found.
        assert!(results
            .iter()
            .any(|r| matches!(r, Err(ProtocolError::BadChecksum { id: 7, .. }))));
        assert_eq!(results.last(), Some(&Ok((7, vec![0, 1, 2, 3, 4]))));
        assert_eq!(results.iter().filter(|r| r.is_ok()).count(), 1);
    }

    #[test]
    fn rejects_bad_length_and_bad_id() {
        let mut d = Decoder::new();
        d.push(&hex("FF FF FD 00 01 02 00 55 00"));
        assert!(matches!(
            d.next_frame(),
            Some(Err(ProtocolError::BadLength { length: 2, .. }))
        ));
        let mut d = Decoder::new();
        d.push(&hex("FF FF FD 00 FF 03 00 01 00 00"));
        assert!(matches!(
            d.next_frame(),
            Some(Err(ProtocolError::BadId { id: 0xFF, .. }))
        ));
    }

    #[test]
    fn waits_for_the_rest_of_a_split_packet() {
        let mut out = Vec::new();
        status(&mut out, 2, 0, &[0, 8, 0, 0]).unwrap();
        let mut d = Decoder::new();
        d.push(&out[..9]);
        assert!(d.next_frame().is_none());
        d.push(&out[9..]);
        assert_eq!(d.next_frame().unwrap().unwrap().params, &[0, 0, 8, 0, 0]);
        assert!(d.next_frame().is_none());
        assert_eq!(d.pending(), 0);
    }

    #[test]
    fn give_up_pending_finds_packets_behind_a_lying_length() {
        let mut good = Vec::new();
        status(&mut good, 4, 0, &[9]).unwrap();
        let mut stream = hex("FF FF FD 00 03 00 01 55");
        stream.extend_from_slice(&good);
        let mut d = Decoder::new();
        d.push(&stream);
        assert!(
            d.next_frame().is_none(),
            "the lying LENGTH (256) asks for more bytes"
        );
        assert!(d.give_up_pending());
        let f = d.next_frame().unwrap().unwrap();
        assert_eq!((f.id, f.params), (4, &[0u8, 9][..]));
    }

    #[test]
    fn parses_instructions_and_rejects_bad_params() {
        let mut out = Vec::new();
        sync_read(&mut out, 132, 4, &[1, 2, 3]).unwrap();
        let mut d = Decoder::new();
        d.push(&out);
        let f = d.next_frame().unwrap().unwrap();
        assert_eq!(
            Instruction::parse(f).unwrap(),
            Instruction::SyncRead {
                address: 132,
                length: 4,
                ids: &[1, 2, 3]
            }
        );
        let f = Frame {
            id: 1,
            instruction: instruction::READ,
            params: &[1, 2, 3],
        };
        assert!(matches!(
            Instruction::parse(f),
            Err(ProtocolError::BadParams { params: 3, .. })
        ));
        let f = Frame {
            id: 254,
            instruction: instruction::SYNC_WRITE,
            params: &[116, 0, 4, 0, 1, 2, 3],
        };
        assert!(Instruction::parse(f).is_err());
    }

    #[test]
    fn status_reads_alert_and_error_number() {
        let s = Status::from_frame(Frame {
            id: 3,
            instruction: 0x55,
            params: &[0x80 | 4, 1],
        })
        .unwrap();
        assert!(s.alert());
        assert_eq!(s.error_number(), error::DATA_RANGE);
        assert_eq!(s.params, &[1]);
        assert!(Status::from_frame(Frame {
            id: 3,
            instruction: 0x02,
            params: &[0]
        })
        .is_err());
    }
}
