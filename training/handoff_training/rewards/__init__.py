"""Reward stacks shared by the HANDOFF tasks (stability stack of appendix B.5)."""
