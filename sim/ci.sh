#!/usr/bin/env bash
# The simulator's checks, run by .ci/test after the Rust suites:
#  1. the simulator's own tests (pytest: protocols on golden bytes, the official SDKs over the pty,
#     faults, models against the reference OP3 in ../shared/models when it is there);
#  2. when the built `danced` has a lockstep clock: the daemon's dry runs on the simulated robots,
#     humanoid (Dynamixel) and arm (Feetech), on the demo song with the default library and on the
#     first 60 s of freedoom/D_DDTBL2 with the salsa library, each checked by `python -m sim check`
#     (every frame arrived, zero protocol errors, never fell, tracking p95 bound, no goal outside the
#     robot file's limits); and one short wall-clock run that must produce timing statistics;
#  3. the first robot on the simulator, humanoid and arm: `danced setup` makes a factory-fresh servo
#     alone on the bus its joint (nothing written without a yes), `danced doctor` names exactly the
#     servos with something wrong, and `danced calibrate` on a jig gives back the horn offsets.
# `sim/ci.sh first-robot` runs only step 3.
# Environment: DANCED=path (a built danced; default: the debug build), SIM_P95_BOUND (rad),
# SIM_ALL_SONGS=1 (also the first 60 s of every other annotated song in ../shared/data/music).
set -euo pipefail
cd "$(dirname "$0")/.."
STEP="${1:-all}"

OUT=sim/out/ci
rm -rf "$OUT"
mkdir -p "$OUT"

if [ "$STEP" = all ]; then
  echo "== sim: the simulator's tests"
  python3 -m pytest -q -p no:cacheprovider sim/tests
fi

if [ -z "${DANCED:-}" ]; then
  # the debug build `cargo test` already made: the dry runs are bound by the simulator, and the
  # motion analysis it does slower is cached across the runs (--cache-dir below)
  cargo build --locked --bin danced
  DANCED=target/debug/danced
fi

# sim_start NAME ROBOT [sim args...]: the simulator on $OUT/NAME.tty, its pid in $sim_pid
sim_start() {
  local name=$1 robot=$2
  shift 2
  link="$OUT/$name.tty"
  python3 -m sim --robot "$robot" --link "$link" --robot-file "robots/$robot.toml" --quiet "$@" \
    2> "$OUT/$name.sim.stderr" &
  sim_pid=$!
  for _ in $(seq 400); do [ -L "$link" ] && return 0; sleep 0.05; done
  echo "sim: FAIL $name: the simulator did not start: $(tail -3 "$OUT/$name.sim.stderr")"
  kill "$sim_pid" 2>/dev/null || true
  return 1
}

sim_stop() {
  kill -TERM "$sim_pid" 2>/dev/null || true
  wait "$sim_pid" || true
}

# first_robot ROBOT JOINT ID FACTORY_BAUD SLOW_JOINT BAD_JOINT BAD_REGISTER BAD_CHECK HORN_A HORN_B:
# a new owner's first hour on the simulated ROBOT, in three parts, each with its own simulator.
first_robot() {
  local robot=$1 joint=$2 id=$3 factory_baud=$4 slow=$5 bad=$6 bad_reg=$7 bad_check=$8 horn_a=$9 horn_b=${10}
  local toml="robots/$robot.toml" name rc
  # a. a factory-fresh servo alone on the bus: asked first, then set up
  name="$robot-setup"
  echo "== sim: first robot $name: a factory servo alone on the bus becomes \`$joint\`"
  if sim_start "$name" "$robot" --factory --only "$joint"; then
    local summary
    rc=0
    printf 'n\n' | "$DANCED" setup --robot "$toml" --port "$link" --joint "$joint" \
      > "$OUT/$name.no.stdout" 2> "$OUT/$name.no.stderr" || rc=$?
    if [ "$rc" = 0 ] || ! grep -q "found: id 1 at $factory_baud baud" "$OUT/$name.no.stderr" \
      || ! grep -q "nothing written" "$OUT/$name.no.stderr"; then
      echo "sim: FAIL $name: answered no, setup must find id 1 at $factory_baud baud and write nothing: $(tail -3 "$OUT/$name.no.stderr")"
      failed+=("$name")
    elif ! "$DANCED" setup --robot "$toml" --port "$link" --joint "$joint" --yes \
      > "$OUT/$name.yes.stdout" 2> "$OUT/$name.yes.stderr"; then
      echo "sim: FAIL $name: setup --yes: $(tail -3 "$OUT/$name.yes.stderr")"
      failed+=("$name")
    elif ! grep -q "found: id 1 at $factory_baud baud" "$OUT/$name.yes.stderr"; then
      # the "no" wrote something after all
      echo "sim: FAIL $name: after the no, setup --yes no longer finds id 1 at $factory_baud baud: $(head -2 "$OUT/$name.yes.stderr")"
      failed+=("$name")
    elif ! grep -q "set up: id $id, " "$OUT/$name.yes.stdout"; then
      echo "sim: FAIL $name: setup --yes did not make it id $id: $(cat "$OUT/$name.yes.stdout")"
      failed+=("$name")
    else
      kill -USR1 "$sim_pid"  # power off and on: only what the EEPROM saved is left
      sleep 0.3
      rc=0
      "$DANCED" doctor --robot "$toml" --port "$link" --json --no-audio \
        > "$OUT/$name.doctor.json" 2> "$OUT/$name.doctor.stderr" || rc=$?
      if summary=$(python3 - "$OUT/$name.doctor.json" "$rc" "$joint" "$toml" "$link" <<'PY'
import json, sys, tomllib
findings = json.load(open(sys.argv[1]))["findings"]
rc, joint, link = int(sys.argv[2]), sys.argv[3], sys.argv[5]
names = [j["name"] for j in tomllib.load(open(sys.argv[4], "rb"))["joints"]]
bad = []
if rc != 1:
    bad.append(f"doctor exited with {rc}, expected 1 (the other joints are missing)")
mine = {f["check"]: f for f in findings if f["joint"] == joint}
for check in ("present", "model", "return_delay", "operating_mode", "position_limits", "hardware_error"):
    f = mine.get(check)
    if f is None or f["status"] != "ok":
        bad.append(f"{joint} {check}: {f and f['status']} {f and f['detail']}, expected ok")
for n in names:
    missing = [f for f in findings if f["joint"] == n and f["check"] == "present" and f["status"] == "fail"]
    if n != joint and not missing:
        bad.append(f"{n} is not reported missing")
    elif missing and f"--port {link} " not in (missing[0]["fix"] or ""):
        bad.append(f"{n}: the fix {missing[0]['fix']!r} does not name the port doctor ran on")
for b in bad:
    print(f"sim: FAIL: {b}", file=sys.stderr)
print(f"after a power cycle doctor finds {joint} ok and the {len(names) - 1} other joints missing")
sys.exit(1 if bad else 0)
PY
      ) && "$DANCED" setup --robot "$toml" --port "$link" --joint "$joint" --yes \
          > "$OUT/$name.again.stdout" 2> "$OUT/$name.again.stderr" \
        && grep -q "already set up" "$OUT/$name.again.stderr"; then
        echo "sim: first robot $name: pass: $(tail -1 "$OUT/$name.yes.stdout"); $summary; setup again finds it already set up"
      else
        echo "sim: FAIL $name: after setup, doctor (report in $OUT/$name.doctor.json) or setup again: $(tail -2 "$OUT/$name.again.stderr" 2>/dev/null)"
        failed+=("$name")
      fi
    fi
    sim_stop
  else
    failed+=("$name")
  fi

  # b. everything right but two servos: doctor names those two and no others
  name="$robot-doctor"
  echo "== sim: first robot $name: a slow return delay on \`$slow\`, $bad_reg on \`$bad\`"
  if sim_start "$name" "$robot" --register "$slow:return_delay_time=250" --register "$bad:$bad_reg"; then
    rc=0
    "$DANCED" doctor --robot "$toml" --port "$link" --json --no-audio \
      > "$OUT/$name.json" 2> "$OUT/$name.stderr" || rc=$?
    if python3 - "$OUT/$name.json" "$rc" "$slow" "$bad" "$bad_check" <<'PY'
import json, sys
findings = json.load(open(sys.argv[1]))["findings"]
rc, slow, bad_joint, bad_check = int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
got = {}
for f in findings:
    if f["joint"] is not None and f["status"] != "ok":
        got.setdefault(f["joint"], set()).add(f["check"])
want = {slow: {"return_delay"}, bad_joint: {bad_check}}
bad = []
if got != want:
    bad.append(f"doctor named {got}, expected {want}")
if rc != 1:
    bad.append(f"doctor exited with {rc}, expected 1 ({bad_check} fails)")
for b in bad:
    print(f"sim: FAIL: {b}", file=sys.stderr)
sys.exit(1 if bad else 0)
PY
    then
      echo "sim: first robot $name: pass: doctor names $slow (return_delay) and $bad ($bad_check), no others"
    else
      echo "sim: FAIL $name: (report in $OUT/$name.json)"
      failed+=("$name")
    fi
    sim_stop
  else
    failed+=("$name")
  fi

  # c. held in the rest pose by a jig, two horns off: calibrate gives the offsets back
  name="$robot-calibrate"
  echo "== sim: first robot $name: a jig at rest, horns off by $horn_a and $horn_b"
  if sim_start "$name" "$robot" --jig rest --horn-offset "$horn_a" --horn-offset "$horn_b"; then
    rc=0
    "$DANCED" calibrate --robot "$toml" --port "$link" --pose rest --out "$OUT/$name.toml" --yes --json \
      > "$OUT/$name.json" 2> "$OUT/$name.stderr" || rc=$?
    # the calibrated file, read once more on the same jig, finds nothing left to correct
    [ "$rc" = 0 ] && { "$DANCED" calibrate --robot "$OUT/$name.toml" --port "$link" --pose rest \
      --out "$OUT/$name.again.toml" --yes --json > "$OUT/$name.again.json" 2>> "$OUT/$name.stderr" || rc=$?; }
    if [ "$rc" = 0 ] && python3 - "$OUT/$name.toml" "$OUT/$name.again.json" "$horn_a" "$horn_b" <<'PY'
import json, sys, tomllib
joints = tomllib.load(open(sys.argv[1], "rb"))["joints"]
again = json.load(open(sys.argv[2]))["joints"]
want = dict((h.split(":")[0], int(h.split(":")[1])) for h in sys.argv[3:5])
bad = []
for j in joints:
    got, w = j.get("zero_offset_ticks", 0), want.get(j["name"], 0)
    if abs(got - w) > 1:
        bad.append(f"{j['name']}: zero_offset_ticks {got}, the horn is {w} ticks off")
for o in again:
    if o["new_offset"] != o["old_offset"]:
        bad.append(f"{o['joint']}: calibrated again it moves from {o['old_offset']} to {o['new_offset']}")
for b in bad:
    print(f"sim: FAIL: {b}", file=sys.stderr)
sys.exit(1 if bad else 0)
PY
    then
      echo "sim: first robot $name: pass: zero_offset_ticks $horn_a, $horn_b recovered (within 1 tick), the rest 0; a second calibration changes nothing"
    else
      echo "sim: FAIL $name: calibrate exited with $rc: $(tail -3 "$OUT/$name.stderr")"
      failed+=("$name")
    fi
    sim_stop
  else
    failed+=("$name")
  fi
}

first_robots() {
  first_robot humanoid l_el 6 57600 r_knee head_pan operating_mode=1 operating_mode l_sho_roll:37 r_knee:-55
  first_robot arm elbow_flex 3 1000000 gripper wrist_roll status=32 hardware_error shoulder_lift:37 gripper:-55
}

if [ "$STEP" = first-robot ]; then
  failed=()
  first_robots
  if [ ${#failed[@]} -gt 0 ]; then
    echo "sim: first robot failed: ${failed[*]} (logs in $OUT)"
    exit 1
  fi
  echo "sim: first robot passed (logs in $OUT)"
  exit 0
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
# On the wall clock either process (the daemon sending, the simulator reading and stepping) can run
# up to two ticks late on a shared machine, and a joint at the 4 rad/s speed limit falls 0.04 rad
# further behind its goal per late tick: 0.35 + 0.08 rad. (Measured on the 8-s demo: 0.318 rad on
# l_sho_pitch in lockstep and on an idle machine's wall clock, 0.343-0.351 with a few ms of jitter.)
P95_BOUND_WALL="${SIM_P95_BOUND_WALL:-0.43}"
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
  local extra=() bound=$P95_BOUND
  if [ "$clock" = wall ]; then extra+=(--require-timing); bound=$P95_BOUND_WALL; fi
  if ! python3 -m sim check "$log" --expect-frames "$sent" --max-p95-rad "$bound" --require-limits "${extra[@]}"; then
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

first_robots

if [ ${#failed[@]} -gt 0 ]; then
  echo "sim: dry runs or first robot failed: ${failed[*]} (logs in $OUT)"
  exit 1
fi
echo "sim: all dry runs and the first robot passed (logs in $OUT)"
