"""HANDOFF tooling: training, export, evaluation, motion data and the sim front end."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO_ROOT / "config"

__all__ = ["REPO_ROOT", "CONFIG_DIR"]
