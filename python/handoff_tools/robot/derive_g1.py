"""Derive `config/robots/g1_29dof.yaml` from mjlab's G1 asset.

The YAML is the runtime's single source of truth; this module is how it was made
and how the test proves it still matches mjlab (run `python -m
handoff_tools.robot.derive_g1 --check`).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

import yaml

from handoff_tools.config_fields import load_yaml
from handoff_tools.paths import ROBOT_YAML


# Unitree motor index 0..28 is the MJCF's hinge order; mjlab's actuator order is
# grouped by motor class, so everything below is matched by joint name.
KEY_BODIES = {
    "pelvis": "pelvis",
    "torso": "torso_link",
    "left_wrist": "left_wrist_yaw_link",
    "right_wrist": "right_wrist_yaw_link",
    "left_foot": "left_ankle_roll_link",
    "right_foot": "right_ankle_roll_link",
}
KEY_SITES = {
    "imu": "imu_in_pelvis",
    "torso_imu": "imu_in_torso",
    "left_palm": "left_palm",
    "right_palm": "right_palm",
    "left_foot": "left_foot",
    "right_foot": "right_foot",
}
# Paper appendix E: Jetson Thor + 140 W power bank on the back, Dex1-1 grippers
# replacing the hands. Masses are our estimates; they are configurable and on by default.
PAYLOAD = [
    {"name": "compute_stack", "body": "torso_link", "mass": 1.6,
     "pos": [-0.11, 0.0, 0.12], "half_size": [0.04, 0.09, 0.08]},
    {"name": "left_gripper", "body": "left_wrist_yaw_link", "mass": 0.35,
     "pos": [0.08, 0.0, 0.0], "half_size": [0.04, 0.025, 0.02]},
    {"name": "right_gripper", "body": "right_wrist_yaw_link", "mass": 0.35,
     "pos": [0.08, 0.0, 0.0], "half_size": [0.04, 0.025, 0.02]},
]


def _match(patterns, name: str) -> bool:
    return any(re.fullmatch(p, name) for p in patterns)


def derive() -> dict:
    """Build the robot description from mjlab's own G1 definition."""
    import mujoco  # noqa: F401  (imported for the side effect of a clear error if missing)
    from mjlab.asset_zoo.robots.unitree_g1 import g1_constants as g1

    spec = g1.get_spec()
    model = spec.compile()
    hinge_names = [model.joint(i).name for i in range(model.njnt)
                   if model.jnt_type[i] == 3]  # mjJNT_HINGE
    init = g1.KNEES_BENT_KEYFRAME
    soft = g1.G1_ARTICULATION.soft_joint_pos_limit_factor
    actuators = g1.G1_ARTICULATION.actuators
    velocity_limits = {
        id(g1.G1_ACTUATOR_5020): g1.ACTUATOR_5020.velocity_limit,
        id(g1.G1_ACTUATOR_7520_14): g1.ACTUATOR_7520_14.velocity_limit,
        id(g1.G1_ACTUATOR_7520_22): g1.ACTUATOR_7520_22.velocity_limit,
        id(g1.G1_ACTUATOR_4010): g1.ACTUATOR_4010.velocity_limit,
        id(g1.G1_ACTUATOR_WAIST): g1.ACTUATOR_5020.velocity_limit,
        id(g1.G1_ACTUATOR_ANKLE): g1.ACTUATOR_5020.velocity_limit,
    }

    joints = []
    for motor_index, name in enumerate(hinge_names):
        act = next(a for a in actuators if _match(a.target_names_expr, name))
        default = 0.0
        for pattern, value in init.joint_pos.items():
            if re.fullmatch(pattern, name):
                default = float(value)
        lo, hi = (float(v) for v in model.joint(name).range)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        joints.append({
            "name": name,
            "motor_index": motor_index,
            "default_pos": default,
            "kp": float(act.stiffness),
            "kd": float(act.damping),
            "effort_limit": float(act.effort_limit),
            "velocity_limit": float(velocity_limits[id(act)]),
            "armature": float(act.armature),
            "pos_limit": [lo, hi],
            "soft_pos_limit": [mid - soft * half, mid + soft * half],
            "action_scale": float(g1.G1_ACTION_SCALE[next(
                p for p in act.target_names_expr if re.fullmatch(p, name))]),
        })

    return {
        "name": "g1_29dof",
        "source": "mjlab asset_zoo/robots/unitree_g1 (g1.xml, KNEES_BENT keyframe, G1_ARTICULATION)",
        "mjcf": "mjlab:asset_zoo/robots/unitree_g1/xmls/g1.xml",
        "num_joints": len(joints),
        "soft_limit_factor": float(soft),
        "root": {"body": "pelvis", "default_height": float(init.pos[2])},
        "total_mass": float(model.body_subtreemass[0]),
        "joints": joints,
        "bodies": dict(KEY_BODIES),
        "sites": dict(KEY_SITES),
        "payload": {"enabled": True, "masses": [dict(p) for p in PAYLOAD]},
    }


def _close(a, b, tol=1e-9) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], tol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=tol, abs_tol=tol)
    return a == b


def write(path: Path = ROBOT_YAML) -> None:
    header = ("# Unitree G1 29-DoF: the runtime's single source of truth.\n"
              "# Generated by `python -m handoff_tools.robot.derive_g1 --write` from mjlab's\n"
              "# asset; tests/python/test_robot_config.py keeps it equal to mjlab. Joint order\n"
              "# = Unitree motor index. Payload masses are configurable estimates.\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + yaml.safe_dump(derive(), sort_keys=False, width=100))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the YAML")
    parser.add_argument("--check", action="store_true", help="fail if the YAML differs")
    args = parser.parse_args(argv)
    if args.write:
        write()
        print(f"wrote {ROBOT_YAML}")
    if args.check or not args.write:
        on_disk = load_yaml(ROBOT_YAML)
        derived = derive()
        if not _close(on_disk, derived):
            print(f"{ROBOT_YAML} differs from mjlab's G1; rerun with --write", file=sys.stderr)
            return 1
        print(f"{ROBOT_YAML} matches mjlab")
    return 0


if __name__ == "__main__":
    sys.exit(main())
