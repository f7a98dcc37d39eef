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


def _wrists_in_pelvis(model, qpos):
    import mujoco
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    pel = model.body("pelvis").id
    R, p = d.xmat[pel].reshape(3, 3), d.xpos[pel]
    return [R.T @ (d.xpos[model.body(b).id] - p) for b in ("left_wrist_yaw_link", "right_wrist_yaw_link")]


def test_reaches_fk_sampled_targets_within_2cm(ik_setup):
    """Base fixed: wrist targets = FK of random arm configurations (both arms, uniform in
    the central half of every arm joint's range, so inside the limits) are reached within
    2 cm in 50 calls (1 s at 50 Hz) from the ready pose. (Uniform over the full ranges,
    ~3% of the configurations -- arm wrapped behind the back or overhead -- are only
    reachable through a joint limit the local IK stops at.)"""
    model, names, q, DiffIKArms = ik_setup
    ik = DiffIKArms(model, names)
    jid = [model.joint(names[i]).id for i in ik.arm_motor_indices]
    lo, hi = model.jnt_range[jid, 0], model.jnt_range[jid, 1]
    mid, half = (lo + hi) / 2, (hi - lo) / 4
    rng = np.random.default_rng(7)
    worst = []
    for _ in range(20):
        qpos = model.qpos0.copy()
        qpos[ik.motor_qadr] = q
        qpos[ik.arm_qadr] = rng.uniform(mid - half, mid + half)
        left, right = _wrists_in_pelvis(model, qpos)
        ik.reset(q)
        frozen = ik.frozen_q()
        ik.set_targets(left, right)
        for _ in range(50):
            ik.step(q)
        np.testing.assert_array_equal(ik.frozen_q(), frozen)
        worst.append(float(ik.errors().max()))
    assert max(worst) < 0.02, worst
    assert ik.stats["infeasible"] == 0


def test_out_of_reach_target_stops_at_the_closest_point(ik_setup):
    """(0.25, 0.2, -0.1) for the left wrist is 0.475 m from the shoulder, beyond the arm's
    ~0.384 m reach: the IK's 9.5 cm residual is the true minimum distance (a multi-start
    bounded minimisation of the same distance over the 7 arm joints does no better)."""
    from scipy.optimize import minimize

    model, names, q, DiffIKArms = ik_setup
    ik = DiffIKArms(model, names)
    target = np.array([0.25, 0.2, -0.1])
    ik.reset(q)
    ik.set_targets(target, target * [1, -1, 1])
    for _ in range(50):
        ik.step(q)
    err = float(ik.errors()[0])
    left = ik.arm_qadr[:7]
    jid = [model.joint(names[i]).id for i in ik.arm_motor_indices[:7]]
    bounds = list(zip(model.jnt_range[jid, 0], model.jnt_range[jid, 1]))
    base = ik.configuration.q.copy()

    def dist(x):
        qpos = base.copy()
        qpos[left] = x
        return float(np.linalg.norm(_wrists_in_pelvis(model, qpos)[0] - target))

    rng = np.random.default_rng(0)
    starts = [base[left]] + [rng.uniform(*np.array(bounds).T) for _ in range(5)]
    best = min(minimize(dist, x0, bounds=bounds, method="L-BFGS-B").fun for x0 in starts)
    assert 0.05 < err < best + 0.002, (err, best)
