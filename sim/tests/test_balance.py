"""Perturbations (gain, mass, friction, latency) and the balance record (sway, lifts, slip)."""

import math

import numpy as np
import pytest

from sim.perturb import SETS, Perturbation, PerturbSpecError, from_args
from sim.robots import HUMANOID
from sim.simulation import Simulation
from sim.tests.test_simulation import stand_ticks, sync_write, torque_all


def test_gain_mass_and_friction_scale_the_model():
    plain = Simulation(HUMANOID, "lockstep", 100.0)
    soft = Simulation(HUMANOID, "lockstep", 100.0, perturbation=SETS["soft"])
    m0, m1 = plain.body.model, soft.body.model
    torque_all(plain)
    torque_all(soft)
    assert m1.actuator_gainprm[0, 0] == pytest.approx(0.7 * m0.actuator_gainprm[0, 0])
    assert m1.actuator_biasprm[0, 1] == pytest.approx(0.7 * m0.actuator_biasprm[0, 1])
    assert m1.body_mass.sum() == pytest.approx(1.1 * m0.body_mass.sum())
    assert np.all(m1.geom_friction[:, 0] == 0.6)
    assert soft.summary()["perturbation"] == {"gain": 0.7, "mass": 1.1, "friction": 0.6, "latency_ticks": 2}
    assert plain.summary()["perturbation"] is None


def test_extra_latency_applies_each_goal_frame_that_many_ticks_late():
    sim = Simulation(HUMANOID, "lockstep", 100.0, perturbation=Perturbation(latency_ticks=2))
    torque_all(sim)
    goals = stand_ticks()
    head = sim.body.index["head_pan"]
    for k in range(4):
        goals[19] = 2048 + 100 * (k + 1)
        sim.bus.feed(sync_write(goals))
    # after frame 4 the body works towards frame 2's goal
    assert sim.body.data.ctrl[sim.body.act[head]] == pytest.approx(200 * 2 * math.pi / 4096)
    assert len(sim.frames) == 4 and sim.frames[3].goals["head_pan"] == 2448


def test_bad_perturbations_are_refused_with_the_flag_named():
    with pytest.raises(PerturbSpecError, match="--gain 2.0"):
        from_args(None, 2.0, None, None, None)
    with pytest.raises(PerturbSpecError, match="--perturb 'wobbly'"):
        from_args("wobbly", None, None, None, None)
    assert from_args("stiff", None, None, 0.9, None) == Perturbation(1.3, 0.9, 0.9, 1)


def test_a_still_stance_has_no_lift_no_slip_and_little_sway():
    sim = Simulation(HUMANOID, "lockstep", 100.0)
    torque_all(sim)
    for _ in range(250):
        sim.bus.feed(sync_write(stand_ticks()))
    b = sim.summary()["balance"]
    assert b["feet"]["left"]["lifts"] == 0 and b["feet"]["right"]["lifts"] == 0
    assert b["max_stance_slip_mm"] < 2.0
    assert b["max_loaded_slip_mm"] <= b["max_stance_slip_mm"]
    assert b["com_sway_side"]["range_mm"] < 3.0
    assert b["travel_mm"]["max"] < 2.0
    # Standing still, the two feet carry the body's weight between them, about half each.
    load = sim.balance.series()["foot_load"]
    total = np.array(load["left"][-50:]) + np.array(load["right"][-50:])
    assert np.all(np.abs(total - 1.0) < 0.1), total
    assert 0.3 < load["left"][-1] < 0.7


def test_a_lifted_foot_and_a_lean_are_seen():
    sim = Simulation(HUMANOID, "lockstep", 100.0)
    torque_all(sim)
    goals = stand_ticks()
    r = 4096 / (2 * math.pi)
    for k in range(300):
        t = k / 100
        lean = 0.12 * min(1.0, t)  # hip and ankle roll move the body over the left foot
        g = dict(goals)
        g[9], g[10] = 2048 + round(-lean * r), 2048 + round(-lean * r)  # r_hip_roll, l_hip_roll
        g[17], g[18] = 2048 + round(-lean * r), 2048 + round(-lean * r)  # r_ank_roll, l_ank_roll
        if 1.5 < t < 2.3:  # then bend the right knee: the right foot comes up
            g[11], g[13], g[15] = 2048 + round(0.6 * r), 2048 - round(1.2 * r), 2048 - round(0.6 * r)
        sim.bus.feed(sync_write(g))
    b = sim.summary()["balance"]
    assert b["feet"]["right"]["lifts"] >= 1, b["feet"]
    assert 1.4 < b["feet"]["right"]["lift_times_s"][0] < 2.4
    # While the right foot is up, the left one bears the whole weight and the right none.
    t = np.array(sim.balance.t)
    load = sim.balance.series()["foot_load"]
    up = np.flatnonzero((np.array(sim.balance.height["right"]) > 0.01) & (t < 2.4))[:8]
    assert len(up) == 8
    assert np.all(np.array(load["right"])[up] == 0.0)
    assert np.all(np.array(load["left"])[up] > 0.8), np.array(load["left"])[up]
    assert b["com_sway_side"]["range_mm"] > 5.0, b["com_sway_side"]


def _summary(left, right, sim_seconds=30.0, fell_at=None, music_start=2.0):
    feet = {n: {"lift_times_s": [music_start + x for x in v]} for n, v in (("left", left), ("right", right))}
    return {"balance": {"feet": feet}, "sim_seconds": sim_seconds, "fell": fell_at is not None, "fell_at": fell_at,
            "performance": {"music_start_sim_s": music_start}}


def test_lift_windows_count_the_beats_a_foot_stayed_down():
    from sim.balance_metrics import lift_windows

    beats = [0.5 * k for k in range(1, 50)]  # 120 BPM, song time
    # The left foot lifts every 4 beats; the right every 4 beats but for a gap of 12 beats from 10 s.
    left = [1.2 + 2.0 * k for k in range(12)]
    right = [x for x in (2.2 + 2.0 * k for k in range(12)) if not 10.0 < x < 16.0]
    w = lift_windows(_summary(left, right), beats)
    assert w["beats_per_window"] == 8
    # windows start on each beat from 1.0 s and end 8 beats (4 s) later, 3 s before the run's end at
    # 28 s of song (30 s of sim time)
    assert w["windows"] == len([b for b in beats if 1.0 <= b and b + 4.0 <= min(25.0, beats[-1])])
    assert w["left"]["without_lift"] == 0 and w["left"]["first_without_lift_s"] is None
    # right lifts at 8.2 and 16.2: the windows starting on 8.5 .. 12.0 s hold none
    assert w["right"]["without_lift"] == 8 and w["right"]["first_without_lift_s"] == 8.5
    # A fall ends the windows counted; no beats or no music start: nothing to say.
    fell = lift_windows(_summary(left, right, fell_at=2.0 + 9.0), beats)
    assert fell["windows"] == len([b for b in beats if 1.0 <= b and b + 4.0 <= 9.0]) and fell["right"]["without_lift"] == 0
    assert lift_windows(_summary(left, right), []) is None
    assert lift_windows({"balance": None}, beats) is None


def test_sim_check_bounds_the_windows_without_a_lift(tmp_path, capsys):
    import json

    from sim.check import check

    beats = tmp_path / "song.beats"
    beats.write_text("\n".join(f"{0.5 * k:.3f}\t1" for k in range(1, 50)) + "\n")
    s = _summary([1.2 + 2.0 * k for k in range(12)], [2.2 + 2.0 * k for k in range(4)])
    s["performance"]["beats_file"] = str(beats)
    s["balance"].update({"com_sway_side": {"rms_mm": 10.0, "range_mm": 40.0}, "max_stance_slip_mm": 1.0,
                         "max_loaded_slip_mm": 1.0, "travel_mm": {"end": 1.0}})
    for f in s["balance"]["feet"].values():
        f.update({"lifts": len(f["lift_times_s"]), "max_lift_m": 0.02, "max_slip_mm": 1.0,
                  "max_slip_at_s": None, "max_loaded_slip_mm": 1.0, "max_loaded_slip_at_s": None,
                  "longest_without_lift_s": 3.0})
    s.update({"frames_received": 10, "frames_with_all_servos": 10, "protocol_errors": 0, "limits": {"goals_outside": 0},
              "tracking": {"per_joint": {}, "p95_rad": 0.1, "worst_joint_p95": None}, "min_base_height": 0.2})
    log = tmp_path / "run.json"
    log.write_text(json.dumps({"summary": s}))
    assert check([str(log), "--max-windows-without-lift", "0"]) == 1
    assert "right foot did not lift in" in capsys.readouterr().err
    assert check([str(log), "--max-windows-without-lift", "100"]) == 0
    assert "8-beat windows without a lift left 0 right" in capsys.readouterr().err
