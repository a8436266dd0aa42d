"""How the servos are fitted to the simulated robot: factory-fresh servos, one servo on the bus at a
time, a horn mounted off, a jig holding the pose while torque is off, registers set one by one, and
a power cycle that keeps only what the EEPROM saved."""

import os
import signal
import subprocess
import sys
import time

import dynamixel_sdk as dxl
import pytest

from sim import dynamixel as dx
from sim import feetech as ft
from sim.cli import configure_servos, jig_pose, parse_horn_offset, parse_register
from sim.robots import ARM, HUMANOID, RobotFile, load_robot_file
from sim.servo import rad_to_ticks, ticks_to_rad
from sim.simulation import Simulation

from .conftest import REPO


def ping(sim, servo_id, baud):
    sim.bus.line_baud = baud
    if sim.spec.protocol == "dynamixel":
        return sim.bus.feed(dx.encode(servo_id, dx.PING))
    return sim.bus.feed(ft.encode(servo_id, ft.PING))


def read_word(sim, servo_id, addr, n):
    """A register's value, read as a host does (little-endian)."""
    if sim.spec.protocol == "dynamixel":
        (r,) = sim.bus.feed(dx.encode(servo_id, dx.READ, bytes([addr & 0xFF, addr >> 8, n, 0])))
        return int.from_bytes(r[9 : 9 + n], "little", signed=True)
    (r,) = sim.bus.feed(ft.encode(servo_id, ft.READ, bytes([addr, n])))
    return int.from_bytes(r[5 : 5 + n], "little")


@pytest.mark.parametrize("spec,joint,factory_baud,other_baud", [(HUMANOID, "l_el", 57_600, 1_000_000), (ARM, "elbow_flex", 1_000_000, 57_600)])
def test_a_factory_servo_alone_on_the_bus_is_id_1_at_its_factory_baud_with_a_500_us_return_delay(spec, joint, factory_baud, other_baud):
    sim = Simulation(spec, "lockstep", 100.0, wired={joint})
    configure_servos(sim, factory=True)
    assert [s.joint for s in sim.bus.servos.values()] == [joint]
    assert ping(sim, 1, other_baud) == []  # strict baud: deaf at any other rate
    assert len(ping(sim, 1, factory_baud)) == 1
    assert sim.bus.delay_s == pytest.approx(500e-6)
    bcast = ping(sim, 0xFE, factory_baud)
    assert len(bcast) == 1  # the others are not wired
    assert ping(sim, dict(spec.joints)[joint], factory_baud) == []


def test_factory_servos_cannot_share_a_bus():
    sim = Simulation(ARM, "lockstep", 100.0, wired={"shoulder_pan", "gripper"})
    with pytest.raises(ValueError, match="shoulder_pan and gripper both have id 1"):
        configure_servos(sim, factory=True)


def test_unknown_joints_are_named():
    with pytest.raises(ValueError, match="wired joint 'elbow'.*joints: shoulder_pan"):
        Simulation(ARM, "lockstep", 100.0, wired={"elbow"})
    with pytest.raises(ValueError, match="horn offset of joint 'nose'"):
        Simulation(ARM, "lockstep", 100.0, horn_ticks={"nose": 3})


@pytest.mark.parametrize("spec,joint,addr,n", [(HUMANOID, "r_el", 132, 4), (ARM, "wrist_flex", 56, 2)])
def test_a_horn_offset_shifts_the_position_registers_from_the_joint_angle(spec, joint, addr, n):
    sim = Simulation(spec, "lockstep", 100.0, horn_ticks={joint: -55})
    configure_servos(sim)
    i = dict(spec.joints)[joint]
    q = sim.body.position(joint)
    assert read_word(sim, i, addr, n) == rad_to_ticks(q) - 55
    # a goal of G ticks drives the joint to the angle of G + 55
    s = sim.bus.servos[i]
    sim.on_torque(s, True)
    sim.on_goal(s, 2100)
    sim.before_read()
    assert sim.body.goal(joint) == pytest.approx(ticks_to_rad(2155))
    assert sim.frames[-1].goals[joint] == 2155  # the log speaks of joint angles


@pytest.mark.parametrize("spec", [HUMANOID, ARM])
def test_a_jig_holds_the_rest_pose_while_torque_is_off(spec):
    rfile = load_robot_file(REPO / "robots" / f"{spec.name}.toml", spec)
    names = [n for n, _ in spec.joints]
    pose = jig_pose("rest", names, rfile)
    assert pose == {n: rfile.rest[n] for n in names} and any(v != 0 for v in pose.values())
    sim = Simulation(spec, "wall", 100.0, rfile, jig=pose, horn_ticks={names[1]: 37})
    configure_servos(sim)
    for s in sim.servos:
        s.table.set("torque_enable", 0)
    first = sim.servos[0]
    sim.bus.line_baud = None
    sim.on_torque(first, True)  # physics runs; the joints with torque off stay where the jig holds them
    sim.advance_to(0.3)
    for n, i in spec.joints[1:]:
        sim.refresh(sim.bus.servos[i])
        want = rad_to_ticks(pose[n]) + (37 if n == names[1] else 0)
        assert sim.bus.servos[i].table.get("present_position") == want, n
    assert jig_pose("zero", names, rfile) == {n: 0.0 for n in names}


def test_a_rest_jig_needs_every_rest_angle():
    rf = RobotFile(REPO / "x.toml", rest={"shoulder_pan": 0.1})
    with pytest.raises(ValueError, match="no rest_rad for shoulder_lift, elbow_flex"):
        jig_pose("rest", [n for n, _ in ARM.joints], rf)
    with pytest.raises(ValueError, match="no robot file"):
        jig_pose("rest", ["a"], None)


def test_registers_are_set_by_name_and_checked():
    sim = Simulation(ARM, "lockstep", 100.0)
    configure_servos(sim, registers=[parse_register("gripper:return_delay_time=250"), parse_register("wrist_roll:max_angle_limit=0x800")])
    assert sim.bus.servos[6].table.return_delay_s() == pytest.approx(500e-6)
    assert sim.bus.servos[5].table.get("max_angle_limit") == 2048
    assert sim.bus.servos[1].table.get("return_delay_time") == 0
    sim.power_cycle()  # set at start, as the EEPROM keeps it
    assert sim.bus.servos[6].table.get("return_delay_time") == 250
    with pytest.raises(ValueError, match="no register 'delay'"):
        configure_servos(sim, registers=[("gripper", "delay", 1)])
    with pytest.raises(ValueError, match="expected 0..255"):
        configure_servos(sim, registers=[("gripper", "return_delay_time", 300)])
    with pytest.raises(ValueError, match="expected JOINT:NAME=VALUE"):
        parse_register("gripper:return_delay_time")
    assert parse_horn_offset("r_el:-55") == ("r_el", -55)
    with pytest.raises(ValueError, match="not a whole number"):
        parse_horn_offset("r_el:lots")


def test_a_feetech_id_written_with_the_lock_on_is_lost_at_power_off_but_not_between_hosts():
    sim = Simulation(ARM, "lockstep", 100.0, wired={"gripper"})
    configure_servos(sim, factory=True)
    sim.bus.line_baud = 1_000_000
    sim.bus.feed(ft.encode(1, ft.WRITE, bytes([5, 6])))  # lock on: acts now
    assert sorted(sim.bus.servos) == [6]
    sim.power_cycle()
    assert sorted(sim.bus.servos) == [1]
    for i, b in ((1, bytes([55, 0])), (1, bytes([5, 6])), (6, bytes([55, 1]))):  # unlock, write, lock: saved
        sim.bus.feed(ft.encode(i, ft.WRITE, b))
    sim.power_cycle()
    assert sorted(sim.bus.servos) == [6]


def test_the_command_line_wires_a_factory_servo_and_sigusr1_power_cycles_it(start_sim):
    p = start_sim("humanoid", extra=["--factory", "--only", "r_knee", "--quiet"])
    port = dxl.PortHandler(str(p.link))
    ph = dxl.PacketHandler(2.0)
    try:
        assert port.openPort() and port.setBaudRate(1_000_000)
        assert ph.ping(port, 1)[1] != dxl.COMM_SUCCESS
        assert port.setBaudRate(57_600)
        model, rc, err = ph.ping(port, 1)
        assert (model, rc, err) == (1020, dxl.COMM_SUCCESS, 0)
        assert ph.write1ByteTxRx(port, 1, 7, 13)[0] == dxl.COMM_SUCCESS  # id 13, kept (torque is off)
        p.proc.send_signal(signal.SIGUSR1)
        time.sleep(0.3)
        assert ph.ping(port, 13)[1] == dxl.COMM_SUCCESS and ph.ping(port, 1)[1] != dxl.COMM_SUCCESS
    finally:
        port.closePort()
    p.stop()


@pytest.mark.parametrize("args,msg", [
    (["--factory"], "both have id 1"),
    (["--horn-offset", "r_el"], "--horn-offset 'r_el': expected JOINT:VALUE"),
    (["--only", "r_elbow"], "wired joint 'r_elbow'"),
    (["--register", "r_el:id=300"], "expected 0..255"),
])
def test_bad_wiring_is_a_clear_error(tmp_path, args, msg):
    r = subprocess.run([sys.executable, "-m", "sim", "--robot", "humanoid", "--link", str(tmp_path / "tty"), *args],
                       cwd=REPO, capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert r.returncode == 2 and msg in r.stderr, r.stderr
