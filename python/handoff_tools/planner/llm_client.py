"""A client for OpenAI-compatible chat completions (vLLM, llama.cpp server, Ollama, hosted APIs).

One call: `complete_json(messages, schema, name)` POSTs `{base_url}/v1/chat/completions`
with `response_format = {"type": "json_schema", ...}`, then parses the first choice's
message content as JSON and checks it against the schema (json_schema.py): servers honour
`response_format` unevenly, so the check is ours. A single ```json fenced block around the
answer is accepted (small local models add one even when asked for JSON); nothing else is
repaired.

Bounded: the request runs on a worker thread that is given `timeout_s` in total (connect,
send, headers and body); past that the socket is shut down and LLMError says so, so a
server that accepts and then stalls or trickles bytes cannot hang the planner. Standard
library only (http.client, which urllib uses underneath; it ignores *_proxy variables,
which keeps a loopback server reachable when a proxy is set).
"""

from __future__ import annotations

import http.client
import json
import re
import socket
import ssl
import threading
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlparse

from handoff_tools.planner.errors import LLMAnswerError, LLMError
from handoff_tools.planner.json_schema import schema_errors
from handoff_tools.planner.llm_config import LLMConfig

_FENCE_RE = re.compile(r"^\s*```(?:json)?\s*\n?(?P<body>.*?)\n?\s*```\s*$", re.DOTALL)


@dataclass
class _Exchange:
    status: int = 0
    reason: str = ""
    body: bytes = b""
    error: BaseException | None = None
    too_large: bool = False


class ChatClient:
    def __init__(self, config: LLMConfig):
        self.config = config

    def complete_json(self, messages: list[dict], schema: dict, name: str) -> Any:
        """The model's answer to `messages`, parsed and valid against `schema`."""
        body = {
            "model": self.config.model,
            "messages": messages,
            "temperature": 0,
            "max_tokens": self.config.max_tokens,
            "response_format": {"type": "json_schema",
                                "json_schema": {"name": name, "strict": True, "schema": schema}},
        }
        content = self._content(self._post(body))
        fenced = _FENCE_RE.match(content)
        try:
            value = json.loads(fenced.group("body") if fenced else content)
        except json.JSONDecodeError as exc:
            raise LLMAnswerError(f"{self._who()}: the answer is not JSON ({exc.msg} at {exc.pos}): "
                                 f"{content[:120]!r}") from None
        errors = schema_errors(value, schema)
        if errors:
            raise LLMAnswerError(f"{self._who()}: the answer does not match the schema '{name}': "
                                 + "; ".join(errors[:5]))
        return value

    def _who(self) -> str:
        return f"LLM '{self.config.model}' at {self.config.endpoint}"

    def _content(self, response: Any) -> str:
        try:
            message = response["choices"][0]["message"]
        except (KeyError, IndexError, TypeError):
            raise LLMAnswerError(f"{self._who()}: not a chat-completions response (no choices[0].message): "
                                 f"{json.dumps(response)[:160]}") from None
        content = message.get("content") if isinstance(message, dict) else None
        if not isinstance(content, str) or not content.strip():
            refusal = message.get("refusal") if isinstance(message, dict) else None
            why = f"refused: {refusal!r}" if refusal else f"no text content: {json.dumps(message)[:160]}"
            raise LLMAnswerError(f"{self._who()}: {why}")
        return content

    def _post(self, body: dict) -> Any:
        exchange = _Exchange()
        url = urlparse(self.config.endpoint)
        timeout = self.config.timeout_s
        if url.scheme == "https":
            conn: http.client.HTTPConnection = http.client.HTTPSConnection(
                url.hostname, url.port, timeout=timeout, context=ssl.create_default_context())
        else:
            conn = http.client.HTTPConnection(url.hostname, url.port, timeout=timeout)
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.config.api_key:
            headers["Authorization"] = f"Bearer {self.config.api_key}"
        data = json.dumps(body).encode()

        def work() -> None:
            try:
                conn.request("POST", url.path, body=data, headers=headers)
                response = conn.getresponse()
                exchange.status, exchange.reason = response.status, response.reason
                exchange.body = response.read(self.config.max_answer_bytes + 1)
                exchange.too_large = len(exchange.body) > self.config.max_answer_bytes
            except BaseException as exc:   # handed to the caller's thread below
                exchange.error = exc

        worker = threading.Thread(target=work, name="llm-request", daemon=True)
        worker.start()
        worker.join(timeout)
        if worker.is_alive():
            self._abort(conn)
            worker.join(1.0)
            raise LLMError(f"{self._who()}: no complete answer within {timeout:g} s (llm.timeout_s)")
        conn.close()
        error = exchange.error
        if isinstance(error, ConnectionRefusedError):
            raise LLMError(f"{self._who()}: connection refused (is the server running?)")
        if isinstance(error, (socket.timeout, TimeoutError)):
            raise LLMError(f"{self._who()}: timed out after {timeout:g} s (llm.timeout_s)")
        if isinstance(error, (OSError, http.client.HTTPException)):
            raise LLMError(f"{self._who()}: {type(error).__name__}: {error}")
        if error is not None:
            raise error
        if exchange.too_large:
            raise LLMAnswerError(f"{self._who()}: answer larger than {self.config.max_answer_bytes} bytes")
        if exchange.status != 200:
            raise LLMError(f"{self._who()}: HTTP {exchange.status} {exchange.reason}: "
                           f"{exchange.body[:200].decode(errors='replace')}")
        try:
            return json.loads(exchange.body)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise LLMAnswerError(f"{self._who()}: the response body is not JSON: "
                                 f"{exchange.body[:120].decode(errors='replace')!r}") from None

    @staticmethod
    def _abort(conn: http.client.HTTPConnection) -> None:
        """Wake the worker's blocked recv by shutting the socket down under it."""
        sock = conn.sock
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        conn.close()
