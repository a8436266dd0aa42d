"""`python -m sim lag`: the servos' tracking lag on the simulated robot, measured as on the real one;
`python -m sim sag`: the stance leg's sag under the robot's weight, likewise.

    python3 -m sim lag [--robot humanoid] [--model ../shared/models/robotis_op3] [--perturb soft|stiff|mixed]
                       [--out ROBOT_WITH_LAG.toml] [--json]
    python3 -m sim sag [--model ../shared/models/robotis_op3] [--perturb soft|stiff|mixed]
                       [--out ROBOT_WITH_SAG.toml] [--json]

Starts the simulator on a pty in lockstep and runs `danced calibrate --latency --tracking --lockstep
--yes` against it: the daemon swings the robot's arms and head through a 1 Hz sine about their
rest angles and fits each joint's delay behind its goals (`src/setup/lag.rs`). The median is the
`tracking_lag_s` the scheduler adds to its look-ahead; `--out` writes a copy of the robot file with it.

`sag` runs `danced calibrate --sag --lockstep --yes` the same way: the humanoid stands on the
simulated floor and steps in place as it dances, and the daemon reads how far the standing leg's
hip roll and ankle roll give under the body (`src/setup/sag.rs`); `--out` writes their sum as the
copy's `[legs] support_hip_roll_rad`. Nothing is read from the simulator's flags: the perturbation
changes the servos and the body, and the daemon measures what they do.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .binary import DANCED_HELP, find_danced
from .perturb import add_flags, flags_of
from .robots import ROBOTS

REPO = Path(__file__).resolve().parent.parent


def main(argv=None, *, sag: bool = False) -> int:
    """`sim lag`, or with `sag` `sim sag`."""
    name = "sag" if sag else "lag"
    p = argparse.ArgumentParser(prog=f"python -m sim {name}", description=__doc__.split("\n\n")[0])
    p.add_argument("--robot", choices=sorted(ROBOTS), default="humanoid")
    p.add_argument("--robot-file", help="the robot description (default robots/ROBOT.toml)")
    p.add_argument("--model", help="MJCF model for the simulator (e.g. ../shared/models/robotis_op3)")
    p.add_argument("--danced", default=None, help=DANCED_HELP)
    p.add_argument("--out", help="write a copy of the robot file with the measured "
                   + ("[legs] support_hip_roll_rad" if sag else "tracking_lag_s") + " here")
    p.add_argument("--json", action="store_true", help="print danced's JSON report")
    add_flags(p)
    a = p.parse_args(argv)
    danced = find_danced(a.danced)
    if danced is None:
        print(f"sim {name}: no danced binary: run `cargo build --release` first or pass --danced", file=sys.stderr)
        return 2
    robot_file = Path(a.robot_file).resolve() if a.robot_file else REPO / "robots" / f"{a.robot}.toml"
    link = Path(tempfile.mkdtemp(prefix=f"danced-{name}-")) / "tty"
    sim_cmd = [sys.executable, "-m", "sim", "--robot", a.robot, "--link", str(link), "--clock", "lockstep",
               "--robot-file", str(robot_file), *flags_of(a)]
    if a.model:
        sim_cmd += ["--model", a.model]
    sim = subprocess.Popen(sim_cmd, cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        while not link.is_symlink():
            if sim.poll() is not None or time.monotonic() > deadline:
                print(f"sim {name}: the simulator did not start", file=sys.stderr)
                return 2
            time.sleep(0.05)
        what = ["--sag"] if sag else ["--latency", "--tracking"]
        cmd = [danced, "calibrate", "--robot", str(robot_file), "--port", str(link), *what,
               "--lockstep", "--yes", "--json"]
        if a.out:
            cmd += ["--out", str(Path(a.out).resolve())]
        done = subprocess.run(cmd, cwd=REPO, stdout=subprocess.PIPE, text=True)
    finally:
        if sim.poll() is None:
            sim.send_signal(signal.SIGTERM)
        sim.wait(timeout=120)
    if done.returncode != 0:
        print(f"sim {name}: danced calibrate exited with {done.returncode}", file=sys.stderr)
        return done.returncode
    doc = json.loads(done.stdout)
    if a.json:
        print(json.dumps(doc))
        return 0
    if sag:
        for leg, side in enumerate(("left", "right")):
            print(f"{side:<5} leg alone: hip roll gives {doc['hip_roll_give_rad'][leg]:.3f} rad, "
                  f"ankle roll {doc['ankle_roll_give_rad'][leg]:.3f} rad ({doc['samples'][leg]} samples)")
        print(f"the stance leg's sag {doc['support_hip_roll_rad']:.3f} rad "
              f"(the robot file adds back {doc['file_support_hip_roll_rad']:.3f})")
        return 0
    t = doc["tracking"]
    for j in t["joints"]:
        if j.get("lag_ms") is None:
            print(f"{j['joint']:<14} no fit")
        else:
            print(f"{j['joint']:<14} {j['lag_ms']:5.1f} ms  gain {j['gain']:.2f}  rms {j['rms_rad']:.4f} rad")
    print(f"tracking lag {t['lag_ms']:.0f} ms (median of the joints; the robot file says {t['file_lag_ms']:.0f} ms)")
    return 0
