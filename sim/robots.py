"""The simulated robots: which body, which bus, which servo id drives which joint; limits from `robots/*.toml`."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .servo import STS3215, XM430_W350, ServoModel

MODELS_DIR = Path(__file__).resolve().parent / "models"
REPO_ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class RobotSpec:
    name: str
    xml: Path
    protocol: str  # "dynamixel" | "feetech"
    servo: ServoModel
    joints: tuple[tuple[str, int], ...]  # (joint name, servo id), in id order
    floating: bool  # a free-standing body that can fall


HUMANOID = RobotSpec(
    name="humanoid",
    xml=MODELS_DIR / "humanoid.xml",
    protocol="dynamixel",
    servo=XM430_W350,
    floating=True,
    joints=tuple(
        (n, i + 1)
        for i, n in enumerate(
            "r_sho_pitch l_sho_pitch r_sho_roll l_sho_roll r_el l_el r_hip_yaw l_hip_yaw r_hip_roll l_hip_roll "
            "r_hip_pitch l_hip_pitch r_knee l_knee r_ank_pitch l_ank_pitch r_ank_roll l_ank_roll head_pan head_tilt".split()
        )
    ),
)

ARM = RobotSpec(
    name="arm",
    xml=MODELS_DIR / "arm.xml",
    protocol="feetech",
    servo=STS3215,
    floating=False,
    joints=tuple((n, i + 1) for i, n in enumerate("shoulder_pan shoulder_lift elbow_flex wrist_flex wrist_roll gripper".split())),
)

ROBOTS = {r.name: r for r in (HUMANOID, ARM)}


class ModelError(Exception):
    """A `--model` that cannot be used: names the path and what was expected."""


def resolve_model(path: str | Path, spec: RobotSpec) -> Path:
    """The MJCF file to simulate `spec` with: `path` itself, or in a directory its `scene*.xml`
    (the reference OP3's `scene_phys.xml`: the body on a floor). The model must have every joint of
    the robot, each driven by one actuator."""
    p = Path(path)
    if p.is_dir():
        cands = sorted(p.glob("scene*.xml")) or sorted(p.glob("*.xml"))
        if not cands:
            raise ModelError(f"{p}: no MJCF (*.xml) file in the directory")
        p = cands[0]
    if not p.is_file():
        raise ModelError(f"{p}: no such model file (expected an MJCF .xml file or a directory holding one)")
    import mujoco

    from .body import actuator_of

    try:
        m = mujoco.MjModel.from_xml_path(str(p))
    except ValueError as e:
        raise ModelError(f"{p}: MuJoCo cannot load it: {e}") from e
    for n, _ in spec.joints:
        try:
            actuator_of(m, n)
        except KeyError as e:
            raise ModelError(f"{p}: joint {n} of the {spec.name}: {e.args[0] if e.args else 'missing'}") from e
    return p


class RobotFileError(Exception):
    """A robot file that cannot be used: names the file, the field and what was expected."""


@dataclass
class RobotFile:
    """What the simulator takes from a robot description: joint limits, rest pose and the control rate."""

    path: Path
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)  # joint -> (min_rad, max_rad)
    ids: dict[str, int] = field(default_factory=dict)
    rest: dict[str, float] = field(default_factory=dict)  # joint -> rest_rad
    tick_hz: float | None = None
    notes: list[str] = field(default_factory=list)


def _angle(j: dict, key: str, path: Path, where: str):
    """`min_rad`/`max_rad`, or `min_deg`/`max_deg`; None when neither is given."""
    for suffix, scale in (("_rad", 1.0), ("_deg", math.pi / 180.0), ("", 1.0)):
        k = key + suffix
        if k in j:
            v = j[k]
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise RobotFileError(f"{path}: {where}.{k}: expected a number, got {v!r}")
            return float(v) * scale
    return None


def load_robot_file(path: str | Path, spec: RobotSpec | None = None) -> RobotFile:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as e:
        raise RobotFileError(f"{path}: cannot read: {e.strerror}") from e
    except tomllib.TOMLDecodeError as e:
        raise RobotFileError(f"{path}: not valid TOML: {e}") from e
    rf = RobotFile(path)
    hz = doc.get("tick_hz", doc.get("robot", {}).get("tick_hz") if isinstance(doc.get("robot"), dict) else None)
    if hz is not None:
        if not isinstance(hz, (int, float)) or isinstance(hz, bool) or not hz > 0:
            raise RobotFileError(f"{path}: tick_hz: expected a positive number, got {hz!r}")
        rf.tick_hz = float(hz)
    joints = doc.get("joints", doc.get("joint"))
    if joints is None:
        raise RobotFileError(f"{path}: no [[joints]] tables: expected one per servo with name, id, min_rad, max_rad")
    if isinstance(joints, dict):  # [joints.NAME] tables
        joints = [dict(v, name=k) for k, v in joints.items()]
    for n, j in enumerate(joints):
        where = f"joints[{n}]"
        if not isinstance(j, dict) or not isinstance(j.get("name"), str):
            raise RobotFileError(f"{path}: {where}.name: expected a string")
        name = j["name"]
        lo, hi = _angle(j, "min", path, where), _angle(j, "max", path, where)
        if lo is not None and hi is not None:
            if not lo < hi:
                raise RobotFileError(f"{path}: {where} ({name}): min {lo} is not below max {hi}")
            rf.limits[name] = (lo, hi)
        rest = _angle(j, "rest", path, where)
        if rest is not None:
            rf.rest[name] = rest
        if isinstance(j.get("id"), int):
            rf.ids[name] = j["id"]
        for k in ("direction", "zero_offset_ticks"):
            if k in j and j[k] not in ({"direction": 1, "zero_offset_ticks": 0}[k],):
                rf.notes.append(f"{name}: {k} = {j[k]} (the simulated servo has direction 1, its horn as --horn-offset says)")
    if spec is not None:
        ours = dict(spec.joints)
        for name, i in rf.ids.items():
            if name not in ours:
                rf.notes.append(f"joint {name} (id {i}) is not on the simulated {spec.name}")
            elif ours[name] != i:
                rf.notes.append(f"joint {name}: id {i} in the file, {ours[name]} on the simulated {spec.name}")
    return rf


def default_robot_file(spec: RobotSpec) -> Path | None:
    p = REPO_ROOT / "robots" / f"{spec.name}.toml"
    return p if p.exists() else None
