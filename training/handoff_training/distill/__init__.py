"""Context-gated KL distillation (paper section 3.4, appendix C.2-C.3)."""
from handoff_training.distill.kl import diag_gaussian_kl, masked_mean
from handoff_training.distill.schedule import CosineScheduleCfg
from handoff_training.distill.context import ContextChannelCfg, sigmoid_gate, velocity_norm
from handoff_training.distill.loss import (
    DistillationCfg, DistillationLoss, KLTermCfg, TeacherWeight, TeacherCfg, handoff_distillation_cfg)
