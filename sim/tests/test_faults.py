"""Faults on request, seen from the host side with the official SDK."""

import time

import dynamixel_sdk as dxl

from .sdk import HUMANOID_STAND, DxlHost


def test_drop_loses_the_requested_share_of_replies(start_sim):
    sim = start_sim("humanoid", extra=["--drop", "0.3", "--seed", "7"])
    host = DxlHost(sim.link, [1])
    results = [host.ph.read4ByteTxRx(host.port, 1, 132)[1] for _ in range(80)]
    host.close()
    lost = results.count(dxl.COMM_RX_TIMEOUT)
    assert results.count(dxl.COMM_SUCCESS) + lost == 80
    assert 10 <= lost <= 40
    f = sim.stop()["summary"]["faults"]
    assert f["replies_dropped"] == lost and f["drop"] == 0.3


def test_corrupt_replies_fail_the_hosts_crc(start_sim):
    sim = start_sim("humanoid", extra=["--corrupt", "1.0", "--seed", "3"])
    host = DxlHost(sim.link, [2])
    results = [host.ph.read4ByteTxRx(host.port, 2, 132)[1] for _ in range(20)]
    host.close()
    assert dxl.COMM_SUCCESS not in results
    assert sim.stop()["summary"]["faults"]["replies_corrupted"] >= 20


def test_a_silent_servo_stops_answering_for_its_window(start_sim):
    sim = start_sim("humanoid", extra=["--silent", "3:0.5:1.0"])
    host = DxlHost(sim.link, range(1, 21))
    host.torque(True)
    assert host.ph.ping(host.port, 3)[1] == dxl.COMM_SUCCESS

    def frames(n):  # lockstep: a host waits for an answer after each goal frame
        for _ in range(n):
            host.write_goals(HUMANOID_STAND)
            assert host.ph.ping(host.port, 2)[1] == dxl.COMM_SUCCESS

    frames(60)  # to t = 0.6 s
    assert host.ph.ping(host.port, 3)[1] == dxl.COMM_RX_TIMEOUT
    frames(50)  # to t = 1.1 s
    assert host.ph.ping(host.port, 3)[1] == dxl.COMM_SUCCESS
    host.close()
    s = sim.stop()["summary"]
    # goals to the silent servo were not received: those frames lack it
    assert s["frames_received"] == 110 and s["frames_with_all_servos"] == 60


def test_stall_answers_nothing_for_a_time(start_sim):
    sim = start_sim("humanoid", extra=["--stall", "0.2:0.6"])
    host = DxlHost(sim.link, range(1, 21))
    host.torque(True)
    codes, gaps = [], []
    for _ in range(60):
        t = time.monotonic()
        host.write_goals(HUMANOID_STAND)
        codes.append(host.read_present()[0])
        gaps.append(time.monotonic() - t)
    host.close()
    assert dxl.COMM_RX_TIMEOUT in codes[19:25]  # the read after frame 20 found the bus mute
    assert codes[-1] == dxl.COMM_SUCCESS  # and it recovered
    assert sim.stop()["summary"]["faults"]["stalls_done"] == 1


def test_hardware_error_raises_the_alert_bit_and_lets_go(start_sim):
    sim = start_sim("humanoid", extra=["--hw-error", "5:0.2"])
    host = DxlHost(sim.link, range(1, 21))
    host.torque(True)
    assert host.ph.ping(host.port, 5) == (1020, dxl.COMM_SUCCESS, 0)
    for _ in range(30):
        host.cycle(HUMANOID_STAND)
    model, rc, err = host.ph.ping(host.port, 5)
    assert rc == dxl.COMM_SUCCESS and err & 0x80  # the alert bit in every status
    assert host.ph.read1ByteTxRx(host.port, 5, 70)[0] == 0x20  # overload
    assert host.ph.read1ByteTxRx(host.port, 5, 64)[0] == 0  # torque off
    assert host.ph.ping(host.port, 6)[2] == 0  # the others are fine
    host.close()
    assert sim.stop()["summary"]["faults"]["hardware_errors"][0]["done"]
