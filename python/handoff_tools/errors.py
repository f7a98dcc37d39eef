"""The project's error root.

Every error the tooling raises on purpose derives from `HandoffError`, so the `handoff` CLI
catches one class and prints its message as one line (`error: ...`, exit 2). The message is
meant for the user: it names the file, field or option that is wrong.

Subclasses keep the builtin base their callers caught before (`ValueError` for bad input,
`RuntimeError` for a run that cannot go on), so code that catches those still catches them.
The subclasses live beside the code that raises them; the ones shared across packages are
here and re-exported below.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["HandoffError", "ConfigError", "DuplicateKeyError", "NotRegularFileError"]


class HandoffError(Exception):
    """Root of every error the handoff tooling raises on purpose."""


class ConfigError(HandoffError, ValueError):
    """An invalid configuration file; the message names the file and the field."""


class DuplicateKeyError(ConfigError):
    """A YAML mapping that gives one key twice (PyYAML would silently keep the last)."""

    def __init__(self, key, path: str | Path | None, line: int, first_line: int) -> None:
        self.key, self.path, self.line, self.first_line = key, path, line, first_line
        where = f"{path}:{line}" if path is not None else f"line {line}"
        super().__init__(f"{where}: duplicate key '{key}' (first given on line {first_line})")


class NotRegularFileError(ConfigError):
    """A configuration path that is a directory, FIFO, socket or device, not a file."""

    def __init__(self, path: str | Path, kind: str) -> None:
        self.path, self.kind = path, kind
        super().__init__(f"{path}: is a {kind}, not a regular file")
