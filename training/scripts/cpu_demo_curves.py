"""Curves of a student run (TensorBoard scalars) -> CSV + JSON + PNG.

    cpu_demo_curves.py RUN_DIR OUT_DIR [SWEEP_CSV]

Per iteration: kl_body / kl_arm (student-teacher KL per dim, body / arm slice), error_vel_xy / error_wz (per-step
mean command-tracking error over the rollout), reward_per_step, episode_return/length, lr,
std_mean, approx_kl, env_steps_per_s. SWEEP_CSV (checkpoint_sweep.py's checkpoint_eval.csv) adds a
fourth panel: the sim-to-sim velocity sweep's |dv| per axis at the evaluated checkpoints.
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

KEYS = ("kl_body", "kl_arm", "error_vel_xy", "error_wz", "reward_per_step", "episode_return", "episode_length", "lr",
        "std_mean", "approx_kl", "env_steps_per_s")


def main(run: str, out: str, sweep_csv: str | None = None) -> None:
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
    sweep = []
    if sweep_csv:
        with open(sweep_csv, newline="") as f:
            sweep = list(csv.DictReader(f))
    fig, axes = plt.subplots(1, 4 if sweep else 3, figsize=(16 if sweep else 12, 3.2))
    it = [r["iteration"] for r in table]
    panels = ((("kl_body", "body"), ("kl_arm", "arm")), (("error_vel_xy", None),), (("reward_per_step", None),))
    titles = ("KL(student || teacher) per dim", "|v_xy cmd - v_xy| in training [m/s]", "reward / step")
    for ax, keys, title in zip(axes, panels, titles):
        for key, label in keys:
            if any(key in r for r in table):
                ax.plot(it, [r.get(key, float("nan")) for r in table], label=label)
        if len(keys) > 1:
            ax.legend(fontsize=8)
            ax.set_yscale("log")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    if sweep:
        ax = axes[3]
        its = [int(r["iteration"]) for r in sweep]
        for axis in ("vx", "vy", "wz"):
            ax.plot(its, [float(r[f"mae_{axis}"]) for r in sweep], marker="o", label=f"|d{axis}|")
        ax.set_title("velocity sweep in sim (20 cmds/axis)", fontsize=10)
        ax.set_xlabel("iteration")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "curves.png", dpi=80)
    print(json.dumps({"iterations": len(table), "first": table[0] if table else None,
                      "last": table[-1] if table else None}))


if __name__ == "__main__":
    main(*sys.argv[1:4])
