"""`handoff log summary|plot` on a synthetic LCM log with known drops, faults and timings."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO_ROOT

pytest.importorskip("lcm")

N_JOINTS = 29
TICKS = 600
DROPPED_STATE_TICKS = {100, 101, 102, 400}        # never reach the log
DROPPED_TELEMETRY_TICKS = {250, 251}               # likewise
TICK_US = 10.0


def _write_log(path, extra_events=()):
    """`extra_events`: (tick, from, to, reason) safety events besides the three transitions."""
    import lcm

    from handoff_tools.lcm_types import handoff_lcm

    t = handoff_lcm()
    log = lcm.EventLog(str(path), "w", overwrite=True)
    wall = 1_000_000
    for tick in range(TICKS):
        wall += 2000
        utime = tick * 2000
        if tick not in DROPPED_STATE_TICKS:
            s = t.robot_state_t()
            s.utime, s.tick, s.sim_time = utime, tick, tick * 0.002
            s.imu_quat, s.imu_gyro, s.imu_accel = [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.0, 9.81]
            s.num_joints = N_JOINTS
            s.q = s.dq = s.tau = [0.0] * N_JOINTS
            s.base_pos, s.base_lin_vel = [0.002 * tick * 0.3, 0.0, 0.78], [0.3, 0.0, 0.0]
            log.write_event(wall, "HANDOFF_ROBOT_STATE", s.encode())
            c = t.joint_command_t()
            c.utime, c.tick, c.num_joints = utime, tick, N_JOINTS
            c.q = c.dq = c.kp = c.kd = c.tau_ff = [0.0] * N_JOINTS
            log.write_event(wall + 150, "HANDOFF_JOINT_COMMAND", c.encode())   # 150 us answer
        if tick % 10 == 0:
            cmd = t.command_t()
            cmd.utime, cmd.seq, cmd.values = utime, tick, [0.3, 0.0, 0.0, 0.78, 0, 0, 0, 0, 0, 0]
            log.write_event(wall + 10, "HANDOFF_COMMAND", cmd.encode())
        if tick not in DROPPED_TELEMETRY_TICKS:
            m = t.tick_telemetry_t()
            m.utime, m.tick, m.mode = utime, tick, 2 if tick >= 50 else 1
            m.command = [0.3, 0.0, 0.0, 0.78, 0, 0, 0, 0, 0, 0]
            m.num_actions, m.action, m.joint_target = 0, [], []
            m.num_obs, m.observation = 0, []
            m.tick_us = 1000.0 if tick == 300 else TICK_US
            m.overruns = 1 if tick >= 300 else 0
            m.commands_rejected = tick // 100          # running totals: largest 5, 3
            m.commands_clamped = 3 if tick >= 200 else 0
            log.write_event(wall + 160, "HANDOFF_TELEMETRY", m.encode())
        if tick in (0, 50, 500):
            e = t.safety_event_t()
            e.utime, e.tick = utime, tick
            e.from_mode, e.to_mode, e.reason = {0: ("PASSIVE", "STAND_UP", "operator start"),
                                                50: ("STAND_UP", "POLICY", "stand-up complete"),
                                                500: ("POLICY", "DAMP", "orientation: tilt 1.2 rad")}[tick]
            log.write_event(wall + 170, "HANDOFF_SAFETY_EVENT", e.encode())
        for ev_tick, from_mode, to_mode, reason in extra_events:
            if ev_tick == tick:
                e = t.safety_event_t()
                e.utime, e.tick, e.from_mode, e.to_mode, e.reason = utime, tick, from_mode, to_mode, reason
                log.write_event(wall + 180, "HANDOFF_SAFETY_EVENT", e.encode())
    log.close()


@pytest.fixture(scope="module")
def log_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.lcmlog"
    _write_log(path)
    return path


def test_summary_finds_drops_latency_and_faults(log_file):
    from handoff_tools.log.summary import summarize_log

    s = summarize_log(log_file)
    gaps = s["robot_state_ticks"]
    assert gaps["gaps"] == 2 and gaps["missing"] == 4 and gaps["largest"] == 3
    assert s["telemetry"]["gaps_over_1.5_periods"] == 1
    assert s["telemetry"]["missing_ticks_estimate"] == 2
    assert s["telemetry"]["ticks"] == TICKS - 2
    assert s["tick_latency_us"]["p50"] == pytest.approx(TICK_US)
    assert s["tick_latency_us"]["max"] == pytest.approx(1000.0)
    assert s["state_to_command_us"]["p50"] == pytest.approx(150.0)
    assert s["overruns"] == 1
    assert [e["to"] for e in s["safety_events"]] == ["STAND_UP", "POLICY", "DAMP"]
    assert [f["reason"] for f in s["faults"]] == ["orientation: tilt 1.2 rad"]
    assert s["motion"]["policy_started"] and not s["motion"]["fell"]
    assert s["messages"]["HANDOFF_ROBOT_STATE"] == TICKS - len(DROPPED_STATE_TICKS)
    assert s["commands"]["rejected"] == 5 and s["commands"]["clamped"] == 3


def test_cli_summary_and_plot(log_file, tmp_path, capsys):
    from handoff_tools.cli import main

    assert main(["log", "summary", str(log_file), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot_state_ticks"]["missing"] == 4
    assert main(["log", "summary", str(log_file)]) == 0
    text = capsys.readouterr().out
    assert "4 missing" in text and "orientation: tilt 1.2 rad" in text
    assert "commands       rejected 5, clamped 3" in text
    out = tmp_path / "plot.png"
    assert main(["log", "plot", str(log_file), "--out", str(out)]) == 0
    assert out.stat().st_size > 1000 and (tmp_path / "plot_timing.png").stat().st_size > 1000
    # `log report` still works beside the new commands.
    assert main(["log", "report", str(log_file)]) == 0
    assert "tick_latency_us" in capsys.readouterr().out
    assert main(["log", "summary", str(tmp_path / "missing.lcmlog")]) == 2


def test_summary_reuses_report_decoding():
    """The physics side comes from sim/report.py (called, not copied)."""
    import inspect

    from handoff_tools.log import summary

    source = inspect.getsource(summary)
    assert "from handoff_tools.sim.report import" in source
    assert "robot_state_t.decode(event.data).tick" in source and "base_lin_vel" not in source
    assert (REPO_ROOT / "python" / "handoff_tools" / "log" / "cli.py").is_file()


@pytest.mark.parametrize("content, message", [
    (bytes(range(256)) * 20, "not an LCM log"),
    (b"", "empty file, not an LCM log"),
])
def test_summary_and_plot_refuse_a_file_that_is_not_a_log(tmp_path, capsys, content, message):
    from handoff_tools.cli import main

    path = tmp_path / "x.lcmlog"
    path.write_bytes(content)
    assert main(["log", "summary", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {message}" in err and "faults" not in err
    assert main(["log", "plot", str(path), "--out", str(tmp_path / "p.png")]) == 2
    assert message in capsys.readouterr().err


def test_summary_counts_safety_event_reasons_including_events_without_a_transition(tmp_path, capsys):
    from handoff_tools.cli import main

    path = tmp_path / "refusals.lcmlog"
    refused = "refused: reset: not allowed from this source"
    _write_log(path, [(60, "POLICY", "POLICY", refused), (70, "POLICY", "POLICY", refused),
                      (80, "POLICY", "POLICY", "command: another planner source")])
    assert main(["log", "summary", str(path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["safety_event_reasons"] == {refused: 2, "operator start": 1, "stand-up complete": 1,
                                         "command: another planner source": 1, "orientation: tilt 1.2 rad": 1}
    assert [f["reason"] for f in s["faults"]] == ["orientation: tilt 1.2 rad"]
    assert main(["log", "summary", str(path)]) == 0
    text = capsys.readouterr().out
    assert f"        2  {refused}" in text and "        1  command: another planner source" in text
    transitions = text.split("  transitions\n")[1]
    assert refused not in transitions and "POLICY -> DAMP" in transitions


def test_summary_into_a_closed_pipe_ends_quietly(log_file):
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    proc = subprocess.Popen([sys.executable, "-m", "handoff_tools.cli", "log", "summary", str(log_file), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO_ROOT, env=env)
    proc.stdout.close()          # the reader is gone before anything is written (`| head -0`)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert b"BrokenPipe" not in err and b"Traceback" not in err


def test_summary_names_a_message_it_cannot_decode(tmp_path, capsys):
    """A log from another message version fails on the first such event, naming its channel."""
    import lcm

    from handoff_tools.cli import main

    path = tmp_path / "old.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    log.write_event(1, "HANDOFF_TELEMETRY", b"\x00" * 16)
    log.close()
    assert main(["log", "summary", str(path)]) == 2
    assert f"{path}: cannot decode a HANDOFF_TELEMETRY message" in capsys.readouterr().err
