"""`python -m sim bench-perform`: the dance as performed, measured on the reference OP3 in lockstep.

    python3 -m sim bench-perform [--model ../shared/models/robotis_op3] [--seconds 40] [--out sim/out/perf]
                                 [--songs 150-7,120-4] [--libraries shipped,salsa] [--danced PATH]

Renders the benchmark's songs (a small seeded drum-and-bass synthesizer: kick, snare, hi-hat and a
bass note on every beat, with their exact beats written beside them), then for every song × motion
library runs `python -m sim dance` (the daemon planning from the song file, its own beat tracking
included, and dancing the simulated robot in lockstep) and prints one Markdown table row each:
performed BAS on the beat and half a beat off, median accent offset, accents per beat, and the
plan's own matched beats, coverage and BAS from the daemon's report. The songs are made for the
benchmark only: nothing in the project is tuned on them.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SR = 22050

# name -> (bpm, beats per bar, kick beats, snare beats (1-based), seconds, seed)
SONGS = {
    "150-7": (150.0, 7, (1, 3, 5), (2, 4, 6, 7), 40.0, 7),
    "120-4": (120.0, 4, (1, 3), (2, 4), 40.0, 12),
}
LIBRARIES = {
    "shipped": [],
    "salsa": ["--library", str(REPO.parent / "shared/data/motion/cmu-salsa"), "--fps", "60"],
}


def render_song(name: str, out_dir: Path) -> tuple[Path, Path]:
    """Writes OUT/NAME.wav (22.05 kHz mono 16-bit) and OUT/NAME.beats (time<TAB>beat_in_bar)."""
    bpm, meter, kicks, snares, seconds, seed = SONGS[name]
    rng = np.random.default_rng(seed)
    n = int(seconds * SR)
    y = np.zeros(n)
    beat = 60.0 / bpm
    lead = 0.5

    def add(t0: float, x: np.ndarray) -> None:
        i = int(round(t0 * SR))
        if i >= n:
            return
        m = min(len(x), n - i)
        y[i : i + m] += x[:m]

    def env(length_s: float, decay_s: float) -> np.ndarray:
        t = np.arange(int(length_s * SR)) / SR
        return np.exp(-t / decay_s)

    def kick(gain: float) -> np.ndarray:
        t = np.arange(int(0.35 * SR)) / SR
        f = 50 + 90 * np.exp(-t / 0.04)
        return gain * np.sin(2 * math.pi * np.cumsum(f) / SR) * env(0.35, 0.12)

    def snare(gain: float) -> np.ndarray:
        e = env(0.2, 0.05)
        noise = rng.standard_normal(len(e))
        noise = noise - np.convolve(noise, np.ones(4) / 4, mode="same")  # a crude high-pass
        t = np.arange(len(e)) / SR
        return gain * (0.7 * noise + 0.5 * np.sin(2 * math.pi * 190 * t)) * e

    def hat(gain: float) -> np.ndarray:
        e = env(0.05, 0.012)
        noise = rng.standard_normal(len(e))
        return gain * np.diff(noise, prepend=0.0) * e

    def bass(note_hz: float, length_s: float, gain: float) -> np.ndarray:
        t = np.arange(int(length_s * SR)) / SR
        return gain * np.tanh(2 * np.sin(2 * math.pi * note_hz * t)) * np.exp(-t / (0.6 * length_s)) * np.minimum(1, t / 0.005)

    roots = [55.0, 55.0, 65.41, 49.0]  # A, A, C, G (per bar)
    beats = []
    k = 0
    while True:
        t = lead + k * beat
        if t > seconds - 0.5:
            break
        pos = k % meter + 1
        bar = k // meter
        beats.append((t, pos))
        if pos in kicks:
            add(t, kick(0.9 if pos == 1 else 0.7))
        if pos in snares:
            add(t, snare(0.45))
        add(t, hat(0.12))
        add(t + beat / 2, hat(0.08))
        add(t, bass(roots[bar % len(roots)] * (2 if pos == meter else 1), 0.9 * beat, 0.25))
        k += 1
    y /= max(1e-9, np.abs(y).max()) / 0.8
    out_dir.mkdir(parents=True, exist_ok=True)
    wav, bfile = out_dir / f"{name}.wav", out_dir / f"{name}.beats"
    with wave.open(str(wav), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(SR)
        w.writeframes((y * 32767).astype("<i2").tobytes())
    lines = [f"# {name}: {bpm:g} BPM, {meter}/4, rendered by python -m sim bench-perform (seed {seed})"]
    lines += [f"{t:.4f}\t{pos}" for t, pos in beats]
    bfile.write_text("\n".join(lines) + "\n")
    return wav, bfile


def run_one(song: Path, beats: Path, library: str, out: Path, model: str | None, danced: str | None, extra: list[str]) -> dict:
    log = out / f"{song.stem}-{library}.json"
    cmd = [sys.executable, "-m", "sim", "dance", "--log", str(log), "--beats", str(beats)]
    if model:
        cmd += ["--model", model]
    if danced:
        cmd += ["--danced", danced]
    cmd += ["--", "--song", str(song), "--cache-dir", str(out / "cache"), *LIBRARIES[library], *extra]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr[-2000:]}")
    doc = json.loads(log.read_text())
    report = json.loads(log.with_name(log.stem + ".report.json").read_text())
    return {"log": str(log), "perf": doc["performance"], "summary": doc["summary"], "report": report}


def plan_metrics(song: Path, library: str, out: Path, danced: str, extra: list[str]) -> dict:
    cmd = [danced, "plan", "--song", str(song), "--robot", str(REPO / "robots/humanoid.toml"), "--json",
           *LIBRARIES[library], *extra]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr[-2000:]}")
    return json.loads(r.stdout)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim bench-perform", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default=str(REPO.parent / "shared/models/robotis_op3"),
                   help="the simulated body (default the reference OP3; 'project' for sim/models/humanoid.xml)")
    p.add_argument("--out", default="sim/out/perf")
    p.add_argument("--songs", default=",".join(SONGS))
    p.add_argument("--libraries", default=",".join(LIBRARIES))
    p.add_argument("--danced", default=None)
    p.add_argument("danced_args", nargs="*", help="more arguments for danced (after --)")
    a = p.parse_args(argv)
    out = REPO / a.out
    model = None if a.model == "project" else a.model
    if model and not Path(model).exists():
        print(f"sim bench-perform: {model} is missing: using the project's humanoid model", file=sys.stderr)
        model = None
    danced = a.danced or str(REPO / "target/release/danced")
    rows = []
    print("| song | library | BAS on the beat | BAS half a beat off | ratio | median offset | accents per beat "
          "| phases (8 bins) | plan: matched beats | plan: coverage | plan BAS | plan s | fell |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in a.songs.split(","):
        wav, beats = render_song(s, out / "songs")
        for lib in a.libraries.split(","):
            r = run_one(wav, beats, lib, out, model, a.danced, a.danced_args)
            plan = plan_metrics(wav, lib, out, danced, a.danced_args)
            m = {k: v for k, v in plan.items() if not isinstance(v, (list, dict))}
            pf = r["perf"]
            bpm, meter = SONGS[s][0], SONGS[s][1]
            fmt = lambda x, f="{:.2f}": "n/a" if x is None else f.format(x)  # noqa: E731
            print(f"| {bpm:g} BPM {meter}/4 | {lib} | {fmt(pf['bas_on_beat'])} | {fmt(pf['bas_half_beat_off'])} | "
                  f"{fmt(pf['bas_ratio'])} | {fmt(pf['median_offset_ms'], '{:+.0f} ms')} | {fmt(pf['accents_per_beat'])} | "
                  f"{pf['phase_histogram']} | {fmt(m.get('matched_beats'), '{}')}/{fmt(m.get('song_beats'), '{}')} | "
                  f"{fmt(m.get('coverage_fraction'))} | {fmt(m.get('beat_alignment_score'))} | {fmt(m.get('elapsed_s'), '{:.1f}')} | "
                  f"{r['summary']['fell']} |", flush=True)
            rows.append({"song": s, "library": lib, "performance": pf, "plan_metrics": m})
    (out / "bench-perform.json").write_text(json.dumps(rows, indent=1))
    return 0
