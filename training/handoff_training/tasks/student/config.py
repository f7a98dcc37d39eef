"""The HANDOFF student task on mjlab (paper appendices A.4 and B.4).

Built on mjlab's G1 flat velocity config (same scene, sim settings, sensors, reset and push
events), with the velocity task's command, observations, actions, rewards, curriculum and
domain randomisation replaced by the student's:
  * command `handoff`: the 10-D c = [vx, vy, wz, z, pL(3), pR(3)] sampled per the
    student contract's ranges, plus the gait clock and the per-env recovery flag (context);
  * actor observation: one 107-D frame term (contract terms and scales, contract joint
    order) with an 11-frame history, which mjlab flattens oldest-first = frame_major;
  * critic observation: the current frame (true joint positions) | base lin vel 3 | root height 1 |
    wrist positions 6 | domain-randomisation parameters 99 (`StudentTaskCfg.domain_rand`,
    tasks/randomization.py: A.4's 95-D + actuation lag 1 + payload masses 3) | recovery flag 1
    and fall delay 1 (runs with recovery-flagged envs only);
  * domain randomisation (C.5, as the WBC teacher's): base mass, foot friction, PD gains, motor
    strength, encoder bias (in the actor's joint positions; the action term subtracts it from
    the targets), hand forces, per-env actuation delay (mjlab actuator delay buffers), payloads;
  * action: joint position targets in contract joint order, scale 0.25 effort/kp;
  * rewards: the B.4 task terms and the inherited TWIST2 regularisation: every B.1 regularisation
    term of the WBC teacher except joint_limit and self_collisions (`STUDENT_REWARD_WEIGHTS`);
  * recovery-flagged envs (20 %, drawn at reset) start in delayed fallen states
    (tasks/delayed_fall.py, the recovery teacher's reset): limp for d ~ U{1..250} steps after a
    root kick, rewards masked to 0 meanwhile, and no fall termination for them;
  * command `motion` (when `StudentTaskCfg.motion_reference`): clips played per env without
    touching the robot, so the WBC teacher queried during distillation gets real reference
    terms (joint angles and root terms of the current clip frame).

This module holds the task's config and reward table; the terms live beside it (commands,
observations, rewards, terminations) and `env_cfg.student_env_cfg` assembles them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from handoff_training.tasks.randomization import DomainRandCfg
from handoff_training.tasks.student.commands import HandoffCommandCfg
from handoff_training.tasks.wbc.config import WBC_REWARD_WEIGHTS, WbcTaskCfg

# B.4, task block.
B4_TASK_WEIGHTS: dict[str, float] = {
    "tracking_hand_pos": 6.0, "tracking_root_translation_z": 1.0, "tracking_root_rotation": 1.0,
    "tracking_root_linear_vel": 1.0, "tracking_root_angular_vel": 1.0, "gait_phase_contact": 0.5,
}
# B.4 inherits all of B.1's regularisation except these two.
B4_DROPPED_FROM_B1: tuple[str, ...] = ("joint_limit", "self_collisions")
STUDENT_REWARD_WEIGHTS: dict[str, float] = {
    **B4_TASK_WEIGHTS,
    **{k: w for k, w in WBC_REWARD_WEIGHTS.items() if not k.startswith("tracking_") and k not in B4_DROPPED_FROM_B1},
}


@dataclass(frozen=True)
class StudentTaskCfg:
    command: HandoffCommandCfg = field(default_factory=HandoffCommandCfg)
    reward_weights: dict = field(default_factory=lambda: dict(STUDENT_REWARD_WEIGHTS))
    gait_phase_contact: bool = True        # B.4 lists it "(when on)": the switch
    hand_pos_std: float = 0.1
    stance_ratio: float = 0.6              # gait_phase_contact, as the locomotion teacher's
    air_time_target_s: float = 0.5
    fall_limit_angle_deg: float = 70.0
    motion_reference: bool = True          # play clips (term `motion`) for the WBC teacher
    motion: WbcTaskCfg = field(default_factory=WbcTaskCfg)   # which clips (clips / synth_kinds / cop_filter)
    # C.5 domain randomisation + payload masses, critic-only (`dr_params`); enabled=False keeps
    # the critic block (nominal values) so DR on/off runs share the critic shape.
    domain_rand: DomainRandCfg = DomainRandCfg()
