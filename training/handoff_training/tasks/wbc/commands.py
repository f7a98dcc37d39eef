"""The WBC task's command: per-env clip playback (the reference the policy tracks)."""
from __future__ import annotations

from dataclasses import dataclass, field

import torch

from mjlab.managers.command_manager import CommandTerm, CommandTermCfg

from handoff_training.tasks.wbc.config import KEY_BODIES, WbcTaskCfg
from handoff_training.tasks.wbc.motion import MotionLibrary, load_clips


@dataclass(kw_only=True)
class MotionReferenceCfg(CommandTermCfg):
    entity_name: str = "robot"
    resampling_time_range: tuple[float, float] = (1e9, 1e9)    # only at reset
    task: WbcTaskCfg = field(default_factory=WbcTaskCfg)
    key_bodies: tuple[str, ...] = KEY_BODIES
    # WBC task: a reset starts the robot in the clip's state and the episode ends with the clip.
    # A reference played inside another task (the student's, for the WBC teacher during
    # distillation) leaves the robot alone and replaces a finished clip by a new one.
    reference_state_init: bool = True
    resample_at_end: bool = False

    def build(self, env) -> "MotionReference":
        return MotionReference(self, env)


class MotionReference(CommandTerm):
    """Per-env clip playback; reset = random clip, random start frame, reference-state init."""
    cfg: MotionReferenceCfg

    def __init__(self, cfg: MotionReferenceCfg, env) -> None:
        super().__init__(cfg, env)
        self.robot = env.scene[cfg.entity_name]
        self.lib = MotionLibrary(load_clips(cfg.task), self.device)
        n = self.num_envs
        self.clip = torch.zeros(n, dtype=torch.long, device=self.device)
        self.t = torch.zeros(n, dtype=torch.float32, device=self.device)    # frames since clip start
        self.offset = torch.zeros(n, 3, device=self.device)                  # clip -> world xy shift
        self.key_ids = torch.tensor(self.robot.find_bodies(cfg.key_bodies, preserve_order=True)[0],
                                    device=self.device)
        self.frames_per_step = env.step_dt * self.lib.fps
        self.metrics["error_joint_pos"] = torch.zeros(n, device=self.device)
        self.metrics["error_root_z"] = torch.zeros(n, device=self.device)

    # -- frame access
    @property
    def frame(self) -> torch.Tensor:
        k = torch.minimum(self.t.long(), self.lib.length[self.clip] - 1)
        return self.lib.start[self.clip] + k

    @property
    def finished(self) -> torch.Tensor:
        return self.t.long() >= self.lib.length[self.clip] - 1

    @property
    def command(self) -> torch.Tensor:
        return self.joint_pos

    @property
    def joint_pos(self):
        return self.lib.joint_pos[self.frame]

    @property
    def joint_vel(self):
        return self.lib.joint_vel[self.frame]

    @property
    def body_pos_w(self):
        return self.lib.body_pos[self.frame] + self.offset.unsqueeze(1)

    @property
    def root_pos_w(self):
        return self.lib.body_pos[self.frame, 0] + self.offset

    @property
    def root_quat_w(self):
        return self.lib.body_quat[self.frame, 0]

    @property
    def root_lin_vel_w(self):
        return self.lib.body_lin_vel[self.frame, 0]

    @property
    def root_ang_vel_w(self):
        return self.lib.body_ang_vel[self.frame, 0]

    # -- lifecycle
    def _pick(self, env_ids: torch.Tensor) -> torch.Tensor:
        """Random clip and start frame for env_ids, clip xy shifted onto the env origin; the global
        start frame index."""
        k = len(env_ids)
        self.clip[env_ids] = torch.randint(0, self.lib.num_clips, (k,), device=self.device)
        span = (self.lib.length[self.clip[env_ids]] - 2).clamp_min(1).float()
        self.t[env_ids] = torch.floor(torch.rand(k, device=self.device) * span)
        f = self.lib.start[self.clip[env_ids]] + self.t[env_ids].long()
        origin = self._env.scene.env_origins[env_ids]
        off = torch.zeros(k, 3, device=self.device)
        off[:, :2] = origin[:, :2] - self.lib.body_pos[f, 0, :2]
        off[:, 2] = origin[:, 2]
        self.offset[env_ids] = off
        return f

    def _resample_command(self, env_ids: torch.Tensor) -> None:
        k = len(env_ids)
        if k == 0:
            return
        f = self._pick(env_ids)
        if not self.cfg.reference_state_init:
            return
        off = self.offset[env_ids]
        lim = self.robot.data.soft_joint_pos_limits[env_ids]
        jp = torch.clip(self.lib.joint_pos[f], lim[..., 0], lim[..., 1])
        self.robot.write_joint_state_to_sim(jp, self.lib.joint_vel[f], env_ids=env_ids)
        root = torch.cat([self.lib.body_pos[f, 0] + off, self.lib.body_quat[f, 0], self.lib.body_lin_vel[f, 0],
                          self.lib.body_ang_vel[f, 0]], -1)
        self.robot.write_root_state_to_sim(root, env_ids=env_ids)
        self.robot.reset(env_ids=env_ids)

    def _update_command(self, env_ids=None) -> None:
        ids = slice(None) if env_ids is None else env_ids    # the reset path advances only its envs
        self.t[ids] += self.frames_per_step
        if self.cfg.resample_at_end:
            done = self.finished.nonzero().flatten()
            if len(done):
                self._pick(done)

    def _update_metrics(self) -> None:
        self.metrics["error_joint_pos"] = (self.joint_pos - self.robot.data.joint_pos).abs().mean(-1)
        self.metrics["error_root_z"] = (self.root_pos_w[:, 2] - self.robot.data.root_link_pos_w[:, 2]).abs()


def motion_reference(env, command_name: str = "motion") -> MotionReference:
    """The env's clip-playback term."""
    return env.command_manager.get_term(command_name)
