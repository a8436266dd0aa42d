"""`python -m sim demo`: the simulated robot dancing a built-in pose sequence, without the daemon.

Starts the simulator on a pty in lockstep, drives it through the official SDK (dynamixel-sdk for the
humanoid, feetech-servo-sdk for the arm) with `sim.poses`, writes the log, and renders it:

    python -m sim demo --robot humanoid --seconds 8 --log sim/out/demo.json --render sim/out/demo.gif
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

from .poses import humanoid_sequence
from .robots import ARM, HUMANOID

REPO = Path(__file__).resolve().parent.parent


def arm_sequence(t: float) -> dict[str, float]:
    w = 2 * math.pi * 0.5 * t
    r = min(1.0, t / 0.5)
    return {
        "shoulder_pan": r * 0.8 * math.sin(w),
        "shoulder_lift": r * (0.4 + 0.25 * math.sin(2 * w)),
        "elbow_flex": r * (0.6 + 0.3 * math.sin(2 * w + 1)),
        "wrist_flex": r * 0.4 * math.sin(2 * w),
        "wrist_roll": r * 1.0 * math.sin(w),
        "gripper": r * (0.6 + 0.4 * math.sin(2 * w)),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim demo")
    p.add_argument("--robot", choices=("humanoid", "arm"), default="humanoid")
    p.add_argument("--seconds", type=float, default=8.0)
    p.add_argument("--log", default="sim/out/demo.json")
    p.add_argument("--render", help="OUT.gif, OUT.mp4 or OUT.png (a still at --at)")
    p.add_argument("--at", type=float, help="time of the still, seconds")
    p.add_argument("--size", default="480x360")
    a = p.parse_args(argv)
    import dynamixel_sdk as dxl
    import scservo_sdk as scs

    spec = HUMANOID if a.robot == "humanoid" else ARM
    seq = humanoid_sequence if a.robot == "humanoid" else arm_sequence
    log = Path(a.log)
    log.parent.mkdir(parents=True, exist_ok=True)
    link = log.with_suffix(".tty")
    proc = subprocess.Popen([sys.executable, "-m", "sim", "--robot", a.robot, "--link", str(link), "--clock", "lockstep",
                             "--log", str(log), "--quiet"], cwd=REPO)
    try:
        while not link.is_symlink():
            if proc.poll() is not None:
                return 1
            time.sleep(0.02)
        sdk, width, te, goal = (dxl, 4, 64, 116) if a.robot == "humanoid" else (scs, 2, 40, 42)
        port = sdk.PortHandler(str(link))
        ph = sdk.PacketHandler(2.0) if a.robot == "humanoid" else sdk.PacketHandler(0)
        assert port.openPort() and port.setBaudRate(1_000_000)
        for _, i in spec.joints:
            ph.write1ByteTxRx(port, i, te, 1)
        sw = sdk.GroupSyncWrite(port, ph, goal, width)
        for k in range(int(a.seconds * 100)):
            q = seq(k / 100)
            sw.clearParam()
            for n, i in spec.joints:
                v = int(round(2048 + q.get(n, 0.0) * 4096 / (2 * math.pi)))
                sw.addParam(i, v.to_bytes(width, "little", signed=width == 4))
            sw.txPacket()
            ph.ping(port, spec.joints[0][1])  # lockstep: wait for the tick to be simulated
        port.closePort()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    s = json.loads(log.read_text())["summary"]
    print(f"demo: {s['frames_received']} frames, fell: {s['fell']}, tracking p95 {s['tracking']['p95_rad']:.3f} rad; log {log}", file=sys.stderr)
    if a.render:
        from .render import render_log

        w, h = (int(x) for x in a.size.lower().split("x"))
        n = render_log(json.loads(log.read_text()), a.render, width=w, height=h, at=a.at)
        print(f"demo: rendered {n} pictures to {a.render}", file=sys.stderr)
    return 0
