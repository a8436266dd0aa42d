#!/usr/bin/env python3
"""Beat times from two peer trackers, for `examples/beat_bench.rs` to score beside danced's own.

    python3 tools/beat_peers.py [--cache DIR] [--check] FILE...

- essentia: `RhythmExtractor2013(method="multifeature")` on the file loaded mono at 44.1 kHz
  (the committee of Zapata, Davies & Gomez, "Multi-feature beat tracking", 2014).
- librosa: `beat.beat_track` with its defaults on the file loaded mono at 22.05 kHz
  (Ellis, "Beat tracking by dynamic programming", 2007).

Prints one JSON document on stdout:
`{"versions": {...}, "files": {FILE: {"essentia": {"beats": [...], "bpm": x, "seconds": t},
"librosa": {...}}}}` where `seconds` is the wall time the peer took. A peer that fails on a file
gives `{"error": "..."}` for it instead. Results are cached by the SHA-256 of the file's bytes and
the peer's version under DIR (default `target/beat_peers`), so a rerun on the same audio is cheap.

`--check` prints what is missing (one line) and exits 1 when a module cannot be imported, 0 when
both are available.
"""

import hashlib
import json
import os
import sys
import time


def versions():
    out = {}
    missing = []
    try:
        import essentia  # noqa: F401

        out["essentia"] = essentia.__version__
    except Exception as e:  # pragma: no cover - depends on the machine
        missing.append(f"essentia ({e.__class__.__name__}: {e})")
    try:
        import librosa

        out["librosa"] = librosa.__version__
    except Exception as e:  # pragma: no cover
        missing.append(f"librosa ({e.__class__.__name__}: {e})")
    return out, missing


def run_essentia(path):
    import essentia.standard as es

    audio = es.MonoLoader(filename=path, sampleRate=44100)()
    bpm, beats, _conf, _est, _intervals = es.RhythmExtractor2013(method="multifeature")(audio)
    return {"beats": [float(b) for b in beats], "bpm": float(bpm)}


def run_librosa(path):
    import librosa

    y, sr = librosa.load(path, sr=22050, mono=True)
    tempo, frames = librosa.beat.beat_track(y=y, sr=sr)
    times = librosa.frames_to_time(frames, sr=sr)
    try:
        bpm = float(tempo)
    except TypeError:
        bpm = float(tempo[0])
    return {"beats": [float(t) for t in times], "bpm": bpm}


PEERS = {"essentia": run_essentia, "librosa": run_librosa}


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def main(argv):
    cache = "target/beat_peers"
    check = False
    files = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--cache":
            cache = argv[i + 1]
            i += 2
            continue
        if a == "--check":
            check = True
        else:
            files.append(a)
        i += 1
    vers, missing = versions()
    if check:
        if missing:
            print("missing python modules: " + "; ".join(missing))
            return 1
        print("essentia " + vers["essentia"] + ", librosa " + vers["librosa"])
        return 0
    os.makedirs(cache, exist_ok=True)
    out = {"versions": vers, "files": {}}
    for path in files:
        digest = sha256(path)
        per = {}
        for name, fn in PEERS.items():
            if name not in vers:
                per[name] = {"error": f"{name} is not installed"}
                continue
            key = os.path.join(cache, f"{digest}.{name}-{vers[name]}.json")
            if os.path.exists(key):
                with open(key) as f:
                    per[name] = json.load(f)
                continue
            t0 = time.perf_counter()
            try:
                r = fn(path)
                r["seconds"] = time.perf_counter() - t0
            except Exception as e:  # a peer's failure on one file is data, not a crash
                r = {"error": f"{e.__class__.__name__}: {e}"}
            per[name] = r
            if "error" not in r:
                tmp = key + ".tmp"
                with open(tmp, "w") as f:
                    json.dump(r, f)
                os.replace(tmp, key)
        out["files"][path] = per
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
