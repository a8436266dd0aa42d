"""What a bus of emulated servos shares between protocols: the servos, and the plant they drive.

A bus (`sim.dynamixel.DynamixelBus`, `sim.feetech.FeetechBus`) is the device side of a protocol: it
takes the bytes a host sent, answers as the servos on the bus would, and tells its `Plant` what the
host asked for (torque, goals, a finished goal frame) and when a read is about to be answered. The
plant is the simulated body and its clock (`sim.server.Simulation`); tests use a small fake.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from .servo import ControlTable, ServoModel


@dataclass
class Servo:
    id: int
    joint: str
    model: ServoModel
    table: ControlTable = field(init=False)
    registered: tuple[int, bytes] | None = None  # a reg-write waiting for its action
    stamp: int = -1  # the plant's state counter when the live registers were last filled

    def __post_init__(self):
        self.table = ControlTable(self.model, self.id)

    @property
    def torque_on(self) -> bool:
        return self.table.get(self.model.torque_enable) != 0


def by_id(servos) -> dict[int, Servo]:
    """The servos on a bus by the id their register holds (each servo's `id` follows it). Two servos
    with one id cannot share a bus: every request to it would get two colliding replies."""
    out: dict[int, Servo] = {}
    for s in servos:
        i = s.table.get("id")
        if i in out:
            raise ValueError(f"the servos of {out[i].joint} and {s.joint} both have id {i}: wire one at a time (--only JOINT)")
        s.id = i
        out[i] = s
    return out


def hears(servo: Servo, line_baud: int | None, strict: bool) -> bool:
    """Whether a servo hears the host: with `strict`, only at the line speed its baud register says."""
    return not strict or line_baud is None or servo.table.baud() == line_baud


def reply_delay_s(servos: dict, replies: list[bytes], id_at: int) -> float:
    """The return delays of the servos whose replies these are (each waits its own before answering)."""
    total = 0.0
    for r in replies:
        s = servos.get(r[id_at]) if len(r) > id_at else None
        if s is not None:
            total += s.table.return_delay_s()
    return total


class Plant(Protocol):
    def refresh(self, servo: Servo) -> None:
        """Fill the servo's live registers (present position, ...) from the body."""

    def on_torque(self, servo: Servo, on: bool) -> None: ...

    def on_goal(self, servo: Servo, ticks: int) -> None:
        """A goal position was accepted by the servo."""

    def on_frame(self, kind: str, goals: dict[int, int]) -> None:
        """A goal frame is complete (a sync or bulk write that set goal positions): id -> ticks."""

    def before_read(self) -> None:
        """A read is about to be answered."""

    def is_silent(self, servo_id: int) -> bool:
        """Fault injection: this servo does not answer now."""

    def protocol_error(self, kind: str, detail: str) -> None: ...


class NullPlant:
    """A plant that does nothing: the servos keep their control tables and nothing moves."""

    def refresh(self, servo):
        pass

    def on_torque(self, servo, on):
        pass

    def on_goal(self, servo, ticks):
        pass

    def on_frame(self, kind, goals):
        pass

    def before_read(self):
        pass

    def is_silent(self, servo_id):
        return False

    def protocol_error(self, kind, detail):
        self.errors = getattr(self, "errors", []) + [(kind, detail)]
