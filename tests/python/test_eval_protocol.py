"""Smoke protocol on holosoma + IK arms, resumability, report."""
import csv
import json

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("mink")
pytest.importorskip("handoff_tools._runtime")

POLICY = "holosoma-g1-walk"


def test_smoke_velocity_and_workspace_and_report(tmp_path):
    from handoff_tools.eval.report import write_report
    from handoff_tools.eval.velocity import VelocityProtocol, run_velocity
    from handoff_tools.eval.workspace import WorkspaceProtocol, run_workspace

    out = tmp_path / "holosoma_ik"
    v = run_velocity(POLICY, out, "ik", VelocityProtocol(points_per_axis=3, warmup_s=0.2, settle_s=0.8,
                                                          measure_s=0.5), workers=2, quiet=True)
    data = json.loads((out / "velocity.json").read_text())
    assert set(data["mae"]) == {"vx", "vy", "wz"} and len(data["points"]) == 9
    assert {"axis", "cmd", "realized", "fell"} <= set(data["points"][0])
    zero = [p for p in data["points"] if p["cmd"] == 0.0]
    assert all(abs(p["realized"]) < 0.1 and not p["fell"] for p in zero)
    assert v["mae"]["wz"] < 0.5
    assert (out / "velocity.png").stat().st_size > 0

    w = run_workspace(POLICY, out, "ik", WorkspaceProtocol(discovery=8, accuracy=4, warmup_s=0.2, settle_s=0.8,
                                                           measure_s=0.5), workers=2, quiet=True)
    data = json.loads((out / "workspace.json").read_text())
    for k in ("feasible_frac", "hull_vol_m3", "robust_ws_m3", "choices", "protocol"):
        assert k in data
    assert data["trials"] == 12 and 0.0 <= w["feasible_frac"] <= 1.0
    assert (out / "workspace_hull.png").stat().st_size > 0
    md, html = write_report([out])
    assert "Robust WS" in md.read_text() and "holosoma-g1-walk + IK" in md.read_text() and html.is_file()
    header = next(line for line in md.read_text().splitlines() if "Robust WS" in line)
    assert header.count(" | ") == 5              # the |Δv| pipes are escaped: six columns
    assert data["ik_head"] == "compiled"


def test_report_prints_small_volumes_legibly():
    from handoff_tools.eval.report import _volume
    assert _volume(0.12345) == "0.12" and _volume(0.00023) == "0.0002" and _volume(0.0) == "0.00"


def test_targets_are_seeded_and_prefix_stable():
    from handoff_tools.eval.workspace import WorkspaceProtocol, sample_targets
    a = sample_targets(WorkspaceProtocol(discovery=5, accuracy=3))
    b = sample_targets(WorkspaceProtocol(discovery=10, accuracy=6))
    small = {t[0]: t for t in a}
    for tid, _, _, left, right in b:
        if tid in small:
            np.testing.assert_array_equal(left, small[tid][3])
            np.testing.assert_array_equal(right, small[tid][4])
    assert all(np.all(np.abs(t[3]) <= 0.6) for t in b)
    np.testing.assert_array_equal(a[0][4], a[0][3] * [1, -1, 1])      # mirrored pairing
    c = sample_targets(WorkspaceProtocol(discovery=5, accuracy=3, seed=43))
    assert not np.array_equal(a[0][3], c[0][3])


def test_workspace_resumes_and_is_deterministic(tmp_path):
    from handoff_tools.eval.workspace import WorkspaceError, WorkspaceProtocol, run_workspace

    def proto(n):
        return WorkspaceProtocol(discovery=n, accuracy=0, warmup_s=0.1, settle_s=0.2, measure_s=0.2)

    run_workspace(POLICY, tmp_path, "none", proto(2), workers=1, quiet=True, plot=False)
    rows = list(csv.DictReader(open(tmp_path / "workspace_trials.csv")))
    assert [r["id"] for r in rows] == ["d00000", "d00001"]
    run_workspace(POLICY, tmp_path, "none", proto(3), workers=1, quiet=True, plot=False)
    rows2 = list(csv.DictReader(open(tmp_path / "workspace_trials.csv")))
    assert [r["id"] for r in rows2] == ["d00000", "d00001", "d00002"]     # only the new one ran
    assert rows2[:2] == rows                                                # old rows untouched
    # A fresh run reproduces the trials exactly (determinism for a seed).
    other = tmp_path / "again"
    run_workspace(POLICY, other, "none", proto(3), workers=1, quiet=True, plot=False)
    assert list(csv.DictReader(open(other / "workspace_trials.csv"))) == rows2
    with pytest.raises(WorkspaceError):
        run_workspace(POLICY, tmp_path, "ik", proto(3), workers=1, quiet=True, plot=False)


def test_early_stop_keeps_the_verdict_and_ramp_is_explicit():
    """Early stop only shortens trials that can no longer be feasible; the target ramp is
    an opt-in (the paper's instant switch is the default) and must fit in settle."""
    from handoff_tools.eval.parallel import EpisodeSpec
    from handoff_tools.eval.workspace import WorkspaceError, WorkspaceProtocol, workspace_trial

    assert WorkspaceProtocol().target_ramp_s == 0.0
    with pytest.raises(WorkspaceError):
        WorkspaceProtocol(target_ramp_s=3.0).validate()
    ep = EpisodeSpec(POLICY, "ik").build()
    hold = np.array(ep.hold)
    cases = [(hold[4:7], hold[7:10]), (np.array([0.5, 0.5, 0.5]), np.array([0.5, -0.5, 0.5]))]
    for left, right in cases:
        verdicts = []
        for es in (True, False):
            p = WorkspaceProtocol(warmup_s=0.2, settle_s=1.0, measure_s=1.0, early_stop=es, early_stop_chunk_s=0.25)
            verdicts.append(workspace_trial(ep, "t", "discovery", 0, left, right, p))
        assert verdicts[0]["feasible"] == verdicts[1]["feasible"]
        assert np.isnan(verdicts[1]["stopped_s"])
    assert verdicts[0]["feasible"] == 0 and verdicts[0]["stopped_s"] <= 2.0     # the unreachable pair
    ramp = workspace_trial(ep, "t", "discovery", 0, *cases[0],
                           WorkspaceProtocol(warmup_s=0.2, settle_s=1.0, measure_s=0.5, target_ramp_s=0.5))
    assert ramp["feasible"] == 1            # a ramp from the hold to the hold changes nothing
