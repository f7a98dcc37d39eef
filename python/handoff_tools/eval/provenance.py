"""Where a result came from: project version, git commit, date and the command that made it.

Every result JSON of the evaluation carries this block, so a committed number can be traced
to the code and the invocation that produced it. Outside a git checkout (an installed
package, a copied tree) or without git the commit reads "unknown"; nothing here raises.
"""

from __future__ import annotations

import datetime as _dt
import shlex
import subprocess
import sys
from pathlib import Path

from handoff_tools.paths import REPO_ROOT

UNKNOWN = "unknown"


def project_version(root: Path = REPO_ROOT) -> str:
    """The checkout's pyproject.toml version (an editable install's metadata can be stale),
    else the installed distribution's."""
    import importlib.metadata
    import tomllib
    try:
        return str(tomllib.loads((Path(root) / "pyproject.toml").read_text())["project"]["version"])
    except (OSError, KeyError, ValueError):
        pass
    try:
        return importlib.metadata.version("handoff")
    except importlib.metadata.PackageNotFoundError:
        return UNKNOWN


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_commit(root: Path = REPO_ROOT) -> str:
    """HEAD's full hash of the checkout at `root`, "unknown" when there is none."""
    return _git(Path(root), "rev-parse", "--verify", "HEAD") or UNKNOWN


def git_dirty(root: Path = REPO_ROOT) -> bool | None:
    """Whether tracked files differ from HEAD (None when unknown)."""
    out = _git(Path(root), "status", "--porcelain", "--untracked-files=no")
    return None if out is None else bool(out)


def invocation(argv: list[str] | None = None) -> str:
    """The command line as typed: `handoff eval ...` when it came through the CLI."""
    argv = list(sys.argv if argv is None else argv)
    if len(argv) > 1 and argv[1] == "eval" and Path(argv[0]).name in ("handoff", "cli.py"):
        argv[0] = "handoff"
    return shlex.join(argv)


def provenance(command: str | None = None, root: Path = REPO_ROOT) -> dict:
    return {"version": project_version(root), "commit": git_commit(root), "dirty": git_dirty(root),
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "command": command if command is not None else invocation()}


def result_header(controller: dict, label: str | None = None, command: str | None = None) -> dict:
    """The fields every result JSON starts with: which controller (policy, adapter, IK head
    and the `controller` block the report groups rows on), an optional display label, and
    the provenance block."""
    return {"policy": controller.get("policy"), "adapter": controller.get("adapter"),
            "ik_head": controller.get("ik_head"), "label": label, "controller": controller,
            "provenance": provenance(command)}
