"""HANDOFF tooling: training, export, evaluation, motion data and the sim front end."""

from handoff_tools.paths import CONFIG_DIR, REPO_ROOT

__all__ = ["REPO_ROOT", "CONFIG_DIR"]
