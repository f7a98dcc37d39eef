"""Teacher training on rsl-rl's own OnPolicyRunner (mjlab's MjlabOnPolicyRunner):
`handoff train teacher-recovery|teacher-loco [--smoke] [--resume] --out DIR`.

Teachers are plain asymmetric actor-critic MLPs (512, 256, 128) ELU with obs normalisation and a
scalar Gaussian std (appendix C.5), so rsl-rl's PPO is used unchanged; the recovery teacher's
algorithm is AmpPPO (handoff_training.amp.ppo). Checkpoints carry a `handoff_teacher` block in
`infos` (task, dims, network, joint order, action slice, observation layout) so that
handoff_training.teachers.checkpoint_teacher can load them as distillation teachers.
A new teacher task = one entry in TEACHER_TASKS.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

import torch

from handoff_training.rl.config import PpoCfg


@dataclass(frozen=True)
class TeacherTask:
    name: str
    env_cfg: Callable[[int, bool], object]      # (num_envs, smoke) -> ManagerBasedRlEnvCfg
    meta: Callable[[], dict]                    # obs layout etc. stored in checkpoints
    algorithm: str = "PPO"
    max_iterations: int = 20_000


def _recovery_cfg(num_envs: int, smoke: bool):
    from handoff_training.amp.discriminator import AmpCfg
    from handoff_training.tasks.recovery_env import RecoveryTaskCfg, recovery_env_cfg
    task = RecoveryTaskCfg(num_envs=num_envs)
    if smoke:   # 100k x 195 x 4 floats is ~300 MB: keep the smoke run small
        task = replace(task, amp=AmpCfg(replay_size=20_000, batch_size=512))
    return recovery_env_cfg(task)


def _recovery_meta() -> dict:
    from handoff_training.tasks.recovery_env import FRAME_DIM, HISTORY
    return {"obs": "recovery_frame", "frame_dim": FRAME_DIM, "history_length": HISTORY, "action_slice": [0, 29]}


def _loco_cfg(num_envs: int, smoke: bool):
    from handoff_training.tasks.loco_env import LocoTaskCfg, loco_env_cfg
    return loco_env_cfg(LocoTaskCfg(num_envs=num_envs))


def _loco_meta() -> dict:
    from handoff_training.tasks.loco_env import FRAME_DIM
    return {"obs": "loco_frame", "frame_dim": FRAME_DIM, "history_length": 1, "action_slice": [0, 15]}


TEACHER_TASKS: dict[str, TeacherTask] = {
    "teacher-recovery": TeacherTask("teacher-recovery", _recovery_cfg, _recovery_meta,
                                    "handoff_training.amp.ppo:AmpPPO", 100_000),
    "teacher-loco": TeacherTask("teacher-loco", _loco_cfg, _loco_meta, "PPO", 20_000),
}

SMOKE_TEACHER = dict(num_envs=16, num_steps_per_env=8, num_mini_batches=2, num_learning_epochs=2, iterations=2)
TEACHER_HIDDEN = (512, 256, 128)


def runner_cfg(task: TeacherTask, ppo: PpoCfg, iterations: int, save_interval: int, seed: int = 42) -> dict:
    from mjlab.rl import RslRlModelCfg, RslRlOnPolicyRunnerCfg, RslRlPpoAlgorithmCfg

    algo = RslRlPpoAlgorithmCfg(
        num_learning_epochs=ppo.num_learning_epochs, num_mini_batches=ppo.num_mini_batches,
        learning_rate=ppo.learning_rate, schedule=ppo.schedule, gamma=ppo.gamma, lam=ppo.lam,
        entropy_coef=ppo.entropy_coef, desired_kl=ppo.desired_kl, max_grad_norm=ppo.max_grad_norm,
        value_loss_coef=ppo.value_loss_coef, use_clipped_value_loss=ppo.use_clipped_value_loss,
        clip_param=ppo.clip_param, class_name=task.algorithm)
    cfg = RslRlOnPolicyRunnerCfg(
        seed=seed, num_steps_per_env=ppo.num_steps_per_env, max_iterations=iterations, save_interval=save_interval,
        experiment_name=task.name, logger="tensorboard", upload_model=False,
        actor=RslRlModelCfg(hidden_dims=TEACHER_HIDDEN, activation="elu", obs_normalization=True,
                            distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0,
                                              "std_type": "scalar"}),
        critic=RslRlModelCfg(hidden_dims=TEACHER_HIDDEN, activation="elu", obs_normalization=True),
        algorithm=algo)
    d = asdict(cfg)
    d["algorithm"]["rnd_cfg"] = None
    d["algorithm"]["symmetry_cfg"] = None
    d["multi_gpu"] = None
    return d


def _runner_class():
    from mjlab.rl.runner import MjlabOnPolicyRunner

    class TeacherRunner(MjlabOnPolicyRunner):
        handoff_meta: dict = {}

        def save(self, path: str, infos=None) -> None:
            super().save(path, {**(infos or {}), "handoff_teacher": self.handoff_meta})

    return TeacherRunner


def train_teacher(task_name: str, out: str | Path, smoke: bool = False, num_envs: int | None = None,
                  iterations: int | None = None, save_interval: int | None = None, device: str = "cpu",
                  resume: bool = False, seed: int = 42) -> dict:
    os.environ.setdefault("WANDB_MODE", "disabled")
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.rl import RslRlVecEnvWrapper

    from handoff_training.tasks.student_env import JOINT_NAMES

    task = TEACHER_TASKS[task_name]
    ppo, iters, save_every = PpoCfg(), task.max_iterations, 50
    if smoke:
        s = SMOKE_TEACHER
        ppo = replace(ppo, num_envs=s["num_envs"], num_steps_per_env=s["num_steps_per_env"],
                      num_mini_batches=s["num_mini_batches"], num_learning_epochs=s["num_learning_epochs"])
        iters, save_every = s["iterations"], 1
    if num_envs:
        ppo = replace(ppo, num_envs=num_envs)
    iters = iterations or iters
    save_every = save_interval or save_every
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    env_cfg = task.env_cfg(ppo.num_envs, smoke)
    env_cfg.seed = seed
    env = RslRlVecEnvWrapper(ManagerBasedRlEnv(cfg=env_cfg, device=device))
    cfg = runner_cfg(task, ppo, iters, save_every, seed)
    runner = _runner_class()(env, cfg, str(out), device)
    runner.handoff_meta = {"task": task_name, "actor_obs_dim": int(env.get_observations()["actor"].shape[1]),
                           "num_actions": int(env.num_actions), "hidden_dims": list(TEACHER_HIDDEN),
                           "activation": "elu", "obs_normalization": True, "joint_names": list(JOINT_NAMES),
                           **task.meta()}
    if resume:
        ckpts = sorted(out.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[-1]))
        if ckpts:
            runner.load(str(ckpts[-1]))
            print(f"[train] resumed from {ckpts[-1]}", flush=True)
    t0 = time.perf_counter()
    runner.learn(iters)
    wall = time.perf_counter() - t0
    steps = iters * ppo.num_steps_per_env * env.num_envs
    summary = {"task": task_name, "iterations": iters, "num_envs": env.num_envs,
               "env_steps_per_s_incl_learning": steps / wall, "wall_s": wall,
               "checkpoint": str(sorted(out.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[-1]))[-1])}
    amp = getattr(env.unwrapped, "amp", None)
    if amp is not None:
        summary["amp_motion"] = {k: v for k, v in env.unwrapped.amp_motion_info.items() if k != "clips"}
        summary["amp_clips"] = len(env.unwrapped.amp_motion_info["clips"])
        summary["amp_policy_replay"] = len(amp.policy)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    env.close()
    return summary
