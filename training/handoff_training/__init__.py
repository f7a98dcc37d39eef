"""HANDOFF training stack (mjlab + rsl-rl): teachers, the MoE student, context-gated distillation."""
