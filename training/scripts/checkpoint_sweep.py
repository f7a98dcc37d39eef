"""Sim-to-sim velocity tracking of a student run over its iterations: export checkpoints and run
the paper's velocity sweep (20 commands per axis in [-1, 1], no adapter) on each.

    checkpoint_sweep.py RUN_DIR OUT_DIR [--every N] [--workers 2]

Writes OUT_DIR/checkpoint_eval.csv (iteration, |dvx|, |dvy|, |dwz|, falls) and the exported
ONNX plus velocity.json of each checkpoint under OUT_DIR/model_N/. Resumable: a checkpoint
whose velocity.json exists is read, not rerun.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("out")
    ap.add_argument("--every", type=int, default=100, help="evaluate model_N with N a multiple of this")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    from handoff_tools.eval.velocity import VelocityProtocol, run_velocity
    from handoff_training.checkpoints import iteration, run_checkpoints
    from handoff_training.export import export_checkpoint

    ckpts = [p for p in run_checkpoints(args.run) if iteration(p) % args.every == 0]
    if not ckpts:
        print(f"error: no model_N.pt with N a multiple of {args.every} in {args.run}", file=sys.stderr)
        return 2
    out = Path(args.out)
    rows = []
    for ckpt in ckpts:
        it = iteration(ckpt)
        folder = out / f"model_{it}"
        result_path = folder / "velocity.json"
        if not result_path.exists():
            folder.mkdir(parents=True, exist_ok=True)
            onnx = folder / "student.onnx"
            export_checkpoint(ckpt, onnx)
            run_velocity(str(onnx), folder, "none", VelocityProtocol(), workers=args.workers, quiet=True, plot=False)
        result = json.loads(result_path.read_text())
        # |cmd - mean v|, the form results/training/cpu_demo3/checkpoint_eval.csv holds.
        rows.append({"iteration": it, **{f"mae_{a}": result["mae_of_mean"][a] for a in ("vx", "vy", "wz")},
                     "falls": sum(result["falls"].values())})
        print(json.dumps(rows[-1]), flush=True)
    with open(out / "checkpoint_eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
