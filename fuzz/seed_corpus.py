#!/usr/bin/env python3
"""Writes the seed corpus fuzz/corpus/<target>/ from the repository's own files (and, when present,
../shared/data). Run from the repository root: `python3 fuzz/seed_corpus.py`. The corpus is
git-ignored; nothing from ../shared is committed."""
import glob, json, os, struct

C = "fuzz/corpus"


def put(t, name, data):
    d = os.path.join(C, t)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def read(p):
    with open(p, "rb") as f:
        return f.read()


# bvh: the test fixtures (head) and the first library clips cut to three frames.
for f in glob.glob("tests/fixtures/mocap/*.bvh"):
    put("bvh", os.path.basename(f), read(f)[:6000])
for f in sorted(glob.glob("config/library/*.bvh"))[:6]:
    txt = read(f).decode()
    i = txt.find("MOTION")
    lines = txt[i:].split("\n")
    if len(lines) > 1 and lines[1].startswith("Frames"):
        lines[1] = "Frames: 3"
    put("bvh", os.path.basename(f), txt[:i] + "\n".join(lines[:6]) + "\n")

# audio_decode: the demo song's head, a tiny valid WAV, heads of shared OGG/MP3/FLAC files.
wav = read("config/songs/demo.wav")
put("audio_decode", "demo_head.wav", wav[:4096])
put("audio_decode", "demo_head_small.wav", wav[:512])
data = b"".join(struct.pack("<h", 3000 * ((i // 20) % 2 * 2 - 1)) for i in range(800))
hdr = b"RIFF" + struct.pack("<I", 36 + len(data)) + b"WAVEfmt "
hdr += struct.pack("<IHHIIHH", 16, 1, 1, 8000, 16000, 2, 16) + b"data" + struct.pack("<I", len(data))
put("audio_decode", "tiny.wav", hdr + data)
for f in sorted(glob.glob("../shared/data/music/**/*", recursive=True)):
    ext = f.rsplit(".", 1)[-1].lower()
    if os.path.isfile(f) and ext in ("ogg", "mp3", "flac"):
        if not os.path.exists(os.path.join(C, "audio_decode", "head." + ext)):
            put("audio_decode", "head." + ext, read(f)[:4096])

# audio_beats_file: the demo annotation and a few shared ones (heads).
put("audio_beats_file", "demo.beats", read("config/songs/demo.beats")[:2000])
for f in sorted(glob.glob("../shared/data/**/*.beats", recursive=True))[:3]:
    put("audio_beats_file", os.path.basename(f), read(f)[:2000])

# robot: every robot file and test fixture.
for f in glob.glob("tests/fixtures/robots/*.toml") + glob.glob("robots/*.toml"):
    put("robot", os.path.basename(f), read(f))

# routine: the shipped routines and a few edge cases.
for f in glob.glob("config/routines/*.toml"):
    put("routine", os.path.basename(f), read(f))
put("routine", "fps.toml", 'name="x"\nsong="demo.wav"\nlibrary="library"\nalgorithm="greedy"\nfps=30.0\n')
put("routine", "escape.toml", 'song="../danced.toml"\nlibrary="/"\n')

# control_line: one request of each kind and some malformed ones.
for i, line in enumerate([
    '{"id":1,"cmd":"play","routine":"demo"}', '{"id":"a","cmd":"stop"}', '{"cmd":"estop"}',
    '{"id":null,"cmd":"status"}', '{"id":[1,2],"cmd":"list"}', '{"id":{"x":1},"cmd":"subscribe"}',
    '{"id":3,"cmd":"dance"}', '{"id":4,"cmd":5}', "[1,2]", '{"id":1e400,"cmd":"play","routine":""}',
    '{"id":"\\u00e9","cmd":"play","routine":"\\ud83d\\ude00"}',
    '{"id":5,"cmd":"play","spec":{"song":"demo.wav","beats":"demo.beats","beat_method":"paper",'
    '"bpm_range":"80-100","library":"library","fps":30,"algorithm":"greedy","seed":3,"legs":"stance"}}',
    '{"id":6,"cmd":"play","spec":{"song":"demo.wav","robot":"robots/arm.toml"}}',
    '{"id":7,"cmd":"play","spec":{"song":5,"tempo":1}}', '{"id":8,"cmd":"play","spec":[]}',
    '{"id":9,"cmd":"play","routine":"demo","spec":{}}', '{"id":10,"cmd":"play","spec":{"fps":1e308}}',
]):
    put("control_line", f"req{i}", line)

# dynamixel, feetech: golden packets (host and servo side), first byte = chunk size - 1.
golden = "../shared/data/protocol/golden-packets.json"
if os.path.exists(golden):
    g = json.load(open(golden))
    for key, t in [("dynamixel_protocol_2", "dynamixel"), ("feetech_sts", "feetech")]:
        for i, e in enumerate(g[key]):
            for fld in ("host_sends", "servo_replies", "sdk_sends_unstuffed"):
                if e.get(fld):
                    for chunk in (0, 3, 255):
                        put(t, f"{i}_{fld}_{chunk}", bytes([chunk]) + bytes.fromhex(e[fld]))

for t in sorted(os.listdir(C)):
    print(t, len(os.listdir(os.path.join(C, t))))
