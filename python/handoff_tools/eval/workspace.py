"""Robust bilateral workspace (paper section 4, appendix D).

Targets: `discovery` (2000) + `accuracy` (400) bilateral wrist-target pairs, uniform in
[-box, box]^3 (box = 0.6 m) in the pelvis frame, seed 42; the two sets come from two
independent child streams of SeedSequence(seed), six uniforms per pair (left xyz, right
xyz) whatever the pairing, so each set is the same for every controller and a smaller N is
a prefix of a larger one.

Per trial, an independent episode: stand-up (band released at POLICY) -> `warmup_s` (1 s)
at the default command -> targets applied -> `settle_s` (2 s) -> `measure_s` (4 s).
Feasible iff both wrists are within `tolerance_m` (0.15) of their targets at every
measured tick, no fall (pelvis < 0.45 m or a DAMP transition), and the pelvis horizontal
drift stays below `drift_limit_m` (0.25). Robust WS = hull volume x feasible fraction,
both over the forward half-space x >= 0 (pelvis frame).

Open choices (all in `WorkspaceProtocol`, all written to workspace.json):
  pairing       "mirrored" (default): right = left with y negated (a bimanual, symmetric
                pose; both wrists' targets are still uniform in the box); "independent":
                right drawn from its own three uniforms.
  hull_points   "targets_feasible" (default): hull over the targets of feasible trials;
                "reached_feasible": over the mean measured wrist positions of feasible trials.
                Each wrist contributes one point per trial.
  combine       "pooled" (default): discovery and accuracy trials form one set for both the
                fraction and the hull; "split": hull from discovery, fraction from accuracy.
  forward       per wrist point: a (trial, wrist) target with x >= 0 counts toward the
                fraction with its trial's flag; the hull keeps chosen points with x >= 0.
  drift         max horizontal distance of the pelvis from where it was when the targets
                were applied, over settle + measurement.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from handoff_tools.eval import metrics
from handoff_tools.eval.parallel import IK_ADAPTERS, EpisodeSpec, default_workers, run_jobs

CSV_FIELDS = (["id", "set", "index"] + [f"target_{w}_{a}" for w in ("l", "r") for a in "xyz"] +
              [f"reached_{w}_{a}" for w in ("l", "r") for a in "xyz"] +
              ["max_err_l", "max_err_r", "mean_err_l", "mean_err_r", "fell", "drift", "feasible", "stopped_s"])


class WorkspaceError(RuntimeError):
    pass


@dataclass
class WorkspaceProtocol:
    discovery: int = 2000
    accuracy: int = 400
    seed: int = 42
    box_m: float = 0.6
    warmup_s: float = 1.0
    settle_s: float = 2.0
    measure_s: float = 4.0
    tolerance_m: float = metrics.WRIST_TOLERANCE_M
    drift_limit_m: float = metrics.DRIFT_LIMIT_M
    pairing: str = "mirrored"
    target_ramp_s: float = 0.0     # 0 = the paper's instant switch; > 0: linear ramp from the hold (inside settle)
    early_stop: bool = True        # end a trial once it cannot be feasible (same verdict, ~2x faster)
    early_stop_chunk_s: float = 0.5
    hull_points: str = "targets_feasible"
    combine: str = "pooled"

    def validate(self) -> None:
        if self.pairing not in ("mirrored", "independent"):
            raise WorkspaceError(f"pairing: mirrored or independent, got {self.pairing}")
        if self.hull_points not in ("targets_feasible", "reached_feasible"):
            raise WorkspaceError(f"hull_points: targets_feasible or reached_feasible, got {self.hull_points}")
        if self.combine not in ("pooled", "split"):
            raise WorkspaceError(f"combine: pooled or split, got {self.combine}")
        if not 0.0 <= self.target_ramp_s <= self.settle_s:
            raise WorkspaceError(f"target_ramp_s must lie in [0, settle_s], got {self.target_ramp_s}")

    def trial_fingerprint(self) -> dict:
        """What a trial's result depends on (resume refuses a directory made otherwise)."""
        d = asdict(self)
        for k in ("discovery", "accuracy", "hull_points", "combine"):
            d.pop(k)     # counts may grow on resume; scoring choices do not change trials
        return d


def sample_targets(protocol: WorkspaceProtocol) -> list[tuple[str, str, int, np.ndarray, np.ndarray]]:
    """[(id, set, index, left(3), right(3))] for discovery then accuracy."""
    disc_ss, acc_ss = np.random.SeedSequence(protocol.seed).spawn(2)
    out = []
    for name, ss, n, prefix in (("discovery", disc_ss, protocol.discovery, "d"),
                                ("accuracy", acc_ss, protocol.accuracy, "a")):
        u = np.random.default_rng(ss).uniform(-protocol.box_m, protocol.box_m, size=(n, 6))
        for i in range(n):
            left = u[i, 0:3]
            right = u[i, 3:6] if protocol.pairing == "independent" else left * np.array([1.0, -1.0, 1.0])
            out.append((f"{prefix}{i:05d}", name, i, left.copy(), right.copy()))
    return out


def workspace_trial(episode, trial_id: str, set_name: str, index: int, left, right,
                    protocol: WorkspaceProtocol) -> dict:
    from handoff_tools.eval.episode import concat_traces

    left, right = np.asarray(left, float), np.asarray(right, float)
    episode.stand_up()
    hold = episode.hold
    episode.set_command(np.concatenate([[0.0, 0.0, 0.0], hold[3:]]))
    warm = episode.run(protocol.warmup_s)
    reference = warm.base_pos[-1, :2]
    final = np.concatenate([[0.0, 0.0, 0.0, hold[3]], left, right])
    command_at = None
    if protocol.target_ramp_s > 0.0:
        # Optional (not the paper's): the wrist targets move linearly from the hold to the
        # sampled targets over the first `target_ramp_s` of the settle window.
        start, t_switch, ramp = np.asarray(hold, float), episode.policy_time, protocol.target_ramp_s

        def command_at(t):
            a = min(1.0, max(0.0, (t - t_switch) / ramp))
            return start + a * (final - start)
        episode.set_command(command_at(t_switch))
    else:
        episode.set_command(final)

    # Settle then measure, in chunks: with `early_stop` a trial ends at the first chunk
    # after which it can no longer be feasible (fell, drift over the limit, or a wrist out
    # of tolerance in the measurement window). Every criterion is a max over time, so the
    # feasibility verdict is the same as a full-length run; only the diagnostic columns of
    # an infeasible trial (max/mean errors, drift, reached) cover the time up to the stop.
    chunk = protocol.early_stop_chunk_s if protocol.early_stop else max(protocol.settle_s, protocol.measure_s)
    fell = warm.fell
    settle_parts, meas_parts = [], []
    drift, stopped = 0.0, None
    phases = (("settle", protocol.settle_s, settle_parts), ("measure", protocol.measure_s, meas_parts))
    for phase, duration, parts in phases:
        left_s = duration
        while left_s > 1e-9 and stopped is None:
            d = min(chunk, left_s)
            tr = episode.run(d, command_at=command_at if phase == "settle" else None)
            left_s -= d
            parts.append(tr)
            fell = fell or tr.fell
            drift = max(drift, metrics.horizontal_drift(tr.base_pos[:, :2], reference))
            out_of_tol = phase == "measure" and bool(
                np.any(np.linalg.norm(tr.wrist_left - left, axis=1) > protocol.tolerance_m) or
                np.any(np.linalg.norm(tr.wrist_right - right, axis=1) > protocol.tolerance_m))
            if protocol.early_stop and (fell or drift >= protocol.drift_limit_m or out_of_tol) and \
                    (left_s > 1e-9 or phase == "settle"):
                stopped = float(episode.policy_time - warm.t[-1])
        if phase == "settle" and command_at is not None:
            episode.set_command(final)
        if stopped is not None:
            break
    if meas_parts:
        meas = concat_traces(meas_parts)
        err_l = np.linalg.norm(meas.wrist_left - left, axis=1)
        err_r = np.linalg.norm(meas.wrist_right - right, axis=1)
        rl, rr = meas.wrist_left.mean(axis=0), meas.wrist_right.mean(axis=0)
    else:
        # Stopped during settle: no measured samples (the trial is infeasible).
        err_l = err_r = np.array([np.nan])
        rl = rr = np.full(3, np.nan)
    feasible = stopped is None and metrics.trial_feasible(err_l, err_r, fell, drift, protocol.tolerance_m,
                                                          protocol.drift_limit_m)
    row = {"id": trial_id, "set": set_name, "index": index}
    for w, p in (("l", left), ("r", right)):
        for a, v in zip("xyz", p):
            row[f"target_{w}_{a}"] = float(v)
    for w, p in (("l", rl), ("r", rr)):
        for a, v in zip("xyz", p):
            row[f"reached_{w}_{a}"] = float(v)
    row.update(max_err_l=float(np.max(err_l)), max_err_r=float(np.max(err_r)), mean_err_l=float(np.mean(err_l)),
               mean_err_r=float(np.mean(err_r)), fell=int(fell), drift=float(drift), feasible=int(feasible),
               stopped_s=float("nan") if stopped is None else stopped)
    return row


def read_trials(csv_path: Path) -> list[dict]:
    if not csv_path.is_file():
        return []
    rows = []
    with open(csv_path, newline="") as f:
        for r in csv.DictReader(f):
            if r.get("feasible") in (None, ""):
                continue            # a line cut short by an interrupted run
            for k in CSV_FIELDS:
                if k == "stopped_s" and k not in r:
                    r[k] = float("nan")      # written before the column existed
                elif k not in ("id", "set"):
                    r[k] = int(r[k]) if k in ("index", "fell", "feasible") else float(r[k])
            rows.append(r)
    return rows


def score(rows: list[dict], protocol: WorkspaceProtocol) -> dict:
    def pts(subset, kind):
        return np.array([[r[f"{kind}_{w}_{a}"] for a in "xyz"] for r in subset for w in ("l", "r")]).reshape(-1, 3)

    def flags(subset):
        return np.array([bool(r["feasible"]) for r in subset for _ in (0, 1)], bool)

    if protocol.combine == "split":
        hull_rows = [r for r in rows if r["set"] == "discovery"]
        frac_rows = [r for r in rows if r["set"] == "accuracy"]
    else:
        hull_rows = frac_rows = rows
    frac_targets = pts(frac_rows, "target")
    frac_flags = flags(frac_rows)
    forward = frac_targets[:, 0] >= 0.0 if len(frac_targets) else np.zeros(0, bool)
    n_forward = int(forward.sum())
    frac = float((frac_flags & forward).sum()) / n_forward if n_forward else 0.0
    kind = "target" if protocol.hull_points == "targets_feasible" else "reached"
    hp = pts(hull_rows, kind)
    hp = hp[flags(hull_rows)] if len(hp) else hp
    hp = metrics.forward_half(hp)
    vol = metrics.hull_volume(hp)
    n_trials = len(rows)
    return {"feasible_frac": frac, "hull_vol_m3": vol, "robust_ws_m3": vol * frac,
            "forward_points": n_forward, "hull_point_count": int(len(hp)), "trials": n_trials,
            "feasible_trials": int(sum(r["feasible"] for r in rows)),
            "falls": int(sum(r["fell"] for r in rows)),
            "feasible_frac_all_targets": (float(sum(r["feasible"] for r in rows)) / n_trials) if n_trials else 0.0,
            "_hull_points": hp}


def run_workspace(policy: str, out_dir, adapter: str = "none", protocol: WorkspaceProtocol | None = None,
                  workers: int | None = None, quiet: bool = False, plot: bool = True, fresh: bool = False,
                  ik_lowpass_tau_s: float = 0.0, score_only: bool = False) -> dict:
    """Run the trials not yet in `out_dir` (resumable), then score. `score_only`: run
    nothing, score what the CSV holds (a partial run is labelled `complete: false`)."""
    protocol = protocol or WorkspaceProtocol()
    protocol.validate()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, cfg_path = out / "workspace_trials.csv", out / "workspace_run.json"
    run_id = {"policy": policy, "adapter": adapter, "trial_protocol": protocol.trial_fingerprint()}
    if ik_lowpass_tau_s:
        run_id["ik_lowpass_tau_s"] = ik_lowpass_tau_s
    if fresh:
        csv_path.unlink(missing_ok=True)
    if csv_path.is_file() and cfg_path.is_file():
        previous = json.loads(cfg_path.read_text())
        if previous != run_id:
            raise WorkspaceError(f"{out} holds trials of another run ({previous}); use another --out or --fresh")
    cfg_path.write_text(json.dumps(run_id, indent=1))

    targets = sample_targets(protocol)
    done = {r["id"] for r in read_trials(csv_path)}
    todo = [(tid, s, i, l.tolist(), r.tolist(), protocol) for tid, s, i, l, r in targets if tid not in done]
    if score_only:
        todo = []
    if not quiet and done:
        print(f"[workspace] resuming: {len(done)} trials done, {len(todo)} to run")
    new_file = not csv_path.is_file() or csv_path.stat().st_size == 0
    with open(csv_path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        if new_file:
            writer.writeheader()
        for row in run_jobs(EpisodeSpec(policy=policy, adapter=adapter, ik_lowpass_tau_s=ik_lowpass_tau_s), workspace_trial, todo,
                            workers or default_workers(), "workspace", quiet):
            writer.writerow(row)
            f.flush()

    wanted = {t[0] for t in targets}
    rows = sorted([r for r in read_trials(csv_path) if r["id"] in wanted], key=lambda r: r["id"])
    s = score(rows, protocol)
    hull_points = s.pop("_hull_points")
    report = {"policy": policy, "adapter": adapter, "ik_head": IK_ADAPTERS.get(adapter), **s, "complete": len(rows) == len(targets),
              "trials_expected": len(targets), "protocol": asdict(protocol),
              "ik_lowpass_tau_s": ik_lowpass_tau_s,
              "choices": {
                  "pairing": protocol.pairing,
                  "target_switch": ("instant (paper)" if protocol.target_ramp_s == 0 else
                                    f"linear ramp from the hold over {protocol.target_ramp_s} s of settle"),
                  "early_stop": ("a trial ends once it cannot be feasible (verdict unchanged; an infeasible "
                                 "trial's error/drift columns cover the time until the stop, stopped_s)"
                                 if protocol.early_stop else "off: every trial runs to the end"),
                  "hull_points": protocol.hull_points, "combine": protocol.combine,
                  "forward": "per wrist point (x >= 0 of the target), flagged with its trial's feasibility",
                  "drift": "max pelvis horizontal distance from its position when the targets were applied, "
                           "over settle + measurement",
                  "wrist_point": "left/right_wrist_yaw_link body origins in the pelvis frame",
                  "fall": "pelvis below 0.45 m or a controller DAMP transition",
                  "targets": "SeedSequence(seed).spawn(2): discovery, accuracy; 6 uniforms per pair"},
              "csv": csv_path.name}
    (out / "workspace.json").write_text(json.dumps(report, indent=1))
    if plot:
        plot_workspace(rows, hull_points, report, out / "workspace_hull.png")
    return report


def plot_workspace(rows: list[dict], hull_points: np.ndarray, report: dict, path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial import ConvexHull, QhullError

    tgt = np.array([[r[f"target_{w}_{a}"] for a in "xyz"] for r in rows for w in ("l", "r")]).reshape(-1, 3)
    ok = np.array([bool(r["feasible"]) for r in rows for _ in (0, 1)], bool)
    fwd = tgt[:, 0] >= 0 if len(tgt) else np.zeros(0, bool)
    views = (("XY (top)", 0, 1), ("YZ (front)", 1, 2), ("XZ (side)", 0, 2))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    for ax, (title, i, j) in zip(axes, views):
        if len(tgt):
            ax.scatter(tgt[fwd & ~ok, i], tgt[fwd & ~ok, j], s=6, c="0.75", label="infeasible")
            ax.scatter(tgt[fwd & ok, i], tgt[fwd & ok, j], s=8, c="tab:green", label="feasible")
        if len(hull_points) >= 3:
            try:
                h = ConvexHull(hull_points[:, [i, j]])
                v = np.append(h.vertices, h.vertices[0])
                ax.plot(hull_points[v, i], hull_points[v, j], "b-", lw=1.5, label="hull")
            except QhullError:
                pass
        ax.set_title(title)
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    name = report["policy"] + (" + IK" if str(report.get("adapter", "")).startswith("ik") else "")
    fig.suptitle(f"{name}: forward half x >= 0, feasible {100 * report['feasible_frac']:.1f}%, hull "
                 f"{report['hull_vol_m3']:.3f} m³, robust WS {report['robust_ws_m3']:.2g} m³")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
