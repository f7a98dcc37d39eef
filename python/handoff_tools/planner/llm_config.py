"""Where the OpenAI-compatible endpoint is: a YAML file's `llm:` block, then the environment.

    llm:
      base_url: http://127.0.0.1:8080     # {base_url}/v1/chat/completions (a trailing /v1 is accepted)
      model: qwen2.5-vl-7b-instruct
      api_key_env: HANDOFF_LLM_API_KEY   # the key is read from this variable, never stored in the file
      timeout_s: 30                      # connect + whole answer, per request
      vision_model: ...                  # optional: the VLM detector's model (default: model)

Environment variables override the file: HANDOFF_LLM_BASE_URL, HANDOFF_LLM_MODEL,
HANDOFF_LLM_API_KEY, HANDOFF_LLM_TIMEOUT_S, HANDOFF_VLM_MODEL. No base URL anywhere means
"no LLM": the reasoner then uses its grammar only and the detector the segmentation stand-in.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping
from urllib.parse import urlparse

import yaml

from handoff_tools.config_fields import load_yaml
from handoff_tools.errors import ConfigError
from handoff_tools.planner.errors import PlannerConfigError

ENV_BASE_URL = "HANDOFF_LLM_BASE_URL"
ENV_MODEL = "HANDOFF_LLM_MODEL"
ENV_API_KEY = "HANDOFF_LLM_API_KEY"
ENV_TIMEOUT = "HANDOFF_LLM_TIMEOUT_S"
ENV_VISION_MODEL = "HANDOFF_VLM_MODEL"
_FILE_KEYS = {"base_url", "model", "api_key_env", "timeout_s", "vision_model", "max_tokens"}


@dataclass(frozen=True)
class LLMConfig:
    base_url: str                  # scheme://host[:port][/prefix], without /v1
    model: str
    api_key: str | None = None
    timeout_s: float = 30.0        # bound on one request: connect, send, and the whole answer
    vision_model: str | None = None
    max_tokens: int = 1024
    max_answer_bytes: int = 4 << 20

    def __post_init__(self) -> None:
        url = urlparse(self.base_url)
        if url.scheme not in ("http", "https") or not url.netloc:
            raise PlannerConfigError(f"llm.base_url: expected http(s)://host[:port][/path], got {self.base_url!r}")
        base = self.base_url.rstrip("/")
        object.__setattr__(self, "base_url", base[:-3] if base.endswith("/v1") else base)
        if not self.model:
            raise PlannerConfigError("llm.model: a model name is required with a base URL "
                                     f"(set {ENV_MODEL} or llm.model)")
        if not (isinstance(self.timeout_s, (int, float)) and math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise PlannerConfigError(f"llm.timeout_s: expected a positive number of seconds, got {self.timeout_s!r}")

    @property
    def endpoint(self) -> str:
        return f"{self.base_url}/v1/chat/completions"

    def for_vision(self) -> "LLMConfig":
        return replace(self, model=self.vision_model or self.model)


def load_llm_config(path: str | Path | None = None, env: Mapping[str, str] | None = None) -> LLMConfig | None:
    """The endpoint from `path` (its `llm:` block) overridden by the environment; None if none is set."""
    env = os.environ if env is None else env
    node: dict = {}
    where = str(path) if path else "environment"
    if path is not None:
        try:
            data = load_yaml(path) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise PlannerConfigError(f"{path}: {exc}") from None
        except ConfigError as exc:      # duplicate key, not a regular file: names the file itself
            raise PlannerConfigError(str(exc)) from None
        node = data.get("llm") if isinstance(data, dict) else None
        if not isinstance(node, dict):
            raise PlannerConfigError(f"{path}: expected a mapping with an `llm:` block")
        unknown = sorted(set(node) - _FILE_KEYS)
        if unknown:
            raise PlannerConfigError(f"{path}: field 'llm.{unknown[0]}': unknown field "
                                     f"(known: {', '.join(sorted(_FILE_KEYS))})")
    base_url = env.get(ENV_BASE_URL) or node.get("base_url")
    if not base_url:
        return None
    key_var = node.get("api_key_env", ENV_API_KEY)
    timeout = env.get(ENV_TIMEOUT, node.get("timeout_s", 30.0))
    try:
        timeout = float(timeout)
        max_tokens = int(node.get("max_tokens", 1024))
    except (TypeError, ValueError):
        raise PlannerConfigError(f"{where}: llm.timeout_s / max_tokens: expected numbers") from None
    try:
        return LLMConfig(base_url=str(base_url), model=str(env.get(ENV_MODEL) or node.get("model") or ""),
                         api_key=env.get(key_var) or env.get(ENV_API_KEY) or None, timeout_s=timeout,
                         vision_model=env.get(ENV_VISION_MODEL) or node.get("vision_model"), max_tokens=max_tokens)
    except PlannerConfigError as exc:
        raise PlannerConfigError(f"{where}: {exc}") from None
