"""A short bounded libFuzzer run over every network decoder (scripts/fuzz; fuzz/*.cpp):
LCM command/operator/robot_state/joint_command/telemetry/safety_event and unitree_hg
LowState/LowCmd, with ASan+UBSan. Skips when clang has no libFuzzer runtime."""
import os
import subprocess
from pathlib import Path

import pytest

from conftest import REPO_ROOT

BUILD_DIR = Path(os.environ.get("HANDOFF_BUILD_DIR", REPO_ROOT / "build" / "release"))
SECONDS = os.environ.get("HANDOFF_FUZZ_SECONDS", "4")


def test_decoders_survive_a_bounded_fuzz_run():
    if not (BUILD_DIR / "generated" / "lcm_cpp" / "handoff_lcm" / "command_t.hpp").is_file():
        pytest.skip(f"{BUILD_DIR} has no generated message types (make build)")
    result = subprocess.run([str(REPO_ROOT / "scripts" / "fuzz"), SECONDS, str(BUILD_DIR)], cwd=REPO_ROOT,
                            capture_output=True, text=True, timeout=300)
    if result.returncode == 77:
        pytest.skip(result.stderr.strip())
    assert result.returncode == 0, f"fuzzing found a crash:\n{result.stdout}\n{result.stderr}"
    assert result.stdout.count("DONE") == 2, result.stdout
