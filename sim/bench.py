"""Benchmark: a lockstep run driven by the official SDK, as the daemon would drive it.

    python -m sim bench [--robot humanoid|arm] [--seconds 60] [--hz 100]

Starts `python -m sim --clock lockstep` on a pty, then a host built on dynamixel-sdk (or
feetech-servo-sdk for the arm) does, every tick, one sync write of all goals and one sync read of
all present positions, for the length of a song. Prints the wall time of the whole run and per tick.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim bench")
    p.add_argument("--robot", choices=("humanoid", "arm"), default="humanoid")
    p.add_argument("--seconds", type=float, default=60.0, help="song length to simulate")
    p.add_argument("--hz", type=float, default=100.0)
    p.add_argument("--host", choices=("sdk", "raw"), default="sdk",
                   help="sdk: the official SDK (it busy-polls the port while it waits); raw: a host that blocks in select() as a daemon does")
    a = p.parse_args(argv)
    import dynamixel_sdk as dxl
    import dynamixel_sdk.port_handler
    import scservo_sdk as scs
    import scservo_sdk.port_handler

    # The SDKs give a reply 2 x LATENCY_TIMER + 2 ms (34 ms). On a machine shared with compilers the
    # simulator can be descheduled for longer; a late reply then answers the next request. Allow
    # 100 ms, and empty the input after a failed read (feetech-servo-sdk's clearPort does not).
    dynamixel_sdk.port_handler.LATENCY_TIMER = 50
    scservo_sdk.port_handler.LATENCY_TIMER = 50

    tmp = Path(tempfile.mkdtemp(prefix="sim-bench-"))
    link, log = tmp / "tty", tmp / "run.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim", "--robot", a.robot, "--link", str(link), "--clock", "lockstep", "--tick-hz", str(a.hz),
         "--log", str(log), "--quiet"],
        cwd=REPO,
    )
    try:
        while not link.is_symlink():
            if proc.poll() is not None:
                print("bench: the simulator exited early", file=sys.stderr)
                return 1
            time.sleep(0.02)
        if a.robot == "humanoid":
            ids, goal_addr, pres_addr, width = list(range(1, 21)), 116, 132, 4
            port, ph = dxl.PortHandler(str(link)), dxl.PacketHandler(2.0)
            sdk = dxl
            base = {i: 0.0 for i in ids}
            base.update({3: -1.3, 4: 1.3})
        else:
            ids, goal_addr, pres_addr, width = list(range(1, 7)), 42, 56, 2
            port, ph = scs.PortHandler(str(link)), scs.PacketHandler(0)
            sdk = scs
            base = {i: 0.0 for i in ids}
        if a.host == "raw":
            return _raw(a, proc, link, log, ids, base)
        assert port.openPort() and port.setBaudRate(1_000_000)
        for i in ids:
            ph.write1ByteTxRx(port, i, 64 if a.robot == "humanoid" else 40, 1)
        sw = sdk.GroupSyncWrite(port, ph, goal_addr, width)
        sr = sdk.GroupSyncRead(port, ph, pres_addr, width)
        for i in ids:
            sr.addParam(i)
        ticks = int(round(a.seconds * a.hz))
        failures = 0
        cycle = []
        t_start, c_start = time.perf_counter(), time.process_time()
        for k in range(ticks):
            t0 = time.perf_counter()
            sw.clearParam()
            phase = 2 * math.pi * k / a.hz  # a 1 Hz arm wave
            for i in ids:
                q = base[i] + (0.4 * math.sin(phase) if i in (1, 2) else 0.0)
                v = int(round(2048 + q * 4096 / (2 * math.pi)))
                sw.addParam(i, v.to_bytes(width, "little", signed=width == 4))
            sw.txPacket()
            if sr.txRxPacket() != sdk.COMM_SUCCESS:
                failures += 1
                port.ser.reset_input_buffer()
            cycle.append(time.perf_counter() - t0)
        wall = time.perf_counter() - t_start
        host_cpu = time.process_time() - c_start
        port.closePort()
        time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    s = json.loads(log.read_text())["summary"]
    cycle.sort()
    print(f"bench: {a.robot}, lockstep, {len(ids)} servos, {ticks} ticks at {a.hz:g} Hz ({a.seconds:g} s of song)")
    print(f"  wall {wall:.2f} s for the run ({a.seconds / wall:.2f}x real time), per tick mean {1000 * wall / ticks:.2f} ms, "
          f"p50 {1000 * cycle[len(cycle) // 2]:.2f} ms, p99 {1000 * cycle[int(len(cycle) * 0.99)]:.2f} ms, max {1000 * cycle[-1]:.2f} ms")
    print(f"  cpu: simulator {s['cpu_seconds_serving']:.2f} s (whole session), SDK host {host_cpu:.2f} s; "
          f"load average at the end {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"  frames received {s['frames_received']}, failed reads {failures}, protocol errors {s['protocol_errors']}, "
          f"fell {s['fell']}, tracking p95 {s['tracking']['p95_rad']:.4f} rad")
    os.remove(log)
    return 0 if s["frames_received"] == ticks else 1


def _raw(a, proc, link, log, ids, base) -> int:
    """The humanoid or arm driven by a host that sleeps in select() until its replies are in."""
    import select
    import termios
    import tty

    from . import dynamixel as dx
    from . import feetech as ft

    fd = os.open(str(link), os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    termios.tcflush(fd, termios.TCIOFLUSH)
    dxl = a.robot == "humanoid"
    width = 4 if dxl else 2
    reply_len = (11 + width) if dxl else (6 + width)

    def exchange(packet: bytes, want: int) -> bytes:
        os.write(fd, packet)
        got = b""
        while len(got) < want:
            r, _, _ = select.select([fd], [], [], 0.5)
            if not r:
                break
            got += os.read(fd, 4096)
        return got

    for i in ids:
        if dxl:
            exchange(dx.encode(i, dx.WRITE, bytes([64, 0, 1])), 11)
        else:
            exchange(ft.encode(i, ft.WRITE, bytes([40, 1])), 6)
    if dxl:
        read = dx.encode(0xFE, dx.SYNC_READ, bytes([132, 0, 4, 0]) + bytes(ids))
    else:
        read = ft.encode(0xFE, ft.SYNC_READ, bytes([56, 2]) + bytes(ids))
    ticks = int(round(a.seconds * a.hz))
    failures, cycle = 0, []
    t_start, c_start = time.perf_counter(), time.process_time()
    for k in range(ticks):
        t0 = time.perf_counter()
        phase = 2 * math.pi * k / a.hz
        body = b""
        for i in ids:
            q = base[i] + (0.4 * math.sin(phase) if i in (1, 2) else 0.0)
            body += bytes([i]) + int(round(2048 + q * 4096 / (2 * math.pi))).to_bytes(width, "little", signed=dxl)
        if dxl:
            write = dx.encode(0xFE, dx.SYNC_WRITE, bytes([116, 0, 4, 0]) + body)
        else:
            write = ft.encode(0xFE, ft.SYNC_WRITE, bytes([42, 2]) + body)
        if len(exchange(write + read, reply_len * len(ids))) != reply_len * len(ids):
            failures += 1
        cycle.append(time.perf_counter() - t0)
    wall = time.perf_counter() - t_start
    host_cpu = time.process_time() - c_start
    os.close(fd)
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    s = json.loads(log.read_text())["summary"]
    cycle.sort()
    print(f"bench: {a.robot}, lockstep, {len(ids)} servos, {ticks} ticks at {a.hz:g} Hz ({a.seconds:g} s of song), raw host")
    print(f"  wall {wall:.2f} s for the run ({a.seconds / wall:.2f}x real time), per tick mean {1000 * wall / ticks:.2f} ms, "
          f"p50 {1000 * cycle[len(cycle) // 2]:.2f} ms, p99 {1000 * cycle[int(len(cycle) * 0.99)]:.2f} ms, max {1000 * cycle[-1]:.2f} ms")
    print(f"  cpu: simulator {s['cpu_seconds_serving']:.2f} s (whole session), host {host_cpu:.2f} s; "
          f"load average at the end {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"  frames received {s['frames_received']}, short replies {failures}, protocol errors {s['protocol_errors']}, "
          f"fell {s['fell']}, tracking p95 {s['tracking']['p95_rad']:.4f} rad")
    os.remove(log)
    return 0 if s["frames_received"] == ticks and failures == 0 else 1
