"""HANDOFF's four training tasks as mjlab task IDs, so mjlab's own train script runs them,
multi-GPU included (its launcher, torchrunx, starts one process per GPU):

    python -m mjlab.scripts.train Handoff-Teacher-WBC-G1 --gpu-ids 0 1 2 3
    python -m mjlab.scripts.train Handoff-Teacher-Loco-G1 --gpu-ids all
    python -m mjlab.scripts.train Handoff-Teacher-Recovery-G1
    python -m mjlab.scripts.train Handoff-Student-G1          # walker-teacher distillation

mjlab imports this module through the `mjlab.tasks` entry point (pyproject.toml). Configs are
the paper's scale (4096 envs, appendix C.5 PPO). The loco and recovery teachers run on rsl-rl's
runner (rsl-rl averages their gradients across GPUs); the WBC teacher and the student run on our
trainer (MoE student, context-gated KL; rl/distributed.py averages across GPUs) through
`HandoffRunner`, which maps mjlab's runner config onto TrainCfg: seed, iterations, save
interval, steps per env and the PPO numbers carry over; the actor/critic blocks of that config
do not apply (the networks are the paper's, models/student.py and models/wbc_actor.py). The full
three-teacher student needs teacher checkpoints: `training/scripts/paper_stage.sh student` or
`handoff train student --distill handoff --teacher ...`. Checkpoints of every route are the same
format, so `--teacher loco=DIR` and `handoff export` take either.
"""
from __future__ import annotations

from dataclasses import fields, replace

from mjlab.tasks.registry import list_tasks, register_mjlab_task

from handoff_training.rl.config import PpoCfg, TrainCfg
from handoff_training.rl.student import distillation_cfg_for, make_student_trainer, student_env_cfg_for, student_task
from handoff_training.rl.teacher_runner import TEACHER_TASKS, TeacherTask, _runner_class, runner_cfg_object
from handoff_training.rl.wbc import make_wbc_trainer
from handoff_training.tasks.wbc.env_cfg import wbc_env_cfg

TASK_IDS = {"teacher-wbc": "Handoff-Teacher-WBC-G1", "teacher-loco": "Handoff-Teacher-Loco-G1",
            "teacher-recovery": "Handoff-Teacher-Recovery-G1", "student": "Handoff-Student-G1"}
PLAY_ENVS = 16


def _train_cfg(agent: dict, task: str, num_envs: int):
    """mjlab's runner config (as a dict) -> our TrainCfg."""
    algo = agent.get("algorithm", {})
    ppo = replace(PpoCfg(), num_envs=num_envs, num_steps_per_env=int(agent["num_steps_per_env"]),
                  **{f.name: algo[f.name] for f in fields(PpoCfg) if f.name in algo})
    return TrainCfg(task=task, max_iterations=int(agent["max_iterations"]), save_interval=int(agent["save_interval"]),
                    seed=int(agent["seed"]), ppo=ppo)


def _handoff_runner(task: str):
    class HandoffRunner:
        """mjlab's runner interface over our trainer (construct, load, learn)."""

        def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu", **_):
            cfg = _train_cfg(train_cfg, task, env.num_envs)
            make = make_wbc_trainer if task == "teacher-wbc" else make_student_trainer
            self.trainer = make(cfg, log_dir, device=device, env=env)

        def add_git_repo_to_log(self, *_):
            pass

        def load(self, path: str) -> None:
            self.trainer.load(path)

        def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False):
            return self.trainer.learn(num_learning_iterations)   # saves on its last iteration

    HandoffRunner.__name__ = HandoffRunner.__qualname__ = "HandoffRunner"
    return HandoffRunner


def _rl_cfg(task: str, iterations: int):
    """mjlab's runner config carrying our PPO numbers (appendix C.5)."""
    return runner_cfg_object(TeacherTask(task, None, None), PpoCfg(), iterations, 50)


def register() -> None:
    n = PpoCfg().num_envs
    for name, task_id in TASK_IDS.items():
        if task_id in list_tasks():
            continue
        if name in TEACHER_TASKS:                 # rsl-rl's runner
            task = TEACHER_TASKS[name]
            register_mjlab_task(task_id=task_id, env_cfg=task.env_cfg(n, False), play_env_cfg=task.env_cfg(PLAY_ENVS, False),
                                rl_cfg=runner_cfg_object(task, PpoCfg(), task.max_iterations, 50),
                                runner_cls=_runner_class(name))
            continue
        if name == "teacher-wbc":
            env, play = wbc_env_cfg(n), wbc_env_cfg(PLAY_ENVS)
        else:
            cfg = TrainCfg()
            task = student_task(distillation_cfg_for(cfg), None, cfg.domain_rand)
            env = student_env_cfg_for(cfg, task)
            play = student_env_cfg_for(TrainCfg(ppo=PpoCfg(num_envs=PLAY_ENVS)), task)
        register_mjlab_task(task_id=task_id, env_cfg=env, play_env_cfg=play,
                            rl_cfg=_rl_cfg(name, TrainCfg().max_iterations), runner_cls=_handoff_runner(name))


register()
