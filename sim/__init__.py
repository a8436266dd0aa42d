"""The danced simulator: a MuJoCo robot answering on a pseudo-terminal as its servos would.

Offscreen rendering uses Mesa's EGL on the CPU unless MUJOCO_GL says otherwise (osmesa works too).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
