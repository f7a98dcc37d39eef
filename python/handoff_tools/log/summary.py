"""Summary and plots of an LCM log recorded with `lcm-logger` or `handoff sim`.

Sources, per message on the runtime's topics (names from the runtime YAML):
  tick_telemetry_t  controller tick time (tick_us), cumulative overruns, the runtime's
                    own tick sequence and clock (utime)
  robot_state_t     the robot link's tick sequence (sim bridge over LCM; `handoff sim
                    --transport dds` mirrors it on LCM for the log)
  joint_command_t   the runtime's answer to a state tick (LCM robot link only)
  safety_event_t    every transition with its reason (faults: into DAMP)

Dropped messages show as tick gaps: a robot_state_t tick advancing by more than one
(states lost between bridge and logger), and telemetry utime gaps over 1.5 tracker
periods (runtime ticks whose telemetry the logger never received, or a loop stall).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handoff_tools.lcm_types import handoff_lcm
from handoff_tools.sim.report import Topics, build_report, plot_velocity, read_log

DAMP_MODE_NAME = "DAMP"
GAP_FACTOR = 1.5


@dataclass
class LogTiming:
    channels: dict[str, int] = field(default_factory=dict)
    state_ticks: list[int] = field(default_factory=list)
    state_log_us: dict[int, int] = field(default_factory=dict)      # tick -> logger timestamp (first)
    command_log_us: dict[int, int] = field(default_factory=dict)    # answered tick -> logger timestamp (first)
    telemetry_utime: list[int] = field(default_factory=list)
    telemetry_tick_us: list[float] = field(default_factory=list)
    first_log_us: int | None = None
    last_log_us: int | None = None


def read_timing(path: str | Path, topics: Topics = Topics()) -> LogTiming:
    """One pass over the log for sequence numbers and timestamps (no physics)."""
    import lcm

    types = handoff_lcm()
    timing = LogTiming()
    log = lcm.EventLog(str(path), "r")
    try:
        for event in log:
            timing.channels[event.channel] = timing.channels.get(event.channel, 0) + 1
            if timing.first_log_us is None:
                timing.first_log_us = event.timestamp
            timing.last_log_us = event.timestamp
            if event.channel == topics.robot_state:
                tick = int(types.robot_state_t.decode(event.data).tick)
                timing.state_ticks.append(tick)
                timing.state_log_us.setdefault(tick, event.timestamp)
            elif event.channel == topics.joint_command:
                tick = int(types.joint_command_t.decode(event.data).tick)
                timing.command_log_us.setdefault(tick, event.timestamp)
            elif event.channel == topics.telemetry:
                msg = types.tick_telemetry_t.decode(event.data)
                timing.telemetry_utime.append(int(msg.utime))
                timing.telemetry_tick_us.append(float(msg.tick_us))
    finally:
        log.close()
    return timing


def _pcts(values) -> dict:
    if len(values) == 0:
        return {"n": 0, "p50": None, "p99": None, "p999": None, "max": None}
    a = np.asarray(values, float)
    return {"n": int(a.size), "p50": round(float(np.percentile(a, 50)), 3),
            "p99": round(float(np.percentile(a, 99)), 3), "p999": round(float(np.percentile(a, 99.9)), 3),
            "max": round(float(a.max()), 3)}


def _tick_gaps(ticks: list[int]) -> dict:
    gaps = [(a, b) for a, b in zip(ticks, ticks[1:]) if b - a > 1]
    return {"gaps": len(gaps), "missing": int(sum(b - a - 1 for a, b in gaps)),
            "repeated_or_reordered": int(sum(1 for a, b in zip(ticks, ticks[1:]) if b <= a)),
            "largest": max((b - a - 1 for a, b in gaps), default=0), "first": [list(g) for g in gaps[:5]]}


def summarize_log(path: str | Path, topics: Topics = Topics(), tracker_rate_hz: float = 500.0) -> dict:
    physics = read_log(path, topics)           # sim/report.py's decoding
    timing = read_timing(path, topics)
    period_us = 1e6 / tracker_rate_hz

    utime = np.asarray(timing.telemetry_utime, np.int64)
    dt = np.diff(utime) if utime.size > 1 else np.zeros(0)
    telemetry_gaps = dt[dt > GAP_FACTOR * period_us]
    matched = sorted(set(timing.state_log_us) & set(timing.command_log_us))
    state_to_command = [timing.command_log_us[t] - timing.state_log_us[t] for t in matched]

    # Faults: transitions into DAMP other than the orderly shutdown or an operator's
    # request (a lockstep `handoff sim` run ends on an operator damp of its own).
    faults = [e for e in physics.safety_events if e["to"] == DAMP_MODE_NAME and e["from"] != DAMP_MODE_NAME
              and not e["reason"].startswith(("shutdown", "operator"))]
    summary = {
        "log": str(path),
        "wall_duration_s": round((timing.last_log_us - timing.first_log_us) / 1e6, 3) if timing.first_log_us else 0.0,
        "messages": dict(sorted(timing.channels.items())),
        "tick_latency_us": _pcts(physics.tick_us),
        # Logger timestamps of a state and the joint command answering it (LCM robot link).
        "state_to_command_us": _pcts(state_to_command),
        "overruns": physics.overruns,
        "robot_state_ticks": _tick_gaps(timing.state_ticks),
        "telemetry": {"ticks": int(utime.size), "period_us": _pcts(dt),
                      "gaps_over_1.5_periods": int(telemetry_gaps.size),
                      "missing_ticks_estimate": int(np.sum(np.round(telemetry_gaps / period_us) - 1))
                      if telemetry_gaps.size else 0},
        "safety_events": physics.safety_events,
        "faults": faults,
    }
    if physics.states:
        report = build_report(physics)
        summary["motion"] = {k: report[k] for k in ("fell", "policy_started", "policy_start_t", "duration_s",
                                                    "mean_velocity_body", "distance_xy")}
    return summary


def plot_log(path: str | Path, out: str | Path, topics: Topics = Topics()) -> list[Path]:
    """OUT.png: commanded vs realized velocity (sim/report.py's plot; needs robot_state_t);
    OUT_timing.png: controller tick time and telemetry period over the run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    written: list[Path] = []
    physics = read_log(path, topics)
    if physics.states:
        plot_velocity(build_report(physics), out)
        written.append(out)
    timing = read_timing(path, topics)
    utime = np.asarray(timing.telemetry_utime, np.int64)
    if utime.size > 1:
        t = (utime - utime[0]) / 1e6
        fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
        axes[0].plot(t, timing.telemetry_tick_us, linewidth=0.5)
        axes[0].set_ylabel("tick [us]")
        axes[1].plot(t[1:], np.diff(utime) / 1e3, linewidth=0.5)
        axes[1].set_ylabel("telemetry period [ms]")
        axes[1].set_xlabel("runtime clock [s]")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.suptitle("controller timing")
        fig.tight_layout()
        timing_path = out.with_name(out.stem + "_timing.png")
        timing_path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(timing_path, dpi=100)
        plt.close(fig)
        written.append(timing_path)
    return written


def format_summary(s: dict) -> str:
    def p(d):
        return "n/a" if d["n"] == 0 else f"p50 {d['p50']:.1f}  p99 {d['p99']:.1f}  p99.9 {d['p999']:.1f}  max {d['max']:.1f}"

    g = s["robot_state_ticks"]
    lines = [
        f"log            {s['log']}  ({s['wall_duration_s']:.1f} s)",
        "messages       " + ", ".join(f"{k} {v}" for k, v in s["messages"].items()),
        f"tick us        {p(s['tick_latency_us'])}",
        f"state->cmd us  {p(s['state_to_command_us'])}",
        f"overruns       {s['overruns']}",
        f"state ticks    {g['gaps']} gaps, {g['missing']} missing (largest {g['largest']}), "
        f"{g['repeated_or_reordered']} repeated/reordered",
        f"telemetry      {s['telemetry']['ticks']} ticks, {s['telemetry']['gaps_over_1.5_periods']} gaps "
        f"(~{s['telemetry']['missing_ticks_estimate']} ticks missing); period us {p(s['telemetry']['period_us'])}",
        f"safety events  {len(s['safety_events'])}, faults (into DAMP) {len(s['faults'])}",
    ]
    for e in s["safety_events"]:
        lines.append(f"  t={e['t']:.3f}  {e['from']} -> {e['to']}  ({e['reason']})")
    if "motion" in s:
        m = s["motion"]
        v = m["mean_velocity_body"]
        lines.append(f"motion         fell={m['fell']} distance {m['distance_xy']:.2f} m, mean v (last half) "
                     f"{v[0]:+.2f} {v[1]:+.2f} {v[2]:+.2f}")
    return "\n".join(lines)
