"""mjlab reward term that delivers the AMP style reward and feeds the policy replay.

It runs inside the reward manager, i.e. before auto-reset, so s' is the true next state even on
terminal steps. Per step: s' = features(now); r_disc = style(D(s, s')); (s, s') -> policy replay;
s <- s'. The first step after a reset has no valid s (the stored one belongs to the previous
episode) and envs flagged by `mask_fn` (the delayed-fall phase, when the policy does not act)
are not policy transitions: both get r_disc = 0 and stay out of the replay.
The AmpModule is created here and published as `env.amp` (AmpPPO trains it).
"""
from __future__ import annotations

import torch

from handoff_training.amp.discriminator import AmpCfg, AmpModule
from handoff_training.amp.features import AMP_BODY_NAMES, ANCHOR_BODY, robot_features
from handoff_training.amp.motion import expert_pairs


class amp_style_reward:  # noqa: N801  (mjlab class-term naming)
    def __init__(self, cfg, env) -> None:
        p = cfg.params
        self.amp_cfg: AmpCfg = p.get("amp_cfg") or AmpCfg()
        s, s_next, info = expert_pairs(env.step_dt, p.get("motion_source", "auto"))
        self.robot = env.scene[p.get("entity", "robot")]
        ids, _ = self.robot.find_bodies(AMP_BODY_NAMES, preserve_order=True)
        self.body_ids = torch.tensor(ids, device=env.device)
        self.anchor_id = self.robot.find_bodies((ANCHOR_BODY,), preserve_order=True)[0][0]
        env.amp = AmpModule(self.amp_cfg, s.to(env.device), s_next.to(env.device), env.device)
        env.amp_motion_info = info
        self.amp = env.amp
        n = env.num_envs
        self.prev = torch.zeros(n, self.amp_cfg.feature_dim, device=env.device)
        self.valid = torch.zeros(n, dtype=torch.bool, device=env.device)
        self.mask_fn = p.get("mask_fn")

    def reset(self, env_ids=None) -> None:
        self.valid[slice(None) if env_ids is None else env_ids] = False

    def __call__(self, env, **_) -> torch.Tensor:
        cur = robot_features(self.robot, self.body_ids, self.anchor_id)
        ok = self.valid.clone()
        if self.mask_fn is not None:
            ok &= ~self.mask_fn(env)
        r = torch.zeros(env.num_envs, device=env.device)
        if ok.any():
            s, s_next = self.prev[ok], cur[ok]
            r[ok] = self.amp.reward(s, s_next)
            self.amp.policy.insert(s, s_next)
        self.prev.copy_(cur)
        self.valid.fill_(True)
        return r
