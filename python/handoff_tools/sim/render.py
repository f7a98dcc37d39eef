"""Render PNG frames of a logged run by replaying robot states into a MuJoCo model.

robot_state_t carries the ground-truth pelvis position (base_pos) and the IMU site's
world orientation (imu_quat); the pelvis orientation is the IMU orientation composed
with the inverse of the IMU site's fixed rotation in the pelvis. Offscreen rendering
runs CPU-only through OSMesa, so the GL env vars are set before mujoco is imported.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from handoff_tools.geometry import quat_conj, quat_mul
from handoff_tools.robot.config import RobotConfig
from handoff_tools.sim.report import Topics


def _setup_offscreen_gl() -> None:
    # Must happen before the first `import mujoco` in this process picks a GL backend.
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


def pelvis_quat_from_imu(imu_quat_world, imu_site_quat_in_pelvis) -> np.ndarray:
    """world_q_pelvis = world_q_imu * (pelvis_q_imu)^-1."""
    q = quat_mul(imu_quat_world, quat_conj(imu_site_quat_in_pelvis))
    return q / np.linalg.norm(q)


def _load_model(scene_xml: Path | None):
    import mujoco

    if scene_xml is not None and Path(scene_xml).is_file():
        return mujoco.MjModel.from_xml_path(str(scene_xml))
    # No scene built: mjlab's bare G1 plus a floor and a light, enough to see the motion.
    from mjlab.asset_zoo.robots.unitree_g1 import g1_constants

    spec = mujoco.MjSpec.from_file(str(g1_constants.G1_XML))
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1], rgba=[0.5, 0.55, 0.6, 1])
    spec.worldbody.add_light(pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    return spec.compile()


def render_log(log_path: str | Path, out_dir: str | Path, robot: RobotConfig, scene_xml: Path | None = None,
               num_frames: int = 6, width: int = 320, height: int = 240, topics: Topics = Topics()) -> list[Path]:
    """Write `num_frames` PNGs evenly spaced over the logged run; returns their paths."""
    _setup_offscreen_gl()
    import lcm
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    from handoff_tools.lcm_types import handoff_lcm

    types = handoff_lcm()
    states = []
    log = lcm.EventLog(str(log_path), "r")
    try:
        for event in log:
            if event.channel == topics.robot_state:
                states.append(types.robot_state_t.decode(event.data))
    finally:
        log.close()
    if not states:
        raise ValueError(f"{log_path}: no robot states to render")

    model = _load_model(scene_xml)
    data = mujoco.MjData(model)
    imu_site = robot.sites.get("imu", "imu_in_pelvis")
    site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, imu_site)
    if site_id < 0:
        raise ValueError(f"scene has no IMU site '{imu_site}'")
    pelvis_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.root_body)
    if model.site_bodyid[site_id] != pelvis_id:
        raise ValueError(f"IMU site '{imu_site}' is not on the root body '{robot.root_body}'")
    imu_in_pelvis = model.site_quat[site_id].copy()
    free_joint = next(j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
                      and model.jnt_bodyid[j] == pelvis_id)
    free_adr = model.jnt_qposadr[free_joint]
    hinge_adr = [model.jnt_qposadr[model.joint(name).id] for name in robot.joint_names]

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    renderer = mujoco.Renderer(model, height=height, width=width)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = 3.0, 135.0, -15.0
    paths = []
    for k, index in enumerate(np.linspace(0, len(states) - 1, num_frames).round().astype(int)):
        msg = states[index]
        data.qpos[free_adr:free_adr + 3] = msg.base_pos
        data.qpos[free_adr + 3:free_adr + 7] = pelvis_quat_from_imu(msg.imu_quat, imu_in_pelvis)
        for adr, q in zip(hinge_adr, msg.q):
            data.qpos[adr] = q
        mujoco.mj_forward(model, data)
        camera.lookat[:] = [msg.base_pos[0], msg.base_pos[1], 0.6]   # follow the robot
        renderer.update_scene(data, camera=camera)
        path = out_dir / f"frame_{k:02d}_t{msg.sim_time:06.2f}.png"
        plt.imsave(path, renderer.render())
        paths.append(path)
    renderer.close()
    return paths
