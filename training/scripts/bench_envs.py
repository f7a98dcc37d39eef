"""Env-steps/s of a task on this machine: `bench_envs.py {mjlab-g1-flat|student} [--envs 16] [--steps 100]`.

Steps the env with zero actions (policy cost excluded) after a warm-up, so the number is
what the simulation + our managers (observations, rewards, commands, teachers) cost.
"""
from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("CUDA_VISIBLE_DEVICES", "")
os.environ.setdefault("WANDB_MODE", "disabled")


def make_cfg(task: str, num_envs: int):
    if task == "mjlab-g1-flat":
        from mjlab.tasks.velocity.config.g1.env_cfgs import unitree_g1_flat_env_cfg
        cfg = unitree_g1_flat_env_cfg()
    elif task == "student":
        from handoff_training.tasks.student_env import student_env_cfg
        cfg = student_env_cfg()
    else:
        raise SystemExit(f"unknown task {task}")
    cfg.scene.num_envs = num_envs
    return cfg


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("task")
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--warmup", type=int, default=10)
    args = parser.parse_args()
    import torch
    from mjlab.envs import ManagerBasedRlEnv

    torch.set_num_threads(1)
    env = ManagerBasedRlEnv(cfg=make_cfg(args.task, args.envs), device="cpu")
    env.reset()
    act = torch.zeros(args.envs, env.action_manager.total_action_dim)
    for _ in range(args.warmup):
        env.step(act)
    t0 = time.perf_counter()
    for _ in range(args.steps):
        env.step(act)
    dt = time.perf_counter() - t0
    result = {"task": args.task, "envs": args.envs, "steps": args.steps,
              "env_steps_per_s": round(args.envs * args.steps / dt, 1)}
    print(json.dumps(result))


if __name__ == "__main__":
    main()
