"""Feetech STS, device side: framing (one-byte checksum) and STS3215 servos answering on a bus.

Framing: `FF FF | ID | LEN | INST | PARAMS | CHK`, LEN = len(PARAMS) + 2, CHK = ~(ID + LEN + INST +
sum(PARAMS)) & 0xFF; words little-endian. Instructions served: ping, read, write, reg write, action,
sync read, sync write. A packet with a bad checksum is ignored, as the servo does.
"""

from __future__ import annotations

from .bus import Bus, FrameError, Packet, Servo, StreamParser

HEADER = b"\xff\xff"
BROADCAST = 0xFE
PING, READ, WRITE, REG_WRITE, ACTION, SYNC_READ, SYNC_WRITE = 0x01, 0x02, 0x03, 0x04, 0x05, 0x82, 0x83


def checksum(body: bytes) -> int:
    return (~sum(body)) & 0xFF


def encode(servo_id: int, instruction_or_error: int, params: bytes = b"") -> bytes:
    """One packet; for a status packet the instruction byte is the servo's error byte."""
    body = bytes([servo_id, len(params) + 2, instruction_or_error]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


class Parser(StreamParser):
    """`FF FF` packets: LEN at least 2, the checksum after the parameters."""

    HEADER = HEADER

    def _take(self, buf: bytearray, out: list) -> bool:
        if len(buf) < 4:
            return False
        if buf[2] == 0xFF:  # FF FF FF: the header starts one byte later
            out.append(FrameError("garbage", "1 byte before a packet header"))
            del buf[:1]
            return True
        length = buf[3]
        if length < 2:
            return self._reject(buf, out, FrameError("length", f"LEN {length} of a packet to id {buf[2]}, expected at least 2"), 2)
        total = 4 + length
        if len(buf) < total:
            return False
        raw = bytes(buf[:total])
        want = checksum(raw[2:-1])
        if raw[-1] != want:
            return self._reject(buf, out, FrameError("checksum", f"checksum {raw[-1]:02x} of a packet to id {raw[2]}, computed {want:02x}"), 2)
        del buf[:total]
        out.append(Packet(raw[2], raw[4], raw[5:-1]))
        return True


class FeetechBus(Bus):
    """Servos on one Feetech STS bus. `feed(bytes)` returns the replies, packet by packet."""

    protocol = "feetech"
    Parser = Parser
    broadcast = BROADCAST
    ping = PING
    word = 1
    id_at = 2

    def _status(self, s: Servo, data: bytes = b"") -> bytes:
        return encode(s.id, s.table.get("status") & 0xFF, data)

    def _replies_to_writes(self, s: Servo) -> bool:
        return s.table.get("response_status_level") >= 1

    def handle(self, p: Packet) -> list[bytes]:
        if p.instruction == SYNC_WRITE:
            return self._sync_write(p.params)
        if p.instruction == SYNC_READ:
            return self._sync_read(p.params)
        return self._addressed(p)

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
                self._register(s, (params[0], bytes(params[1:])))
            reply = self._status(s) if self._replies_to_writes(s) else None
            self._settle(s)
            return reply
        if ins == ACTION:
            self._action(s)
            return self._status(s) if self._replies_to_writes(s) else None
        self.plant.protocol_error("unknown_instruction", f"instruction 0x{ins:02x} to id {s.id}")
        return None

    def _settle(self, s: Servo) -> None:
        """An id written is taken up after the status reply."""
        new = getattr(s, "pending_id", None)
        if new is not None:
            s.pending_id = None
            self._renumber(s, new)

    def _read_reply(self, s: Servo, addr: int, n: int) -> bytes | None:
        data = self._read(s, addr, n)
        return None if isinstance(data, str) else self._status(s, data)

    def write(self, s: Servo, addr: int, data: bytes) -> bool:
        """Apply a host write to one servo (part-words allowed, as the STS does); True when applied."""
        if isinstance(self._checked(s, addr, data, torque_on=False, strict_items=False), str):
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
                self._hold(s)
            self.plant.on_torque(s, on)
        if addr <= s.model.reg("id").addr < addr + len(data):
            new = s.table.get("id")
            if new != s.id:
                if not self._id_free(s, new):
                    return False
                # the status of this write still comes from the old id: the caller answers first
                s.pending_id = new
        return True

    def _write_done(self, s: Servo, addr: int, data: bytes) -> bool:
        return self.write(s, addr, data)
