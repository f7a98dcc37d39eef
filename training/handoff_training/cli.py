"""`handoff train` / `handoff export` (registered by handoff_tools.cli)."""
from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace

TASKS = ("student", "teacher-wbc", "teacher-loco", "teacher-recovery")


def add_parsers(sub) -> None:
    train = sub.add_parser("train", help="train a HANDOFF policy on mjlab (PPO + context-gated KL)")
    train.add_argument("task", choices=TASKS)
    train.add_argument("--out", required=True, help="run folder: checkpoints, TensorBoard curves, summary")
    train.add_argument("--smoke", action="store_true", help="CPU few-iteration run (16 envs, 3 iterations)")
    train.add_argument("--resume", action="store_true", help="continue from the newest model_*.pt in --out")
    train.add_argument("--num-envs", type=int, default=None)
    train.add_argument("--iterations", type=int, default=None)
    train.add_argument("--save-interval", type=int, default=None)
    train.add_argument("--distill", choices=("walker", "handoff"), default="walker")
    train.add_argument("--device", default=None, help="cpu or cuda:0 (default: cuda if available)")
    train.set_defaults(func=cmd_train)
    export = sub.add_parser("export", help="export a trained student to ONNX with its runtime contract")
    export.add_argument("checkpoint", metavar="RUN_OR_CHECKPOINT")
    export.add_argument("-o", "--output", required=True, metavar="policy.onnx")
    export.set_defaults(func=cmd_export)


def cmd_train(args: argparse.Namespace) -> int:
    os.environ.setdefault("WANDB_MODE", "disabled")
    import torch

    from handoff_training.rl.config import SMOKE, SMOKE_PPO, TrainCfg
    from handoff_training.rl.trainer import Trainer

    if args.task != "student":
        print(f"error: task '{args.task}' is not implemented yet (issue 6); available: student", file=sys.stderr)
        return 2
    cfg = TrainCfg(task=args.task, distill=args.distill)
    if args.smoke:
        cfg = replace(cfg, **SMOKE, ppo=replace(cfg.ppo, **SMOKE_PPO))
    if args.num_envs:
        cfg = replace(cfg, ppo=replace(cfg.ppo, num_envs=args.num_envs))
    if args.iterations:
        cfg = replace(cfg, max_iterations=args.iterations)
    if args.save_interval:
        cfg = replace(cfg, save_interval=args.save_interval)
    device = args.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    if device == "cpu":
        torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    trainer = Trainer(cfg, args.out, device=device, resume=args.resume)
    try:
        summary = trainer.learn()
    except KeyboardInterrupt:   # time budget (timeout --signal=INT) or Ctrl-C: keep what was learned
        path = trainer.save()
        print(f"[train] interrupted at iteration {trainer.iteration}; saved {path}", flush=True)
        return 130
    trainer.save()
    print(json.dumps({"out": args.out, "iteration": trainer.iteration,
                      "env_steps_per_s": round(summary.get("env_steps_per_s", 0.0), 1)}))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from handoff_training.export import ExportError, export_checkpoint

    try:
        report = export_checkpoint(args.checkpoint, args.output)
    except (ExportError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=1))
    return 0
