"""Offline CoP filter (appendix C.1): barrier, contact-consistent Jacobian, squat filtering,
clip IO. Each formula is checked against an independent computation."""

import json

import numpy as np
import pytest

from handoff_tools.motion import clip as clipmod
from handoff_tools.motion.cop_filter import CopFilter, CopFilterConfig, barrier
from handoff_tools.motion.kinematics import SUBSPACE_JOINTS, default_kinematics
from handoff_tools.motion.synth import synth


@pytest.fixture(scope="module")
def kin():
    return default_kinematics()


@pytest.fixture(scope="module")
def squat(kin):
    return synth("squat", kin=kin)


@pytest.fixture(scope="module")
def filtered(squat, kin):
    return CopFilter(CopFilterConfig(), kin).filter_clip(squat)


def random_q(kin, rng, spread=0.3):
    j = kin.default_pose + rng.uniform(-spread, spread, 29)
    j = np.clip(j, kin.pos_limits[:, 0], kin.pos_limits[:, 1])
    quat = np.array([1.0, *rng.normal(0, 0.1, 3)])
    return kin.q_pin(rng.normal(0, 0.2, 3), quat / np.linalg.norm(quat), j)


def test_barrier_matches_brute_force():
    rng = np.random.default_rng(1)
    for _ in range(200):
        corners = rng.uniform(-0.3, 0.3, (8, 2))
        p = rng.uniform(-0.3, 0.3, 2)
        yaw = rng.uniform(-np.pi, np.pi)
        R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        o = rng.normal(0, 0.1, 2)
        delta = 0.02
        h, g = barrier(p, corners, o, R, delta)
        # Independent: inside a box, the signed distance to its nearest side; evaluate by
        # testing the 4 half-planes explicitly in the rotated frame.
        loc = (corners - o) @ R
        x, y = (p - o) @ R
        ref = min(x - loc[:, 0].min() - delta, loc[:, 0].max() - delta - x,
                  y - loc[:, 1].min() - delta, loc[:, 1].max() - delta - y)
        assert h == pytest.approx(ref, abs=1e-12)
        eps = 1e-7
        fd = np.array([(barrier(p + eps * e, corners, o, R, delta)[0] - h) / eps for e in np.eye(2)])
        if np.sort(np.abs([x - loc[:, 0].min() - delta - ref, loc[:, 0].max() - delta - x - ref,
                           y - loc[:, 1].min() - delta - ref, loc[:, 1].max() - delta - y - ref]))[1] > 1e-5:
            np.testing.assert_allclose(g, fd, atol=1e-6)  # away from kinks


def test_com_matches_mujoco(kin):
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(kin.mjcf))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_q(kin, rng)
        p, quat, j = kin.unpack(q)
        d.qpos[:3], d.qpos[3:7], d.qpos[7:] = p, quat, j
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        np.testing.assert_allclose(kin.frame(q).com, d.subtree_com[1], atol=1e-12)


def test_contact_consistent_jacobian_vs_finite_differences(kin):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = random_q(kin, rng)
        K = kin.frame(q, jacobians=True)
        Jcc = kin.contact_consistent_com_jacobian(K)
        qdot = rng.normal(size=29)
        v = kin.base_velocity_for(K, qdot)
        # Least-squares feet constraint: the residual is orthogonal to the base columns.
        np.testing.assert_allclose(K.J_feet[:, :6].T @ (K.J_feet @ v), 0, atol=1e-9)
        eps = 1e-6
        fd = (kin.frame(kin.integrate(q, eps * v)).com - kin.frame(kin.integrate(q, -eps * v)).com) / (2 * eps)
        np.testing.assert_allclose(Jcc @ qdot, fd, atol=1e-6)


def test_reanchor_keeps_mid_feet(kin):
    rng = np.random.default_rng(4)
    q = random_q(kin, rng)
    target = kin.frame(q).mid_feet
    q2 = q.copy()
    q2[kin.q_idx[kin.subspace]] += rng.normal(0, 0.1, 7)
    q3 = kin.reanchor(q2, target)
    assert np.allclose((kin.frame(q3).mid_feet.inverse() * target).homogeneous, np.eye(4), atol=1e-12)


def test_synthetic_squat_violates_then_is_fixed(filtered, squat, kin):
    cfg = CopFilterConfig()
    out, report, hb, ha = filtered
    assert report["squat_segments"], "the synthetic squat must be detected"
    assert report["min_h_squat_before"] < 0.0 < cfg.h_tgt  # deep squat violates the margin
    squat_frames = [t for s, e in report["squat_segments"] for t in range(s, e)]
    h_out = CopFilter(cfg, kin).clip_h(out)  # recomputed from the saved clip, not the report
    assert h_out[squat_frames].min() >= cfg.h_tgt - 1e-4
    assert report["frames_failed"] == []


def test_untouched_frames_bit_identical_and_only_subspace_changes(filtered, squat, kin):
    out, report, _, _ = filtered
    changed = set(report["corrected_frames"])
    others = [t for t in range(squat.num_frames) if t not in changed]
    for f in ("joint_pos", "body_pos_w", "body_quat_w"):
        assert np.array_equal(getattr(out, f)[others], getattr(squat, f)[others])
    far = [t for t in others if not ({t - 1, t + 1} & changed)]
    for f in ("joint_vel", "body_lin_vel_w", "body_ang_vel_w"):
        assert np.array_equal(getattr(out, f)[far], getattr(squat, f)[far])
    diff = np.abs(out.joint_pos - squat.joint_pos).max(0)
    moved = {kin.joint_names[i] for i in np.nonzero(diff > 0)[0]}
    assert moved and moved <= set(SUBSPACE_JOINTS)


def test_mid_feet_pose_unchanged(filtered, squat, kin):
    out, report, _, _ = filtered
    for t in report["corrected_frames"][::5]:
        a = kin.frame(kin.q_pin(squat.root_pos[t], squat.root_quat[t], squat.joint_pos[t])).mid_feet
        b = kin.frame(kin.q_pin(out.root_pos[t], out.root_quat[t], out.joint_pos[t])).mid_feet
        np.testing.assert_allclose(b.homogeneous, a.homogeneous, atol=1e-9)


def test_ramp_is_linear_and_continuous(squat, kin):
    # A squat threshold low enough that the segment starts inside the violation, so the
    # boundary correction is non-zero and the ramp has work to do.
    cfg = CopFilterConfig(squat_height=0.42)
    out, report, _, ha = CopFilter(cfg, kin).filter_clip(squat)
    assert report["frames_ramped"] > 0
    (s, e), = report["squat_segments"]
    d = out.joint_pos - squat.joint_pos
    for k in range(1, cfg.ramp + 1):
        np.testing.assert_allclose(d[s - k], (1 - k / (cfg.ramp + 1)) * d[s], atol=1e-12)
    step = np.abs(np.diff(d, axis=0)).max()
    assert step <= np.abs(d[s]).max() / (cfg.ramp + 1) + 0.02  # no jump bigger than one ramp step (+ motion)
    assert np.all(d[: s - cfg.ramp] == 0) and np.all(d[e + cfg.ramp:] == 0)


def test_clip_without_squat_passes_through(kin):
    reach = synth("reach", kin=kin)
    out, report, _, _ = CopFilter(CopFilterConfig(), kin).filter_clip(reach)
    assert report["skipped"] and report["frames_corrected"] == 0
    for f in clipmod.FIELDS:
        assert np.array_equal(getattr(out, f), getattr(reach, f))


def test_npz_roundtrip_and_errors(squat, tmp_path):
    p = clipmod.save_npz(squat, tmp_path / "a.npz")
    back = clipmod.load_npz(p)
    for f in clipmod.FIELDS:
        assert np.array_equal(getattr(back, f), getattr(squat, f))
    assert back.fps == squat.fps
    base = {f: getattr(squat, f) for f in clipmod.FIELDS}
    cases = {
        "joint_pos": dict(base, fps=50.0, joint_pos=squat.joint_pos[:, :23]),
        "body_pos_w": dict(base, fps=50.0, body_pos_w=np.where(np.arange(30)[None, :, None] == 3, np.nan,
                                                                squat.body_pos_w)),
        "fps": {k: v for k, v in base.items()},
    }
    for field, arrays in cases.items():
        bad = tmp_path / f"bad_{field}.npz"
        np.savez(bad, **arrays)
        with pytest.raises(clipmod.ClipError) as exc:
            clipmod.load_npz(bad)
        assert str(bad) in str(exc.value) and f"'{field}'" in str(exc.value)
    bad = tmp_path / "bad_fps_type.npz"
    np.savez(bad, **dict(base, fps=np.array(["fifty"])))
    with pytest.raises(clipmod.ClipError, match="'fps'"):
        clipmod.load_npz(bad)


def test_cli_synth_filter_inspect(tmp_path, capsys):
    from handoff_tools.cli import main

    sq, out, rep, png = (tmp_path / n for n in ("sq.npz", "out.npz", "r.json", "p.png"))
    assert main(["motion", "synth", "squat", "--out", str(sq)]) == 0
    assert main(["motion", "filter", str(sq), "--out", str(out), "--report", str(rep), "--plot", str(png)]) == 0
    r = json.loads(rep.read_text())
    for key in ("delta", "h_tgt", "squat_segments", "frames_corrected", "min_h_before", "min_h_after"):
        assert key in r
    assert r["min_h_before"] < r["h_tgt"] <= r["min_h_after"] + 1e-4
    assert png.stat().st_size > 1000
    assert main(["motion", "inspect", str(out)]) == 0
    assert "squat segments" in capsys.readouterr().out
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"nope")
    assert main(["motion", "inspect", str(bad)]) == 2
