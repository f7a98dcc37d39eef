"""The recovery task's mjlab env config: mjlab's G1 flat velocity scene with the twist command, the
limp-capable action, the 4 x 96 frame history, delayed fallen resets and the B.3 + AMP rewards."""
from __future__ import annotations

from mjlab.asset_zoo.robots import G1_ACTION_SCALE
from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.envs import mdp as envs_mdp
from mjlab.managers.event_manager import EventTermCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.reward_manager import RewardTermCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.tasks.velocity import mdp as vel_mdp
from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg
from mjlab.tasks.velocity.mdp import UniformVelocityCommandCfg

from handoff_training.amp.env_term import amp_style_reward
from handoff_training.contract import JOINT_NAMES
from handoff_training.tasks.delayed_fall import DelayedFallActionCfg, delay_active, delay_fraction, delayed_fall_reset
from handoff_training.tasks.randomization import apply_domain_randomization, dr_params
from handoff_training.tasks.recovery.config import B3_WEIGHTS, RecoveryTaskCfg, mix_weights
from handoff_training.tasks.recovery.observations import base_lin_vel, critic_bodies, recovery_frame
from handoff_training.tasks.recovery.rewards import (body_ang_vel_xy, masked_action_rate, track_anchor_angular_velocity,
                                                     track_anchor_linear_velocity, track_root_height)


def recovery_env_cfg(task: RecoveryTaskCfg = RecoveryTaskCfg()) -> ManagerBasedRlEnvCfg:
    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = task.num_envs
    cfg.commands = {"twist": UniformVelocityCommandCfg(
        entity_name="robot", resampling_time_range=(4.0, 8.0), rel_standing_envs=0.3, heading_command=False,
        ranges=UniformVelocityCommandCfg.Ranges(lin_vel_x=(-0.5, 0.8), lin_vel_y=(-0.3, 0.3), ang_vel_z=(-0.5, 0.5)))}
    cfg.actions = {"joint_pos": DelayedFallActionCfg(entity_name="robot", actuator_names=JOINT_NAMES,
                                                     preserve_order=True, scale=G1_ACTION_SCALE,
                                                     use_default_offset=True)}
    hist = dict(history_length=task.history_length, flatten_history_dim=True)
    cfg.observations = {
        "actor": ObservationGroupCfg(terms={"frame": ObservationTermCfg(func=recovery_frame, **hist)},
                                     concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(terms={
            "frame": ObservationTermCfg(func=recovery_frame, params={"biased": False}, **hist),
            "base_lin_vel": ObservationTermCfg(func=base_lin_vel),
            "bodies": ObservationTermCfg(func=critic_bodies),
            "delay": ObservationTermCfg(func=delay_fraction),
            "dr_params": ObservationTermCfg(func=dr_params, params={"cfg": task.domain_rand})},
            concatenate_terms=True, enable_corruption=False),
    }
    cfg.events["delayed_fall"] = EventTermCfg(func=delayed_fall_reset, mode="reset", params={
        "ratio": task.delay_ratio, "max_delay": task.max_delay_steps, "push_lin": task.push_lin,
        "push_ang": task.push_ang})
    w, style_w = mix_weights(B3_WEIGHTS, task.task_lerp, task.style_scale)
    foot_slip = cfg.rewards["foot_slip"]
    foot_slip.params["command_threshold"] = -1.0     # every step, not only when commanded to move
    self_coll = cfg.rewards["self_collisions"]
    cfg.rewards = {
        "track_anchor_linear_velocity": RewardTermCfg(func=track_anchor_linear_velocity, weight=w["track_anchor_linear_velocity"]),
        "track_anchor_angular_velocity": RewardTermCfg(func=track_anchor_angular_velocity, weight=w["track_anchor_angular_velocity"]),
        "track_root_height": RewardTermCfg(func=track_root_height, weight=w["track_root_height"]),
        "body_ang_vel_xy": RewardTermCfg(func=body_ang_vel_xy, weight=w["body_ang_vel_xy"]),
        "is_terminated": RewardTermCfg(func=envs_mdp.is_terminated, weight=w["is_terminated"]),
        "joint_acc_l2": RewardTermCfg(func=envs_mdp.joint_acc_l2, weight=w["joint_acc_l2"]),
        "joint_pos_limits": RewardTermCfg(func=envs_mdp.joint_pos_limits, weight=w["joint_pos_limits"]),
        "action_rate_l2": RewardTermCfg(func=masked_action_rate, weight=w["action_rate_l2"]),
        "foot_slip": RewardTermCfg(func=foot_slip.func, weight=w["foot_slip"], params=foot_slip.params),
        "self_collisions": RewardTermCfg(func=self_coll.func, weight=w["self_collisions"], params=self_coll.params),
        "amp_style": RewardTermCfg(func=amp_style_reward, weight=style_w, params={
            "amp_cfg": task.amp, "motion_source": task.motion_source, "mask_fn": delay_active}),
    }
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "nan": TerminationTermCfg(func=envs_mdp.nan_detection),
    }
    cfg.curriculum = {}
    cfg.metrics = {}
    # Replaces the velocity task's friction / encoder-bias / CoM events by ours (off: none), adds
    # the payloads and, with a lag, mjlab's actuator delay buffers; keeps resets, pushes and the
    # delayed-fall reset (a limp env's targets track the biased readings, i.e. true positions).
    apply_domain_randomization(cfg, task.domain_rand)
    return cfg
