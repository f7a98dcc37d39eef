"""The paper's pipeline end to end on CPU through training/scripts/paper_stage.sh: the three
teacher stages (one smoke iteration each), then the student stage with the full context-gated
distillation from those checkpoints, data-parallel over 2 processes (torchrun, gloo), and its
export. Asserts the plumbing (each teacher loaded from its own checkpoint format, every KL term
and gate loss logged, recovery-flagged envs present, a runtime-loadable ONNX), not learning."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "training" / "scripts" / "paper_stage.sh"
pytest.importorskip("mjlab")


def _stage(stage, out, gpus="1", timeout=400):
    env = dict(os.environ, CUDA_VISIBLE_DEVICES="", PYTHON=sys.executable, EVAL="0",
               EXTRA="--smoke --iterations 1 --num-envs 4 --device cpu" if stage != "student" else
               "--smoke --iterations 1 --num-envs 8 --device cpu")
    proc = subprocess.run([str(SCRIPT), stage, str(out), gpus], env=env, capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


@pytest.mark.slow
def test_paper_stages_train_three_teachers_then_the_student_on_two_ranks(tmp_path):
    for stage in ("teacher-wbc", "teacher-loco", "teacher-recovery"):
        _stage(stage, tmp_path)
    stdout = _stage("student", tmp_path, gpus="2")
    assert "[train] it 1/1" in stdout and "torch.distributed.run" in stdout
    student = tmp_path / "student"
    summary = json.loads((student / "summary.json").read_text())
    for key in ("kl_body", "kl_arm", "kl_amp", "load_balance", "recovery_routing", "gate_wbc", "gate_loco",
                "gate_amp"):
        assert key in summary, (key, sorted(summary))
    assert 0.0 < summary["recover_fraction"] < 1.0          # 20 % of envs flagged at reset
    assert abs(summary["gate_wbc"] + summary["gate_loco"] + summary["gate_amp"] - 1.0) < 1e-5
    assert json.loads((student / "train_cfg.json").read_text())["distill"] == "handoff"
    rt = pytest.importorskip("handoff_tools._runtime")
    contract = rt.PolicyContract.load(str(student / "handoff_student.onnx"))
    assert (contract.observation_dim, contract.num_actions) == (1177, 29)
