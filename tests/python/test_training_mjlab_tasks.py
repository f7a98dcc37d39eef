"""The rsl-rl teachers as registered mjlab task IDs: mjlab's own train script (the one with
the multi-GPU launcher) trains them, and its checkpoints serve as distillation teachers."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "training"))
pytest.importorskip("mjlab")


def test_teachers_are_registered_with_the_paper_scale_configs():
    from mjlab.tasks.registry import list_tasks, load_env_cfg, load_rl_cfg, load_runner_cls

    import handoff_training.mjlab_tasks as tasks
    tasks.register()                                  # idempotent (mjlab's entry point ran it already)
    for task_id in tasks.TASK_IDS.values():
        assert task_id in list_tasks()
        assert load_env_cfg(task_id).scene.num_envs == 4096
        assert load_env_cfg(task_id, play=True).scene.num_envs == tasks.PLAY_ENVS
        rl = load_rl_cfg(task_id)
        assert (rl.num_steps_per_env, rl.algorithm.num_learning_epochs, rl.algorithm.num_mini_batches) == (24, 5, 4)
        assert load_runner_cls(task_id).__name__ == "TeacherRunner"
    assert load_rl_cfg("Handoff-Teacher-Recovery-G1").algorithm.class_name == "handoff_training.amp.ppo:AmpPPO"


@pytest.mark.slow
def test_mjlab_train_script_writes_a_teacher_checkpoint(tmp_path):
    from handoff_training.teachers.checkpoint_teacher import is_teacher_checkpoint, load_teacher_actor
    env = dict(os.environ, CUDA_VISIBLE_DEVICES="", WANDB_MODE="disabled")
    proc = subprocess.run([sys.executable, "-m", "mjlab.scripts.train", "Handoff-Teacher-Loco-G1", "--gpu-ids", "None",
                           "--env.scene.num-envs", "4", "--agent.num-steps-per-env", "8",
                           "--agent.max-iterations", "1", "--agent.save-interval", "1",
                           "--log-root", str(tmp_path)], env=env, capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    ckpts = sorted(tmp_path.glob("teacher-loco/*/model_*.pt"))
    assert ckpts and is_teacher_checkpoint(ckpts[-1])
    _, meta, _ = load_teacher_actor(ckpts[-1])
    assert (meta["task"], meta["num_actions"], meta["action_slice"]) == ("teacher-loco", 15, [0, 15])
