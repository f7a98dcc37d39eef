"""The header every evaluation result JSON starts with; the provenance block itself comes
from handoff_tools.provenance (its one owner, shared with the sim and task reports)."""

from __future__ import annotations

from handoff_tools.provenance import (UNKNOWN, git_commit, git_dirty, invocation,  # noqa: F401 (re-exported)
                                      project_version, provenance)


def result_header(controller: dict, label: str | None = None, command: str | None = None) -> dict:
    """The fields every result JSON starts with: which controller (policy, adapter, IK head
    and the `controller` block the report groups rows on), an optional display label, and
    the provenance block."""
    return {"policy": controller.get("policy"), "adapter": controller.get("adapter"),
            "ik_head": controller.get("ik_head"), "label": label, "controller": controller,
            "provenance": provenance(command)}
