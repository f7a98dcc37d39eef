"""The loco task's curriculum: the pose weight ramps with the arm-motion blend's clock."""
from __future__ import annotations

import torch


def pose_weight_ramp(env, env_ids, term_name: str, start: float, end: float, num_steps: int):
    w = start + (end - start) * min(1.0, env.common_step_counter / max(1, num_steps))
    env.reward_manager.get_term_cfg(term_name).weight = w
    return torch.tensor(w)
