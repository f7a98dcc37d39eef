"""PPO + context-gated KL distillation for the student on an mjlab env.

rsl-rl's PPO stores no teacher outputs or routing context, so this loop keeps rsl-rl's
algorithm (clipped surrogate, clipped value loss, entropy, adaptive-KL learning rate,
GAE with time-out bootstrapping, per-step normaliser updates) and adds the distillation
objective (handoff_training.distill) to every mini-batch loss. Samples taken while an env's fall
delay ignores the action (limp) are left out of the advantage normalisation, the surrogate and
the entropy bonus (rl/masking.py); they stay in the value loss and the distillation terms.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

import torch

from handoff_training.distill.loss import (DistillationLoss, handoff_distillation_cfg, walker_distillation_cfg,
                                          walker_whole_body_distillation_cfg)
from handoff_training.errors import TrainingError
from handoff_training.models.student import Critic, StudentActor, StudentCfg
from handoff_training.rl import distributed
from handoff_training.rl.config import TrainCfg
from handoff_training.rl.masking import clipped_surrogate, masked_entropy, normalize_advantages
from handoff_training.tasks.delayed_fall import action_ignored


def distillation_cfg_for(cfg: TrainCfg):
    """The distillation (teachers, KL terms, context channels) a run config asks for."""
    from handoff_training.teachers.checkpoint_teacher import loco_recovery_distillation_cfg
    if cfg.ablation:
        from handoff_training.ablations import distillation_cfg, resolve
        return distillation_cfg(resolve(cfg.ablation), cfg.kl_anneal_updates)
    return {"walker": walker_distillation_cfg, "walker-whole-body": walker_whole_body_distillation_cfg,
            "handoff": handoff_distillation_cfg,
            "loco-recovery": loco_recovery_distillation_cfg}[cfg.distill](cfg.kl_anneal_updates)


def student_env_cfg_for(cfg: TrainCfg, task=None, rank: int = 0):
    """The student env config of a run (ablation row / stability stack / fall-delay masks)."""
    from handoff_training.tasks.student_env import finalize_rewards, student_env_cfg

    if cfg.task != "student":
        raise TrainingError(f"task '{cfg.task}' is not implemented yet (available: student)")
    env_cfg = student_env_cfg(cfg.ppo.num_envs, task)
    if cfg.ablation:
        from handoff_training.ablations import apply_to_student_env, resolve
        apply_to_student_env(env_cfg, resolve(cfg.ablation))
    elif cfg.stability:
        from handoff_training.rewards.stability import add_stability_rewards
        add_stability_rewards(env_cfg)
    finalize_rewards(env_cfg)      # terms added above get the fall-delay mask too
    env_cfg.seed = cfg.seed + rank      # data-parallel ranks step different episodes
    return env_cfg


def _make_env(cfg: TrainCfg, device: str, task=None, rank: int = 0):
    os.environ.setdefault("WANDB_MODE", "disabled")
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.rl import RslRlVecEnvWrapper
    return RslRlVecEnvWrapper(ManagerBasedRlEnv(cfg=student_env_cfg_for(cfg, task, rank), device=device))


def _student_task(dcfg, wbc_ckpt: str | None, domain_rand: bool = True):
    """The student task for a distillation config. Recovery flags (and with them the fallen
    resets) only where a recovery teacher supervises the flagged samples - without one they would
    be unsupervised fallen robots; ablation rows set their own fraction on top. Motion clips only
    when a trained WBC teacher is queried, and then the clip set it was trained on. `domain_rand`
    False: no randomisation (TrainCfg.domain_rand, `--no-dr`)."""
    from dataclasses import replace

    from handoff_training.tasks.student_env import StudentTaskCfg
    from handoff_training.tasks.wbc_env import checkpoint_motion_task, is_wbc_checkpoint

    names = {t.name for t in dcfg.teachers}
    task = StudentTaskCfg(motion_reference=False)
    if "amp" not in names:
        task = replace(task, command=replace(task.command, rel_recover_envs=0.0))
    if "wbc" in names and wbc_ckpt and is_wbc_checkpoint(wbc_ckpt):
        task = replace(task, motion_reference=True, motion=checkpoint_motion_task(wbc_ckpt))
    if not domain_rand:
        task = replace(task, domain_rand=replace(task.domain_rand, enabled=False))
    return task


def _check_critic_input(state: dict, critic, ckpt) -> None:
    """A clear error instead of a shape mismatch when the critic observation changed since the
    checkpoint (e.g. runs from before the student critic got the 99-D dr_params block)."""
    own = critic.state_dict()
    if any(k in own and v.shape != own[k].shape for k, v in state.items()):
        have, want = state["normalizer.mean"].numel(), own["normalizer.mean"].numel()
        raise TrainingError(f"{ckpt}: its critic takes a {have}-D observation, this env's critic gives {want}-D "
                         "(the layout changed since, e.g. the dr_params block): start a new run folder")


class Trainer:
    def __init__(self, cfg: TrainCfg, out: str | Path, device: str = "cpu", resume: bool = False,
                 teacher_checkpoints: dict[str, str] | None = None, env=None) -> None:
        """`env`: an already built RslRlVecEnvWrapper of this run's student env (mjlab's train
        script builds it from the registered config); None builds it here."""
        from torch.utils.tensorboard import SummaryWriter

        from handoff_training.tasks.student_env import JOINT_NAMES, proprio
        from handoff_training.teachers.onnx_teacher import OnnxTeacher, OnnxTeacherCfg

        # One process per GPU under a launcher (torchrun / torchrunx): see rl/distributed.py.
        self.dist, device = distributed.init_from_env(device)
        torch.manual_seed(cfg.seed + self.dist.rank)
        self.cfg, self.device, self.out = cfg, device, Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        from handoff_training.teachers.checkpoint_teacher import CheckpointTeacher
        dcfg = distillation_cfg_for(cfg)
        wbc_ckpt = cfg.wbc_teacher or (teacher_checkpoints or {}).get("wbc")
        self.env = env if env is not None else \
            _make_env(cfg, device, _student_task(dcfg, wbc_ckpt, cfg.domain_rand), self.dist.rank)
        self.proprio = proprio
        base = self.env.unwrapped
        obs = self.env.get_observations()
        self.actor = StudentActor(StudentCfg(num_experts=dcfg.num_experts, init_std=cfg.student_init_std)).to(device)
        assert obs["actor"].shape[1] == self.actor.cfg.obs_dim, obs["actor"].shape
        self.critic = Critic(obs["critic"].shape[1]).to(device)
        self.opt = torch.optim.Adam(list(self.actor.parameters()) + list(self.critic.parameters()),
                                    lr=cfg.ppo.learning_rate)
        self.lr = cfg.ppo.learning_rate
        self.distill = DistillationLoss(dcfg)
        term = base.action_manager.get_term("joint_pos")
        scale = torch.as_tensor(term._scale, dtype=torch.float32).reshape(-1)
        scale = scale.expand(len(JOINT_NAMES)) if scale.numel() == 1 else scale
        offset = torch.as_tensor(term._offset, dtype=torch.float32)
        offset = offset[0] if offset.dim() > 1 else offset.expand(len(JOINT_NAMES))
        self.teachers = {}
        from handoff_training.tasks.wbc_env import WbcTeacher, env_reference_fn, is_wbc_checkpoint
        for tc in dcfg.teachers:
            if tc.name == "wbc" and wbc_ckpt and is_wbc_checkpoint(wbc_ckpt):   # handoff train teacher-wbc
                # its reference terms: the clip frame the student env plays for it (term `motion`)
                self.teachers["wbc"] = WbcTeacher(wbc_ckpt, base.num_envs, device,
                                                  reference_fn=env_reference_fn(base, "motion"))
            elif tc.name in (teacher_checkpoints or {}):   # a trained teacher (handoff train teacher-*)
                self.teachers[tc.name] = CheckpointTeacher(teacher_checkpoints[tc.name], base, device)
            elif tc.name == "loco":
                self.teachers["loco"] = OnnxTeacher(OnnxTeacherCfg(std=cfg.teacher_std, action_slice=tc.action_slice),
                                                    base.num_envs,
                                                    scale.cpu(), offset.cpu(), JOINT_NAMES, device)
            else:
                raise TrainingError(f"teacher '{tc.name}' has no checkpoint yet: train it first")
        self.iteration = 0
        if resume:
            self._resume()
        distributed.broadcast_parameters(self.actor, self.critic)   # every rank starts from rank 0's
        # rank 0 alone writes curves, checkpoints and progress
        self.writer = SummaryWriter(str(self.out / "tb")) if self.dist.main else None
        if self.dist.main:
            (self.out / "train_cfg.json").write_text(json.dumps(asdict(cfg), indent=1))

    # -------------------------------------------------------------- checkpoints
    def save(self) -> Path:
        path = self.out / f"model_{self.iteration}.pt"
        if not self.dist.main:
            return path
        torch.save({"actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                    "optimizer": self.opt.state_dict(), "iter": self.iteration, "lr": self.lr,
                    "student_cfg": asdict(self.actor.cfg), "train_cfg": asdict(self.cfg)}, path)
        return path

    def _resume(self) -> None:
        from handoff_training.export import ExportError, find_checkpoint
        try:
            ckpt = find_checkpoint(self.out)
        except ExportError as exc:
            # Starting over here would silently discard the run the user asked to continue.
            raise TrainingError(f"--resume: {self.out} holds no model_*.pt to continue from "
                                "(run without --resume to start a fresh run)") from exc
        self.load(ckpt)

    def load(self, ckpt) -> None:
        """Continue from a checkpoint of this run's kind (weights, optimizer, iteration, lr)."""
        data = torch.load(ckpt, map_location=self.device, weights_only=False)
        _check_critic_input(data["critic"], self.critic, ckpt)
        self.actor.load_state_dict(data["actor"])
        self.critic.load_state_dict(data["critic"])
        self.opt.load_state_dict(data["optimizer"])
        self.iteration = data["iter"]
        # The adaptive schedule continues where it stopped; a fixed rate is the run's own setting,
        # so a resumed run can lower it (`--resume --learning-rate 3e-4`).
        self.lr = data.get("lr", self.lr) if self.cfg.ppo.schedule == "adaptive" else self.cfg.ppo.learning_rate
        for group in self.opt.param_groups:
            group["lr"] = self.lr
        print(f"[train] resumed from {ckpt} (iteration {self.iteration}, lr {self.lr:.2e})", flush=True)

    # -------------------------------------------------------------- rollout
    def _context(self):
        cmd = self.env.unwrapped.command_manager.get_term("handoff")
        return cmd.command.clone(), cmd.recover.clone()

    def _teacher_outputs(self):
        if not self.teachers:
            return {}
        p = self.proprio(self.env.unwrapped)
        command = self.env.unwrapped.command_manager.get_command("handoff")
        return {name: t(p, command) for name, t in self.teachers.items()}

    def rollout(self, obs):
        T, ppo = self.cfg.ppo.num_steps_per_env, self.cfg.ppo
        buf: dict[str, list] = {k: [] for k in ("a_obs", "c_obs", "act", "logp", "val", "mu", "rew", "done",
                                                "cmd", "rec", "limp")}
        teach: dict[str, list] = {k: [] for k in self.teachers}
        t_std = {}
        self._vel_err: dict[str, float] = {}   # per-step mean command-tracking errors over the rollout
        for _ in range(T):
            with torch.no_grad():
                a_obs, c_obs = obs["actor"].to(self.device), obs["critic"].to(self.device)
                self.actor.update_normalization(a_obs)
                self.critic.update_normalization(c_obs)
                mu = self.actor(a_obs)
                std = self.actor.std.expand_as(mu)
                dist = torch.distributions.Normal(mu, std)
                # Pure distillation visits the states of the policy the runtime will execute (the
                # mean); PPO needs the sampled actions its surrogate scores.
                act = mu if self.cfg.policy_gradient_coef == 0 else dist.sample()
                val = self.critic(c_obs)
                cmd, rec = self._context()
                limp = action_ignored(self.env.unwrapped).to(self.device)   # this action will be ignored
                for name, (m, s) in self._teacher_outputs().items():
                    teach[name].append(m)
                    t_std[name] = s
            obs, rew, done, extras = self.env.step(act)
            rew, done = rew.to(self.device), done.to(self.device)
            if "time_outs" in extras:
                rew = rew + ppo.gamma * val * extras["time_outs"].to(self.device).float()
            for t in self.teachers.values():
                t.reset(done)
            self._track_episodes(rew, done, extras)
            # Velocity-tracking error, where the task has the 10-D command term (the WBC
            # teacher's task tracks clips instead).
            commands = self.env.unwrapped.command_manager
            metrics = commands.get_term("handoff").metrics if "handoff" in commands.active_terms else {}
            for k in ("error_vel_xy", "error_wz"):
                if k in metrics:
                    self._vel_err[k] = self._vel_err.get(k, 0.0) + float(metrics[k].mean()) / T
            for k, v in zip(buf, (a_obs, c_obs, act, dist.log_prob(act).sum(-1), val, mu, rew, done.float(),
                                  cmd, rec, limp)):
                buf[k].append(v)
        with torch.no_grad():
            last_val = self.critic(obs["critic"].to(self.device))
        data = {k: torch.stack(v) for k, v in buf.items()}
        data["teachers"] = {k: (torch.stack(v), t_std[k]) for k, v in teach.items()}
        self._rollout_std = self.actor.std.detach().clone()
        # GAE
        adv = torch.zeros_like(data["rew"])
        gae = torch.zeros_like(last_val)
        for t in reversed(range(T)):
            nxt = last_val if t == T - 1 else data["val"][t + 1]
            not_done = 1.0 - data["done"][t]
            delta = data["rew"][t] + not_done * ppo.gamma * nxt - data["val"][t]
            gae = delta + not_done * ppo.gamma * ppo.lam * gae
            adv[t] = gae
        data["ret"] = adv + data["val"]
        data["adv"] = normalize_advantages(adv, ~data["limp"])      # limp samples: 0, not in the stats
        return obs, data

    def _track_episodes(self, rew, done, extras) -> None:
        self._ep_ret = getattr(self, "_ep_ret", torch.zeros_like(rew)) + rew
        self._ep_len = getattr(self, "_ep_len", torch.zeros_like(rew)) + 1
        ids = done.bool()
        if ids.any():
            self._finished = getattr(self, "_finished", [])
            self._finished += list(zip(self._ep_ret[ids].tolist(), self._ep_len[ids].tolist()))
            self._ep_ret[ids] = 0
            self._ep_len[ids] = 0
        log = extras.get("log", {})
        if not log:      # mjlab fills extras["log"] only on steps with resets: keep the last one
            return
        self._env_log = {k: float(v) for k, v in log.items() if isinstance(v, (int, float)) or
                         (torch.is_tensor(v) and v.numel() == 1)}

    # -------------------------------------------------------------- update
    def update(self, data) -> dict[str, float]:
        ppo = self.cfg.ppo
        flat = {k: v.flatten(0, 1) for k, v in data.items() if k != "teachers"}
        teachers = {k: (m.flatten(0, 1), s) for k, (m, s) in data["teachers"].items()}
        n = flat["act"].shape[0]
        mb = n // ppo.num_mini_batches
        sums: dict[str, float] = {}
        count = 0
        self.kl_trace: list[tuple[float, float]] = []   # (KL(rollout || current), lr) per mini-batch
        for _ in range(ppo.num_learning_epochs):
            perm = torch.randperm(n, device=self.device)
            for i in range(ppo.num_mini_batches):
                idx = perm[i * mb:(i + 1) * mb]
                mu, gate, _ = self.actor.forward_all(flat["a_obs"][idx])
                std = self.actor.std.expand_as(mu)
                dist = torch.distributions.Normal(mu, std)
                logp = dist.log_prob(flat["act"][idx]).sum(-1)
                active = ~flat["limp"][idx]          # the env acted on these samples' actions
                entropy = masked_entropy(dist.entropy().sum(-1), active)
                with torch.no_grad():   # adaptive LR on KL(old || new), as rsl-rl
                    old_std = self._rollout_std   # the shared std the rollout sampled with
                    kl = (torch.log(std / old_std) + (old_std.square() + (flat["mu"][idx] - mu).square())
                          / (2 * std.square()) - 0.5).sum(-1).mean()
                    if distributed.active():   # the same learning rate on every rank
                        kl = torch.tensor(distributed.mean_scalar(float(kl)))
                    if ppo.schedule == "adaptive":
                        if kl > ppo.desired_kl * 2:
                            self.lr = max(1e-5, self.lr / 1.5)
                        elif 0 < kl < ppo.desired_kl / 2:
                            self.lr = min(1e-2, self.lr * 1.5)
                        for g in self.opt.param_groups:
                            g["lr"] = self.lr
                surrogate = clipped_surrogate(logp, flat["logp"][idx], flat["adv"][idx], active, ppo.clip_param)
                # value loss over every sample: limp states are real states with learnable returns
                value = self.critic(flat["c_obs"][idx])
                ret, old_v = flat["ret"][idx], flat["val"][idx]
                if ppo.use_clipped_value_loss:
                    v_clip = old_v + (value - old_v).clamp(-ppo.clip_param, ppo.clip_param)
                    value_loss = torch.max((value - ret).square(), (v_clip - ret).square()).mean()
                else:
                    value_loss = (value - ret).square().mean()
                t_mb = {k: (m[idx], s) for k, (m, s) in teachers.items()}
                ctx = {"command": flat["cmd"][idx], "recover": flat["rec"][idx], "acted": active}
                distill, dlogs = self.distill(mu, self.actor.std, t_mb, ctx, gate, self.iteration)
                pg = self.cfg.policy_gradient_coef       # 0: pure distillation (DAgger)
                loss = pg * (surrogate - ppo.entropy_coef * entropy) + ppo.value_loss_coef * value_loss + distill
                self.opt.zero_grad()
                loss.backward()
                distributed.average_gradients(self.actor, self.critic)
                torch.nn.utils.clip_grad_norm_(self.actor.parameters(), ppo.max_grad_norm)
                torch.nn.utils.clip_grad_norm_(self.critic.parameters(), ppo.max_grad_norm)
                self.opt.step()
                self.kl_trace.append((float(kl), self.lr))
                logs = {"surrogate": surrogate.item(), "value": value_loss.item(), "entropy": entropy.item(),
                        "distill": distill.item(), "approx_kl": float(kl),
                        "limp_fraction": float((~active).float().mean()), **dlogs}
                for j, e in enumerate(self.distill.cfg.experts):
                    logs[f"gate_{e}"] = float(gate[:, j].detach().mean())
                for k, v in logs.items():
                    sums[k] = sums.get(k, 0.0) + v
                count += 1
        out = {k: v / count for k, v in sums.items()}
        out["lr"] = self.lr
        out["std_mean"] = float(self.actor.std.detach().mean())
        return out

    # -------------------------------------------------------------- main loop
    def learn(self, num_iterations: int | None = None) -> dict:
        total = num_iterations if num_iterations is not None else self.cfg.max_iterations
        end = self.iteration + total if num_iterations is not None else total
        obs = self.env.get_observations()
        steps_per_iter = self.cfg.ppo.num_steps_per_env * self.env.num_envs
        t_start = time.perf_counter()
        done_iters = 0
        summary = {}
        while self.iteration < end:
            t0 = time.perf_counter()
            self.actor.eval()
            obs, data = self.rollout(obs)
            t1 = time.perf_counter()
            self.actor.train()
            logs = self.update(data)
            t2 = time.perf_counter()
            self.iteration += 1
            done_iters += 1
            finished = getattr(self, "_finished", [])
            if finished:
                logs["episode_return"] = sum(r for r, _ in finished) / len(finished)
                logs["episode_length"] = sum(n for _, n in finished) / len(finished)
                self._finished = []
            logs["reward_per_step"] = float(data["rew"].mean())
            logs.update(getattr(self, "_vel_err", {}))
            logs["env_steps_per_s"] = steps_per_iter / (t1 - t0)
            logs["collect_s"], logs["learn_s"] = t1 - t0, t2 - t1
            for k, v in {**logs, **{f"env/{k}": v for k, v in getattr(self, "_env_log", {}).items()}}.items():
                if self.writer is not None:
                    self.writer.add_scalar(k, v, self.iteration)
            elapsed = time.perf_counter() - t_start
            eta = elapsed / done_iters * (end - self.iteration)
            if self.dist.main:
                print(f"[train] it {self.iteration}/{end}  {logs['env_steps_per_s']:.0f} env-steps/s "
                      f"(collect {t1 - t0:.1f}s learn {t2 - t1:.1f}s)  reward/step {logs['reward_per_step']:.3f}  "
                      f"kl_body {logs.get('kl_body', float('nan')):.3f}  vel_err {logs.get('error_vel_xy', float('nan')):.3f}  "
                      f"lr {self.lr:.2e}  "
                      f"elapsed {elapsed:.0f}s ETA {eta:.0f}s", flush=True)
            if self.iteration % self.cfg.save_interval == 0 or self.iteration == end:
                self.save()
            summary = logs
        if self.dist.main:
            self.writer.flush()
            (self.out / "summary.json").write_text(json.dumps({"iteration": self.iteration, **summary}, indent=1))
        return summary
