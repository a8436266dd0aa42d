"""Framing and control-table behaviour of the emulated servos, checked on bytes (no pty, no physics).

Golden vectors: the bytes the official dynamixel-sdk 4.1.0 and feetech-servo-sdk 1.0.0 exchanged with
emulated XM430-W350 / STS3215 servos (../shared/data/protocol/golden-packets.json), quoted here.
"""

import pytest

from sim import dynamixel as dx
from sim import feetech as ft
from sim.bus import NullPlant, Servo
from sim.servo import STS3215, XM430_W350

h = bytes.fromhex

DXL_GOLDEN = [
    ("ff ff fd 00 01 03 00 01 19 4e", "ff ff fd 00 01 07 00 55 00 fc 03 34 42 c3"),  # ping id 1
    ("ff ff fd 00 01 06 00 03 40 00 01 db 66", "ff ff fd 00 01 04 00 55 00 a1 0c"),  # torque on id 1
    ("ff ff fd 00 02 09 00 03 74 00 00 08 00 00 7e 29", "ff ff fd 00 02 04 00 55 00 29 0c"),  # goal 2048 id 2
    ("ff ff fd 00 02 07 00 02 84 00 04 00 17 25", "ff ff fd 00 02 08 00 55 00 00 08 00 00 bc 32"),  # read present id 2
    ("ff ff fd 00 fe 16 00 83 74 00 04 00 01 00 04 00 00 02 00 08 00 00 03 00 0c 00 00 24 49", ""),  # sync write
    (
        "ff ff fd 00 fe 0a 00 82 84 00 04 00 01 02 03 2a 6c",
        "ff ff fd 00 01 08 00 55 00 00 08 00 00 1c 38 ff ff fd 00 02 08 00 55 00 00 08 00 00 bc 32 "
        "ff ff fd 00 03 08 00 55 00 00 08 00 00 df b4",
    ),  # sync read present of 1, 2, 3
]

FT_GOLDEN = [
    ("ff ff 01 02 01 fb", "ff ff 01 02 00 fc"),  # ping id 1
    ("ff ff 01 04 02 03 02 f3", "ff ff 01 04 00 09 03 ee"),  # read model number: 777
    ("ff ff 01 04 03 28 01 ce", "ff ff 01 02 00 fc"),  # torque on id 1
    ("ff ff 02 05 03 2a 00 08 c3", "ff ff 02 02 00 fb"),  # goal 2048 id 2
    ("ff ff 02 04 02 38 02 bd", "ff ff 02 04 00 00 08 f1"),  # read present id 2
    ("ff ff fe 0d 83 2a 02 01 00 04 02 00 08 03 00 0c 27", ""),  # sync write
    ("ff ff fe 07 82 38 02 01 02 03 38", "ff ff 01 04 00 00 08 f2 ff ff 02 04 00 00 08 f1 ff ff 03 04 00 00 08 f0"),
]


class RecordingPlant(NullPlant):
    def __init__(self):
        self.errors, self.frames, self.goals, self.torque, self.reads = [], [], [], [], 0

    def on_frame(self, kind, goals):
        self.frames.append((kind, dict(goals)))

    def on_goal(self, servo, ticks):
        self.goals.append((servo.id, ticks))

    def on_torque(self, servo, on):
        self.torque.append((servo.id, on))

    def before_read(self):
        self.reads += 1


def dxl_bus(ids=(1, 2, 3)):
    plant = RecordingPlant()
    return dx.DynamixelBus([Servo(i, f"j{i}", XM430_W350) for i in ids], plant), plant


def ft_bus(ids=(1, 2, 3)):
    plant = RecordingPlant()
    return ft.FeetechBus([Servo(i, f"j{i}", STS3215) for i in ids], plant), plant


@pytest.mark.parametrize("sent,reply", DXL_GOLDEN)
def test_dynamixel_golden_replies(sent, reply):
    bus, plant = dxl_bus()
    assert b"".join(bus.feed(h(sent))).hex(" ") == reply
    assert plant.errors == []


@pytest.mark.parametrize("sent,reply", FT_GOLDEN)
def test_feetech_golden_replies(sent, reply):
    bus, plant = ft_bus()
    assert b"".join(bus.feed(h(sent))).hex(" ") == reply
    assert plant.errors == []


def test_dynamixel_golden_sync_write_sets_goals_as_one_frame():
    bus, plant = dxl_bus()
    bus.feed(h(DXL_GOLDEN[4][0]))
    assert plant.frames == [("sync_write", {1: 1024, 2: 2048, 3: 3072})]
    assert [bus.servos[i].table.get("goal_position") for i in (1, 2, 3)] == [1024, 2048, 3072]


def test_feetech_golden_sync_write_sets_goals_as_one_frame():
    bus, plant = ft_bus()
    bus.feed(h(FT_GOLDEN[5][0]))
    assert plant.frames == [("sync_write", {1: 1024, 2: 2048, 3: 3072})]


def test_crc16_and_encode_reproduce_the_emanual_ping():
    assert dx.encode(1, dx.PING).hex(" ") == "ff ff fd 00 01 03 00 01 19 4e"
    assert dx.crc16(h("ff ff fd 00 01 03 00 01")) == 0x4E19


def test_stuffing_matches_the_spec_correct_golden_packet():
    # sync write id 1 = 0x00FDFFFF: the data bytes FF FF FD get an extra FD, counted in LENGTH
    params = h("74 00 04 00 01 ff ff fd 00")
    assert dx.encode(0xFE, dx.SYNC_WRITE, params).hex(" ") == "ff ff fd 00 fe 0d 00 83 74 00 04 00 01 ff ff fd fd 00 62 86"
    body, missing = dx.unstuff(dx.stuff(b"\x83" + params))
    assert body == b"\x83" + params and not missing


def test_stuffed_packet_parses_and_unstuffed_sdk_packet_is_a_protocol_error():
    good = dx.Parser().feed(h("ff ff fd 00 fe 0d 00 83 74 00 04 00 01 ff ff fd fd 00 62 86"))
    assert len(good) == 1 and good[0].params == h("74 00 04 00 01 ff ff fd 00")
    # dynamixel-sdk 4.1.0 sends this packet without its stuffing byte
    bad = dx.Parser().feed(h("ff ff fd 00 fe 0c 00 83 74 00 04 00 01 ff ff fd 00 f4 ad"))
    assert [type(x).__name__ for x in bad] == ["FrameError", "Packet"]
    assert bad[0].kind == "missing_stuffing"


def test_dynamixel_parser_resyncs_after_garbage_and_bad_crc():
    ping = h("ff ff fd 00 01 03 00 01 19 4e")
    broken = bytearray(ping)
    broken[-1] ^= 0xFF
    items = dx.Parser().feed(b"\x00\x13" + bytes(broken) + ping)
    kinds = [x.kind if isinstance(x, dx.FrameError) else "packet" for x in items]
    assert kinds == ["garbage", "crc", "packet"]  # the rest of the bad packet is not counted again


def test_dynamixel_parser_waits_for_split_packets():
    p = dx.Parser()
    ping = h("ff ff fd 00 01 03 00 01 19 4e")
    assert p.feed(ping[:2]) == []
    assert p.feed(ping[2:8]) == []
    out = p.feed(ping[8:])
    assert len(out) == 1 and out[0].instruction == dx.PING


def test_dynamixel_crc_error_gets_a_crc_error_status():
    bus, plant = dxl_bus()
    bad = bytearray(h("ff ff fd 00 01 07 00 02 84 00 04 00 17 25"))
    bad[-2] ^= 1
    replies = bus.feed(bytes(bad))
    assert replies == [dx.encode_status(1, dx.ERR_CRC)]
    assert [k for k, _ in plant.errors] == ["crc"]


def test_dynamixel_broadcast_ping_answers_in_id_order():
    bus, _ = dxl_bus((5, 2, 9))
    replies = bus.feed(dx.encode(0xFE, dx.PING))
    assert [r[4] for r in replies] == [2, 5, 9]


def test_dynamixel_unknown_id_is_not_answered():
    bus, plant = dxl_bus()
    assert bus.feed(dx.encode(7, dx.PING)) == []
    assert plant.errors == []


def test_dynamixel_eeprom_write_with_torque_on_is_an_access_error():
    bus, plant = dxl_bus()
    bus.feed(dx.encode(1, dx.WRITE, h("40 00 01")))  # torque on
    r = bus.feed(dx.encode(1, dx.WRITE, h("0b 00 01")))  # operating mode (EEPROM)
    assert r == [dx.encode_status(1, dx.ERR_ACCESS)]
    assert bus.servos[1].table.get("operating_mode") == 3
    assert plant.errors[-1][0] == "rejected_write"


def test_dynamixel_write_to_read_only_and_partial_item_are_rejected():
    bus, _ = dxl_bus()
    assert bus.feed(dx.encode(1, dx.WRITE, h("84 00 00 08 00 00"))) == [dx.encode_status(1, dx.ERR_ACCESS)]
    assert bus.feed(dx.encode(1, dx.WRITE, h("74 00 00 08"))) == [dx.encode_status(1, dx.ERR_LENGTH)]


def test_dynamixel_goal_beyond_position_limits_is_a_limit_error():
    bus, plant = dxl_bus()
    r = bus.feed(dx.encode(1, dx.WRITE, (116).to_bytes(2, "little") + (5000).to_bytes(4, "little")))
    assert r == [dx.encode_status(1, dx.ERR_LIMIT)]
    assert bus.servos[1].table.get("goal_position") == 2048
    assert plant.goals == []


def test_dynamixel_torque_on_holds_present_position():
    bus, plant = dxl_bus()
    bus.servos[1].table.set("present_position", 3000)
    bus.feed(dx.encode(1, dx.WRITE, h("40 00 01")))
    assert bus.servos[1].table.get("goal_position") == 3000
    assert plant.torque == [(1, True)]
    bus.feed(dx.encode(1, dx.WRITE, h("40 00 01")))  # already on: no new event
    assert plant.torque == [(1, True)]


def test_dynamixel_status_return_level_one_answers_reads_only():
    bus, _ = dxl_bus()
    bus.feed(dx.encode(1, dx.WRITE, h("44 00 01")))
    assert bus.feed(dx.encode(1, dx.WRITE, h("41 00 01"))) == []  # LED: no status
    assert len(bus.feed(dx.encode(1, dx.READ, h("41 00 01 00")))) == 1
    assert len(bus.feed(dx.encode(1, dx.PING))) == 1


def test_dynamixel_bulk_read_and_write():
    bus, plant = dxl_bus()
    params = bytes([1]) + h("74 00 04 00") + (1000).to_bytes(4, "little") + bytes([3]) + h("74 00 04 00") + (3000).to_bytes(4, "little")
    assert bus.feed(dx.encode(0xFE, dx.BULK_WRITE, params)) == []
    assert plant.frames == [("bulk_write", {1: 1000, 3: 3000})]
    replies = bus.feed(dx.encode(0xFE, dx.BULK_READ, bytes([3]) + h("74 00 04 00") + bytes([1]) + h("00 00 02 00")))
    assert replies == [dx.encode_status(3, 0, (3000).to_bytes(4, "little")), dx.encode_status(1, 0, (1020).to_bytes(2, "little"))]


def test_dynamixel_reg_write_waits_for_action():
    bus, plant = dxl_bus()
    bus.feed(dx.encode(2, dx.REG_WRITE, h("74 00") + (1500).to_bytes(4, "little")))
    assert bus.servos[2].table.get("goal_position") == 2048
    assert bus.servos[2].table.get("registered_instruction") == 1
    bus.feed(dx.encode(0xFE, dx.ACTION))
    assert bus.servos[2].table.get("goal_position") == 1500
    assert plant.goals == [(2, 1500)]


def test_dynamixel_unknown_instruction_is_an_instruction_error():
    bus, plant = dxl_bus()
    assert bus.feed(dx.encode(1, 0x7A)) == [dx.encode_status(1, dx.ERR_INSTRUCTION)]
    assert plant.errors[-1][0] == "unknown_instruction"


def test_dynamixel_id_change_moves_the_servo():
    bus, _ = dxl_bus((1,))
    # the status comes from the old id; the new id answers from then on
    assert bus.feed(dx.encode(1, dx.WRITE, h("07 00 05"))) == [dx.encode_status(1, 0)]
    assert sorted(bus.servos) == [5]
    assert len(bus.feed(dx.encode(5, dx.PING))) == 1


@pytest.mark.parametrize("proto", ["dynamixel", "feetech"])
def test_id_and_baud_changes_act_after_the_reply_and_a_servo_hears_only_its_baud(proto):
    if proto == "dynamixel":
        bus, _ = dxl_bus((1,))
        write = lambda i, addr, v: bus.feed(dx.encode(i, dx.WRITE, bytes([addr, 0, v])))  # noqa: E731
        ping = lambda i: bus.feed(dx.encode(i, dx.PING))  # noqa: E731
        id_addr, baud_addr, code_1m, line0 = 7, 8, 3, 1_000_000
    else:
        bus, _ = ft_bus((1,))
        write = lambda i, addr, v: bus.feed(ft.encode(i, ft.WRITE, bytes([addr, v])))  # noqa: E731
        ping = lambda i: bus.feed(ft.encode(i, ft.PING))  # noqa: E731
        id_addr, baud_addr, code_1m, line0 = 5, 6, 0, 1_000_000
    s = bus.servos[1]
    s.table.set("baud_rate", s.model.bauds.index(57_600))
    bus.strict_baud, bus.line_baud = True, line0
    assert ping(1) == []  # at 1 Mbaud a 57600 servo hears nothing
    bus.line_baud = 57_600
    assert len(write(1, id_addr, 4)) == 1 and sorted(bus.servos) == [4]
    assert len(write(4, baud_addr, code_1m)) == 1  # answered at the old rate
    assert ping(4) == []
    bus.line_baud = 1_000_000
    assert len(ping(4)) == 1


def test_feetech_eeprom_writes_are_kept_only_when_unlocked_and_broadcast_ping_is_answered():
    bus, _ = ft_bus((1,))
    bus.feed(ft.encode(1, ft.WRITE, bytes([5, 9])))  # lock on (power-up): acts now...
    assert sorted(bus.servos) == [9]
    bus.power_cycle()  # ...but is lost at power-off
    assert sorted(bus.servos) == [1]
    bus.feed(ft.encode(1, ft.WRITE, bytes([55, 0])))
    bus.feed(ft.encode(1, ft.WRITE, bytes([5, 9])))
    bus.power_cycle()
    assert sorted(bus.servos) == [9] and bus.servos[9].table.get("lock") == 1
    assert bus.feed(ft.encode(ft.BROADCAST, ft.PING)) == [ft.encode(9, 0)]


def test_return_delay_is_counted_for_each_reply():
    bus, _ = dxl_bus((1, 2))
    bus.servos[2].table.set("return_delay_time", 250)
    bus.feed(dx.encode(dx.BROADCAST, dx.PING))
    assert bus.delay_s == pytest.approx(500e-6)


def test_feetech_parser_resyncs_and_ignores_bad_checksums():
    bus, plant = ft_bus()
    bad = bytearray(h("ff ff 01 02 01 fb"))
    bad[-1] ^= 0x55
    replies = bus.feed(b"\x42" + bytes(bad) + h("ff ff 01 02 01 fb"))
    assert replies == [h("ff ff 01 02 00 fc")]
    assert [k for k, _ in plant.errors] == ["garbage", "checksum"]


def test_feetech_goal_beyond_angle_limits_is_clamped_and_reported():
    bus, plant = ft_bus()
    bus.feed(ft.encode(1, ft.WRITE, bytes([11]) + (3000).to_bytes(2, "little")))  # max angle limit 3000
    bus.feed(ft.encode(1, ft.WRITE, bytes([42]) + (3500).to_bytes(2, "little")))
    assert bus.servos[1].table.get("goal_position") == 3000
    assert plant.errors[-1][0] == "rejected_write"


def test_feetech_torque_and_read_only_registers():
    bus, plant = ft_bus()
    bus.feed(ft.encode(2, ft.WRITE, bytes([40, 1])))
    assert plant.torque == [(2, True)]
    bus.feed(ft.encode(2, ft.WRITE, bytes([56, 0, 0])))  # present position is read-only
    assert bus.servos[2].table.get("present_position") == 2048
    assert plant.errors[-1][0] == "rejected_write"
