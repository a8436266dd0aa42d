"""Pictures of a run: replay a log's sampled body poses offscreen (MuJoCo on the CPU) into a GIF, MP4 or PNG.

The replay is kinematic: each picture sets the body to the pose the log recorded at that moment,
so rendering never disturbs the run that it shows.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from .robots import ROBOTS


def _pose_at(log: dict, k: int, body, names) -> None:
    s = log["samples"]
    d = body.data
    if body.floating and s.get("base_pos"):
        d.qpos[0:3] = s["base_pos"][k]
        d.qpos[3:7] = s["base_quat"][k]
    for j, n in enumerate(names):
        d.qpos[body.qadr[j]] = s["q_rad"][n][k]
    mujoco.mj_forward(body.model, d)


def render_log(log: dict, out: str | Path, fps: int = 25, width: int = 480, height: int = 360, at: float | None = None) -> int:
    """Render the log to `out` (.gif, .mp4 or, with `at`, .png); returns the number of pictures."""
    from .body import Body

    out = Path(out)
    spec = ROBOTS[log["summary"]["robot"]]
    names = log["joints"]
    model = log["summary"].get("model")
    if model and Path(model).is_file() and Path(model) != spec.xml:
        from .body import keyframe_pose

        body = Body(model, names, stand=keyframe_pose(spec.xml, names))
    else:
        body = Body(spec.xml, names)
    t = np.asarray(log["samples"]["t"], dtype=float)
    if len(t) == 0:
        raise ValueError("the log has no samples: the run never started")
    if at is not None:
        times = [at]
    else:
        times = np.arange(t[0], t[-1] + 1e-9, 1.0 / fps)
    width = min(width, body.model.vis.global_.offwidth)
    height = min(height, body.model.vis.global_.offheight)
    renderer = mujoco.Renderer(body.model, height, width)
    frames = []
    try:
        for tt in times:
            k = int(min(len(t) - 1, np.searchsorted(t, tt)))
            _pose_at(log, k, body, names)
            renderer.update_scene(body.data, camera="track")
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    if suffix == ".png" or (at is not None):
        from PIL import Image

        Image.fromarray(frames[0]).save(out)
    elif suffix == ".gif":
        from PIL import Image

        imgs = [Image.fromarray(f) for f in frames]
        imgs[0].save(out, save_all=True, append_images=imgs[1:], duration=int(round(1000 / fps)), loop=0, optimize=False)
    elif suffix == ".mp4":
        import imageio.v2 as imageio

        with imageio.get_writer(out, fps=fps, codec="libx264", quality=7, macro_block_size=8) as w:
            for f in frames:
                w.append_data(f)
    else:
        raise ValueError(f"{out}: expected a .gif, .mp4 or .png file")
    return len(frames)
