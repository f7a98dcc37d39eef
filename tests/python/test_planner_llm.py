"""The OpenAI-compatible client and the reasoner's LLM fallback, against a fake server on loopback."""

import json
import socket
import time

import pytest

from handoff_tools.planner.errors import LLMAnswerError, LLMError, PlannerConfigError
from handoff_tools.planner.fake_endpoint import FakeChatEndpoint, FakeReply, chat_answer
from handoff_tools.planner.llm_client import ChatClient
from handoff_tools.planner.llm_config import LLMConfig, load_llm_config
from handoff_tools.planner.reasoner import TASK_LIST_SCHEMA, Reasoner
from handoff_tools.planner.tasks import GoTo, Hand, HandOff, Pick, Place
from handoff_tools.robot.config import ConfigError

UNPARSABLE = "tidy up by stowing the mug on the rack"   # no grammar form starts with "tidy"


def _task(kind, obj=None, target=None, hand=None, from_hand=None, to_hand=None, squat=None):
    return {"type": kind, "object": obj, "target": target, "hand": hand, "from_hand": from_hand,
            "to_hand": to_hand, "squat": squat}


GOOD_PLAN = {"tasks": [_task("pick", "the Mug", hand="left", squat=False),
                       _task("go_to", target="rack"), _task("place", "mug", "rack", hand="left")]}


def _reasoner(endpoint, timeout_s=5.0):
    return Reasoner(ChatClient(LLMConfig(endpoint.base_url, "fake-model", api_key="sk-test", timeout_s=timeout_s)))


def test_fallback_plan_and_request_shape():
    with FakeChatEndpoint(lambda request: chat_answer(GOOD_PLAN)) as endpoint:
        plan = _reasoner(endpoint).plan(UNPARSABLE)
    assert plan.source == "llm"
    assert plan.tasks == (Pick("mug", Hand.LEFT, False), GoTo("shelf"), Place("mug", "shelf", Hand.LEFT))
    (request,) = endpoint.requests
    assert request.path == "/v1/chat/completions"
    assert request.headers["authorization"] == "Bearer sk-test"
    body = request.body
    assert body["model"] == "fake-model" and body["messages"][-1] == {"role": "user", "content": UNPARSABLE}
    assert body["response_format"]["type"] == "json_schema"
    assert body["response_format"]["json_schema"]["schema"] == TASK_LIST_SCHEMA


def test_grammar_first_no_request():
    with FakeChatEndpoint(lambda request: chat_answer(GOOD_PLAN)) as endpoint:
        plan = _reasoner(endpoint).plan("walk to the bin")
    assert plan.source == "grammar" and endpoint.requests == []


def test_fenced_json_is_accepted():
    fenced = "```json\n" + json.dumps({"tasks": [_task("hand_off", "cube", from_hand="right", to_hand="left")]}) + "\n```"
    with FakeChatEndpoint(lambda request: chat_answer(fenced)) as endpoint:
        assert _reasoner(endpoint).plan(UNPARSABLE).tasks == (HandOff("cube", Hand.RIGHT, Hand.LEFT),)


@pytest.mark.parametrize("reply, error, text", [
    (FakeReply(200, b"<html>not json</html>"), LLMAnswerError, "response body is not JSON"),
    (FakeReply(200, b'{"id": 1}'), LLMAnswerError, "not a chat-completions response"),
    (chat_answer("Sure! Here is your plan: pick the mug."), LLMAnswerError, "answer is not JSON"),
    (chat_answer({"steps": []}), LLMAnswerError, "missing 'tasks'"),
    (chat_answer({"tasks": [{"type": "pick", "object": "mug"}]}), LLMAnswerError, "missing 'hand'"),
    (chat_answer({"tasks": [_task("teleport", target="moon")]}), LLMAnswerError, "is not one of"),
    (chat_answer({"tasks": [_task("hand_off", "cube", from_hand="left", to_hand="left")]}), LLMAnswerError,
     "to itself"),
    (chat_answer({"tasks": [_task("place", "mug")]}), LLMAnswerError, "'target' is required"),
    (chat_answer({"tasks": [_task("pick", "mug on the table", hand="left")]}), LLMAnswerError, "not a plain"),
    (chat_answer({"tasks": []}), LLMAnswerError, "fewer than 1 items"),
    (FakeReply(500, b'{"error": "model not loaded"}'), LLMError, "HTTP 500"),
    (FakeReply(401, b'{"error": "bad key"}'), LLMError, "HTTP 401"),
])
def test_bad_answers_are_clear_errors(reply, error, text):
    with FakeChatEndpoint(lambda request: reply) as endpoint:
        with pytest.raises(error, match=text):
            _reasoner(endpoint).plan(UNPARSABLE)


def test_stalled_server_times_out_without_hanging():
    with FakeChatEndpoint(lambda request: FakeReply(200, b"{}", delay_s=3.0)) as endpoint:
        start = time.monotonic()
        with pytest.raises(LLMError, match=r"within 0.4 s|timed out"):
            _reasoner(endpoint, timeout_s=0.4).plan(UNPARSABLE)
        assert time.monotonic() - start < 2.0


def test_connection_refused():
    with socket.socket() as probe:           # a port that was free a moment ago and has no listener
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    client = ChatClient(LLMConfig(f"http://127.0.0.1:{port}", "m", timeout_s=2.0))
    with pytest.raises(LLMError, match="connection refused"):
        Reasoner(client).plan(UNPARSABLE)


def test_config_from_env_and_file(tmp_path):
    env = {"HANDOFF_LLM_BASE_URL": "http://127.0.0.1:8080/v1/", "HANDOFF_LLM_MODEL": "qwen",
           "HANDOFF_LLM_API_KEY": "k", "HANDOFF_LLM_TIMEOUT_S": "7"}
    config = load_llm_config(env=env)
    assert (config.base_url, config.model, config.api_key, config.timeout_s) == ("http://127.0.0.1:8080", "qwen", "k", 7)
    assert config.endpoint == "http://127.0.0.1:8080/v1/chat/completions"
    assert load_llm_config(env={}) is None
    path = tmp_path / "planner.yaml"
    path.write_text("llm:\n  base_url: http://localhost:1234\n  model: small\n  api_key_env: MY_KEY\n"
                    "  vision_model: small-vl\n")
    config = load_llm_config(path, env={"MY_KEY": "secret"})
    assert (config.model, config.api_key, config.for_vision().model) == ("small", "secret", "small-vl")
    assert load_llm_config(path, env={"HANDOFF_LLM_MODEL": "other"}).model == "other"
    path.write_text("llm:\n  base_url: http://localhost:1234\n  modle: small\n")
    with pytest.raises(PlannerConfigError, match="llm.modle"):
        load_llm_config(path, env={})
    with pytest.raises(ConfigError, match="model name is required"):
        load_llm_config(env={"HANDOFF_LLM_BASE_URL": "http://x:1"})
    with pytest.raises(PlannerConfigError, match="base_url"):
        LLMConfig("ftp://host", "m")
    with pytest.raises(PlannerConfigError, match="timeout_s"):
        LLMConfig("http://host", "m", timeout_s=0)
