"""`python -m sim`: run the simulated robot on a pty, check a run's log, render a log to a GIF/MP4.

    python -m sim --robot humanoid|arm --link PATH --clock wall|lockstep --log run.json [options]
    python -m sim check run.json [--max-p95-rad X] [--min-frames N] [--allow-fall] [--quiet]
    python -m sim render run.json OUT.gif|OUT.mp4|OUT.png [--fps N] [--size WxH] [--at SECONDS]
    python -m sim dance [--robot R] [--render OUT.mp4] -- DANCED_ARGS   # danced on the simulated robot
    python -m sim demo [--robot R] [--render OUT.gif]    # a built-in pose sequence, no daemon needed
    python -m sim gate [--library DIR] [--model DIR] [--perturb P]  # each figure's leg mode (the legs' gate)
    python -m sim bench [--robot R] [--seconds 60]       # lockstep speed, driven by the official SDK
    python -m sim bench-perform [--set generated] [--jobs 2]  # the dance as performed, song x library table
    python -m sim lag [--model DIR] [--perturb P] [--out FILE]  # the servos' tracking lag (danced calibrate --tracking)
    python -m sim sag [--model DIR] [--perturb P] [--out FILE]  # the stance leg's sag (danced calibrate --sag)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from .bus import by_id
from .check import check
from .faults import Faults, FaultSpecError, parse_hw_error, parse_silent, parse_stall
from .perturb import PerturbSpecError, add_flags, from_args
from .robots import ROBOTS, ModelError, RobotFileError, default_robot_file, load_robot_file, resolve_model


def _run_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sim", description="A MuJoCo robot that answers on a pseudo-terminal as its servos would.")
    p.add_argument("--robot", required=True, choices=sorted(ROBOTS), help="which simulated robot")
    p.add_argument("--link", required=True, help="path of the symlink to the pty (the daemon's --port)")
    p.add_argument("--clock", choices=("lockstep", "wall"), default="lockstep", help="lockstep: one physics tick per goal frame; wall: real time")
    p.add_argument("--log", help="write the run's log (JSON) here")
    p.add_argument("--model", help="MJCF model (file, or a directory with scene*.xml) to simulate instead of the project's, "
                   "e.g. ../shared/models/robotis_op3 (the reference OP3): same joint names, one actuator each")
    p.add_argument("--robot-file", help="robot description for joint limits and tick rate (default robots/ROBOT.toml if present)")
    p.add_argument("--tick-hz", type=float, help="ticks per second (default: the robot file's tick_hz, else 100)")
    p.add_argument("--duration", type=float, help="stop after this many simulated seconds")
    p.add_argument("--frames", type=int, help="stop after this many goal frames")
    p.add_argument("--idle-exit", type=float, help="stop when the host has sent nothing for this many seconds after its first frame")
    p.add_argument("--drop", type=float, default=0.0, help="share of replies to drop (0..1)")
    p.add_argument("--corrupt", type=float, default=0.0, help="share of replies with one byte corrupted (0..1)")
    p.add_argument("--stall", action="append", default=[], metavar="AT:SECONDS", help="at simulated time AT, answer nothing for SECONDS of wall time")
    p.add_argument("--silent", action="append", default=[], metavar="ID[:FROM[:UNTIL]]", help="servo ID does not answer (from/until simulated seconds)")
    p.add_argument("--hw-error", action="append", default=[], metavar="ID:AT[:BITS]",
                   help="at simulated time AT servo ID raises hardware error BITS (default 0x20, overload) and lets go")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault generator")
    p.add_argument("--strict-baud", action="store_true", help="a servo answers only at the line speed its baud register says")
    p.add_argument("--servo-baud", type=int, help="set every servo's baud register to this rate at start (implies --strict-baud)")
    p.add_argument("--return-delay-us", type=int, help="set every servo's return delay register at start (2 us units)")
    p.add_argument("--factory", action="store_true",
                   help="every servo as it leaves the factory: id 1, the model's factory baud rate (XM430 57600, "
                        "STS3215 1000000; implies --strict-baud) and a 500 us return delay")
    p.add_argument("--only", metavar="JOINT[,JOINT...]", help="only these joints' servos are on the bus; the others never answer")
    p.add_argument("--register", action="append", default=[], metavar="JOINT:NAME=VALUE",
                   help="set one register of a joint's servo at start, by its control-table name (e.g. "
                        "l_knee:return_delay_time=250); after --factory, --servo-baud and --return-delay-us")
    p.add_argument("--horn-offset", action="append", default=[], metavar="JOINT:TICKS",
                   help="the joint's horn is mounted TICKS off: its servo's position registers read TICKS more than the joint's angle")
    p.add_argument("--jig", choices=("rest", "zero"),
                   help="while a joint's torque is off it is held at the robot file's rest_rad (rest) or at 0 rad (zero), "
                        "as hands or a stand hold a robot being calibrated")
    p.add_argument("--reply-hold-ms", type=float, default=0.0, help="hold every reply this long, as a USB adapter's latency timer does")
    add_flags(p)
    p.add_argument("--render", help="after the run, render it to OUT.gif or OUT.mp4 (offscreen, CPU)")
    p.add_argument("--render-fps", type=int, default=25)
    p.add_argument("--render-size", default="480x360")
    p.add_argument("--nice", type=int, default=-10,
                   help="scheduling niceness to ask for (default -10, granted to root): real servos answer within "
                        "a millisecond, and a host's reply deadline is short; 0 leaves it alone")
    p.add_argument("--quiet", action="store_true")
    return p


def _joint_value(spec: str, flag: str, sep: str = ":") -> tuple[str, str]:
    joint, found, value = spec.partition(sep)
    if not found or not joint or not value:
        raise ValueError(f"{flag} {spec!r}: expected JOINT{sep}VALUE")
    return joint, value


def parse_horn_offset(spec: str) -> tuple[str, int]:
    """`JOINT:TICKS` of `--horn-offset`."""
    joint, v = _joint_value(spec, "--horn-offset")
    try:
        return joint, int(v)
    except ValueError:
        raise ValueError(f"--horn-offset {spec!r}: TICKS {v!r} is not a whole number") from None


def parse_register(spec: str) -> tuple[str, str, int]:
    """`JOINT:NAME=VALUE` of `--register`."""
    joint, rest = _joint_value(spec, "--register")
    name, found, v = rest.partition("=")
    if not found or not name:
        raise ValueError(f"--register {spec!r}: expected JOINT:NAME=VALUE")
    try:
        return joint, name, int(v, 0)
    except ValueError:
        raise ValueError(f"--register {spec!r}: VALUE {v!r} is not a whole number") from None


def jig_pose(which: str | None, names: list[str], rfile) -> dict[str, float]:
    """The angle the jig holds each joint at: the robot file's rest pose, or zero."""
    if which is None:
        return {}
    if which == "zero":
        return {n: 0.0 for n in names}
    if rfile is None:
        raise ValueError("--jig rest: no robot file to take the rest pose from (give --robot-file)")
    missing = [n for n in names if n not in rfile.rest]
    if missing:
        raise ValueError(f"--jig rest: {rfile.path} has no rest_rad for {', '.join(missing)}")
    return {n: rfile.rest[n] for n in names}


def configure_servos(sim, strict_baud=False, servo_baud=None, return_delay_us=None, *, factory=False, registers=()) -> None:
    """The servos' set-up registers at start (EEPROM kept): as they leave the factory, or as they left
    their last owner, then the registers set one by one. Only the wired servos are on the bus."""
    for s in sim.servos:
        t = s.table
        if factory:
            t.set("id", 1)
            t.set("baud_rate", s.model.bauds.index(s.model.factory_baud))
            t.set("return_delay_time", s.model.factory_return_delay)
        if servo_baud is not None:
            if servo_baud not in s.model.bauds:
                raise ValueError(f"--servo-baud {servo_baud}: expected one of {list(s.model.bauds)}")
            t.set("baud_rate", s.model.bauds.index(servo_baud))
        if return_delay_us is not None:
            if not 0 <= return_delay_us <= 508:
                raise ValueError(f"--return-delay-us {return_delay_us}: expected 0..508")
            t.set("return_delay_time", return_delay_us // 2)
    by_joint = {s.joint: s for s in sim.servos}
    for joint, name, value in registers:
        s = by_joint.get(joint)
        if s is None:
            raise ValueError(f"--register {joint}:{name}: the {sim.spec.name} has no joint {joint!r}")
        r = s.model.by_name.get(name)
        if r is None:
            raise ValueError(f"--register {joint}:{name}: the {s.model.name} has no register {name!r} "
                             f"(registers: {', '.join(x.name for x in s.model.registers)})")
        lo, hi = (-(1 << (8 * r.size - 1)), (1 << (8 * r.size - 1)) - 1) if r.signed else (0, (1 << (8 * r.size)) - 1)
        if not lo <= value <= hi:
            raise ValueError(f"--register {joint}:{name}={value}: expected {lo}..{hi} ({r.size} bytes)")
        s.table.set(name, value)
    for s in sim.servos:
        s.table.save_eeprom()
    sim.bus.servos = by_id(sim.wired)
    sim.bus.strict_baud = strict_baud or servo_baud is not None or factory


def run(argv) -> int:
    a = _run_parser().parse_args(argv)
    from .server import LinkError, PtyLink, serve
    from .simulation import Simulation

    spec = ROBOTS[a.robot]
    try:
        faults = Faults(a.drop, a.corrupt, [parse_stall(s) for s in a.stall], [parse_silent(s) for s in a.silent], a.seed,
                        hw_errors=[parse_hw_error(s) for s in a.hw_error])
        rpath = Path(a.robot_file) if a.robot_file else default_robot_file(spec)
        rfile = load_robot_file(rpath, spec) if rpath else None
        model = resolve_model(a.model, spec) if a.model else None
        perturbation = from_args(a.perturb, a.gain, a.mass, a.friction, a.latency_ticks)
        wired = {n.strip() for n in a.only.split(",") if n.strip()} if a.only is not None else None
        horn = dict(parse_horn_offset(h) for h in a.horn_offset)
        registers = [parse_register(r) for r in a.register]
        jig = jig_pose(a.jig, [n for n, _ in spec.joints], rfile)
    except (FaultSpecError, RobotFileError, PerturbSpecError, ModelError, ValueError) as e:
        print(f"sim: {e}", file=sys.stderr)
        return 2
    hz = a.tick_hz or (rfile.tick_hz if rfile and rfile.tick_hz else 100.0)
    try:
        sim = Simulation(spec, a.clock, hz, rfile, faults, model=model, perturbation=perturbation,
                         wired=wired, horn_ticks=horn, jig=jig)
        configure_servos(sim, a.strict_baud, a.servo_baud, a.return_delay_us, factory=a.factory, registers=registers)
        link = PtyLink(a.link)
    except (ValueError, LinkError) as e:
        print(f"sim: {e}", file=sys.stderr)
        return 2

    if a.nice:
        try:  # best effort: without the right to, the simulator runs at the niceness it was given
            os.setpriority(os.PRIO_PROCESS, 0, a.nice)
        except OSError:
            pass

    def ready(lk):
        if not a.quiet:
            lim = f"limits from {rfile.path}" if rfile else "no robot file: limits not checked"
            print(f"sim: {spec.name} ({spec.protocol}{', model ' + str(model) if model else ''}, {len(sim.bus.servos)} servos) on {lk.device}, linked at {lk.path}; "
                  f"clock {a.clock} at {hz:g} Hz; {lim}", file=sys.stderr, flush=True)

    t0, c0 = time.monotonic(), time.process_time()
    try:
        why = serve(sim, link, a.duration, a.frames, a.idle_exit, ready, hold_s=a.reply_hold_ms / 1000.0)
    finally:
        link.close()
    wall = time.monotonic() - t0
    log = sim.log()
    log["summary"]["stopped_because"] = why
    log["summary"]["wall_seconds_total"] = round(wall, 3)
    log["summary"]["cpu_seconds_serving"] = round(time.process_time() - c0, 3)
    s = log["summary"]
    if a.log:
        Path(a.log).parent.mkdir(parents=True, exist_ok=True)
        Path(a.log).write_text(json.dumps(log, separators=(",", ":")))
    if not a.quiet:
        p95 = s["tracking"]["p95_rad"]
        print(f"sim: stopped ({why}): {s['frames_received']} frames, {s['sim_seconds']:.2f} s simulated in {wall:.2f} s wall, "
              f"{s['protocol_errors']} protocol errors, tracking p95 {p95 if p95 is None else round(p95, 4)} rad, "
              f"fell: {s['fell']}, goals outside limits: {s['limits']['goals_outside']}", file=sys.stderr)
    if a.render:
        from .render import render_log

        w, h = (int(x) for x in a.render_size.lower().split("x"))
        render_log(log, a.render, fps=a.render_fps, width=w, height=h)
        if not a.quiet:
            print(f"sim: rendered {a.render}", file=sys.stderr)
    return 0


def render(argv) -> int:
    p = argparse.ArgumentParser(prog="python -m sim render", description="Render a run's log offscreen to a GIF or MP4 (or a PNG still).")
    p.add_argument("log")
    p.add_argument("out")
    p.add_argument("--fps", type=int, default=25)
    p.add_argument("--size", default="480x360")
    p.add_argument("--at", type=float, help="a PNG still of the moment AT seconds (OUT must end in .png)")
    a = p.parse_args(argv)
    from .render import render_log

    w, h = (int(x) for x in a.size.lower().split("x"))
    render_log(json.loads(Path(a.log).read_text()), a.out, fps=a.fps, width=w, height=h, at=a.at)
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "check":
        return check(argv[1:])
    if argv and argv[0] == "render":
        return render(argv[1:])
    if argv and argv[0] == "dance":
        from .dance import main as dance

        return dance(argv[1:])
    if argv and argv[0] == "demo":
        from .demo import main as demo

        return demo(argv[1:])
    if argv and argv[0] == "bench-perform":
        from .bench_perform import main as bench_perform

        return bench_perform(argv[1:])
    if argv and argv[0] == "lag":
        from .lag import main as lag

        return lag(argv[1:])
    if argv and argv[0] == "sag":
        from .lag import main as lag

        return lag(argv[1:], sag=True)
    if argv and argv[0] == "gate":
        from .gate import main as gate

        return gate(argv[1:])
    if argv and argv[0] == "bench":
        from .bench import main as bench

        return bench(argv[1:])
    if argv and argv[0] == "run":
        argv = argv[1:]
    return run(argv)
