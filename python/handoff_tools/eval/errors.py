"""The evaluation's error root: an invalid option, protocol or set of result directories.
A ConfigError, so the CLI reports it as one line naming what is wrong."""

from handoff_tools.errors import ConfigError


class EvalError(ConfigError):
    pass
