"""Robust bilateral workspace (paper section 4, appendix D).

Discovery targets: `discovery` (2000) bilateral wrist-target pairs, uniform in
[-box, box]^3 (box = 0.6 m) in the pelvis frame, seed 42. Accuracy targets (400), by
`accuracy_targets`:
  "discovered-hull" (default, the paper's most likely reading): drawn uniformly inside the
                hull of the forward (x >= 0) wrist points the discovery trials reached
                feasibly; Feas. is the feasible fraction of the accuracy trials and
                Robust WS = discovery hull x Feas. A controller is scored on the region it
                showed it can reach: how much it reaches (hull) and how reliably it holds
                any target inside that region (Feas.).
  "uniform-box": uniform in the box like discovery; `combine` "pooled" (its default)
                scores discovery + accuracy as one set, "split" takes the hull from
                discovery and the fraction from accuracy.
Why the default: uniform targets in [-0.6, 0.6]^3 cap even an ideal kinematic controller
(arm + waist FK, no dynamics) far below the paper's 87-98 % feasibility, while the paper's
Feas. and Robust WS imply hulls about the size of the reachable arm + waist workspace; the
kinematic bound (eval/kinematic.py) is reported beside every controller so the ceiling of
either reading is on the page (docs/evaluation.md).

Both sets come from two independent child streams of SeedSequence(seed). Discovery draws
six uniforms per pair (left xyz, right xyz) whatever the pairing; hull accuracy targets are
drawn by rejection from the hull's bounding box in fixed-size chunks. Either way a smaller
N is a prefix of a larger one, and the discovery set is the same for every controller.

Per trial, an independent episode: stand-up (band released at POLICY) -> `warmup_s` (1 s)
at the default command -> targets applied -> `settle_s` (2 s) -> `measure_s` (4 s).
Feasible iff both wrists are within `tolerance_m` (0.15) of their targets at every
measured tick, no fall (pelvis < 0.45 m or a DAMP transition), and the pelvis horizontal
drift stays below `drift_limit_m` (0.25). Hull and fraction are over the forward
half-space x >= 0 (pelvis frame).

Open choices (all in `WorkspaceProtocol`, all written to workspace.json):
  pairing       "mirrored" (default): right = left with y negated (a bimanual, symmetric
                pose); "independent": right drawn on its own. Hull accuracy targets keep
                the pairing (mirrored: both points inside the hull).
  hull_points   "targets_feasible" (default): hull over the targets of feasible trials;
                "reached_feasible": over the mean measured wrist positions of feasible trials.
                Each wrist contributes one point per trial.
  forward       per wrist point: a (trial, wrist) target with x >= 0 counts toward the
                fraction with its trial's flag; the hull keeps chosen points with x >= 0.
  drift         max horizontal distance of the pelvis from where it was when the targets
                were applied, over settle + measurement.
An empty or flat set of feasible discovery points has no hull: no accuracy targets can be
drawn, every score is 0 and `hull_reason` says why.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from handoff_tools.eval import metrics
from handoff_tools.eval.errors import EvalError
from handoff_tools.eval.parallel import EpisodeSpec, default_workers, run_jobs
from handoff_tools.eval.provenance import result_header

CSV_FIELDS = (["id", "set", "index"] + [f"target_{w}_{a}" for w in ("l", "r") for a in "xyz"] +
              [f"reached_{w}_{a}" for w in ("l", "r") for a in "xyz"] +
              ["max_err_l", "max_err_r", "mean_err_l", "mean_err_r", "fell", "drift", "feasible", "stopped_s"])
ACCURACY_TARGETS = ("discovered-hull", "uniform-box")
MIRROR = np.array([1.0, -1.0, 1.0])


class WorkspaceError(EvalError):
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
    accuracy_targets: str = "discovered-hull"
    combine: str | None = None     # None: "split" for discovered-hull (the only one), "pooled" for uniform-box

    def combine_mode(self) -> str:
        if self.combine is not None:
            return self.combine
        return "split" if self.accuracy_targets == "discovered-hull" else "pooled"

    def validate(self) -> None:
        if self.pairing not in ("mirrored", "independent"):
            raise WorkspaceError(f"pairing: mirrored or independent, got {self.pairing}")
        if self.hull_points not in ("targets_feasible", "reached_feasible"):
            raise WorkspaceError(f"hull_points: targets_feasible or reached_feasible, got {self.hull_points}")
        if self.accuracy_targets not in ACCURACY_TARGETS:
            raise WorkspaceError(f"accuracy_targets: one of {', '.join(ACCURACY_TARGETS)}, got {self.accuracy_targets}")
        if self.combine_mode() not in ("pooled", "split"):
            raise WorkspaceError(f"combine: pooled or split, got {self.combine}")
        if self.accuracy_targets == "discovered-hull" and self.combine_mode() != "split":
            raise WorkspaceError("combine pooled needs --accuracy-targets uniform-box: accuracy targets drawn "
                                 "inside the discovered hull cannot widen it")
        if not 0.0 <= self.target_ramp_s <= self.settle_s:
            raise WorkspaceError(f"target_ramp_s must lie in [0, settle_s], got {self.target_ramp_s}")

    def trial_fingerprint(self) -> dict:
        """What a trial's result depends on besides its targets (resume refuses a directory
        made otherwise; the targets themselves are checked row by row)."""
        d = asdict(self)
        for k in ("discovery", "accuracy", "hull_points", "combine", "accuracy_targets"):
            d.pop(k)
        return d


def _streams(protocol: WorkspaceProtocol):
    disc_ss, acc_ss = np.random.SeedSequence(protocol.seed).spawn(2)
    return disc_ss, acc_ss


def _box_targets(ss, n: int, prefix: str, name: str, protocol: WorkspaceProtocol) -> list:
    u = np.random.default_rng(ss).uniform(-protocol.box_m, protocol.box_m, size=(n, 6))
    out = []
    for i in range(n):
        left = u[i, 0:3]
        right = u[i, 3:6] if protocol.pairing == "independent" else left * MIRROR
        out.append((f"{prefix}{i:05d}", name, i, left.copy(), right.copy()))
    return out


def discovery_targets(protocol: WorkspaceProtocol) -> list[tuple[str, str, int, np.ndarray, np.ndarray]]:
    """[(id, set, index, left(3), right(3))], uniform in the box: the same for every controller."""
    return _box_targets(_streams(protocol)[0], protocol.discovery, "d", "discovery", protocol)


def hull_accuracy_targets(protocol: WorkspaceProtocol, hull: metrics.Hull) -> list:
    """`accuracy` pairs uniform inside `hull` (none without a hull). Mirrored pairing keeps
    only left points whose mirror is inside too; independent pairs take consecutive points."""
    if hull.hull is None or protocol.accuracy == 0:
        return []
    rng = np.random.default_rng(_streams(protocol)[1])
    try:
        if protocol.pairing == "mirrored":
            left = metrics.sample_in_hull(hull, protocol.accuracy, rng, accept=lambda p: hull.contains(p * MIRROR))
            right = left * MIRROR
        else:
            both = metrics.sample_in_hull(hull, 2 * protocol.accuracy, rng)
            left, right = both[0::2], both[1::2]
    except ValueError as exc:      # e.g. a hull that hardly meets its mirror image
        raise WorkspaceError(f"accuracy targets: {exc}") from None
    return [(f"a{i:05d}", "accuracy", i, left[i].copy(), right[i].copy()) for i in range(protocol.accuracy)]


def sample_targets(protocol: WorkspaceProtocol, hull: metrics.Hull | None = None) -> list:
    """Discovery then accuracy targets. Accuracy: uniform in the box ("uniform-box"), or
    inside `hull` ("discovered-hull"; none until the discovery hull is given)."""
    targets = discovery_targets(protocol)
    if protocol.accuracy_targets == "uniform-box":
        return targets + _box_targets(_streams(protocol)[1], protocol.accuracy, "a", "accuracy", protocol)
    return targets + (hull_accuracy_targets(protocol, hull) if hull is not None else [])


def trial_row(trial_id, set_name, index, left, right, reached_left, reached_right, max_err, mean_err,
              fell: bool, drift: float, feasible: bool, stopped_s: float) -> dict:
    """One line of workspace_trials.csv (CSV_FIELDS)."""
    row = {"id": trial_id, "set": set_name, "index": index}
    for prefix, points in (("target", (left, right)), ("reached", (reached_left, reached_right))):
        for w, p in zip("lr", points):
            for a, v in zip("xyz", p):
                row[f"{prefix}_{w}_{a}"] = float(v)
    row.update(max_err_l=float(max_err[0]), max_err_r=float(max_err[1]), mean_err_l=float(mean_err[0]),
               mean_err_r=float(mean_err[1]), fell=int(fell), drift=float(drift), feasible=int(feasible),
               stopped_s=float(stopped_s))
    return row


def workspace_trial(episode, trial_id: str, set_name: str, index: int, left, right,
                    protocol: WorkspaceProtocol) -> dict:
    from handoff_tools.eval.episode import concat_traces

    left, right = np.asarray(left, float), np.asarray(right, float)
    episode.stand_up()
    hold = episode.hold
    episode.set_command(episode.pre_policy_command)     # the warm-up keeps the stand-up command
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
    return trial_row(trial_id, set_name, index, left, right, rl, rr, (np.max(err_l), np.max(err_r)),
                     (np.mean(err_l), np.mean(err_r)), fell, drift, feasible,
                     float("nan") if stopped is None else stopped)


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


def _points(rows: list[dict], kind: str) -> np.ndarray:
    return np.array([[r[f"{kind}_{w}_{a}"] for a in "xyz"] for r in rows for w in ("l", "r")]).reshape(-1, 3)


def _flags(rows: list[dict]) -> np.ndarray:
    return np.array([bool(r["feasible"]) for r in rows for _ in (0, 1)], bool)


def hull_of(rows: list[dict], protocol: WorkspaceProtocol) -> metrics.Hull:
    """The hull of the feasible trials' forward wrist points (`hull_points` kind)."""
    kind = "target" if protocol.hull_points == "targets_feasible" else "reached"
    pts = _points(rows, kind)
    return metrics.convex_hull(metrics.forward_half(pts[_flags(rows)] if len(pts) else pts))


def score(rows: list[dict], protocol: WorkspaceProtocol) -> dict:
    if protocol.combine_mode() == "split":
        hull_rows = [r for r in rows if r["set"] == "discovery"]
        frac_rows = [r for r in rows if r["set"] == "accuracy"]
    else:
        hull_rows = frac_rows = rows
    frac_targets = _points(frac_rows, "target")
    frac_flags = _flags(frac_rows)
    forward = frac_targets[:, 0] >= 0.0 if len(frac_targets) else np.zeros(0, bool)
    n_forward = int(forward.sum())
    frac = float((frac_flags & forward).sum()) / n_forward if n_forward else 0.0
    hull = hull_of(hull_rows, protocol)
    n_trials = len(rows)
    reason = None
    if hull.hull is None:
        reason = f"no hull of feasible forward wrist points: {hull.reason}"
    elif not n_forward:
        reason = "no forward accuracy targets were scored"
    return {"feasible_frac": frac, "hull_vol_m3": hull.volume, "robust_ws_m3": hull.volume * frac,
            "hull_reason": reason, "forward_points": n_forward, "hull_point_count": hull.points,
            "trials": n_trials, "feasible_trials": int(sum(r["feasible"] for r in rows)),
            "accuracy_trials": len([r for r in rows if r["set"] == "accuracy"]),
            "accuracy_feasible": int(sum(r["feasible"] for r in rows if r["set"] == "accuracy")),
            "falls": int(sum(r["fell"] for r in rows)),
            "feasible_frac_all_targets": (float(sum(r["feasible"] for r in rows)) / n_trials) if n_trials else 0.0,
            "_hull": hull}


def _same_targets(row: dict, left: np.ndarray, right: np.ndarray) -> bool:
    got = np.array([[row[f"target_{w}_{a}"] for a in "xyz"] for w in "lr"])
    return bool(np.allclose(got, [left, right], rtol=0.0, atol=1e-12))


def run_trials(spec, trial_fn, out_dir, protocol: WorkspaceProtocol, run_id: dict, workers: int | None = None,
               quiet: bool = False, fresh: bool = False, score_only: bool = False) -> dict:
    """The resumable two-phase run shared by controllers and the kinematic bound: the
    discovery trials not yet in `out_dir`/workspace_trials.csv, then (once discovery is
    complete, for discovered-hull) the accuracy targets drawn from its hull, then score.
    `spec.build()` makes a worker's trial runner, `trial_fn(runner, *target, protocol)` a
    CSV row. `score_only`: run nothing, score what the CSV holds. `wall_s` is this call's
    time (a resumed run's earlier calls are not in it)."""
    start = time.monotonic()
    protocol.validate()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, cfg_path = out / "workspace_trials.csv", out / "workspace_run.json"
    run_id = json.loads(json.dumps(run_id))      # as it reads back (tuples -> lists)
    if fresh:
        csv_path.unlink(missing_ok=True)
    if csv_path.is_file() and cfg_path.is_file():
        previous = json.loads(cfg_path.read_text())
        if previous != run_id:
            raise WorkspaceError(f"{out} holds trials of another run ({previous}); use another --out or --fresh")
    cfg_path.write_text(json.dumps(run_id, indent=1))

    def run(targets: list, label: str) -> None:
        done = {r["id"]: r for r in read_trials(csv_path)}
        for tid, _, _, left, right in targets:
            if tid in done and not _same_targets(done[tid], left, right):
                raise WorkspaceError(f"{csv_path}: trial {tid} has other targets than this protocol draws "
                                     "(another discovery, seed or pairing); use another --out or --fresh")
        todo = [(tid, s, i, l.tolist(), r.tolist(), protocol) for tid, s, i, l, r in targets if tid not in done]
        if score_only or not todo:
            return
        if not quiet and len(todo) < len(targets):
            print(f"[{label}] resuming: {len(targets) - len(todo)} trials done, {len(todo)} to run")
        new_file = not csv_path.is_file() or csv_path.stat().st_size == 0
        with open(csv_path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
            if new_file:
                writer.writeheader()
            for row in run_jobs(spec, trial_fn, todo, workers or default_workers(), label, quiet):
                writer.writerow(row)
                f.flush()

    discovery = discovery_targets(protocol)
    run(discovery, "workspace discovery")
    by_id = {r["id"]: r for r in read_trials(csv_path)}
    disc_rows = [by_id[t[0]] for t in discovery if t[0] in by_id]
    discovery_hull = hull_of(disc_rows, protocol)
    if protocol.accuracy_targets == "uniform-box":
        accuracy = sample_targets(protocol)[len(discovery):]
    elif len(disc_rows) == len(discovery):
        accuracy = hull_accuracy_targets(protocol, discovery_hull)
    else:
        accuracy = None          # drawn once discovery is complete
    if accuracy is not None:
        wanted = {t[0] for t in accuracy}
        stale = sorted(i for i, r in by_id.items() if r["set"] == "accuracy" and i not in wanted)
        if stale:
            raise WorkspaceError(f"{csv_path}: accuracy trials {stale[:3]}... were drawn from another discovery "
                                 "hull; use another --out or --fresh")
        run(accuracy, "workspace accuracy")
        by_id = {r["id"]: r for r in read_trials(csv_path)}
    targets = discovery + (accuracy or [])
    rows = [by_id[t[0]] for t in targets if t[0] in by_id]
    s = score(rows, protocol)
    expected = len(discovery) + (len(accuracy) if accuracy is not None else protocol.accuracy)
    s.update(complete=accuracy is not None and len(rows) == expected, trials_expected=expected,
             discovery_hull_vol_m3=discovery_hull.volume, wall_s=round(time.monotonic() - start, 1), _rows=rows)
    return s


def choices(protocol: WorkspaceProtocol) -> dict:
    """The protocol's open choices, in words (workspace.json `choices`)."""
    acc = ("discovered-hull: uniform inside the hull of the discovery trials' feasible forward wrist points "
           "(the paper's most likely reading); Feas. over the accuracy trials, Robust WS = discovery hull x Feas."
           if protocol.accuracy_targets == "discovered-hull" else
           f"uniform-box: uniform in [-{protocol.box_m}, {protocol.box_m}]^3 like discovery")
    return {"accuracy_targets": acc, "pairing": protocol.pairing, "hull_points": protocol.hull_points,
            "combine": protocol.combine_mode(),
            "forward": "per wrist point (x >= 0 of the target), flagged with its trial's feasibility",
            "wrist_point": "left/right_wrist_yaw_link body origins in the pelvis frame",
            "targets": "SeedSequence(seed).spawn(2): discovery (6 uniforms per pair), accuracy"}


def dynamic_choices(protocol: WorkspaceProtocol) -> dict:
    return {"target_switch": ("instant (paper)" if protocol.target_ramp_s == 0 else
                              f"linear ramp from the hold over {protocol.target_ramp_s} s of settle"),
            "early_stop": ("a trial ends once it cannot be feasible (verdict unchanged; an infeasible "
                           "trial's error/drift columns cover the time until the stop, stopped_s)"
                           if protocol.early_stop else "off: every trial runs to the end"),
            "drift": "max pelvis horizontal distance from its position when the targets were applied, "
                     "over settle + measurement",
            "fall": "pelvis below 0.45 m or a controller DAMP transition"}


SCORE_KEYS = ("feasible_frac", "hull_vol_m3", "robust_ws_m3")


def run_workspace(policy: str, out_dir, adapter: str = "none", protocol: WorkspaceProtocol | None = None,
                  workers: int | None = None, quiet: bool = False, plot: bool = True, fresh: bool = False,
                  ik_lowpass_tau_s: float = 0.0, score_only: bool = False, *, cop_filter: str = "auto",
                  fixed_arm_targets: str | None = None, label: str | None = None,
                  kinematic_bound: dict | None = None, command: str | None = None,
                  mask_arm_observations: bool = False) -> dict:
    """Run the trials not yet in `out_dir` (resumable), then score. `score_only`: run
    nothing, score what the CSV holds (a partial run is labelled `complete: false`).
    `kinematic_bound`: the ideal kinematic controller's scores on the same protocol
    (`kinematic.bound_block`), recorded beside ours; None leaves the bound out."""
    protocol = protocol or WorkspaceProtocol()
    protocol.validate()
    spec = EpisodeSpec(policy=policy, adapter=adapter, ik_lowpass_tau_s=ik_lowpass_tau_s, cop_filter=cop_filter,
                       fixed_arm_targets=fixed_arm_targets, mask_arm_observations=mask_arm_observations)
    spec.validate()
    controller = spec.describe()
    run_id = {"policy": policy, "adapter": adapter, "trial_protocol": protocol.trial_fingerprint(),
              "cop_filter": controller["cop_filter"]}
    if ik_lowpass_tau_s:
        run_id["ik_lowpass_tau_s"] = ik_lowpass_tau_s
    if fixed_arm_targets is not None:
        run_id["fixed_arm_targets"] = fixed_arm_targets
    if mask_arm_observations:
        run_id["mask_arm_observations"] = True
    out = Path(out_dir)
    s = run_trials(spec, workspace_trial, out, protocol, run_id, workers, quiet, fresh, score_only)
    extra = {} if kinematic_bound is None else {"kinematic_bound": kinematic_bound}
    return write_workspace_json(out, s, protocol, result_header(controller, label, command),
                                {"cop_filter": spec.cop_filter_choice(), "arms": controller["arms"],
                                 **dynamic_choices(protocol)}, plot, extra)


def write_workspace_json(out: Path, s: dict, protocol: WorkspaceProtocol, header: dict, extra_choices: dict,
                         plot: bool, extra: dict | None = None) -> dict:
    """workspace.json (and the hull plot) from a `run_trials` result."""
    rows, hull = s.pop("_rows"), s.pop("_hull")
    report = {**header, **s, "protocol": asdict(protocol), "choices": {**choices(protocol), **extra_choices},
              "csv": "workspace_trials.csv", **(extra or {})}
    (out / "workspace.json").write_text(json.dumps(report, indent=1))
    if plot:
        plot_workspace(rows, hull, report, out / "workspace_hull.png")
    return report


AXIS_NAMES = ("x (forward, pelvis frame)", "y (left)", "z (up)")


def plot_workspace(rows: list[dict], hull: metrics.Hull, report: dict, path) -> Path:
    """Three pelvis-frame views of the forward targets (discovery dots, accuracy crosses;
    green = feasible) and the scored hull's outline."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial import ConvexHull, QhullError

    from handoff_tools.eval.naming import controller_name

    views = (("XY (top)", 0, 1), ("YZ (front)", 1, 2), ("XZ (side)", 0, 2))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6))
    hull_pts = hull.hull.points[hull.hull.vertices] if hull.hull is not None else np.zeros((0, 3))
    for ax, (title, i, j) in zip(axes, views):
        for set_name, marker, size, miss in (("discovery", "o", 6, "0.78"), ("accuracy", "x", 12, "tab:red")):
            subset = [r for r in rows if r["set"] == set_name]
            if not subset:
                continue
            tgt, ok = _points(subset, "target"), _flags(subset)
            fwd = tgt[:, 0] >= 0
            ax.scatter(tgt[fwd & ~ok, i], tgt[fwd & ~ok, j], s=size, c=miss, marker=marker, lw=0.8,
                       label=f"{set_name}: infeasible")
            ax.scatter(tgt[fwd & ok, i], tgt[fwd & ok, j], s=size, c="tab:green", marker=marker, lw=0.8,
                       label=f"{set_name}: feasible")
        if len(hull_pts) >= 3:
            try:
                h = ConvexHull(hull_pts[:, [i, j]])
                v = np.append(h.vertices, h.vertices[0])
                ax.plot(hull_pts[v, i], hull_pts[v, j], "b-", lw=1.5, label="scored hull (outline of its projection)")
            except QhullError:
                pass
        ax.set_title(title)
        ax.set_xlabel(AXIS_NAMES[i] + " [m]")
        ax.set_ylabel(AXIS_NAMES[j] + " [m]")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    # One legend for the three views, below them: the targets fill every panel.
    handles = {}
    for ax in axes:
        for handle, name in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(name, handle)
    fig.legend(handles.values(), handles.keys(), loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=3,
               fontsize=8, frameon=False, markerscale=1.5)
    why = f" ({report['hull_reason']})" if report.get("hull_reason") else ""
    fig.suptitle(f"{controller_name(report)}: forward half x >= 0, Feas. {100 * report['feasible_frac']:.1f}%, "
                 f"hull {report['hull_vol_m3']:.3f} m³, robust WS {report['robust_ws_m3']:.2g} m³{why}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)
