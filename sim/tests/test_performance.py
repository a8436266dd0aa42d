"""The dance as performed: accents at the turns of the upper body, scored against the beats."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sim import performance as P
from sim.body import Body, keyframe_pose
from sim.robots import HUMANOID, ModelError, resolve_model

from .conftest import REPO, shared_path

HZ = 100.0


def swing(turns, seconds=10.0, amp=0.6):
    """One joint moving back and forth with its turns (zero speed) at `turns` (seconds)."""
    t = np.arange(0, seconds, 1 / HZ)
    q = np.zeros_like(t)
    pts = [0.0, *turns, seconds]
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        m = (t >= a) & (t < b)
        sign = 1 if k % 2 == 0 else -1
        q[m] = sign * amp * 0.5 * (1 - np.cos(math.pi * (t[m] - a) / (b - a))) + (0 if k % 2 == 0 else amp)
    return t, q[:, None]


def test_accents_sit_at_the_turns_and_score_one_on_the_beat():
    beats = [0.5 * k for k in range(1, 20)]
    t, q = swing(beats)
    p = P.measure(t, q, beats)
    assert p["accents"] == len(beats)
    assert max(abs(a - b) for a, b in zip(p["accent_times"], beats)) <= 0.011
    assert p["bas_on_beat"] > 0.95 and p["bas_half_beat_off"] < 0.01
    assert abs(p["median_offset_ms"]) <= 10
    assert p["phase_histogram"][0] + p["phase_histogram"][-1] == len(beats) - 1  # the last has no beat after it


def test_late_turns_give_a_positive_offset_and_eighths_score_alike_on_and_off():
    beats = [0.5 * k for k in range(1, 20)]
    t, q = swing([b + 0.05 for b in beats])
    p = P.measure(t, q, beats)
    assert 40 <= p["median_offset_ms"] <= 60
    assert p["phase_histogram"][0] >= len(beats) - 2
    eighths = [0.25 * k for k in range(2, 39)]
    t, q = swing(eighths)
    p = P.measure(t, q, beats)
    assert abs(p["bas_on_beat"] - p["bas_half_beat_off"]) < 0.05
    assert p["phase_histogram"][0] > 10 and p["phase_histogram"][4] > 10


def test_stillness_and_ripple_are_not_accents():
    t = np.arange(0, 5, 1 / HZ)
    q = (0.0005 * np.sin(2 * math.pi * 7 * t))[:, None]  # a servo's ripple holding still
    assert P.measure(t, q, [1, 2, 3, 4])["accents"] == 0


def test_the_humanoid_performs_with_arms_and_head_only():
    names = [n for n, _ in HUMANOID.joints]
    use = P.performed_joints("humanoid", names)
    assert "head_pan" in use and "r_el" in use and not any("knee" in n or "hip" in n or "ank" in n for n in use)
    assert P.performed_joints("arm", ["shoulder_pan", "gripper"]) == ["shoulder_pan"]


def test_beats_files_are_read_with_errors_naming_the_line(tmp_path):
    f = tmp_path / "x.beats"
    f.write_text("# c\n0.5\t1\n1.0\t2\n")
    assert P.read_beats(f) == [0.5, 1.0]
    f.write_text("0.5\t1\nabc\t2\n")
    with pytest.raises(ValueError, match=r"x.beats:2"):
        P.read_beats(f)


def test_song_times_follow_the_daemons_first_tick():
    log = {"frames": [{"t": 0.0}], "samples": {"t": [0.01, 0.02]}}
    assert np.allclose(P.song_times(log, -1.53), [-1.52, -1.51])


def test_check_reports_the_performance_stored_in_a_log(tmp_path):
    beats = [0.5 * k for k in range(1, 20)]
    t, q = swing(beats)
    names = [n for n, _ in HUMANOID.joints]
    log = {"summary": {"robot": "humanoid", "frames_received": 1, "frames_with_all_servos": 1, "protocol_errors": 0,
                       "protocol_errors_by_kind": {}, "fell": False, "limits": {"goals_outside": 0, "checked": True},
                       "tracking": {"p95_rad": 0.0, "per_joint": {}, "worst_joint_p95": [None, None]},
                       "sim_seconds": 10.0, "min_base_height": 0.27},
           "joints": names, "frames": [{"t": 0.0}],
           "samples": {"t": t.tolist(), "q_rad": {n: (q[:, 0] if n == "r_el" else np.zeros(len(t))).tolist() for n in names}}}
    path, bfile, rep = tmp_path / "run.json", tmp_path / "s.beats", tmp_path / "r.json"
    path.write_text(json.dumps(log))
    bfile.write_text("\n".join(str(b) for b in beats))
    rep.write_text(json.dumps({"stats": {"first_s": 0.0}}))
    r = subprocess.run([sys.executable, "-m", "sim", "check", str(path), "--beats", str(bfile), "--report", str(rep),
                        "--min-bas", "0.5"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "BAS on the beat" in r.stderr
    r = subprocess.run([sys.executable, "-m", "sim", "check", str(path), "--beats", str(bfile), "--report", str(rep),
                        "--min-bas", "1.01"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 1 and "performed BAS" in r.stderr
    rep.write_text(json.dumps({"stats": {"first_s": 0.25}}))  # the music a quarter beat earlier: off the beat
    r = subprocess.run([sys.executable, "-m", "sim", "check", str(path), "--beats", str(bfile), "--report", str(rep),
                        "--min-bas", "0.5"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 1


def test_a_model_option_needs_every_joint(tmp_path):
    bad = tmp_path / "m.xml"
    bad.write_text('<mujoco><worldbody><body><joint name="head_pan"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="r_sho_pitch"):
        resolve_model(bad, HUMANOID)
    with pytest.raises(ModelError, match="no such model"):
        resolve_model(tmp_path / "none.xml", HUMANOID)


def test_the_reference_op3_loads_by_directory_and_starts_in_the_stand_pose():
    d = shared_path("models/robotis_op3")
    xml = resolve_model(d, HUMANOID)
    assert xml.name == "scene_phys.xml"
    names = [n for n, _ in HUMANOID.joints]
    b = Body(xml, names, stand=keyframe_pose(HUMANOID.xml, names))
    assert abs(b.position("l_sho_roll") - 1.3) < 1e-9 and abs(b.base_height() - 0.2795) < 1e-9
    b.step(1000)  # 2 s holding the pose: it stands
    assert b.tilt_deg() < 10 and b.base_height() > 0.2
