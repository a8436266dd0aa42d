"""The MuJoCo body: joint targets in, joint positions and base pose out. No I/O, no clock."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np


def actuator_of(model: mujoco.MjModel, joint: str) -> int:
    """The actuator named like `joint`, else the one whose transmission is that joint."""
    try:
        return model.actuator(joint).id
    except KeyError:
        pass
    j = model.joint(joint).id
    for a in range(model.nu):
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == j:
            return a
    raise KeyError(f"no actuator drives joint {joint!r}")


def keyframe_pose(xml: str | Path, joints: list[str], keyframe: str = "stand") -> dict:
    """A model's keyframe as {"base": free-joint qpos, "q": {joint: rad}} (to start another model
    with the same joints in the same pose)."""
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(keyframe).id)
    return {"base": d.qpos[:7].copy(), "q": {n: float(d.qpos[m.jnt_qposadr[m.joint(n).id]]) for n in joints}}


class Body:
    """A MuJoCo model whose named joints are each driven by one position actuator of the same name."""

    def __init__(self, xml: str | Path, joints: list[str], keyframe: str = "stand", stand: dict | None = None):
        """`stand` ({"base": [x y z qw qx qy qz], "q": {joint: rad}}) is the starting pose of a model
        without the `keyframe` (the reference OP3 has none); its actuators may be named anything, each
        drives one joint."""
        self.model = mujoco.MjModel.from_xml_path(str(xml))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.joints = list(joints)
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in joints])
        self.dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in joints])
        self.act = np.array([actuator_of(m, n) for n in joints])
        self.index = {n: k for k, n in enumerate(joints)}
        self._gain = m.actuator_gainprm[:, 0].copy()
        self._bias = m.actuator_biasprm[:, :3].copy()
        self.floating = m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
        self.key = None
        if keyframe:
            try:
                self.key = m.key(keyframe).id
            except KeyError:
                if stand is None:
                    raise
        self.stand = stand
        self.reset()

    def reset(self):
        if self.key is not None:
            mujoco.mj_resetDataKeyframe(self.model, self.data, self.key)
        else:
            mujoco.mj_resetData(self.model, self.data)
            if self.stand is not None:
                if self.floating:
                    self.data.qpos[:7] = self.stand["base"]
                for n, v in self.stand["q"].items():
                    if n in self.index:
                        k = self.index[n]
                        self.data.qpos[self.qadr[k]] = v
                        self.data.ctrl[self.act[k]] = v
        self.torque = np.ones(len(self.joints), dtype=bool)
        mujoco.mj_forward(self.model, self.data)
        self.stand_height = self.base_height()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def set_goal(self, joint: str, rad: float) -> None:
        self.data.ctrl[self.act[self.index[joint]]] = rad

    def goal(self, joint: str) -> float:
        return float(self.data.ctrl[self.act[self.index[joint]]])

    def set_torque(self, joint: str, on: bool) -> None:
        """Torque off: the actuator exerts nothing and the joint goes limp."""
        k = self.index[joint]
        a = self.act[k]
        self.torque[k] = on
        self.model.actuator_gainprm[a, 0] = self._gain[a] if on else 0.0
        self.model.actuator_biasprm[a, :3] = self._bias[a] if on else 0.0

    def hold(self, joint: str, rad: float) -> None:
        """Put a joint at `rad`, at rest (a hand or a jig holding it)."""
        k = self.index[joint]
        self.data.qpos[self.qadr[k]] = rad
        self.data.qvel[self.dadr[k]] = 0.0

    def forward(self) -> None:
        """Recompute what follows from the positions (after `hold`)."""
        mujoco.mj_forward(self.model, self.data)

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n) if n > 1 else mujoco.mj_step(self.model, self.data)

    def steps_for(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.timestep)))

    def q(self) -> np.ndarray:
        return self.data.qpos[self.qadr].copy()

    def qd(self) -> np.ndarray:
        return self.data.qvel[self.dadr].copy()

    def position(self, joint: str) -> float:
        return float(self.data.qpos[self.qadr[self.index[joint]]])

    def velocity(self, joint: str) -> float:
        return float(self.data.qvel[self.dadr[self.index[joint]]])

    def effort(self, joint: str) -> float:
        return float(self.data.actuator_force[self.act[self.index[joint]]])

    def force_limit(self, joint: str) -> float:
        return float(self.model.actuator_forcerange[self.act[self.index[joint]], 1])

    def base_height(self) -> float:
        return float(self.data.qpos[2]) if self.floating else 0.0

    def tilt_deg(self) -> float:
        """Angle between the base's up axis and the world's vertical."""
        if not self.floating:
            return 0.0
        w, x, y, z = self.data.qpos[3:7]
        up_z = 1.0 - 2.0 * (x * x + y * y)  # z component of the body z axis
        return math.degrees(math.acos(max(-1.0, min(1.0, up_z / (w * w + x * x + y * y + z * z)))))
