"""The WBC motion-tracking teacher (paper section 3.1, appendices A.1, B.1, C.5), 29 DoF.

Task: track CoP-filtered canonical clips (handoff_tools.motion, mjlab npz; synthetic squat /
reach / squat_reach clips when no dataset is given) with reference-state initialisation; an
episode ends at the clip's end, on a fall, or on a large root-height error.

Asymmetric actor-critic:
  actor frame (127) = joint_pos_rel 29 | 0.05 joint_vel 29 | IMU roll, pitch 2 | 0.25 base ang vel 3 |
                      last action 29 | ref root vxy (ref heading frame) 2 | ref root z 1 |
                      ref root roll, pitch 2 | ref yaw rate 1 | ref joint angles 29
  actor obs   = 11 frames of it (frame_major, oldest first); the actor encodes all 11 with a 1-D
                temporal conv into a 64-D latent and adds the current frame's 35 reference terms
                (root terms + 29 ref joint angles) -> (512, 256, 128) ELU -> 29.
  critic obs  = current frame (true joint positions; the actor's are encoder-biased) | base lin vel 3 |
                ref root pose 7 (env frame) | ref key bodies 9x3 (body frame) |
                domain-randomisation parameters 99 (tasks/randomization.py).
Rewards: the B.1 table (`WBC_REWARD_WEIGHTS`), plus the B.5 stability stack when
`WbcTaskCfg.stability.enabled`.

This module holds the task's constants and its config; the terms live beside it (commands,
observations, rewards, terminations) and `env_cfg.wbc_env_cfg` assembles them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from handoff_training.rewards.stability import StabilityCfg
from handoff_training.tasks.randomization import DomainRandCfg

KEY_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link", "left_knee_link", "right_knee_link",
              "left_ankle_roll_link", "right_ankle_roll_link", "left_elbow_link", "right_elbow_link", "torso_link")
FRAME_DIM = 127
REF_OFFSET = 92          # reference block [92:127] of a frame
REF_DIM = 35

# Appendix B.1, exactly as in the paper.
WBC_REWARD_WEIGHTS: dict[str, float] = {
    "tracking_joint_dof": 2.0, "tracking_joint_vel": 0.2, "tracking_root_translation_z": 1.0,
    "tracking_root_rotation": 1.0, "tracking_root_linear_vel": 1.0, "tracking_root_angular_vel": 1.0,
    "tracking_keybody_pos": 2.0, "tracking_keybody_pos_global": 2.0,
    "alive": 0.5, "feet_slip": -0.1, "feet_contact_forces": -5e-4, "feet_stumble": -1.25,
    "dof_pos_limits": -5.0, "dof_torque_limits": -1.0, "dof_vel": -1e-4, "dof_acc": -5e-8,
    "action_rate_l2": -0.1, "joint_limit": -10.0, "self_collisions": -10.0, "feet_air_time": 5.0,
    "ang_vel_xy": -0.01, "ankle_dof_acc": -1e-7, "ankle_dof_vel": -2e-4,
}


@dataclass(frozen=True)
class WbcTaskCfg:
    clips: tuple[str, ...] = ()            # npz files or folders of npz; () = synthetic clips
    synth_kinds: tuple[str, ...] = ("squat", "reach", "squat_reach")
    cop_filter: bool = True                # paper C.1 filter on every clip before training
    history_length: int = 11
    stability: StabilityCfg = StabilityCfg()
    domain_rand: DomainRandCfg = DomainRandCfg()
    reward_weights: dict = field(default_factory=lambda: dict(WBC_REWARD_WEIGHTS))
    joint_weights: dict = field(default_factory=dict)   # w_i of the joint kernels (regex -> w), default 1
    termination_height_error: float = 0.25
    air_time_target_s: float = 0.5


def motion_data_cfg(task: WbcTaskCfg) -> dict:
    """The clip set a WBC teacher was trained on (stored in its checkpoint, so a student env can
    play the same clips for it)."""
    return {"clips": [str(c) for c in task.clips], "synth_kinds": list(task.synth_kinds), "cop_filter": task.cop_filter}
