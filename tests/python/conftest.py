"""Shared fixtures: repo paths on sys.path so `handoff_tools` imports without installing."""

import os
import subprocess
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


def skip_unless_sim_available(*binaries: Path) -> None:
    """Multi-process tests need the built binaries, private user+network namespaces
    (`unshare -rn`: LCM multicast stays on a loopback of the test's own) and lcm."""
    missing = [p.name for p in binaries if not Path(p).is_file()]
    if missing:
        pytest.skip(f"{missing} not built (make build)")
    try:
        ok = subprocess.run(["unshare", "-rn", "true"], capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    if not ok:
        pytest.skip("user/network namespaces unavailable (`unshare -rn true` fails)")
    pytest.importorskip("lcm")
