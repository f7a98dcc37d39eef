"""The context-gated distillation objective (paper section 3.4, appendices C.2, C.3).

    L = L_PPO + lam_B L^B_KL + lam_A L^A_KL + lam_AMP L^AMP_KL + beta_LB L_LB + beta_R L_R

Everything is data: a teacher (`TeacherCfg`, which action dims it defines), an expert head
(`DistillationCfg.experts`, one per teacher), context channels (`ContextChannelCfg`), and KL
terms (`KLTermCfg`: an action slice, a convex blend of teachers weighted by channels, a
sample mask from a channel, a cosine-annealed coefficient). Adding a teacher = one entry in
`experts` (one more MoE expert head), one `KLTermCfg` (its gated KL), one channel.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import torch

from handoff_training.distill.context import Context, ContextChannelCfg, alpha_channel, recover_channel
from handoff_training.distill.kl import diag_gaussian_kl, masked_mean
from handoff_training.distill.schedule import CosineScheduleCfg

NUM_ACTIONS = 29
BODY_SLICE = (0, 15)    # legs + waist
ARM_SLICE = (15, 29)    # both arms


@dataclass(frozen=True)
class TeacherCfg:
    name: str
    action_slice: tuple[int, int] = (0, NUM_ACTIONS)   # the student action dims its output covers


@dataclass(frozen=True)
class TeacherWeight:
    """One teacher inside a KL term, weighted per sample by a channel (None = 1), or by 1 - channel."""
    teacher: str
    channel: str | None = None
    complement: bool = False


@dataclass(frozen=True)
class KLTermCfg:
    name: str
    action_slice: tuple[int, int]
    teachers: tuple[TeacherWeight, ...]
    coef: CosineScheduleCfg
    mask_channel: str | None = None   # samples the term's mean runs over (None = all)
    mask_complement: bool = False     # True: the samples where the channel is 0 (e.g. not recovering)


@dataclass(frozen=True)
class DistillationCfg:
    experts: tuple[str, ...] = ("wbc", "loco", "amp")   # MoE expert head i <-> teacher experts[i]
    teachers: tuple[TeacherCfg, ...] = ()
    channels: tuple[ContextChannelCfg, ...] = ()
    terms: tuple[KLTermCfg, ...] = ()
    load_balance_coef: float = 0.01
    load_balance_experts: tuple[str, ...] = ("wbc", "loco")
    routing_coef: float = 0.5
    routing_expert: str | None = "amp"
    recover_channel: str = "recover"

    @property
    def num_experts(self) -> int:
        return len(self.experts)


def handoff_distillation_cfg(num_updates: int = 60_000) -> DistillationCfg:
    """The paper's canonical 3-teacher recovery run (Ours+Rec.)."""
    not_recovering = dict(mask_channel="recover", mask_complement=True)
    return DistillationCfg(
        teachers=(TeacherCfg("wbc"), TeacherCfg("loco", BODY_SLICE), TeacherCfg("amp")),
        channels=(alpha_channel(0.1, 0.02), recover_channel()),
        terms=(
            KLTermCfg("body", BODY_SLICE,
                      (TeacherWeight("wbc", "alpha", complement=True), TeacherWeight("loco", "alpha")),
                      CosineScheduleCfg(0.4, 0.2, num_updates), **not_recovering),
            KLTermCfg("arm", ARM_SLICE, (TeacherWeight("wbc"),),
                      CosineScheduleCfg(0.1, 0.05, num_updates), **not_recovering),
            KLTermCfg("amp", (0, NUM_ACTIONS), (TeacherWeight("amp"),),
                      CosineScheduleCfg(0.4, 0.2, num_updates), mask_channel="recover"),
        ),
    )


def walker_distillation_cfg(num_updates: int = 60_000) -> DistillationCfg:
    """Distil only the external walker (as the locomotion teacher) into the body slice, all samples.

    The student keeps its three expert heads (same network and export as the full run);
    no recovery flags are raised, so the routing loss is inactive.
    """
    return DistillationCfg(
        teachers=(TeacherCfg("loco", BODY_SLICE),),
        channels=(recover_channel(),),
        terms=(KLTermCfg("body", BODY_SLICE, (TeacherWeight("loco"),),
                         CosineScheduleCfg(0.4, 0.2, num_updates), mask_channel="recover", mask_complement=True),),
    )


def walker_whole_body_distillation_cfg(num_updates: int = 60_000) -> DistillationCfg:
    """`walker` plus the arm slice: the walker supervises all 29 dims, standing in on the arms for
    the WBC teacher with the paper's arm coefficients. Why: the walker's body output depends on its
    arm-joint observations and runs off once they leave its training range
    (results/holosoma_ik/diagnosis), which unsupervised student arms do - its body labels then pull
    the student the wrong way."""
    body_only = walker_distillation_cfg(num_updates)
    arm = KLTermCfg("arm", ARM_SLICE, (TeacherWeight("loco"),), CosineScheduleCfg(0.1, 0.05, num_updates),
                    mask_channel="recover", mask_complement=True)
    return replace(body_only, teachers=(TeacherCfg("loco"),), terms=(*body_only.terms, arm))


def loco_recovery_distillation_cfg(num_updates: int = 60_000) -> DistillationCfg:
    """2-teacher run (no WBC teacher yet): body slice -> loco teacher on non-recovery samples,
    whole action -> AMP teacher on recovery-flagged samples; 3 expert heads as in the full run,
    routing loss onto the recovery expert; load balance on non-recovery samples."""
    return DistillationCfg(
        teachers=(TeacherCfg("loco", BODY_SLICE), TeacherCfg("amp")),
        channels=(alpha_channel(0.1, 0.02), recover_channel()),
        terms=(KLTermCfg("body", BODY_SLICE, (TeacherWeight("loco"),), CosineScheduleCfg(0.4, 0.2, num_updates),
                         mask_channel="recover", mask_complement=True),
               KLTermCfg("amp", (0, NUM_ACTIONS), (TeacherWeight("amp"),), CosineScheduleCfg(0.4, 0.2, num_updates),
                         mask_channel="recover")),
    )


@dataclass
class DistillationLoss:
    cfg: DistillationCfg
    _teachers: dict[str, TeacherCfg] = field(init=False)

    def __post_init__(self) -> None:
        self._teachers = {t.name: t for t in self.cfg.teachers}
        channels = {c.name for c in self.cfg.channels}
        for term in self.cfg.terms:
            lo, hi = term.action_slice
            for tw in term.teachers:
                teacher = self._teachers.get(tw.teacher)
                if teacher is None:
                    raise ValueError(f"KL term '{term.name}': unknown teacher '{tw.teacher}'")
                if not (teacher.action_slice[0] <= lo and hi <= teacher.action_slice[1]):
                    raise ValueError(f"KL term '{term.name}': slice {term.action_slice} is outside teacher "
                                     f"'{tw.teacher}' slice {teacher.action_slice}")
                if tw.channel is not None and tw.channel not in channels:
                    raise ValueError(f"KL term '{term.name}': unknown channel '{tw.channel}'")
            if term.mask_channel is not None and term.mask_channel not in channels:
                raise ValueError(f"KL term '{term.name}': unknown mask channel '{term.mask_channel}'")
        for name in (*self.cfg.load_balance_experts, *((self.cfg.routing_expert,) if self.cfg.routing_expert else ())):
            if name not in self.cfg.experts:
                raise ValueError(f"routing: unknown expert '{name}' (experts {self.cfg.experts})")

    def channels(self, context: Context) -> dict[str, torch.Tensor]:
        return {c.name: c.fn(context) for c in self.cfg.channels}

    def recover_mask(self, channels: dict[str, torch.Tensor], n: int, device) -> torch.Tensor:
        if self.cfg.recover_channel in channels:
            return channels[self.cfg.recover_channel] > 0.5
        return torch.zeros(n, dtype=torch.bool, device=device)

    def kl_terms(self, mu_s: torch.Tensor, std_s: torch.Tensor, teachers: dict[str, tuple[torch.Tensor, torch.Tensor]],
                 channels: dict[str, torch.Tensor], acted: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Each term's active-subset-mean KL (uncoefficiented). `acted`: samples whose action the
        env executed (None: all); the others (a fall delay's limp steps) supervise nothing."""
        std_s = std_s.expand_as(mu_s)
        out = {}
        for term in self.cfg.terms:
            lo, hi = term.action_slice
            per_dim = torch.zeros_like(mu_s[:, lo:hi])
            for tw in term.teachers:
                t_lo = self._teachers[tw.teacher].action_slice[0]
                mu_t, std_t = teachers[tw.teacher]
                mu_t = mu_t[:, lo - t_lo:hi - t_lo]
                std_t = std_t.expand(mu_s.shape[0], -1)[:, lo - t_lo:hi - t_lo] if std_t.dim() > 0 else std_t
                kl = diag_gaussian_kl(mu_s[:, lo:hi], std_s[:, lo:hi], mu_t, std_t)
                if tw.channel is not None:
                    w = channels[tw.channel]
                    kl = kl * (1.0 - w if tw.complement else w).unsqueeze(-1)
                per_dim = per_dim + kl
            if term.mask_channel is None:
                mask = torch.ones(mu_s.shape[0], dtype=torch.bool, device=mu_s.device)
            else:
                mask = channels[term.mask_channel] > 0.5
                if term.mask_complement:
                    mask = ~mask
            if acted is not None:
                mask = mask & acted
            out[term.name] = masked_mean(per_dim, mask)
        return out

    def load_balance(self, gate: torch.Tensor, recover: torch.Tensor) -> torch.Tensor:
        """Subset-aware load balance: on non-recovery samples, the gate over `load_balance_experts`
        renormalised to sum to 1; the batch importance p (mean over those samples) is pushed to
        uniform with the CV^2 penalty K * sum_k (p_k - 1/K)^2 (= Var/mean^2 of the importance)."""
        idx = [self.cfg.experts.index(e) for e in self.cfg.load_balance_experts]
        k = len(idx)
        sub = gate[:, idx]
        sub = sub / sub.sum(-1, keepdim=True).clamp_min(1e-8)
        keep = (~recover).to(sub.dtype).unsqueeze(-1)
        importance = (sub * keep).sum(0) / keep.sum().clamp_min(1.0)
        if keep.sum() == 0:
            return gate.sum() * 0.0
        return k * (importance - 1.0 / k).square().sum()

    def recovery_routing(self, gate: torch.Tensor, recover: torch.Tensor) -> torch.Tensor:
        """Mean over recovery-flagged samples of -log g_rec (gate mass onto the recovery expert)."""
        if self.cfg.routing_expert is None:
            return gate.sum() * 0.0
        g = gate[:, self.cfg.experts.index(self.cfg.routing_expert)]
        return masked_mean(-torch.log(g.clamp_min(1e-8)).unsqueeze(-1), recover)

    def __call__(self, mu_s, std_s, teachers, context: Context, gate: torch.Tensor, update: int):
        """Total distillation loss and a log dict (floats). `context["acted"]` (optional, bool per
        sample): only samples whose action the env executed enter the KL terms; the teachers'
        outputs on a fall delay's limp steps were never trained (their actions are ignored there too)."""
        channels = self.channels(context)
        recover = self.recover_mask(channels, mu_s.shape[0], mu_s.device)
        acted = context.get("acted") if isinstance(context, dict) else None
        kls = self.kl_terms(mu_s, std_s, teachers, channels, acted)
        total = mu_s.sum() * 0.0
        logs = {}
        for term in self.cfg.terms:
            coef = term.coef(update)
            total = total + coef * kls[term.name]
            logs[f"kl_{term.name}"] = float(kls[term.name].detach())
            logs[f"coef_{term.name}"] = coef
        lb = self.load_balance(gate, recover)
        rr = self.recovery_routing(gate, recover)
        total = total + self.cfg.load_balance_coef * lb + self.cfg.routing_coef * rr
        logs["load_balance"] = float(lb.detach())
        logs["recovery_routing"] = float(rr.detach())
        logs["recover_fraction"] = float(recover.float().mean())
        return total, logs
