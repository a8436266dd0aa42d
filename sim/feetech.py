"""Feetech STS, device side: framing (one-byte checksum) and STS3215 servos answering on a bus.

Framing: `FF FF | ID | LEN | INST | PARAMS | CHK`, LEN = len(PARAMS) + 2, CHK = ~(ID + LEN + INST +
sum(PARAMS)) & 0xFF; words little-endian. Instructions served: ping, read, write, reg write, action,
sync read, sync write. A packet with a bad checksum is ignored, as the servo does.
"""

from __future__ import annotations

from dataclasses import dataclass

from .bus import Plant, Servo, by_id, hears, reply_delay_s

HEADER = b"\xff\xff"
BROADCAST = 0xFE
PING, READ, WRITE, REG_WRITE, ACTION, SYNC_READ, SYNC_WRITE = 0x01, 0x02, 0x03, 0x04, 0x05, 0x82, 0x83


def checksum(body: bytes) -> int:
    return (~sum(body)) & 0xFF


def encode(servo_id: int, instruction_or_error: int, params: bytes = b"") -> bytes:
    """One packet; for a status packet the instruction byte is the servo's error byte."""
    body = bytes([servo_id, len(params) + 2, instruction_or_error]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


@dataclass
class Packet:
    id: int
    instruction: int
    params: bytes


@dataclass
class FrameError:
    kind: str
    detail: str


class Parser:
    def __init__(self):
        self.buf = bytearray()
        self.damaged = False  # the bytes after a bad packet's header are that packet, not new garbage

    def pending(self) -> int:
        return len(self.buf)

    def drop_partial(self):
        if not self.buf:
            return None
        n = len(self.buf)
        self.buf.clear()
        return FrameError("truncated", f"{n} bytes of an unfinished packet")

    def feed(self, data: bytes) -> list:
        self.buf += data
        buf = self.buf
        out: list = []
        while True:
            i = buf.find(HEADER)
            if i < 0:
                keep = 1 if buf[-1:] == b"\xff" else 0
                if len(buf) > keep and not self.damaged:
                    out.append(FrameError("garbage", f"{len(buf) - keep} bytes outside any packet"))
                del buf[: len(buf) - keep]
                break
            if i > 0:
                if not self.damaged:
                    out.append(FrameError("garbage", f"{i} bytes before a packet header"))
                del buf[:i]
            self.damaged = False
            if len(buf) < 4:
                break
            if buf[2] == 0xFF:  # FF FF FF: the header starts one byte later
                out.append(FrameError("garbage", "1 byte before a packet header"))
                del buf[:1]
                continue
            length = buf[3]
            if length < 2:
                out.append(FrameError("length", f"LEN {length} of a packet to id {buf[2]}, expected at least 2"))
                del buf[:2]
                self.damaged = True
                continue
            total = 4 + length
            if len(buf) < total:
                break
            raw = bytes(buf[:total])
            want = checksum(raw[2:-1])
            if raw[-1] != want:
                out.append(FrameError("checksum", f"checksum {raw[-1]:02x} of a packet to id {raw[2]}, computed {want:02x}"))
                del buf[:2]
                self.damaged = True
                continue
            del buf[:total]
            out.append(Packet(raw[2], raw[4], raw[5:-1]))
        return out


class FeetechBus:
    """Servos on one Feetech STS bus. `feed(bytes)` returns the replies, packet by packet."""

    protocol = "feetech"

    def __init__(self, servos: list[Servo], plant: Plant):
        self.servos = {s.id: s for s in servos}
        self.plant = plant
        self.parser = Parser()
        self.line_baud: int | None = None  # the host's line speed, when known
        self.strict_baud = False  # a servo hears only the line speed its baud register says
        self.delay_s = 0.0  # return delays of the replies since the server last took them

    def feed(self, data: bytes) -> list[bytes]:
        replies: list[bytes] = []
        for item in self.parser.feed(data):
            if isinstance(item, FrameError):
                self.plant.protocol_error(item.kind, item.detail)
            else:
                out = self.handle(item)
                self.delay_s += reply_delay_s(self.servos, out, 2)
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

    def _live(self, servo_id: int) -> Servo | None:
        s = self.servos.get(servo_id)
        if s is None or self.plant.is_silent(servo_id) or not hears(s, self.line_baud, self.strict_baud):
            return None
        return s

    def _status(self, s: Servo, data: bytes = b"") -> bytes:
        return encode(s.id, s.table.get("status") & 0xFF, data)

    def _replies_to_writes(self, s: Servo) -> bool:
        return s.table.get("response_status_level") >= 1

    def handle(self, p: Packet) -> list[bytes]:
        ins, params = p.instruction, p.params
        if ins == SYNC_WRITE:
            return self._sync_write(params)
        if ins == SYNC_READ:
            return self._sync_read(params)
        bcast = p.id == BROADCAST
        out = []
        for i in sorted(self.servos) if bcast else [p.id]:
            s = self._live(i)
            if s is None:
                continue
            r = self._unicast(s, ins, params)
            if r is not None and (not bcast or ins == PING):  # a broadcast ping is answered by every servo
                out.append(r)
        return out

    def _unicast(self, s: Servo, ins: int, params: bytes) -> bytes | None:
        if ins == PING:
            return self._status(s)
        if ins == READ:
            if len(params) != 2:
                self.plant.protocol_error("bad_params", f"read of id {s.id} with {len(params)} parameter bytes, expected 2")
                return None
            self.plant.before_read()
            return self._read_reply(s, params[0], params[1])
        if ins in (WRITE, REG_WRITE):
            if len(params) < 2:
                self.plant.protocol_error("bad_params", f"write to id {s.id} with {len(params)} parameter bytes")
                return None
            if ins == WRITE:
                self.write(s, params[0], bytes(params[1:]))
            else:
                s.registered = (params[0], bytes(params[1:]))
            reply = self._status(s) if self._replies_to_writes(s) else None
            self._settle(s)
            return reply
        if ins == ACTION:
            if s.registered is not None:
                addr, data = s.registered
                s.registered = None
                self.write(s, addr, data)
            return self._status(s) if self._replies_to_writes(s) else None
        self.plant.protocol_error("unknown_instruction", f"instruction 0x{ins:02x} to id {s.id}")
        return None

    def _settle(self, s: Servo) -> None:
        """An id written is taken up after the status reply."""
        new = getattr(s, "pending_id", None)
        if new is not None:
            s.pending_id = None
            del self.servos[s.id]
            s.id = new
            self.servos[new] = s

    def _read_reply(self, s: Servo, addr: int, n: int) -> bytes | None:
        self.plant.refresh(s)
        data = s.table.read(addr, n)
        if isinstance(data, str):
            self.plant.protocol_error("rejected_read", f"read of id {s.id} at {addr}+{n}")
            return None
        return self._status(s, data)

    def write(self, s: Servo, addr: int, data: bytes) -> bool:
        """Apply a host write to one servo (part-words allowed, as the STS does); True when applied."""
        items = s.table.check_write(addr, data, torque_on=False, strict_items=False)
        if isinstance(items, str):
            self.plant.protocol_error("rejected_write", f"write to id {s.id} at address {addr}, {len(data)} bytes: {items} error")
            return False
        te = s.model.reg(s.model.torque_enable)
        gp = s.model.reg(s.model.goal_position)
        was_on = s.torque_on
        s.table.write(addr, data)
        if addr < s.table.eeprom_end and s.table.get("lock") == 0:
            s.table.save_eeprom()  # with the lock on, EEPROM writes act but are lost at power-off
        if addr <= gp.addr < addr + len(data) or addr <= gp.addr + 1 < addr + len(data):
            g = s.table.get(s.model.goal_position)
            lo, hi = s.table.get("min_angle_limit"), s.table.get("max_angle_limit")
            if not lo <= g <= hi:
                self.plant.protocol_error("rejected_write", f"goal position {g} for id {s.id} outside its angle limits {lo}..{hi}")
                s.table.set(s.model.goal_position, min(max(g, lo), hi))  # the STS clamps
            self.plant.on_goal(s, s.table.get(s.model.goal_position))
        if addr <= te.addr < addr + len(data):
            on = s.table.get(s.model.torque_enable) != 0
            if on and not was_on:
                self.plant.refresh(s)
                s.table.set(s.model.goal_position, s.table.get(s.model.present_position))
            self.plant.on_torque(s, on)
        if addr <= s.model.reg("id").addr < addr + len(data):
            new = s.table.get("id")
            if new != s.id:
                if new in self.servos or new >= BROADCAST:
                    s.table.set("id", s.id)
                    self.plant.protocol_error("rejected_write", f"id {s.id} -> {new}: id taken or invalid")
                    return False
                # the status of this write still comes from the old id: the caller answers first
                s.pending_id = new
        return True

    def _sync_write(self, params: bytes) -> list[bytes]:
        if len(params) < 2:
            self.plant.protocol_error("bad_params", f"sync write with {len(params)} parameter bytes")
            return []
        addr, n = params[0], params[1]
        body = params[2:]
        if n == 0 or len(body) % (n + 1):
            self.plant.protocol_error("bad_params", f"sync write of {n}-byte items with {len(body)} bytes of id+data")
            return []
        goals = {}
        for k in range(0, len(body), n + 1):
            s = self._live(body[k])
            if s is None:
                continue
            ga = s.model.reg(s.model.goal_position).addr
            if self.write(s, addr, bytes(body[k + 1 : k + 1 + n])) and addr <= ga < addr + n:
                goals[s.id] = s.table.get(s.model.goal_position)
        if goals:
            self.plant.on_frame("sync_write", goals)
        return []

    def _sync_read(self, params: bytes) -> list[bytes]:
        if len(params) < 3:
            self.plant.protocol_error("bad_params", f"sync read with {len(params)} parameter bytes")
            return []
        addr, n = params[0], params[1]
        self.plant.before_read()
        out = []
        for i in params[2:]:
            s = self._live(i)
            if s is not None:
                r = self._read_reply(s, addr, n)
                if r is not None:
                    out.append(r)
        return out
