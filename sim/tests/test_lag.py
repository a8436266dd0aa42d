"""The servos' tracking lag measured on the simulated robot by `danced calibrate --tracking` (`sim lag`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from sim.binary import find_danced

REPO = Path(__file__).resolve().parents[2]


def _danced() -> str | None:
    return find_danced(os.environ.get("DANCED"), prefer=("debug", "release"))


def _lag(danced: str, *flags: str) -> dict:
    r = subprocess.run([sys.executable, "-m", "sim", "lag", "--danced", danced, "--json", *flags],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)["tracking"]


def test_the_calibration_reads_the_simulated_servos_lag_and_soft_servos_trail_further(tmp_path):
    danced = _danced()
    if danced is None:
        pytest.skip("no built danced (cargo build)")
    out = tmp_path / "lag.toml"
    t = _lag(danced, "--out", str(out))
    # The project's XM430 model: a first-order loop of about 50 ms plus the tick the goal waits.
    assert 40.0 <= t["lag_ms"] <= 80.0, t
    assert t["lockstep"] is True and t["read_errors"] == 0, t
    assert len(t["joints"]) == 8, t  # the humanoid's arms and head
    assert all(0.8 < j["gain"] < 1.2 for j in t["joints"]), t
    written = tomllib.loads(out.read_text())
    assert written["tracking_lag_s"] == pytest.approx(t["lag_ms"] / 1e3)
    # Lower gains and two ticks of latency: the same probe reads a longer lag.
    soft = _lag(danced, "--perturb", "soft")
    assert soft["lag_ms"] >= t["lag_ms"] + 20.0, (soft, t)


def _sag(danced: str, *flags: str) -> dict:
    r = subprocess.run([sys.executable, "-m", "sim", "sag", "--danced", danced, "--json", *flags],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)


def test_the_calibration_reads_the_stance_legs_sag_and_stiff_servos_give_less(tmp_path):
    danced = _danced()
    if danced is None:
        pytest.skip("no built danced (cargo build)")
    out = tmp_path / "sag.toml"
    s = _sag(danced, "--out", str(out))
    assert s["lockstep"] is True and s["read_errors"] == 0, s
    assert all(n >= 100 for n in s["samples"]), s  # the robot stood and stepped: both legs stood alone
    # The project's model under its own weight: the hip and the ankle both give, a few hundredths.
    assert all(0.01 < g < 0.15 for g in s["hip_roll_give_rad"] + s["ankle_roll_give_rad"]), s
    written = tomllib.loads(out.read_text())
    assert written["legs"]["support_hip_roll_rad"] == pytest.approx(s["support_hip_roll_rad"], abs=6e-4)
    # Servo gain 1.3 and 10% less mass: the same probe reads less give.
    stiff = _sag(danced, "--perturb", "stiff")
    assert stiff["support_hip_roll_rad"] < 0.85 * s["support_hip_roll_rad"], (stiff, s)
