"""Offscreen rendering of a log (MuJoCo on the CPU through Mesa's EGL or OSMesa)."""

from PIL import Image

from sim import dynamixel as dx
from sim.render import render_log
from sim.robots import HUMANOID
from sim.simulation import Simulation


def short_log(frames=30):
    sim = Simulation(HUMANOID, "lockstep", 100.0)
    for i in range(1, 21):
        sim.bus.feed(dx.encode(i, dx.WRITE, bytes([64, 0, 1])))
    for k in range(frames):
        goal = 2048 + 10 * k
        sim.bus.feed(dx.encode(0xFE, dx.SYNC_WRITE, bytes([116, 0, 4, 0]) + bytes([19]) + goal.to_bytes(4, "little")))
    return sim.log()


def test_render_still_and_gif(tmp_path):
    log = short_log()
    png, gif = tmp_path / "still.png", tmp_path / "run.gif"
    assert render_log(log, png, width=160, height=120, at=0.1) == 1
    img = Image.open(png)
    assert img.size == (160, 120)
    lo, hi = img.convert("L").getextrema()
    assert hi - lo > 50  # a picture, not a blank frame
    n = render_log(log, gif, fps=50, width=160, height=120)
    assert n == 15  # 0.3 s of samples at 50 pictures per second
    assert Image.open(gif).n_frames == n
