"""geometry.py against MuJoCo's own quaternion routines; paths.py as the one place the
repository layout is written down."""

import math
import subprocess

import numpy as np
import pytest

from conftest import REPO_ROOT
from handoff_tools import geometry as G

mujoco = pytest.importorskip("mujoco")


def _quats(n=200, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _mj_mat(q):
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.ascontiguousarray(q, dtype=float))
    return m.reshape(3, 3)


def _mj_mul(a, b):
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.ascontiguousarray(a, dtype=float), np.ascontiguousarray(b, dtype=float))
    return out


def test_quat_to_matrix_matches_mujoco_one_and_batched():
    qs = _quats()
    ref = np.array([_mj_mat(q) for q in qs])
    np.testing.assert_allclose(G.quat_to_matrix(qs), ref, atol=1e-12)
    np.testing.assert_allclose(G.quat_to_matrix(qs, normalize=False), ref, atol=1e-12)
    for q, r in zip(qs[:10], ref[:10]):
        np.testing.assert_allclose(G.quat_to_matrix(q), r, atol=1e-12)
    # a batch of any leading shape keeps it
    assert G.quat_to_matrix(qs.reshape(20, 10, 4)).shape == (20, 10, 3, 3)


def test_quat_to_matrix_normalises_an_off_unit_quaternion():
    q = _quats(1)[0]
    np.testing.assert_allclose(G.quat_to_matrix(3.0 * q), _mj_mat(q), atol=1e-12)


def test_quat_mul_and_conj_match_mujoco():
    a, b = _quats(50, 1), _quats(50, 2)
    ref = np.array([_mj_mul(x, y) for x, y in zip(a, b)])
    np.testing.assert_allclose(G.quat_mul(a, b), ref, atol=1e-12)
    np.testing.assert_allclose(G.quat_mul(a[0], b[0]), ref[0], atol=1e-12)
    neg = np.zeros(4)
    for q in a[:10]:
        mujoco.mju_negQuat(neg, q)
        np.testing.assert_allclose(G.quat_conj(q), neg, atol=0)
    np.testing.assert_allclose(G.quat_mul(a, G.quat_conj(a)), np.tile([1.0, 0, 0, 0], (50, 1)), atol=1e-12)


@pytest.mark.parametrize("angle", [-3.0, -0.7, 0.0, 0.4, 2.9])
def test_axis_quats_match_mujoco(angle):
    ref = np.zeros(4)
    mujoco.mju_axisAngle2Quat(ref, np.array([0.0, 0.0, 1.0]), angle)
    np.testing.assert_allclose(G.yaw_quat(angle), ref, atol=1e-12)
    mujoco.mju_axisAngle2Quat(ref, np.array([0.0, 1.0, 0.0]), angle)
    np.testing.assert_allclose(G.pitch_quat(angle), ref, atol=1e-12)


def test_yaw_from_quat_and_matrix_match_the_body_x_axis_heading():
    for q in _quats(100, 3):
        r = _mj_mat(q)
        heading = math.atan2(r[1, 0], r[0, 0])
        assert G.yaw_from_quat(q) == pytest.approx(heading, abs=1e-12)
        assert G.yaw_from_matrix(r) == pytest.approx(heading, abs=1e-12)
    # a pure yaw comes back as itself
    for yaw in (-3.0, -1.0, 0.0, 0.5, 3.1):
        assert G.yaw_from_quat(G.yaw_quat(yaw)) == pytest.approx(yaw, abs=1e-12)


def test_tilt_and_yaw():
    for q in _quats(100, 4):
        r = _mj_mat(q)
        tilt, yaw = G.tilt_and_yaw(q)
        assert tilt == pytest.approx(math.acos(np.clip(r[2, 2], -1, 1)), abs=1e-9)
        assert yaw == pytest.approx(math.atan2(r[1, 0], r[0, 0]), abs=1e-12)
    ref = np.zeros(4)
    mujoco.mju_axisAngle2Quat(ref, np.array([1.0, 0.0, 0.0]), 0.3)
    assert G.tilt_and_yaw(ref) == pytest.approx((0.3, 0.0), abs=1e-12)


def test_the_old_call_sites_use_the_one_set():
    from handoff_tools.motion import formats
    from handoff_tools.policy import observation
    from handoff_tools.sim import report

    q = _quats(1, 5)[0]
    np.testing.assert_array_equal(observation.quat_to_matrix(q), G.quat_to_matrix(q))
    assert formats.quat_to_matrix is G.quat_to_matrix and report.tilt_and_yaw is G.tilt_and_yaw
    with pytest.raises(ValueError, match="not a usable quaternion"):
        observation.quat_to_matrix(np.zeros(4))


def _grep(pattern):
    out = subprocess.run(["grep", "-rnE", pattern, "python", "training", "--include=*.py"], cwd=REPO_ROOT,
                         capture_output=True, text=True).stdout
    return sorted(line.split(":")[0] for line in out.splitlines())


def test_repo_root_and_the_rotation_formula_are_written_once():
    assert _grep(r"^REPO_ROOT =") == ["python/handoff_tools/paths.py"]
    # the numpy rotation matrix (training's torch twins work on tensors)
    assert [p for p in _grep(r"1 - 2 \* \(y \* y \+ z \* z\), 2 \* \(x \* y - w \* z\)")
            if p.startswith("python/")] == ["python/handoff_tools/geometry.py"]


def test_paths():
    from handoff_tools import CONFIG_DIR, REPO_ROOT as PKG_ROOT
    from handoff_tools import paths

    assert paths.REPO_ROOT == PKG_ROOT == REPO_ROOT and paths.CONFIG_DIR == CONFIG_DIR
    for p in (paths.ROBOT_YAML, paths.STUDENT_TEMPLATE, paths.SIM_RUNTIME_YAML):
        assert p.is_file(), p
    assert paths.POLICY_DIR.is_dir() and paths.RUNTIME_CONFIG_DIR.is_dir()
