"""The camera -> torso -> pelvis chain from the measured joint angles (MuJoCo kinematics).

The real robot reports joint angles, not the camera's pose, so the chain is computed the
same way in sim and on the robot: a private MjData of the robot model with the floating
base at qpos0, the measured joints set, `mj_kinematics` + `mj_camlight`, then the camera pose relative
to the pelvis body. Only the joints between the pelvis and the camera's body (the waist
yaw, roll and pitch for a camera on torso_link) change the result; the others are set for
completeness.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from handoff_tools.planner.errors import PerceptionError
from handoff_tools.planner.head_camera import camera_id


def transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


class CameraChain:
    def __init__(self, model, camera: str, pelvis_body: str = "pelvis"):
        import mujoco

        self._mujoco = mujoco
        self.model = model
        self._data = mujoco.MjData(model)
        self._camera = camera_id(model, camera)
        self._pelvis = model.body(pelvis_body).id
        self._hinges = {model.joint(j).name: model.jnt_qposadr[j] for j in range(model.njnt)
                        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE}
        self._between = self._joints_between(self._pelvis, model.cam_bodyid[self._camera])

    def _joints_between(self, ancestor: int, body: int) -> list[str]:
        names = []
        while body not in (ancestor, 0):
            names += [self.model.joint(j).name for j in range(self.model.njnt) if self.model.jnt_bodyid[j] == body]
            body = self.model.body_parentid[body]
        if body != ancestor:
            raise PerceptionError("the camera is not mounted below the pelvis")
        return names

    @property
    def joints_needed(self) -> list[str]:
        """The joints the chain depends on (the waist joints for the head camera)."""
        return list(self._between)

    def pelvis_from_camera(self, joint_pos: Mapping[str, float]) -> np.ndarray:
        """4x4 pose of the camera frame in the pelvis frame for the measured joint angles."""
        missing = [name for name in self._between if name not in joint_pos]
        if missing:
            raise PerceptionError(f"camera chain: no measured angle for {missing}")
        data = self._data
        data.qpos[:] = self.model.qpos0
        for name, angle in joint_pos.items():
            if name in self._hinges:
                data.qpos[self._hinges[name]] = float(angle)
        self._mujoco.mj_kinematics(self.model, data)
        self._mujoco.mj_camlight(self.model, data)      # camera frames are not part of mj_kinematics
        pelvis = transform(data.xmat[self._pelvis].reshape(3, 3), data.xpos[self._pelvis])
        camera = transform(data.cam_xmat[self._camera].reshape(3, 3), data.cam_xpos[self._camera])
        return np.linalg.inv(pelvis) @ camera


def joint_map(names: Sequence[str], positions: Sequence[float]) -> dict[str, float]:
    """Motor-order joint positions (robot_state_t.q, the robot YAML's order) as name -> angle."""
    if len(names) != len(positions):
        raise PerceptionError(f"{len(positions)} joint positions for {len(names)} joints")
    return {name: float(q) for name, q in zip(names, positions)}
