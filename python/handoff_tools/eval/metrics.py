"""Metric math of the paper's evaluation protocol (section 4, appendix D).

Pure functions over arrays so each rule is tested on constructed data, separately
from any simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

WRIST_TOLERANCE_M = 0.15
DRIFT_LIMIT_M = 0.25


def velocity_mae(commanded: np.ndarray, realized: np.ndarray) -> float:
    """Mean over commands of |cmd - realized| (with `realized` the window-mean velocity this
    is the "of-mean" form; with per-command time-mean errors see `time_mean_abs_error`)."""
    commanded = np.asarray(commanded, dtype=float)
    realized = np.asarray(realized, dtype=float)
    if commanded.shape != realized.shape or commanded.size == 0:
        raise ValueError(f"need equal non-empty shapes, got {commanded.shape} and {realized.shape}")
    return float(np.mean(np.abs(commanded - realized)))


def time_mean_abs_error(commanded: float, velocity: np.ndarray) -> float:
    """E_t |cmd - v(t)| over one command's measured samples: the paper's per-command error.
    Never below |cmd - mean v| (Jensen), equal when v does not cross cmd."""
    velocity = np.asarray(velocity, dtype=float).reshape(-1)
    if velocity.size == 0:
        raise ValueError("no measured samples")
    return float(np.mean(np.abs(float(commanded) - velocity)))


def yaw_frame_twist(base_lin_vel_world: np.ndarray, yaw: np.ndarray, gyro_z: np.ndarray) -> np.ndarray:
    """Body-frame (yaw-only) planar twist [vx, vy, wz] from world-frame velocity.

    The velocity command is expressed in the heading frame, so the world velocity is
    rotated by -yaw; roll/pitch wobble of the pelvis does not leak into vx/vy.
    """
    v = np.asarray(base_lin_vel_world, dtype=float).reshape(-1, 3)
    yaw = np.asarray(yaw, dtype=float).reshape(-1)
    c, s = np.cos(yaw), np.sin(yaw)
    vx = c * v[:, 0] + s * v[:, 1]
    vy = -s * v[:, 0] + c * v[:, 1]
    return np.stack([vx, vy, np.asarray(gyro_z, dtype=float).reshape(-1)], axis=1)


def wrists_within_tolerance(left_err: np.ndarray, right_err: np.ndarray,
                            tolerance: float = WRIST_TOLERANCE_M) -> bool:
    """Both wrists within `tolerance` of their targets at every measured sample."""
    left_err, right_err = np.asarray(left_err, float), np.asarray(right_err, float)
    if left_err.size == 0 or right_err.size == 0:
        return False
    return bool(np.all(left_err <= tolerance) and np.all(right_err <= tolerance))


def horizontal_drift(pelvis_xy: np.ndarray, reference_xy: np.ndarray) -> float:
    """Largest horizontal distance of the pelvis from its position at the start of the trial."""
    pelvis_xy = np.asarray(pelvis_xy, dtype=float).reshape(-1, 2)
    return float(np.max(np.linalg.norm(pelvis_xy - np.asarray(reference_xy, float).reshape(1, 2), axis=1)))


def trial_feasible(left_err, right_err, fell: bool, drift: float,
                   tolerance: float = WRIST_TOLERANCE_M, drift_limit: float = DRIFT_LIMIT_M) -> bool:
    """The paper's feasibility rule: both wrists within 15 cm throughout the measurement
    window, no fall, pelvis horizontal drift under 25 cm."""
    return (not fell) and drift < drift_limit and wrists_within_tolerance(left_err, right_err, tolerance)


@dataclass(frozen=True)
class Hull:
    """A convex hull of 3-D points, or why there is none (`hull` None, volume 0)."""
    volume: float
    hull: ConvexHull | None
    reason: str | None
    points: int

    def contains(self, p: np.ndarray, eps: float = 1e-9) -> np.ndarray:
        """Which rows of `p` (N, 3) lie inside (or on) the hull; none when there is no hull."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        if self.hull is None:
            return np.zeros(len(p), bool)
        eq = self.hull.equations          # n.x + c <= 0 inside
        return np.all(p @ eq[:, :3].T + eq[:, 3] <= eps, axis=1)


def convex_hull(points: np.ndarray) -> Hull:
    """The hull of `points`, with a reason instead of an exception when it has no volume
    (fewer than 4 points, or all on one plane/line)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    n = len(points)
    if n < 4:
        return Hull(0.0, None, f"{n} point{'s' if n != 1 else ''}: a hull needs at least 4", n)
    try:
        h = ConvexHull(points)
    except QhullError:
        return Hull(0.0, None, f"{n} points, all on one plane or line: no volume", n)
    return Hull(float(h.volume), h, None, n)


def hull_volume(points: np.ndarray) -> float:
    """Convex-hull volume of 3-D points; 0 for fewer than 4 or degenerate (coplanar) points."""
    return convex_hull(points).volume


def sample_in_hull(hull: Hull, n: int, rng: np.random.Generator, accept=None, chunk: int = 1024,
                   max_chunks: int = 10000) -> np.ndarray:
    """`n` points uniform inside `hull`, by rejection from its bounding box. Candidates are
    drawn in fixed-size chunks and kept in order, so the first n points for a given rng
    state are a prefix of the first m > n. `accept(points) -> mask` adds a condition
    (e.g. the mirrored point is inside too). Raises ValueError without a hull or when
    `max_chunks` chunks do not yield n points."""
    if hull.hull is None:
        raise ValueError(f"no hull to sample from: {hull.reason}")
    pts = hull.hull.points[hull.hull.vertices]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    out, have = [], 0
    for _ in range(max_chunks):
        if have >= n:
            break
        c = lo + rng.random((chunk, 3)) * (hi - lo)
        ok = hull.contains(c)
        if accept is not None:
            ok &= accept(c)
        out.append(c[ok])
        have += int(ok.sum())
    if have < n:
        raise ValueError(f"{max_chunks} x {chunk} candidates gave {have} of {n} points inside the hull")
    return np.concatenate(out)[:n] if out else np.zeros((0, 3))


def forward_half(points: np.ndarray) -> np.ndarray:
    """Points in the forward half-space x >= 0 (pelvis frame)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return points[points[:, 0] >= 0.0]


@dataclass(frozen=True)
class WorkspaceScore:
    feasible_frac: float
    hull_vol_m3: float
    robust_ws_m3: float
    trials: int
    feasible: int


def robust_workspace(targets: np.ndarray, feasible: np.ndarray) -> WorkspaceScore:
    """Robust WS = hull volume x feasible fraction, both restricted to x >= 0.

    `targets` holds one 3-D point per (trial, wrist) pair and `feasible` the flag of its
    trial. Choices (documented in the report): the hull is built over the *feasible*
    targets' positions, and the fraction counts feasible over all forward targets.
    """
    targets = np.asarray(targets, dtype=float).reshape(-1, 3)
    feasible = np.asarray(feasible, dtype=bool).reshape(-1)
    if len(targets) != len(feasible):
        raise ValueError(f"{len(targets)} targets but {len(feasible)} feasibility flags")
    forward = targets[:, 0] >= 0.0
    n = int(forward.sum())
    if n == 0:
        return WorkspaceScore(0.0, 0.0, 0.0, 0, 0)
    ok = feasible & forward
    frac = float(ok.sum()) / n
    vol = hull_volume(targets[ok])
    return WorkspaceScore(frac, vol, vol * frac, n, int(ok.sum()))
