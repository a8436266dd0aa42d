"""`python -m sim dance`: the daemon dancing on the simulated robot, in one command.

    python3 -m sim dance --robot humanoid --render sim/out/dance.mp4 -- --song config/songs/demo.wav

Starts the simulator on a pty, runs `danced --robot robots/ROBOT.toml --port PTY --clock CLOCK ARGS...`
against it, stops the simulator when the daemon is done, measures the dance as performed against
the song's exact beats (`--beats FILE`, default the song's `*.beats` beside it; see
`sim.performance`) into the log, prints the log's verdict (`sim check`) and renders the run if asked.
The daemon runs with `--json`: its report is kept beside the log (`LOG.report.json`) and printed on
stdout when the arguments asked for `--json`.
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


def main(argv=None) -> int:
    argv = list(argv or [])
    rest = []
    if "--" in argv:
        k = argv.index("--")
        argv, rest = argv[:k], argv[k + 1 :]
    p = argparse.ArgumentParser(prog="python -m sim dance", description="Run danced against the simulated robot.")
    p.add_argument("--robot", choices=sorted(ROBOTS), default="humanoid")
    p.add_argument("--clock", choices=("lockstep", "wall"), default="lockstep")
    p.add_argument("--danced", default=None, help=DANCED_HELP)
    p.add_argument("--log", default="sim/out/dance.json")
    p.add_argument("--render", help="OUT.mp4 or OUT.gif")
    p.add_argument("--model", help="MJCF model for the simulator (e.g. ../shared/models/robotis_op3, the reference OP3)")
    p.add_argument("--beats", help="the song's exact beats (*.beats; default: the song's name with .beats, if there)")
    p.add_argument("--robot-file", help="the robot description for the simulator and the daemon (default robots/ROBOT.toml)")
    add_flags(p)
    a = p.parse_args(argv)
    danced = find_danced(a.danced)
    if danced is None:
        print("sim dance: no danced binary: run `cargo build --release` first or pass --danced", file=sys.stderr)
        return 2
    link = Path(tempfile.mkdtemp(prefix="danced-sim-")) / "tty"
    log = Path(a.log)
    robot_file = Path(a.robot_file).resolve() if a.robot_file else REPO / "robots" / f"{a.robot}.toml"
    beats = a.beats or _beats_beside(rest)
    wants_json = "--json" in rest
    sim_cmd = [sys.executable, "-m", "sim", "--robot", a.robot, "--link", str(link), "--clock", a.clock,
               "--log", str(log), "--robot-file", str(robot_file), *flags_of(a)]
    if a.model:
        sim_cmd += ["--model", a.model]
    sim = subprocess.Popen(sim_cmd, cwd=REPO)
    report = log.with_name(log.stem + ".report.json")
    try:
        deadline = time.monotonic() + 60
        while not link.is_symlink():
            if sim.poll() is not None or time.monotonic() > deadline:
                print("sim dance: the simulator did not start", file=sys.stderr)
                return 2
            time.sleep(0.05)
        cmd = [danced, "--robot", str(robot_file), "--port", str(link), "--clock", a.clock, *rest]
        if not wants_json:
            cmd.append("--json")
        print("sim dance: " + " ".join(cmd), file=sys.stderr, flush=True)
        done = subprocess.run(cmd, cwd=REPO, stdout=subprocess.PIPE, text=True)
        rc = done.returncode
        log.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(done.stdout)
        if wants_json:
            sys.stdout.write(done.stdout)
    finally:
        if sim.poll() is None:
            sim.send_signal(signal.SIGTERM)
        sim.wait(timeout=120)
    if rc != 0:
        print(f"sim dance: danced exited with {rc}", file=sys.stderr)
        return rc
    if beats and a.clock == "lockstep":
        _store_performance(log, beats, report)
    elif a.clock != "lockstep":
        print("sim dance: the performed beat alignment is measured in lockstep only", file=sys.stderr)
    else:
        print("sim dance: no *.beats for the song (--beats FILE): the performed beat alignment was not measured", file=sys.stderr)
    from .check import check

    verdict = check([str(log)])
    if a.render:
        from .render import render_log

        render_log(json.loads(log.read_text()), a.render)
        print(f"sim dance: rendered {a.render}", file=sys.stderr)
    return verdict


def _beats_beside(rest: list[str]) -> str | None:
    """The `*.beats` file beside the song named by `--song` in the daemon's arguments."""
    song = None
    for k, x in enumerate(rest):
        if x == "--song" and k + 1 < len(rest):
            song = rest[k + 1]
        elif x.startswith("--song="):
            song = x.split("=", 1)[1]
    if song is None:
        return None
    p = Path(song)
    if not p.is_absolute():
        p = REPO / p
    for c in (p.with_suffix(".beats"), p.with_name(p.stem.split("_FluidR3")[0] + ".beats")):
        if c.is_file():
            return str(c)
    return None


def _store_performance(log: Path, beats: str, report: Path) -> None:
    """Adds the performed beat alignment to the log: `performance` (with the accents) and a summary."""
    from .performance import from_log, read_beats

    doc = json.loads(log.read_text())
    first_s = json.loads(report.read_text())["stats"]["first_s"]
    perf = from_log(doc, read_beats(beats), float(first_s))
    perf["beats_file"] = str(beats)
    doc["performance"] = perf
    doc["summary"]["performance"] = {k: v for k, v in perf.items() if k not in ("accent_times", "accent_depths")}
    log.write_text(json.dumps(doc, separators=(",", ":")))
