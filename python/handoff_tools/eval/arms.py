"""Constant arm joint targets in place of the policy's (or an adapter's): the diagnosis
that separates a walker's reaction to its arms from the IK that moves them.

POSE is one of
  default      the policy contract's default pose of the arm joints
  ready        the IK head's bent-elbow ready pose (its warm start)
  ik:X,Y,Z     where the compiled IK head settles for the left wrist target (X, Y, Z) and
               its mirror (X, -Y, Z) on the right, body at the default pose (100 calls)
  a,b,...      14 joint angles in rad, the arm joints in motor order (left then right)
The arms are held there from the policy's first tick on, whatever the wrist command.
"""

from __future__ import annotations

import numpy as np

from handoff_tools.eval.errors import EvalError

IK_SETTLE_CALLS = 100


def _floats(text: str, what: str) -> np.ndarray:
    try:
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise EvalError(f"--fixed-arm-targets {what}: not comma-separated numbers") from None


def check_pose_spec(spec: str) -> None:
    """Reject a malformed POSE before any worker starts."""
    if spec in ("default", "ready"):
        return
    if spec.startswith("ik:"):
        if _floats(spec[3:], spec).size != 3:
            raise EvalError(f"--fixed-arm-targets {spec}: ik: takes X,Y,Z (3 values)")
        return
    values = _floats(spec, spec)
    if values.size != 14 or not np.all(np.isfinite(values)):
        raise EvalError(f"--fixed-arm-targets {spec}: 14 finite arm joint angles expected, got {values.size}")


class FixedArms:
    """An episode arm adapter (episode.ArmAdapter) returning one constant arm target."""

    def __init__(self, episode, spec: str):
        from handoff_tools.eval.ik_adapter import IKConfig, arm_selection

        check_pose_spec(spec)
        names = list(episode.robot.joint_names)
        self.arm_motor_indices, ready = arm_selection(names, IKConfig())
        default = self.default_motor_pose(episode)
        if spec == "default":
            pose = default[self.arm_motor_indices]
        elif spec == "ready":
            pose = ready
        elif spec.startswith("ik:"):
            pose = self._ik_pose(episode, _floats(spec[3:], spec), default)
        else:
            pose = _floats(spec, spec)
        if pose.size != self.arm_motor_indices.size:
            raise EvalError(f"--fixed-arm-targets {spec}: {self.arm_motor_indices.size} arm joints, "
                            f"got {pose.size} values")
        self.spec = spec
        self.pose = np.asarray(pose, float)

    @staticmethod
    def default_motor_pose(episode) -> np.ndarray:
        """The contract's default joint positions in motor order (robot defaults for joints
        the contract does not list)."""
        from handoff_tools.policy.contract import load_contract
        from handoff_tools.robot.config import load_robot

        contract = load_contract(episode.contract_path)
        by_name = dict(zip(contract.joint_names, contract.default_joint_pos))
        robot_default = {j.name: j.default_pos for j in load_robot(episode.cfg.robot_yaml).joints}
        return np.array([by_name.get(n, robot_default[n]) for n in episode.robot.joint_names])

    @staticmethod
    def _ik_pose(episode, left: np.ndarray, default: np.ndarray) -> np.ndarray:
        from handoff_tools.eval.ik_adapter import CompiledIKArms
        head = CompiledIKArms(episode.model, episode.robot.joint_names, episode.scene_xml)
        head.reset(default)
        head.set_targets(left, left * np.array([1.0, -1.0, 1.0]))
        pose = None
        for _ in range(IK_SETTLE_CALLS):
            pose = head.step(default)
        return np.asarray(pose, float)

    def reset(self, q_motor) -> None:
        pass

    def set_targets(self, left, right) -> None:
        pass

    def step(self, q_motor=None) -> np.ndarray:
        return self.pose.copy()

    def describe(self) -> dict:
        return {"spec": self.spec, "arm_targets_rad": [round(float(v), 6) for v in self.pose]}
