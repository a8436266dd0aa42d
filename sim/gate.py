"""`python -m sim gate`: the legs' physics gate of a motion library on the simulated humanoid.

    python3 -m sim gate --robot-file robots/humanoid.toml --library config/library \\
        [--model ../shared/models/robotis_op3] [--perturb soft] [--out config/library/gate-humanoid.toml]

Every clip of the library is danced open loop, as `danced export --clip` writes it: its figures in
order at their own speed, the legs stepping to beats at `--bpm`. The trajectory's frames go straight
to the physics (one tick each, lockstep, no bus), after a one-second ramp from the standing pose to
its first frame. A run fails where the body tilts over `--max-tilt-deg` (or falls); the figure
playing then (the one before it, when the failure comes in a figure's first quarter second) falls
back one mode: dance, slowed, shrunk, stance. The clip is danced again until it stands. A figure
that fails in stance too stays in stance, marked `stands = false`, and the clip is judged again
from the figure after it: no figure is ever dropped.

The gate file (TOML) names each figure's mode with the measures of the run it passed (or last
failed) in; `danced` reads it (`--gate FILE`, default the library's `gate-ROBOT.toml`) and gives
each segment its figure's mode; `danced plan --json` and `danced export` report the mode of each.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .balance_metrics import DOWN_M
from .binary import DANCED_HELP, find_danced
from .perturb import add_flags, from_args
from .robots import HUMANOID, load_robot_file, resolve_model
from .servo import rad_to_ticks

REPO = Path(__file__).resolve().parent.parent
MODES = ("dance", "slowed", "shrunk", "stance")
RAMP_S = 1.0
EARLY_S = 0.25  # a failure this early in a figure is laid on the one before


def play(clip: dict, sim) -> dict:
    """Dances one exported clip on `sim` open loop; returns the per-sample record."""
    names = [j["name"] for j in clip["joints"]]
    ids = {n: i for n, i in sim.spec.joints}
    frames = np.array(clip["frames"], dtype=float)[:, 1:]
    for s in sim.servos:
        sim.on_torque(s, True)
    start = sim.body.q()
    first = np.array([frames[0][names.index(n)] if n in names else start[k] for k, n in enumerate(sim.names)])
    ramp = max(1, int(round(RAMP_S / sim.tick_s)))
    col = [names.index(n) if n in names else None for n in sim.names]

    def send(goal):
        for k, n in enumerate(sim.names):
            sim.pending[ids[n]] = rad_to_ticks(float(goal[k]))
        sim._commit("sync_write")

    for k in range(1, ramp + 1):
        send(start + (first - start) * k / ramp)
    t0 = sim.time
    for f in frames:
        send(np.array([f[c] if c is not None else start[k] for k, c in enumerate(col)]))
        if sim.fell_at is not None:
            break
    return {"t0": t0}


def judge(clip: dict, sim, t0: float, max_tilt: float) -> tuple[float | None, list[dict]]:
    """The song time of the first failure (None: it stood) and each figure's measures."""
    t = np.array(sim.samples_t) - t0
    tilt = np.array(sim.samples_tilt)
    bad = np.nonzero(tilt > max_tilt)[0]
    fail = float(t[bad[0]]) if len(bad) else None
    if sim.fell_at is not None:
        fail = min(fail if fail is not None else math.inf, sim.fell_at - t0)
    slip = _slip_series(sim)
    out = []
    for s in clip["segments"]:
        w = (t >= s["start_s"]) & (t < s["end_s"])
        out.append({
            "max_tilt_deg": round(float(tilt[w].max()), 2) if w.any() else None,
            "max_slip_mm": round(float(slip[w].max()) * 1000, 2) if w.any() and len(slip) == len(t) else None,
        })
    return fail, out


def _slip_series(sim) -> np.ndarray:
    """Per sample, the farthest either down foot has slid from where it came down, metres."""
    b = sim.balance
    if b is None or not b.t or len(b.t) != len(sim.samples_t):
        return np.zeros(0)
    worst = np.zeros(len(b.t))
    for name in b.xy:
        h = np.array(b.height[name])
        xy = np.array(b.xy[name])
        anchor = None
        for k in range(len(h)):
            if h[k] >= DOWN_M:
                anchor = None
                continue
            if anchor is None:
                anchor = xy[k]
            worst[k] = max(worst[k], float(np.hypot(*(xy[k] - anchor))))
    return worst


def culprit(segments: list[dict], fail_s: float, first: int = 0) -> int:
    """The segment a failure at `fail_s` is laid on (never one before `first`)."""
    k = first
    for i, s in enumerate(segments):
        if i >= first and s["start_s"] <= fail_s:
            k = i
    if k > first and fail_s - segments[k]["start_s"] < EARLY_S:
        k -= 1
    return k


def export(danced: str, robot_file: Path, library: Path, clips: list[str], gate: Path, bpm: float, out: Path) -> list[dict]:
    cmd = [danced, "export", "--robot", str(robot_file), "--library", str(library), "--gate", str(gate),
           "--clip-bpm", str(bpm), "--out", str(out)]
    for c in clips:
        cmd += ["--clip", c]
    subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())["clips"]


def write_gate(path: Path, head: dict, figures: dict) -> None:
    lines = ["# The legs' physics gate: each figure's leg mode on this robot, written by `python3 -m sim gate`.",
             "# Each figure got the first of dance, slowed, shrunk, stance in which its clip, danced open loop,",
             "# kept the body under max_tilt_deg; stands = false: it tipped over in every mode (danced in stance).",
             "# The measures are those of the figure in the run its mode was judged in."]
    for k, v in head.items():
        lines.append(f"{k} = {_toml(v)}")
    for key, f in figures.items():
        lines += ["", "[[figure]]", f"key = {json.dumps(key)}", f"mode = {json.dumps(f['mode'])}",
                  f"stands = {'true' if f['stands'] else 'false'}"]
        for m in ("max_tilt_deg", "max_slip_mm"):
            if f.get(m) is not None:
                lines.append(f"{m} = {f[m]}")
    path.write_text("\n".join(lines) + "\n")


def _rel(p: Path) -> str:
    """A path relative to the repository when it is inside it."""
    try:
        return str(p.resolve().relative_to(REPO))
    except ValueError:
        return str(p)


def _toml(v) -> str:
    """A TOML value (tables inline; None is left out of tables, `none` alone)."""
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items() if x is not None) + " }"
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return '"none"'
    return json.dumps(v)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim gate", description="Each figure's leg mode on the simulated humanoid.")
    p.add_argument("--robot-file", default=str(REPO / "robots" / "humanoid.toml"))
    p.add_argument("--library", default=str(REPO / "config" / "library"))
    p.add_argument("--model", help="MJCF model (e.g. ../shared/models/robotis_op3, the reference OP3)")
    p.add_argument("--out", help="the gate file (default LIBRARY/gate-ROBOT.toml)")
    p.add_argument("--danced", help=DANCED_HELP)
    p.add_argument("--bpm", type=float, default=120.0, help="tempo of the beats the clips are danced to")
    p.add_argument("--max-tilt-deg", type=float, default=25.0, help="a run fails where the body tilts more (a fall is 45)")
    p.add_argument("--clip", action="append", default=[], help="only these clips (default every clip)")
    p.add_argument("--max-runs", type=int, default=2000, help="stop after this many clip runs")
    add_flags(p)
    a = p.parse_args(argv)
    from .simulation import Simulation

    danced = find_danced(a.danced)
    if danced is None:
        print("sim gate: no danced binary: run `cargo build --release` first or pass --danced", file=sys.stderr)
        return 2
    robot_file, library = Path(a.robot_file).resolve(), Path(a.library).resolve()
    out = Path(a.out) if a.out else library / f"gate-{robot_file.stem}.toml"
    rfile = load_robot_file(robot_file, HUMANOID)
    model = resolve_model(a.model, HUMANOID) if a.model else None
    perturbation = from_args(a.perturb, a.gain, a.mass, a.friction, a.latency_ticks)
    t_start, cpu0 = time.monotonic(), time.process_time()
    work = Path(tempfile.mkdtemp(prefix="danced-gate-"))
    gate_tmp = work / "gate.toml"
    head = {"robot": robot_file.stem, "library": _rel(library), "model": _rel(Path(model or HUMANOID.xml)),
            "perturbation": perturbation.describe(), "bpm": a.bpm, "max_tilt_deg": a.max_tilt_deg}
    figures: dict[str, dict] = {}
    write_gate(gate_tmp, head, figures)
    clips = export(danced, robot_file, library, a.clip or ["all"], gate_tmp, a.bpm, work / "clips.json")
    for c in clips:
        for seg in c["segments"]:
            figures.setdefault(seg["key"], {"mode": "dance", "stands": True, "clip": c["clip"]})
    # Each clip is judged from figure `first` on (the figures before it are settled): `CLIP@FIRST`.
    todo = {f"{c['clip']}@0": c for c in clips}
    runs = 0
    while todo and runs < a.max_runs:
        redo = []
        for ref, clip in todo.items():
            name, first = ref.rsplit("@", 1)
            first = int(first)
            sim = Simulation(HUMANOID, "lockstep", float(clip["tick_hz"]), rfile, model=model, perturbation=perturbation)
            r = play(clip, sim)
            runs += 1
            fail, measures = judge(clip, sim, r["t0"], a.max_tilt_deg)
            segs = clip["segments"]
            k = None if fail is None else culprit(segs, fail, 0)
            for seg, m in list(zip(segs, measures))[: len(segs) if k is None else k + 1]:
                figures[seg["key"]].update(m)
            if k is None:
                continue
            f = figures[segs[k]["key"]]
            print(f"sim gate: {name} from figure {first}: tilt over {a.max_tilt_deg} deg at {fail:.2f} s in "
                  f"{segs[k]['key']} ({f['mode']})", file=sys.stderr)
            if f["mode"] == "stance":
                f["stands"] = False
                if k + 1 < len(segs):
                    redo.append(f"{name}@{first + k + 1}")
            else:
                f["mode"] = MODES[MODES.index(f["mode"]) + 1]
                redo.append(ref)
        todo = {}
        if redo:
            write_gate(gate_tmp, head, figures)
            got = export(danced, robot_file, library, redo, gate_tmp, a.bpm, work / "clips.json")
            todo = dict(zip(redo, got))
    head["build_wall_s"] = round(time.monotonic() - t_start, 1)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    head["build_cpu_s"] = round(time.process_time() - cpu0 + kids.ru_utime + kids.ru_stime, 1)
    head["clip_runs"] = runs
    counts = {m: sum(1 for f in figures.values() if f["mode"] == m) for m in MODES}
    head["figures_by_mode"] = counts
    head["figures_that_fall_in_every_mode"] = sum(1 for f in figures.values() if not f["stands"])
    write_gate(out, head, figures)
    print(f"sim gate: {len(figures)} figures of {len(clips)} clips in {runs} runs, {head['build_wall_s']} s: "
          + ", ".join(f"{m} {n}" for m, n in counts.items())
          + f"; {head['figures_that_fall_in_every_mode']} fall in every mode; wrote {out}", file=sys.stderr)
    return 0 if runs < a.max_runs or not todo else 1

