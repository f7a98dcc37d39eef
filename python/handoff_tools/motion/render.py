"""Offscreen frames and time plots of a canonical clip.

Frames: MuJoCo's renderer on mjlab's G1 MJCF plus a floor and a light (added with MjSpec, the
raw XML has neither); needs an offscreen GL: `MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa`
(Debian `libosmesa6`) on machines without a GPU; `render_frames` sets them when unset.
Plots: root height and CoM margin h over time (before/after filtering when given).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from handoff_tools.motion.clip import Clip


def _scene_model():
    import mujoco

    from handoff_tools.motion.kinematics import g1_mjcf_path

    spec = mujoco.MjSpec.from_file(str(g1_mjcf_path()))
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[6, 6, 0.1], rgba=[0.75, 0.78, 0.8, 1])
    spec.worldbody.add_light(pos=[0, -1, 4], dir=[0, 0.2, -1], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_light(pos=[2, 2, 3], dir=[-0.5, -0.5, -1], diffuse=[0.4, 0.4, 0.4])
    return spec.compile()


def qpos_for(model, clip: Clip, t: int, joint_names) -> np.ndarray:
    """MuJoCo qpos of frame t (joints mapped by name, free joint first)."""
    q = np.zeros(model.nq)
    q[:3] = clip.root_pos[t]
    q[3:7] = clip.root_quat[t]
    for i, n in enumerate(joint_names):
        q[model.jnt_qposadr[model.joint(n).id]] = clip.joint_pos[t, i]
    return q


def render_frames(clip: Clip, out_dir, frames=None, count: int = 4, width: int = 320, height: int = 240,
                  prefix: str = "frame") -> list[Path]:
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    import mujoco
    from PIL import Image

    from handoff_tools.motion.kinematics import default_kinematics

    names = default_kinematics().joint_names
    model = _scene_model()
    data = mujoco.MjData(model)
    if frames is None:
        frames = np.linspace(0, clip.num_frames - 1, count).round().astype(int)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cam = mujoco.MjvCamera()
    cam.distance, cam.azimuth, cam.elevation = 2.6, 135.0, -15.0
    paths = []
    with mujoco.Renderer(model, height=height, width=width) as r:
        for t in frames:
            data.qpos[:] = qpos_for(model, clip, int(t), names)
            mujoco.mj_forward(model, data)
            cam.lookat[:] = [clip.root_pos[t, 0], clip.root_pos[t, 1], 0.55]
            r.update_scene(data, cam)
            p = out_dir / f"{prefix}_{int(t):04d}.png"
            Image.fromarray(r.render()).save(p, optimize=True)
            paths.append(p)
    return paths


def plot_clip(path, fps, root_z, h_before, h_after=None, h_tgt=None, squat_height=None, segments=(),
              title=""):
    """Two panels: CoM margin h and root height over time, the filter's thresholds and the
    squat segments it works on marked. Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(len(root_z)) / fps
    fig, (a0, a1) = plt.subplots(2, 1, sharex=True, figsize=(9, 4.6))
    a0.plot(t, h_before, label="h before filter" if h_after is not None else "h")
    if h_after is not None:
        a0.plot(t, h_after, label="h after filter")
    if h_tgt is not None:
        a0.axhline(h_tgt, color="k", ls="--", lw=0.8, label=f"h_tgt = {h_tgt:g} m (target margin)")
    a0.axhline(0.0, color="r", ls=":", lw=0.8, label="h = 0 (CoM over the support-box edge)")
    a0.set_ylabel("CoM margin h [m]")
    a1.plot(t, root_z, label="root height")
    if squat_height is not None:
        a1.axhline(squat_height, color="k", ls="--", lw=0.8,
                   label=f"squat height {squat_height:g} m (filtered below)")
    a1.set_ylabel("root height [m]")
    a1.set_xlabel("time [s]")
    for k, (s, e) in enumerate(segments):
        for ax in (a0, a1):
            ax.axvspan(s / fps, e / fps, color="orange", alpha=0.15, label="squat segment" if k == 0 else None)
    # Beside the axes, not over the curves.
    for ax in (a0, a1):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80, bbox_inches="tight")
    plt.close(fig)
    return Path(path)
