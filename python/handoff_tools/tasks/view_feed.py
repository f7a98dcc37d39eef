"""`handoff task run --view`: a trial's frames for the live viewer (sim/view.py's LiveViewer).

The trial calls `on_step` every 0.02 s of sim time; at ~20 Hz of wall time the feed writes a
frame (pelvis pose, joint angles, the planner's last 10-D command, every free object's pose)
to the viewer's pipe, non-blocking, as `handoff sim`'s publisher does. At `image_period_s` it
also renders the head camera with the planner's latest detection drawn and writes it as a PNG
under `image_dir`, whose path the next frame carries: the viewer, possibly in another network
namespace but on the same file system, shows it beside the scene.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from handoff_tools import run_protocol
from handoff_tools.planner.png import encode_png
from handoff_tools.sim.view import FRAME_PERIOD_S, Frame, FramePublisher, encode_frame

IMAGES_KEPT = 3      # the newest few: the viewer may still be reading the one before the last


class TaskViewFeed:
    def __init__(self, fd: int, scene_xml, robot, image_dir: Path, period_s: float = FRAME_PERIOD_S,
                 image_period_s: float = 0.5, clock=time.monotonic) -> None:
        self.publisher = FramePublisher(fd, scene_xml, period_s, clock)
        self.robot = robot
        self.image_dir = Path(image_dir)
        self.image_dir.mkdir(parents=True, exist_ok=True)
        self.period_s, self.image_period_s, self.clock = period_s, image_period_s, clock
        self.next_frame = self.next_image = 0.0
        self.images_written = 0
        self.image_path = ""
        self.mode = run_protocol.POLICY_MODE     # a trial runs under the policy from its first step
        self._layout = None
        self._head = None

    def _resolve(self, model) -> None:
        """Addresses in `model`: the robot's free joint and IMU site, and every other free body."""
        import mujoco

        robot = self.robot
        pelvis = model.body(robot.root_body).id
        imu = model.site(robot.sites.get("imu", "imu_in_pelvis")).id
        root, objects = None, []
        for j in range(model.njnt):
            if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
                continue
            if model.jnt_bodyid[j] == pelvis:
                root = int(model.jnt_qposadr[j])
            else:
                objects.append((model.body(int(model.jnt_bodyid[j])).name, int(model.jnt_qposadr[j])))
        self._layout = (root, imu, tuple(objects))

    def frame(self, obs, data, command) -> Frame:
        import mujoco

        if self._layout is None:
            self._resolve(data.model)
        root, imu, objects = self._layout
        imu_quat = np.zeros(4)
        mujoco.mju_mat2Quat(imu_quat, data.site_xmat[imu])
        poses = np.array([data.qpos[adr:adr + 7] for _, adr in objects]).reshape(-1, 7)
        return Frame(self.publisher.scene_xml, float(obs.t), self.mode, np.asarray(command, float),
                     np.array(data.qpos[root:root + 3]), imu_quat, np.asarray(obs.q, float),
                     tuple(name for name, _ in objects), poses, self.image_path)

    def on_step(self, obs, runner, out=None) -> None:
        now = self.clock()
        if self.publisher.closed or now < self.next_frame:
            return
        self.next_frame = now + self.period_s
        data = obs.data_fn()
        if now >= self.next_image:
            self.next_image = now + self.image_period_s
            self._write_image(data, runner)
        command = out.command if out is not None else (0.0,) * 10
        frame = self.frame(obs, data, command)
        try:
            record = encode_frame(frame)
        except ValueError:            # too many objects for one atomic write: the robot only
            frame.object_names, frame.object_poses = (), np.zeros((0, 7))
            record = encode_frame(frame)
        self.publisher.write(record)

    def _write_image(self, data, runner) -> None:
        from handoff_tools.planner.head_camera import HeadCamera
        from handoff_tools.tasks.render import head_view

        if self._head is None:
            self._head = HeadCamera(data.model)
        path = self.image_dir / f"head_{self.images_written:06d}.png"
        partial = path.with_suffix(".part")
        partial.write_bytes(encode_png(head_view(self._head, data, runner)))
        os.replace(partial, path)     # the viewer never reads half a file
        old = self.image_dir / f"head_{self.images_written - IMAGES_KEPT:06d}.png"
        old.unlink(missing_ok=True)
        self.images_written += 1
        self.image_path = str(path)

    def close(self) -> None:
        """The pipe closed (the viewer then keeps showing the last frame)."""
        self.publisher.close()
        if self._head is not None:
            self._head.close()
            self._head = None
