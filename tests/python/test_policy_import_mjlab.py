"""`handoff policy import-mjlab`: a G1 velocity policy exported by mjlab's own training runner
(tests/data/mjlab/g1_velocity_flat_2it.onnx, made by training/scripts/mjlab_velocity_policy.py:
2 PPO iterations on CPU) becomes a contract the runtime checks, and runs in `handoff sim`.

A 2-iteration policy does not walk or even stand for long, so the sim run asserts on the
interface: the runtime accepts the contract, stands up and hands over to the policy, the policy
runs every 10th tick on its 96-D observation, its actions are finite and telemetry is there.
"""
import json
import math
import os
import shutil
import subprocess
import sys

import pytest

from conftest import REPO_ROOT, skip_unless_sim_available

MJLAB_ONNX = REPO_ROOT / "tests" / "data" / "mjlab" / "g1_velocity_flat_2it.onnx"
RUNTIME = REPO_ROOT / "build" / "release" / "runtime" / "handoff-runtime"
BRIDGE = REPO_ROOT / "build" / "release" / "runtime" / "handoff-sim-bridge"
DECIMATION = 10

pytest.importorskip("onnx")


def _cli(*args, cwd=REPO_ROOT):
    return subprocess.run([sys.executable, "-m", "handoff_tools.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_import_writes_a_contract_from_mjlabs_metadata(tmp_path, robot):
    from handoff_tools.policy import onnx_metadata
    from handoff_tools.policy.contract import load_contract

    result = _cli("policy", "import-mjlab", str(MJLAB_ONNX), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    out = tmp_path / "g1_velocity_flat_2it.handoff.onnx"
    assert f"wrote {out}" in result.stdout
    contract = load_contract(out)
    contract.validate_against(robot)
    contract.validate_onnx_graph()
    mjlab = {k: onnx_metadata.parse_list(v) for k, v in onnx_metadata.read(MJLAB_ONNX).items() if "," in v}
    assert list(contract.joint_names) == mjlab["joint_names"]
    assert [t.name for t in contract.observation.terms] == ["base_ang_vel", "projected_gravity", "joint_pos_rel",
                                                           "joint_vel", "last_action", "velocity_command"]
    assert contract.input_dim == 96 and contract.num_actions == 29
    # gains: mjlab's 3 decimals resolved to the robot's values; action scale kept as mjlab wrote it
    assert [robot.joints[robot.joint_index(j)].kp for j in contract.joint_names] == list(contract.kp)
    assert list(contract.action_scale) == mjlab["action_scale"]
    meta = onnx_metadata.read(out)
    assert meta["observation_names"] == onnx_metadata.read(MJLAB_ONNX)["observation_names"]   # mjlab's keys kept
    prov = json.loads(meta[onnx_metadata.PROVENANCE_KEY])
    assert prov["command"].startswith("handoff policy import-mjlab") and prov["version"] and prov["date"]


def _with_metadata(tmp_path, **changes):
    from handoff_tools.policy import onnx_metadata
    path = tmp_path / "changed.onnx"
    shutil.copyfile(MJLAB_ONNX, path)
    onnx_metadata.attach(path, changes)
    return path


@pytest.mark.parametrize("changes, message", [
    ({"observation_names": "base_lin_vel,base_ang_vel,projected_gravity,joint_pos,joint_vel,actions,command"},
     "observes 'base_lin_vel', which the robot cannot provide"),
    ({"observation_names": "base_ang_vel,projected_gravity,joint_pos,joint_vel,actions,phase"},
     "observation term 'phase' has no runtime equivalent"),
    ({"joint_stiffness": "1.0"}, "kp of left_hip_pitch_joint is 1 but the robot's is 40.179"),
    ({"joint_names": "left_hip_pitch_joint,tail_joint"}, "joints unknown to robot 'g1_29dof': \\['tail_joint'\\]"),
])
def test_import_refuses_what_the_runtime_cannot_run(tmp_path, robot, changes, message):
    from handoff_tools.policy.mjlab_import import MjlabImportError, import_mjlab
    from handoff_tools.policy.contract import ContractError

    with pytest.raises((MjlabImportError, ContractError), match=message):
        import_mjlab(_with_metadata(tmp_path, **changes), tmp_path / "out")
    assert not (tmp_path / "out" / "changed.handoff.onnx").exists()


def test_import_refuses_a_file_without_mjlab_metadata(tmp_path):
    from handoff_tools.policy.onnx_metadata import attach

    path = tmp_path / "ours.onnx"
    shutil.copyfile(MJLAB_ONNX, path)
    import onnx
    model = onnx.load(str(path))
    del model.metadata_props[:]
    onnx.save(model, str(path))
    attach(path, {"run_path": "local"})
    result = _cli("policy", "import-mjlab", str(path))
    assert result.returncode == 2 and "not an mjlab-exported policy: metadata lacks joint_names" in result.stderr


def test_imported_mjlab_policy_runs_in_sim(tmp_path):
    skip_unless_sim_available(RUNTIME, BRIDGE)
    pytest.importorskip("onnxruntime")
    from handoff_tools.policy.mjlab_import import import_mjlab
    from handoff_tools.run_protocol import POLICY_MODE

    policy = import_mjlab(MJLAB_ONNX, tmp_path)
    report, log = tmp_path / "report.json", tmp_path / "run.lcmlog"
    result = _cli("sim", "--policy", str(policy), "--duration", "1", "--command", "0,0,0", "--lockstep",
                  "--report", str(report), "--log", str(log))
    out = f"{result.stdout}\n{result.stderr}"
    assert result.returncode == 0, out
    assert "[sim] policy active" in result.stdout, out
    data = json.loads(report.read_text())
    assert data["policy_started"], out
    assert [e["to"] for e in data["safety_events"]][:2] == ["STAND_UP", "POLICY"], data["safety_events"]

    import lcm
    from handoff_tools.lcm_types import handoff_lcm
    telemetry_t = handoff_lcm().tick_telemetry_t
    ran = [m for m in (telemetry_t.decode(e.data) for e in lcm.EventLog(str(log), "r")
                       if e.channel == "HANDOFF_TELEMETRY") if m.mode == POLICY_MODE and m.policy_ran]
    assert len(ran) >= 10, len(ran)          # >= 0.2 s of 50 Hz evaluations before any fall ends POLICY
    assert all(b.tick - a.tick == DECIMATION for a, b in zip(ran, ran[1:]))
    assert all(m.num_obs == 96 and m.num_actions == 29 for m in ran)
    assert all(math.isfinite(a) for m in ran for a in m.action[:29])
