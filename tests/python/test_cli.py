"""The `handoff` CLI: policy inspect and the sim front end's input checks."""

import os
import subprocess
import sys

import pytest
import yaml

from conftest import HOLOSOMA_CONTRACT, REPO_ROOT
from handoff_tools.cli import main


def run_cli(*args, timeout=60):
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    return subprocess.run([sys.executable, "-m", "handoff_tools.cli", *args], capture_output=True, text=True,
                          cwd=REPO_ROOT, env=env, timeout=timeout)


def test_inspect_by_name():
    result = run_cli("policy", "inspect", "holosoma-g1-walk")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for text in ("holosoma-g1-walk", "actor_obs [1, 100]", "action [1, 29]", "20.0 ms", "left_knee_joint",
                 "projected_gravity", "term_major", "hold", "OK: contract matches robot 'g1_29dof'"):
        assert text in out, text
    # term offsets: projected_gravity sits at 95 in holosoma's sorted order
    assert any(line.split()[:2] == ["95", "projected_gravity"] for line in out.splitlines())


def test_inspect_template_without_onnx(capsys):
    assert main(["policy", "inspect", str(REPO_ROOT / "config/policies/handoff_student.template.yaml")]) == 0
    assert "= 1177" in capsys.readouterr().out


def test_inspect_missing_file(capsys):
    assert main(["policy", "inspect", "no/such/contract.yaml"]) != 0
    err = capsys.readouterr().err
    assert "no/such/contract.yaml" in err and "no such file" in err


def test_inspect_mismatching_contract(tmp_path, capsys):
    data = yaml.safe_load(HOLOSOMA_CONTRACT.read_text())
    data["kp"][3] = 50.0
    data["onnx"]["file"] = "pkg:holosoma_inference/models/loco/g1_29dof/ppo_g1_29dof.onnx"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    assert main(["policy", "inspect", str(bad)]) == 1
    assert "kp of left_knee_joint is 50" in capsys.readouterr().err


@pytest.mark.parametrize("command, message", [
    ("nan,0,0", "component 0 is nan, not a finite number"),
    ("0.5,0", "expected 3 values (vx,vy,wz) or 10"),
    ("0,0,0,0.7", "expected 3 values"),
    ("fast,0,0", "component 0 'fast' is not a number"),
    ("0,inf,0", "component 1 is inf"),
])
def test_sim_bad_command_fails_before_starting(command, message):
    result = run_cli("sim", "--policy", "holosoma-g1-walk", "--duration", "1", "--command", command)
    assert result.returncode != 0
    assert message in result.stderr
    assert "standing up" not in result.stdout      # nothing was launched


def test_sim_bad_schedule(tmp_path):
    schedule = tmp_path / "s.yaml"
    schedule.write_text(yaml.safe_dump([{"t": 0, "command": [0, 0, 0]}, {"t": -1, "command": [0.5, 0, 0]}]))
    result = run_cli("sim", "--schedule", str(schedule), "--duration", "1")
    assert result.returncode != 0 and "[1].t" in result.stderr


def test_sim_bad_policy():
    result = run_cli("sim", "--policy", "nope", "--duration", "1")
    assert result.returncode != 0 and "not a registered name" in result.stderr


def test_netns_reexec_command_keeps_args():
    from handoff_tools.sim.run import netns_reexec_command
    cmd = netns_reexec_command(["sim", "--policy", "x", "--netns", "private", "--command", "0.5,0,0"])
    assert cmd[:4] == ["unshare", "-rn", "sh", "-c"]
    script = cmd[4]
    assert "ip route add 239.0.0.0/8 dev lo" in script
    assert script.endswith("-m handoff_tools.cli sim --policy x --command 0.5,0,0 --netns inside")


def test_sim_in_loop_smoke(requires_runtime_binary, tmp_path):
    """Full run with the C++ binaries (skips until they are built)."""
    report = tmp_path / "report.json"
    result = run_cli("sim", "--policy", "holosoma-g1-walk", "--duration", "3", "--command", "0.3,0,0",
                     "--lockstep", "--report", str(report), "--log", str(tmp_path / "run.lcmlog"), timeout=300)
    assert result.returncode == 0, result.stderr
    assert "[sim] policy active" in result.stdout and report.is_file()
