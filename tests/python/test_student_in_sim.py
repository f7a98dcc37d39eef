"""The exported student runs in `handoff sim --lockstep` over the C++ runtime.

A randomly initialised student is exported with `handoff_training.export.export_actor`
(ONNX + the HANDOFF contract in its metadata, parity-checked), then run for 1 s of policy
time under a full 10-D command. Asserted on the pipeline, not on walking (a random policy
may fall): the runtime loads the ONNX with its embedded contract, goes STAND_UP -> POLICY,
evaluates the policy on every 10th tick (telemetry policy_ran, 50 Hz of a 500 Hz loop) with
10-D commands and 1177-D observations, and the run ends cleanly (rc 0, shutdown events only).
`handoff sim` makes its own private user+network namespace (`--netns private`).
"""

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO_ROOT, skip_unless_sim_available

RUNTIME = REPO_ROOT / "build" / "release" / "runtime" / "handoff-runtime"
BRIDGE = REPO_ROOT / "build" / "release" / "runtime" / "handoff-sim-bridge"
POLICY_SECONDS = 1.0
COMMAND = (0.3, 0.0, 0.1, 0.74, 0.25, 0.2, 0.1, 0.25, -0.2, 0.1)   # vx vy wz z pl(xyz) pr(xyz)
DECIMATION = 10


def _skip_unless_available():
    skip_unless_sim_available(RUNTIME, BRIDGE)
    pytest.importorskip("onnxruntime")
    pytest.importorskip("torch")


def test_random_student_runs_in_sim(tmp_path):
    _skip_unless_available()
    import torch

    from handoff_tools.run_protocol import POLICY_MODE

    from handoff_training.export import export_actor
    from handoff_training.models.student import StudentActor

    torch.manual_seed(0)
    onnx_path = tmp_path / "student_random.onnx"
    exported = export_actor(StudentActor(), onnx_path, name="handoff-student-random")
    assert exported["obs_dim"] == 11 * 107 and exported["num_actions"] == 29

    report, log = tmp_path / "report.json", tmp_path / "run.lcmlog"
    cmd = [sys.executable, "-m", "handoff_tools.cli", "sim", "--policy", str(onnx_path),
           "--duration", str(POLICY_SECONDS), "--command", ",".join(str(v) for v in COMMAND), "--lockstep",
           "--report", str(report), "--log", str(log)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO_ROOT / "python"), str(REPO_ROOT / "training")]))
    result = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT, env=env, timeout=120)
    out = f"{result.stdout}\n{result.stderr}"
    assert result.returncode == 0, f"handoff sim failed ({result.returncode}):\n{out}"
    assert "[sim] policy active" in result.stdout, out

    data = json.loads(report.read_text())
    assert data["policy_started"], out
    assert data["duration_s"] >= POLICY_SECONDS - 0.05, data["duration_s"]
    modes = [e["to"] for e in data["safety_events"]]
    assert modes[:2] == ["STAND_UP", "POLICY"], data["safety_events"]
    if not data["fell"]:   # a fall may end POLICY (damping); otherwise only the shutdown follows
        assert all(e["reason"].startswith(("shutdown", "operator damp")) for e in data["safety_events"][2:]), \
            data["safety_events"]

    # Telemetry straight from the log: the policy runs on every 10th tick in POLICY mode.
    import lcm
    from handoff_tools.lcm_types import handoff_lcm
    telemetry_t = handoff_lcm().tick_telemetry_t
    ticks = []
    for event in lcm.EventLog(str(log), "r"):
        if event.channel == "HANDOFF_TELEMETRY":
            msg = telemetry_t.decode(event.data)
            if msg.mode == POLICY_MODE:
                ticks.append((int(msg.tick), bool(msg.policy_ran), msg))
    assert ticks, "no POLICY-mode telemetry"
    ran = [t for t, r, _ in ticks if r]
    # >= 0.8 s of 50 Hz evaluations (the run's stop lands within a few control periods of 1 s of sim time)
    assert len(ran) >= int(0.8 * POLICY_SECONDS * 50), (len(ran), len(ticks))
    assert abs(len(ran) - len(ticks) / DECIMATION) <= 1, (len(ran), len(ticks))
    phase = ran[0] % DECIMATION
    assert all((t % DECIMATION == phase) == r for t, r, _ in ticks), "policy_ran is not every 10th tick"
    assert all(b - a == DECIMATION for a, b in zip(ran, ran[1:])), "policy evaluations missing or irregular"
    last = [m for _, r, m in ticks if r][-1]
    assert last.num_obs == 11 * 107 and last.num_actions == 29
    assert [round(v, 4) for v in last.command[:10]] == [round(v, 4) for v in COMMAND], list(last.command)
    assert all(abs(a) < 1e3 for a in last.action[:29])
