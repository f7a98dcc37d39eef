"""Summary and plots of an LCM log recorded with `lcm-logger` or `handoff sim`.

Sources, per message on the runtime's topics (names from the runtime YAML):
  tick_telemetry_t  controller tick time (tick_us), cumulative overruns, the runtime's
                    own tick sequence and clock (utime)
  robot_state_t     the robot link's tick sequence (sim bridge over LCM; `handoff sim
                    --transport dds` mirrors it on LCM for the log)
  joint_command_t   the runtime's answer to a state tick (LCM robot link only)
  safety_event_t    every transition with its reason (faults: into DAMP), and events without
                    a transition (from == to: refusals and the like), counted by reason

The telemetry's running totals of refused input (commands rejected or clamped, and whatever
other `commands_*` / `*_refused` / `*_rejected` counters the message carries) are reported
as their largest value in the log.

Dropped messages show as tick gaps: a robot_state_t tick advancing by more than one
(states lost between bridge and logger), and telemetry utime gaps over 1.5 tracker
periods (runtime ticks whose telemetry the logger never received, or a loop stall).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handoff_tools.errors import HandoffError
from handoff_tools.lcm_types import handoff_lcm
from handoff_tools.run_protocol import DAMP_MODE, mode_name
from handoff_tools.sim.report import Topics, build_report, plot_velocity, read_log

GAP_FACTOR = 1.5
DEFAULT_TRACKER_RATE_HZ = 500.0  # the controller's default, for a log read without its runtime YAML
LCM_SYNC_WORD = b"\xed\xa1\xda\x01"     # every event of an LCM log starts with it (big-endian)
TEXT_REASONS = 20                          # reason groups the text summary lists
TEXT_TRANSITIONS = 50                      # transitions the text summary lists one by one


class LogError(HandoffError, ValueError):
    """A file that is not an LCM log; the message names it."""


def check_lcm_log(path: str | Path) -> None:
    """Raise LogError unless `path` starts with an LCM event (the reader would read any bytes
    as an empty log and report nothing wrong)."""
    with open(path, "rb") as f:
        head = f.read(len(LCM_SYNC_WORD))
    if not head:
        raise LogError(f"{path}: empty file, not an LCM log")
    if head != LCM_SYNC_WORD:
        raise LogError(f"{path}: not an LCM log (it does not start with the LCM event sync word)")


def _counter_names() -> list[str]:
    """The telemetry's running totals of refused input, as many as this build's message has."""
    return [n for n in handoff_lcm().tick_telemetry_t.__slots__
            if n.startswith("commands_") or n.endswith(("_refused", "_rejected"))]


@dataclass
class LogTiming:
    channels: dict[str, int] = field(default_factory=dict)
    state_ticks: list[int] = field(default_factory=list)
    state_log_us: dict[int, int] = field(default_factory=dict)      # tick -> logger timestamp (first)
    command_log_us: dict[int, int] = field(default_factory=dict)    # answered tick -> logger timestamp (first)
    telemetry_utime: list[int] = field(default_factory=list)
    telemetry_tick_us: list[float] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)          # running totals: largest seen
    first_log_us: int | None = None
    last_log_us: int | None = None


def read_timing(path: str | Path, topics: Topics = Topics()) -> LogTiming:
    """One pass over the log for sequence numbers, timestamps and counters (no physics)."""
    import lcm

    check_lcm_log(path)
    types = handoff_lcm()
    counter_names = _counter_names()
    timing = LogTiming()
    log = lcm.EventLog(str(path), "r")
    try:
        for event in log:
            try:
                _account(timing, event, types, topics, counter_names)
            except ValueError as exc:      # the message type's fingerprint or length does not match
                raise LogError(f"{path}: cannot decode a {event.channel} message ({exc}): recorded with "
                               "another version of runtime/messages/handoff_lcm.lcm?") from exc
    finally:
        log.close()
    return timing


def _account(timing: LogTiming, event, types, topics: Topics, counter_names: list[str]) -> None:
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
        for name in counter_names:
            value = int(getattr(msg, name))
            if value > timing.counters.get(name, -1):
                timing.counters[name] = value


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


def summarize_log(path: str | Path, topics: Topics = Topics(), tracker_rate_hz: float = DEFAULT_TRACKER_RATE_HZ) -> dict:
    timing = read_timing(path, topics)         # first: it refuses a file that is not a log
    physics = read_log(path, topics)           # sim/report.py's decoding
    period_us = 1e6 / tracker_rate_hz

    utime = np.asarray(timing.telemetry_utime, np.int64)
    dt = np.diff(utime) if utime.size > 1 else np.zeros(0)
    telemetry_gaps = dt[dt > GAP_FACTOR * period_us]
    matched = sorted(set(timing.state_log_us) & set(timing.command_log_us))
    state_to_command = [timing.command_log_us[t] - timing.state_log_us[t] for t in matched]

    # Faults: transitions into DAMP other than the orderly shutdown or an operator's
    # request (a lockstep `handoff sim` run ends on an operator damp of its own).
    damp = mode_name(DAMP_MODE)
    faults = [e for e in physics.safety_events if e["to"] == damp and e["from"] != damp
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
        # Running totals from the telemetry (0 when the log has no telemetry).
        "commands": {name.removeprefix("commands_"): timing.counters.get(name, 0)
                     for name in _counter_names() if name.startswith("commands_")},
        "counters": {name: timing.counters.get(name, 0)
                     for name in _counter_names() if not name.startswith("commands_")},
        "safety_events": physics.safety_events,
        "safety_event_reasons": dict(Counter(e["reason"] for e in physics.safety_events).most_common()),
        "faults": faults,
    }
    if physics.states:
        report = build_report(physics)
        summary["motion"] = {k: report[k] for k in ("fell", "policy_started", "policy_start_t", "duration_s",
                                                    "mean_velocity_body", "distance_xy")}
    return summary


def plot_log(path: str | Path, out: str | Path, topics: Topics = Topics(),
             tracker_rate_hz: float = DEFAULT_TRACKER_RATE_HZ) -> list[Path]:
    """OUT.png: commanded vs realized velocity (sim/report.py's plot; needs robot_state_t);
    OUT_timing.png: controller tick time and telemetry period over the run against the tick
    budget (one tracker period), and the tick-time distribution."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    written: list[Path] = []
    check_lcm_log(path)
    physics = read_log(path, topics)
    if physics.states:
        written.append(plot_velocity(build_report(physics), out))
    timing = read_timing(path, topics)
    utime = np.asarray(timing.telemetry_utime, np.int64)
    if utime.size > 1:
        budget_ms = 1e3 / tracker_rate_hz
        budget = dict(color="tab:red", linestyle="--", linewidth=1.0,
                      label=f"budget {budget_ms:g} ms (one {tracker_rate_hz:g} Hz tracker period)")
        t = (utime - utime[0]) / 1e6
        tick_ms = np.asarray(timing.telemetry_tick_us, float) / 1e3
        fig, axes = plt.subplots(3, 1, figsize=(9.5, 7.5))
        # Log scales: ticks take tens of microseconds against a 2 ms budget, and the rare
        # slow ticks that matter are a few counts in thousands.
        axes[0].plot(t, tick_ms, linewidth=0.5, label="tick compute time")
        axes[0].axhline(budget_ms, **budget)
        axes[0].set_yscale("log")
        axes[0].set_ylabel("tick time [ms]")
        axes[0].set_xlabel("runtime clock [s]")
        axes[1].plot(t[1:], np.diff(utime) / 1e3, linewidth=0.5, label="telemetry period (tick to tick)")
        axes[1].axhline(budget_ms, **{**budget, "label": f"nominal period {budget_ms:g} ms"})
        axes[1].set_ylabel("period [ms]")
        axes[1].set_xlabel("runtime clock [s]")
        positive = tick_ms[tick_ms > 0]
        if positive.size:
            lo, hi = positive.min(), max(positive.max(), budget_ms)
            axes[2].hist(positive, bins=np.geomspace(lo, hi * 1.05, 60), color="tab:blue", label="ticks")
            axes[2].set_xscale("log")
            axes[2].set_yscale("log")
        axes[2].axvline(budget_ms, **budget)
        axes[2].set_xlabel("tick time [ms]")
        axes[2].set_ylabel("ticks [count]")
        for ax in axes:
            ax.grid(alpha=0.3, which="both" if ax.get_yscale() == "log" else "major")
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        fig.suptitle("controller timing")
        fig.tight_layout()
        timing_path = out.with_name(out.stem + "_timing.png")
        timing_path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(timing_path, dpi=100, bbox_inches="tight")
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
        "commands       " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in s["commands"].items()),
    ]
    if s["counters"]:
        lines.append("counters       " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in s["counters"].items()))
    lines.append(f"safety events  {len(s['safety_events'])}, faults (into DAMP) {len(s['faults'])}")
    reasons = list(s["safety_event_reasons"].items())
    if reasons:
        lines.append("  by reason")
        lines += [f"  {n:>7}  {reason}" for reason, n in reasons[:TEXT_REASONS]]
        if len(reasons) > TEXT_REASONS:
            lines.append(f"  ... {len(reasons) - TEXT_REASONS} more reasons (--json lists them all)")
    transitions = [e for e in s["safety_events"] if e["from"] != e["to"]]
    if transitions:
        lines.append("  transitions")
        lines += [f"  t={e['t']:.3f}  {e['from']} -> {e['to']}  ({e['reason']})" for e in transitions[:TEXT_TRANSITIONS]]
        if len(transitions) > TEXT_TRANSITIONS:
            lines.append(f"  ... {len(transitions) - TEXT_TRANSITIONS} more transitions (--json lists them all)")
    if "motion" in s:
        m = s["motion"]
        v = m["mean_velocity_body"]
        lines.append(f"motion         fell={m['fell']} distance {m['distance_xy']:.2f} m, mean v (last half) "
                     f"{v[0]:+.2f} {v[1]:+.2f} {v[2]:+.2f}")
    return "\n".join(lines)
