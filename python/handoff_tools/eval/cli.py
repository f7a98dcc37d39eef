"""`handoff eval ...`: velocity sweep, robust workspace, report.

  handoff eval velocity  --policy NAME_OR_PATH [--adapter ik|ik-mink] --out DIR [--points-per-axis N]
  handoff eval workspace --policy NAME_OR_PATH [--adapter ik|ik-mink] --out DIR [--discovery N] [--accuracy M] [--seed 42]
  handoff eval report DIR... [--out DIR]
  handoff eval throughput [--policy NAME] [--seconds S] [--adapter A] [--workers N]
"""

from __future__ import annotations

import argparse
import json
import sys

from handoff_tools.eval.parallel import ADAPTERS


def add_eval_parser(sub) -> None:
    ev = sub.add_parser("eval", help="evaluation protocol (velocity sweep, robust workspace, report)")
    evs = ev.add_subparsers(dest="eval_command", required=True)

    def common(p):
        p.add_argument("--policy", default="holosoma-g1-walk", help="registered name or contract path")
        p.add_argument("--adapter", choices=ADAPTERS, default="none",
                       help="ik: differential-IK arms (compiled head); ik-mink: the same IK through mink (slower)")
        p.add_argument("--out", required=True, help="output directory")
        p.add_argument("--workers", type=int, default=None, help="worker processes (default min(2, CPUs))")

    v = evs.add_parser("velocity", help="per-axis velocity sweep")
    common(v)
    v.add_argument("--points-per-axis", type=int, default=20)
    v.add_argument("--warmup", type=float, default=1.0)
    v.add_argument("--settle", type=float, default=2.0)
    v.add_argument("--measure", type=float, default=3.0)

    w = evs.add_parser("workspace", help="robust bilateral workspace")
    common(w)
    w.add_argument("--discovery", type=int, default=2000)
    w.add_argument("--accuracy", type=int, default=400)
    w.add_argument("--seed", type=int, default=42)
    w.add_argument("--pairing", choices=["mirrored", "independent"], default="mirrored")
    w.add_argument("--hull-points", choices=["targets_feasible", "reached_feasible"], default="targets_feasible")
    w.add_argument("--combine", choices=["pooled", "split"], default="pooled")
    w.add_argument("--target-ramp", type=float, default=0.0, metavar="S",
                   help="ramp the wrist targets from the hold over the first S s of settle (0 = the paper's "
                        "instant switch, the default)")
    w.add_argument("--ik-lowpass", type=float, default=0.0, metavar="TAU",
                   help="IK output low-pass time constant in s (0 = off, the default; ~0.2 FALCON-style)")
    w.add_argument("--no-early-stop", dest="early_stop", action="store_false",
                   help="run every trial to the end (same feasibility; full-length diagnostic columns)")
    w.add_argument("--fresh", action="store_true", help="discard trials already in --out")
    w.add_argument("--score-only", action="store_true",
                   help="run nothing: score the trials already in --out (a partial run is marked so)")

    r = evs.add_parser("report", help="Markdown + HTML table of result directories")
    r.add_argument("dirs", nargs="+", metavar="DIR")
    r.add_argument("--out", default=None, help="where report.md/html go (default the first DIR)")

    t = evs.add_parser("throughput", help="episode vs raw MuJoCo stepping rate")
    t.add_argument("--policy", default="holosoma-g1-walk")
    t.add_argument("--seconds", type=float, default=10.0)
    t.add_argument("--adapter", choices=ADAPTERS, default="none")
    t.add_argument("--workers", type=int, default=2, help="concurrent processes (the protocol uses 2)")


def cmd_eval(args: argparse.Namespace) -> int:
    if args.eval_command == "velocity":
        from handoff_tools.eval.velocity import VelocityProtocol, run_velocity
        rep = run_velocity(args.policy, args.out, args.adapter,
                           VelocityProtocol(points_per_axis=args.points_per_axis, warmup_s=args.warmup,
                                            settle_s=args.settle, measure_s=args.measure), args.workers)
        print(json.dumps({"mae": rep["mae"], "falls": rep["falls"]}))
        return 0
    if args.eval_command == "workspace":
        from handoff_tools.eval.workspace import WorkspaceError, WorkspaceProtocol, run_workspace
        try:
            rep = run_workspace(args.policy, args.out, args.adapter,
                                WorkspaceProtocol(discovery=args.discovery, accuracy=args.accuracy, seed=args.seed,
                                                  pairing=args.pairing, hull_points=args.hull_points,
                                                  combine=args.combine, target_ramp_s=args.target_ramp,
                                                  early_stop=args.early_stop), args.workers, fresh=args.fresh,
                                ik_lowpass_tau_s=args.ik_lowpass, score_only=args.score_only)
        except WorkspaceError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(json.dumps({k: rep[k] for k in ("feasible_frac", "hull_vol_m3", "robust_ws_m3", "trials",
                                              "trials_expected", "complete")}))
        return 0
    if args.eval_command == "report":
        from handoff_tools.eval.report import write_report
        try:
            md, html = write_report(args.dirs, args.out)
        except FileNotFoundError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(md.read_text())
        print(f"wrote {md} and {html}")
        return 0
    if args.eval_command == "throughput":
        from handoff_tools.eval.episode import measure_throughput_parallel
        print(json.dumps(measure_throughput_parallel(args.policy, args.seconds, args.adapter, args.workers),
                         indent=1))
        return 0
    return 2
