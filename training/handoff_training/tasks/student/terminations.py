"""The student task's fall termination."""
from __future__ import annotations

import torch

from mjlab.tasks.velocity import mdp as vel_mdp

from handoff_training.tasks.student.commands import handoff_command


def bad_orientation_unless_recovering(env, limit_angle: float, command_name: str = "handoff") -> torch.Tensor:
    """Fall termination for the envs that are not recovery-flagged: flagged envs start fallen
    and are meant to get up."""
    return vel_mdp.bad_orientation(env, limit_angle=limit_angle) & ~handoff_command(env, command_name).recover
