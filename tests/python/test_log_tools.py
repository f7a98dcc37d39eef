"""`handoff log summary|plot` on a synthetic LCM log with known drops, faults and timings."""

import json

import numpy as np
import pytest

from conftest import REPO_ROOT

pytest.importorskip("lcm")

N_JOINTS = 29
TICKS = 600
DROPPED_STATE_TICKS = {100, 101, 102, 400}        # never reach the log
DROPPED_TELEMETRY_TICKS = {250, 251}               # likewise
TICK_US = 10.0


def _write_log(path):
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
            log.write_event(wall + 160, "HANDOFF_TELEMETRY", m.encode())
        if tick in (0, 50, 500):
            e = t.safety_event_t()
            e.utime, e.tick = utime, tick
            e.from_mode, e.to_mode, e.reason = {0: ("PASSIVE", "STAND_UP", "operator start"),
                                                50: ("STAND_UP", "POLICY", "stand-up complete"),
                                                500: ("POLICY", "DAMP", "orientation: tilt 1.2 rad")}[tick]
            log.write_event(wall + 170, "HANDOFF_SAFETY_EVENT", e.encode())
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


def test_cli_summary_and_plot(log_file, tmp_path, capsys):
    from handoff_tools.cli import main

    assert main(["log", "summary", str(log_file), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot_state_ticks"]["missing"] == 4
    assert main(["log", "summary", str(log_file)]) == 0
    text = capsys.readouterr().out
    assert "4 missing" in text and "orientation: tilt 1.2 rad" in text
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
