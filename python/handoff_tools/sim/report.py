"""The run report, computed from an LCM log only, so any log replays into the same report.

Time base: the sim time of the latest robot_state_t seen in the log (the bridge's
clock), so lockstep and free-running runs read the same way. "After stand-up" means
from the first tick the runtime reports POLICY mode (tick_telemetry_t.mode == run_protocol.POLICY_MODE).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handoff_tools.geometry import tilt_and_yaw  # re-exported: sim/run.py imports it from here
from handoff_tools import run_protocol
from handoff_tools.lcm_types import handoff_lcm

FALL_HEIGHT_M = 0.4
FALL_TILT_RAD = 1.0
SERIES_PERIOD_S = 0.02   # the report's time series are sampled at the policy rate


@dataclass(frozen=True)
class Topics:
    command: str = "HANDOFF_COMMAND"
    robot_state: str = "HANDOFF_ROBOT_STATE"
    joint_command: str = "HANDOFF_JOINT_COMMAND"
    telemetry: str = "HANDOFF_TELEMETRY"
    operator: str = "HANDOFF_OPERATOR"
    safety_event: str = "HANDOFF_SAFETY_EVENT"

    @classmethod
    def from_runtime_file(cls, runtime_file) -> "Topics":
        """The topics of a runtime YAML loaded by `_runtime.RuntimeFile.load`."""
        return cls(**{name: getattr(runtime_file.topics, name) for name in cls.__dataclass_fields__})

    @classmethod
    def from_runtime_config(cls, path: str | Path) -> "Topics":
        """The topics of the runtime YAML at `path`, read by the runtime's own loader (a bad
        file raises ConfigError naming the file and the field)."""
        from handoff_tools import _runtime as rt

        return cls.from_runtime_file(rt.RuntimeFile.load(str(path)))


@dataclass
class _State:
    t: float
    base_pos: np.ndarray
    vel_body: np.ndarray     # [vx, vy] in the yaw frame, wz from the IMU gyro
    tilt: float
    q: np.ndarray            # joint positions, motor order


@dataclass
class LogSummary:
    states: list[_State] = field(default_factory=list)
    commands: list[tuple[float, tuple[float, ...]]] = field(default_factory=list)  # (t, c)
    tick_us: list[float] = field(default_factory=list)
    overruns: int = 0
    policy_start_t: float | None = None
    safety_events: list[dict] = field(default_factory=list)


def yaw_frame_velocity(state) -> np.ndarray:
    """A robot_state_t's world velocity rotated into the heading (yaw) frame: forward, left,
    and the yaw rate."""
    _, yaw = tilt_and_yaw(state.imu_quat)
    c, s = math.cos(yaw), math.sin(yaw)
    vx_w, vy_w = state.base_lin_vel[0], state.base_lin_vel[1]
    return np.array([c * vx_w + s * vy_w, -s * vx_w + c * vy_w, state.imu_gyro[2]])


def read_log(path: str | Path, topics: Topics = Topics()) -> LogSummary:
    """The log's states, commands, telemetry and safety events. Commands, the policy start and
    events are placed on the sim clock by the state they refer to (a command's utime, a tick),
    not by where they fell in the log: processes publish them, so their interleaving with the
    states varies by a message between runs."""
    import lcm

    types = handoff_lcm()
    summary = LogSummary()
    tick_to_time: dict[int, float] = {}
    utime_to_time: dict[int, float] = {}
    now = 0.0
    commands: list[tuple[int, float, tuple]] = []       # (utime, time at receipt, values)
    policy_tick: tuple[int, float] | None = None
    events: list[tuple[int, float, dict]] = []
    log = lcm.EventLog(str(path), "r")
    try:
        for event in log:
            if event.channel == topics.robot_state:
                msg = types.robot_state_t.decode(event.data)
                now = float(msg.sim_time)
                tick_to_time[int(msg.tick)] = now
                utime_to_time[int(msg.utime)] = now
                tilt, _ = tilt_and_yaw(msg.imu_quat)
                summary.states.append(_State(now, np.array(msg.base_pos, float), yaw_frame_velocity(msg), tilt,
                                             np.array(msg.q, float)))
            elif event.channel == topics.command:
                msg = types.command_t.decode(event.data)
                commands.append((int(msg.utime), now, tuple(msg.values)))
            elif event.channel == topics.telemetry:
                msg = types.tick_telemetry_t.decode(event.data)
                summary.tick_us.append(float(msg.tick_us))
                summary.overruns = max(summary.overruns, int(msg.overruns))
                if policy_tick is None and msg.mode == run_protocol.POLICY_MODE:
                    policy_tick = (int(msg.tick), now)
            elif event.channel == topics.safety_event:
                msg = types.safety_event_t.decode(event.data)
                events.append((int(msg.tick), now, {"from": msg.from_mode, "to": msg.to_mode, "reason": msg.reason}))
    finally:
        log.close()
    # A planner stamping the state it answers (handoff sim) is placed at that state; another
    # clock falls back to when its command arrived.
    summary.commands = sorted(((utime_to_time.get(u, at), values) for u, at, values in commands),
                              key=lambda c: c[0])
    if policy_tick is not None:
        summary.policy_start_t = tick_to_time.get(policy_tick[0], policy_tick[1])
    summary.safety_events = [{"t": round(tick_to_time.get(tick, at), 6), **fields} for tick, at, fields in events]
    return summary


WRIST_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")


def wrist_positions_pelvis(joint_q: np.ndarray) -> np.ndarray:
    """(N, 29) joint positions (motor order) -> (N, 2, 3) wrist body origins in the pelvis
    frame: forward kinematics of the robot model, so it needs only the joints (the wrist
    targets pL, pR of the command are in this frame)."""
    import mujoco

    from handoff_tools.motion.kinematics import ROBOT_YAML, g1_mjcf_path
    from handoff_tools.robot.config import load_robot

    model = mujoco.MjModel.from_xml_path(str(g1_mjcf_path()))
    data = mujoco.MjData(model)
    names = load_robot(ROBOT_YAML).joint_names
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in names])
    pelvis = model.body("pelvis").id
    wrists = [model.body(b).id for b in WRIST_BODIES]
    out = np.empty((len(joint_q), 2, 3))
    for i, q in enumerate(joint_q):
        data.qpos[:] = model.qpos0
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        rot = data.xmat[pelvis].reshape(3, 3)
        for k, w in enumerate(wrists):
            out[i, k] = rot.T @ (data.xpos[w] - data.xpos[pelvis])
    return out


def _manipulation(half: list, summary: LogSummary) -> dict:
    """Mean wrist distance to the planner's commanded targets and mean pelvis height over
    `half` (states), from the sim's true joint state and base position."""
    commands = summary.commands
    if not half or not commands:
        return {"wrist_error_m": None, "pelvis_height_m": None}
    # Every 10th state (the policy rate): the mean barely changes, FK in Python is not free.
    rows = half[::10]
    ci, current = 0, commands[0][1]
    targets = []
    for s in rows:
        while ci < len(commands) and commands[ci][0] <= s.t:
            current = commands[ci][1]
            ci += 1
        targets.append(current)
    targets = np.array(targets, float)
    wrists = wrist_positions_pelvis(np.array([s.q for s in rows]))
    left = np.linalg.norm(wrists[:, 0] - targets[:, 4:7], axis=1).mean()
    right = np.linalg.norm(wrists[:, 1] - targets[:, 7:10], axis=1).mean()
    return {"wrist_error_m": {"left": round(float(left), 6), "right": round(float(right), 6)},
            "pelvis_height_m": round(float(np.mean([s.base_pos[2] for s in half])), 6)}


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def build_report(summary: LogSummary) -> dict:
    if not summary.states:
        raise ValueError("the log holds no robot_state_t messages")
    start = summary.policy_start_t
    end_t = _window_end(summary)
    active = [s for s in summary.states if start is not None and start <= s.t <= end_t]
    fell = any(s.base_pos[2] < FALL_HEIGHT_M or s.tilt > FALL_TILT_RAD for s in active)
    duration = (end_t - start) if start is not None else 0.0
    half = []
    if active:
        half = [s for s in active if s.t >= start + 0.5 * duration]
        mean_vel = np.mean([s.vel_body for s in half], axis=0).tolist()
        distance = float(np.linalg.norm(active[-1].base_pos[:2] - active[0].base_pos[:2]))
    else:
        mean_vel, distance = [0.0, 0.0, 0.0], 0.0

    # Time series at the policy rate: commanded (planner's command_t) vs realized.
    series = {"t": [], "commanded": [], "realized": [], "pelvis_z": []}
    commands = summary.commands
    ci, current_cmd = 0, (0.0, 0.0, 0.0)
    next_sample = summary.states[0].t
    for s in (s for s in summary.states if s.t <= end_t):
        while ci < len(commands) and commands[ci][0] <= s.t:
            current_cmd = tuple(commands[ci][1][:3])
            ci += 1
        if s.t + 1e-9 >= next_sample:
            series["t"].append(round(s.t, 4))
            series["commanded"].append([round(v, 5) for v in current_cmd])
            series["realized"].append([round(float(v), 5) for v in s.vel_body])
            series["pelvis_z"].append(round(float(s.base_pos[2]), 5))
            next_sample = s.t + SERIES_PERIOD_S

    return {
        "fell": bool(fell),
        "policy_started": start is not None,
        "policy_start_t": None if start is None else round(start, 6),
        "duration_s": round(duration, 6),
        "mean_velocity_body": [round(float(v), 6) for v in mean_vel],
        "distance_xy": round(distance, 6),
        # Second half of the run: each wrist body's mean distance to its commanded target
        # (pelvis frame) and the mean pelvis height, from the sim's true state.
        **_manipulation(half, summary),
        "tick_latency_us": {"p50": _percentile(summary.tick_us, 50), "p99": _percentile(summary.tick_us, 99),
                            "p999": _percentile(summary.tick_us, 99.9)},
        "overruns": summary.overruns,
        "safety_events": summary.safety_events,
        "series": series,
    }


def _window_end(summary: LogSummary) -> float:
    """The end of the measured run: the session's own `operator damp` out of POLICY when there
    is one (a lockstep run chooses that tick, so the window replays exactly; the states the
    stopping processes still publish after it vary by a tick), else the last state."""
    for event in summary.safety_events:
        if event["from"] == run_protocol.mode_name(run_protocol.POLICY_MODE) and \
                event["to"] == run_protocol.mode_name(run_protocol.DAMP_MODE) and event["reason"] == "operator damp":
            return float(event["t"])
    return summary.states[-1].t


def report_from_log(path: str | Path, topics: Topics = Topics()) -> dict:
    return build_report(read_log(path, topics))


def mean_realized_between(report: dict, t0: float, t1: float) -> list[float]:
    """Mean realized [vx, vy, wz] over t0 <= t < t1 (sim time) from the report's series."""
    series = report["series"]
    rows = [v for t, v in zip(series["t"], series["realized"]) if t0 <= t < t1]
    return np.mean(rows, axis=0).tolist() if rows else [0.0, 0.0, 0.0]


def write_report(report: dict, path: str | Path) -> Path:
    """The report JSON at `path`, led by a provenance block (version, commit, date, command);
    the block goes into the file only, so `report` itself stays comparable between runs."""
    from handoff_tools.provenance import provenance

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"provenance": provenance(), **report}, indent=1))
    return path


def write_report_files(report: dict, path: str | Path) -> list[Path]:
    """The report JSON at `path` and its velocity plot beside it (same name, .png): the
    paths written, for the caller to name."""
    return [write_report(report, path), plot_velocity(report, Path(path).with_suffix(".png"))]


def plot_velocity(report: dict, path: str | Path) -> Path:
    """Commanded vs realized vx, vy, wz over time, the policy start marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = report["series"]
    t = np.array(series["t"])
    commanded = np.array(series["commanded"]).reshape(-1, 3)
    realized = np.array(series["realized"]).reshape(-1, 3)
    fig, axes = plt.subplots(3, 1, figsize=(9.5, 6), sharex=True)
    for i, (ax, label) in enumerate(zip(axes, ("vx [m/s]", "vy [m/s]", "wz [rad/s]"))):
        ax.plot(t, commanded[:, i], label="commanded", color="tab:blue", drawstyle="steps-post")
        ax.plot(t, realized[:, i], label="realized (yaw-frame base twist)", color="tab:orange", linewidth=0.8)
        if report.get("policy_start_t") is not None:
            ax.axvline(report["policy_start_t"], color="gray", linestyle="--", linewidth=0.8,
                       label="policy start (end of stand-up)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    # Beside the axes, not over the traces.
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[-1].set_xlabel("sim time [s]")
    fig.suptitle("commanded vs realized velocity (yaw frame)")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
