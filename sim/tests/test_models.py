"""The project's models: the humanoid matches the OP3's joints and behaves like the reference model."""

import itertools
import tomllib

import mujoco
import numpy as np
import pytest

from sim.body import Body
from sim.poses import STAND, humanoid_sequence, p95, play
from sim.robots import ARM, HUMANOID, REPO_ROOT

from .conftest import shared_path

# The OP3's joint axes in its zero pose (body frame), as the robot files and the daemon assume them.
OP3_AXES = {
    "head_pan": (0, 0, 1), "head_tilt": (0, -1, 0),
    "l_sho_pitch": (0, 1, 0), "l_sho_roll": (-1, 0, 0), "l_el": (1, 0, 0),
    "r_sho_pitch": (0, -1, 0), "r_sho_roll": (-1, 0, 0), "r_el": (1, 0, 0),
    "l_hip_yaw": (0, 0, -1), "l_hip_roll": (-1, 0, 0), "l_hip_pitch": (0, 1, 0), "l_knee": (0, 1, 0),
    "l_ank_pitch": (0, -1, 0), "l_ank_roll": (1, 0, 0),
    "r_hip_yaw": (0, 0, -1), "r_hip_roll": (-1, 0, 0), "r_hip_pitch": (0, -1, 0), "r_knee": (0, -1, 0),
    "r_ank_pitch": (0, 1, 0), "r_ank_roll": (1, 0, 0),
}


def zero_pose_frames(model):
    """World axis and anchor of every hinge with the base at the origin, all joints at zero."""
    d = mujoco.MjData(model)
    d.qpos[:] = 0
    d.qpos[3] = 1  # base upright at the origin
    mujoco.mj_kinematics(model, d)
    out = {}
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            out[model.joint(j).name] = (d.xaxis[j].copy(), d.xanchor[j].copy())
    return out


def test_humanoid_has_the_op3_joints_axes_and_about_3_kg():
    m = mujoco.MjModel.from_xml_path(str(HUMANOID.xml))
    frames = zero_pose_frames(m)
    assert set(frames) == set(OP3_AXES) == {n for n, _ in HUMANOID.joints}
    for n, axis in OP3_AXES.items():
        assert np.allclose(frames[n][0], axis), n
    assert 2.8 < m.body_subtreemass[1] < 3.5
    # one XM430 position actuator per joint, same name
    assert sorted(m.actuator(a).name for a in range(m.nu)) == sorted(OP3_AXES)


def test_humanoid_stands_on_its_keyframe_with_torque_on():
    b = Body(HUMANOID.xml, [n for n, _ in HUMANOID.joints])
    z0 = b.base_height()
    b.step(2500)  # 5 s
    assert abs(b.base_height() - z0) < 0.01 and b.tilt_deg() < 5


def test_arm_matches_its_joint_list_and_holds_a_pose():
    b = Body(ARM.xml, [n for n, _ in ARM.joints])
    assert not b.floating
    goal = {"shoulder_pan": 0.5, "shoulder_lift": 1.0, "elbow_flex": -1.2, "wrist_flex": 0.6, "wrist_roll": -0.4, "gripper": 0.7}
    for n, v in goal.items():
        b.set_goal(n, v)
    b.step(1000)
    for n, v in goal.items():
        assert abs(b.position(n) - v) < 0.05, n


def heaviest_static_load(spec, chain, limits, points=9):
    """Each joint of `chain`: the largest gravity torque it holds (N m) with the chain's joints on a grid
    of `points` per joint within `limits`, the others at zero and a floating base upright."""
    m = mujoco.MjModel.from_xml_path(str(spec.xml))
    d = mujoco.MjData(m)
    qadr = [m.jnt_qposadr[m.joint(n).id] for n in chain]
    dadr = [m.jnt_dofadr[m.joint(n).id] for n in chain]
    worst = np.zeros(len(chain))
    for q in itertools.product(*(np.linspace(*limits[n], points) for n in chain)):
        d.qpos[:] = 0
        if spec.floating:
            d.qpos[3] = 1
        d.qpos[qadr] = q
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        worst = np.maximum(worst, np.abs(d.qfrc_bias[dadr]))
    return m, dict(zip(chain, worst))


# The joints that hold up a load as a chain (the humanoid's legs stand on the floor: not here).
LOADED_CHAINS = [
    (ARM, ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex")),
    (ARM, ("wrist_roll", "gripper")),
    (HUMANOID, ("r_sho_pitch", "r_sho_roll", "r_el")),
    (HUMANOID, ("l_sho_pitch", "l_sho_roll", "l_el")),
    (HUMANOID, ("head_pan", "head_tilt")),
]


@pytest.mark.parametrize("spec, chain", LOADED_CHAINS, ids=lambda x: x.name if hasattr(x, "name") else x[0])
def test_speed_limits_leave_the_servo_torque_at_its_load(spec, chain):
    """At a joint's speed limit (its robot file's max_speed_rad_s) the servo's motor braking (joint
    damping x speed), the heaviest gravity load over its range and friction leave at least a tenth of
    its stall torque for the position loop to turn and hold: a joint told to go faster than its motor
    at that load falls behind its goals (the dry runs' tracking bound)."""
    doc = tomllib.loads((REPO_ROOT / "robots" / f"{spec.name}.toml").read_text())
    joints = {j["name"]: j for j in doc["joints"]}
    limits = {n: (joints[n]["min_rad"], joints[n]["max_rad"]) for n in chain}
    m, load = heaviest_static_load(spec, chain, limits)
    for n in chain:
        dof = m.jnt_dofadr[m.joint(n).id]
        stall = m.actuator_forcerange[m.actuator(n).id, 1]
        speed = joints[n]["max_speed_rad_s"]
        left = stall - m.dof_damping[dof] * speed - load[n] - m.dof_frictionloss[dof]
        loaded_speed = (stall - load[n] - m.dof_frictionloss[dof]) / m.dof_damping[dof]
        assert left >= 0.1 * stall, (
            f"{spec.name} {n}: at {speed} rad/s {left:.2f} N m of {stall} left after a load of {load[n]:.2f} N m "
            f"(loaded speed {loaded_speed:.2f} rad/s)"
        )


def test_humanoid_plays_the_pose_sequence_and_stays_up():
    m = mujoco.MjModel.from_xml_path(str(HUMANOID.xml))
    r = play(m, humanoid_sequence, duration=8.0, base_z=0.2795)
    assert r["up"], r
    worst = max(p95(e) for e in r["errors"].values())
    assert worst < 0.15


def elbows_inward(t):
    """Bend both elbows into the hips: the forearms hit the legs and stop there."""
    q = dict(STAND)
    q["l_el"], q["r_el"] = -1.2 * min(1.0, t), 1.2 * min(1.0, t)
    return q


def test_arms_collide_with_the_body():
    r = play(mujoco.MjModel.from_xml_path(str(HUMANOID.xml)), elbows_inward, duration=2.0, base_z=0.2795)
    assert r["errors"]["l_el"][-1] > 0.05 and r["errors"]["r_el"][-1] > 0.05  # stopped short of the goal
    assert r["up"]


@pytest.fixture(scope="module")
def reference():
    return mujoco.MjModel.from_xml_path(str(shared_path("models/robotis_op3/scene_phys.xml")))


def test_same_joints_axes_and_zero_pose_as_the_reference(reference):
    ours = zero_pose_frames(mujoco.MjModel.from_xml_path(str(HUMANOID.xml)))
    ref = zero_pose_frames(reference)
    assert set(ours) == set(ref)
    for n in ref:
        assert np.allclose(ours[n][0], ref[n][0], atol=1e-6), f"{n}: axis {ours[n][0]} vs reference {ref[n][0]}"
        assert np.linalg.norm(ours[n][1] - ref[n][1]) < 0.003, f"{n}: anchor {ours[n][1]} vs reference {ref[n][1]}"
    assert abs(mujoco.MjModel.from_xml_path(str(HUMANOID.xml)).body_subtreemass[1] - reference.body_subtreemass[1]) < 0.15


def test_same_pose_sequence_tracks_like_the_reference_and_both_stay_up(reference):
    ours = play(mujoco.MjModel.from_xml_path(str(HUMANOID.xml)), humanoid_sequence, duration=8.0, base_z=0.2795)
    ref = play(reference, humanoid_sequence, duration=8.0, base_z=0.2795)
    assert ours["up"] and ref["up"], (ours["min_z"], ours["max_tilt_deg"], ref["min_z"], ref["max_tilt_deg"])
    for n in ref["errors"]:
        a, b = p95(ours["errors"][n]), p95(ref["errors"][n])
        # the same servos on bodies of the same masses: tracking agrees within 0.05 rad (3 degrees)
        assert abs(a - b) < 0.05, f"{n}: tracking p95 {a:.3f} rad, reference {b:.3f} rad"
    assert abs(ours["min_z"] - ref["min_z"]) < 0.02


def test_arms_stop_on_the_body_like_the_reference(reference):
    ours = play(mujoco.MjModel.from_xml_path(str(HUMANOID.xml)), elbows_inward, duration=2.0, base_z=0.2795)
    ref = play(reference, elbows_inward, duration=2.0, base_z=0.2795)
    for n in ("l_el", "r_el"):
        assert ref["errors"][n][-1] > 0.05
        assert abs(ours["errors"][n][-1] - ref["errors"][n][-1]) < 0.1, n
