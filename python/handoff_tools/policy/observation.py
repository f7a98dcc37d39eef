"""Pure-numpy REFERENCE implementation of the runtime's observation pipeline.

The C++ observation builder must reproduce `ReferenceObservation.build` to 1e-6; this
file is the specification in executable form, so it favours plain, obviously-correct
code over speed. Conventions (all taken from holosoma-inference 0.1.3, which the
public G1 walker was trained and deployed with):

* Terms are computed in float64, scaled, clipped (symmetric, 0 = none) and cast to
  float32 at the end.
* The gait clock advances BEFORE each observation is built, exactly like holosoma's
  run loop (`update_phase_time()` then `policy_action()`).
* History: oldest frame first; before H frames have been seen the missing (older)
  frames are ZEROS, as holosoma's `_update_obs_history` pads with `np.zeros_like`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from handoff_tools import geometry
from handoff_tools.policy.contract import COMMAND_DIM, ContractError, PolicyContract
from handoff_tools.robot.config import RobotConfig

GRAVITY_DIRECTION_WORLD = np.array([0.0, 0.0, -1.0])


@dataclass
class RobotStateSample:
    """What the observation needs from one robot state (joint arrays in motor order)."""
    imu_quat_wxyz: np.ndarray   # (4,) IMU orientation in the world
    imu_gyro: np.ndarray        # (3,) rad/s, IMU frame
    q: np.ndarray               # (num_joints,)
    dq: np.ndarray              # (num_joints,)

    @classmethod
    def from_lcm(cls, msg) -> "RobotStateSample":
        """From a handoff_lcm.robot_state_t."""
        return cls(np.asarray(msg.imu_quat, float), np.asarray(msg.imu_gyro, float),
                   np.asarray(msg.q, float), np.asarray(msg.dq, float))


def quat_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> world) of a wxyz quaternion; normalised first so a
    slightly off-unit IMU quaternion still gives a proper rotation."""
    q = np.asarray(quat_wxyz, dtype=float)
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"imu_quat_wxyz: not a usable quaternion: {q}")
    return geometry.quat_to_matrix(q / norm, normalize=False)


def projected_gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """Gravity direction in the IMU frame: R(q)^T [0, 0, -1]."""
    return quat_to_matrix(quat_wxyz).T @ GRAVITY_DIRECTION_WORLD


def wrap_phase(phase: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi) with holosoma's formula fmod(phi + pi, 2 pi) - pi.

    np.fmod keeps the sign of the dividend, so phases below -pi are not wrapped;
    that never happens here because the clock only moves forward from [-pi, pi].
    """
    return np.fmod(phase + math.pi, 2.0 * math.pi) - math.pi


class GaitClock:
    """Two-leg gait phase (left, right), holosoma's LocomotionPolicy.update_phase_time."""

    def __init__(self, period_s: float, control_period_s: float, offsets: tuple[float, float],
                 stand_still_lin: float, stand_still_ang: float) -> None:
        self.phase_dt = 2.0 * math.pi * control_period_s / period_s
        self.offsets = np.array(offsets, dtype=float)
        self.stand_still_lin = stand_still_lin
        self.stand_still_ang = stand_still_ang
        self.reset()

    def reset(self) -> None:
        # holosoma starts at the offsets and NOT standing, so a first step with a zero
        # command goes to pi (standing) and a first moving step advances from the offsets.
        self.phase = self.offsets.copy()
        self.standing = False

    def advance(self, vx: float, vy: float, wz: float) -> np.ndarray:
        self.phase = wrap_phase(self.phase + self.phase_dt)
        if math.hypot(vx, vy) < self.stand_still_lin and abs(wz) < self.stand_still_ang:
            self.phase = np.full(2, math.pi)     # both feet together: stand still
            self.standing = True
        elif self.standing:
            self.phase = self.offsets.copy()     # first moving step restarts the gait
            self.standing = False
        return self.phase


class ReferenceObservation:
    """Builds the policy input exactly as the contract describes it."""

    def __init__(self, robot: RobotConfig, contract: PolicyContract) -> None:
        contract.validate_against(robot)
        self.robot = robot
        self.contract = contract
        spec = contract.observation
        # policy index -> motor index: joint arrays arrive in motor order, terms are in policy order.
        self.motor_index = np.array([robot.joint_index(n) for n in contract.joint_names], dtype=int)
        self.default_pos = np.array(contract.default_joint_pos, dtype=float)
        self.gait = GaitClock(contract.gait.period_s, contract.control_period_s, contract.gait.offsets,
                              contract.gait.stand_still_lin, contract.gait.stand_still_ang)
        self.history: deque[np.ndarray] = deque(maxlen=spec.history_length)
        self.offsets = spec.term_offsets()
        self.last_frame: np.ndarray | None = None
        self.reset()

    def reset(self) -> None:
        self.gait.reset()
        self.history.clear()
        self.last_frame = None

    def _term(self, name: str, state: RobotStateSample, command: np.ndarray, last_action: np.ndarray) -> np.ndarray:
        phase = self.gait.phase
        if name == "projected_gravity":
            return projected_gravity(state.imu_quat_wxyz)
        if name == "base_ang_vel":
            return np.asarray(state.imu_gyro, dtype=float)
        if name == "joint_pos_rel":
            return np.asarray(state.q, dtype=float)[self.motor_index] - self.default_pos
        if name == "joint_vel":
            return np.asarray(state.dq, dtype=float)[self.motor_index]
        if name == "last_action":
            clip = self.contract.action_clip
            return np.clip(last_action, -clip, clip) if clip > 0 else last_action
        if name == "velocity_command":
            return command[0:3]
        if name == "command_lin_vel":
            return command[0:2]
        if name == "command_ang_vel":
            return command[2:3]
        if name == "handoff_command":
            return command
        if name == "gait_phase_sin":
            return np.sin(phase)
        if name == "gait_phase_cos":
            return np.cos(phase)
        if name == "gait_phase":
            return np.array([math.sin(phase[0]), math.cos(phase[0]), math.sin(phase[1]), math.cos(phase[1])])
        raise ContractError(f"unknown observation term '{name}'")

    def frame(self, state: RobotStateSample, command: np.ndarray, last_action: np.ndarray) -> np.ndarray:
        """One frame (all terms, scaled and clipped) for the current gait phase; no side effects."""
        parts = []
        for term in self.contract.observation.terms:
            value = np.asarray(self._term(term.name, state, command, last_action), dtype=float)
            if value.shape != (term.dim,):
                raise ValueError(f"observation term '{term.name}': got shape {value.shape}, expected ({term.dim},)")
            value = value * np.asarray(term.scale, dtype=float)
            if term.clip > 0:
                value = np.clip(value, -term.clip, term.clip)
            parts.append(value)
        return np.concatenate(parts)

    def build(self, state: RobotStateSample, command10, last_action) -> np.ndarray:
        """Advance the gait clock, append a frame to the history, return the policy input (float32)."""
        command = np.asarray(command10, dtype=float).reshape(-1)
        if command.shape != (COMMAND_DIM,):
            raise ValueError(f"command10: expected {COMMAND_DIM} values, got {command.shape[0]}")
        action = np.asarray(last_action, dtype=float).reshape(-1)
        if action.shape != (self.contract.num_actions,):
            raise ValueError(f"last_action: expected {self.contract.num_actions} values, got {action.shape[0]}")
        self.gait.advance(command[0], command[1], command[2])
        frame = self.frame(state, command, action)
        self.last_frame = frame
        self.history.append(frame)
        return self.stack().astype(np.float32)

    def stack(self) -> np.ndarray:
        """The history laid out per the contract (oldest first); while filling, the missing
        frames are zeros or the first frame (`history_fill`)."""
        spec = self.contract.observation
        frame_dim = spec.frame_dim
        pad = np.zeros(frame_dim) if spec.history_fill == "zeros" else self.history[0]
        frames = [pad] * (spec.history_length - len(self.history)) + list(self.history)
        if spec.history_layout == "frame_major":
            return np.concatenate(frames)
        # term_major: each term's H values (oldest first), term after term.
        out = []
        for offset, term in zip(self.offsets, spec.terms):
            for f in frames:
                out.append(f[offset:offset + term.dim])
        return np.concatenate(out)
