"""The command line: robot files, limits in the log, `check` verdicts, clear errors on bad input."""

import json
import subprocess
import sys

from .conftest import REPO
from .sdk import StsHost

ARM_TOML = """
name = "arm"
tick_hz = 50
[[joints]]
name = "shoulder_pan"
id = 1
min_rad = -1.5
max_rad = 1.5
[[joints]]
name = "shoulder_lift"
id = 2
min_rad = -0.5
max_rad = 0.5
"""


def sim_cmd(*args):
    return subprocess.run([sys.executable, "-m", "sim", *args], cwd=REPO, capture_output=True, text=True, timeout=120)


def test_goals_outside_the_robot_files_limits_are_logged_and_fail_the_check(start_sim, tmp_path):
    rf = tmp_path / "arm.toml"
    rf.write_text(ARM_TOML)
    sim = start_sim("arm", extra=["--robot-file", str(rf)])
    host = StsHost(sim.link, range(1, 7))
    host.torque(True)
    for k in range(30):
        host.cycle({1: 0.2, 2: 0.8 if k >= 20 else 0.2, 3: 0.0, 4: 0.0, 5: 0.0, 6: 0.0})
    host.close()
    log = sim.stop()
    lim = log["summary"]["limits"]
    assert lim["checked"] and lim["goals_outside"] == 10 and lim["goals_outside_by_joint"] == {"shoulder_lift": 10}
    first = log["goals_outside_limits"][0]
    assert first["joint"] == "shoulder_lift" and abs(first["t"] - 0.4) < 1e-6  # tick_hz 50 from the file
    r = sim_cmd("check", str(sim.log_path))
    assert r.returncode == 1 and "goals outside the robot file's limits" in r.stderr


def test_check_passes_a_clean_run_and_bounds_tracking(start_sim):
    sim = start_sim("arm")
    host = StsHost(sim.link, range(1, 7))
    host.torque(True)
    for k in range(100):
        host.cycle({i: (0.3 if k > 50 else 0.0) for i in range(1, 7)})
    host.close()
    sim.stop()
    ok = sim_cmd("check", str(sim.log_path), "--min-frames", "100")
    assert ok.returncode == 0, ok.stderr
    assert sim_cmd("check", str(sim.log_path), "--min-frames", "101").returncode == 1
    tight = sim_cmd("check", str(sim.log_path), "--max-p95-rad", "0.0001")
    assert tight.returncode == 1 and "tracking error p95" in tight.stderr


def test_bad_robot_file_is_a_clear_error(tmp_path):
    rf = tmp_path / "bad.toml"
    rf.write_text('[[joints]]\nname = "shoulder_pan"\nmin_rad = 1.0\nmax_rad = -1.0\n')
    r = sim_cmd("--robot", "arm", "--link", str(tmp_path / "tty"), "--robot-file", str(rf))
    assert r.returncode == 2
    assert str(rf) in r.stderr and "joints[0]" in r.stderr and "min" in r.stderr
    rf.write_text("joints = [")
    r = sim_cmd("--robot", "arm", "--link", str(tmp_path / "tty"), "--robot-file", str(rf))
    assert r.returncode == 2 and "not valid TOML" in r.stderr


def test_bad_fault_spec_is_a_clear_error(tmp_path):
    r = sim_cmd("--robot", "arm", "--link", str(tmp_path / "tty"), "--stall", "soon")
    assert r.returncode == 2 and "--stall 'soon': expected AT:SECONDS" in r.stderr
    r = sim_cmd("--robot", "arm", "--link", str(tmp_path / "tty"), "--drop", "1.5")
    assert r.returncode == 2 and "between 0 and 1" in r.stderr


def test_link_over_a_regular_file_is_refused(tmp_path):
    f = tmp_path / "precious"
    f.write_text("keep me")
    r = sim_cmd("--robot", "arm", "--link", str(f))
    assert r.returncode == 2 and "not a symlink" in r.stderr
    assert f.read_text() == "keep me"


def test_check_rejects_a_file_that_is_not_a_log(tmp_path):
    f = tmp_path / "x.json"
    f.write_text(json.dumps({"hello": 1}))
    r = sim_cmd("check", str(f))
    assert r.returncode == 2 and "not a simulator log" in r.stderr
