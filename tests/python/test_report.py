"""The run report and the renderer work from an LCM log alone (synthetic log here)."""

import math

import lcm
import numpy as np
import pytest

from handoff_tools.lcm_types import handoff_lcm
from handoff_tools.sim.render import pelvis_quat_from_imu, render_log
from handoff_tools.sim.report import report_from_log

T = handoff_lcm()


def _state(t, tick, pos, vel_world, yaw, gyro_z, tilt=0.0):
    m = T.robot_state_t()
    m.utime, m.tick, m.sim_time = int(t * 1e6), tick, t
    # yaw about z, then a tilt about the body x axis
    qz = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    qx = np.array([math.cos(tilt / 2), math.sin(tilt / 2), 0, 0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qx
    m.imu_quat = [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]
    m.imu_gyro, m.imu_accel = [0, 0, gyro_z], [0, 0, 9.81]
    m.num_joints = 29
    m.q, m.dq, m.tau = [0.0] * 29, [0.0] * 29, [0.0] * 29
    m.base_pos, m.base_lin_vel = list(pos), list(vel_world)
    return m


def _telemetry(t, tick, mode, tick_us):
    m = T.tick_telemetry_t()
    m.utime, m.tick, m.mode, m.policy_ran = int(t * 1e6), tick, mode, mode == 2
    m.command, m.num_actions, m.action, m.joint_target = [0.0] * 10, 0, [], []
    m.num_obs, m.observation = 0, []
    m.obs_us, m.policy_us, m.tick_us, m.overruns = 1.0, 2.0, tick_us, tick // 1000
    m.commands_rejected = m.commands_clamped = 0
    return m


def write_log(path, fall_at=None):
    """4 s: stand-up until 1 s, then walking at 0.4 m/s along a 90 deg heading, turning 0.2 rad/s."""
    log = lcm.EventLog(str(path), "w", overwrite=True)
    yaw = math.pi / 2
    for tick in range(2000):
        t = tick * 0.002
        moving = t >= 1.0
        v = 0.4 if moving else 0.0
        pos = [0.0, v * max(0.0, t - 1.0), 0.75]
        tilt = 1.2 if fall_at is not None and t >= fall_at else 0.0
        for channel, msg in (("HANDOFF_ROBOT_STATE", _state(t, tick, pos, [0, v, 0], yaw, 0.2 if moving else 0, tilt)),
                             ("HANDOFF_TELEMETRY", _telemetry(t, tick, 2 if moving else 1, 10.0 + tick % 10))):
            log.write_event(int(t * 1e6), channel, msg.encode())
        if tick % 10 == 0:
            c = T.command_t()
            c.utime, c.seq, c.values = int(t * 1e6), tick, [v, 0, 0.2 if moving else 0] + [0.0] * 7
            log.write_event(int(t * 1e6), "HANDOFF_COMMAND", c.encode())
        if tick == 500:
            e = T.safety_event_t()
            e.utime, e.tick, e.from_mode, e.to_mode, e.reason = int(t * 1e6), tick, "STAND_UP", "POLICY", "stand-up done"
            log.write_event(int(t * 1e6), "HANDOFF_SAFETY_EVENT", e.encode())
    log.close()


def test_report_from_log(tmp_path):
    path = tmp_path / "run.lcmlog"
    write_log(path)
    report = report_from_log(path)
    assert report["fell"] is False
    assert report["policy_start_t"] == pytest.approx(1.0)
    assert report["duration_s"] == pytest.approx(2.998, abs=1e-6)
    # heading is +y in the world, so +y world velocity is forward in the yaw frame
    np.testing.assert_allclose(report["mean_velocity_body"], [0.4, 0.0, 0.2], atol=1e-9)
    assert report["distance_xy"] == pytest.approx(0.4 * 2.998, abs=1e-6)
    assert report["tick_latency_us"]["p50"] == pytest.approx(14.5)
    assert report["overruns"] == 1
    assert report["safety_events"] == [{"t": 1.0, "from": "STAND_UP", "to": "POLICY", "reason": "stand-up done"}]
    series = report["series"]
    assert len(series["t"]) == len(series["commanded"]) == len(series["realized"]) == 200
    assert series["commanded"][-1] == [0.4, 0.0, 0.2]
    assert report == report_from_log(path)   # a log always replays into the same report


def test_fall_detected_after_stand_up(tmp_path):
    path = tmp_path / "fall.lcmlog"
    write_log(path, fall_at=3.0)
    assert report_from_log(path)["fell"] is True


def test_pelvis_orientation_from_imu():
    site = np.array([math.cos(0.1), 0, math.sin(0.1), 0])       # IMU pitched 0.2 rad in the pelvis
    pelvis = np.array([math.cos(0.3), 0, 0, math.sin(0.3)])     # pelvis yawed 0.6 rad
    w1, x1, y1, z1 = pelvis
    w2, x2, y2, z2 = site
    imu = [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
           w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]
    np.testing.assert_allclose(pelvis_quat_from_imu(imu, site), pelvis, atol=1e-12)


def test_render_frames_cpu_only(tmp_path, robot):
    path = tmp_path / "run.lcmlog"
    write_log(path)
    frames = render_log(path, tmp_path / "frames", robot, scene_xml=None, num_frames=2, width=160, height=120)
    assert len(frames) == 2 and all(f.stat().st_size > 1000 for f in frames)
