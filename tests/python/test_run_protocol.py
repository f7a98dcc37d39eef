"""The run protocol's values are the C++ side's (through the bindings) and its helpers build the
pre-policy command, the stand-up deadline and the command period every runner uses."""

import os
import subprocess
import sys

import pytest

from conftest import REPO_ROOT
from handoff_tools import run_protocol as rp


@pytest.fixture(scope="module")
def rt():
    return pytest.importorskip("handoff_tools._runtime")


def test_band_parameters_are_the_bridge_defaults(rt):
    from handoff_tools.eval.episode import EpisodeConfig

    bridge = rt.MujocoSimOptions()
    assert (rp.BAND_STIFFNESS, rp.BAND_DAMPING, rp.BAND_HEIGHT) == (bridge.band_stiffness, bridge.band_damping,
                                                                     bridge.band_height)
    assert (rp.BAND_LEVEL_STIFFNESS, rp.BAND_LEVEL_DAMPING) == (bridge.band_level_stiffness,
                                                                 bridge.band_level_damping)
    cfg = EpisodeConfig()
    assert (cfg.band_stiffness, cfg.band_damping, cfg.band_height) == (rp.BAND_STIFFNESS, rp.BAND_DAMPING,
                                                                       rp.BAND_HEIGHT)


def test_mode_numbers_are_the_controller_s_and_compare_with_logged_ints(rt):
    assert rp.POLICY_MODE == int(rt.SafetyMode.POLICY) and type(rp.POLICY_MODE) is int
    assert rp.DAMP_MODE == int(rt.SafetyMode.DAMP) and rp.PASSIVE_MODE == int(rt.SafetyMode.PASSIVE)
    assert len({rp.PASSIVE_MODE, rp.POLICY_MODE, rp.DAMP_MODE}) == 3
    assert [rp.mode_name(int(m)) for m in rt.SafetyMode.__members__.values()] == list(rt.SafetyMode.__members__)
    assert rp.mode_name(-1) == "unknown" and rp.mode_name(99) == "mode 99"


def test_pre_policy_command_stands_still_with_the_contract_hold():
    hold = (0.5, -0.2, 0.3, 0.76, 0.097, 0.214, -0.024, 0.097, -0.214, -0.024)
    command = rp.pre_policy_command(hold)
    assert command == (0.0, 0.0, 0.0) + hold[3:]
    assert all(type(v) is float for v in command)


def test_stand_up_deadline_and_command_period():
    assert rp.stand_up_deadline_s(2.0) == pytest.approx(2.0 + rp.POLICY_START_MARGIN_S)
    assert rp.command_period_ticks(500) == 10          # 50 Hz at the bridge's 500 Hz
    assert rp.command_period_ticks(1000) == 20
    assert rp.COMMAND_PERIOD_S == pytest.approx(1.0 / 50.0)


def test_the_planner_and_the_helpers_need_no_built_module():
    script = """
import sys
class NoBindings:
    def find_spec(self, name, path=None, target=None):
        if name == "handoff_tools._runtime":
            raise ImportError("no bindings")
sys.meta_path.insert(0, NoBindings())
import handoff_tools.planner.runner, handoff_tools.sim.report, handoff_tools.tasks.trial
from handoff_tools import run_protocol
assert run_protocol.pre_policy_command([0.1] * 10)[:4] == (0.0, 0.0, 0.0, 0.1)
try:
    run_protocol.POLICY_MODE
except ImportError:
    print("ok")
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": str(REPO_ROOT / "python")})
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
