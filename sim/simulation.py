"""The simulation: a body, its servos on a bus, a clock mode, and the record of what happened.

`Simulation` is the bus's `Plant`. Goals the host writes become actuator targets; a goal frame (a
sync or bulk write of goal positions, or plain goal writes gathered until the next read) is logged
and, in `lockstep`, advances physics by exactly one tick before anything else is answered. In
`wall` mode physics follows the time the caller passes to `advance_to` (the server passes the
wall clock); this module never reads a clock itself, so it is testable without one.

How the servos are fitted: `wired` names the joints whose servos are on the bus (the others never
answer), `horn_ticks` the ticks each servo's position registers read beyond its joint's angle (a horn
mounted off by that much), and `jig` the angle a joint is held at while its torque is off, as hands
or a stand hold a robot being calibrated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .balance_metrics import BalanceMetrics
from .body import Body, keyframe_pose
from .bus import Servo
from .dynamixel import DynamixelBus
from .faults import Faults
from .feetech import FeetechBus
from .perturb import Delay, Perturbation
from .robots import RobotFile, RobotSpec
from .servo import TICKS_PER_RAD, rad_to_ticks, ticks_to_rad

FALL_TILT_DEG = 45.0
FALL_HEIGHT_FRACTION = 0.5  # of the standing base height
MAX_LISTED = 20  # examples kept per kind of event in the summary


def percentile(values, q):
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else None


@dataclass
class Frame:
    t: float
    kind: str
    goals: dict[str, int]


class Simulation:
    def __init__(
        self,
        spec: RobotSpec,
        clock: str = "lockstep",
        tick_hz: float = 100.0,
        robot_file: RobotFile | None = None,
        faults: Faults | None = None,
        sample_hz: float | None = None,
        model: Path | None = None,
        perturbation: Perturbation | None = None,
        wired: set[str] | None = None,
        horn_ticks: dict[str, int] | None = None,
        jig: dict[str, float] | None = None,
    ):
        if clock not in ("lockstep", "wall"):
            raise ValueError(f"clock {clock!r}: expected lockstep or wall")
        if not tick_hz > 0:
            raise ValueError(f"tick rate {tick_hz}: expected a positive number of ticks per second")
        self.version = 0  # physics state counter: bumped on every step
        self._live = (-1, None, None, None)  # (version, q, qd, actuator force) of all joints
        self.spec = spec
        self.clock = clock
        self.tick_s = 1.0 / tick_hz
        self.tick_hz = tick_hz
        self.robot_file = robot_file
        self.faults = faults or Faults()
        self.names = [n for n, _ in spec.joints]
        self.horn = dict(horn_ticks or {})
        self.jig = dict(jig or {})
        for what, names in (("wired joint", wired or ()), ("horn offset of joint", self.horn), ("jig pose of joint", self.jig)):
            for n in names:
                if n not in self.names:
                    raise ValueError(f"{what} {n!r}: the {spec.name} has no such joint (joints: {', '.join(self.names)})")
        self.model_path = Path(model) if model is not None else spec.xml
        stand = keyframe_pose(spec.xml, self.names) if model is not None else None
        self.body = Body(self.model_path, self.names, stand=stand)
        self.perturbation = perturbation or Perturbation()
        self.perturbation.apply(self.body)
        self.delay = Delay(self.perturbation.latency_ticks)
        self.balance = BalanceMetrics(self.body.model, self.body.data) if spec.floating else None
        self.servos = [Servo(i, n, spec.servo) for n, i in spec.joints]
        for s in self.servos:
            self.body.set_torque(s.joint, False)  # servos power up limp; physics waits for the host
        self._hold()
        self.body.forward()
        for s in self.servos:
            self.refresh(s)
        self.wired = [s for s in self.servos if wired is None or s.joint in wired]
        bus_cls = DynamixelBus if spec.protocol == "dynamixel" else FeetechBus
        self.bus = bus_cls(self.wired, self)
        self.started = False
        self.pending: dict[int, int] = {}
        self.frames: list[Frame] = []
        self.errors: list[dict] = []
        self.error_counts: dict[str, int] = {}
        self.out_of_limits: list[dict] = []
        self.out_of_limits_count: dict[str, int] = {}
        self.goal = np.full(len(self.names), np.nan)  # radians; nan = no goal since torque on
        self.sample_s = 1.0 / sample_hz if sample_hz else self.tick_s
        self.next_sample = self.tick_s if not sample_hz else self.sample_s
        self.samples_t: list[float] = []
        self.samples_q: list[np.ndarray] = []
        self.samples_base: list[np.ndarray] = []
        self.samples_tilt: list[float] = []
        self.track_err: list[np.ndarray] = []
        self.fell_at: float | None = None
        self.fall_reason: str | None = None
        self.fall_height = FALL_HEIGHT_FRACTION * self.body.stand_height
        self.frame_wall: list[float] = []  # wall time of each frame, when the caller gives it
        self.wall_now: float | None = None

    # -- the plant interface -----------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.body.time

    def refresh(self, s: Servo) -> None:
        if s.stamp == self.version:  # nothing moved since this servo's table was last filled
            return
        s.stamp = self.version
        if self._live[0] != self.version:
            self._live = (self.version, self.body.q(), self.body.qd(), self.body.data.actuator_force[self.body.act].copy())
        k = self.body.index[s.joint]
        q, v, f = float(self._live[1][k]), float(self._live[2][k]), float(self._live[3][k])
        j = s.joint
        t = s.table
        ticks = rad_to_ticks(q) + self.horn.get(j, 0)
        if s.model.name == "xm430-w350":
            t.set("present_position", ticks)
            t.set("present_velocity", round(v / (0.229 * 2 * math.pi / 60)))
            t.set("present_current", round(f / 4.1 * 2300 / 2.69))  # 4.1 N m at 2.3 A stall, 2.69 mA units
            t.set("present_pwm", round(max(-1.0, min(1.0, f / 4.1)) * 885))
            t.set("moving", int(abs(v) > 10 * 0.229 * 2 * math.pi / 60))
            t.set("realtime_tick", int(self.time * 1000) % 32768)
        else:  # STS3215: position wraps to one turn; speed and load are sign-magnitude
            t.set("present_position", ticks % 4096)
            sp = min(32767, round(abs(v) * TICKS_PER_RAD))
            t.set_raw_word("present_speed", sp | (0x8000 if v < 0 else 0))
            load = min(1000, round(abs(f) / self.body.force_limit(j) * 1000))
            t.set_raw_word("present_load", load | (0x400 if f < 0 else 0))
            t.set("present_current", round(abs(f) / 1.9 * 2.7 / 0.0065))  # 2.7 A stall, 6.5 mA units
            t.set("moving", int(abs(v) > 0.05))

    def on_torque(self, s: Servo, on: bool) -> None:
        self.version += 1
        self.body.set_torque(s.joint, on)
        if not on and s.joint in self.jig:
            self.body.hold(s.joint, self.jig[s.joint])
        k = self.body.index[s.joint]
        if on:
            self.body.set_goal(s.joint, self.body.position(s.joint))
        self.goal[k] = np.nan
        if on:
            self._start()

    def on_goal(self, s: Servo, ticks: int) -> None:
        if s.id in self.pending:  # a second goal for the same servo: the first frame is complete
            self._commit("write")
        self.pending[s.id] = ticks

    def on_frame(self, kind: str, goals: dict[int, int]) -> None:
        self._commit(kind)

    def before_read(self) -> None:
        if self.pending:
            self._commit("write")

    def is_silent(self, servo_id: int) -> bool:
        return bool(self.faults.silences) and self.faults.is_silent(servo_id, self.time)

    def protocol_error(self, kind: str, detail: str) -> None:
        self.error_counts[kind] = self.error_counts.get(kind, 0) + 1
        if len(self.errors) < MAX_LISTED * 5:
            self.errors.append({"t": round(self.time, 4), "kind": kind, "detail": detail})

    # -- frames, physics, samples ------------------------------------------------------------
    def _start(self) -> None:
        self.started = True

    def _commit(self, kind: str) -> None:
        by_id = self.bus.servos
        goals = {}
        for i, ticks in self.pending.items():
            s = by_id.get(i)
            if s is None:
                continue
            ticks -= self.horn.get(s.joint, 0)  # the joint's angle, in ticks
            goals[s.joint] = ticks
            self._check_limit(s.joint, ticks_to_rad(ticks))
        for joint, ticks in (self.delay.push(goals) or {}).items():  # extra latency: an older frame
            rad = ticks_to_rad(ticks)
            self.body.set_goal(joint, rad)
            k = self.body.index[joint]
            if self.body.torque[k]:
                self.goal[k] = rad
        self.pending.clear()
        self.frames.append(Frame(round(self.time, 6), kind, goals))
        if self.wall_now is not None:
            self.frame_wall.append(self.wall_now)
        self._start()
        if self.clock == "lockstep":
            self.step_for(self.tick_s)

    def _check_limit(self, joint: str, rad: float) -> None:
        if self.robot_file is None or joint not in self.robot_file.limits:
            return
        lo, hi = self.robot_file.limits[joint]
        slack = 0.5 / TICKS_PER_RAD  # half a tick of rounding
        if rad < lo - slack or rad > hi + slack:
            self.out_of_limits_count[joint] = self.out_of_limits_count.get(joint, 0) + 1
            if len(self.out_of_limits) < MAX_LISTED:
                self.out_of_limits.append({"t": round(self.time, 4), "joint": joint, "goal_rad": round(rad, 5), "min_rad": lo, "max_rad": hi})

    def step_for(self, seconds: float) -> None:
        """Advance physics by `seconds` (rounded to whole physics steps), sampling on the way."""
        self.advance_to(self.time + seconds)

    def advance_to(self, t: float) -> None:
        if not self.started:
            return
        dt = self.body.timestep
        while self.time + dt * 0.5 < t:
            self.body.step()
            if self.jig:
                self._hold()
            self.version += 1
            if self.time + dt * 0.5 >= self.next_sample:
                self._sample()
                self.next_sample += self.sample_s

    def _hold(self) -> None:
        """The jig holds its joints where their torque is off."""
        for joint, rad in self.jig.items():
            if not self.body.torque[self.body.index[joint]]:
                self.body.hold(joint, rad)

    def power_cycle(self) -> None:
        """Every servo on the bus off and on: the EEPROM as saved, torque off."""
        self.bus.power_cycle()
        for s in self.bus.servos.values():
            self.on_torque(s, False)

    def _hardware_faults(self) -> None:
        for h in self.faults.due_hw_errors(self.time):
            s = self.bus.servos.get(h.servo_id)
            if s is None:
                continue
            reg = "hardware_error_status" if s.model.name == "xm430-w350" else "status"
            s.table.set(reg, s.table.get(reg) | h.bits)
            s.table.set(s.model.torque_enable, 0)  # shutdown: the servo lets go
            self.on_torque(s, False)

    def _sample(self) -> None:
        if self.faults.hw_errors:
            self._hardware_faults()
        t = self.time
        q = self.body.q()
        self.samples_t.append(t)
        self.samples_q.append(q)
        self.samples_base.append(self.body.data.qpos[:7].copy() if self.body.floating else np.zeros(7))
        tilt = self.body.tilt_deg()
        self.samples_tilt.append(tilt)
        self.track_err.append(q - self.goal)
        if self.balance is not None:
            self.balance.sample(t)
        if self.spec.floating and self.fell_at is None:
            z = self.body.base_height()
            if z < self.fall_height:
                self.fell_at, self.fall_reason = t, f"base height {z:.3f} m under {self.fall_height:.3f} m"
            elif tilt > FALL_TILT_DEG:
                self.fell_at, self.fall_reason = t, f"tilt {tilt:.1f} degrees over {FALL_TILT_DEG:.0f}"

    # -- the record ---------------------------------------------------------------------------
    def summary(self) -> dict:
        err = np.abs(np.array(self.track_err)) if self.track_err else np.zeros((0, len(self.names)))
        tracking = {}
        all_err = []
        for k, n in enumerate(self.names):
            col = err[:, k] if len(err) else np.zeros(0)
            col = col[~np.isnan(col)]
            all_err.append(col)
            tracking[n] = {
                "samples": int(len(col)),
                "p50_rad": percentile(col, 50),
                "p95_rad": percentile(col, 95),
                "max_rad": float(col.max()) if len(col) else None,
            }
        flat = np.concatenate(all_err) if all_err else np.zeros(0)
        kinds: dict[str, int] = {}
        for f in self.frames:
            kinds[f.kind] = kinds.get(f.kind, 0) + 1
        base_z = [b[2] for b in self.samples_base] if self.spec.floating else []
        out = {
            "robot": self.spec.name,
            "model": str(self.model_path),
            "protocol": self.spec.protocol,
            "clock": self.clock,
            "tick_hz": self.tick_hz,
            "sim_seconds": round(self.time, 6),
            "frames_received": len(self.frames),
            "frame_kinds": kinds,
            "frames_with_all_servos": sum(1 for f in self.frames if len(f.goals) == len(self.names)),
            "protocol_errors": sum(self.error_counts.values()),
            "protocol_errors_by_kind": dict(self.error_counts),
            "tracking": {
                "what": "|joint position - goal| sampled every tick after the goal was applied, torque on; radians",
                "p50_rad": percentile(flat, 50),
                "p95_rad": percentile(flat, 95),
                "worst_joint_p95": max(
                    ((n, v["p95_rad"]) for n, v in tracking.items() if v["p95_rad"] is not None), key=lambda x: x[1], default=(None, None)
                ),
                "per_joint": tracking,
            },
            "fell": self.fell_at is not None,
            "fell_at": self.fell_at,
            "fall_reason": self.fall_reason,
            "fall_rule": f"base height under {self.fall_height:.3f} m or tilt over {FALL_TILT_DEG:.0f} degrees" if self.spec.floating else None,
            "min_base_height": float(min(base_z)) if base_z else None,
            "max_tilt_deg": float(max(self.samples_tilt)) if self.samples_tilt and self.spec.floating else None,
            "limits": {
                "robot_file": str(self.robot_file.path) if self.robot_file else None,
                "checked": self.robot_file is not None and bool(self.robot_file.limits),
                "joints_with_limits": sorted(self.robot_file.limits) if self.robot_file else [],
                "notes": self.robot_file.notes if self.robot_file else [],
                "goals_outside": sum(self.out_of_limits_count.values()),
                "goals_outside_by_joint": dict(self.out_of_limits_count),
            },
            "faults": self.faults.describe() if self.faults.any else None,
            "perturbation": self.perturbation.describe() if self.perturbation.any else None,
            "balance": self.balance.summary(self.fell_at) if self.balance is not None else None,
        }
        if len(self.frame_wall) >= 2:
            iv = np.diff(np.array(self.frame_wall))
            out["timing"] = {
                "what": "wall seconds between goal frames as they arrived",
                "frames": len(self.frame_wall),
                "wall_seconds": float(self.frame_wall[-1] - self.frame_wall[0]),
                "interval_mean_s": float(iv.mean()),
                "interval_p50_s": float(np.percentile(iv, 50)),
                "interval_p95_s": float(np.percentile(iv, 95)),
                "interval_max_s": float(iv.max()),
                "jitter_std_s": float(iv.std()),
            }
        return out

    def log(self) -> dict:
        """The whole record: summary, every frame, the sampled joints and base."""
        q = np.array(self.samples_q) if self.samples_q else np.zeros((0, len(self.names)))
        return {
            "format": "danced-sim-log/1",
            "summary": self.summary(),
            "joints": self.names,
            "ids": {n: i for n, i in self.spec.joints},
            "frames": [{"t": f.t, "kind": f.kind, "goals": f.goals} for f in self.frames],
            "protocol_errors": self.errors,
            "goals_outside_limits": self.out_of_limits,
            "samples": {
                "t": [round(t, 5) for t in self.samples_t],
                "q_rad": {n: np.round(q[:, k], 5).tolist() for k, n in enumerate(self.names)},
                "base_pos": [np.round(b[:3], 5).tolist() for b in self.samples_base] if self.spec.floating else None,
                "base_quat": [np.round(b[3:7], 5).tolist() for b in self.samples_base] if self.spec.floating else None,
                "tilt_deg": [round(x, 3) for x in self.samples_tilt] if self.spec.floating else None,
                "balance": self.balance.series() if self.balance is not None else None,
            },
        }
