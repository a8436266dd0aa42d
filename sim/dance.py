"""`python -m sim dance`: the daemon dancing on the simulated robot, in one command.

    python3 -m sim dance --robot humanoid --render sim/out/dance.mp4 -- --song config/songs/demo.wav

Starts the simulator on a pty, runs `danced --robot robots/ROBOT.toml --port PTY --clock CLOCK ARGS...`
against it, stops the simulator when the daemon is done, prints the log's verdict (`sim check`) and
renders the run if asked.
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

from .perturb import add_flags, flags_of
from .robots import ROBOTS

REPO = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    argv = list(argv or [])
    rest = []
    if "--" in argv:
        k = argv.index("--")
        argv, rest = argv[:k], argv[k + 1 :]
    p = argparse.ArgumentParser(prog="python -m sim dance", description="Run danced against the simulated robot.")
    p.add_argument("--robot", choices=sorted(ROBOTS), default="humanoid")
    p.add_argument("--clock", choices=("lockstep", "wall"), default="lockstep")
    p.add_argument("--danced", default=None, help="the danced binary (default target/release/danced, else target/debug/danced)")
    p.add_argument("--log", default="sim/out/dance.json")
    p.add_argument("--render", help="OUT.mp4 or OUT.gif")
    add_flags(p)
    a = p.parse_args(argv)
    danced = a.danced
    if danced is None:
        for c in ("target/release/danced", "target/debug/danced"):
            if (REPO / c).exists():
                danced = str(REPO / c)
                break
        else:
            print("sim dance: no danced binary: run `cargo build --release` first or pass --danced", file=sys.stderr)
            return 2
    link = Path(tempfile.mkdtemp(prefix="danced-sim-")) / "tty"
    log = Path(a.log)
    robot_file = REPO / "robots" / f"{a.robot}.toml"
    sim = subprocess.Popen([sys.executable, "-m", "sim", "--robot", a.robot, "--link", str(link), "--clock", a.clock,
                            "--log", str(log), "--robot-file", str(robot_file), *flags_of(a)], cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        while not link.is_symlink():
            if sim.poll() is not None or time.monotonic() > deadline:
                print("sim dance: the simulator did not start", file=sys.stderr)
                return 2
            time.sleep(0.05)
        cmd = [danced, "--robot", str(robot_file), "--port", str(link), "--clock", a.clock, *rest]
        print("sim dance: " + " ".join(cmd), file=sys.stderr, flush=True)
        rc = subprocess.call(cmd, cwd=REPO)
    finally:
        if sim.poll() is None:
            sim.send_signal(signal.SIGTERM)
        sim.wait(timeout=120)
    if rc != 0:
        print(f"sim dance: danced exited with {rc}", file=sys.stderr)
        return rc
    from .cli import check

    verdict = check([str(log)])
    if a.render:
        from .render import render_log

        render_log(json.loads(log.read_text()), a.render)
        print(f"sim dance: rendered {a.render}", file=sys.stderr)
    return verdict
