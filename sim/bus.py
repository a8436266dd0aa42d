"""What a bus of emulated servos shares between protocols: the servos, the plant they drive, and the
handling of requests that is the same on every protocol.

A bus (`sim.dynamixel.DynamixelBus`, `sim.feetech.FeetechBus`) is the device side of a protocol: it
takes the bytes a host sent, answers as the servos on the bus would, and tells its `Plant` what the
host asked for (torque, goals, a finished goal frame) and when a read is about to be answered. The
plant is the simulated body and its clock (`sim.server.Simulation`); tests use a small fake.

`Bus` holds what the protocols do alike: which servo hears a request (present, not silenced, at its
baud), broadcasts, reads that fill the live registers first, sync reads and writes, reg write and
action, id changes and the goal a servo takes when its torque comes on. `StreamParser` cuts the byte
stream into packets alike (resynchronising on the header, damage reported once). A protocol adds its
packet layout and checksum, its instruction codes, its status and error bytes and its own write rules.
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


@dataclass
class Packet:
    id: int
    instruction: int
    params: bytes


@dataclass
class FrameError:
    kind: str  # garbage | length | truncated, or a protocol's own (crc, checksum, missing_stuffing)
    detail: str
    id: int | None = None  # the servo the damaged packet was to, where the protocol says


class StreamParser:
    """Splits a byte stream into packets, resynchronising on the header after any damage. A protocol's
    parser gives its `HEADER` and `_take`, which reads the packet that starts the buffer."""

    HEADER: bytes

    def __init__(self):
        self.buf = bytearray()
        self.damaged = False  # the bytes after a bad packet's header are that packet, not new garbage

    def pending(self) -> int:
        return len(self.buf)

    def drop_partial(self) -> FrameError | None:
        """The host went quiet in the middle of a packet: forget it."""
        if not self.buf:
            return None
        n = len(self.buf)
        self.buf.clear()
        return FrameError("truncated", f"{n} bytes of an unfinished packet")

    def feed(self, data: bytes) -> list:
        self.buf += data
        out: list = []
        buf = self.buf
        header = self.HEADER
        while True:
            i = buf.find(header)
            if i < 0:
                keep = 0
                for k in range(len(header) - 1, 0, -1):  # a header may be arriving
                    if buf.endswith(header[:k]):
                        keep = k
                        break
                if len(buf) > keep and not self.damaged:
                    out.append(FrameError("garbage", f"{len(buf) - keep} bytes outside any packet"))
                del buf[: len(buf) - keep]
                break
            if i > 0:
                if not self.damaged:
                    out.append(FrameError("garbage", f"{i} bytes before a packet header"))
                del buf[:i]
            self.damaged = False
            if not self._take(buf, out):
                break
        return out

    def _take(self, buf: bytearray, out: list) -> bool:
        """Read what starts at `buf[0]`, a header: append the packet, or the damage, to `out` and drop
        the bytes read; False while the packet has not all arrived."""
        raise NotImplementedError

    def _reject(self, buf: bytearray, out: list, e: FrameError, skip: int) -> bool:
        """A bad packet: report it once and look for a header `skip` bytes on (what follows is the rest
        of the bad packet, not new garbage)."""
        out.append(e)
        del buf[:skip]
        self.damaged = True
        return True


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


def from_le(b: bytes) -> int:
    return int.from_bytes(b, "little")


class Bus:
    """Servos on one bus, answering requests; a protocol's bus sets the class attributes below and
    supplies `handle`, `_unicast`, `write`, `_write_done` and `_read_reply`. `feed(bytes)` returns the
    replies, packet by packet."""

    protocol: str
    Parser: type[StreamParser]
    broadcast: int  # the id every servo hears
    ping: int  # the instruction every servo answers, broadcast or not
    word: int  # bytes of an address, and of a length, in a sync read or write
    id_at: int  # where a reply holds the servo's id
    registered_flag: str | None = None  # the register that shows a reg write waiting for its action

    def __init__(self, servos: list[Servo], plant: Plant):
        self.servos = {s.id: s for s in servos}
        self.plant = plant
        self.parser = self.Parser()
        self.line_baud: int | None = None  # the host's line speed, when known
        self.strict_baud = False  # a servo hears only the line speed its baud register says
        self.delay_s = 0.0  # return delays of the replies since the server last took them

    # -- stream ---------------------------------------------------------------------------
    def feed(self, data: bytes) -> list[bytes]:
        replies: list[bytes] = []
        for item in self.parser.feed(data):
            if isinstance(item, FrameError):
                self.plant.protocol_error(item.kind, item.detail)
                replies.extend(self._damaged_reply(item))
            else:
                out = self.handle(item)
                self.delay_s += reply_delay_s(self.servos, out, self.id_at)
                replies.extend(out)
        return replies

    def power_cycle(self) -> None:
        for s in list(self.servos.values()):
            s.table.power_cycle()
        self.servos = by_id(self.servos.values())

    def drop_partial(self) -> None:
        e = self.parser.drop_partial()
        if e is not None:
            self.plant.protocol_error(e.kind, e.detail)

    def _damaged_reply(self, e: FrameError) -> list[bytes]:
        """What the servos answer to a damaged packet (already reported to the plant): nothing."""
        return []

    # -- servos -----------------------------------------------------------------------------
    def _live(self, servo_id: int) -> Servo | None:
        """The servo with this id if it hears the host now."""
        s = self.servos.get(servo_id)
        if s is None or self.plant.is_silent(servo_id) or not hears(s, self.line_baud, self.strict_baud):
            return None
        return s

    def _addressed(self, p: Packet) -> list[bytes]:
        """An instruction to one servo or, broadcast, to every servo: each that hears it acts
        (`_unicast`); only a ping is answered by every servo of a broadcast."""
        bcast = p.id == self.broadcast
        out = []
        for i in sorted(self.servos) if bcast else [p.id]:
            s = self._live(i)
            if s is None:
                continue
            r = self._unicast(s, p.instruction, p.params)
            if r is not None and (not bcast or p.instruction == self.ping):
                out.append(r)
        return out

    def _unicast(self, s: Servo, ins: int, params: bytes) -> bytes | None:
        raise NotImplementedError

    # -- reads ------------------------------------------------------------------------------
    def _read(self, s: Servo, addr: int, n: int) -> bytes | str:
        """The bytes at addr..addr+n, the live registers filled first, or the table's error (reported)."""
        self.plant.refresh(s)
        data = s.table.read(addr, n)
        if isinstance(data, str):
            self.plant.protocol_error("rejected_read", f"read of id {s.id} at {addr}+{n}")
        return data

    def _read_reply(self, s: Servo, addr: int, n: int) -> bytes | None:
        """The reply of one servo to a read that is part of a sync or bulk read (None: no reply)."""
        raise NotImplementedError

    def _read_each(self, items) -> list[bytes]:
        """Answer reads of (id, addr, n), one servo after another, in the order asked."""
        self.plant.before_read()
        out = []
        for i, addr, n in items:
            s = self._live(i)
            if s is not None:
                r = self._read_reply(s, addr, n)
                if r is not None:
                    out.append(r)
        return out

    def _sync_read(self, params: bytes) -> list[bytes]:
        w = self.word
        if len(params) < 2 * w + 1:
            self.plant.protocol_error("bad_params", f"sync read with {len(params)} parameter bytes")
            return []
        addr, n = from_le(params[0:w]), from_le(params[w : 2 * w])
        return self._read_each((i, addr, n) for i in params[2 * w :])

    # -- writes -----------------------------------------------------------------------------
    def write(self, s: Servo, addr: int, data: bytes):
        """Apply a host write to one servo; what it returns is the protocol's (see `_write_done`)."""
        raise NotImplementedError

    def _write_done(self, s: Servo, addr: int, data: bytes) -> bool:
        """Apply one servo's part of a sync or bulk write; whether it was applied."""
        raise NotImplementedError

    def _checked(self, s: Servo, addr: int, data: bytes, torque_on: bool, strict_items: bool = True):
        """The items a host write touches, or the table's error (reported)."""
        items = s.table.check_write(addr, data, torque_on, strict_items)
        if isinstance(items, str):
            self.plant.protocol_error("rejected_write", f"write to id {s.id} at address {addr}, {len(data)} bytes: {items} error")
        return items

    def _write_each(self, items) -> dict[int, int]:
        """Apply writes of (id, addr, data), one servo after another; the goals set: id -> ticks."""
        goals = {}
        for i, addr, data in items:
            s = self._live(i)
            if s is None:
                continue
            ga = s.model.reg(s.model.goal_position).addr
            if self._write_done(s, addr, data) and addr <= ga < addr + len(data):
                goals[s.id] = s.table.get(s.model.goal_position)
        return goals

    def _frame(self, kind: str, goals: dict[int, int]) -> None:
        if goals:
            self.plant.on_frame(kind, goals)

    def _sync_write(self, params: bytes) -> list[bytes]:
        w = self.word
        if len(params) < 2 * w:
            self.plant.protocol_error("bad_params", f"sync write with {len(params)} parameter bytes")
            return []
        addr, n = from_le(params[0:w]), from_le(params[w : 2 * w])
        body = params[2 * w :]
        if n == 0 or len(body) % (n + 1):
            self.plant.protocol_error("bad_params", f"sync write of {n}-byte items with {len(body)} bytes of id+data")
            return []
        self._frame("sync_write", self._write_each((body[k], addr, bytes(body[k + 1 : k + 1 + n])) for k in range(0, len(body), n + 1)))
        return []

    def _register(self, s: Servo, write: tuple[int, bytes] | None) -> None:
        """Keep a reg write (addr, data) for the next action, or forget it (None)."""
        s.registered = write
        if self.registered_flag is not None:
            s.table.mem[s.model.reg(self.registered_flag).addr] = 0 if write is None else 1

    def _action(self, s: Servo) -> None:
        """Apply the reg write waiting for this action, if any."""
        if s.registered is not None:
            addr, data = s.registered
            self._register(s, None)
            self.write(s, addr, data)

    def _hold(self, s: Servo) -> None:
        """Torque is coming on: the goal becomes where the servo is, so it does not jump."""
        self.plant.refresh(s)
        s.table.set(s.model.goal_position, s.table.get(s.model.present_position))

    def _id_free(self, s: Servo, new: int) -> bool:
        """Whether a servo may take the id a host wrote; if not, it keeps its own (reported)."""
        if new in self.servos or new >= self.broadcast:
            s.table.set("id", s.id)
            self.plant.protocol_error("rejected_write", f"id {s.id} -> {new}: id taken or invalid")
            return False
        return True

    def _renumber(self, s: Servo, new: int) -> None:
        del self.servos[s.id]
        s.id = new
        self.servos[new] = s
