"""`handoff sim --transport dds`: the whole stack over the robot's DDS link (bridge <->
runtime on rt/lowcmd / rt/lowstate with CRC, loopback), LCM for planner/telemetry.

The end-to-end run is lockstep (deterministic, fastest); the option plumbing is
checked for both modes without starting processes. The run happens in a private
network namespace (`--netns private`), so neither LCM nor DDS leaves the machine.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO_ROOT


def _build_dir() -> Path | None:
    d = Path(os.environ.get("HANDOFF_BUILD_DIR") or REPO_ROOT / "build" / "release")
    if (d / "runtime" / "handoff-runtime").is_file() and (d / "runtime" / "handoff-sim-bridge").is_file():
        return d
    return None


def _options(**kw):
    from handoff_tools.sim.run import SimOptions

    return SimOptions(policy="holosoma-g1-walk", duration_s=1.0, **kw)


@pytest.mark.parametrize("lockstep", [False, True])
def test_transport_dds_selects_dds_config_and_bridge_flag(lockstep):
    from handoff_tools.sim.run import DDS_RUNTIME_CONFIG, SimSession, prepare

    prepared = prepare(_options(transport="dds", lockstep=lockstep))
    assert Path(prepared.options.runtime_config) == DDS_RUNTIME_CONFIG
    session = SimSession(prepared)
    bridge = session.bridge_argv(Path("scene.xml"))
    assert bridge[bridge.index("--transport") + 1] == "dds"
    assert ("--lockstep" in bridge) == lockstep
    runtime = session.runtime_argv()
    assert runtime[runtime.index("--config") + 1] == str(DDS_RUNTIME_CONFIG)


def test_transport_mismatch_is_refused(tmp_path):
    from handoff_tools.sim.run import DEFAULT_RUNTIME_CONFIG, SimError, prepare

    # The default sim.yaml is swapped for sim_dds.yaml; an explicit LCM file is refused.
    lcm_config = tmp_path / "lcm.yaml"
    lcm_config.write_text(DEFAULT_RUNTIME_CONFIG.read_text())
    with pytest.raises(SimError, match="transport.kind 'lcm'"):
        prepare(_options(transport="dds", runtime_config=str(lcm_config)))


def test_sim_over_dds_lockstep_walks(tmp_path):
    build = _build_dir()
    if build is None:
        pytest.skip("handoff-runtime / handoff-sim-bridge not built")
    if subprocess.run(["unshare", "-rn", "true"], capture_output=True).returncode != 0:
        pytest.skip("user namespaces unavailable")
    report_path = tmp_path / "report.json"
    env = dict(os.environ, HANDOFF_BUILD_DIR=str(build),
               PYTHONPATH=os.pathsep.join(filter(None, [str(REPO_ROOT / "python"), os.environ.get("PYTHONPATH")])))
    result = subprocess.run(
        [sys.executable, "-m", "handoff_tools.cli", "sim", "--transport", "dds", "--lockstep", "--duration", "1.5",
         "--command", "0.4,0,0", "--log", str(tmp_path / "run.lcmlog"), "--report", str(report_path)],
        cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=90)
    assert result.returncode == 0, result.stdout + result.stderr
    import json

    report = json.loads(report_path.read_text())
    assert report["policy_started"] and not report["fell"], result.stdout
    assert report["mean_velocity_body"][0] > 0.05, result.stdout
    runtime_log = (tmp_path / "run.handoff-runtime.stderr").read_text()   # beside the log
    assert "lockstep over dds" in runtime_log and "dds: " in runtime_log, runtime_log
    assert "0 dropped, 0 without their command" in runtime_log, runtime_log
    # The log tools read the DDS run's log (states mirrored on LCM by the bridge).
    from handoff_tools.log.summary import summarize_log

    summary = summarize_log(tmp_path / "run.lcmlog")
    assert summary["robot_state_ticks"]["missing"] == 0
    assert summary["faults"] == []
