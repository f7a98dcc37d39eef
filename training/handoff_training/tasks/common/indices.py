"""Robot joint and body indices, resolved once per env and kept on the env itself (a dead env's
id() can be reused by a later one, so nothing is keyed by it)."""
from __future__ import annotations

from typing import Callable, Hashable, TypeVar

import torch

from handoff_training.contract import JOINT_NAMES

T = TypeVar("T")

WRIST_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")


def cached(env, key: Hashable, build: Callable[[], T]) -> T:
    """`build()` once per env and key; later calls return the same object."""
    store = env.__dict__.setdefault("_handoff_cache", {})
    if key not in store:
        store[key] = build()
    return store[key]


def joint_ids(env, names: tuple[str, ...]) -> torch.Tensor:
    """Indices of the robot's joints `names`, in that order."""
    return cached(env, ("joint_ids", names), lambda: torch.tensor(
        env.scene["robot"].find_joints(names, preserve_order=True)[0], device=env.device))


def body_ids(env, names: tuple[str, ...]) -> torch.Tensor:
    """Indices of the robot's bodies `names`, in that order."""
    return cached(env, ("body_ids", names), lambda: torch.tensor(
        env.scene["robot"].find_bodies(names, preserve_order=True)[0], device=env.device))


def contract_joint_ids(env) -> torch.Tensor:
    """The robot's joints in contract order."""
    return joint_ids(env, JOINT_NAMES)


def wrist_body_ids(env) -> torch.Tensor:
    return body_ids(env, WRIST_BODIES)
