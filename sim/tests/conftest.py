"""Shared test helpers: start the simulator as a user would (`python -m sim ...`) on a pty link."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared"


class SimProcess:
    def __init__(self, tmp_path: Path, robot: str, clock: str = "lockstep", extra=()):
        self.link = tmp_path / f"{robot}.tty"
        self.log_path = tmp_path / f"{robot}.json"
        cmd = [sys.executable, "-m", "sim", "--robot", robot, "--link", str(self.link), "--clock", clock,
               "--log", str(self.log_path), *extra]
        self.proc = subprocess.Popen(cmd, cwd=REPO, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 30
        while not self.link.is_symlink():
            if self.proc.poll() is not None:
                raise RuntimeError(f"simulator exited: {self.proc.stderr.read()}")
            if time.monotonic() > deadline:
                self.proc.kill()
                raise RuntimeError("simulator did not create its link within 30 s")
            time.sleep(0.02)

    def stop(self) -> dict:
        """Stop the simulator; returns its log."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            _, self.stderr = self.proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise
        assert self.proc.returncode == 0, self.stderr
        return json.loads(self.log_path.read_text())


@pytest.fixture
def start_sim(tmp_path):
    procs = []

    def start(robot, clock="lockstep", extra=()):
        p = SimProcess(tmp_path, robot, clock, extra)
        procs.append(p)
        return p

    yield start
    for p in procs:
        if p.proc.poll() is None:
            p.proc.kill()
            p.proc.wait()


def shared_path(rel: str) -> Path:
    """A file under ../shared: skipped on a fresh clone, a failure under CI (where it must be there)."""
    p = SHARED / rel
    if not p.exists():
        msg = f"{p} is missing (the shared reference data lives beside the repository)"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return p
