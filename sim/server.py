"""The pseudo-terminal: the simulation answers on a pty, linked at a path the daemon opens as its port.

The only module that touches the operating system and the wall clock. In `lockstep` the wall clock
is used for nothing but noticing a host that went quiet mid-packet (and fault stalls); physics
advances only with goal frames. In `wall` mode physics follows the wall clock from the moment the
host first enables torque or sends a goal. SIGUSR1 power-cycles the servos (what their EEPROM kept
comes back, torque off), as unplugging the robot's supply and plugging it back in does.
"""

from __future__ import annotations

import errno
import fcntl
import os
import platform
import select
import signal
import struct
import time
import tty
from collections import deque
from pathlib import Path

from .simulation import Simulation

PARTIAL_PACKET_TIMEOUT_S = 0.05
# TCGETS2 (struct termios2: 4 flags, c_line, 19 c_cc, c_ispeed, c_ospeed) on the generic Linux ABI
_TCGETS2 = 0x802C542A if platform.system() == "Linux" and platform.machine() in ("x86_64", "aarch64", "armv7l", "i686") else None


class LinkError(Exception):
    pass


class PtyLink:
    """A pty whose slave end is symlinked at `path`. The simulator keeps the slave open, so hosts may
    come and go without the master ever seeing a hang-up."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            if not self.path.is_symlink():
                raise LinkError(f"{self.path}: exists and is not a symlink; refusing to replace it")
            self.path.unlink()
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.device = os.ttyname(self.slave)
        try:
            self.path.symlink_to(self.device)
        except OSError as e:
            self.close()
            raise LinkError(f"{self.path}: cannot create the link to {self.device}: {e.strerror}") from e

    def line_baud(self) -> int | None:
        """The line speed the host set on its end of the pty (None where it cannot be read)."""
        if _TCGETS2 is None:
            return None
        try:
            raw = fcntl.ioctl(self.slave, _TCGETS2, bytes(44))
        except OSError:
            return None
        return struct.unpack_from("I", raw, 40)[0] or None

    def read(self) -> bytes:
        try:
            return os.read(self.master, 65536)
        except BlockingIOError:
            return b""
        except OSError as e:
            if e.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes, timeout: float = 0.5) -> int:
        """Write all of data unless the host stops reading for `timeout`; returns bytes lost."""
        view = memoryview(data)
        deadline = time.monotonic() + timeout
        while view:
            try:
                n = os.write(self.master, view)
                view = view[n:]
            except BlockingIOError:
                left = deadline - time.monotonic()
                if left <= 0:
                    return len(view)
                select.select([], [self.master], [], left)
        return 0

    def close(self) -> None:
        try:
            if self.path.is_symlink() and os.readlink(self.path) == self.device:
                self.path.unlink()
        except (OSError, AttributeError):
            pass
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


def serve(
    sim: Simulation,
    link: PtyLink,
    duration: float | None = None,
    max_frames: int | None = None,
    idle_exit: float | None = None,
    ready=None,
    hold_s: float = 0.0,
) -> str:
    """Answer on the link until a stop condition; returns why it stopped. `hold_s` holds every reply
    that long before it reaches the host, as a USB adapter's latency timer does (requests are read
    and answered meanwhile)."""
    held: deque = deque()  # (due, bytes)
    stop = {"why": None, "power_cycles": 0}

    def on_signal(signum, _frame):
        stop["why"] = signal.Signals(signum).name

    def on_power_cycle(_signum, _frame):
        stop["power_cycles"] += 1

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    old[signal.SIGUSR1] = signal.signal(signal.SIGUSR1, on_power_cycle)
    if ready:
        ready(link)
    t0 = None  # wall time at which physics started (wall mode)
    last_rx = time.monotonic()
    lost = 0
    wall = sim.clock == "wall"
    try:
        while stop["why"] is None:
            if stop["power_cycles"]:
                stop["power_cycles"] = 0
                sim.power_cycle()
            now = time.monotonic()
            if wall and sim.started:
                if t0 is None:
                    t0 = now - sim.time
                sim.advance_to(now - t0)
            while held and held[0][0] <= now:
                lost += link.write(held.popleft()[1])
            timeout = 0.002 if (wall and sim.started) else 0.05
            if held:
                timeout = max(0.0, min(timeout, held[0][0] - now))
            try:
                r, _, _ = select.select([link.master], [], [], timeout)
            except InterruptedError:
                continue
            now = time.monotonic()
            if r:
                data = link.read()
                if data:
                    last_rx = now
                    if wall:
                        if sim.started:
                            sim.advance_to(now - t0)
                        sim.wall_now = now
                    else:
                        sim.wall_now = now
                    sim.bus.line_baud = link.line_baud()
                    replies = sim.bus.feed(data)
                    out = bytearray()
                    for rep in replies:
                        rep = sim.faults.filter(rep)
                        if rep is not None:
                            out += rep
                    delay, sim.bus.delay_s = sim.bus.delay_s, 0.0
                    if out and hold_s > 0:
                        held.append((now + delay + hold_s, bytes(out)))
                    elif out:
                        if delay > 0:
                            time.sleep(delay)  # the servos' return delays
                        lost += link.write(bytes(out))
                    stall = sim.faults.due_stall(sim.time)
                    if stall:
                        time.sleep(stall)
            elif sim.bus.parser.pending() and now - last_rx > PARTIAL_PACKET_TIMEOUT_S:
                sim.bus.drop_partial()
            if max_frames is not None and len(sim.frames) >= max_frames:
                stop["why"] = f"{max_frames} frames received"
            elif duration is not None and sim.time >= duration - 1e-9:
                stop["why"] = f"{duration} s simulated"
            elif idle_exit is not None and sim.frames and now - last_rx > idle_exit:
                stop["why"] = f"host quiet for {idle_exit} s"
        if stop["why"] in ("SIGTERM", "SIGINT"):
            # the host may have written more before the stop: answer what is already in the pty
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                data = link.read()
                if not data:
                    break
                for rep in sim.bus.feed(data):
                    rep = sim.faults.filter(rep)
                    if rep is not None:
                        lost += link.write(rep, timeout=0.05)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if lost:
        sim.protocol_error("reply_lost", f"{lost} reply bytes not read by the host")
    return stop["why"]
