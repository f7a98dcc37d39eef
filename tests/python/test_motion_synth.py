"""Procedural generator (motion/synth.py): every kind keeps the feet planted, respects the joint
limits, has velocities equal to finite differences of its positions, reaches its palm targets
during the hold, and round-trips through clip.py; squat-and-reach violates the CoP margin and
the offline filter fixes it."""

import numpy as np
import pytest

from handoff_tools.motion import clip as clipmod
from handoff_tools.motion.cop_filter import CopFilter, CopFilterConfig
from handoff_tools.motion.kinematics import FOOT_BODIES, default_kinematics
from handoff_tools.motion.synth import KINDS, LegIK, synth, synth_with_info

pin = pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def kin():
    return default_kinematics()


@pytest.fixture(scope="module")
def clips(kin, tmp_path_factory):
    """kind -> (clip reloaded from npz, info, clip as generated)."""
    d = tmp_path_factory.mktemp("synth")
    out = {}
    for kind in KINDS:
        c, info = synth_with_info(kind, kin=kin)
        back = clipmod.load_npz(clipmod.save_npz(c, d / f"{kind}.npz"))
        out[kind] = (back, info, c)
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_roundtrip_and_validation(clips, kind):
    back, info, c = clips[kind]
    clipmod.validate(back, kind)
    assert back.fps == c.fps == 50.0
    for f in clipmod.FIELDS:
        assert np.array_equal(getattr(back, f), getattr(c, f)), f
    assert info.kind == kind and 0 < info.hold[0] < info.hold[1] <= back.num_frames


@pytest.mark.parametrize("kind", KINDS)
def test_feet_planted(clips, kin, kind):
    c = clips[kind][0]
    for body in FOOT_BODIES:
        b = kin.body_names.index(body)
        drift = np.linalg.norm(c.body_pos_w[:, b] - c.body_pos_w[0, b], axis=-1).max()
        assert drift < 1e-3, f"{body} drifts {drift * 1000:.3f} mm"
        dots = np.abs((c.body_quat_w[:, b] * c.body_quat_w[0, b]).sum(-1))
        assert 2 * np.arccos(np.clip(dots, -1, 1)).max() < 1e-3  # rad
        np.testing.assert_allclose(c.body_lin_vel_w[:, b], 0.0, atol=1e-3)
    # Soles on the floor.
    K = kin.frame(kin.q_pin(c.root_pos[0], c.root_quat[0], c.joint_pos[0]))
    assert abs(K.corners[:, 2].min()) < 1e-6


@pytest.mark.parametrize("kind", KINDS)
def test_joint_limits(clips, kin, kind):
    c = clips[kind][0]
    lo, hi = kin.pos_limits[:, 0], kin.pos_limits[:, 1]
    assert np.all(c.joint_pos >= lo - 1e-9) and np.all(c.joint_pos <= hi + 1e-9)
    vlim = np.array([j["velocity_limit"] for j in _robot_joints()])
    assert np.all(np.abs(c.joint_vel) < vlim)


def _robot_joints():
    import yaml

    from handoff_tools.motion.kinematics import ROBOT_YAML

    return yaml.safe_load(ROBOT_YAML.read_text())["joints"]


@pytest.mark.parametrize("kind", KINDS)
def test_velocities_match_finite_differences(clips, kin, kind):
    c = clips[kind][0]
    dt = 1.0 / c.fps
    # Interior frames: central differences computed here, independently of clip.py.
    fd = (c.joint_pos[2:] - c.joint_pos[:-2]) / (2 * dt)
    np.testing.assert_allclose(c.joint_vel[1:-1], fd, atol=1e-9)
    fd = (c.body_pos_w[2:] - c.body_pos_w[:-2]) / (2 * dt)
    np.testing.assert_allclose(c.body_lin_vel_w[1:-1], fd, atol=1e-9)
    # Angular velocity vs log of the relative rotation over two frames (world frame).
    for t in range(1, c.num_frames - 1, 7):
        for b in range(0, clipmod.NUM_BODIES, 5):
            Ra = pin.Quaternion(*c.body_quat_w[t - 1, b]).toRotationMatrix()
            Rb = pin.Quaternion(*c.body_quat_w[t + 1, b]).toRotationMatrix()
            w = pin.log3(Rb @ Ra.T) / (2 * dt)
            np.testing.assert_allclose(c.body_ang_vel_w[t, b], w, atol=2e-3)
    # Minimum-jerk timing: at rest at both ends, no jumps.
    assert np.abs(c.joint_vel[[0, -1]]).max() < 1e-6
    acc = np.diff(c.joint_pos, 2, axis=0) / dt ** 2
    assert np.abs(acc).max() < 20.0  # rad/s^2


@pytest.mark.parametrize("kind", [k for k in KINDS if k != "squat"])
def test_palm_targets_reached_in_hold(clips, kin, kind):
    c, info, _ = clips[kind]
    ik = LegIK(kin)
    hands = {"reach": 1, "squat-reach": 1}.get(kind, 2)
    assert len(info.palm_targets) == hands
    s, e = info.hold
    for t in range(s, e):
        P = ik.palm_positions(kin.q_pin(c.root_pos[t], c.root_quat[t], c.joint_pos[t]))
        for side, tg in info.palm_targets.items():
            assert np.linalg.norm(P[side] - tg[t]) < 0.02, (kind, side, t)
            # The target is held: constant across the hold phase, and away from the rest pose.
            np.testing.assert_allclose(tg[t], tg[s], atol=1e-9)
    P0 = ik.palm_positions(kin.q_pin(c.root_pos[0], c.root_quat[0], c.joint_pos[0]))
    for side, tg in info.palm_targets.items():
        assert np.linalg.norm(tg[s] - P0[side]) > 0.1
        np.testing.assert_allclose(tg[0], P0[side], atol=1e-9)


def test_bimanual_hold_geometry(clips, kin):
    c, info, _ = clips["bimanual-hold"]
    s, e = info.hold
    L, R = info.palm_targets["left"][s], info.palm_targets["right"][s]
    assert abs(np.linalg.norm(L - R) - 0.30) < 1e-9 and abs(L[1] + R[1]) < 1e-9  # box width, centred
    torso = c.body_pos_w[s, kin.body_names.index("torso_link")]
    assert L[0] > torso[0] + 0.2 and R[0] > torso[0] + 0.2                        # in front of the torso
    # Released: both hands back at rest at the end.
    np.testing.assert_allclose(info.palm_targets["left"][-1], info.palm_targets["left"][0], atol=1e-9)
    # Custom box: width and centre are honoured.
    c2, info2 = synth_with_info("bimanual-hold", kin=kin, width=0.36, target=(0.30, 0.02, 0.95), fps=25.0,
                                duration=4.5)
    t = info2.hold[0]
    ik = LegIK(kin)
    P = ik.palm_positions(kin.q_pin(c2.root_pos[t], c2.root_quat[t], c2.joint_pos[t]))
    np.testing.assert_allclose(P["left"], [0.30, 0.20, 0.95], atol=0.02)
    np.testing.assert_allclose(P["right"], [0.30, -0.16, 0.95], atol=0.02)
    assert abs(c2.num_frames / c2.fps - 4.5) < 1 / c2.fps


@pytest.mark.parametrize("kind", ["squat-reach", "squat-reach2"])
def test_squat_reach_violates_then_filter_fixes(clips, kin, kind):
    c = clips[kind][0]
    cfg = CopFilterConfig()
    f = CopFilter(cfg, kin)
    out, report, _, _ = f.filter_clip(c)
    assert report["squat_segments"], "squat-and-reach must be detected as a squat"
    frames = [t for s, e in report["squat_segments"] for t in range(s, e)]
    h_in = f.clip_h(c)
    assert h_in[frames].min() < 0.0 < cfg.h_tgt  # violates the margin
    h_out = f.clip_h(out)
    assert h_out[frames].min() >= cfg.h_tgt - 1e-4
    assert report["frames_failed"] == []
    clipmod.validate(out, kind)


def test_non_squat_kinds_are_safe(clips, kin):
    f = CopFilter(CopFilterConfig(), kin)
    for kind in ("reach", "reach2", "bimanual-hold"):
        assert f.clip_h(clips[kind][0]).min() > CopFilterConfig().h_tgt


def test_options(kin):
    a = synth("reach", kin=kin, side="left", fps=20.0)
    b = synth("reach", kin=kin, side="right", fps=20.0)
    ls = kin.joint_names.index("left_shoulder_pitch_joint")
    rs = kin.joint_names.index("right_shoulder_pitch_joint")
    assert np.ptp(a.joint_pos[:, ls]) > 0.1 and np.ptp(a.joint_pos[:, rs]) == 0
    assert np.ptp(b.joint_pos[:, rs]) > 0.1 and np.ptp(b.joint_pos[:, ls]) == 0
    sq = synth("squat", kin=kin, depth=0.25, fps=20.0, duration=6.0)
    assert abs(sq.num_frames - 120) <= 1
    assert abs((sq.root_pos[0, 2] - sq.root_pos[:, 2].min()) - 0.25) < 1e-9
    assert synth("squat_reach", kin=kin, fps=10.0).num_frames == synth("squat-reach", kin=kin, fps=10.0).num_frames
    with pytest.raises(ValueError, match="unknown synth kind"):
        synth("cartwheel", kin=kin)
    with pytest.raises(ValueError, match="too short"):
        synth("squat", kin=kin, duration=0.3)


def test_cli_synth_all_kinds(tmp_path, capsys):
    from handoff_tools.cli import main

    runs = {
        "squat": ["--depth", "0.3"],
        "reach": ["--side", "left", "--target", "0.12", "0.04", "0.08"],
        "reach2": ["--duration", "4"],
        "squat-reach": ["--hands", "2"],
        "bimanual-hold": ["--width", "0.34", "--target", "0.3", "0", "0.92"],
    }
    for kind, extra in runs.items():
        p = tmp_path / f"{kind}.npz"
        assert main(["motion", "synth", kind, "--out", str(p), "--fps", "25", *extra]) == 0
        c = clipmod.load_npz(p)
        assert c.fps == 25.0
    out = capsys.readouterr().out
    assert "squat-reach2" in out and "max palm error" in out
    assert abs(clipmod.load_npz(tmp_path / "reach2.npz").num_frames - 100) <= 1
    assert main(["motion", "synth", "squat", "--out", str(tmp_path / "x.npz"), "--duration", "0.2"]) == 2
    assert "too short" in capsys.readouterr().err
