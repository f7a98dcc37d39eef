"""`handoff plan`: the printed and JSON plans, the LLM path through --llm-config, the errors."""

import json

import pytest

from handoff_tools.cli import main
from handoff_tools.planner.fake_endpoint import FakeChatEndpoint, chat_answer
from handoff_tools.planner.llm_config import ENV_API_KEY, ENV_BASE_URL, ENV_MODEL


@pytest.fixture(autouse=True)
def no_llm_env(monkeypatch):
    for name in (ENV_BASE_URL, ENV_MODEL, ENV_API_KEY):
        monkeypatch.delenv(name, raising=False)


def test_plan_prints_tasks(capsys):
    assert main(["plan", "Pick the red box and put it on the table"]) == 0
    out = capsys.readouterr().out
    assert "parsed by the grammar" in out
    assert '1. pick(object="red box", hand=right)' in out
    assert '2. place(object="red box", target="table", hand=right)' in out


def test_plan_json(capsys):
    assert main(["plan", "--json", "walk to the shelf and grab the cube with your left hand"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["source"] == "grammar"
    assert plan["tasks"] == [{"type": "go_to", "target": "shelf"},
                             {"type": "pick", "object": "cube", "hand": "left", "squat": None, "source": None}]


def test_plan_unparsable_without_llm(capsys):
    assert main(["plan", "juggle three balls"]) == 2
    err = capsys.readouterr().err
    assert "Accepted forms:" in err and "No LLM fallback is configured" in err


def test_plan_llm_config_file(tmp_path, capsys):
    answer = {"tasks": [{"type": "go_to", "object": None, "target": "desk", "hand": None, "from_hand": None,
                         "to_hand": None, "squat": None}]}
    with FakeChatEndpoint(lambda request: chat_answer(answer)) as endpoint:
        config = tmp_path / "planner.yaml"
        config.write_text(f"llm:\n  base_url: {endpoint.base_url}\n  model: fake\n  timeout_s: 5\n")
        assert main(["plan", "--json", "--llm-config", str(config), "wander over near the desk"]) == 0
        plan = json.loads(capsys.readouterr().out)
        assert plan == {"instruction": "wander over near the desk", "source": "llm",
                        "tasks": [{"type": "go_to", "target": "table"}]}
        assert main(["plan", "--no-llm", "--llm-config", str(config), "wander over near the desk"]) == 2
        assert "No LLM fallback" in capsys.readouterr().err


def test_plan_llm_down_is_exit_2(monkeypatch, capsys):
    monkeypatch.setenv(ENV_BASE_URL, "http://127.0.0.1:9")   # discard port: nothing listens
    monkeypatch.setenv(ENV_MODEL, "m")
    assert main(["plan", "wander about"]) == 2
    assert "error: LLM 'm' at http://127.0.0.1:9/v1/chat/completions" in capsys.readouterr().err
