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
