"""Tasks in-process (episode stepper): pick-place succeeds on a fixed seed and writes
results.json; bad input ends with a clear reason and the robot standing (safe hold)."""

from __future__ import annotations

import json
import os

import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
pytest.importorskip("handoff_tools._runtime")

from handoff_tools.planner.llm_client import ChatClient  # noqa: E402
from handoff_tools.planner.llm_config import LLMConfig  # noqa: E402
from handoff_tools.tasks.catalog import get_task, parse_seeds  # noqa: E402
from handoff_tools.tasks.cli import run_task  # noqa: E402
from handoff_tools.tasks.inprocess import run_inprocess  # noqa: E402

POLICY = "holosoma-g1-wbc"


def test_pick_place_succeeds_on_seed_0(tmp_path):
    results = run_task(get_task("pick-place"), [0], POLICY, tmp_path)
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk == results
    seed = results["seeds"][0]
    assert results["success_rate"] == 1.0, seed["reason"]
    assert seed["success"] and seed["reason"] == "success"
    names = [p["phase"] for p in seed["phases"]]
    assert names[:2] == ["pick:walk", "pick:perceive"] and "place:release" in names


def _standing(world) -> bool:
    return world.observe().base[2] > 0.6


def test_unknown_object_is_a_clear_failure_and_the_robot_holds():
    result, world = run_inprocess(get_task("pick-place"), 0, POLICY,
                                  "pick up the purple ball and put it on the green pad")
    assert not result.success
    assert result.reason.startswith("unknown object 'purple ball'")
    assert result.phases[-1]["phase"] == "safe_hold"
    assert _standing(world)


def test_unparsable_instruction_without_llm_names_what_is_accepted():
    result, world = run_inprocess(get_task("pick-place"), 0, POLICY, "juggle three oranges")
    assert not result.success and result.reason.startswith("plan: ")
    assert "No LLM fallback is configured" in result.reason
    assert _standing(world)


def test_llm_down_is_a_clear_failure():
    down = ChatClient(LLMConfig(base_url="http://127.0.0.1:9", model="m", timeout_s=2.0))
    result, world = run_inprocess(get_task("pick-place"), 0, POLICY, "juggle three oranges", llm=down)
    assert not result.success and result.reason.startswith("plan: ")
    assert _standing(world)


def test_seed_ranges():
    assert parse_seeds("0-3") == [0, 1, 2, 3] and parse_seeds("3") == [3] and parse_seeds("1,4-5") == [1, 4, 5]
