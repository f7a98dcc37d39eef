"""Loco + recovery teacher tasks: reward mix weights, and tiny mjlab smoke runs (train, checkpoint,
teacher export, load as a distillation teacher)."""
import os
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "training"))
pytest.importorskip("mjlab")
os.environ.setdefault("WANDB_MODE", "disabled")


def test_recovery_reward_mix_weights():
    from handoff_training.tasks.recovery_env import B3_WEIGHTS, mix_weights
    w, style = mix_weights(B3_WEIGHTS, 0.75, 0.1)
    assert style == pytest.approx(0.025)
    assert w["is_terminated"] == pytest.approx(-150.0) and w["track_root_height"] == pytest.approx(0.75)
    # summing the manager's terms: style * r_disc + sum_i w_i r_i == (1 - l) 0.1 r_disc + l r_task
    r_disc, r_terms = 0.6, {k: 0.1 * (i + 1) for i, k in enumerate(B3_WEIGHTS)}
    r_task = sum(B3_WEIGHTS[k] * v for k, v in r_terms.items())
    assert style * r_disc + sum(w[k] * v for k, v in r_terms.items()) == pytest.approx(0.25 * 0.1 * r_disc + 0.75 * r_task)


def test_loco_b2_table():
    from handoff_training.tasks.loco_env import B2_WEIGHTS, FRAME_DIM, LocoTaskCfg
    assert FRAME_DIM == 86 and LocoTaskCfg().pose_weight == (-0.15, -0.5)
    assert (B2_WEIGHTS["foot_clearance"], B2_WEIGHTS["termination_penalty"], B2_WEIGHTS["joint_acc_l2"]) == (-6.0, -200.0, -2.5e-7)


@pytest.mark.slow
def test_recovery_teacher_smoke(tmp_path):
    from handoff_training.rl.teacher_runner import train_teacher
    from handoff_training.teachers.checkpoint_teacher import CheckpointTeacher, export_teacher, is_teacher_checkpoint
    s = train_teacher("teacher-recovery", tmp_path, smoke=True, num_envs=4, iterations=1)
    ckpt = Path(s["checkpoint"])
    assert is_teacher_checkpoint(ckpt) and s["amp_policy_replay"] > 0 and list(tmp_path.glob("events.out.*"))
    data = torch.load(ckpt, weights_only=False)
    assert "amp_state_dict" in data and data["infos"]["handoff_teacher"]["actor_obs_dim"] == 384
    rep = export_teacher(ckpt, tmp_path / "rec.onnx")
    assert rep["parity_max_abs_diff"] <= 1e-5 and rep["num_actions"] == 29
    n = 3
    p = {"joint_pos_rel": torch.zeros(n, 29), "joint_vel": torch.zeros(n, 29), "projected_gravity": torch.zeros(n, 3),
         "base_ang_vel": torch.zeros(n, 3), "last_action": torch.zeros(n, 29)}
    t = CheckpointTeacher(ckpt, type("E", (), {"num_envs": n})())
    mean, std = t(p, torch.zeros(n, 10))
    assert mean.shape == (n, 29) and std.shape == (29,) and (std > 0).all()
    assert t.observation(p, torch.zeros(n, 10)).shape == (n, 384)


@pytest.mark.slow
def test_loco_teacher_smoke(tmp_path):
    from handoff_training.rl.teacher_runner import train_teacher
    from handoff_training.teachers.checkpoint_teacher import load_teacher_actor
    s = train_teacher("teacher-loco", tmp_path, smoke=True, num_envs=4, iterations=1)
    model, meta, _ = load_teacher_actor(s["checkpoint"])
    assert (meta["actor_obs_dim"], meta["num_actions"], meta["action_slice"]) == (86, 15, [0, 15])
