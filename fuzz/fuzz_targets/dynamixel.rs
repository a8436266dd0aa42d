//! Fuzzes the Dynamixel Protocol 2.0 decoder, host and device side: any bytes, delivered in any
//! chunks, never panic, always drain, and every frame found re-encodes to itself. The fake servo
//! set (the device side end to end) must answer any bytes without panicking.
#![no_main]

use danced::bus::Protocol;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    danced_fuzz::check_codec!(data, dynamixel, DynamixelFraming, Protocol::Dynamixel2);
});
