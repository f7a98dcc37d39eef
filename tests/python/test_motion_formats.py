"""Motion formats -> canonical clip: synthetic files of each format written from a known clip
must load back to that clip; bad files get an error naming the file and the field."""

import csv
import pickle

import numpy as np
import pytest

from handoff_tools.motion import formats as F
from handoff_tools.motion.clip import ClipError, from_root_and_joints, load_npz, save_npz
from handoff_tools.motion.kinematics import default_kinematics


@pytest.fixture(scope="module")
def kin():
    return default_kinematics()


def make_clip(kin, yaw0=0.6, T=24, fps=30.0):
    """A standing-ish clip with heading yaw0 (+ a slow turn), a little tilt and joint motion."""
    t = np.arange(T) / fps
    root = np.stack([0.3 * t, 0.1 * np.sin(t), 0.74 + 0.02 * np.sin(3 * t)], 1)
    quat = []
    for ti in t:
        yaw = F.yaw_quat(yaw0 + 0.2 * ti)
        tilt = np.array([np.cos(0.03), np.sin(0.03), 0.0, 0.0])  # 3.4 deg roll
        quat.append(F.quat_mul(yaw, tilt))
    joints = kin.default_pose + 0.15 * np.sin(2 * t[:, None] + np.arange(29)[None] * 0.3)
    joints = np.clip(joints, kin.pos_limits[:, 0], kin.pos_limits[:, 1])
    return from_root_and_joints(fps, root, np.array(quat), joints, kin)


@pytest.fixture(scope="module")
def known(kin):
    return make_clip(kin)


def assert_same(a, b, atol=1e-7):
    assert a.fps == pytest.approx(b.fps)
    assert a.num_frames == b.num_frames
    np.testing.assert_allclose(a.joint_pos, b.joint_pos, atol=atol)
    np.testing.assert_allclose(a.body_pos_w, b.body_pos_w, atol=atol)
    # quaternion sign is free
    dots = np.abs((a.body_quat_w * b.body_quat_w).sum(-1))
    np.testing.assert_allclose(dots, 1.0, atol=atol)
    np.testing.assert_allclose(a.joint_vel, b.joint_vel, atol=atol * a.fps * 2)


@pytest.mark.parametrize("fmt,suffix", [("mjlab", ".npz"), ("holosoma", ".npz"), ("lafan_csv", ".csv"),
                                        ("bones_csv", ".csv"), ("gmr_pkl", ".pkl")])
def test_round_trip_each_format(tmp_path, known, kin, fmt, suffix):
    path = F.save(known, tmp_path / f"clip_{fmt}{suffix}", fmt)
    assert F.detect_format(path) == fmt
    fps = known.fps if fmt in ("lafan_csv", "bones_csv") else None
    back = F.load(path, fps=fps) if fps else F.load(path)
    assert_same(back, known, atol=1e-6 if fmt == "bones_csv" else 1e-7)


def test_mjlab_round_trip_is_bit_exact(tmp_path, known):
    back = load_npz(save_npz(known, tmp_path / "a.npz"))
    for f in ("joint_pos", "body_pos_w", "body_quat_w", "body_ang_vel_w"):
        assert np.array_equal(getattr(back, f), getattr(known, f))


def test_csv_default_fps(tmp_path, known):
    assert F.load(F.save(known, tmp_path / "l.csv", "lafan_csv")).fps == 30.0
    assert F.load(F.save(known, tmp_path / "b.csv", "bones_csv")).fps == 120.0


def test_lafan_csv_layout_is_xyzw(tmp_path, known):
    path = F.save(known, tmp_path / "l.csv", "lafan_csv")
    a = np.loadtxt(path, delimiter=",")
    assert a.shape == (known.num_frames, 36)
    np.testing.assert_allclose(a[:, 3:7], known.root_quat[:, [1, 2, 3, 0]], atol=1e-9)


def test_bones_csv_units(tmp_path, known):
    path = F.save(known, tmp_path / "b.csv", "bones_csv")
    with open(path) as fh:
        rows = list(csv.reader(fh))
    header, first = rows[0], np.array(rows[1], dtype=float)
    assert first[header.index("root_translateZ")] == pytest.approx(known.root_pos[0, 2] * 100)
    assert first[header.index("left_knee_dof")] == pytest.approx(np.rad2deg(known.joint_pos[0, 3]))


def test_holosoma_joint_names_reordered(tmp_path, known, kin):
    """Joints are mapped by name, not position."""
    path = F.save(known, tmp_path / "h.npz", "holosoma")
    d = dict(np.load(path))
    perm = np.arange(29)[::-1]
    d["joint_pos"] = np.concatenate([d["joint_pos"][:, :7], d["joint_pos"][:, 7:][:, perm]], 1)
    d["joint_names"] = d["joint_names"][perm]
    np.savez(tmp_path / "h2.npz", **d)
    assert_same(F.load(tmp_path / "h2.npz"), known)


@pytest.mark.parametrize("order", ["xyzw", "wxyz"])
def test_gmr_quat_order_detected(tmp_path, known, order):
    path = F.save(known, tmp_path / "g.pkl", "gmr_pkl", quat_order=order)
    raw = pickle.loads(path.read_bytes())
    assert F.detect_quat_order(raw["root_rot"], raw["root_pos"][:, 2]) == order
    assert_same(F.load(path), known)


def test_gmr_quat_order_ambiguous_refused(tmp_path, kin):
    """At heading ~0 a pure-yaw xyzw quaternion (0,0,s,c) read as wxyz is a 180 deg yaw: upright
    either way, so the loader refuses and asks for quat_order; the override works."""
    clip = make_clip(kin, yaw0=0.0, T=6)
    clip = from_root_and_joints(clip.fps, clip.root_pos, np.tile([1.0, 0, 0, 0], (6, 1)), clip.joint_pos, kin)
    path = F.save(clip, tmp_path / "amb.pkl", "gmr_pkl")
    with pytest.raises(ClipError, match=r"amb\.pkl.*'root_rot'.*ambiguous.*quat_order"):
        F.load(path)
    assert_same(F.load(path, quat_order="xyzw"), clip)


def test_gmr_no_standing_frames_refused(tmp_path, known):
    path = F.save(known, tmp_path / "low.pkl", "gmr_pkl")
    d = pickle.loads(path.read_bytes())
    d["root_pos"][:, 2] = 0.2
    path.write_bytes(pickle.dumps(d))
    with pytest.raises(ClipError, match="no standing frames"):
        F.load(path)


# --- bad files -------------------------------------------------------------------------------
def test_lafan_wrong_joint_count(tmp_path, known):
    path = F.save(known, tmp_path / "l.csv", "lafan_csv")
    a = np.loadtxt(path, delimiter=",")[:, :-6]
    np.savetxt(tmp_path / "short.csv", a, delimiter=",")
    with pytest.raises(ClipError, match=r"short\.csv.*'columns'.*30 columns.*23 joints"):
        F.load(tmp_path / "short.csv")


def test_lafan_nan(tmp_path, known):
    a = np.loadtxt(F.save(known, tmp_path / "l.csv", "lafan_csv"), delimiter=",")
    a[5, 12] = np.nan
    np.savetxt(tmp_path / "nan.csv", a, delimiter=",")
    with pytest.raises(ClipError, match=r"nan\.csv.*'joint_pos.*NaN.*frame 5"):
        F.load(tmp_path / "nan.csv")


def test_bones_missing_joint_column(tmp_path, known):
    path = F.save(known, tmp_path / "b.csv", "bones_csv")
    rows = list(csv.reader(open(path)))
    i = rows[0].index("right_elbow_dof")
    with open(tmp_path / "b2.csv", "w", newline="") as fh:
        csv.writer(fh).writerows([r[:i] + r[i + 1:] for r in rows])
    with pytest.raises(ClipError, match=r"b2\.csv.*'right_elbow_joint' not in the header.*28 of 29"):
        F.load(tmp_path / "b2.csv")


def test_unknown_formats(tmp_path):
    (tmp_path / "x.bin").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ClipError, match=r"x\.bin.*unknown format"):
        F.load(tmp_path / "x.bin")
    (tmp_path / "x.txt").write_text("hello world\n")
    with pytest.raises(ClipError, match=r"x\.txt.*unknown format"):
        F.load(tmp_path / "x.txt")
    np.savez(tmp_path / "x.npz", foo=np.zeros(3))
    with pytest.raises(ClipError, match=r"x\.npz.*unknown format.*joint_pos"):
        F.load(tmp_path / "x.npz")
    pickle.dump([1, 2, 3], open(tmp_path / "x.pkl", "wb"))
    with pytest.raises(ClipError, match=r"x\.pkl.*unknown format"):
        F.load(tmp_path / "x.pkl")
    with pytest.raises(ClipError, match="no such file"):
        F.load(tmp_path / "missing.npz")


@pytest.mark.parametrize("fps", ["fast", -30, [30, 60], float("nan")])
def test_gmr_bad_fps(tmp_path, known, fps):
    path = F.save(known, tmp_path / "g.pkl", "gmr_pkl")
    d = pickle.loads(path.read_bytes())
    d["fps"] = fps
    (tmp_path / "badfps.pkl").write_bytes(pickle.dumps(d))
    with pytest.raises(ClipError, match=r"badfps\.pkl.*'fps'"):
        F.load(tmp_path / "badfps.pkl")


def test_gmr_wrong_dof_count_and_nan(tmp_path, known):
    path = F.save(known, tmp_path / "g.pkl", "gmr_pkl")
    d = pickle.loads(path.read_bytes())
    d2 = dict(d, dof_pos=d["dof_pos"][:, :23])
    (tmp_path / "dof23.pkl").write_bytes(pickle.dumps(d2))
    with pytest.raises(ClipError, match=r"dof23\.pkl.*'dof_pos'.*expected 29 joints"):
        F.load(tmp_path / "dof23.pkl")
    d3 = dict(d, root_pos=d["root_pos"].copy())
    d3["root_pos"][3, 1] = np.inf
    (tmp_path / "inf.pkl").write_bytes(pickle.dumps(d3))
    with pytest.raises(ClipError, match=r"inf\.pkl.*'root_pos'.*NaN/inf.*frame 3"):
        F.load(tmp_path / "inf.pkl")


def test_pickle_refuses_code(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    (tmp_path / "evil.pkl").write_bytes(pickle.dumps({"fps": 30, "x": Evil()}))
    with pytest.raises(ClipError, match=r"evil\.pkl.*refusing"):
        F.load(tmp_path / "evil.pkl")


def test_holosoma_bad_fields(tmp_path, known):
    path = F.save(known, tmp_path / "h.npz", "holosoma")
    d = dict(np.load(path))
    np.savez(tmp_path / "fps2.npz", **dict(d, fps=np.array([50, 60])))
    with pytest.raises(ClipError, match=r"fps2\.npz.*'fps'"):
        F.load(tmp_path / "fps2.npz")
    np.savez(tmp_path / "names.npz", **dict(d, joint_names=d["joint_names"][:28], joint_pos=d["joint_pos"][:, :35]))
    with pytest.raises(ClipError, match=r"names\.npz.*'joint_pos'.*\[T, 36\]"):
        F.load(tmp_path / "names.npz")
    bp = d["body_pos_w"].copy()
    bp[:, 1] += 0.05  # pelvis off by 5 cm: not this robot model
    np.savez(tmp_path / "model.npz", **dict(d, body_pos_w=bp))
    with pytest.raises(ClipError, match=r"model\.npz.*'body_pos_w' \(pelvis\)"):
        F.load(tmp_path / "model.npz")


def test_transform_clip_moves_bodies(known, kin):
    moved = F.transform_clip(known, yaw=np.pi / 2, offset=(1.0, 0, 0), kin=kin)
    p = known.body_pos_w[3, 7]
    np.testing.assert_allclose(moved.body_pos_w[3, 7], [1.0 - p[1], p[0], p[2]], atol=1e-9)


def test_resample_keeps_the_motion_and_rebuilds_the_bodies():
    import numpy as np
    import pytest as _pytest

    from handoff_tools.motion.clip import ClipError, resample
    from handoff_tools.motion.synth import synth

    clip = synth("squat")                                 # 50 fps
    slow = resample(clip, 30.0)
    back = resample(slow, 50.0)
    assert slow.fps == 30.0 and abs((slow.num_frames - 1) / 30.0 - (clip.num_frames - 1) / 50.0) < 1 / 30.0
    n = min(back.num_frames, clip.num_frames)
    assert np.abs(back.joint_pos[:n] - clip.joint_pos[:n]).max() < 0.02       # a smooth squat survives
    assert np.allclose(np.linalg.norm(slow.root_quat, axis=1), 1.0)
    assert resample(clip, 50.0) is clip
    with _pytest.raises(ClipError, match="positive frame rate"):
        resample(clip, 0.0)
