"""mjlab task IDs for the teachers that train on rsl-rl's runner, so mjlab's own train script
runs them, multi-GPU included (its launcher starts one process per GPU; rsl-rl averages the
gradients):

    python -m mjlab.scripts.train Handoff-Teacher-Loco-G1 --gpu-ids 0 1 2 3
    python -m mjlab.scripts.train Handoff-Teacher-Recovery-G1 --gpu-ids all

mjlab imports this module through the `mjlab.tasks` entry point (pyproject.toml). The configs
are the ones `handoff train teacher-loco|teacher-recovery` uses at the paper's scale (4096 envs,
appendix C.5 PPO), and checkpoints carry the same `handoff_teacher` block, so either kind of run
serves `handoff train student --teacher loco=DIR`. The WBC teacher and the student run on our
own trainer (rl/trainer.py: MoE student, context-gated KL), not on rsl-rl's runner.
"""
from __future__ import annotations

TASK_IDS = {"teacher-loco": "Handoff-Teacher-Loco-G1", "teacher-recovery": "Handoff-Teacher-Recovery-G1"}
PLAY_ENVS = 16


def register() -> None:
    from mjlab.tasks.registry import list_tasks, register_mjlab_task

    from handoff_training.rl.config import PpoCfg
    from handoff_training.rl.teacher_runner import TEACHER_TASKS, _runner_class, runner_cfg_object

    ppo = PpoCfg()
    for name, task_id in TASK_IDS.items():
        if task_id in list_tasks():
            continue
        task = TEACHER_TASKS[name]
        play = task.env_cfg(PLAY_ENVS, False)
        register_mjlab_task(task_id=task_id, env_cfg=task.env_cfg(ppo.num_envs, False), play_env_cfg=play,
                            rl_cfg=runner_cfg_object(task, ppo, task.max_iterations, 50),
                            runner_cls=_runner_class(name))


register()
