"""Tasks end to end through the real runtime: the planner in this CLI process, handoff-runtime
and handoff-sim-bridge as their own processes on LCM, lockstep, in the private network
namespace the CLI makes itself (`unshare -rn`, loopback only).

1. `handoff task run pick-place --mode lcm --seeds 0` succeeds, and the run follows the
   in-process one on the episode stepper: the same plan, the same phases, each starting
   within 0.3 s (both mirror one run protocol: stand-up on the band, band off when POLICY
   starts, 50 Hz commands; over LCM the planner learns of POLICY one tick later).
2. An unknown object over LCM: a clear reason in results.json, the safe hold, the runtime
   still in POLICY until the planner's own damp at the end (no fall, no fault), and the CLI
   returns (nothing hangs).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO_ROOT, skip_unless_sim_available

RUNTIME = REPO_ROOT / "build" / "release" / "runtime" / "handoff-runtime"
BRIDGE = REPO_ROOT / "build" / "release" / "runtime" / "handoff-sim-bridge"
POLICY = "holosoma-g1-wbc"


def _task_run(tmp_path, *extra, timeout=600):
    skip_unless_sim_available(RUNTIME, BRIDGE)
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"), MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    argv = [sys.executable, "-m", "handoff_tools.cli", "task", "run", "pick-place", "--mode", "lcm",
            "--policy", POLICY, "--seeds", "0", "--out", str(tmp_path), *extra]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=REPO_ROOT, env=env)
    results_path = tmp_path / "results.json"
    assert results_path.is_file(), f"no results.json; stderr:\n{done.stderr[-3000:]}\nstdout:\n{done.stdout[-3000:]}"
    return done, json.loads(results_path.read_text())


def _safety_events(tmp_path):
    report = json.loads((tmp_path / "lcm" / "seed0_run.json").read_text())
    return report, [(e["from"], e["to"], e["reason"]) for e in report["safety_events"]]


def test_pick_place_over_lcm_succeeds_and_matches_the_in_process_run(tmp_path):
    done, results = _task_run(tmp_path)
    seed = results["seeds"][0]
    assert done.returncode == 0, seed["reason"]
    assert results["mode"] == "lcm" and results["success_rate"] == 1.0
    assert seed["success"] and seed["reason"] == "success"
    goal = seed["goals"][0]
    assert goal["object"] == "red_box" and not goal["held"] and abs(goal["above_top_m"]) < 0.02

    report, events = _safety_events(tmp_path)
    assert not report["fell"]
    assert events[:2] == [("PASSIVE", "STAND_UP", "operator start"), ("STAND_UP", "POLICY", "stand-up complete")]
    assert events[2][1] == "DAMP" and events[2][2] == "operator damp"      # the planner's own end
    assert (tmp_path / "lcm" / "seed0.lcmlog").stat().st_size > 0

    os.environ.setdefault("MUJOCO_GL", "osmesa")
    pytest.importorskip("handoff_tools._runtime")
    from handoff_tools.tasks.catalog import get_task
    from handoff_tools.tasks.inprocess import run_inprocess

    local, _ = run_inprocess(get_task("pick-place"), 0, POLICY)
    assert seed["plan"] == local.plan and local.success
    here, there = seed["phases"], local.to_dict()["phases"]
    assert [p["phase"] for p in here] == [p["phase"] for p in there]
    # Over LCM the planner learns of the policy's start from the tick's telemetry, one tick
    # (2 ms) after the stepper does: the band and the first command come that much later,
    # and the walks' ends drift apart by a few planner steps at most.
    for a, b in zip(here, there):
        assert abs(a["start_s"] - b["start_s"]) <= 0.3, (a, b)


def test_unknown_object_over_lcm_fails_clearly_and_holds(tmp_path):
    done, results = _task_run(tmp_path, "--instruction", "pick up the purple ball and put it on the green pad")
    seed = results["seeds"][0]
    assert done.returncode == 1
    assert not seed["success"] and seed["reason"].startswith("unknown object 'purple ball'")
    assert seed["phases"][-1]["phase"] == "safe_hold"
    report, events = _safety_events(tmp_path)
    assert not report["fell"]
    assert [e[1] for e in events] == ["STAND_UP", "POLICY", "DAMP"]
    assert report["pelvis_height_m"] > 0.6
