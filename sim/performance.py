"""The dance as performed: where the simulated body's accents fall against the song's beats.

An accent is a local minimum of the upper body's joint speed — the moment an arm or the head stops
or turns — as in the AIST++ beat alignment score ("AI Choreographer: Music Conditioned 3D Dance
Generation with AIST++", Li et al. 2021), taken here on the joints the robot moves to be seen: the
arms and the head of the humanoid, every joint but the gripper of the arm. The speed is the mean of
|dq/dt| over those joints from the logged samples, smoothed by a Gaussian of σ = 30 ms; a minimum
counts when the speed around it rises by at least `min_depth` (rad/s) on both sides before the next
minimum, so the ripple of a servo holding still is not an accent.

Scores, all against the song's exact beats (`*.beats`):
- BAS: the mean over accents of exp(−d²/2σ²), d the distance to the nearest beat, σ = 50 ms (the
  plan's metric, `danced::synth::metrics`), on the beats and on the same beats moved half a beat;
- the phase histogram of accents within the beat (0 = on the beat, 0.5 = the "and");
- the median signed offset, ms, of the accents within a quarter beat of a beat (positive: late);
- the servos' tracking lag: the median delay from an accent of the goals the body received to the
  body's accent (what the daemon's look-ahead must make up for).

Accents more than one beat period from any beat (a passage without a pulse, the ramps before and
after the song) are left out of every score. Pure: arrays in, a dict out; `from_log` reads a
simulator log.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

SMOOTH_S = 0.03
SIGMA_S = 0.05
MIN_DEPTH = 0.05  # rad/s (3 degrees/s): a servo holding still, or shaken by the legs, ripples under it
PHASE_BINS = 8
LEG_WORDS = ("hip", "knee", "ank")


def performed_joints(robot: str, names: list[str]) -> list[str]:
    """The joints whose motion is the dance a viewer watches: arms and head (no legs, no gripper)."""
    if robot == "humanoid":
        return [n for n in names if not any(w in n for w in LEG_WORDS)]
    return [n for n in names if n != "gripper"]


def read_beats(path: str | Path) -> list[float]:
    """Beat times from a `*.beats` file (`time<TAB>beat_in_bar`, `#` comments)."""
    path = Path(path)
    out = []
    for k, line in enumerate(path.read_text().splitlines(), 1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        try:
            t = float(s.split()[0])
        except ValueError as e:
            raise ValueError(f"{path}:{k}: expected a beat time in seconds, got {s.split()[0]!r}") from e
        if not math.isfinite(t):
            raise ValueError(f"{path}:{k}: beat time {t} is not finite")
        out.append(t)
    return sorted(out)


def gaussian_smooth(x: np.ndarray, sigma_samples: float) -> np.ndarray:
    if sigma_samples <= 0 or len(x) < 3:
        return x.copy()
    r = int(math.ceil(4 * sigma_samples))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_samples) ** 2)
    k /= k.sum()
    padded = np.pad(x, r, mode="edge")
    return np.convolve(padded, k, mode="valid")


def joint_speed(t: np.ndarray, q: np.ndarray, smooth_s: float = SMOOTH_S) -> np.ndarray:
    """Mean |dq/dt| over the columns of q (samples × joints), smoothed; rad/s at each sample."""
    if len(t) < 3:
        return np.zeros(len(t))
    v = np.gradient(q, t, axis=0)
    s = np.abs(v).mean(axis=1)
    dt = float(np.median(np.diff(t)))
    return gaussian_smooth(s, smooth_s / dt)


def find_accents(t: np.ndarray, speed: np.ndarray, min_depth: float = MIN_DEPTH) -> list[tuple[float, float]]:
    """Local minima of `speed` with a rise of at least `min_depth` on both sides: [(time, depth)]."""
    n = len(speed)
    if n < 3:
        return []
    s = speed
    minima = [i for i in range(1, n - 1) if s[i] < s[i - 1] and s[i] <= s[i + 1]]
    out = []
    for k, i in enumerate(minima):
        lo = minima[k - 1] if k > 0 else 0
        hi = minima[k + 1] if k + 1 < len(minima) else n - 1
        depth = min(s[lo : i + 1].max(), s[i : hi + 1].max()) - s[i]
        if depth >= min_depth:
            out.append((float(t[i]), float(depth)))
    return out


def _nearest(sorted_times: np.ndarray, x: float) -> tuple[float, int]:
    """(signed distance x − nearest, its index)."""
    j = int(np.searchsorted(sorted_times, x))
    best = None
    for c in (j - 1, j):
        if 0 <= c < len(sorted_times):
            d = x - sorted_times[c]
            if best is None or abs(d) < abs(best[0]):
                best = (d, c)
    return best


def half_beats(beats: np.ndarray) -> np.ndarray:
    """The beats moved half a beat later (the last by the interval before it)."""
    if len(beats) < 2:
        return beats.copy()
    iv = np.diff(beats)
    return beats + 0.5 * np.append(iv, iv[-1])


def bas(accents: list[float], beats: np.ndarray, sigma: float = SIGMA_S) -> float | None:
    if not accents or len(beats) == 0:
        return None
    return float(np.mean([math.exp(-(_nearest(beats, a)[0] ** 2) / (2 * sigma * sigma)) for a in accents]))


def measure(t_song: np.ndarray, q: np.ndarray, beats: list[float], min_depth: float = MIN_DEPTH,
            smooth_s: float = SMOOTH_S) -> dict:
    """The performed beat alignment of upper-body joint angles `q` (samples × joints) at song times
    `t_song`, against `beats` (seconds)."""
    b = np.asarray(sorted(beats), dtype=float)
    speed = joint_speed(t_song, q, smooth_s)
    all_acc = find_accents(t_song, speed, min_depth)
    period = float(np.median(np.diff(b))) if len(b) >= 2 else None
    acc = []
    if period:
        for a, depth in all_acc:
            if abs(_nearest(b, a)[0]) <= period:
                acc.append((a, depth))
    times = [a for a, _ in acc]
    hist = [0] * PHASE_BINS
    offsets = []
    for a in times:
        j = int(np.searchsorted(b, a, side="right")) - 1
        if 0 <= j < len(b) - 1:
            ph = (a - b[j]) / (b[j + 1] - b[j])
            if 0 <= ph < 1:
                hist[min(PHASE_BINS - 1, int(ph * PHASE_BINS))] += 1
        d, c = _nearest(b, a)
        local = (b[min(c + 1, len(b) - 1)] - b[max(c - 1, 0)]) / max(1, min(c + 1, len(b) - 1) - max(c - 1, 0))
        if abs(d) < 0.25 * local:
            offsets.append(d)
    on, off = bas(times, b), bas(times, half_beats(b))
    dance_s = (b[-1] - b[0]) if len(b) >= 2 else 0.0
    return {
        "what": "accents = local minima of the mean |dq/dt| of the arms and head (Gaussian sigma "
                f"{smooth_s * 1000:.0f} ms, rise >= {min_depth} rad/s on both sides), within a beat period of a beat; "
                f"BAS = mean over accents of exp(-d^2/2 sigma^2), sigma {SIGMA_S * 1000:.0f} ms",
        "beats": int(len(b)),
        "accents": int(len(times)),
        "accents_per_beat": round(len(times) / len(b), 3) if len(b) else None,
        "bas_on_beat": None if on is None else round(on, 4),
        "bas_half_beat_off": None if off is None else round(off, 4),
        "bas_ratio": None if not on or not off else round(on / off, 3),
        "median_offset_ms": round(1000 * float(np.median(offsets)), 1) if offsets else None,
        "accents_near_a_beat": len(offsets),
        "phase_bins": PHASE_BINS,
        "phase_histogram": hist,
        "accent_times": [round(a, 4) for a in times],
        "accent_depths": [round(d, 4) for _, d in acc],
        "dance_seconds": round(float(dance_s), 3),
    }


def song_times(log: dict, first_s: float) -> np.ndarray:
    """Song time of every sample: the first goal frame is the daemon's first tick, at song time
    `first_s` (the daemon's `stats.first_s`, negative: the ramp in and the latency before the music);
    in lockstep each frame is one tick of both physics and music."""
    frames = log.get("frames") or []
    t0 = frames[0]["t"] if frames else 0.0
    return np.asarray(log["samples"]["t"], dtype=float) - t0 + first_s


def tracking_lag(log: dict, joints: list[str], min_depth: float = MIN_DEPTH) -> float | None:
    """The servos' lag behind their goals, seconds: the median delay from each accent of the goals
    (as the frames arrived) to the nearest accent of the body within 150 ms after it."""
    frames = log.get("frames") or []
    if len(frames) < 10:
        return None
    tf = np.array([f["t"] for f in frames], dtype=float)
    ticks_per_rad = 4096 / (2 * math.pi)
    g = np.array([[(f["goals"].get(n, 2048) - 2048) / ticks_per_rad for n in joints] for f in frames], dtype=float)
    ts = np.asarray(log["samples"]["t"], dtype=float)
    qd = log["samples"]["q_rad"]
    q = np.stack([np.asarray(qd[n], dtype=float) for n in joints], axis=1)
    goal_acc = np.array([a for a, _ in find_accents(tf, joint_speed(tf, g), min_depth)])
    body_acc = np.array([a for a, _ in find_accents(ts, joint_speed(ts, q), min_depth)])
    if not len(goal_acc) or not len(body_acc):
        return None
    d = []
    for a in goal_acc:
        j = int(np.searchsorted(body_acc, a))
        if j < len(body_acc) and body_acc[j] - a <= 0.15:
            d.append(body_acc[j] - a)
    return float(np.median(d)) if d else None


def from_log(log: dict, beats: list[float], first_s: float, min_depth: float = MIN_DEPTH) -> dict:
    """`measure` on a simulator log (lockstep), with the music's start from the daemon's report."""
    names = log["joints"]
    use = performed_joints(log["summary"]["robot"], names)
    t = song_times(log, first_s)
    qd = log["samples"]["q_rad"]
    q = np.stack([np.asarray(qd[n], dtype=float) for n in use], axis=1) if len(t) else np.zeros((0, len(use)))
    out = measure(t, q, beats, min_depth)
    out["joints"] = use
    lag = tracking_lag(log, use, min_depth)
    out["tracking_lag_ms"] = None if lag is None else round(1000 * lag, 1)
    out["music_start_sim_s"] = round(float((log.get("frames") or [{"t": 0.0}])[0]["t"] - first_s), 6)
    return out


def describe(p: dict) -> str:
    """One line for people."""
    def f(x, fmt="{:.2f}"):
        return "n/a" if x is None else fmt.format(x)

    return (f"performed: {p['accents']} accents on {p['beats']} beats ({f(p['accents_per_beat'])} per beat), "
            f"BAS on the beat {f(p['bas_on_beat'])}, half a beat off {f(p['bas_half_beat_off'])} "
            f"(ratio {f(p['bas_ratio'])}), median offset {f(p['median_offset_ms'], '{:+.0f}')} ms "
            f"({p['accents_near_a_beat']} near a beat), phases {p['phase_histogram']}, "
            f"servo lag behind the goals {f(p.get('tracking_lag_ms'), '{:.0f}')} ms")
