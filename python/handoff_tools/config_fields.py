"""The one YAML reader of the tooling's configuration files (runtime, robot, policy contracts,
schedules, tasks): strict where PyYAML is lenient.

  * a key given twice in one mapping is an error naming the key, the file and both lines
    (PyYAML keeps the last silently, yaml-cpp the first: the two sides would disagree);
  * a path that is not a regular file (a directory, FIFO, socket, device) is refused
    before anything reads from it: opening a FIFO for reading blocks until a writer comes.

Syntax errors stay `yaml.YAMLError`s, as callers already turn those into their own messages.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from handoff_tools.errors import DuplicateKeyError, NotRegularFileError

__all__ = ["StrictLoader", "check_regular_file", "load_yaml", "loads_yaml", "read_config_text"]

_MERGE_TAG = "tag:yaml.org,2002:merge"


class StrictLoader(yaml.SafeLoader):
    """SafeLoader whose mappings refuse duplicate keys. `source` names the file in errors."""

    source: str | None = None

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first_line: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:   # `<<: *base` may repeat and override by design
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    continue                     # the base constructor reports unhashable keys
                line = key_node.start_mark.line + 1
                if key in first_line:
                    raise DuplicateKeyError(key, self.source, line, first_line[key])
                first_line[key] = line
        return super().construct_mapping(node, deep=deep)


def _file_kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "directory"
    if stat.S_ISFIFO(mode):
        return "FIFO"
    if stat.S_ISSOCK(mode):
        return "socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "device"
    return "special file"


def check_regular_file(path: str | Path) -> None:
    """Raise NotRegularFileError unless `path` is a regular file (FileNotFoundError if absent)."""
    mode = os.stat(path).st_mode
    if not stat.S_ISREG(mode):
        raise NotRegularFileError(path, _file_kind(mode))


def read_config_text(path: str | Path) -> str:
    """The text of a configuration file, refusing anything but a regular file without blocking.

    The type is checked on the opened descriptor (O_NONBLOCK: opening a FIFO returns at once),
    so a path swapped between a check and the open cannot make the read hang."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise NotRegularFileError(path, _file_kind(mode))
        with os.fdopen(fd, "rb", closefd=True) as f:
            fd = -1
            data = f.read()
    finally:
        if fd >= 0:
            os.close(fd)
    return data.decode("utf-8")


def loads_yaml(text: str, source: str | Path | None = None) -> Any:
    """Parse YAML text strictly; `source` (a path or a description) names it in errors."""
    loader = StrictLoader(text)
    loader.source = None if source is None else str(source)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> Any:
    """Read and parse a configuration file strictly (see the module docstring)."""
    return loads_yaml(read_config_text(path), path)
