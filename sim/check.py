"""`python -m sim check run.json`: whether a run's log meets the bounds (every frame arrived, no
protocol error, no fall, tracking, limits, balance, and the performed beat alignment when asked).

Its own module so that `sim.cli` (which dispatches to it) and `sim.dance` (which checks the run it
made) both use it without importing each other.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import balance_metrics


def check(argv) -> int:
    p = argparse.ArgumentParser(prog="python -m sim check", description="Fail unless a run's log meets the bounds.")
    p.add_argument("log")
    p.add_argument("--max-p95-rad", type=float, help="bound on the tracking error p95 of every joint")
    p.add_argument("--min-frames", type=int, default=1, help="fewest goal frames the run must have received")
    p.add_argument("--expect-frames", type=int, help="exactly this many goal frames (what the host says it sent)")
    p.add_argument("--allow-fall", action="store_true")
    p.add_argument("--allow-protocol-errors", action="store_true")
    p.add_argument("--require-limits", action="store_true", help="fail when the limits were not checked (no robot file)")
    p.add_argument("--require-timing", action="store_true", help="fail unless timing statistics were produced")
    p.add_argument("--beats", help="the song's exact beats (*.beats): report the dance as performed against them")
    p.add_argument("--report", help="the daemon's --json report of the run (its stats.first_s places the music); with --beats")
    p.add_argument("--min-bas", type=float, help="fail unless the performed BAS on the beat is at least this")
    p.add_argument("--min-bas-ratio", type=float, help="fail unless BAS on the beat / BAS half a beat off is at least this")
    balance_metrics.add_check_flags(p)
    a = p.parse_args(argv)
    try:
        log = json.loads(Path(a.log).read_text())
        s = log["summary"]
    except (OSError, ValueError, KeyError) as e:
        print(f"sim check: {a.log}: not a simulator log: {e}", file=sys.stderr)
        return 2
    try:
        perf = performance_of(log, a.beats, a.report)
    except (OSError, ValueError, KeyError) as e:
        print(f"sim check: {e}", file=sys.stderr)
        return 2
    bad = []
    if (a.min_bas is not None or a.min_bas_ratio is not None) and perf is None:
        bad.append("no performed beat alignment: give --beats and --report (or a log written by `sim dance`)")
    if perf is not None and a.min_bas is not None and (perf["bas_on_beat"] or 0) < a.min_bas:
        bad.append(f"performed BAS on the beat {perf['bas_on_beat']} under {a.min_bas}")
    if perf is not None and a.min_bas_ratio is not None and (perf["bas_ratio"] or 0) < a.min_bas_ratio:
        bad.append(f"performed BAS ratio on/off the beat {perf['bas_ratio']} under {a.min_bas_ratio}")
    if s["frames_received"] < a.min_frames:
        bad.append(f"{s['frames_received']} frames received, expected at least {a.min_frames}")
    if a.expect_frames is not None and s["frames_received"] != a.expect_frames:
        bad.append(f"{s['frames_received']} frames received, the host sent {a.expect_frames}")
    if s["frames_with_all_servos"] != s["frames_received"]:
        bad.append(f"{s['frames_received'] - s['frames_with_all_servos']} frames did not carry a goal for every servo")
    if s["protocol_errors"] and not a.allow_protocol_errors:
        bad.append(f"{s['protocol_errors']} protocol errors: {s['protocol_errors_by_kind']}")
    if s["fell"] and not a.allow_fall:
        bad.append(f"the robot fell at {s['fell_at']:.2f} s: {s['fall_reason']}")
    if s["limits"]["goals_outside"]:
        bad.append(f"{s['limits']['goals_outside']} goals outside the robot file's limits: {s['limits']['goals_outside_by_joint']}")
    if a.require_limits and not s["limits"]["checked"]:
        bad.append("joint limits were not checked (no robot file)")
    if a.max_p95_rad is not None:
        for n, v in s["tracking"]["per_joint"].items():
            if v["p95_rad"] is not None and v["p95_rad"] > a.max_p95_rad:
                bad.append(f"{n}: tracking error p95 {v['p95_rad']:.4f} rad over {a.max_p95_rad}")
    if a.require_timing and not s.get("timing"):
        bad.append("no timing statistics in the log")
    bad += balance_metrics.check(s, a)
    name = Path(a.log).name
    if bad:
        for b in bad:
            print(f"sim check {name}: FAIL: {b}", file=sys.stderr)
        return 1
    p95 = s["tracking"]["p95_rad"]
    print(f"sim check {name}: ok: {s['frames_received']} frames, {s['sim_seconds']:.1f} s, 0 protocol errors, "
          f"tracking p95 {p95 if p95 is None else round(p95, 4)} rad (worst joint {s['tracking']['worst_joint_p95']}), "
          f"fell: {s['fell']}, min base height {s['min_base_height']}", file=sys.stderr)
    if d := balance_metrics.describe(s):
        print(f"sim check {name}: {d}", file=sys.stderr)
    if perf is not None:
        from .performance import describe

        print(f"sim check {name}: {describe(perf)}", file=sys.stderr)
    return 0


def performance_of(log: dict, beats: str | None, report: str | None) -> dict | None:
    """The performed beat alignment: computed from `beats` and the daemon's `report` when given,
    else the one `sim dance` stored in the log, else None."""
    from .performance import from_log, read_beats

    if beats:
        if not report:
            raise ValueError("--beats needs --report (the daemon's --json report places the music on the log's frames)")
        try:
            first_s = json.loads(Path(report).read_text())["stats"]["first_s"]
        except (ValueError, KeyError) as e:
            raise ValueError(f"{report}: not a danced --json report with stats.first_s: {e}") from e
        return from_log(log, read_beats(beats), float(first_s))
    return log.get("performance")
