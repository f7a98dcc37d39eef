"""Waypoint tracker on synthetic poses: a holonomic base integrating the commands at 50 Hz."""

import math

import numpy as np
import pytest

from handoff_tools.planner.errors import PlannerConfigError
from handoff_tools.planner.pose2d import Pose2D, wrap_angle
from handoff_tools.planner.waypoint_tracker import TrackerConfig, VelocityLimits, Waypoint, WaypointTracker

DT = 0.02


def _run(start: Pose2D, target_xy, target_yaw=None, config=TrackerConfig(), steps=3000):
    """Drive a perfect holonomic base to the target; returns (final pose, outputs)."""
    tracker = WaypointTracker(config)
    pose, outputs = start, []
    for _ in range(steps):
        local = pose.inverse().apply(target_xy)
        yaw = None if target_yaw is None else wrap_angle(target_yaw - pose.yaw)
        out = tracker.update(Waypoint(float(local[0]), float(local[1]), yaw))
        outputs.append(out)
        if out.arrived:
            break
        pose = pose.compose(Pose2D(out.vx * DT, out.vy * DT, out.wz * DT))
    return pose, outputs


@pytest.mark.parametrize("start, target", [
    (Pose2D(0, 0, 0), (3.0, 0.5)),
    (Pose2D(1.0, -2.0, 2.5), (-1.0, 1.0)),
    (Pose2D(0, 0, 0), (-2.0, 0.1)),               # behind the robot
    (Pose2D(0, 0, math.pi / 2), (0.3, 0.0)),      # already closer than the stand-off, to the side
])
def test_converges_to_the_stand_off_facing_the_target(start, target):
    config = TrackerConfig()
    pose, outputs = _run(start, target)
    assert outputs[-1].arrived
    distance = math.dist((pose.x, pose.y), target)
    assert abs(distance - config.stand_off_m) < config.position_tolerance_m + 1e-9
    bearing = math.atan2(target[1] - pose.y, target[0] - pose.x)
    assert abs(wrap_angle(bearing - pose.yaw)) < config.heading_tolerance_rad
    assert (outputs[-1].vx, outputs[-1].vy, outputs[-1].wz) == (0.0, 0.0, 0.0)


def test_arrives_with_the_requested_heading():
    pose, outputs = _run(Pose2D(0, 0, 0), (2.0, 2.0), target_yaw=-math.pi / 2)   # face a table from its +y side
    assert outputs[-1].arrived
    assert abs(wrap_angle(pose.yaw + math.pi / 2)) < 0.1
    np.testing.assert_allclose((pose.x, pose.y), (2.0, 2.45), atol=0.05)


def test_saturates_at_the_contract_ranges():
    limits = VelocityLimits.from_policy("holosoma-g1-walk")
    assert (limits.vx, limits.vy, limits.wz) == ((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0))
    tracker = WaypointTracker.for_policy("holosoma-g1-walk")
    ahead = tracker.update(Waypoint(20.0, 0.0))
    assert (ahead.vx, ahead.vy, ahead.wz) == (1.0, 0.0, 0.0)
    diagonal = tracker.update(Waypoint(10.0, 5.0))         # 26.6 deg: walks and turns at once
    assert diagonal.vx == pytest.approx(1.0) and 0 < diagonal.vy < 1.0 and diagonal.wz > 0
    assert diagonal.vy / diagonal.vx == pytest.approx(0.8 * (5.0 - 0.45 * math.sin(math.atan2(5, 10))) /
                                                      (10.0 - 0.45 * math.cos(math.atan2(5, 10))))
    spin = tracker.update(Waypoint(-0.1, -3.0))             # far to the right: turn in place, saturated
    assert (spin.vx, spin.vy, spin.wz) == (0.0, 0.0, -1.0)
    slow = WaypointTracker(TrackerConfig(limits=limits.scaled(0.4))).update(Waypoint(20.0, 0.0))
    assert slow.vx == pytest.approx(0.4)


def test_target_behind_turns_in_place_first():
    tracker = WaypointTracker()
    out = tracker.update(Waypoint(-2.0, 0.1))
    assert out.vx == 0.0 and out.vy == 0.0 and out.wz == 1.0 and not out.arrived
    exactly_behind = tracker.update(Waypoint(-2.0, 0.0))
    assert exactly_behind.wz == 1.0                          # a fixed side at +-pi: no dithering


def test_stops_inside_tolerance_with_hysteresis():
    config = TrackerConfig()
    tracker = WaypointTracker(config)
    inside = tracker.update(Waypoint(config.stand_off_m + 0.03, 0.0))
    assert inside.arrived and (inside.vx, inside.vy, inside.wz) == (0.0, 0.0, 0.0)
    assert tracker.update(Waypoint(config.stand_off_m + 0.08, 0.0)).arrived      # noise below 2x tolerance
    moved = tracker.update(Waypoint(config.stand_off_m + 0.12, 0.0))
    assert not moved.arrived and moved.vx > 0
    fresh = WaypointTracker(config).update(Waypoint(config.stand_off_m + 0.08, 0.0))
    assert not fresh.arrived                                                     # hysteresis only once arrived


def test_pose2d_rebases_a_waypoint():
    moved = Pose2D(0.5, 0.2, 0.3)          # the pelvis now, in the frame of the sighting
    seen = np.array([1.5, -0.4])
    now = moved.inverse().apply(seen)
    np.testing.assert_allclose(moved.apply(now), seen)
    identity = moved.compose(moved.inverse())
    np.testing.assert_allclose((identity.x, identity.y, identity.yaw), (0, 0, 0), atol=1e-12)
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_bad_config():
    with pytest.raises(PlannerConfigError):
        TrackerConfig(position_tolerance_m=0)
    with pytest.raises(PlannerConfigError):
        VelocityLimits(vx=(0.0, 1.0))
