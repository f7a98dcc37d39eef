"""Rendering the head camera off-screen: one RGB-D(-segmentation) frame per perception tick.

Needs a GL backend; on machines without a GPU set MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa
before mujoco is imported (Debian libosmesa6). Measured on the project's CPU at 320x240:
RGB ~270 ms, depth ~35 ms per frame, so a frame costs well under the 10 s period of the
paper's 0.1 Hz perception. Close the camera (or use `with`): OSMesa prints a traceback at
interpreter exit for a renderer left open.

Depth is MuJoCo's linearised z-buffer: the distance along the camera's optical axis (-z),
not along the ray; outside the configured range (ZED-M 0.1-15 m) it is NaN.
Segmentation is the geom id per pixel (-1: nothing, or not a geom).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handoff_tools.planner.camera import HeadCameraConfig, Intrinsics
from handoff_tools.planner.errors import PerceptionError


@dataclass(frozen=True)
class CameraFrame:
    rgb: np.ndarray | None               # [H, W, 3] uint8
    depth: np.ndarray                    # [H, W] float, metres along the optical axis, NaN = no depth
    segmentation: np.ndarray | None      # [H, W] int32 geom ids, -1 = none
    intrinsics: Intrinsics
    pelvis_from_camera: np.ndarray       # 4x4 at capture time (camera -> torso -> pelvis)


def camera_id(model, name: str) -> int:
    try:
        return model.camera(name).id
    except KeyError:
        raise PerceptionError(f"the scene has no camera '{name}' (add it with planner.scene.perception_spec)") from None


class HeadCamera:
    def __init__(self, model, config: HeadCameraConfig = HeadCameraConfig()):
        import mujoco

        self.config = config
        self.intrinsics = Intrinsics.from_config(config)
        self._mujoco = mujoco
        self._renderer = None
        self._camera = camera_id(model, config.name)
        try:
            self._renderer = mujoco.Renderer(model, height=config.height, width=config.width)
        except Exception as exc:   # no GL context: the backend names itself in the message
            raise PerceptionError(f"cannot render the head camera off-screen ({exc}); on a machine without a "
                                  "GPU set MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa") from None

    def capture(self, data, pelvis_from_camera: np.ndarray, *, rgb: bool = True,
                segmentation: bool = False) -> CameraFrame:
        """Render the current `data` from the head camera; the caller supplies the camera's pose in the
        pelvis frame from the measured joints (kinematics.CameraChain), as on the real robot."""
        renderer = self._renderer
        renderer.update_scene(data, camera=self._camera)
        image = renderer.render().copy() if rgb else None
        renderer.enable_depth_rendering()
        depth = renderer.render().astype(float)
        renderer.disable_depth_rendering()
        depth[(depth < self.config.min_depth_m) | (depth > self.config.max_depth_m)] = np.nan
        seg = None
        if segmentation:
            renderer.enable_segmentation_rendering()
            raw = renderer.render()
            renderer.disable_segmentation_rendering()
            seg = np.where(raw[..., 1] == int(self._mujoco.mjtObj.mjOBJ_GEOM), raw[..., 0], -1).astype(np.int32)
        return CameraFrame(image, depth, seg, self.intrinsics, np.asarray(pelvis_from_camera, float))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "HeadCamera":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
