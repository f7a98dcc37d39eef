"""The WBC task's mjlab env config: mjlab's G1 flat velocity scene with the motion command, the
127-D frame observations, the B.1 rewards (+ B.5 stability stack) and clip terminations."""
from __future__ import annotations

import math

from mjlab.asset_zoo.robots import G1_ACTION_SCALE
from mjlab.envs.mdp.actions import JointPositionActionCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.tasks.velocity import mdp as vel_mdp
from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg

from handoff_training.contract import JOINT_NAMES
from handoff_training.rewards.stability import add_stability_rewards
from handoff_training.tasks.randomization import apply_domain_randomization
from handoff_training.tasks.wbc.commands import MotionReferenceCfg
from handoff_training.tasks.wbc.config import WbcTaskCfg
from handoff_training.tasks.wbc.observations import wbc_critic_extras, wbc_frame
from handoff_training.tasks.wbc.rewards import wbc_reward_terms
from handoff_training.tasks.wbc.terminations import motion_end, root_height_error


def wbc_env_cfg(num_envs: int = 4096, task: WbcTaskCfg = WbcTaskCfg()):
    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = num_envs
    cfg.commands = {"motion": MotionReferenceCfg(task=task)}
    cfg.actions = {"joint_pos": JointPositionActionCfg(entity_name="robot", actuator_names=JOINT_NAMES,
                                                       preserve_order=True, scale=G1_ACTION_SCALE,
                                                       use_default_offset=True)}
    cfg.observations = {
        "actor": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=wbc_frame, history_length=task.history_length,
                                               flatten_history_dim=True)},
            concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(
            terms={"frame": ObservationTermCfg(func=wbc_frame, params={"biased": False}),
                   "extras": ObservationTermCfg(func=wbc_critic_extras, params={"dr_cfg": task.domain_rand})},
            concatenate_terms=True, enable_corruption=False),
    }
    # reference-state init replaces the velocity task's random root / joint reset
    for k in ("reset_base", "reset_robot_joints"):
        cfg.events.pop(k, None)
    apply_domain_randomization(cfg, task.domain_rand)
    cfg.rewards = wbc_reward_terms(task)
    if task.stability.enabled:
        add_stability_rewards(cfg, task.stability)
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "motion_end": TerminationTermCfg(func=motion_end, time_out=True),
        "fell_over": TerminationTermCfg(func=vel_mdp.bad_orientation, params={"limit_angle": math.radians(70.0)}),
        "root_height": TerminationTermCfg(func=root_height_error, params={"limit": task.termination_height_error}),
    }
    cfg.curriculum = {}
    cfg.metrics = {}
    return cfg
