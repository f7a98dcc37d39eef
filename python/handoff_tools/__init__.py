"""HANDOFF tooling: training, export, evaluation, motion data and the sim front end."""

from handoff_tools.paths import CONFIG_DIR, REPO_ROOT
from handoff_tools.provenance import project_version

__version__ = project_version()   # one owner: pyproject.toml's [project] version

__all__ = ["REPO_ROOT", "CONFIG_DIR", "__version__"]
