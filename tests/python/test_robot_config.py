"""config/robots/g1_29dof.yaml stays equal to mjlab's G1 and loads into RobotConfig."""

import math

import pytest
import yaml

from conftest import ROBOT_YAML
from handoff_tools.robot import derive_g1
from handoff_tools.robot.config import ConfigError, load_robot, parse_robot

NATURAL_FREQ_RAD = 2 * math.pi * 10.0   # mjlab: 10 Hz natural frequency
DAMPING_RATIO = 2.0                     # mjlab: kd = 2 * zeta * armature * w with zeta = 2


def test_yaml_equals_mjlab_derivation():
    on_disk = yaml.safe_load(ROBOT_YAML.read_text())
    assert derive_g1._close(on_disk, derive_g1.derive()), "rerun python -m handoff_tools.robot.derive_g1 --write"


def test_gains_follow_mjlab_formula(robot):
    for joint in robot.joints:
        assert joint.kp == pytest.approx(joint.armature * NATURAL_FREQ_RAD ** 2, rel=1e-9), joint.name
        assert joint.kd == pytest.approx(2 * DAMPING_RATIO * joint.armature * NATURAL_FREQ_RAD, rel=1e-9), joint.name
        assert joint.action_scale == pytest.approx(0.25 * joint.effort_limit / joint.kp, rel=1e-9), joint.name


def test_soft_limits_are_ninety_percent(robot):
    assert robot.soft_limit_factor == 0.9
    for joint in robot.joints:
        lo, hi = joint.pos_limit
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        assert joint.soft_pos_limit[0] == pytest.approx(mid - 0.9 * half, abs=1e-12), joint.name
        assert joint.soft_pos_limit[1] == pytest.approx(mid + 0.9 * half, abs=1e-12), joint.name


def test_loaded_config(robot):
    assert robot.name == "g1_29dof"
    assert robot.num_joints == 29
    assert robot.joint_names[0] == "left_hip_pitch_joint"
    assert robot.joint_names[-1] == "right_wrist_yaw_joint"
    assert robot.joint_index("left_knee_joint") == 3
    assert robot.joint_index("nope") == -1
    assert robot.default_root_height == 0.76
    assert robot.sites["imu"] == "imu_in_pelvis"
    assert [p.name for p in robot.payload] == ["compute_stack", "left_gripper", "right_gripper"]


def test_bad_robot_yaml_names_the_field(tmp_path):
    data = yaml.safe_load(ROBOT_YAML.read_text())
    del data["joints"][3]["kp"]
    with pytest.raises(ConfigError, match=r"joints\[3\] \(left_knee_joint\).*'kp'"):
        parse_robot(data, "bad.yaml")
    data = yaml.safe_load(ROBOT_YAML.read_text())
    data["joints"][2]["motor_index"] = 7
    with pytest.raises(ConfigError, match="motor_index"):
        parse_robot(data, "bad.yaml")
    with pytest.raises(ConfigError, match="not found"):
        load_robot(tmp_path / "missing.yaml")
