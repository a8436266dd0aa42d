#!/usr/bin/env python3
"""The feet of a humanoid's sim log (`python3 -m sim dance --log LOG`), beyond `sim check`'s summary.

    python3 tools/legs_log.py touchdowns LOG...
    python3 tools/legs_log.py slip LOG...

`touchdowns`: each foot's touchdowns against the song's reference beats (the `.beats` file the log
names). A touchdown is the first sample after a lift (the sole 10 mm or more up) at which the foot's
floor contacts push up with TOUCH_LOAD of the body's weight or more. It is on the beat within a
quarter beat of a beat, on the "and" within a quarter beat of a half-way point. One markdown row
per log: touchdowns, on the beat, on the "and", the median offset (ms) of those on the beat.

`slip`: the plain stance-foot slip split in two. Per stance (the sole's lowest corner under 3 mm
after a lift), the approach is how far the sole's centre moved before the first floor contact
force (CONTACT_LOAD of the weight), and in contact the largest slide from where it first touched.
One markdown row per log: plain, approach and in-contact maxima, left / right, mm.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from sim.performance import read_beats  # noqa: E402

LIFT_M = 0.010
DOWN_M = 0.003
TOUCH_LOAD = 0.05
CONTACT_LOAD = 0.02


def touchdowns(path: str) -> str:
    d = json.loads(Path(path).read_text())
    perf = d["summary"]["performance"]
    ref = np.array(sorted(read_beats(perf["beats_file"])))
    t = np.array(d["samples"]["t"]) - perf["music_start_sim_s"]
    b = d["samples"]["balance"]
    downs = []
    for foot in ("left", "right"):
        h, load = b["foot_height_m"][foot], b["foot_load"][foot]
        up = False
        for k in range(len(t)):
            if h[k] >= LIFT_M:
                up = True
            elif up and load[k] >= TOUCH_LOAD:
                downs.append(t[k])
                up = False
    downs = np.array(sorted(x for x in downs if ref[0] <= x <= ref[-1]))
    i = np.clip(np.searchsorted(ref, downs) - 1, 0, len(ref) - 2)
    phase = (downs - ref[i]) / (ref[i + 1] - ref[i])
    on = (phase < 0.25) | (phase >= 0.75)
    offset = np.where(phase >= 0.5, phase - 1.0, phase) * (ref[i + 1] - ref[i]) * 1000
    median = f"{np.median(offset[on]):+.0f}" if on.any() else "—"
    return f"| {Path(path).stem} | {len(downs)} | {int(on.sum())} | {int((~on).sum())} | {median} |"


def stances(h) -> list[tuple[int, int]]:
    """(first sample, lift sample) of each stance of a foot whose lowest-corner heights are `h`."""
    out, up, start = [], False, 0
    for k, x in enumerate(h):
        if up:
            if x < DOWN_M:
                up, start = False, k
        elif x >= LIFT_M:
            up = True
            out.append((start, k))
    return out


def slip(path: str) -> str:
    b = json.loads(Path(path).read_text())["samples"]["balance"]
    cells = []
    for foot in ("left", "right"):
        h = np.array(b["foot_height_m"][foot])
        xy = np.array(b["foot_xy_m"][foot])
        load = np.array(b["foot_load"][foot])
        plain = approach = contact = 0.0
        for a, z in stances(h):
            idx = np.arange(a, z)
            idx = idx[h[idx] < DOWN_M]
            if len(idx) < 3:
                continue
            dist = np.hypot(*(xy[idx] - xy[idx[0]]).T)
            plain = max(plain, float(dist.max()))
            touch = np.flatnonzero(load[idx] > CONTACT_LOAD)
            if len(touch) == 0:
                continue
            k = touch[0]
            approach = max(approach, float(dist[: k + 1].max()))
            contact = max(contact, float(np.hypot(*(xy[idx[k:]] - xy[idx[k]]).T).max()))
        cells.append((plain * 1000, approach * 1000, contact * 1000))
    (lp, la, lc), (rp, ra, rc) = cells
    return f"| {Path(path).stem} | {lp:.1f} / {rp:.1f} | {la:.1f} / {ra:.1f} | {lc:.1f} / {rc:.1f} |"


def main() -> int:
    if len(sys.argv) < 3 or sys.argv[1] not in ("touchdowns", "slip"):
        print("\n".join(__doc__.strip().splitlines()[2:4]), file=sys.stderr)
        return 2
    row = touchdowns if sys.argv[1] == "touchdowns" else slip
    for path in sys.argv[2:]:
        print(row(path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
