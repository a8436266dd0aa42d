"""Dynamixel Protocol 2.0, device side: framing (CRC-16, byte stuffing) and servos answering on a bus.

Framing follows the ROBOTIS e-manual: `FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS | CRC_L CRC_H`,
LEN counting the bytes after itself, `FF FF FD` inside the packet followed by a stuffed `FD`
(counted in LEN, covered by the CRC). Instructions served: ping (also broadcast), read, write,
reg write, action, reboot, factory reset, clear, sync read, sync write, bulk read, bulk write.
"""

from __future__ import annotations

from .bus import Bus, FrameError, Packet, Servo, StreamParser, from_le
from .servo import ACCESS, LENGTH, LIMIT

HEADER = b"\xff\xff\xfd\x00"
BROADCAST = 0xFE
MAX_LEN = 4096

PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10
STATUS, SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x55, 0x82, 0x83, 0x92, 0x93

# status error field
ERR_RESULT, ERR_INSTRUCTION, ERR_CRC, ERR_RANGE, ERR_LENGTH, ERR_LIMIT, ERR_ACCESS = 1, 2, 3, 4, 5, 6, 7
ALERT = 0x80
_TABLE_ERR = {ACCESS: ERR_ACCESS, LENGTH: ERR_LENGTH, LIMIT: ERR_LIMIT}


def _crc_table():
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return table


_CRC = _crc_table()


def crc16(data: bytes) -> int:
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _CRC[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert FD after every FF FF FD in the instruction/params part of a packet."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> tuple[bytes, bool]:
    """Remove stuffing. Returns the bytes and whether an FF FF FD was left unstuffed (a spec violation)."""
    out = bytearray()
    missing = False
    i = 0
    n = len(body)
    while i < n:
        b = body[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            if i + 1 < n and body[i + 1] == 0xFD:
                i += 1  # skip the stuffed byte
            else:
                missing = True
        i += 1
    return bytes(out), missing


def encode(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """One packet (instruction or status), stuffed and with its CRC."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes([servo_id, length & 0xFF, length >> 8]) + body
    crc = crc16(head)
    return head + bytes([crc & 0xFF, crc >> 8])


def encode_status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    return encode(servo_id, STATUS, bytes([error]) + bytes(params))


class Parser(StreamParser):
    """`FF FF FD 00` packets: LENGTH 3..MAX_LEN, the CRC over all before it, the body unstuffed."""

    HEADER = HEADER

    def _take(self, buf: bytearray, out: list) -> bool:
        if len(buf) < 7:
            return False
        length = buf[5] | (buf[6] << 8)
        if length < 3 or length > MAX_LEN:
            return self._reject(buf, out, FrameError("length", f"LENGTH {length} is outside 3..{MAX_LEN}", buf[4]), 1)
        total = 7 + length
        if len(buf) < total:
            return False
        raw = bytes(buf[:total])
        want = crc16(raw[:-2])
        got = raw[-2] | (raw[-1] << 8)
        if want != got:
            return self._reject(buf, out, FrameError("crc", f"CRC {got:04x}, computed {want:04x}", raw[4]), 1)
        del buf[:total]
        body, missing = unstuff(raw[7:-2])
        if missing:
            out.append(FrameError("missing_stuffing", "FF FF FD inside the packet without its stuffed FD", raw[4]))
        out.append(Packet(raw[4], body[0], body[1:]))
        return True


class DynamixelBus(Bus):
    """Servos on one Dynamixel Protocol 2.0 bus. `feed(bytes)` returns the replies, packet by packet."""

    protocol = "dynamixel"
    Parser = Parser
    broadcast = BROADCAST
    ping = PING
    word = 2
    id_at = 4
    registered_flag = "registered_instruction"

    def _damaged_reply(self, e: FrameError) -> list[bytes]:
        """A packet to a servo that arrives with a bad CRC is answered with a CRC error."""
        s = self.servos.get(e.id) if e.kind == "crc" else None
        if s is not None and not self.plant.is_silent(s.id):
            return [encode_status(s.id, self._err(s, ERR_CRC))]
        return []

    # -- instructions ---------------------------------------------------------------------
    def _err(self, s: Servo, code: int = 0) -> int:
        return code | (ALERT if s.table.get("hardware_error_status") else 0)

    def _level(self, s: Servo) -> int:
        return s.table.get("status_return_level")

    def handle(self, p: Packet) -> list[bytes]:
        ins, params = p.instruction, p.params
        if ins == SYNC_WRITE:
            return self._sync_write(params)
        if ins == SYNC_READ:
            return self._sync_read(params)
        if ins == BULK_WRITE:
            return self._bulk_write(params)
        if ins == BULK_READ:
            return self._bulk_read(params)
        if ins == STATUS:
            self.plant.protocol_error("unexpected_status", f"a status packet from the host side (id {p.id})")
            return []
        return self._addressed(p)

    def _unicast(self, s: Servo, ins: int, params: bytes) -> bytes | None:
        if ins == PING:  # answered whatever the status return level
            model = s.table.get("model_number")
            return encode_status(s.id, self._err(s), bytes([model & 0xFF, model >> 8, s.table.get("firmware_version")]))
        level = self._level(s)
        if ins == READ:
            if len(params) != 4:
                self.plant.protocol_error("bad_params", f"read of id {s.id} with {len(params)} parameter bytes, expected 4")
                return encode_status(s.id, self._err(s, ERR_LENGTH)) if level >= 1 else None
            self.plant.before_read()
            data = self._read(s, from_le(params[0:2]), from_le(params[2:4]))
            return self._read_status(s, data) if level >= 1 else None
        if ins in (WRITE, REG_WRITE):
            if len(params) < 3:
                self.plant.protocol_error("bad_params", f"write to id {s.id} with {len(params)} parameter bytes, expected at least 3")
                return encode_status(s.id, self._err(s, ERR_LENGTH)) if level >= 2 else None
            addr, data = from_le(params[0:2]), bytes(params[2:])
            if ins == REG_WRITE:
                chk = s.table.check_write(addr, data, s.torque_on)
                code = _TABLE_ERR[chk] if isinstance(chk, str) else 0
                if not code:
                    self._register(s, (addr, data))
            else:
                old = s.id
                code = self.write(s, addr, data)
                if code is None:  # id changed: the status still comes from the old id, then the new one answers
                    return encode_status(old, self._err(s)) if level >= 2 else None
            return encode_status(s.id, self._err(s, code)) if level >= 2 else None
        if ins == ACTION:
            self._action(s)
            return encode_status(s.id, self._err(s)) if level >= 2 else None
        if ins == REBOOT:
            self._set_torque(s, False)
            s.table.set("hardware_error_status", 0)
            return encode_status(s.id, 0) if level >= 2 else None
        if ins == FACTORY_RESET:
            # resets everything but the id and baud rate (the simulator keeps its wiring)
            self._set_torque(s, False)
            keep = (s.id, s.table.get("baud_rate"))
            for r in s.model.registers:
                s.table.set(r.name, r.default)
            s.table.set("id", keep[0])
            s.table.set("baud_rate", keep[1])
            return encode_status(s.id, 0) if level >= 2 else None
        if ins == CLEAR:
            return encode_status(s.id, self._err(s)) if level >= 2 else None
        self.plant.protocol_error("unknown_instruction", f"instruction 0x{ins:02x} to id {s.id}")
        return encode_status(s.id, self._err(s, ERR_INSTRUCTION))

    def _set_torque(self, s: Servo, on: bool) -> None:
        if on and not s.torque_on:
            self._hold(s)
        s.table.set(s.model.torque_enable, 1 if on else 0)
        self.plant.on_torque(s, on)

    def write(self, s: Servo, addr: int, data: bytes) -> int | None:
        """Apply a host write to one servo; returns the status error code (0 = done), None if the id changed."""
        items = self._checked(s, addr, data, s.torque_on)
        if isinstance(items, str):
            return _TABLE_ERR[items]
        values = {r.name: s.table.item_value(r, data, addr) for r in items}
        if s.model.goal_position in values:
            g = values[s.model.goal_position]
            lo, hi = s.table.get("min_position_limit"), s.table.get("max_position_limit")
            if not lo <= g <= hi:
                self.plant.protocol_error("rejected_write", f"goal position {g} for id {s.id} outside its position limits {lo}..{hi}")
                return ERR_LIMIT
        if s.model.torque_enable in values and values[s.model.torque_enable] not in (0, 1):
            self.plant.protocol_error("rejected_write", f"torque enable {values[s.model.torque_enable]} for id {s.id}, expected 0 or 1")
            return ERR_RANGE
        torque = values.pop(s.model.torque_enable, None)
        was_on = s.torque_on
        s.table.write(addr, data)
        if addr < s.table.eeprom_end:
            s.table.save_eeprom()  # written only with torque off, always kept
        if torque is not None:
            s.table.set(s.model.torque_enable, int(was_on))  # _set_torque makes the change
            if bool(torque) != was_on:
                self._set_torque(s, bool(torque))
        if s.model.goal_position in values:
            self.plant.on_goal(s, values[s.model.goal_position])
        if "id" in values and values["id"] != s.id:
            if not self._id_free(s, values["id"]):
                return ERR_RANGE
            self._renumber(s, values["id"])
            return None
        return 0

    def _write_done(self, s: Servo, addr: int, data: bytes) -> bool:
        return self.write(s, addr, data) == 0

    def _bulk_write(self, params: bytes) -> list[bytes]:
        items, cut, k = [], False, 0
        while k + 5 <= len(params):
            i, addr, n = params[k], from_le(params[k + 1 : k + 3]), from_le(params[k + 3 : k + 5])
            data = bytes(params[k + 5 : k + 5 + n])
            k += 5 + n
            if len(data) != n:  # the last item: nothing follows it
                cut = True
                break
            items.append((i, addr, data))
        goals = self._write_each(items)  # the items before one cut short are applied, but make no frame
        if cut:
            self.plant.protocol_error("bad_params", f"bulk write item for id {i} cut short")
            return []
        if k != len(params):
            self.plant.protocol_error("bad_params", f"bulk write with {len(params) - k} trailing bytes")
        self._frame("bulk_write", goals)
        return []

    def _read_status(self, s: Servo, data: bytes | str) -> bytes:
        if isinstance(data, str):
            return encode_status(s.id, self._err(s, _TABLE_ERR[data]))
        return encode_status(s.id, self._err(s), data)

    def _read_reply(self, s: Servo, addr: int, n: int) -> bytes | None:
        if self._level(s) < 1:
            return None
        return self._read_status(s, self._read(s, addr, n))

    def _bulk_read(self, params: bytes) -> list[bytes]:
        if len(params) == 0 or len(params) % 5:
            self.plant.protocol_error("bad_params", f"bulk read with {len(params)} parameter bytes, expected 5 per servo")
            return []
        return self._read_each(
            (params[k], from_le(params[k + 1 : k + 3]), from_le(params[k + 3 : k + 5])) for k in range(0, len(params), 5)
        )
