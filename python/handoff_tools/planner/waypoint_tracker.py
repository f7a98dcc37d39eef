"""Waypoint tracker (paper Fig. 3): a pelvis-frame waypoint -> saturated (vx, vy, wz) at 50 Hz.

Goal: stand `stand_off_m` short of the target point, facing it (or facing `yaw` when the
waypoint gives one, approaching along that heading: the front of a table; farther than
`align_distance_m` from the stand-off point the robot faces where it walks, and turns to
`yaw` on the last stretch). With g the stand-off point and e the heading error, both in the
pelvis frame:

  |e| > turn_in_place_rad  ->  (0, 0, k_yaw e)            turn first (a target behind the robot)
  otherwise                 ->  (k_x gx, k_y gy, k_yaw e)  scaled down as one vector until vx, vy
                                                          fit their ranges (the direction is kept),
                                                          wz clipped to its range
  |g| < position_tolerance_m and |e| < heading_tolerance_rad  ->  arrived, (0, 0, 0)

Arrival has hysteresis: once arrived the tracker stays stopped until an error exceeds
`release_factor` x its tolerance, so a waypoint re-measured with a centimetre of noise does
not restart the gait. The ranges are the policy contract's `command.ranges` (holosoma
walker: vx, vy, wz in [-1, 1]); `VelocityLimits.scaled` slows a carry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from handoff_tools.planner.errors import PlannerConfigError
from handoff_tools.planner.pose2d import wrap_angle

Range = tuple[float, float]


@dataclass(frozen=True)
class VelocityLimits:
    vx: Range = (-1.0, 1.0)
    vy: Range = (-1.0, 1.0)
    wz: Range = (-1.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("vx", "vy", "wz"):
            lo, hi = getattr(self, name)
            if not lo < 0.0 < hi:
                raise PlannerConfigError(f"tracker limits: {name} range {lo, hi} must contain 0 inside it")

    @classmethod
    def from_contract(cls, contract) -> "VelocityLimits":
        """The first three of a PolicyContract's command ranges (vx, vy, wz)."""
        ranges = contract.command.ranges
        return cls(tuple(ranges[0]), tuple(ranges[1]), tuple(ranges[2]))

    @classmethod
    def from_policy(cls, name: str = "holosoma-g1-walk") -> "VelocityLimits":
        from handoff_tools.policy.contract import load_contract
        from handoff_tools.policy.registry import resolve_policy

        return cls.from_contract(load_contract(resolve_policy(name)))

    def scaled(self, factor: float) -> "VelocityLimits":
        return VelocityLimits(*(tuple(factor * v for v in r) for r in (self.vx, self.vy, self.wz)))


@dataclass(frozen=True)
class TrackerConfig:
    stand_off_m: float = 0.45
    position_tolerance_m: float = 0.05
    heading_tolerance_rad: float = 0.1
    k_x: float = 1.0                # 1/s
    k_y: float = 0.8                # 1/s: a little less sideways, the gait strafes worse than it walks
    k_yaw: float = 1.5              # 1/s
    turn_in_place_rad: float = 0.8
    align_distance_m: float = 0.6
    release_factor: float = 2.0
    limits: VelocityLimits = field(default_factory=VelocityLimits)

    def __post_init__(self) -> None:
        positive = ("position_tolerance_m", "heading_tolerance_rad", "k_x", "k_y", "k_yaw", "turn_in_place_rad",
                    "align_distance_m")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise PlannerConfigError(f"tracker.{name} must be > 0")
        if self.stand_off_m < 0.0 or self.release_factor < 1.0:
            raise PlannerConfigError("tracker: stand_off_m >= 0 and release_factor >= 1 required")


@dataclass(frozen=True)
class Waypoint:
    """A target in the pelvis frame; `yaw`: the heading to arrive with (None: face the point)."""
    x: float
    y: float
    yaw: float | None = None


@dataclass(frozen=True)
class TrackerOutput:
    vx: float
    vy: float
    wz: float
    arrived: bool
    position_error: float       # |g|, m
    heading_error: float        # e, rad


class WaypointTracker:
    def __init__(self, config: TrackerConfig = TrackerConfig()):
        self.config = config
        self.arrived = False

    @classmethod
    def for_policy(cls, name: str = "holosoma-g1-walk", **overrides) -> "WaypointTracker":
        return cls(replace(TrackerConfig(**overrides), limits=VelocityLimits.from_policy(name)))

    def reset(self) -> None:
        self.arrived = False

    def errors(self, waypoint: Waypoint) -> tuple[np.ndarray, float]:
        """(stand-off point g, heading error e) in the pelvis frame."""
        target = np.array([waypoint.x, waypoint.y], float)
        distance = float(np.linalg.norm(target))
        if waypoint.yaw is not None:
            approach = np.array([math.cos(waypoint.yaw), math.sin(waypoint.yaw)])
            goal = target - self.config.stand_off_m * approach
            if np.linalg.norm(goal) > self.config.align_distance_m:
                return goal, math.atan2(goal[1], goal[0])
            return goal, wrap_angle(waypoint.yaw)
        else:
            approach = target / distance if distance > 1e-9 else np.array([1.0, 0.0])
            heading = math.atan2(target[1], target[0]) if distance > 1e-9 else 0.0
        return target - self.config.stand_off_m * approach, heading

    def update(self, waypoint: Waypoint) -> TrackerOutput:
        cfg = self.config
        goal, heading = self.errors(waypoint)
        distance = float(np.linalg.norm(goal))
        slack = cfg.release_factor if self.arrived else 1.0
        self.arrived = distance < slack * cfg.position_tolerance_m and abs(heading) < slack * cfg.heading_tolerance_rad
        if self.arrived:
            return TrackerOutput(0.0, 0.0, 0.0, True, distance, heading)
        wz = float(np.clip(cfg.k_yaw * heading, *cfg.limits.wz))
        if abs(heading) > cfg.turn_in_place_rad:
            return TrackerOutput(0.0, 0.0, wz, False, distance, heading)
        velocity = np.array([cfg.k_x * goal[0], cfg.k_y * goal[1]])
        velocity *= _fit_scale(velocity, (cfg.limits.vx, cfg.limits.vy))
        return TrackerOutput(float(velocity[0]), float(velocity[1]), wz, False, distance, heading)


def _fit_scale(vector: np.ndarray, ranges: tuple[Range, Range]) -> float:
    """The largest s <= 1 with s * vector inside the ranges."""
    scale = 1.0
    for value, (lo, hi) in zip(vector, ranges):
        if value > hi:
            scale = min(scale, hi / value)
        elif value < lo:
            scale = min(scale, lo / value)
    return scale
