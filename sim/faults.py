"""Faults on request: drop or corrupt a share of replies, stall for a time, servos that go silent.

All randomness comes from one seeded generator, so a faulty lockstep run repeats exactly.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field


class FaultSpecError(ValueError):
    pass


@dataclass
class Silence:
    servo_id: int
    start: float = 0.0
    end: float = float("inf")


@dataclass
class Stall:
    at: float  # simulation time, seconds
    duration: float  # wall seconds without reading or answering
    done: bool = False


@dataclass
class HardwareError:
    servo_id: int
    at: float  # simulation time, seconds
    bits: int = 0x20  # overload, on both the XM430 and the STS3215
    done: bool = False


@dataclass
class Faults:
    drop: float = 0.0
    corrupt: float = 0.0
    stalls: list[Stall] = field(default_factory=list)
    silences: list[Silence] = field(default_factory=list)
    seed: int = 0
    hw_errors: list[HardwareError] = field(default_factory=list)
    dropped: int = 0
    corrupted: int = 0
    stalled: int = 0

    def __post_init__(self):
        for name, p in (("drop", self.drop), ("corrupt", self.corrupt)):
            if not 0.0 <= p <= 1.0:
                raise FaultSpecError(f"--{name} {p}: expected a share between 0 and 1")
        self.rng = random.Random(self.seed)

    @property
    def any(self) -> bool:
        return bool(self.drop or self.corrupt or self.stalls or self.silences or self.hw_errors)

    def is_silent(self, servo_id: int, t: float) -> bool:
        return any(s.servo_id == servo_id and s.start <= t < s.end for s in self.silences)

    def due_stall(self, t: float) -> float:
        """Wall seconds to stall now (0 if none is due)."""
        for s in self.stalls:
            if not s.done and t >= s.at:
                s.done = True
                self.stalled += 1
                return s.duration
        return 0.0

    def due_hw_errors(self, t: float) -> list[HardwareError]:
        due = [h for h in self.hw_errors if not h.done and t >= h.at]
        for h in due:
            h.done = True
        return due

    def filter(self, reply: bytes) -> bytes | None:
        """One reply packet as it reaches the wire: None when dropped, maybe with one byte flipped."""
        if self.drop and self.rng.random() < self.drop:
            self.dropped += 1
            return None
        if self.corrupt and reply and self.rng.random() < self.corrupt:
            self.corrupted += 1
            b = bytearray(reply)
            b[self.rng.randrange(len(b))] ^= self.rng.randrange(1, 256)
            return bytes(b)
        return reply

    def describe(self) -> dict:
        return {
            "drop": self.drop,
            "corrupt": self.corrupt,
            "stalls": [{"at": s.at, "duration": s.duration} for s in self.stalls],
            "hardware_errors": [{"id": h.servo_id, "at": h.at, "bits": h.bits, "done": h.done} for h in self.hw_errors],
            "silent": [{"id": s.servo_id, "from": s.start, "until": s.end if s.end != float("inf") else None} for s in self.silences],
            "seed": self.seed,
            "replies_dropped": self.dropped,
            "replies_corrupted": self.corrupted,
            "stalls_done": self.stalled,
        }


def parse_stall(text: str) -> Stall:
    """`AT:SECONDS`: at simulation time AT, stop answering for SECONDS of wall time."""
    try:
        at, dur = (float(x) for x in text.split(":"))
    except ValueError:
        raise FaultSpecError(f"--stall {text!r}: expected AT:SECONDS, e.g. 5:0.5") from None
    if at < 0 or dur <= 0:
        raise FaultSpecError(f"--stall {text!r}: expected AT >= 0 and SECONDS > 0")
    return Stall(at, dur)


def parse_silent(text: str) -> Silence:
    """`ID`, `ID:FROM` or `ID:FROM:UNTIL` (simulation seconds)."""
    parts = text.split(":")
    try:
        sid = int(parts[0])
        start = float(parts[1]) if len(parts) > 1 and parts[1] else 0.0
        end = float(parts[2]) if len(parts) > 2 and parts[2] else float("inf")
    except ValueError:
        raise FaultSpecError(f"--silent {text!r}: expected ID[:FROM[:UNTIL]], e.g. 3:10:12") from None
    if len(parts) > 3 or not 0 <= sid <= 252 or end <= start:
        raise FaultSpecError(f"--silent {text!r}: expected ID 0..252 and FROM < UNTIL")
    return Silence(sid, start, end)


def parse_hw_error(text: str) -> HardwareError:
    """`ID:AT[:BITS]`: at simulation time AT servo ID reports hardware error BITS (default 0x20,
    overload) and turns its torque off, as its shutdown setting says."""
    parts = text.split(":")
    try:
        sid, at = int(parts[0]), float(parts[1])
        bits = int(parts[2], 0) if len(parts) > 2 else 0x20
    except (ValueError, IndexError):
        raise FaultSpecError(f"--hw-error {text!r}: expected ID:AT[:BITS], e.g. 5:2.0:0x20") from None
    if len(parts) > 3 or not 0 <= sid <= 252 or at < 0 or not 0 < bits <= 0xFF:
        raise FaultSpecError(f"--hw-error {text!r}: expected ID 0..252, AT >= 0 and BITS 1..255")
    return HardwareError(sid, at, bits)
