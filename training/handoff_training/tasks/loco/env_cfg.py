"""The loco task's mjlab env config: mjlab's G1 flat velocity scene with the twist + gait command,
the body-slice action, the 86-D frame and the B.2 rewards (tasks/loco/config.py)."""
from __future__ import annotations

import math

from mjlab.asset_zoo.robots import G1_ACTION_SCALE
from mjlab.envs import ManagerBasedRlEnvCfg
from mjlab.envs import mdp as envs_mdp
from mjlab.managers.curriculum_manager import CurriculumTermCfg
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg
from mjlab.managers.reward_manager import RewardTermCfg
from mjlab.managers.termination_manager import TerminationTermCfg
from mjlab.tasks.velocity import mdp as vel_mdp
from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg
from mjlab.tasks.velocity.mdp import UniformVelocityCommandCfg

from handoff_training.contract import JOINT_NAMES
from handoff_training.tasks.loco.actions import BodySliceActionCfg
from handoff_training.tasks.loco.commands import LocoCommandCfg
from handoff_training.tasks.loco.config import B2_WEIGHTS, LocoTaskCfg
from handoff_training.tasks.loco.curriculums import pose_weight_ramp
from handoff_training.tasks.loco.observations import base_lin_vel, loco_frame
from handoff_training.tasks.loco.rewards import (feet_distance_lateral, flat_foot, gait_phase_contact,
                                                 knee_distance_lateral, pose_penalty, stand_pose)
from handoff_training.tasks.randomization import apply_domain_randomization, dr_params


def loco_env_cfg(task: LocoTaskCfg = LocoTaskCfg()) -> ManagerBasedRlEnvCfg:
    cfg = unitree_g1_flat_env_cfg()
    cfg.scene.num_envs = task.num_envs
    cfg.commands = {"twist": LocoCommandCfg(
        entity_name="robot", resampling_time_range=(3.0, 8.0), rel_standing_envs=0.1, heading_command=False,
        ranges=UniformVelocityCommandCfg.Ranges(lin_vel_x=(-1.0, 1.0), lin_vel_y=(-0.5, 0.5), ang_vel_z=(-1.0, 1.0)))}
    cfg.actions = {"joint_pos": BodySliceActionCfg(
        entity_name="robot", actuator_names=JOINT_NAMES, preserve_order=True, scale=G1_ACTION_SCALE,
        use_default_offset=True, arm_ramp_steps=task.arm_ramp_steps, arm_amplitude=task.arm_amplitude,
        arm_freq_hz=task.arm_freq_hz)}
    cfg.observations = {
        "actor": ObservationGroupCfg(terms={"frame": ObservationTermCfg(func=loco_frame)},
                                     concatenate_terms=True, enable_corruption=False),
        "critic": ObservationGroupCfg(terms={
            "frame": ObservationTermCfg(func=loco_frame, params={"biased": False}),
            "base_lin_vel": ObservationTermCfg(func=base_lin_vel),
            "dr_params": ObservationTermCfg(func=dr_params, params={"cfg": task.domain_rand})},
            concatenate_terms=True, enable_corruption=False),
    }
    r, w = cfg.rewards, B2_WEIGHTS
    clearance, swing, slip, selfc = r["foot_clearance"], r["foot_swing_height"], r["foot_slip"], r["self_collisions"]
    clearance.params["target_height"] = 0.05
    swing.params["target_height"] = 0.08
    cfg.rewards = {
        "lin_vel_tracking": RewardTermCfg(func=vel_mdp.track_linear_velocity, weight=w["lin_vel_tracking"],
                                          params={"command_name": "twist", "std": 1.0}),
        "ang_vel_tracking": RewardTermCfg(func=vel_mdp.track_angular_velocity, weight=w["ang_vel_tracking"],
                                          params={"command_name": "twist", "std": math.pi}),
        "pose": RewardTermCfg(func=pose_penalty, weight=task.pose_weight[0]),
        "foot_clearance": RewardTermCfg(func=clearance.func, weight=w["foot_clearance"], params=clearance.params),
        "foot_swing_height": RewardTermCfg(func=swing.func, weight=w["foot_swing_height"], params=swing.params),
        "stand_pose": RewardTermCfg(func=stand_pose, weight=w["stand_pose"]),
        "flat_foot": RewardTermCfg(func=flat_foot, weight=w["flat_foot"]),
        "gait_phase_contact": RewardTermCfg(func=gait_phase_contact, weight=w["gait_phase_contact"],
                                            params={"stance_ratio": task.stance_ratio}),
        "feet_distance_lateral": RewardTermCfg(func=feet_distance_lateral, weight=w["feet_distance_lateral"]),
        "knee_distance_lateral": RewardTermCfg(func=knee_distance_lateral, weight=w["knee_distance_lateral"]),
        "foot_slip": RewardTermCfg(func=slip.func, weight=w["foot_slip"], params=slip.params),
        "action_rate_l2": RewardTermCfg(func=envs_mdp.action_rate_l2, weight=w["action_rate_l2"]),
        "joint_acc_l2": RewardTermCfg(func=envs_mdp.joint_acc_l2, weight=w["joint_acc_l2"]),
        "joint_pos_limits": RewardTermCfg(func=envs_mdp.joint_pos_limits, weight=w["joint_pos_limits"]),
        "self_collisions": RewardTermCfg(func=selfc.func, weight=w["self_collisions"], params=selfc.params),
        "termination_penalty": RewardTermCfg(func=envs_mdp.is_terminated, weight=w["termination_penalty"]),
    }
    cfg.terminations = {
        "time_out": TerminationTermCfg(func=vel_mdp.time_out, time_out=True),
        "fell_over": TerminationTermCfg(func=vel_mdp.bad_orientation, params={"limit_angle": math.radians(70.0)}),
    }
    cfg.curriculum = {"pose_weight": CurriculumTermCfg(func=pose_weight_ramp, params={
        "term_name": "pose", "start": task.pose_weight[0], "end": task.pose_weight[1],
        "num_steps": task.arm_ramp_steps})}
    cfg.metrics = {}
    # Replaces the velocity task's friction / encoder-bias / CoM events by ours (off: none), adds
    # the payloads and, with a lag, mjlab's actuator delay buffers; keeps its resets and pushes.
    apply_domain_randomization(cfg, task.domain_rand)
    return cfg
