"""The planner's scene: the sim bridge's G1 scene (sim/scene.py) plus the head camera, and
helpers to put named, coloured objects in it (test scenes; the task scenes will use them).

The base scene is the MJCF `handoff_tools.sim.scene.build_scene` writes; this module only
adds to its spec, so the bridge's robot, actuators and sensors stay as they are.
"""

from __future__ import annotations

from pathlib import Path

from handoff_tools.paths import BUILD_DIR
from handoff_tools.planner.camera import HeadCameraConfig, add_head_camera
from handoff_tools.planner.errors import PlannerConfigError

DEFAULT_BASE_SCENE = BUILD_DIR / "release" / "scene" / "g1_scene.xml"


def load_base_spec(path: str | Path = DEFAULT_BASE_SCENE):
    """The G1 scene MJCF as an `MjSpec` (write it first with `python -m handoff_tools.sim.scene`)."""
    import mujoco

    path = Path(path)
    if not path.is_file():
        raise PlannerConfigError(f"{path}: no base scene (python -m handoff_tools.sim.scene --robot "
                                 "config/robots/g1_29dof.yaml --out PATH)")
    return mujoco.MjSpec.from_file(str(path))


def perception_spec(base_spec, camera: HeadCameraConfig = HeadCameraConfig()):
    """`base_spec` with the head camera on the torso; the spec is changed in place and returned."""
    add_head_camera(base_spec, camera)
    return base_spec


def add_box(spec, name: str, pos, half_size, rgba, mass: float | None = None, yaw: float = 0.0):
    """A box body named `name` (its label for the segmentation detector), turned by `yaw` (rad)
    about the vertical: free when `mass` is given (a graspable object), fixed to the world
    otherwise (a table, a shelf board)."""
    import math

    import mujoco

    if spec.body(name) is not None:
        raise PlannerConfigError(f"scene: a body named '{name}' already exists")
    body = spec.worldbody.add_body(name=name, pos=[float(v) for v in pos],
                                   quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    if mass is not None:
        body.add_freejoint(name=f"{name}_free")
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[float(v) for v in half_size],
                         rgba=[float(v) for v in rgba])
    if mass is not None:
        geom.mass = float(mass)
    return body


def compile_scene(spec, robot_root: str = "pelvis"):
    """Compile `spec` with its keyframes fixed for objects added after them, and return the model.

    A keyframe made before a free body was added (the base scene's `stand`) is padded with
    zeros for the new joint, i.e. the object at the world origin; each such object's slice
    of every keyframe is set to its own initial pose (qpos0), in the spec too, so
    `spec.to_xml()` writes keyframes that keep the objects where they were placed.
    """
    import mujoco

    model = spec.compile()
    robot_tree = model.body_rootid[model.body(robot_root).id]
    slices = [slice(model.jnt_qposadr[j], model.jnt_qposadr[j] + 7) for j in range(model.njnt)
              if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
              and model.body_rootid[model.jnt_bodyid[j]] != robot_tree]
    if not slices or model.nkey == 0:
        return model
    for k, key in enumerate(spec.keys):
        qpos = model.key_qpos[k].copy()
        for adr in slices:
            qpos[adr] = model.qpos0[adr]
        key.qpos = qpos.tolist()
    return spec.compile()
