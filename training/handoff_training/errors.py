"""Training's errors: a run that cannot start or continue as asked. A `HandoffError`, so the
`handoff` CLI prints the message as one line and exits 2."""

from handoff_tools.errors import HandoffError

__all__ = ["TrainingError"]


class TrainingError(HandoffError, RuntimeError):
    """A run that cannot start or continue as asked; the message says what to do instead."""
