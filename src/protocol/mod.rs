//! Servo wire protocols, pure codecs with a host side and a device side (owner: issue 6).
