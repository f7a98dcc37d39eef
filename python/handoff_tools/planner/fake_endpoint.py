"""A stand-in OpenAI-compatible endpoint on loopback, for tests and offline checks of the client.

    with FakeChatEndpoint(lambda request: chat_answer({"tasks": [...]})) as endpoint:
        config = LLMConfig(endpoint.base_url, "fake-model")

`reply(request)` receives a `FakeRequest` (path, headers, parsed JSON body) and returns a
`FakeReply` (status, raw body bytes, a delay before answering). The server binds 127.0.0.1
on an ephemeral port only and runs on a daemon thread; leaving the `with` block stops it.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Callable


@dataclass(frozen=True)
class FakeRequest:
    path: str
    headers: dict[str, str]
    body: Any                  # parsed JSON, or the raw text when it is not JSON


@dataclass(frozen=True)
class FakeReply:
    status: int = 200
    body: bytes = b""
    delay_s: float = 0.0


def chat_answer(content: Any) -> FakeReply:
    """A well-formed chat-completions reply whose message content is `content` (JSON-encoded
    unless it is already a string)."""
    text = content if isinstance(content, str) else json.dumps(content)
    body = {"id": "fake", "object": "chat.completion", "model": "fake",
            "choices": [{"index": 0, "finish_reason": "stop", "message": {"role": "assistant", "content": text}}]}
    return FakeReply(200, json.dumps(body).encode())


@dataclass
class FakeChatEndpoint:
    reply: Callable[[FakeRequest], FakeReply]
    requests: list[FakeRequest] = field(default_factory=list)

    def __enter__(self) -> "FakeChatEndpoint":
        endpoint = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802 (http.server's name)
                raw = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                try:
                    body: Any = json.loads(raw)
                except json.JSONDecodeError:
                    body = raw.decode(errors="replace")
                request = FakeRequest(self.path, {k.lower(): v for k, v in self.headers.items()}, body)
                endpoint.requests.append(request)
                answer = endpoint.reply(request)
                time.sleep(answer.delay_s)
                try:
                    self.send_response(answer.status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(answer.body)))
                    self.end_headers()
                    self.wfile.write(answer.body)
                except OSError:      # the client gave up (timeout test): nothing to answer
                    pass

            def log_message(self, *args: Any) -> None:   # keep test output clean
                pass

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        # A short poll interval: shutdown() waits up to one interval.
        self._thread = threading.Thread(target=self._server.serve_forever, args=(0.02,), name="fake-llm", daemon=True)
        self._thread.start()
        return self

    @property
    def base_url(self) -> str:
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}"

    def __exit__(self, *exc: Any) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(5.0)
