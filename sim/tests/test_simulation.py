"""The simulation as a plant, fed packets directly (no pty): frames, lockstep stepping, the log."""

import math

import pytest

from sim import dynamixel as dx
from sim import feetech as ft
from sim.faults import Faults, parse_silent
from sim.robots import ARM, HUMANOID, RobotFile
from sim.simulation import Simulation


def le(v, n=4):
    return int(v).to_bytes(n, "little", signed=True)


def torque_all(sim):
    for _, i in sim.spec.joints:
        sim.bus.feed(dx.encode(i, dx.WRITE, bytes([64, 0, 1])))


def sync_write(goals):
    return dx.encode(0xFE, dx.SYNC_WRITE, bytes([116, 0, 4, 0]) + b"".join(bytes([i]) + le(t) for i, t in goals.items()))


def stand_ticks():
    g = {i: 2048 for i in range(1, 21)}
    g[3], g[4] = 2048 - round(1.3 * 4096 / (2 * math.pi)), 2048 + round(1.3 * 4096 / (2 * math.pi))
    return g


def test_physics_waits_for_the_host_then_steps_one_tick_per_frame():
    sim = Simulation(HUMANOID, "lockstep", 100.0)
    sim.bus.feed(dx.encode(1, dx.PING))
    sim.bus.feed(dx.encode(0xFE, dx.SYNC_READ, bytes([132, 0, 4, 0]) + bytes(range(1, 21))))
    assert sim.time == 0.0 and not sim.frames  # reads alone move nothing
    torque_all(sim)
    assert sim.time == 0.0  # torque on starts the body, but lockstep waits for a frame
    for _ in range(3):
        sim.bus.feed(sync_write(stand_ticks()))
    assert len(sim.frames) == 3 and sim.time == pytest.approx(0.03)
    assert [f.t for f in sim.frames] == pytest.approx([0.0, 0.01, 0.02])


def test_plain_goal_writes_make_one_frame_stepped_at_the_next_read():
    sim = Simulation(HUMANOID, "lockstep", 100.0)
    torque_all(sim)
    for i, t in stand_ticks().items():
        sim.bus.feed(dx.encode(i, dx.WRITE, bytes([116, 0]) + le(t)))
    assert sim.frames == [] and sim.time == 0.0
    sim.bus.feed(dx.encode(0xFE, dx.SYNC_READ, bytes([132, 0, 4, 0]) + bytes([1])))
    assert len(sim.frames) == 1 and sim.frames[0].kind == "write" and len(sim.frames[0].goals) == 20
    assert sim.time == pytest.approx(0.01)
    # a second goal for the same servo before any read closes the frame too
    sim.bus.feed(dx.encode(5, dx.WRITE, bytes([116, 0]) + le(2100)))
    sim.bus.feed(dx.encode(5, dx.WRITE, bytes([116, 0]) + le(2110)))
    assert len(sim.frames) == 2 and sim.frames[1].goals == {"r_el": 2100}


def test_wall_mode_frames_do_not_step_physics_the_caller_advances_time():
    sim = Simulation(HUMANOID, "wall", 100.0)
    torque_all(sim)
    sim.bus.feed(sync_write(stand_ticks()))
    assert len(sim.frames) == 1 and sim.time == 0.0
    sim.advance_to(0.25)
    assert sim.time == pytest.approx(0.25, abs=0.002)
    assert len(sim.samples_t) == 25


def test_present_position_follows_the_goal():
    sim = Simulation(HUMANOID, "lockstep", 100.0)
    torque_all(sim)
    goals = stand_ticks()
    goals[19] = 2048 + 300  # head_pan
    for _ in range(80):
        sim.bus.feed(sync_write(goals))
    r = sim.bus.feed(dx.encode(19, dx.READ, bytes([132, 0, 4, 0])))[0]
    present = int.from_bytes(r[9:13], "little", signed=True)
    assert abs(present - 2348) < 10
    s = sim.summary()
    assert s["tracking"]["per_joint"]["head_pan"]["p50_rad"] is not None
    assert s["frames_received"] == 80 and s["frames_with_all_servos"] == 80


def test_limits_from_the_robot_file_are_checked_on_every_frame_goal():
    rf = RobotFile(path="robots/humanoid.toml", limits={"head_pan": (-0.5, 0.5)})
    sim = Simulation(HUMANOID, "lockstep", 100.0, robot_file=rf)
    torque_all(sim)
    goals = stand_ticks()
    goals[19] = 2048 + round(0.6 * 4096 / (2 * math.pi))
    sim.bus.feed(sync_write(goals))
    goals[19] = 2048 + round(0.5 * 4096 / (2 * math.pi))  # on the limit, within rounding: fine
    sim.bus.feed(sync_write(goals))
    s = sim.summary()["limits"]
    assert s["checked"] and s["goals_outside"] == 1 and s["goals_outside_by_joint"] == {"head_pan": 1}


def test_torque_off_humanoid_falls_and_the_summary_says_when():
    sim = Simulation(HUMANOID, "lockstep", 100.0)
    torque_all(sim)
    sim.bus.feed(sync_write(stand_ticks()))
    sim.bus.feed(dx.encode(0xFE, dx.WRITE, bytes([64, 0, 0])))  # broadcast torque off
    for _ in range(200):
        sim.bus.feed(sync_write(stand_ticks()))
    s = sim.summary()
    assert s["fell"] and 0.0 < s["fell_at"] < 2.0 and s["fall_reason"]


def test_silent_servo_is_left_out_of_frames():
    sim = Simulation(HUMANOID, "lockstep", 100.0, faults=Faults(silences=[parse_silent("7")]))
    torque_all(sim)
    sim.bus.feed(sync_write(stand_ticks()))
    assert "r_hip_yaw" not in sim.frames[0].goals and len(sim.frames[0].goals) == 19


def test_feetech_arm_frames_and_present_position_wraps_to_one_turn():
    sim = Simulation(ARM, "lockstep", 100.0)
    for i in range(1, 7):
        sim.bus.feed(ft.encode(i, ft.WRITE, bytes([40, 1])))
    goals = {i: 2048 for i in range(1, 7)}
    goals[1] = 2048 + 1000
    for _ in range(100):
        sim.bus.feed(ft.encode(0xFE, ft.SYNC_WRITE, bytes([42, 2]) + b"".join(bytes([i]) + t.to_bytes(2, "little") for i, t in goals.items())))
    assert len(sim.frames) == 100
    r = sim.bus.feed(ft.encode(1, ft.READ, bytes([56, 2])))[0]
    assert abs(int.from_bytes(r[5:7], "little") - 3048) < 15
    assert sim.summary()["fell"] is False


def test_bad_clock_and_tick_rate_are_refused():
    with pytest.raises(ValueError, match="lockstep or wall"):
        Simulation(HUMANOID, "audio")
    with pytest.raises(ValueError, match="positive"):
        Simulation(HUMANOID, "lockstep", 0.0)
