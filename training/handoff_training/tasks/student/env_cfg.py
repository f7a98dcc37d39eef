"""The student task's mjlab env config: mjlab's G1 flat velocity scene (sim settings, sensors,
reset and push events) with the velocity task's command, observations, actions, rewards,
curriculum and randomisation replaced by the student's (tasks/student/config.py)."""
from __future__ import annotations

import math
from dataclasses import replace

from mjlab.asset_zoo.robots import G1_ACTION_SCALE
from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.tasks.velocity import mdp as vel_mdp
from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg

from handoff_training.contract import JOINT_NAMES
from handoff_training.tasks.delayed_fall import DelayedFallActionCfg, delay_fraction
from handoff_training.tasks.randomization import apply_domain_randomization, dr_params
from handoff_training.tasks.student.config import StudentTaskCfg
from handoff_training.tasks.student.observations import critic_extras, recovery_flag, student_frame
from handoff_training.tasks.student.rewards import finalize_rewards, student_reward_terms
from handoff_training.tasks.student.terminations import bad_orientation_unless_recovering
from handoff_training.tasks.wbc.commands import MotionReferenceCfg


def student_env_cfg(num_envs: int = 4096, task: StudentTaskCfg | None = None) -> ManagerBasedRlEnvCfg:
    task = task or StudentTaskCfg()
    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = num_envs
    cfg.commands = {}
    if task.motion_reference:   # first, so the handoff term reads this step's clip frame
        cfg.commands["motion"] = MotionReferenceCfg(task=task.motion, reference_state_init=False,
                                                      resample_at_end=True)
    cfg.commands["handoff"] = replace(task.command)
    # Limp while a recovery-flagged env's fall delay runs (a plain position action otherwise).
    cfg.actions = {"joint_pos": DelayedFallActionCfg(entity_name="robot", actuator_names=JOINT_NAMES,
                                                     preserve_order=True, scale=G1_ACTION_SCALE,
                                                     use_default_offset=True)}
    # Critic: true joint positions (the bias is in dr_params), A.4's privileged terms, then DR.
    critic_terms = {"frame": ObservationTermCfg(func=student_frame, params={"biased": False}),
                    "extras": ObservationTermCfg(func=critic_extras),
                    "dr_params": ObservationTermCfg(func=dr_params, params={"cfg": task.domain_rand})}
    # Privileged recovery flag and remaining fall delay (the masked rewards depend on it), only
    # where envs can be flagged: the critic of a run without recovery keeps its shape.
    if task.command.rel_recover_envs > 0:
        critic_terms["recover"] = ObservationTermCfg(func=recovery_flag)
    if task.command.fallen_reset.enabled and task.command.rel_recover_envs > 0:
        critic_terms["fall_delay"] = ObservationTermCfg(func=delay_fraction)
    cfg.observations = {
        "actor": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=student_frame, history_length=11, flatten_history_dim=True)},
            concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(terms=critic_terms, concatenate_terms=True, enable_corruption=False),
    }
    cfg.rewards = student_reward_terms(task)
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "fell_over": TerminationTermCfg(func=bad_orientation_unless_recovering,
                                        params={"limit_angle": math.radians(task.fall_limit_angle_deg)}),
    }
    cfg.curriculum = {}
    cfg.metrics = {}
    # Replaces the velocity task's friction / encoder-bias / CoM events by ours (off: none), adds
    # the payloads and, with a lag, mjlab's actuator delay buffers (targets reach the PD late).
    apply_domain_randomization(cfg, task.domain_rand)
    return finalize_rewards(cfg)
