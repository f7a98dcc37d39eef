"""AmpPPO: rsl-rl's PPO plus one discriminator phase per iteration.

The env's `amp_style_reward` term already delivered r_disc inside the PPO reward (weights set by
`mix_weights`), so the PPO phase is rsl-rl's unchanged; after it, the discriminator takes
`updates_per_iter` steps (default epochs x mini-batches) on expert vs policy replay samples.
Select with algorithm class_name "handoff_training.amp.ppo:AmpPPO". The discriminator, its
normaliser and optimiser travel in the checkpoint under "amp_state_dict".
"""
from __future__ import annotations

from rsl_rl.algorithms import PPO


class AmpPPO(PPO):
    amp = None

    @staticmethod
    def construct_algorithm(obs, env, cfg, device):
        alg = PPO.construct_algorithm(obs, env, cfg, device)
        amp = getattr(env.unwrapped, "amp", None)
        if amp is None:
            raise RuntimeError("AmpPPO needs an env with an amp_style_reward term (env.amp)")
        alg.amp = amp
        return alg

    def update(self) -> dict[str, float]:
        losses = super().update()
        if self.amp is not None:
            steps = self.amp.cfg.updates_per_iter or self.num_learning_epochs * self.num_mini_batches
            losses.update(self.amp.update(steps))
        return losses

    def save(self) -> dict:
        d = super().save()
        if self.amp is not None:
            d["amp_state_dict"] = self.amp.state()
        return d

    def load(self, loaded_dict: dict, load_cfg, strict: bool) -> bool:
        out = super().load(loaded_dict, load_cfg, strict)
        if self.amp is not None and "amp_state_dict" in loaded_dict:
            self.amp.load_state(loaded_dict["amp_state_dict"])
        return out
