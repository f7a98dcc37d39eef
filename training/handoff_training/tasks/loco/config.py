"""The locomotion teacher task on mjlab (paper section 3.2, appendices A.2, B.2).

Built on mjlab's G1 flat velocity config, with:
  * command `twist`: mjlab's UniformVelocityCommand + a gait clock (contract gait period and
    offsets, stand-still freeze) giving the 4-D phase [sin phiL, cos phiL, sin phiR, cos phiR];
  * action: the 15-D body slice (legs + waist, contract order). The 14 arm joints are driven by
    motion samples blended in by a curriculum: arm target = default + b * m(t), b ramping 0 -> 1
    over `arm_ramp_steps` env steps. m(t) is synthetic until motion data is wired: per env,
    per arm joint, a sinusoid with random amplitude (<= `arm_amplitude` rad), frequency and phase,
    redrawn at every reset (`ArmMotionSource` is the hook for clip-based samples);
  * actor: one 86-D frame [projected gravity 3, base ang vel 3, twist 3, joint pos rel 29,
    joint vel 29, last action 15, gait phase 4], joint positions as the encoders read them (DR
    encoder bias included, as in the student env the teacher is queried from); critic: the frame
    (true joint positions) + base lin vel 3 + domain-randomisation parameters 99 (A.2's 95-D block +
    lag 1 + payloads 3, tasks/randomization.py) = 188;
  * domain randomisation (C.5, as the WBC teacher and student: `LocoTaskCfg.domain_rand`, off with
    `--no-dr`; the critic keeps its dr_params block at nominal values then);
  * rewards: the B.2 table (pose weight ramps -0.15 -> -0.5 with the same curriculum clock).

This module holds the task's constants, config and reward table; the terms live beside it
(commands, actions, observations, rewards, curriculums) and `env_cfg.loco_env_cfg` assembles them.
"""
from __future__ import annotations

from dataclasses import dataclass

from handoff_training.tasks.randomization import DomainRandCfg

BODY_DOF = 15
FRAME_DIM = 3 + 3 + 3 + 29 + 29 + BODY_DOF + 4     # 86
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
KNEES = ("left_knee_link", "right_knee_link")


@dataclass(frozen=True)
class LocoTaskCfg:
    num_envs: int = 4096
    arm_ramp_steps: int = 2000 * 24
    arm_amplitude: float = 0.6
    arm_freq_hz: tuple[float, float] = (0.2, 1.2)
    pose_weight: tuple[float, float] = (-0.15, -0.5)
    stance_ratio: float = 0.6
    # C.5 randomisation + payloads; A.2 lists the DR parameters among the critic's extras
    domain_rand: DomainRandCfg = DomainRandCfg()


B2_WEIGHTS: dict[str, float] = {
    "lin_vel_tracking": 1.0, "ang_vel_tracking": 1.0, "pose": -0.15, "foot_clearance": -6.0,
    "foot_swing_height": -0.75, "stand_pose": -5.0, "flat_foot": -0.5, "gait_phase_contact": 0.5,
    "feet_distance_lateral": 0.5, "knee_distance_lateral": 1.0, "foot_slip": -0.25, "action_rate_l2": -0.01,
    "joint_acc_l2": -2.5e-7, "joint_pos_limits": -10.0, "self_collisions": -10.0, "termination_penalty": -200.0,
}
