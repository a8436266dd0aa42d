"""Hosts built on the official SDKs (dynamixel-sdk, feetech-servo-sdk), as the tests and the benchmark drive the simulator."""

from __future__ import annotations

import math

import dynamixel_sdk as dxl
import dynamixel_sdk.port_handler
import scservo_sdk as scs
import scservo_sdk.port_handler

# The SDKs wait 2 x 16 ms (a USB adapter's latency timer) + 2 ms for a reply. A test machine shared
# with compilers can deschedule the simulator for longer than that, so the tests allow ~240 ms.
TEST_LATENCY_TIMER_MS = 120
dynamixel_sdk.port_handler.LATENCY_TIMER = TEST_LATENCY_TIMER_MS
scservo_sdk.port_handler.LATENCY_TIMER = TEST_LATENCY_TIMER_MS

TICKS_PER_RAD = 4096 / (2 * math.pi)


def ticks(rad: float) -> int:
    return int(round(2048 + rad * TICKS_PER_RAD))


def rad(t: int) -> float:
    return (t - 2048) / TICKS_PER_RAD


class DxlHost:
    GOAL, PRESENT = 116, 132

    def __init__(self, port: str, ids):
        self.port = dxl.PortHandler(str(port))
        assert self.port.openPort() and self.port.setBaudRate(1_000_000)
        self.ph = dxl.PacketHandler(2.0)
        self.ids = list(ids)
        self.sw = dxl.GroupSyncWrite(self.port, self.ph, self.GOAL, 4)
        self.sr = dxl.GroupSyncRead(self.port, self.ph, self.PRESENT, 4)
        for i in self.ids:
            self.sr.addParam(i)

    def torque(self, on: bool):
        for i in self.ids:
            r = self.ph.write1ByteTxRx(self.port, i, 64, int(on))
            assert r == (dxl.COMM_SUCCESS, 0), (i, r)

    def write_goals(self, goals_rad: dict[int, float]) -> int:
        self.sw.clearParam()
        for i, q in goals_rad.items():
            self.sw.addParam(i, ticks(q).to_bytes(4, "little", signed=True))
        return self.sw.txPacket()

    def read_present(self) -> tuple[int, dict[int, int]]:
        rc = self.sr.txRxPacket()
        got = {i: self.sr.getData(i, self.PRESENT, 4) for i in self.ids if self.sr.isAvailable(i, self.PRESENT, 4)}
        return rc, {i: (v - (1 << 32) if v >= 1 << 31 else v) for i, v in got.items()}

    def cycle(self, goals_rad: dict[int, float]) -> dict[int, int]:
        assert self.write_goals(goals_rad) == dxl.COMM_SUCCESS
        rc, pos = self.read_present()
        assert rc == dxl.COMM_SUCCESS, self.ph.getTxRxResult(rc)
        return pos

    def close(self):
        self.port.closePort()


class StsHost:
    GOAL, PRESENT = 42, 56

    def __init__(self, port: str, ids):
        self.port = scs.PortHandler(str(port))
        assert self.port.openPort() and self.port.setBaudRate(1_000_000)
        self.ph = scs.PacketHandler(0)  # STS: little-endian words
        self.ids = list(ids)
        self.sw = scs.GroupSyncWrite(self.port, self.ph, self.GOAL, 2)
        self.sr = scs.GroupSyncRead(self.port, self.ph, self.PRESENT, 2)
        for i in self.ids:
            self.sr.addParam(i)

    def torque(self, on: bool):
        for i in self.ids:
            r = self.ph.write1ByteTxRx(self.port, i, 40, int(on))
            assert r == (scs.COMM_SUCCESS, 0), (i, r)

    def write_goals(self, goals_rad: dict[int, float]) -> int:
        self.sw.clearParam()
        for i, q in goals_rad.items():
            self.sw.addParam(i, ticks(q).to_bytes(2, "little"))
        return self.sw.txPacket()

    def read_present(self) -> tuple[int, dict[int, int]]:
        rc = self.sr.txRxPacket()
        got = {i: self.sr.getData(i, self.PRESENT, 2) for i in self.ids if self.sr.isAvailable(i, self.PRESENT, 2)}
        return rc, got

    def cycle(self, goals_rad: dict[int, float]) -> dict[int, int]:
        assert self.write_goals(goals_rad) == scs.COMM_SUCCESS
        rc, pos = self.read_present()
        assert rc == scs.COMM_SUCCESS, self.ph.getTxRxResult(rc)
        return pos

    def close(self):
        self.port.closePort()


# the humanoid's standing pose (arms down), by servo id
HUMANOID_STAND = {i: 0.0 for i in range(1, 21)}
HUMANOID_STAND.update({3: -1.3, 4: 1.3})
