#!/usr/bin/env bash
# The simulator's checks, run by .ci/test after the Rust suites:
#  1. the simulator's own tests (pytest: protocols on golden bytes, the official SDKs over the pty,
#     faults, models against the reference OP3 in ../shared/models when it is there);
#  2. when the built `danced` has a lockstep clock: the daemon's dry runs on the simulated robots,
#     humanoid (Dynamixel) and arm (Feetech), on the demo song with the default library and on the
#     first 60 s of freedoom/D_DDTBL2 with the salsa library, each checked by `python -m sim check`
#     (every frame arrived, zero protocol errors, never fell, tracking p95 bound, no goal outside the
#     robot file's limits); and one short wall-clock run that must produce timing statistics.
# Environment: DANCED=path (a built danced; default: the debug build), SIM_P95_BOUND (rad),
# SIM_ALL_SONGS=1 (also the first 60 s of every other annotated song in ../shared/data/music).
set -euo pipefail
cd "$(dirname "$0")/.."

OUT=sim/out/ci
rm -rf "$OUT"
mkdir -p "$OUT"

echo "== sim: the simulator's tests"
python3 -m pytest -q -p no:cacheprovider sim/tests

if [ -z "${DANCED:-}" ]; then
  # the debug build `cargo test` already made: the dry runs are bound by the simulator, and the
  # motion analysis it does slower is cached across the runs (--cache-dir below)
  cargo build --locked --bin danced
  DANCED=target/debug/danced
fi
if ! "$DANCED" --help 2>&1 | grep -q lockstep; then
  echo "== sim: $DANCED has no --clock lockstep yet: the dry runs were not run"
  exit 0
fi

# Tracking error bound, radians, for every joint's p95 (see README, "The simulator"): a simulated
# servo moving at speed v trails its goal by v * (damping / kp + 1 tick), 0.22 rad for an XM430 at
# the humanoid file's 4 rad/s, and half as much again through reversals: 0.35 rad. More means goals
# the servo cannot follow (too fast for its motor, or blocked by the body).
P95_BOUND="${SIM_P95_BOUND:-0.35}"
FFMPEG="$(python3 -c 'import imageio_ffmpeg; print(imageio_ffmpeg.get_ffmpeg_exe())')"
SHARED=../shared/data
failed=()

# trim SRC to SECONDS (0 = whole) into a mono WAV at DST; prints its duration in seconds
to_wav() {
  local src=$1 dst=$2 seconds=$3
  if [ "$seconds" = 0 ]; then "$FFMPEG" -v error -y -i "$src" -ac 1 "$dst"
  else "$FFMPEG" -v error -y -t "$seconds" -i "$src" -ac 1 "$dst"; fi
  python3 -c 'import sys, wave; w = wave.open(sys.argv[1]); print(w.getnframes() / w.getframerate())' "$dst"
}

# dry_run NAME ROBOT SONG_WAV SECONDS CLOCK [danced args...]
dry_run() {
  local name=$1 robot=$2 song=$3 seconds=$4 clock=$5
  shift 5
  local link="$OUT/$name.tty" log="$OUT/$name.json" rc=0
  echo "== sim: dry run $name: $robot, $clock, $(basename "$song") (${seconds} s) $*"
  python3 -m sim --robot "$robot" --link "$link" --clock "$clock" --log "$log" \
    --robot-file "robots/$robot.toml" 2> "$OUT/$name.sim.stderr" &
  local sim_pid=$!
  for _ in $(seq 400); do [ -L "$link" ] && break; sleep 0.05; done
  if [ ! -L "$link" ]; then
    echo "sim: FAIL $name: the simulator did not start: $(tail -3 "$OUT/$name.sim.stderr")"
    kill "$sim_pid" 2>/dev/null || true
    failed+=("$name")
    return
  fi
  "$DANCED" --robot "robots/$robot.toml" --song "$song" --port "$link" --clock "$clock" --json \
    --cache-dir "$OUT/cache" "$@" > "$OUT/$name.report.json" 2> "$OUT/$name.stderr" || rc=$?
  kill -TERM "$sim_pid" 2>/dev/null || true
  wait "$sim_pid" || true
  tail -1 "$OUT/$name.sim.stderr"
  if [ "$rc" != 0 ]; then
    echo "sim: FAIL $name: danced exited with $rc: $(tail -3 "$OUT/$name.stderr")"
    failed+=("$name")
    return
  fi
  # the daemon's own report: what it sent, its bus errors, its timing statistics
  local sent
  if ! sent=$(python3 - "$OUT/$name.report.json" "$seconds" "$clock" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
st = r["stats"]
bad = []
if r.get("outcome") != "finished":
    bad.append(f"outcome {r.get('outcome')!r}, expected 'finished'")
if st["bus_errors"]:
    bad.append(f"the daemon saw {st['bus_errors']} bus errors")
# Lockstep cannot skip a tick; on the wall clock a skipped tick is the machine stalling the process
# (a timing figure, reported, with a bound only against a broken clock: 1% of the ticks).
ticks_allowed = 0 if sys.argv[3] == "lockstep" else 0.01 * st["ticks"]
if st["skipped_ticks"] > ticks_allowed or st["skipped_goals"]:
    bad.append(f"the daemon skipped {st['skipped_ticks']} ticks and {st['skipped_goals']} goals")
elif st["skipped_ticks"]:
    print(f"sim: note: {st['skipped_ticks']} ticks skipped on the wall clock (the machine stalled)", file=sys.stderr)
if st["last_s"] < float(sys.argv[2]) - 0.05:
    bad.append(f"the dance ended at {st['last_s']} s, the song lasts {sys.argv[2]} s")
if sys.argv[3] == "wall" and not all(k in st for k in ("jitter_p50_ms", "jitter_p99_ms", "jitter_max_ms", "late_ticks")):
    bad.append("no timing statistics in the daemon's report")
for b in bad:
    print(f"sim: FAIL: {b}", file=sys.stderr)
print(st["frames_sent"])
sys.exit(1 if bad else 0)
PY
  ); then
    failed+=("$name")
    return
  fi
  local extra=()
  [ "$clock" = wall ] && extra+=(--require-timing)
  if ! python3 -m sim check "$log" --expect-frames "$sent" --max-p95-rad "$P95_BOUND" --require-limits "${extra[@]}"; then
    failed+=("$name")
  fi
}

demo_src=""
for f in config/songs/demo.wav config/songs/demo.ogg config/songs/demo.flac config/songs/demo.mp3; do
  [ -f "$f" ] && demo_src=$f && break
done
if [ -n "$demo_src" ]; then
  demo_s=$(to_wav "$demo_src" "$OUT/demo.wav" 0)
  short_s=$(to_wav "$demo_src" "$OUT/demo-8s.wav" 8)
  for robot in humanoid arm; do
    dry_run "$robot-demo" "$robot" "$OUT/demo.wav" "$demo_s" lockstep
  done
  dry_run "humanoid-demo-wall" humanoid "$OUT/demo-8s.wav" "$short_s" wall
else
  echo "sim: FAIL: no demo song in config/songs/"
  failed+=("demo-song")
fi

if [ -d "$SHARED" ]; then
  salsa_s=$(to_wav "$SHARED/music/freedoom/D_DDTBL2_FluidR3.ogg" "$OUT/D_DDTBL2-60s.wav" 60)
  for robot in humanoid arm; do
    dry_run "$robot-ddtbl2-salsa" "$robot" "$OUT/D_DDTBL2-60s.wav" "$salsa_s" lockstep \
      --library "$SHARED/motion/cmu-salsa" --fps 60
  done
  if [ "${SIM_ALL_SONGS:-}" = 1 ]; then
    # the target: the humanoid stays up for the first 60 s of every annotated song that has audio
    for src in "$SHARED"/music/freedoom/D_MESSAG_FluidR3.ogg "$SHARED"/music/freedoom/D_RUNNIN_FluidR3.ogg \
      "$SHARED"/music/planetblupi/music004_FluidR3_first60s.ogg "$SHARED"/music/planetblupi/music004_official_first60s.ogg; do
      base=$(basename "$src" .ogg)
      s=$(to_wav "$src" "$OUT/$base-60s.wav" 60)
      dry_run "humanoid-$base-salsa" humanoid "$OUT/$base-60s.wav" "$s" lockstep \
        --library "$SHARED/motion/cmu-salsa" --fps 60
    done
  fi
elif [ "${CI:-}" = true ]; then
  echo "sim: FAIL: $SHARED is missing under CI: the salsa dry runs cannot run"
  failed+=("shared-data")
else
  echo "== sim: $SHARED not found: the salsa dry runs were not run"
fi

if [ ${#failed[@]} -gt 0 ]; then
  echo "sim: dry runs failed: ${failed[*]} (logs in $OUT)"
  exit 1
fi
echo "sim: all dry runs passed (logs in $OUT)"
