"""The planner's errors: every one derives from `PlannerError`, so a runner catches one class
and writes its message as the failure reason. Configuration errors are also `ConfigError`s,
the project's root for bad files and settings; both are `HandoffError`s."""

from __future__ import annotations

from handoff_tools.errors import ConfigError, HandoffError


class PlannerError(HandoffError):
    """Root of the planner's errors; the message is meant to be shown as the failure reason."""


class PlannerConfigError(PlannerError, ConfigError):
    """A bad planner setting (LLM endpoint, camera, tracker or skill parameters)."""


class TaskError(PlannerError):
    """An atomic task with invalid fields (empty object, a hand-off to the same hand, ...)."""


class UnparsableInstruction(PlannerError):
    """The grammar does not cover an instruction and no LLM fallback could parse it."""


class LLMError(PlannerError):
    """The chat-completions endpoint failed: unreachable, timed out, HTTP error."""


class LLMAnswerError(LLMError):
    """The endpoint answered, but not with what was asked (not JSON, wrong schema)."""


class PerceptionError(PlannerError):
    """Camera, rendering, detection or back-projection failed (object not seen, no depth)."""


class SkillError(PlannerError):
    """A skill cannot produce a command: the target is out of the arm's or the stance's reach."""
