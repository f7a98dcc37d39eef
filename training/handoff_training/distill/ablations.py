"""The distillation of a Table 1a row (handoff_training.ablations): its teachers, KL terms and
expert heads."""
from __future__ import annotations

from handoff_training.ablations import AblationCfg
from handoff_training.distill.context import alpha_channel, recover_channel
from handoff_training.distill.loss import (ARM_SLICE, BODY_SLICE, NUM_ACTIONS, DistillationCfg, KLTermCfg, TeacherCfg,
                                          TeacherWeight)
from handoff_training.distill.schedule import CosineScheduleCfg


def distillation_cfg(ab: AblationCfg, num_updates: int = 60_000) -> DistillationCfg:
    sched = lambda c: CosineScheduleCfg(c[0], c[1], num_updates)
    not_rec = dict(mask_channel="recover", mask_complement=True)
    slices = {"wbc": (0, NUM_ACTIONS), "loco": BODY_SLICE, "amp": (0, NUM_ACTIONS)}
    teachers = tuple(TeacherCfg(t, slices[t]) for t in ab.teachers)
    if ab.kl_layout == "full":
        terms = [KLTermCfg("body", (0, NUM_ACTIONS), (TeacherWeight("wbc"),), sched(ab.body_coef), **not_rec)]
    elif ab.kl_layout == "body_arm":
        terms = [KLTermCfg("body", BODY_SLICE, (TeacherWeight("wbc", "alpha", complement=True),
                                               TeacherWeight("loco", "alpha")), sched(ab.body_coef), **not_rec),
                 KLTermCfg("arm", ARM_SLICE, (TeacherWeight("wbc"),), sched(ab.arm_coef), **not_rec)]
    else:
        raise ValueError(f"kl_layout {ab.kl_layout!r}")
    if ab.amp_coef is not None:
        terms.append(KLTermCfg("amp", (0, NUM_ACTIONS), (TeacherWeight("amp"),), sched(ab.amp_coef),
                               mask_channel="recover"))
    lb = tuple(e for e in ("wbc", "loco") if e in ab.experts)
    return DistillationCfg(experts=ab.experts, teachers=teachers,
                           channels=(alpha_channel(0.1, 0.02), recover_channel()), terms=tuple(terms),
                           load_balance_coef=ab.load_balance_coef, load_balance_experts=lb,
                           routing_coef=ab.routing_coef, routing_expert="amp" if "amp" in ab.experts else None)
