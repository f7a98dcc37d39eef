"""`handoff demo` (`make demo`): the holosoma walker in the sim loop on a fixed schedule.

Stand up, walk forward at 0.5 m/s, turn in place at 0.5 rad/s, stop. Lockstep, so
the run is deterministic. Writes out/demo/{report.json, demo.lcmlog, velocity.png,
frames/*.png} and prints a short summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from handoff_tools import REPO_ROOT
from handoff_tools.sim.run import SimOptions, SimSession, check_binaries, prepare, run_in_private_netns, \
    assert_private_network, add_netns_argument

DEMO_DIR = REPO_ROOT / "out" / "demo"
WALK_START_S, TURN_START_S, STOP_S, END_S = 1.0, 6.0, 10.0, 12.0
# t = seconds after the policy takes over (stand-up comes first).
DEMO_SCHEDULE = [
    {"t": 0.0, "command": [0.0, 0.0, 0.0]},
    {"t": WALK_START_S, "command": [0.5, 0.0, 0.0]},
    {"t": TURN_START_S, "command": [0.0, 0.0, 0.5]},
    {"t": STOP_S, "command": [0.0, 0.0, 0.0]},
]


def add_demo_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default=str(DEMO_DIR), help="output folder")
    add_netns_argument(parser)


def run_demo(args: argparse.Namespace, argv: list[str]) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    schedule_path = out / "schedule.yaml"
    schedule_path.write_text(yaml.safe_dump(DEMO_SCHEDULE, sort_keys=False))
    options = SimOptions(policy="holosoma-g1-walk", duration_s=END_S, command_text=None,
                         schedule_path=str(schedule_path), lockstep=True,
                         report_path=str(out / "report.json"), log_path=str(out / "demo.lcmlog"),
                         render_dir=str(out / "frames"), netns=args.netns)
    prepared = prepare(options)
    check_binaries()
    if args.netns == "private":
        return run_in_private_netns(argv)
    if args.netns == "inside":
        assert_private_network()
    report = SimSession(prepared).run()
    from handoff_tools.sim.report import mean_realized_between, plot_velocity

    # The session wrote report.png beside report.json; the demo's plot is velocity.png.
    (out / "report.png").unlink(missing_ok=True)
    plot_velocity(report, out / "velocity.png")
    start = report["policy_start_t"] or 0.0
    # Skip the first second of each segment: the walker needs it to reach speed.
    walk = mean_realized_between(report, start + WALK_START_S + 1.0, start + TURN_START_S)
    turn = mean_realized_between(report, start + TURN_START_S + 1.0, start + STOP_S)
    p99 = report["tick_latency_us"]["p99"]
    print("\n[demo] summary")
    print(f"  distance travelled     {report['distance_xy']:.2f} m")
    print(f"  walking (cmd vx 0.50)  vx={walk[0]:+.2f} m/s  vy={walk[1]:+.2f} m/s")
    print(f"  turning (cmd wz 0.50)  wz={turn[2]:+.2f} rad/s")
    print(f"  fell                   {report['fell']}")
    print(f"  tick latency p99       {'n/a' if p99 is None else f'{p99:.1f} us'}  (overruns {report['overruns']})")
    print(f"  outputs                {out}/report.json, demo.lcmlog, velocity.png, frames/")
    return 1 if report["fell"] else 0
