"""Velocity-tracking sweep (paper section 4): per axis, N commands spanning [-1, 1].

Per command, an independent episode:
  stand-up (controller STAND_UP on the band, band released at POLICY)
  -> warm-up   `warmup_s`  (1.0 s) at the default (hold) command
  -> settle    `settle_s`  (2.0 s) at the command: the transient, not scored
  -> measure   `measure_s` (3.0 s) at the command.
Realized = mean of the yaw-frame base twist component over the measurement window.
`mae` per axis = mean over commands of |cmd - realized| (metrics.velocity_mae); the JSON
also gives `mae_time`, the mean over commands and measured ticks of |cmd - v(t)| (the
paper's E_t form), and each point's fell flag.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from handoff_tools.eval import metrics
from handoff_tools.eval.parallel import IK_ADAPTERS, EpisodeSpec, default_workers, run_jobs

AXES = ("vx", "vy", "wz")


@dataclass
class VelocityProtocol:
    points_per_axis: int = 20
    lo: float = -1.0
    hi: float = 1.0
    warmup_s: float = 1.0
    settle_s: float = 2.0
    measure_s: float = 3.0

    def commands(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.points_per_axis)


def velocity_trial(episode, axis: str, cmd: float, protocol: VelocityProtocol) -> dict:
    k = AXES.index(axis)
    episode.stand_up()
    episode.set_command([0.0, 0.0, 0.0])
    warm = episode.run(protocol.warmup_s)
    c = np.zeros(3)
    c[k] = cmd
    episode.set_command(c)
    settle = episode.run(protocol.settle_s)
    meas = episode.run(protocol.measure_s)
    v = meas.twist[:, k]
    return {"axis": axis, "cmd": float(cmd), "realized": float(np.mean(v)),
            "abs_err_time": float(np.mean(np.abs(cmd - v))),
            "realized_other": [float(x) for x in np.mean(meas.twist, axis=0)],
            "fell": bool(warm.fell or settle.fell or meas.fell)}


def run_velocity(policy: str, out_dir, adapter: str = "none", protocol: VelocityProtocol | None = None,
                 workers: int | None = None, quiet: bool = False, plot: bool = True) -> dict:
    protocol = protocol or VelocityProtocol()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec = EpisodeSpec(policy=policy, adapter=adapter)
    jobs = [(axis, float(c), protocol) for axis in AXES for c in protocol.commands()]
    results = list(run_jobs(spec, velocity_trial, jobs, workers or default_workers(), "velocity", quiet))
    order = {(a, round(c, 9)): i for i, (a, c, _) in enumerate(jobs)}
    results.sort(key=lambda r: order[(r["axis"], round(r["cmd"], 9))])
    mae, mae_time, falls = {}, {}, {}
    for axis in AXES:
        pts = [r for r in results if r["axis"] == axis]
        mae[axis] = metrics.velocity_mae([p["cmd"] for p in pts], [p["realized"] for p in pts])
        mae_time[axis] = float(np.mean([p["abs_err_time"] for p in pts]))
        falls[axis] = int(sum(p["fell"] for p in pts))
    report = {"policy": policy, "adapter": adapter, "ik_head": IK_ADAPTERS.get(adapter), "protocol": asdict(protocol),
              "realized_definition": "mean yaw-frame base twist over the measurement window",
              "mae": mae, "mae_time": mae_time, "falls": falls, "points": results}
    (out / "velocity.json").write_text(json.dumps(report, indent=1))
    if plot:
        plot_velocity(report, out / "velocity.png")
    return report


def plot_velocity(report: dict, path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    units = {"vx": "m/s", "vy": "m/s", "wz": "rad/s"}
    for ax, axis in zip(axes, AXES):
        pts = [p for p in report["points"] if p["axis"] == axis]
        cmd = np.array([p["cmd"] for p in pts])
        real = np.array([p["realized"] for p in pts])
        fell = np.array([p["fell"] for p in pts], bool)
        lim = [min(-1.0, cmd.min(initial=-1)), max(1.0, cmd.max(initial=1))]
        ax.plot(lim, lim, "k--", lw=1, label="unit slope")
        ax.plot(cmd, real, "o-", ms=4, label="realized")
        if fell.any():
            ax.plot(cmd[fell], real[fell], "rx", ms=8, label="fell")
        ax.set_title(f"{axis}: |Δ| = {report['mae'][axis]:.3f} {units[axis]}")
        ax.set_xlabel(f"commanded {axis} [{units[axis]}]")
        ax.set_ylabel(f"realized {axis} [{units[axis]}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    name = report["policy"] + (" + IK" if str(report.get("adapter", "")).startswith("ik") else "")
    fig.suptitle(f"velocity tracking: {name}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
