"""Shared fixtures: repo paths on sys.path so `handoff_tools` imports without installing."""

import os
import sys
from pathlib import Path

# Offscreen rendering on CPU-only machines: MuJoCo picks its GL backend when
# `mujoco` is first imported, and any test may be the first to import it.
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
if str(REPO_ROOT / "python") not in sys.path:
    sys.path.insert(0, str(REPO_ROOT / "python"))

ROBOT_YAML = REPO_ROOT / "config" / "robots" / "g1_29dof.yaml"
HOLOSOMA_CONTRACT = REPO_ROOT / "config" / "policies" / "holosoma_g1_walk.yaml"
STUDENT_CONTRACT = REPO_ROOT / "config" / "policies" / "handoff_student.template.yaml"
RUNTIME_BINARY = REPO_ROOT / "build" / "release" / "runtime" / "handoff-runtime"


@pytest.fixture(scope="session")
def robot():
    from handoff_tools.robot.config import load_robot
    return load_robot(ROBOT_YAML)


@pytest.fixture
def requires_runtime_binary():
    """Sim-in-the-loop tests need the C++ build; skip cleanly without it."""
    if not RUNTIME_BINARY.is_file():
        pytest.skip(f"{RUNTIME_BINARY} not built (make build)")
