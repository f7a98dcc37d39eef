"""The robot description (config/robots/<robot>.yaml) as typed Python data.

Mirrors runtime/common/robot_config.hpp so Python tools and the C++ runtime read
the same file the same way. Every error names the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from handoff_tools.config_fields import load_yaml
from handoff_tools.errors import ConfigError  # re-exported: callers import it from here


@dataclass(frozen=True)
class JointSpec:
    name: str
    motor_index: int
    default_pos: float
    kp: float
    kd: float
    effort_limit: float
    velocity_limit: float
    armature: float
    pos_limit: tuple[float, float]        # hard, from the MJCF
    soft_pos_limit: tuple[float, float]   # action targets are clamped to these
    action_scale: float


@dataclass(frozen=True)
class PayloadMass:
    name: str
    body: str
    mass: float
    pos: tuple[float, float, float]
    half_size: tuple[float, float, float]


@dataclass(frozen=True)
class RobotConfig:
    name: str
    mjcf: str
    root_body: str
    default_root_height: float
    soft_limit_factor: float
    joints: tuple[JointSpec, ...]          # motor order
    bodies: dict[str, str] = field(default_factory=dict)   # role -> MJCF body
    sites: dict[str, str] = field(default_factory=dict)    # role -> MJCF site
    payload_enabled: bool = True
    payload: tuple[PayloadMass, ...] = ()
    source_path: str = ""

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def default_pose(self) -> list[float]:
        return [j.default_pos for j in self.joints]

    def joint_index(self, joint_name: str) -> int:
        """Motor index of `joint_name`, -1 if the robot has no such joint."""
        for i, joint in enumerate(self.joints):
            if joint.name == joint_name:
                return i
        return -1


def _require(node: dict, key: str, where: str) -> Any:
    if not isinstance(node, dict) or key not in node or node[key] is None:
        raise ConfigError(f"{where}: missing field '{key}'")
    return node[key]


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _numbers(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f"{where}: expected a list of {n} numbers, got {value!r}")
    return tuple(_number(v, f"{where}[{i}]") for i, v in enumerate(value))


def _joint(node: dict, index: int, where: str) -> JointSpec:
    w = f"{where}: joints[{index}]"
    name = _require(node, "name", w)
    w = f"{where}: joints[{index}] ({name})"
    motor_index = _require(node, "motor_index", w)
    if not isinstance(motor_index, int) or motor_index != index:
        raise ConfigError(f"{w}.motor_index: expected {index} (joints are listed in motor order), got {motor_index!r}")
    spec = JointSpec(
        name=str(name),
        motor_index=motor_index,
        default_pos=_number(_require(node, "default_pos", w), f"{w}.default_pos"),
        kp=_number(_require(node, "kp", w), f"{w}.kp"),
        kd=_number(_require(node, "kd", w), f"{w}.kd"),
        effort_limit=_number(_require(node, "effort_limit", w), f"{w}.effort_limit"),
        velocity_limit=_number(_require(node, "velocity_limit", w), f"{w}.velocity_limit"),
        armature=_number(node.get("armature", 0.0), f"{w}.armature"),
        pos_limit=_numbers(_require(node, "pos_limit", w), 2, f"{w}.pos_limit"),  # type: ignore[arg-type]
        soft_pos_limit=_numbers(_require(node, "soft_pos_limit", w), 2, f"{w}.soft_pos_limit"),  # type: ignore[arg-type]
        action_scale=_number(_require(node, "action_scale", w), f"{w}.action_scale"),
    )
    if spec.kp < 0 or spec.kd < 0:
        raise ConfigError(f"{w}: kp and kd must be >= 0")
    if spec.soft_pos_limit[0] > spec.soft_pos_limit[1]:
        raise ConfigError(f"{w}.soft_pos_limit: lower bound above upper bound")
    return spec


def parse_robot(data: Any, source_path: str = "<robot yaml>") -> RobotConfig:
    where = source_path
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level")
    joints_node = _require(data, "joints", where)
    if not isinstance(joints_node, list) or not joints_node:
        raise ConfigError(f"{where}: joints: expected a non-empty list")
    joints = tuple(_joint(j, i, where) for i, j in enumerate(joints_node))
    names = [j.name for j in joints]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"{where}: joints: duplicate joint names {duplicates}")
    num_joints = data.get("num_joints", len(joints))
    if num_joints != len(joints):
        raise ConfigError(f"{where}: num_joints is {num_joints} but {len(joints)} joints are listed")
    root = _require(data, "root", where)
    payload_node = data.get("payload") or {}
    payload = tuple(
        PayloadMass(
            name=str(_require(p, "name", f"{where}: payload.masses[{i}]")),
            body=str(_require(p, "body", f"{where}: payload.masses[{i}]")),
            mass=_number(_require(p, "mass", f"{where}: payload.masses[{i}]"), f"{where}: payload.masses[{i}].mass"),
            pos=_numbers(p.get("pos", [0, 0, 0]), 3, f"{where}: payload.masses[{i}].pos"),  # type: ignore[arg-type]
            half_size=_numbers(p.get("half_size", [0, 0, 0]), 3, f"{where}: payload.masses[{i}].half_size"),  # type: ignore[arg-type]
        )
        for i, p in enumerate(payload_node.get("masses") or [])
    )
    return RobotConfig(
        name=str(_require(data, "name", where)),
        mjcf=str(_require(data, "mjcf", where)),
        root_body=str(_require(root, "body", f"{where}: root")),
        default_root_height=_number(_require(root, "default_height", f"{where}: root"), f"{where}: root.default_height"),
        soft_limit_factor=_number(data.get("soft_limit_factor", 1.0), f"{where}: soft_limit_factor"),
        joints=joints,
        bodies=dict(data.get("bodies") or {}),
        sites=dict(data.get("sites") or {}),
        payload_enabled=bool(payload_node.get("enabled", True)),
        payload=payload,
        source_path=source_path,
    )


def load_robot(path: str | Path) -> RobotConfig:
    """Load and check config/robots/<robot>.yaml; raises ConfigError naming the field."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: robot config not found")
    try:
        data = load_yaml(path)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    return parse_robot(data, str(path))
