"""A WBC teacher run: PPO (appendix C.5) on the WBC task with the WBC actor and no teachers."""
from __future__ import annotations

import json
from dataclasses import asdict

from mjlab.envs import ManagerBasedRlEnv
from mjlab.rl import RslRlVecEnvWrapper

from handoff_training.distill.loss import DistillationCfg, DistillationLoss
from handoff_training.models.student import Critic
from handoff_training.models.wbc_actor import WbcActor, WbcActorCfg
from handoff_training.rewards.stability import StabilityCfg
from handoff_training.rl.config import TrainCfg
from handoff_training.rl.trainer import Trainer, no_context, start_run
from handoff_training.tasks.randomization import DomainRandCfg
from handoff_training.tasks.wbc.config import WbcTaskCfg, motion_data_cfg
from handoff_training.tasks.wbc.env_cfg import wbc_env_cfg

# One expert and no KL terms: the distillation loss adds nothing, the loop is plain PPO.
NO_DISTILLATION = DistillationCfg(experts=("wbc",), load_balance_experts=("wbc",), routing_expert=None,
                                  load_balance_coef=0.0, routing_coef=0.0)


def make_wbc_trainer(cfg: TrainCfg, out, device: str = "cpu", resume: bool = False, task: WbcTaskCfg | None = None,
                     env=None) -> Trainer:
    """`env`: an already built RslRlVecEnvWrapper of the WBC env (mjlab's train script); None builds it."""
    dist, device, out = start_run(cfg, out, device)
    task = task or WbcTaskCfg(stability=StabilityCfg(enabled=bool(cfg.stability)),
                              domain_rand=DomainRandCfg(enabled=bool(cfg.domain_rand)), clips=tuple(cfg.clips))
    if env is None:
        env_cfg = wbc_env_cfg(cfg.ppo.num_envs, task)
        env_cfg.seed = cfg.seed + dist.rank
        env = RslRlVecEnvWrapper(ManagerBasedRlEnv(cfg=env_cfg, device=device))
    obs = env.get_observations()
    actor = WbcActor(WbcActorCfg(history_length=task.history_length)).to(device)
    assert obs["actor"].shape[1] == actor.cfg.obs_dim, obs["actor"].shape
    critic = Critic(obs["critic"].shape[1]).to(device)
    robot = env.unwrapped.scene["robot"]
    meta = {"actor_cfg": asdict(actor.cfg), "motion": motion_data_cfg(task),
            "default_joint_pos": robot.data.default_joint_pos[0].cpu(), "joint_names": list(robot.joint_names)}
    record = {**asdict(cfg), "wbc_task": json.loads(json.dumps(asdict(task), default=str))}
    return Trainer(cfg, out, env, actor, critic, DistillationLoss(NO_DISTILLATION), dist=dist, device=device,
                   context=no_context, kind="teacher-wbc", checkpoint_meta=meta, record=record, resume=resume)
