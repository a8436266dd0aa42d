"""`python -m sim bench-perform`: the dance as performed, measured on the reference OP3 in lockstep.

    python3 -m sim bench-perform [--set bench|generated] [--split tuning|held-out|demo] [--songs A,B]
                                 [--libraries shipped,salsa] [--beats-exact] [--jobs N]
                                 [--model ../shared/models/robotis_op3] [--out sim/out/perf] [--danced PATH]
                                 [-- DANCED ARGS...]
    python3 -m sim bench-perform --print sim/out/perf/bench-perform.json

Renders a set of songs with their exact beats, then for every song × motion library runs `python
-m sim dance` (the daemon planning from the song file, its own beat tracking included unless
`--beats-exact` gives it the exact beats, and dancing the simulated robot in lockstep) and prints
one Markdown table row each: performed BAS on the beat and half a beat off, median accent offset,
accents per beat, the phase histogram, the plan's matched beats, tempo and planning time from the
daemon's report, whether the robot fell, and whether the row meets the goals (BAS on the beat ≥
0.55, ≥ 1.8× BAS half a beat off, median offset within ±20 ms); then one summary line per split.

The sets:
- `bench`: two songs of a small seeded drum-and-bass synthesizer in this file (150 BPM in 7/4,
  120 BPM in 4/4; kick, snare, hi-hat and a bass note on every beat);
- `generated`: twelve songs of the project's song generator (`examples/make_song.rs`, rendered
  with the current generator each run), four for tuning and eight held out, plus the demo song
  (`config/songs/demo.wav`, looked at before, so a split of its own).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import wave
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SR = 22050

GOAL_BAS = 0.55
GOAL_RATIO = 1.8
GOAL_OFFSET_MS = 20.0


@dataclass(frozen=True)
class Song:
    """One song of a set: where it comes from and which split it belongs to."""

    name: str
    split: str  # "tuning", "held-out" or "demo"
    label: str
    seed: int | None = None
    style: dict = field(default_factory=dict)  # a songgen::Style as JSON (make_song --style)
    file: str | None = None  # a song in the repository instead of a rendered one

    def style_json(self) -> str:
        return json.dumps(self.style, separators=(",", ":"))


def _gen(name, split, feel, bpm, seed, to_bpm=None) -> Song:
    style = {"feel": feel, "bpm": bpm, "duration_s": 40}
    if to_bpm is not None:
        style["tempo"] = {"kind": "ramp", "to_bpm": to_bpm}
    tempo = f"{bpm:g}" if to_bpm is None else f"{bpm:g}→{to_bpm:g}"
    word = {"four-on-floor": "four-on-the-floor"}.get(feel, feel)
    return Song(name, split, f"{name} {word} {tempo}", seed, style)


# The bench's own synthesized songs: name -> (bpm, beats per bar, kick beats, snare beats (1-based), seconds, seed)
SONGS = {
    "150-7": (150.0, 7, (1, 3, 5), (2, 4, 6, 7), 40.0, 7),
    "120-4": (120.0, 4, (1, 3), (2, 4), 40.0, 12),
}

SETS: dict[str, list[Song]] = {
    "bench": [Song(n, "bench", f"{v[0]:g} BPM {v[1]}/4") for n, v in SONGS.items()],
    "generated": [
        _gen("t1", "tuning", "rock", 90, 301),
        _gen("t2", "tuning", "four-on-floor", 126, 302),
        _gen("t3", "tuning", "funk", 104, 303),
        _gen("t4", "tuning", "rock", 160, 304),
        _gen("h1", "held-out", "rock", 86, 401),
        _gen("h2", "held-out", "funk", 95, 402),
        _gen("h3", "held-out", "four-on-floor", 100, 403),
        _gen("h4", "held-out", "rock", 112, 404),
        _gen("h5", "held-out", "funk", 122, 405, to_bpm=130),
        _gen("h6", "held-out", "four-on-floor", 134, 406),
        _gen("h7", "held-out", "rock", 148, 407),
        _gen("h8", "held-out", "four-on-floor", 168, 408),
        Song("demo", "demo", "demo (looked at before)", file="config/songs/demo.wav"),
    ],
}
SPLITS = ("tuning", "held-out", "demo", "bench")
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


def make_song_command(song: Song, wav: Path, make_song: str | None) -> list[str]:
    """The command that renders a generated song with `examples/make_song.rs`."""
    args = [str(wav), "--seed", str(song.seed), "--style", song.style_json()]
    if make_song:
        return [make_song, *args]
    return ["cargo", "run", "--release", "--quiet", "--example", "make_song", "--", *args]


def song_files(song: Song, out_dir: Path, make_song: str | None) -> tuple[Path, Path]:
    """The song's audio and exact beats: rendered into OUT (the bench's own songs and the generated
    ones) or the repository's file and the `*.beats` beside it."""
    if song.file:
        wav = REPO / song.file
        return wav, wav.with_suffix(".beats")
    if song.seed is None:
        return render_song(song.name, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    wav = out_dir / f"{song.name}.wav"
    cmd = make_song_command(song, wav, make_song)
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr[-2000:]}")
    return wav, wav.with_suffix(".beats")


def run_one(song: Path, beats: Path, library: str, out: Path, model: str | None, danced: str | None,
            extra: list[str], beats_exact: bool = False) -> dict:
    """One `python -m sim dance` run; the log's performance and summary and the daemon's report.
    A run whose check fails (a fall, say) still gives its row: only a run without a log is an error."""
    log = out / f"{song.stem}-{library}.json"
    report_path = log.with_name(log.stem + ".report.json")
    for p in (log, report_path):
        p.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "sim", "dance", "--log", str(log), "--beats", str(beats)]
    if model:
        cmd += ["--model", model]
    if danced:
        cmd += ["--danced", danced]
    cmd += ["--", "--song", str(song), "--cache-dir", str(out / "cache"), *LIBRARIES[library], *extra]
    if beats_exact:
        cmd += ["--beats", str(beats)]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    doc = None
    if log.is_file() and report_path.is_file():
        doc = json.loads(log.read_text())
    if doc is None or "performance" not in doc:
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr[-2000:]}")
    report = json.loads(report_path.read_text())
    return {"log": str(log), "perf": doc["performance"], "summary": doc["summary"], "report": report,
            "check_rc": r.returncode}


def goals(perf: dict) -> list[str]:
    """The goals a row misses: [] when BAS on the beat ≥ 0.55, ≥ 1.8× half a beat off and the
    median offset within ±20 ms."""
    miss = []
    on, ratio, off = perf.get("bas_on_beat"), perf.get("bas_ratio"), perf.get("median_offset_ms")
    if on is None or on < GOAL_BAS:
        miss.append("BAS")
    if ratio is None or ratio < GOAL_RATIO:
        miss.append("ratio")
    if off is None or abs(off) > GOAL_OFFSET_MS:
        miss.append("offset")
    return miss


HEADER = ("| song | library | BAS on the beat | half a beat off | ratio | median offset | accents per beat "
          "| phases (8 bins) | plan: matched beats | plan: tempo | plan s | fell | goals |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def _fmt(x, f="{:.2f}") -> str:
    return "n/a" if x is None else f.format(x)


def table_row(label: str, library: str, perf: dict, plan: dict, fell: bool) -> str:
    """One Markdown row of the table (HEADER's columns)."""
    miss = goals(perf)
    value = {"BAS": lambda: _fmt(perf.get("bas_on_beat"), "{:.3f}"), "ratio": lambda: _fmt(perf.get("bas_ratio")),
             "offset": lambda: _fmt(perf.get("median_offset_ms"), "{:+.0f} ms").replace("-", "−")}
    verdict = "met" if not miss else "not met (" + ", ".join(f"{m} {value[m]()}" for m in miss) + ")"
    if fell:
        verdict += " (fell)"
    off = perf.get("median_offset_ms")
    off_s = "n/a" if off is None else f"{off:+.0f} ms".replace("-", "−")
    return (f"| {label} | {library} | {_fmt(perf.get('bas_on_beat'))} | {_fmt(perf.get('bas_half_beat_off'))} | "
            f"{_fmt(perf.get('bas_ratio'))} | {off_s} | {_fmt(perf.get('accents_per_beat'))} | "
            f"{perf.get('phase_histogram')} | {_fmt(plan.get('matched_beats'), '{}')}/{_fmt(plan.get('song_beats'), '{}')} | "
            f"{_fmt(plan.get('tempo_bpm'), '{:.0f}')} | {_fmt(plan.get('elapsed_s'), '{:.1f}')} | "
            f"{'yes' if fell else 'no'} | {verdict} |")


def summary_lines(rows: list[dict]) -> list[str]:
    """Per split: how many rows meet the goals, which do not, falls and goals outside the limits."""
    out = []
    for split in SPLITS:
        mine = [r for r in rows if r["split"] == split]
        if not mine:
            continue
        met = [r for r in mine if not goals(r["performance"])]
        libs = sorted({r["library"] for r in mine})
        per_lib = ", ".join(f"{lib} {sum(1 for r in met if r['library'] == lib)} of "
                            f"{sum(1 for r in mine if r['library'] == lib)}" for lib in libs)
        missed = [f"{r['song']} × {r['library']} ({', '.join(goals(r['performance']))})"
                  for r in mine if goals(r["performance"])]
        fell = [f"{r['song']} × {r['library']}" for r in mine if r.get("fell")]
        outside = [f"{r['song']} × {r['library']}" for r in mine if r.get("goals_outside")]
        line = f"{split}: {len(met)} of {len(mine)} rows met ({per_lib})"
        line += "; not met: " + ("; ".join(missed) if missed else "none")
        line += "; fell: " + (", ".join(fell) if fell else "none")
        line += "; goals outside the limits: " + (", ".join(outside) if outside else "none")
        out.append(line + ".")
    return out


def select(set_name: str, split: str | None, names: str | None) -> list[Song]:
    """The songs of a set, optionally one split's or the named ones (in the set's order)."""
    if set_name not in SETS:
        raise ValueError(f"--set: expected one of {', '.join(SETS)}, found {set_name!r}")
    songs = SETS[set_name]
    if split:
        if split not in {s.split for s in songs}:
            raise ValueError(f"--split: set {set_name} has no split {split!r} "
                             f"(it has {', '.join(sorted({s.split for s in songs}))})")
        songs = [s for s in songs if s.split == split]
    if names:
        want = [n.strip() for n in names.split(",") if n.strip()]
        unknown = [n for n in want if n not in {s.name for s in SETS[set_name]}]
        if unknown:
            raise ValueError(f"--songs: {', '.join(unknown)} not in set {set_name} "
                             f"({', '.join(s.name for s in SETS[set_name])})")
        songs = [s for s in songs if s.name in want]
    return songs


def main(argv=None) -> int:
    argv = list(argv or [])
    extra = []
    if "--" in argv:
        k = argv.index("--")
        argv, extra = argv[:k], argv[k + 1 :]
    p = argparse.ArgumentParser(prog="python -m sim bench-perform", description=__doc__.split("\n\n")[0])
    p.add_argument("--set", default="bench", help=f"the songs: {', '.join(SETS)} (default bench)")
    p.add_argument("--split", help="only this split of the set (tuning, held-out, demo)")
    p.add_argument("--songs", help="only these songs of the set, by name (e.g. t1,h5)")
    p.add_argument("--libraries", default=",".join(LIBRARIES))
    p.add_argument("--beats-exact", action="store_true",
                   help="plan on the song's exact beats (danced --beats S.beats) instead of tracking them")
    p.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    p.add_argument("--model", default=str(REPO.parent / "shared/models/robotis_op3"),
                   help="the simulated body (default the reference OP3; 'project' for sim/models/humanoid.xml)")
    p.add_argument("--out", default="sim/out/perf")
    p.add_argument("--danced", default=None)
    p.add_argument("--make-song", default=None,
                   help="the built make_song example (default target/release/examples/make_song, else cargo run)")
    p.add_argument("--print", metavar="JSON", dest="print_json",
                   help="print the table and the summary of a run's bench-perform.json again, running nothing")
    a = p.parse_args(argv)
    if a.print_json:
        saved = json.loads(Path(a.print_json).read_text())
        print(HEADER)
        for r in saved:
            print(table_row(r["label"], r["library"], r["performance"], r["plan_metrics"], r["fell"]))
        print()
        for line in summary_lines(saved):
            print(line)
        return 0
    try:
        songs = select(a.set, a.split, a.songs)
    except ValueError as e:
        p.error(str(e))
    libs = [x.strip() for x in a.libraries.split(",") if x.strip()]
    bad = [x for x in libs if x not in LIBRARIES]
    if bad:
        p.error(f"--libraries: {', '.join(bad)} unknown (expected {', '.join(LIBRARIES)})")
    if a.jobs < 1:
        p.error("--jobs: expected at least 1")
    out = REPO / a.out
    model = None if a.model == "project" else a.model
    if model and not Path(model).exists():
        print(f"sim bench-perform: {model} is missing: using the project's humanoid model", file=sys.stderr)
        model = None
    make_song = a.make_song
    if make_song is None:
        built = REPO / "target/release/examples/make_song"
        make_song = str(built) if built.is_file() else None
    if make_song is None and shutil.which("cargo") is None and any(s.seed is not None for s in songs):
        p.error("no make_song: build it (cargo build --release --example make_song) or pass --make-song")
    files = {s.name: song_files(s, out / "songs", make_song) for s in songs}
    jobs = [(s, lib) for s in songs for lib in libs]

    def work(job):
        s, lib = job
        wav, beats = files[s.name]
        try:
            return run_one(wav, beats, lib, out, model, a.danced, extra, a.beats_exact)
        except (RuntimeError, OSError, ValueError) as e:
            return e

    print(HEADER, flush=True)
    rows = []
    failed = 0
    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        for (s, lib), r in zip(jobs, pool.map(work, jobs)):
            if isinstance(r, Exception):
                print(f"| {s.label} | {lib} | failed: {str(r).splitlines()[-1][:200] if str(r) else r!r} |", flush=True)
                print(f"sim bench-perform: {s.name} x {lib}: {r}", file=sys.stderr)
                failed += 1
                continue
            plan = {k: v for k, v in r["report"].get("plan", {}).items() if not isinstance(v, (list, dict))}
            pf, summ = r["perf"], r["summary"]
            fell = bool(summ.get("fell"))
            print(table_row(s.label, lib, pf, plan, fell), flush=True)
            rows.append({"song": s.name, "label": s.label, "split": s.split, "library": lib, "seed": s.seed,
                         "style": s.style, "beats_exact": a.beats_exact, "performance": pf, "plan_metrics": plan,
                         "fell": fell, "goals_outside": (summ.get("limits") or {}).get("goals_outside"),
                         "check_rc": r["check_rc"], "log": r["log"]})
    print()
    for line in summary_lines(rows):
        print(line)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench-perform.json").write_text(json.dumps(rows, indent=1))
    if failed:
        print(f"sim bench-perform: {failed} of {len(jobs)} runs failed", file=sys.stderr)
    return 1 if failed else 0
