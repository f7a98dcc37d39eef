"""The paper's full distillation on CPU: the three teachers trained (one smoke iteration each:
`handoff train teacher-wbc|teacher-loco|teacher-recovery`), then `handoff train student
--distill handoff --teacher wbc=.. --teacher loco=.. --teacher amp=..` for one iteration. Asserts
the plumbing (each teacher loaded from its own checkpoint format, every KL term and gate loss
logged, recovery-flagged envs present), not learning."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "training"))
pytest.importorskip("mjlab")

ENV = dict(os.environ, CUDA_VISIBLE_DEVICES="", WANDB_MODE="disabled",
           PYTHONPATH=os.pathsep.join([str(ROOT / "python"), str(ROOT / "training")]))


def _train(*args, timeout=300):
    proc = subprocess.run([sys.executable, "-m", "handoff_tools.cli", "train", *args], env=ENV, capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


@pytest.mark.slow
def test_three_teacher_distillation_runs_from_trained_teachers(tmp_path):
    for task in ("teacher-wbc", "teacher-loco", "teacher-recovery"):
        _train(task, "--smoke", "--num-envs", "4", "--iterations", "1", "--out", str(tmp_path / task))
    out = tmp_path / "student"
    stdout = _train("student", "--smoke", "--distill", "handoff", "--num-envs", "16", "--iterations", "1",
                    "--teacher", f"wbc={tmp_path / 'teacher-wbc'}", "--teacher", f"loco={tmp_path / 'teacher-loco'}",
                    "--teacher", f"amp={tmp_path / 'teacher-recovery'}", "--out", str(out))
    assert "[train] it 1/1" in stdout
    summary = json.loads((out / "summary.json").read_text())
    for key in ("kl_body", "kl_arm", "kl_amp", "load_balance", "recovery_routing", "gate_wbc", "gate_loco",
                "gate_amp"):
        assert key in summary, (key, sorted(summary))
    assert 0.0 < summary["recover_fraction"] < 1.0          # 20 % of envs flagged at reset
    assert abs(summary["gate_wbc"] + summary["gate_loco"] + summary["gate_amp"] - 1.0) < 1e-5
    assert json.loads((out / "train_cfg.json").read_text())["distill"] == "handoff"
