"""Where things are in the repository: defined once, imported everywhere else."""

from __future__ import annotations

from pathlib import Path

__all__ = ["REPO_ROOT", "CONFIG_DIR", "ROBOT_YAML", "POLICY_DIR", "STUDENT_TEMPLATE", "RUNTIME_CONFIG_DIR",
           "SIM_RUNTIME_YAML", "BUILD_DIR"]

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO_ROOT / "config"
ROBOT_YAML = CONFIG_DIR / "robots" / "g1_29dof.yaml"
POLICY_DIR = CONFIG_DIR / "policies"
STUDENT_TEMPLATE = POLICY_DIR / "handoff_student.template.yaml"
RUNTIME_CONFIG_DIR = CONFIG_DIR / "runtime"
SIM_RUNTIME_YAML = RUNTIME_CONFIG_DIR / "sim.yaml"     # the runtime settings of `handoff sim` and the eval
BUILD_DIR = REPO_ROOT / "build"
