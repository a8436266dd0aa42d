"""How a standing robot moves over its feet: centre-of-mass sway, foot lifts and stance-foot slip.

Sampled every tick from the physics state (no I/O). A foot is the collision boxes of its ankle-roll
link (`l_ank_roll_link`, `r_ank_roll_link`, on the project's humanoid and on the reference OP3 alike);
its height is the lowest corner of those boxes above the floor.

- sway: the whole-body centre of mass minus the midpoint of the two feet, along the line from the
  right foot to the left (sideways) and across it (forward); rms about its mean and range.
- lifts: a foot counts as lifted when its lowest corner rises to LIFT_M and as down again under
  DOWN_M (hysteresis); each lift's start time and peak height.
- slip: while a foot is down, how far its centre slides on the floor from where it came down;
  the largest such distance of each foot, millimetres.
- loaded slip: the same, counted only while the foot bears at least LOAD_SHARE of the body's
  weight (the normal force of its floor contacts); the distance is measured from where it was when
  it last began to bear it. A foot that is being unloaded (the weight gone to the other, the sole
  tipping onto an edge before it lifts) still counts as down under the plain slip: the loaded slip
  is the slide of a foot that stands, the plain one of a foot that touches. Both are reported.
- lifts per window of beats (`lift_windows`, from the summary and the song's beats): of every run of
  WINDOW_BEATS consecutive beats (one window starting on each beat after SETTLE_S of song time, up
  to WINDOW_TAIL_S before the end of the run, or to a fall), how many saw a foot's lift begin; per
  foot. The run's last seconds are the music's end: the daemon's ramp out after it, and the legs
  coming back onto both feet before it.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

FEET = (("left", "l_ank_roll_link"), ("right", "r_ank_roll_link"))
LIFT_M = 0.01
DOWN_M = 0.003
SETTLE_S = 1.0  # samples before this are left out of the sway (the robot settling into its stance)
MAX_LISTED = 2000
WINDOW_BEATS = 8
WINDOW_TAIL_S = 3.0  # windows ending this close to the run's end are left out (the music's end)
LOAD_SHARE = 0.2  # a foot bears weight while its contacts push up with at least this share of the body's


def _boxes(model, body_name: str):
    try:
        b = model.body(body_name).id
    except KeyError:
        return []
    return [g for g in range(model.ngeom)
            if model.geom_bodyid[g] == b and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
            and (model.geom_contype[g] or model.geom_conaffinity[g])]


_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)


def _slide(anchor: dict, worst: dict, worst_at: dict, name: str, centre, t: float, on: bool) -> None:
    """How far foot `name` slid since `on` last became true (from `anchor[name]`): the worst in
    `worst[name]`, at time `worst_at[name]`."""
    if not on:
        anchor[name] = None
    elif anchor[name] is None:
        anchor[name] = centre.copy()
    else:
        s = float(np.hypot(*(centre - anchor[name])))
        if s > worst[name]:
            worst[name], worst_at[name] = s, t

class BalanceMetrics:
    """Collects the samples; `summary()` is the log's `balance` section."""

    def __init__(self, model, data):
        self.model, self.data = model, data
        self.feet = [(n, _boxes(model, b)) for n, b in FEET]
        self.ok = all(g for _, g in self.feet) and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
        self.root = int(model.jnt_bodyid[0]) if self.ok else 0
        self.t: list[float] = []
        self.side: list[float] = []
        self.fwd: list[float] = []
        self.height = {n: [] for n, _ in FEET}
        self.xy = {n: [] for n, _ in FEET}  # foot centre on the floor, metres
        self.yaw = {n: [] for n, _ in FEET}  # foot heading, radians
        self.up = {n: False for n, _ in FEET}
        self.lifts = {n: [] for n, _ in FEET}  # [start_t, peak_m]
        self.down_at = {n: None for n, _ in FEET}  # foot centre where it came down
        self.slip = {n: 0.0 for n, _ in FEET}
        self.slip_at = {n: None for n, _ in FEET}
        self.load = {n: [] for n, _ in FEET}  # share of the body's weight on the foot
        self.loaded_at = {n: None for n, _ in FEET}  # foot centre where it last began to bear weight
        self.loaded_slip = {n: 0.0 for n, _ in FEET}
        self.loaded_slip_at = {n: None for n, _ in FEET}
        self.weight = float(model.body_subtreemass[self.root] * -model.opt.gravity[2]) if self.ok else 0.0
        self._geom_foot = {g: n for n, gs in self.feet for g in gs}
        self._force = np.zeros(6)

    def _loads(self) -> dict:
        """The normal force of each foot's floor contacts, as a share of the body's weight."""
        m, d = self.model, self.data
        out = {n: 0.0 for n, _ in FEET}
        for i in range(d.ncon):
            c = d.contact[i]
            name = self._geom_foot.get(int(c.geom1)) or self._geom_foot.get(int(c.geom2))
            if name is None:
                continue
            mujoco.mj_contactForce(m, d, i, self._force)
            out[name] += abs(float(self._force[0]))
        w = max(self.weight, 1e-9)
        return {n: f / w for n, f in out.items()}

    def _foot(self, geoms):
        d = self.data
        low, centre = math.inf, np.zeros(2)
        for g in geoms:
            half = self.model.geom_size[g]
            pts = d.geom_xpos[g] + (_CORNERS * half) @ d.geom_xmat[g].reshape(3, 3).T
            low = min(low, float(pts[:, 2].min()))
            centre += d.geom_xpos[g][:2]
        return low, centre / len(geoms)

    def sample(self, t: float) -> None:
        if not self.ok:
            return
        feet = {n: self._foot(g) for n, g in self.feet}
        (_, cl), (_, cr) = feet["left"], feet["right"]
        lat = cl - cr
        n = float(np.hypot(*lat))
        if n < 1e-6:
            return
        lat /= n
        fwd = np.array([lat[1], -lat[0]])
        com = self.data.subtree_com[self.root][:2]
        rel = com - 0.5 * (cl + cr)
        self.t.append(t)
        self.side.append(float(rel @ lat))
        self.fwd.append(float(rel @ fwd))
        loads = self._loads()
        for (name, geoms), (low, centre) in zip(self.feet, feet.values()):
            self.height[name].append(low)
            self.load[name].append(loads[name])
            self.xy[name].append((float(centre[0]), float(centre[1])))
            m = self.data.geom_xmat[geoms[0]]
            self.yaw[name].append(math.atan2(float(m[3]), float(m[0])))
            if self.up[name]:
                self.lifts[name][-1][1] = max(self.lifts[name][-1][1], low)
                if low < DOWN_M:
                    self.up[name] = False
            elif low >= LIFT_M:
                self.up[name] = True
                self.lifts[name].append([t, low])
            down = low < DOWN_M and not self.up[name]
            _slide(self.down_at, self.slip, self.slip_at, name, centre, t, down)
            loaded = down and loads[name] >= LOAD_SHARE
            _slide(self.loaded_at, self.loaded_slip, self.loaded_slip_at, name, centre, t, loaded)

    def summary(self, until: float | None = None) -> dict | None:
        """The balance section; samples after `until` (a fall) are left out of the sway."""
        if not self.ok or not self.t:
            return None
        t = np.array(self.t)
        keep = t >= min(SETTLE_S, float(t[-1]) / 2)
        if until is not None:
            keep &= t <= until
        side, fwd = np.array(self.side)[keep], np.array(self.fwd)[keep]

        def stats(x):
            if not len(x):
                return {"rms_mm": None, "range_mm": None}
            return {"rms_mm": round(float(np.sqrt(np.mean((x - x.mean()) ** 2))) * 1000, 3),
                    "range_mm": round(float(x.max() - x.min()) * 1000, 3)}

        feet = {}
        end = float(t[-1])
        for name, _ in FEET:
            starts = [s for s, _ in self.lifts[name]]
            gaps = np.diff([float(t[0]), *starts, end]) if len(t) else []
            feet[name] = {
                "lifts": len(starts),
                "lift_times_s": [round(s, 3) for s in starts[:MAX_LISTED]],
                "max_lift_m": round(max((p for _, p in self.lifts[name]), default=max(self.height[name])), 4),
                "longest_without_lift_s": round(float(max(gaps)), 3) if len(gaps) else None,
                "max_slip_mm": round(self.slip[name] * 1000, 2),
                "max_slip_at_s": None if self.slip_at[name] is None else round(self.slip_at[name], 3),
                "max_loaded_slip_mm": round(self.loaded_slip[name] * 1000, 2),
                "max_loaded_slip_at_s": (None if self.loaded_slip_at[name] is None
                                         else round(self.loaded_slip_at[name], 3)),
            }
        return {
            "what": (f"centre of mass minus the feet's midpoint, sideways (right foot to left) and forward, after "
                     f"the first {SETTLE_S:g} s; a foot is lifted from {LIFT_M * 100:g} cm until under "
                     f"{DOWN_M * 1000:g} mm; slip: a down foot's slide from where it came down; loaded slip: the same "
                     f"while the foot bears at least {LOAD_SHARE:g} of the body's weight, from where it began to"),
            "com_sway_side": stats(side),
            "com_sway_forward": stats(fwd),
            "feet": feet,
            "lift_threshold_m": LIFT_M,
            "max_stance_slip_mm": max(f["max_slip_mm"] for f in feet.values()),
            "max_loaded_slip_mm": max(f["max_loaded_slip_mm"] for f in feet.values()),
            "load_share": LOAD_SHARE,
            "travel_mm": self._travel(),
        }

    def _travel(self) -> dict:
        """How far the feet's midpoint ended from where it started, and the farthest it got, mm."""
        a = np.array(self.xy["left"]) + np.array(self.xy["right"])
        mid = 0.5 * a
        d = np.hypot(*(mid - mid[0]).T)
        return {"end": round(float(d[-1]) * 1000, 1), "max": round(float(d.max()) * 1000, 1)}

    def series(self) -> dict | None:
        if not self.ok or not self.t:
            return None
        return {"com_side_m": [round(x, 5) for x in self.side],
                "foot_height_m": {n: [round(x, 4) for x in v] for n, v in self.height.items()},
                "foot_xy_m": {n: [[round(x, 4), round(y, 4)] for x, y in v] for n, v in self.xy.items()},
                "foot_yaw_rad": {n: [round(x, 4) for x in v] for n, v in self.yaw.items()},
                "foot_load": {n: [round(x, 3) for x in v] for n, v in self.load.items()}}


def lift_windows(summary: dict, beats: list[float] | None = None, music_start_sim_s: float | None = None,
                 per: int = WINDOW_BEATS) -> dict | None:
    """Per foot, of the windows of `per` consecutive beats, those without a lift's start.

    `beats` are song times; `music_start_sim_s` is the sim time of song time 0. Both default to what
    `sim dance` stored in the summary (`performance.beats_file`, `performance.music_start_sim_s`).
    Windows start on each beat at or after SETTLE_S of song time and end on the beat `per` later, by
    WINDOW_TAIL_S before the end of the run, or by the fall. None without a balance record, beats or
    the music's start."""
    b = summary.get("balance")
    perf = summary.get("performance") or {}
    if music_start_sim_s is None:
        music_start_sim_s = perf.get("music_start_sim_s")
    if beats is None and perf.get("beats_file"):
        from .performance import read_beats

        try:
            beats = read_beats(perf["beats_file"])
        except (OSError, ValueError):
            beats = None
    if not b or not beats or music_start_sim_s is None:
        return None
    if summary.get("fell"):
        end = float(summary["fell_at"])
    else:
        end = float(summary["sim_seconds"]) - WINDOW_TAIL_S if summary.get("sim_seconds") is not None else math.inf
    end_song = end - float(music_start_sim_s)
    bt = sorted(x for x in beats if x >= SETTLE_S)
    windows = [(bt[i], bt[i + per]) for i in range(len(bt) - per) if bt[i + per] <= end_song]
    out = {"beats_per_window": per, "windows": len(windows)}
    for name, f in b["feet"].items():
        lifts = np.array(f["lift_times_s"], dtype=float) - float(music_start_sim_s)
        empty = [a for a, z in windows if not np.any((lifts >= a) & (lifts < z))]
        out[name] = {"without_lift": len(empty), "first_without_lift_s": round(empty[0], 3) if empty else None}
    return out


def add_check_flags(p) -> None:
    p.add_argument("--min-sway-rms-mm", type=float, help="fewest millimetres rms of sideways centre-of-mass sway")
    p.add_argument("--min-sway-range-mm", type=float, help="smallest range of sideways centre-of-mass sway, mm")
    p.add_argument("--max-slip-mm", type=float, help="most a down foot may slide, mm")
    p.add_argument("--max-loaded-slip-mm", type=float, help="most a foot bearing weight may slide, mm")
    p.add_argument("--max-seconds-without-lift", type=float, help="longest either foot may stay down, seconds")
    p.add_argument("--max-windows-without-lift", type=int,
                   help=f"most windows of {WINDOW_BEATS} beats in which a foot may not lift (needs the song's beats)")


def check(s: dict, a) -> list[str]:
    """The balance bounds of `sim check` that `s` (a log's summary) breaks."""
    loaded = getattr(a, "max_loaded_slip_mm", None)
    windows = getattr(a, "max_windows_without_lift", None)
    want = [a.min_sway_rms_mm, a.min_sway_range_mm, a.max_slip_mm, a.max_seconds_without_lift, loaded, windows]
    if all(w is None for w in want):
        return []
    b = s.get("balance")
    if not b:
        return ["no balance statistics in the log (not a free-standing humanoid)"]
    bad = []
    side = b["com_sway_side"]
    if a.min_sway_rms_mm is not None and (side["rms_mm"] or 0) < a.min_sway_rms_mm:
        bad.append(f"sideways sway {side['rms_mm']} mm rms under {a.min_sway_rms_mm}")
    if a.min_sway_range_mm is not None and (side["range_mm"] or 0) < a.min_sway_range_mm:
        bad.append(f"sideways sway range {side['range_mm']} mm under {a.min_sway_range_mm}")
    for n, f in b["feet"].items():
        if a.max_slip_mm is not None and f["max_slip_mm"] > a.max_slip_mm:
            bad.append(f"{n} foot slid {f['max_slip_mm']} mm while down (at {f['max_slip_at_s']} s), over {a.max_slip_mm}")
        if loaded is not None and f.get("max_loaded_slip_mm", 0) > loaded:
            bad.append(f"{n} foot slid {f['max_loaded_slip_mm']} mm while bearing weight "
                       f"(at {f['max_loaded_slip_at_s']} s), over {loaded}")
        if a.max_seconds_without_lift is not None and (f["longest_without_lift_s"] or 0) > a.max_seconds_without_lift:
            bad.append(f"{n} foot stayed down {f['longest_without_lift_s']} s, over {a.max_seconds_without_lift}")
    if windows is not None:
        w = lift_windows(s)
        if w is None:
            bad.append(f"no {WINDOW_BEATS}-beat windows: the log has no song beats (run it with `sim dance --beats`)")
        else:
            for n in b["feet"]:
                if w[n]["without_lift"] > windows:
                    bad.append(f"{n} foot did not lift in {w[n]['without_lift']} of {w['windows']} windows of "
                               f"{WINDOW_BEATS} beats (the first from {w[n]['first_without_lift_s']} s of the song), "
                               f"over {windows}")
    return bad


def describe(s: dict) -> str | None:
    b = s.get("balance")
    if not b:
        return None
    side, f = b["com_sway_side"], b["feet"]
    w = lift_windows(s)
    per = "" if w is None else (f"; {WINDOW_BEATS}-beat windows without a lift left {w['left']['without_lift']} "
                                f"right {w['right']['without_lift']} of {w['windows']}")
    return (f"sway sideways {side['rms_mm']} mm rms, {side['range_mm']} mm range; lifts left {f['left']['lifts']} "
            f"right {f['right']['lifts']} (max {max(f['left']['max_lift_m'], f['right']['max_lift_m']) * 1000:.1f} mm); "
            f"stance slip max {b['max_stance_slip_mm']} mm, while bearing weight {b.get('max_loaded_slip_mm')} mm; "
            f"feet ended {b.get('travel_mm', {}).get('end')} mm from the start{per}")
