"""Curves of a student run (TensorBoard scalars) -> CSV + JSON + PNG.

    cpu_demo_curves.py RUN_DIR OUT_DIR

Per iteration: kl_body (student-teacher KL, body slice), error_vel_xy / error_wz (per-step
mean command-tracking error over the rollout), reward_per_step, episode_return/length, lr,
std_mean, approx_kl, env_steps_per_s.
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

KEYS = ("kl_body", "error_vel_xy", "error_wz", "reward_per_step", "episode_return", "episode_length", "lr",
        "std_mean", "approx_kl", "env_steps_per_s")


def main(run: str, out: str) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(Path(run) / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    rows: dict[int, dict] = {}
    for key in KEYS:
        if key in acc.Tags()["scalars"]:
            for ev in acc.Scalars(key):
                rows.setdefault(ev.step, {"iteration": ev.step})[key] = ev.value
    table = [rows[k] for k in sorted(rows)]
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "curves.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["iteration", *KEYS])
        w.writeheader()
        w.writerows(table)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    it = [r["iteration"] for r in table]
    for ax, key, label in zip(axes, ("kl_body", "error_vel_xy", "reward_per_step"),
                              ("KL(student || teacher), body", "|v_xy cmd - v_xy| [m/s]", "reward / step")):
        ax.plot(it, [r.get(key, float("nan")) for r in table])
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "curves.png", dpi=80)
    print(json.dumps({"iterations": len(table), "first": table[0] if table else None,
                      "last": table[-1] if table else None}))


if __name__ == "__main__":
    main(*sys.argv[1:3])
