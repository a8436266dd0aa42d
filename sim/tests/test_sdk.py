"""The official SDKs ping, read, write, sync-write and sync-read the simulator over its pty."""

import math

import dynamixel_sdk as dxl
import scservo_sdk as scs

from .sdk import HUMANOID_STAND, DxlHost, StsHost, rad, ticks


def test_dynamixel_sdk_ping_read_write(start_sim):
    sim = start_sim("humanoid")
    host = DxlHost(sim.link, range(1, 21))
    for i in (1, 12, 20):
        assert host.ph.ping(host.port, i) == (1020, dxl.COMM_SUCCESS, 0)
    assert host.ph.ping(host.port, 21)[1] == dxl.COMM_RX_TIMEOUT  # no servo 21 on the bus
    assert host.ph.read2ByteTxRx(host.port, 5, 0) == (1020, dxl.COMM_SUCCESS, 0)
    assert host.ph.read1ByteTxRx(host.port, 5, 7) == (5, dxl.COMM_SUCCESS, 0)  # its id
    # standing keyframe: r_sho_roll (id 3) at -1.3 rad
    pos, rc, err = host.ph.read4ByteTxRx(host.port, 3, 132)
    assert (rc, err) == (dxl.COMM_SUCCESS, 0) and pos == ticks(-1.3)
    assert host.ph.write1ByteTxRx(host.port, 5, 65, 1) == (dxl.COMM_SUCCESS, 0)
    assert host.ph.read1ByteTxRx(host.port, 5, 65) == (1, dxl.COMM_SUCCESS, 0)
    # read-only item: the servo answers with an access error
    assert host.ph.write4ByteTxRx(host.port, 5, 132, 0) == (dxl.COMM_SUCCESS, 7)
    # broadcast ping finds all 20
    ids, rc = host.ph.broadcastPing(host.port)
    assert rc == dxl.COMM_SUCCESS and sorted(ids) == list(range(1, 21))
    host.close()
    log = sim.stop()
    assert log["summary"]["protocol_errors_by_kind"] == {"rejected_write": 1}


def test_dynamixel_sdk_sync_write_moves_the_body_and_sync_read_reports_it(start_sim):
    sim = start_sim("humanoid")
    host = DxlHost(sim.link, range(1, 21))
    host.torque(True)
    goals = dict(HUMANOID_STAND)
    goals[1] = 0.6  # r_sho_pitch forward
    goals[19] = -0.5  # head_pan
    for _ in range(100):  # 1 s in lockstep
        pos = host.cycle(goals)
    assert abs(rad(pos[1]) - 0.6) < 0.05
    assert abs(rad(pos[19]) + 0.5) < 0.05
    assert abs(rad(pos[4]) - 1.3) < 0.05
    host.close()
    log = sim.stop()
    s = log["summary"]
    assert s["frames_received"] == 100 and s["frames_with_all_servos"] == 100
    assert s["protocol_errors"] == 0 and not s["fell"]
    assert log["frames"][0]["goals"]["r_sho_pitch"] == ticks(0.6)
    assert abs(log["frames"][1]["t"] - 0.01) < 1e-9  # one tick per frame
    assert len(log["samples"]["t"]) == 100


def test_lockstep_is_deterministic(start_sim):
    def run():
        sim = start_sim("humanoid")
        host = DxlHost(sim.link, range(1, 21))
        host.torque(True)
        seen = []
        for k in range(150):
            g = dict(HUMANOID_STAND)
            g[11] = g[12] = -0.4 * math.sin(k / 20)  # hips
            g[13] = g[14] = 0.8 * math.sin(k / 20)  # knees
            seen.append(host.cycle(g))
        host.close()
        return seen, sim.stop()["samples"]["q_rad"]

    a, qa = run()
    b, qb = run()
    assert a == b and qa == qb
    assert a[0] != a[-1]  # the body moved


def test_torque_off_goes_limp_and_the_humanoid_falls(start_sim):
    sim = start_sim("humanoid")
    host = DxlHost(sim.link, range(1, 21))
    host.torque(True)
    for _ in range(50):
        host.cycle(HUMANOID_STAND)
    host.torque(False)
    for _ in range(200):
        host.cycle(HUMANOID_STAND)
    host.close()
    s = sim.stop()["summary"]
    assert s["fell"] and s["fell_at"] > 0.5
    assert s["min_base_height"] < 0.14


def test_feetech_sdk_ping_read_sync_write_sync_read(start_sim):
    sim = start_sim("arm")
    host = StsHost(sim.link, range(1, 7))
    for i in range(1, 7):
        assert host.ph.ping(host.port, i) == (777, scs.COMM_SUCCESS, 0)
    assert host.ph.read1ByteTxRx(host.port, 4, 5) == (4, scs.COMM_SUCCESS, 0)
    host.torque(True)
    goals = {1: 0.5, 2: 0.8, 3: -0.6, 4: 0.3, 5: -1.0, 6: 0.4}
    for _ in range(150):
        pos = host.cycle(goals)
    for i, q in goals.items():
        assert abs(rad(pos[i]) - q) < 0.05, (i, rad(pos[i]), q)
    host.close()
    s = sim.stop()["summary"]
    assert s["frames_received"] == 150 and s["protocol_errors"] == 0
    assert s["fell"] is False and s["min_base_height"] is None  # the arm is bolted down


def test_feetech_torque_off_lets_the_arm_drop(start_sim):
    sim = start_sim("arm")
    host = StsHost(sim.link, range(1, 7))
    host.torque(True)
    goals = {1: 0.0, 2: 0.9, 3: 0.0, 4: 0.0, 5: 0.0, 6: 0.0}
    for _ in range(100):
        pos = host.cycle(goals)
    held = rad(pos[2])
    assert abs(held - 0.9) < 0.05
    assert host.ph.write1ByteTxRx(host.port, 2, 40, 0) == (scs.COMM_SUCCESS, 0)
    for _ in range(100):
        pos = host.cycle({i: q for i, q in goals.items() if i != 2})
    assert rad(pos[2]) > held + 0.3  # gravity pulls the limp shoulder further down
    host.close()
    sim.stop()


def test_wall_clock_mode_runs_physics_in_real_time_and_reports_frame_timing(start_sim):
    import time

    sim = start_sim("humanoid", clock="wall")
    host = DxlHost(sim.link, range(1, 21))
    t0 = time.monotonic()
    host.torque(True)  # physics starts now
    for _ in range(20):
        host.cycle(HUMANOID_STAND)
        time.sleep(0.01)
    time.sleep(0.5)
    host.cycle(HUMANOID_STAND)  # answered after physics caught up with the wall clock
    elapsed = time.monotonic() - t0
    host.close()
    log = sim.stop()
    s = log["summary"]
    last = log["frames"][-1]["t"]
    assert s["clock"] == "wall" and s["frames_received"] == 21
    assert last >= 0.5 + 20 * 0.01  # physics ran through the time the host waited
    assert last <= elapsed + 0.01  # and never ahead of the wall clock
    t = s["timing"]
    assert t["frames"] == 21 and t["interval_max_s"] >= 0.5 and t["interval_p50_s"] >= 0.01
    assert not s["fell"]
