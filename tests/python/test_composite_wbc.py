"""The composite whole-body controller `holosoma-g1-wbc` in lockstep simulation: every slot of
the 10-D command executed, and bad input answered with its defined reaction.

In-process episodes (MuJoCo + the C++ controller through the bindings, stepped in C++), so
each trial replays bit for bit; one run goes through `handoff sim` over LCM for the report."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from handoff_tools import REPO_ROOT
from handoff_tools.eval.episode import Episode, EpisodeConfig

HOLD = np.array([0.0, 0.0, 0.0, 0.76, 0.097, 0.214, -0.024, 0.097, -0.214, -0.024])
LEFT_ARM = slice(15, 22)


@pytest.fixture(scope="module")
def wbc():
    return Episode(EpisodeConfig(policy="holosoma-g1-wbc"))


def run_phase(ep: Episode, command, seconds: float):
    ep.set_command(command)
    return ep.run(seconds)


def fk_targets(ep: Episode, count: int, seed: int = 0) -> list[np.ndarray]:
    """Wrist targets in front of the body from the forward kinematics of random arm poses
    (left arm sampled, right arm its mirror), so every target is reachable."""
    rng = np.random.default_rng(seed)
    model = ep.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, ep.key)
    pelvis, wrists = model.body("pelvis").id, ep.wrists
    out = []
    while len(out) < count:
        left = np.array([rng.uniform(-0.9, 0.0), rng.uniform(0.05, 0.45), rng.uniform(-0.3, 0.3),
                         rng.uniform(0.3, 1.2), 0.0, 0.0, 0.0])
        right = left * [1, -1, -1, 1, -1, 1, -1]
        q = data.qpos[ep.qadr]
        q[LEFT_ARM] = left
        q[22:29] = right
        data.qpos[ep.qadr] = q
        mujoco.mj_kinematics(model, data)
        rot = data.xmat[pelvis].reshape(3, 3)
        p = [rot.T @ (data.xpos[w] - data.xpos[pelvis]) for w in wrists]
        if p[0][0] < 0.2:   # in front of the body
            continue
        c = HOLD.copy()
        c[4:7], c[7:10] = p
        out.append(c)
    return out


def wrist_errors(trace, command) -> tuple[float, float]:
    return (float(np.linalg.norm(trace.wrist_left - command[4:7], axis=1).mean()),
            float(np.linalg.norm(trace.wrist_right - command[7:10], axis=1).mean()))


def test_standing_reaches_fk_targets_in_front_of_the_body(wbc):
    for command in fk_targets(wbc, 4):
        wbc.stand_up()
        run_phase(wbc, command, 2.0)            # settle
        trace = run_phase(wbc, command, 3.0)    # measure
        left, right = wrist_errors(trace, command)
        drift = float(np.linalg.norm(trace.base_pos[-1, :2] - trace.base_pos[0, :2]))
        assert not trace.fell
        assert left < 0.03 and right < 0.03, (command[4:10], left, right)
        assert drift < 0.05, (command[4:10], drift)


def test_root_height_held_then_back_to_walking(wbc):
    wbc.stand_up()
    run_phase(wbc, HOLD, 1.0)
    low = HOLD.copy()
    low[3] = 0.60
    run_phase(wbc, low, 2.0)                    # blend and descend at <= 0.25 m/s
    held = run_phase(wbc, low, 5.0)
    assert not held.fell
    assert np.all(np.abs(held.base_pos[:, 2] - 0.60) < 0.03)
    status = wbc.ctl.telemetry.wbc
    assert status.mode == "stance" and status.hold == "stance"
    assert abs(status.pelvis_height - held.base_pos[-1, 2]) < 0.01   # the kinematic estimate
    up = run_phase(wbc, HOLD, 3.0)
    assert abs(up.base_pos[-1, 2] - 0.76) < 0.03 and wbc.ctl.telemetry.wbc.mode == "locomotion"
    walk = HOLD.copy()
    walk[0] = 0.5
    trace = run_phase(wbc, walk, 4.0)
    assert not trace.fell
    assert trace.twist[trace.t > trace.t[0] + 2.0, 0].mean() > 0.3


def test_walking_while_carrying_keeps_pace_and_wrists(wbc):
    walker = Episode(EpisodeConfig(policy="holosoma-g1-walk"))
    walk = HOLD.copy()
    walk[0] = 0.5
    walker.stand_up()
    plain = run_phase(walker, walk, 6.0)
    plain_vx = plain.twist[plain.t > plain.t[0] + 3.0, 0].mean()

    carry = walk.copy()
    carry[4:7], carry[7:10] = (0.30, 0.15, 0.0), (0.30, -0.15, 0.0)
    wbc.stand_up()
    trace = run_phase(wbc, carry, 6.0)
    half = trace.t > trace.t[0] + 3.0
    vx = trace.twist[half, 0].mean()
    left = np.linalg.norm(trace.wrist_left[half] - carry[4:7], axis=1).mean()
    right = np.linalg.norm(trace.wrist_right[half] - carry[7:10], axis=1).mean()
    assert not trace.fell
    assert vx >= 0.9 * plain_vx, (vx, plain_vx)
    assert left < 0.05 and right < 0.05, (left, right)


def test_bad_input_has_its_defined_reaction(wbc):
    wbc.stand_up()
    run_phase(wbc, HOLD, 1.0)
    clamped_before = wbc.ctl.command_stats.clamped
    far = HOLD.copy()
    far[4:7], far[7:10] = (10.0, 10.0, 10.0), (10.0, -10.0, -10.0)   # clamped to the range, still out of reach
    trace = run_phase(wbc, far, 2.0)
    assert not trace.fell
    assert wbc.ctl.command_stats.clamped > clamped_before
    assert np.all(np.isfinite(wbc.ctl.telemetry.joint_target))

    too_low = HOLD.copy()
    too_low[3] = 0.2                     # below the range: clamped to 0.3, the stance holds its minimum 0.55
    trace = run_phase(wbc, too_low, 4.0)
    assert not trace.fell and abs(trace.base_pos[-1, 2] - 0.55) < 0.03

    squat_walk = too_low.copy()
    squat_walk[0] = 0.5                  # velocity while squatting: held until the pelvis is back up
    run_phase(wbc, squat_walk, 0.1)
    status = wbc.ctl.telemetry.wbc
    assert status.hold == "rising" and status.mode == "stance"
    trace = run_phase(wbc, squat_walk, 4.0)
    assert not trace.fell and wbc.ctl.telemetry.wbc.mode == "locomotion"
    assert trace.twist[trace.t > trace.t[0] + 2.5, 0].mean() > 0.3

    rejected_before = wbc.ctl.command_stats.rejected
    for slot in range(10):
        bad = HOLD.copy()
        bad[slot] = math.nan
        trace = run_phase(wbc, bad, 0.2)
        assert not trace.fell
        assert np.all(np.isfinite(wbc.ctl.telemetry.joint_target))
    assert wbc.ctl.command_stats.rejected >= rejected_before + 10


@pytest.mark.skipif(sys.platform != "linux", reason="handoff sim needs Linux namespaces")
def test_sim_report_has_wrist_error_and_pelvis_height(tmp_path):
    report, log = tmp_path / "run.json", tmp_path / "run.lcmlog"
    cmd = "0,0,0,0.76,0.3,0.2,0.05,0.3,-0.2,0.05"
    sim = subprocess.run([sys.executable, "-m", "handoff_tools.cli", "sim", "--policy", "holosoma-g1-wbc",
                          "--duration", "5", "--lockstep", f"--command={cmd}", "--report", str(report),
                          "--log", str(log)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=240)
    assert sim.returncode == 0, sim.stderr[-2000:]
    data = json.loads(report.read_text())
    assert not data["fell"]
    assert data["wrist_error_m"]["left"] < 0.03 and data["wrist_error_m"]["right"] < 0.03
    assert abs(data["pelvis_height_m"] - 0.75) < 0.03
    replay = subprocess.run([sys.executable, "-m", "handoff_tools.cli", "log", "report", str(log)], cwd=REPO_ROOT,
                            check=True, capture_output=True, text=True, timeout=120).stdout
    assert '"wrist_error_m"' in replay and '"pelvis_height_m"' in replay


def test_policy_inspect_prints_the_parts_and_refuses_a_bad_composite(tmp_path):
    from handoff_tools.policy.registry import resolve_policy

    run = [sys.executable, "-m", "handoff_tools.cli", "policy", "inspect"]
    good = subprocess.run([*run, "holosoma-g1-wbc"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert good.returncode == 0, good.stderr
    for part in ("composite of:    holosoma-g1-walk", "masked for base: 14 joints", "wrist_cost 10.0",
                 "holds z in [0.55, 0.78] m"):
        assert part in good.stdout
    text = resolve_policy("holosoma-g1-wbc").read_text()
    text = text.replace("base: holosoma_g1_walk.yaml", f"base: {resolve_policy('holosoma-g1-walk')}")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("kp_scale: 2.0", "kp_scale: 9.0"))
    refused = subprocess.run([*run, str(bad)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 1
    assert "arms.kp_scale" in refused.stderr
