"""The WBC task's terminations besides mjlab's: the clip's end and a large root-height error."""
from __future__ import annotations

from handoff_training.tasks.wbc.commands import motion_reference


def motion_end(env, command_name: str = "motion"):
    return motion_reference(env, command_name).finished


def root_height_error(env, limit: float = 0.25, command_name: str = "motion"):
    ref_z = motion_reference(env, command_name).root_pos_w[:, 2]
    return (ref_z - env.scene["robot"].data.root_link_pos_w[:, 2]).abs() > limit
