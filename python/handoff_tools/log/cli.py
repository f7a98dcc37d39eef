"""`handoff log summary FILE` and `handoff log plot FILE --out PNG` (hooked in handoff_tools/cli.py)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_log_commands(log_sub, default_runtime_config: str) -> None:
    summary = log_sub.add_parser("summary", help="latency, overruns, tick gaps (drops), safety events of a log")
    summary.add_argument("log", metavar="FILE.lcmlog", help="an LCM log written by `handoff sim --log`")
    summary.add_argument("--json", action="store_true", help="print JSON instead of text")
    summary.add_argument("--runtime-config", default=default_runtime_config, help="topic names and tracker rate")
    summary.set_defaults(log_func=cmd_summary)
    plot = log_sub.add_parser("plot", help="commanded vs realized velocity and controller timing plots")
    plot.add_argument("log", metavar="FILE.lcmlog", help="an LCM log written by `handoff sim --log`")
    plot.add_argument("--out", default=None, help="PNG path (default: next to the log); also writes *_timing.png")
    plot.add_argument("--runtime-config", default=default_runtime_config,
                      help="topic names and tracker rate (the tick budget)")
    plot.set_defaults(log_func=cmd_plot)


def _inputs(args):
    from handoff_tools.log.summary import DEFAULT_TRACKER_RATE_HZ
    from handoff_tools.sim.report import Topics

    if not Path(args.log).is_file():
        raise FileNotFoundError(f"log not found: {args.log}")
    if not Path(args.runtime_config).exists():
        return Topics(), DEFAULT_TRACKER_RATE_HZ
    from handoff_tools import _runtime as rt

    runtime_file = rt.RuntimeFile.load(str(args.runtime_config))
    return Topics.from_runtime_file(runtime_file), runtime_file.controller.tracker_rate_hz


def cmd_summary(args: argparse.Namespace) -> int:
    from handoff_tools.log.summary import format_summary, summarize_log

    try:
        topics, rate = _inputs(args)
        summary = summarize_log(args.log, topics, rate)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=1) if args.json else format_summary(summary))   # a closed pipe: cli.main
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from handoff_tools.log.summary import plot_log

    try:
        topics, rate = _inputs(args)
        out = Path(args.out) if args.out else Path(args.log).with_suffix(".png")
        written = plot_log(args.log, out, topics, rate)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not written:
        print(f"error: {args.log}: nothing to plot (no robot_state_t or telemetry)", file=sys.stderr)
        return 1
    for path in written:
        print(f"wrote {path}")
    return 0
