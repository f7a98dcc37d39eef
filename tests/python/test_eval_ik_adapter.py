"""The differential-IK arm head alone, base fixed (no physics)."""
import numpy as np
import pytest

from conftest import REPO_ROOT

SCENE = REPO_ROOT / "build" / "scene" / "g1_scene.xml"


@pytest.fixture(scope="module")
def ik_setup():
    mujoco = pytest.importorskip("mujoco")
    pytest.importorskip("mink")
    from handoff_tools.eval.episode import ensure_scene
    from handoff_tools.eval.ik_adapter import DiffIKArms
    from handoff_tools.robot.config import load_robot

    model = mujoco.MjModel.from_xml_path(str(ensure_scene()))
    names = [j.name for j in load_robot(REPO_ROOT / "config" / "robots" / "g1_29dof.yaml").joints]
    default = np.array([j.default_pos for j in load_robot(REPO_ROOT / "config" / "robots" / "g1_29dof.yaml").joints])
    return model, names, default, DiffIKArms


def _fk_target(model, names, q, ik, arm_offset):
    """Wrist positions of an arm pose: reachable by construction."""
    import mujoco
    d = mujoco.MjData(model)
    qpos = model.qpos0.copy()
    qpos[ik.motor_qadr] = q
    qpos[ik.arm_qadr] = ik.ready + arm_offset
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    pel = model.body("pelvis").id
    R, p = d.xmat[pel].reshape(3, 3), d.xpos[pel]
    return [tuple(R.T @ (d.xpos[model.body(b).id] - p)) for b in ("left_wrist_yaw_link", "right_wrist_yaw_link")]


@pytest.mark.parametrize("left", [(0.30, 0.25, 0.10), (0.20, 0.30, 0.25), "fk"])
def test_reaches_reachable_targets_and_freezes_the_rest(ik_setup, left):
    model, names, q, DiffIKArms = ik_setup
    ik = DiffIKArms(model, names)
    assert len(ik.arm_motor_indices) == 14
    ik.reset(q)
    frozen = ik.frozen_q()
    if left == "fk":
        offset = np.tile([-0.6, 0.2, 0.1, -0.3, 0.2, 0.1, 0.0], 2)
        left, right = _fk_target(model, names, q, ik, offset)
    else:
        right = (left[0], -left[1], left[2])
    ik.set_targets(left, right)
    for _ in range(25):                   # 0.5 s of 50 Hz calls
        arm = ik.step(q)
        np.testing.assert_array_equal(ik.frozen_q(), frozen)   # non-arm DoFs never move
    assert np.all(ik.errors() < 0.005), ik.errors()
    jid = [model.joint(names[i]).id for i in ik.arm_motor_indices]
    lo, hi = model.jnt_range[jid, 0], model.jnt_range[jid, 1]
    assert np.all(arm >= lo - 1e-6) and np.all(arm <= hi + 1e-6)
    assert ik.stats["infeasible"] == 0


def test_unreachable_target_holds_a_finite_pose_and_lowpass_lags(ik_setup):
    model, names, q, DiffIKArms = ik_setup
    from handoff_tools.eval.ik_adapter import IKConfig
    ik = DiffIKArms(model, names)
    ik.reset(q)
    ik.set_targets((0.9, 0.2, 0.0), (0.9, -0.2, 0.0))
    for _ in range(10):
        arm = ik.step(q)
    assert np.all(np.isfinite(arm))
    slow = DiffIKArms(model, names, IKConfig(lowpass_tau_s=0.2))
    fast = DiffIKArms(model, names)
    for a in (slow, fast):
        a.reset(q)
        a.set_targets((0.3, 0.25, 0.1), (0.3, -0.25, 0.1))
    s, f = slow.step(q), fast.step(q)
    assert np.linalg.norm(s - slow.ready) < np.linalg.norm(f - fast.ready)
