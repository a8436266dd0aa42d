"""A pose sequence for the humanoid, and a driver that plays it on any MuJoCo model with the OP3's joints.

Used by the model tests (the project's humanoid against the reference OP3 model) and by
`python -m sim demo`, which shows the body dancing without the daemon.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

STAND = {"l_sho_roll": 1.3, "r_sho_roll": -1.3}


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3 - 2 * x)


def humanoid_sequence(t: float) -> dict[str, float]:
    """Joint targets at time t: 1 s standing, then arm waves, a squat, head turns and a side sway."""
    q = dict(STAND)
    if t < 1.0:
        return q
    u = t - 1.0
    w = 2 * math.pi * 1.0  # 1 Hz
    ramp = _smooth(u / 0.5)
    q["r_sho_pitch"] = ramp * 0.5 * math.sin(w * u)
    q["l_sho_pitch"] = -ramp * 0.5 * math.sin(w * u)
    # elbows bend outward (away from the hips): + on the left, - on the right
    q["r_el"] = -ramp * 0.4 * (1 - math.cos(w * u))
    q["l_el"] = ramp * 0.4 * (1 - math.cos(w * u))
    q["head_pan"] = ramp * 0.6 * math.sin(0.5 * w * u)
    q["head_tilt"] = ramp * 0.2 * math.sin(w * u)
    # squat: hips, knees and ankles bend together so the trunk stays upright
    squat = 0.35 * ramp * (1 - math.cos(0.5 * w * u)) / 2
    q["r_hip_pitch"] = squat
    q["l_hip_pitch"] = -squat
    q["r_knee"] = -2 * squat
    q["l_knee"] = 2 * squat
    q["r_ank_pitch"] = -squat
    q["l_ank_pitch"] = squat
    # side sway: hip roll and ankle roll cancel, so the feet stay flat
    sway = 0.08 * ramp * math.sin(0.5 * w * u)
    q["r_hip_roll"] = q["l_hip_roll"] = sway
    q["r_ank_roll"] = q["l_ank_roll"] = sway
    return q


def joint_actuators(model: mujoco.MjModel) -> dict[str, int]:
    """Joint name -> the actuator that drives it."""
    out = {}
    for a in range(model.nu):
        j = model.actuator_trnid[a, 0]
        out[model.joint(j).name] = a
    return out


def play(model: mujoco.MjModel, sequence, duration: float, hz: float = 100.0, base_z: float | None = None):
    """Play `sequence(t) -> {joint: rad}` as position targets at `hz`; returns what happened.

    Starts every listed joint at its first target and the base at `base_z` (if given), upright.
    Returns {"errors": {joint: [|q - goal| each tick]}, "min_z", "max_tilt_deg", "up": bool}.
    """
    data = mujoco.MjData(model)
    acts = joint_actuators(model)
    first = sequence(0.0)
    if base_z is not None:
        data.qpos[2] = base_z
        data.qpos[3:7] = [1, 0, 0, 0]
    for n, v in first.items():
        data.qpos[model.jnt_qposadr[model.joint(n).id]] = v
    mujoco.mj_forward(model, data)
    sub = max(1, int(round(1.0 / hz / model.opt.timestep)))
    errors = {n: [] for n in acts}
    min_z, max_tilt = float("inf"), 0.0
    for k in range(int(round(duration * hz))):
        goal = sequence(k / hz)
        for n, a in acts.items():
            data.ctrl[a] = goal.get(n, 0.0)
        mujoco.mj_step(model, data, nstep=sub)
        for n, a in acts.items():
            errors[n].append(abs(data.qpos[model.jnt_qposadr[model.joint(n).id]] - data.ctrl[a]))
        w, x, y, z = data.qpos[3:7]
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y)))))
        min_z, max_tilt = min(min_z, float(data.qpos[2])), max(max_tilt, tilt)
    return {"errors": errors, "min_z": min_z, "max_tilt_deg": max_tilt, "up": min_z > 0.14 and max_tilt < 45.0}


def p95(values) -> float:
    return float(np.percentile(np.asarray(values), 95))
