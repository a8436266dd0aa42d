#!/usr/bin/env python3
"""The feet of a humanoid's sim log (`python3 -m sim dance --log LOG`), beyond `sim check`'s summary.

    python3 tools/legs_log.py touchdowns LOG...
    python3 tools/legs_log.py slip LOG...
    python3 tools/legs_log.py descent MODEL.xml LOG...

`touchdowns`: each foot's touchdowns against the song's reference beats (the `.beats` file the log
names). A touchdown is the first sample after a lift (the sole 10 mm or more up) at which the foot's
floor contacts push up with TOUCH_LOAD of the body's weight or more. It is on the beat within a
quarter beat of a beat, on the "and" within a quarter beat of a half-way point. One markdown row
per log: touchdowns, on the beat, on the "and", the median offset (ms) of those on the beat.

`slip`: the plain stance-foot slip split in two. Per stance (the sole's lowest corner under 3 mm
after a lift), the approach is how far the sole's centre moved before the first floor contact
force (CONTACT_LOAD of the weight), and in contact the largest slide from where it first touched.
One markdown row per log: plain, approach and in-contact maxima, left / right, mm.

`descent`: why a touchdown comes when it does. For each touchdown (as `touchdowns` finds them), the
time at which the swing sole's lowest corner first comes within DESCENT_M of the stance sole's
plane, by the legs' joint angles alone (the robot's forward kinematics in MODEL, the base turned so
the stance sole is level): with every leg joint at its goal as sent (the plan and the look-ahead),
with the swing leg's joints as measured and the stance leg's at their goals (the swing leg's
tracking), with the stance leg's as measured and the swing leg's at their goals (the stance leg's
give under the body), and with both as measured. One markdown row per log: the median of each from
the nearest beat of the song, then that of the touchdown by force, ms (negative: before the beat).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from sim.performance import read_beats  # noqa: E402

LIFT_M = 0.010
DOWN_M = 0.003
TOUCH_LOAD = 0.05
CONTACT_LOAD = 0.02
DESCENT_M = 0.0005
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ank_pitch", "ank_roll")


def touchdowns(path: str) -> str:
    d = json.loads(Path(path).read_text())
    perf = d["summary"]["performance"]
    ref = np.array(sorted(read_beats(perf["beats_file"])))
    t = np.array(d["samples"]["t"]) - perf["music_start_sim_s"]
    b = d["samples"]["balance"]
    downs = []
    for foot in ("left", "right"):
        h, load = b["foot_height_m"][foot], b["foot_load"][foot]
        up = False
        for k in range(len(t)):
            if h[k] >= LIFT_M:
                up = True
            elif up and load[k] >= TOUCH_LOAD:
                downs.append(t[k])
                up = False
    downs = np.array(sorted(x for x in downs if ref[0] <= x <= ref[-1]))
    i = np.clip(np.searchsorted(ref, downs) - 1, 0, len(ref) - 2)
    phase = (downs - ref[i]) / (ref[i + 1] - ref[i])
    on = (phase < 0.25) | (phase >= 0.75)
    offset = np.where(phase >= 0.5, phase - 1.0, phase) * (ref[i + 1] - ref[i]) * 1000
    median = f"{np.median(offset[on]):+.0f}" if on.any() else "—"
    return f"| {Path(path).stem} | {len(downs)} | {int(on.sum())} | {int((~on).sum())} | {median} |"


def stances(h) -> list[tuple[int, int]]:
    """(first sample, lift sample) of each stance of a foot whose lowest-corner heights are `h`."""
    out, up, start = [], False, 0
    for k, x in enumerate(h):
        if up:
            if x < DOWN_M:
                up, start = False, k
        elif x >= LIFT_M:
            up = True
            out.append((start, k))
    return out


def slip(path: str) -> str:
    b = json.loads(Path(path).read_text())["samples"]["balance"]
    cells = []
    for foot in ("left", "right"):
        h = np.array(b["foot_height_m"][foot])
        xy = np.array(b["foot_xy_m"][foot])
        load = np.array(b["foot_load"][foot])
        plain = approach = contact = 0.0
        for a, z in stances(h):
            idx = np.arange(a, z)
            idx = idx[h[idx] < DOWN_M]
            if len(idx) < 3:
                continue
            dist = np.hypot(*(xy[idx] - xy[idx[0]]).T)
            plain = max(plain, float(dist.max()))
            touch = np.flatnonzero(load[idx] > CONTACT_LOAD)
            if len(touch) == 0:
                continue
            k = touch[0]
            approach = max(approach, float(dist[: k + 1].max()))
            contact = max(contact, float(np.hypot(*(xy[idx[k:]] - xy[idx[k]]).T).max()))
        cells.append((plain * 1000, approach * 1000, contact * 1000))
    (lp, la, lc), (rp, ra, rc) = cells
    return f"| {Path(path).stem} | {lp:.1f} / {rp:.1f} | {la:.1f} / {ra:.1f} | {lc:.1f} / {rc:.1f} |"


class Legs:
    """The OP3-class model's soles by forward kinematics of its joint angles alone."""

    def __init__(self, xml: str):
        import mujoco

        from sim.balance_metrics import FEET, _boxes

        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_path(xml)
        self.data = mujoco.MjData(self.model)
        self.boxes = {n: _boxes(self.model, b) for n, b in FEET}
        self.body = {n: self.model.body(b).id for n, b in FEET}

    def _pose(self, names, q, quat) -> None:
        d = self.data
        d.qpos[:] = 0.0
        d.qpos[3:7] = quat
        for n, v in zip(names, q):
            d.qpos[self.model.joint(n).qposadr[0]] = v
        self.mj.mj_kinematics(self.model, d)

    def _low(self, foot: str) -> float:
        from sim.balance_metrics import _CORNERS

        d, m = self.data, self.model
        return min(float((d.geom_xpos[g] + (_CORNERS * m.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T)[:, 2].min())
                   for g in self.boxes[foot])

    def clearance(self, names, q, swing: str, stance: str) -> float:
        """The swing sole's lowest corner over the stance sole's, the stance sole level."""
        self._pose(names, q, [1.0, 0.0, 0.0, 0.0])
        quat = np.zeros(4)
        self.mj.mju_mat2Quat(quat, self.data.xmat[self.body[stance]].reshape(3, 3).T.flatten())
        self._pose(names, q, quat)
        return self._low(swing) - self._low(stance)


def descent(legs: Legs, path: str) -> str:
    d = json.loads(Path(path).read_text())
    perf = d["summary"]["performance"]
    ref = np.array(sorted(read_beats(perf["beats_file"])))
    names, s = d["joints"], d["samples"]
    t = np.array(s["t"])
    meas = np.array([s["q_rad"][n] for n in names]).T
    frames = [f for f in d["frames"] if f["kind"] == "sync_write" and len(f["goals"]) == len(names)]
    tf = np.array([f["t"] for f in frames])
    goals = np.array([[(f["goals"][n] - 2048) * 2 * np.pi / 4096 for n in names] for f in frames])
    goal = goals[np.clip(np.searchsorted(tf, t), 0, len(tf) - 1)]  # the goal in force at each sample
    leg = {f: [i for i, n in enumerate(names) if n[0] == f[0] and n[2:] in LEG_JOINTS] for f in ("left", "right")}
    b = s["balance"]
    cols = [[] for _ in range(5)]
    for swing, stance in (("left", "right"), ("right", "left")):
        h, load = b["foot_height_m"][swing], b["foot_load"][swing]
        swing_meas, stance_meas = goal.copy(), goal.copy()
        swing_meas[:, leg[swing]] = meas[:, leg[swing]]
        stance_meas[:, leg[stance]] = meas[:, leg[stance]]
        curves = [np.array([legs.clearance(names, x, swing, stance) for x in q])
                  for q in (goal, swing_meas, stance_meas, meas)]
        up, top = False, 0
        for k in range(len(t)):
            if h[k] >= LIFT_M:
                if not up:
                    top = k
                up = True
                if h[k] > h[top]:
                    top = k
            elif up and load[k] >= TOUCH_LOAD:
                up = False
                for c, curve in zip(cols, curves):
                    below = np.flatnonzero(curve[top:k + 30] < DESCENT_M)
                    c.append(t[top + below[0]] if len(below) else np.nan)
                cols[4].append(t[k])
    music = perf["music_start_sim_s"]
    times = np.array(cols).T - music
    times = times[(times[:, 4] >= ref[0]) & (times[:, 4] <= ref[-1])]
    beat = ref[np.argmin(np.abs(times[:, 4:5] - ref[None, :]), axis=1)]
    med = [np.nanmedian(times[:, j] - beat) * 1000 for j in range(5)]
    return f"| {Path(path).stem} | {len(times)} | " + " | ".join(f"{x:+.0f}" for x in med) + " |"


def main() -> int:
    if len(sys.argv) < 3 or sys.argv[1] not in ("touchdowns", "slip", "descent"):
        print("\n".join(__doc__.strip().splitlines()[2:5]), file=sys.stderr)
        return 2
    if sys.argv[1] == "descent":
        legs, paths = Legs(sys.argv[2]), sys.argv[3:]
        row = lambda p: descent(legs, p)  # noqa: E731
    else:
        row, paths = (touchdowns if sys.argv[1] == "touchdowns" else slip), sys.argv[2:]
    for path in paths:
        print(row(path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
