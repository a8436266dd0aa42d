"""The legs' physics gate: a figure that tips the humanoid over falls back to a gentler leg mode."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from sim.binary import find_danced
from sim.gate import culprit, judge, play
from sim.robots import HUMANOID, load_robot_file
from sim.simulation import Simulation

REPO = Path(__file__).resolve().parents[2]


def _danced() -> str | None:
    return find_danced(os.environ.get("DANCED"), prefer=("debug", "release"))


def _tiny_library(tmp_path: Path) -> Path:
    """One clip: the first 4 s of the shipped side sway."""
    lines = (REPO / "config" / "library" / "05_side_sway.bvh").read_text().split("\n")
    k = next(i for i, x in enumerate(lines) if x.startswith("Frames:"))
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "sway.bvh").write_text("\n".join(lines[:k] + ["Frames: 121", lines[k + 1]] + lines[k + 2 : k + 2 + 121]) + "\n")
    return lib


def _wobbly_robot(tmp_path: Path) -> Path:
    """The humanoid with little sway, high steps and none of the standing hip's sag added back: in
    single support its weight hangs over the standing sole's inner edge, and it tips over toward
    the swinging foot."""
    text = (REPO / "robots" / "humanoid.toml").read_text()
    for a, b in (
        ("sway = 1.2 ", "sway = 0.3 "),
        ("step_height_m = 0.04 ", "step_height_m = 0.08 "),
        ("support_hip_roll_rad = 0.072 ", "support_hip_roll_rad = 0.0 "),
    ):
        assert a in text, a
        text = text.replace(a, b)
    p = tmp_path / "humanoid.toml"
    p.write_text(text)
    return p


def _export(danced, robot, lib, out, gate=None):
    cmd = [danced, "export", "--robot", str(robot), "--library", str(lib), "--clip", "all", "--out", str(out)]
    if gate:
        cmd += ["--gate", str(gate)]
    subprocess.run(cmd, cwd=REPO, check=True, capture_output=True)
    return json.loads(out.read_text())


def test_a_figure_that_tips_the_robot_over_falls_back_and_then_stands(tmp_path):
    danced = _danced()
    if danced is None:
        pytest.skip("no built danced (cargo build)")
    lib, robot = _tiny_library(tmp_path), _wobbly_robot(tmp_path)
    rfile = load_robot_file(robot, HUMANOID)

    # Without a gate the clip dances every figure and tips over.
    clip = _export(danced, robot, lib, tmp_path / "plain.json")["clips"][0]
    assert {s["leg_mode"] for s in clip["segments"]} == {"dance"}
    sim = Simulation(HUMANOID, "lockstep", 100.0, rfile)
    fail, _ = judge(clip, sim, play(clip, sim)["t0"], 25.0)
    assert fail is not None

    gate = tmp_path / "gate.toml"
    r = subprocess.run([sys.executable, "-m", "sim", "gate", "--danced", danced, "--library", str(lib), "--robot-file", str(robot),
                        "--out", str(gate)], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = tomllib.loads(gate.read_text())
    modes = {f["key"]: f["mode"] for f in doc["figure"]}
    # Every figure is named (none dropped); the one it fell in got a gentler mode.
    assert set(modes) == {s["key"] for s in clip["segments"]}
    assert any(m != "dance" for m in modes.values()), modes
    assert all(f["stands"] for f in doc["figure"])
    assert doc["figures_by_mode"]["dance"] < len(modes)

    # danced reads the gate: each segment gets its figure's mode, and the clip now stands.
    gated = _export(danced, robot, lib, tmp_path / "gated.json", gate)
    clip = gated["clips"][0]
    assert gated["gate"] == str(gate)
    assert [s["leg_mode"] for s in clip["segments"]] == [modes[s["key"]] for s in clip["segments"]]
    sim = Simulation(HUMANOID, "lockstep", 100.0, rfile)
    fail, measures = judge(clip, sim, play(clip, sim)["t0"], 25.0)
    assert fail is None, fail
    assert all(m["max_tilt_deg"] < 25.0 for m in measures)


def test_a_failure_early_in_a_figure_is_laid_on_the_one_before():
    segs = [{"start_s": 1.0}, {"start_s": 2.0}, {"start_s": 3.0}]
    assert culprit(segs, 2.5) == 1
    assert culprit(segs, 2.1) == 0
    assert culprit(segs, 0.5) == 0
    assert culprit(segs, 3.1, first=2) == 2


def test_figures_that_fail_in_every_mode_are_danced_in_stance_and_kept(tmp_path):
    danced = _danced()
    if danced is None:
        pytest.skip("no built danced (cargo build)")
    lib = _tiny_library(tmp_path)
    gate = tmp_path / "gate.toml"
    # No body keeps within half a degree of upright: every figure fails in every mode.
    r = subprocess.run([sys.executable, "-m", "sim", "gate", "--danced", danced, "--library", str(lib),
                        "--max-tilt-deg", "0.5", "--out", str(gate)], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = tomllib.loads(gate.read_text())
    assert len(doc["figure"]) >= 3
    assert all(f["mode"] == "stance" and f["stands"] is False for f in doc["figure"])
    assert doc["figures_that_fall_in_every_mode"] == len(doc["figure"])
