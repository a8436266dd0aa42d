"""Perturbations a real robot brings: servo gain, link masses, floor friction, extra latency.

A `Perturbation` is applied once to a `Body` (gain, mass, friction) and delays goal frames by whole
ticks (`Delay`). The named sets (`SETS`) are the ones the legs are measured under:

    python -m sim --robot humanoid --perturb soft ...          # a named set
    python -m sim --robot humanoid --gain 0.7 --mass 1.1 --friction 0.6 --latency-ticks 2 ...
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import mujoco


class PerturbSpecError(ValueError):
    """A perturbation outside what the simulator models: names the flag and the range expected."""


@dataclass(frozen=True)
class Perturbation:
    gain: float = 1.0  # factor on every servo's position gain (kp)
    mass: float = 1.0  # factor on every link's mass and inertia
    friction: float | None = None  # sliding friction of every floor contact (None: the model's own)
    latency_ticks: int = 0  # goal frames applied this many ticks late

    @property
    def any(self) -> bool:
        return self.gain != 1.0 or self.mass != 1.0 or self.friction is not None or self.latency_ticks != 0

    def validate(self) -> "Perturbation":
        if not 0.5 <= self.gain <= 1.5:
            raise PerturbSpecError(f"--gain {self.gain}: expected a factor in [0.5, 1.5] (a servo's P gain +-50%)")
        if not 0.8 <= self.mass <= 1.2:
            raise PerturbSpecError(f"--mass {self.mass}: expected a factor in [0.8, 1.2]")
        if self.friction is not None and not 0.2 <= self.friction <= 2.0:
            raise PerturbSpecError(f"--friction {self.friction}: expected a sliding friction coefficient in [0.2, 2.0]")
        if not 0 <= self.latency_ticks <= 10:
            raise PerturbSpecError(f"--latency-ticks {self.latency_ticks}: expected 0 to 10 ticks")
        return self

    def describe(self) -> dict:
        return {"gain": self.gain, "mass": self.mass, "friction": self.friction, "latency_ticks": self.latency_ticks}

    def apply(self, body) -> None:
        """Scales the body's model in place (before the first step)."""
        if not self.any:
            return
        m = body.model
        if self.gain != 1.0:
            body._gain[:] *= self.gain
            body._bias[:, 1] *= self.gain  # position actuator: bias = -kp * q
            for k, a in enumerate(body.act):
                if body.torque[k]:
                    m.actuator_gainprm[a, 0] = body._gain[a]
                    m.actuator_biasprm[a, :3] = body._bias[a]
        if self.mass != 1.0:
            m.body_mass[:] *= self.mass
            m.body_inertia[:] *= self.mass
        if self.friction is not None:
            m.geom_friction[:, 0] = self.friction
        if self.mass != 1.0:
            mujoco.mj_setConst(m, body.data)
        mujoco.mj_forward(m, body.data)


# Three sets spanning the ranges a real OP3 brings (a weak or strong servo batch, a heavier or lighter
# build, a slippery or grippy floor, one or two ticks of extra bus/servo delay).
SETS = {
    "soft": Perturbation(gain=0.7, mass=1.1, friction=0.6, latency_ticks=2),
    "stiff": Perturbation(gain=1.3, mass=0.9, friction=1.0, latency_ticks=1),
    "mixed": Perturbation(gain=0.8, mass=1.05, friction=0.8, latency_ticks=1),
}


def from_args(preset: str | None, gain, mass, friction, latency_ticks) -> Perturbation:
    """A named set, with any single flag given overriding its field."""
    if preset is not None and preset not in SETS:
        raise PerturbSpecError(f"--perturb {preset!r}: expected one of {', '.join(sorted(SETS))}")
    base = SETS[preset] if preset else Perturbation()
    p = Perturbation(
        gain=base.gain if gain is None else float(gain),
        mass=base.mass if mass is None else float(mass),
        friction=base.friction if friction is None else float(friction),
        latency_ticks=base.latency_ticks if latency_ticks is None else int(latency_ticks),
    )
    return p.validate()


class Delay:
    """Holds goal frames back by `ticks` frames: `push(goals)` returns the frame due now (or None)."""

    def __init__(self, ticks: int):
        self.ticks = ticks
        self.queue: deque = deque()

    def push(self, goals):
        if self.ticks == 0:
            return goals
        self.queue.append(goals)
        if len(self.queue) > self.ticks:
            return self.queue.popleft()
        return None


def add_flags(p) -> None:
    """The perturbation flags of `python -m sim` (and `python -m sim dance`, which passes them on)."""
    p.add_argument("--perturb", choices=sorted(SETS), help="a named set of perturbations: " + "; ".join(
        f"{k}: gain {v.gain:g}, mass {v.mass:g}, friction {v.friction:g}, {v.latency_ticks} ticks late" for k, v in sorted(SETS.items())))
    p.add_argument("--gain", type=float, help="factor on every servo's position gain (0.7 = 30%% weaker)")
    p.add_argument("--mass", type=float, help="factor on every link's mass and inertia")
    p.add_argument("--friction", type=float, help="sliding friction of every contact (the feet on the floor)")
    p.add_argument("--latency-ticks", type=int, help="goal frames take effect this many ticks late")


def flags_of(a) -> list[str]:
    """The flags of `add_flags` that were given, as arguments again."""
    out = []
    for k in ("perturb", "gain", "mass", "friction", "latency_ticks"):
        v = getattr(a, k)
        if v is not None:
            out += ["--" + k.replace("_", "-"), str(v)]
    return out
