"""Servo control tables: the XM430-W350 (Dynamixel Protocol 2.0) and STS3215 (Feetech STS) register maps.

A `ControlTable` is the servo's memory: bytes, plus the map of named registers that says which bytes
can be read, written, and when (EEPROM only with torque off on a Dynamixel). Live registers
(present position, velocity, load, ...) are filled from the simulated body by the bus just before a
read. Tick conversions are the simulator's convention: 4096 ticks per turn, 2048 at joint zero,
rising ticks = the positive direction of the joint axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

TICKS_PER_REV = 4096
CENTER_TICKS = 2048
TICKS_PER_RAD = TICKS_PER_REV / (2.0 * math.pi)


def rad_to_ticks(rad: float) -> int:
    return int(round(CENTER_TICKS + rad * TICKS_PER_RAD))


def ticks_to_rad(ticks: int) -> float:
    return (ticks - CENTER_TICKS) / TICKS_PER_RAD


@dataclass(frozen=True)
class Register:
    name: str
    addr: int
    size: int
    access: str  # "R" or "RW"
    default: int = 0
    eeprom: bool = False
    signed: bool = False


@dataclass(frozen=True)
class ServoModel:
    """A servo model: its register map and what the bus needs to know about it."""

    name: str
    model_number: int
    firmware: int
    table_size: int
    registers: tuple[Register, ...]
    # register names of the roles the bus and body use
    torque_enable: str
    goal_position: str
    present_position: str
    little_endian: bool = True
    # baud rate by value of the baud_rate register
    bauds: tuple[int, ...] = ()
    # as the servo leaves the factory: id 1, this baud rate, this return delay register value
    factory_baud: int = 1_000_000
    factory_return_delay: int = 0
    by_name: dict = field(init=False, compare=False, hash=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "by_name", {r.name: r for r in self.registers})

    def reg(self, name: str) -> Register:
        return self.by_name[name]


def _r(name, addr, size, access, default=0, eeprom=False, signed=False):
    return Register(name, addr, size, access, default, eeprom, signed)


# ROBOTIS e-manual, XM430-W350 (Protocol 2.0) control table, the items a host uses.
XM430_W350 = ServoModel(
    name="xm430-w350",
    model_number=1020,
    firmware=52,
    table_size=256,
    bauds=(9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000),
    # ROBOTIS e-manual, XM430-W350 control table: ID 1, Baud Rate 1 (57600), Return Delay Time 250 (500 us)
    factory_baud=57_600,
    factory_return_delay=250,
    torque_enable="torque_enable",
    goal_position="goal_position",
    present_position="present_position",
    registers=(
        _r("model_number", 0, 2, "R", 1020, eeprom=True),
        _r("model_information", 2, 4, "R", 0, eeprom=True),
        _r("firmware_version", 6, 1, "R", 52, eeprom=True),
        _r("id", 7, 1, "RW", 1, eeprom=True),
        _r("baud_rate", 8, 1, "RW", 3, eeprom=True),  # 3 = 1 Mbps
        _r("return_delay_time", 9, 1, "RW", 0, eeprom=True),
        _r("drive_mode", 10, 1, "RW", 0, eeprom=True),
        _r("operating_mode", 11, 1, "RW", 3, eeprom=True),  # 3 = position control
        _r("secondary_id", 12, 1, "RW", 255, eeprom=True),
        _r("protocol_type", 13, 1, "RW", 2, eeprom=True),
        _r("homing_offset", 20, 4, "RW", 0, eeprom=True, signed=True),
        _r("moving_threshold", 24, 4, "RW", 10, eeprom=True),
        _r("temperature_limit", 31, 1, "RW", 80, eeprom=True),
        _r("max_voltage_limit", 32, 2, "RW", 160, eeprom=True),
        _r("min_voltage_limit", 34, 2, "RW", 95, eeprom=True),
        _r("pwm_limit", 36, 2, "RW", 885, eeprom=True),
        _r("current_limit", 38, 2, "RW", 1193, eeprom=True),
        _r("velocity_limit", 44, 4, "RW", 200, eeprom=True),
        _r("max_position_limit", 48, 4, "RW", 4095, eeprom=True),
        _r("min_position_limit", 52, 4, "RW", 0, eeprom=True),
        _r("startup_configuration", 60, 1, "RW", 0, eeprom=True),
        _r("shutdown", 63, 1, "RW", 52, eeprom=True),
        _r("torque_enable", 64, 1, "RW", 0),
        _r("led", 65, 1, "RW", 0),
        _r("status_return_level", 68, 1, "RW", 2),
        _r("registered_instruction", 69, 1, "R", 0),
        _r("hardware_error_status", 70, 1, "R", 0),
        _r("velocity_i_gain", 76, 2, "RW", 1920),
        _r("velocity_p_gain", 78, 2, "RW", 100),
        _r("position_d_gain", 80, 2, "RW", 0),
        _r("position_i_gain", 82, 2, "RW", 0),
        _r("position_p_gain", 84, 2, "RW", 800),
        _r("feedforward_2nd_gain", 88, 2, "RW", 0),
        _r("feedforward_1st_gain", 90, 2, "RW", 0),
        _r("bus_watchdog", 98, 1, "RW", 0),
        _r("goal_pwm", 100, 2, "RW", 885, signed=True),
        _r("goal_current", 102, 2, "RW", 1193, signed=True),
        _r("goal_velocity", 104, 4, "RW", 0, signed=True),
        _r("profile_acceleration", 108, 4, "RW", 0),
        _r("profile_velocity", 112, 4, "RW", 0),
        _r("goal_position", 116, 4, "RW", 2048, signed=True),
        _r("realtime_tick", 120, 2, "R", 0),
        _r("moving", 122, 1, "R", 0),
        _r("moving_status", 123, 1, "R", 0),
        _r("present_pwm", 124, 2, "R", 0, signed=True),
        _r("present_current", 126, 2, "R", 0, signed=True),
        _r("present_velocity", 128, 4, "R", 0, signed=True),
        _r("present_position", 132, 4, "R", 2048, signed=True),
        _r("velocity_trajectory", 136, 4, "R", 0, signed=True),
        _r("position_trajectory", 140, 4, "R", 0, signed=True),
        _r("present_input_voltage", 144, 2, "R", 120),
        _r("present_temperature", 146, 1, "R", 35),
        _r("backup_ready", 147, 1, "R", 0),
    ),
)

# Feetech STS3215 memory table (little-endian words).
STS3215 = ServoModel(
    name="sts3215",
    model_number=777,
    firmware=3,
    table_size=128,
    bauds=(1_000_000, 500_000, 250_000, 128_000, 115_200, 76_800, 57_600, 38_400),
    # Feetech's STS3215 memory table: ID 1, Baud Rate 0 (1 Mbps; the factory rate danced's
    # src/setup/regs.rs searches), Return Delay Time 250 (500 us), as LeRobot's Feetech driver also
    # says when it sets it to 0 (lerobot/motors/feetech/feetech.py, configure_motors)
    factory_baud=1_000_000,
    factory_return_delay=250,
    torque_enable="torque_enable",
    goal_position="goal_position",
    present_position="present_position",
    registers=(
        _r("firmware_main_version", 0, 1, "R", 3, eeprom=True),
        _r("firmware_sub_version", 1, 1, "R", 9, eeprom=True),
        _r("model_number", 3, 2, "R", 777, eeprom=True),
        _r("id", 5, 1, "RW", 1, eeprom=True),
        _r("baud_rate", 6, 1, "RW", 0, eeprom=True),  # 0 = 1 Mbps
        _r("return_delay_time", 7, 1, "RW", 0, eeprom=True),
        _r("response_status_level", 8, 1, "RW", 1, eeprom=True),
        _r("min_angle_limit", 9, 2, "RW", 0, eeprom=True),
        _r("max_angle_limit", 11, 2, "RW", 4095, eeprom=True),
        _r("max_temperature_limit", 13, 1, "RW", 70, eeprom=True),
        _r("max_input_voltage", 14, 1, "RW", 80, eeprom=True),
        _r("min_input_voltage", 15, 1, "RW", 40, eeprom=True),
        _r("max_torque_limit", 16, 2, "RW", 1000, eeprom=True),
        _r("phase", 18, 1, "RW", 12, eeprom=True),
        _r("unloading_condition", 19, 1, "RW", 44, eeprom=True),
        _r("led_alarm_condition", 20, 1, "RW", 47, eeprom=True),
        _r("p_coefficient", 21, 1, "RW", 32, eeprom=True),
        _r("d_coefficient", 22, 1, "RW", 32, eeprom=True),
        _r("i_coefficient", 23, 1, "RW", 0, eeprom=True),
        _r("minimum_startup_force", 24, 2, "RW", 16, eeprom=True),
        _r("cw_dead_zone", 26, 1, "RW", 1, eeprom=True),
        _r("ccw_dead_zone", 27, 1, "RW", 1, eeprom=True),
        _r("protection_current", 28, 2, "RW", 500, eeprom=True),
        _r("angular_resolution", 30, 1, "RW", 1, eeprom=True),
        _r("position_offset", 31, 2, "RW", 0, eeprom=True),
        _r("operating_mode", 33, 1, "RW", 0, eeprom=True),
        _r("protective_torque", 34, 1, "RW", 20, eeprom=True),
        _r("protection_time", 35, 1, "RW", 200, eeprom=True),
        _r("overload_torque", 36, 1, "RW", 80, eeprom=True),
        _r("speed_p_coefficient", 37, 1, "RW", 10, eeprom=True),
        _r("over_current_protection_time", 38, 1, "RW", 200, eeprom=True),
        _r("velocity_i_coefficient", 39, 1, "RW", 200, eeprom=True),
        _r("torque_enable", 40, 1, "RW", 0),
        _r("acceleration", 41, 1, "RW", 0),
        _r("goal_position", 42, 2, "RW", 2048),
        _r("goal_time", 44, 2, "RW", 0),
        _r("goal_speed", 46, 2, "RW", 0),
        _r("torque_limit", 48, 2, "RW", 1000),
        _r("lock", 55, 1, "RW", 1),  # 1 at power-up: EEPROM writes are not kept across power-off
        _r("present_position", 56, 2, "R", 2048),
        _r("present_speed", 58, 2, "R", 0),
        _r("present_load", 60, 2, "R", 0),
        _r("present_voltage", 62, 1, "R", 74),
        _r("present_temperature", 63, 1, "R", 35),
        _r("async_write_flag", 64, 1, "R", 0),
        _r("status", 65, 1, "R", 0),
        _r("moving", 66, 1, "R", 0),
        _r("present_current", 69, 2, "R", 0),
    ),
)

MODELS = {m.name: m for m in (XM430_W350, STS3215)}

# error outcomes of a table access (the bus maps them to its protocol's status bits)
OK = 0
ACCESS = "access"  # read-only item, EEPROM with torque on, or an address holding no item
LENGTH = "length"  # the access does not cover whole items
LIMIT = "limit"  # the value is outside the item's allowed range (e.g. goal beyond the position limits)


class ControlTable:
    """One servo's memory, as a host sees it."""

    def __init__(self, model: ServoModel, servo_id: int):
        self.model = model
        self._order = "little" if model.little_endian else "big"
        self.mem = bytearray(model.table_size)
        self._by_addr: dict[int, Register] = {}
        self._owner = [None] * model.table_size
        for r in model.registers:
            self._by_addr[r.addr] = r
            for a in range(r.addr, r.addr + r.size):
                self._owner[a] = r
            self.set(r.name, r.default)
        self.set("id", servo_id)
        self.eeprom_end = min((r.addr for r in model.registers if not r.eeprom), default=model.table_size)
        self.saved = bytes(self.mem[: self.eeprom_end])  # the EEPROM as it comes back after a power cycle

    def baud(self) -> int | None:
        """The baud rate the baud_rate register says (None for a value outside the model's table)."""
        v = self.get("baud_rate")
        return self.model.bauds[v] if v < len(self.model.bauds) else None

    def return_delay_s(self) -> float:
        return 2e-6 * self.get("return_delay_time")

    def save_eeprom(self) -> None:
        self.saved = bytes(self.mem[: self.eeprom_end])

    def power_cycle(self) -> None:
        """Power off and on: the EEPROM as saved, torque off, the Feetech EEPROM lock back on."""
        self.mem[: self.eeprom_end] = self.saved
        self.set(self.model.torque_enable, 0)
        if "lock" in self.model.by_name:
            self.set("lock", 1)

    # -- typed access (the simulator's side) --------------------------------------------------
    def get(self, name: str) -> int:
        r = self.model.by_name[name]
        return int.from_bytes(self.mem[r.addr : r.addr + r.size], self._order, signed=r.signed)

    def set(self, name: str, value: int) -> None:
        """Store a value, saturated to what the item can hold."""
        r = self.model.by_name[name]
        if r.signed:
            lim = 1 << (8 * r.size - 1)
            value = -lim if value < -lim else (lim - 1 if value >= lim else int(value))
        else:
            top = (1 << (8 * r.size)) - 1
            value = 0 if value < 0 else (top if value > top else int(value))
        self.mem[r.addr : r.addr + r.size] = value.to_bytes(r.size, self._order, signed=r.signed)

    def set_raw_word(self, name: str, raw: int) -> None:
        """Store an unsigned bit pattern (for Feetech sign-magnitude words)."""
        r = self.model.reg(name)
        self.mem[r.addr : r.addr + r.size] = (raw & ((1 << (8 * r.size)) - 1)).to_bytes(r.size, "little")

    # -- host access (the bus's side) ---------------------------------------------------------
    def read(self, addr: int, length: int):
        """Bytes at addr..addr+length, or an error string. Gaps between items read as zero."""
        if length < 0 or addr < 0 or addr + length > len(self.mem):
            return ACCESS
        return bytes(self.mem[addr : addr + length])

    def check_write(self, addr: int, data: bytes, torque_on: bool, strict_items: bool = True):
        """The items a write touches, or an error string. Does not change the table."""
        end = addr + len(data)
        if addr < 0 or end > len(self.mem) or not data:
            return LENGTH if data == b"" else ACCESS
        items = []
        a = addr
        while a < end:
            r = self._owner[a]
            if r is None:
                return ACCESS
            if strict_items and (r.addr != a or r.addr + r.size > end):
                return LENGTH
            if r.access != "RW" or (r.eeprom and torque_on):
                return ACCESS
            items.append(r)
            a = r.addr + r.size
        return items

    def write(self, addr: int, data: bytes) -> None:
        self.mem[addr : addr + len(data)] = data

    def item_value(self, r: Register, data: bytes, at: int) -> int:
        raw = data[r.addr - at : r.addr - at + r.size]
        return int.from_bytes(raw, "little" if self.model.little_endian else "big", signed=r.signed)
