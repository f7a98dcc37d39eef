"""Deploy-time CoP filter (C++, through the bindings) against Pinocchio and the offline
Python implementation; property tests with hypothesis."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handoff_tools.motion.cop_filter import CopFilter as PyCopFilter, CopFilterConfig as PyConfig
from handoff_tools.motion.kinematics import default_kinematics

rt = pytest.importorskip("handoff_tools._runtime")
if not hasattr(rt, "CopFilter"):
    pytest.skip("_runtime built without the CoP filter", allow_module_level=True)

DT = 0.02


@pytest.fixture(scope="module")
def kin():
    return default_kinematics()


def make_filter(kin, **overrides):
    cfg = rt.CopFilterConfig()
    for k, v in overrides.items():
        setattr(cfg, k, v)
    f = rt.CopFilter()
    f.configure(str(kin.mjcf), kin.joint_names, cfg)
    return f


@pytest.fixture(scope="module")
def filt(kin):
    return make_filter(kin)


@pytest.fixture(scope="module")
def squat_state(kin):
    """A deep-squat frame close to the heel margin (h just above h_tgt), from the synth clip."""
    from handoff_tools.motion.synth import synth

    c = synth("squat", kin=kin)
    pyf = PyCopFilter(PyConfig(), kin)
    h = pyf.clip_h(c)
    t = int(np.argmin(np.abs(h - 0.035)))
    return c.joint_pos[t].copy(), c.root_quat[t].copy()


def random_state(kin, rng, spread=0.25):
    j = np.clip(kin.default_pose + rng.uniform(-spread, spread, 29), kin.pos_limits[:, 0], kin.pos_limits[:, 1])
    quat = np.array([1.0, *rng.normal(0, 0.1, 3)])
    return j, quat / np.linalg.norm(quat)


def test_com_and_jacobians_match_pinocchio(kin, filt):
    rng = np.random.default_rng(10)
    pyf = PyCopFilter(PyConfig(), kin)
    for _ in range(20):
        j, quat = random_state(kin, rng, 0.6)
        filt.evaluate(j, quat)
        q = kin.q_pin(np.zeros(3), quat, j)
        K = kin.frame(q, jacobians=True)
        np.testing.assert_allclose(filt.com, K.com, atol=1e-6)
        np.testing.assert_allclose(filt.com_jacobian_joints, K.J_com[:, kin.v_idx], atol=1e-6)
        np.testing.assert_allclose(filt.contact_consistent_jacobian, kin.contact_consistent_com_jacobian(K), atol=1e-6)
        np.testing.assert_allclose(filt.corners, K.corners, atol=1e-9)
        h, g, _ = pyf.h(q)
        assert filt.h == pytest.approx(h, abs=1e-9)
        np.testing.assert_allclose(filt.grad_h, g, atol=1e-12)


def test_identity_when_safe_and_when_disabled(kin, filt):
    j = kin.default_pose.copy()
    quat = np.array([1.0, 0, 0, 0])
    target = j + 0.01 * np.sin(np.arange(29))
    out, r = filt.apply(j, np.zeros(29), quat, np.zeros(3), target)
    assert r.gate == rt.CopGate.ACTIVE and r.h > 0.02 and not r.corrected
    assert np.array_equal(out, target)
    off = make_filter(kin, enabled=False)
    out, r = off.apply(j, np.zeros(29), quat, np.zeros(3), j - 1.0)
    assert r.gate == rt.CopGate.DISABLED and np.array_equal(out, j - 1.0)


def test_gate(kin, filt):
    j = kin.default_pose.copy()
    quat = np.array([1.0, 0, 0, 0])
    _, r = filt.apply(j, np.zeros(29), quat, np.array([0, 0, 2.0]), j)
    assert r.gate == rt.CopGate.MOVING
    lifted = j.copy()
    lifted[kin.joint_names.index("left_knee_joint")] += 0.6   # one foot up and tilted
    _, r = filt.apply(lifted, np.zeros(29), quat, np.zeros(3), lifted)
    assert r.gate == rt.CopGate.FEET_NOT_LEVEL


def true_h_after(kin, j, quat, qdot, T):
    """h after moving along qdot for T seconds with the base on the feet constraint (Pinocchio)."""
    q = kin.q_pin(np.zeros(3), quat, j)
    pyf = PyCopFilter(PyConfig(), kin)
    n = 10
    for _ in range(n):
        K = kin.frame(q, jacobians=True)
        q = kin.integrate(q, kin.base_velocity_for(K, qdot) * T / n)
    return pyf.h(q)[0]


def test_prevents_a_predicted_violation(kin, filt, squat_state):
    j, quat = squat_state
    filt.evaluate(j, quat)
    assert filt.h > 0.02
    # The policy asks to sit further back: move along -grad of h in joint space.
    g = filt.grad_h @ filt.contact_consistent_jacobian[:2]
    target = j - 0.03 * g / np.linalg.norm(g)
    out, r = filt.apply(j, np.zeros(29), quat, np.zeros(3), target)
    assert r.gate == rt.CopGate.ACTIVE and r.corrected
    assert r.h_pred_raw < 0.02 <= r.h_pred + 1e-12
    T = r.lookahead
    assert true_h_after(kin, j, quat, (target - j) / DT, T) < 0.02
    assert true_h_after(kin, j, quat, (out - j) / DT, T) >= 0.02 - 2e-3
    changed = np.nonzero(out != target)[0]
    assert set(changed) <= set(filt.subspace)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.0, 0.4), step=st.floats(0.0, 0.1))
def test_property_never_lowers_predicted_margin(kin, filt, seed, spread, step):
    rng = np.random.default_rng(seed)
    j, quat = random_state(kin, rng, spread)
    target = j + rng.normal(0, step, 29)
    dq = rng.normal(0, 0.05, 29)
    out, r = filt.apply(j, dq, quat, rng.normal(0, 0.1, 3), target)
    assert r.h_pred >= r.h_pred_raw - 1e-12
    if r.gate != rt.CopGate.ACTIVE or r.h_pred_raw >= 0.02:
        assert np.array_equal(out, target)
    else:
        assert set(np.nonzero(out != target)[0]) <= set(filt.subspace)
        assert np.abs(out - target).max() <= 0.05 + 1e-12
        # Recompute the prediction independently from the Jacobian.
        filt.evaluate(j, quat)
        a = filt.grad_h @ filt.contact_consistent_jacobian[:2]
        assert r.h_pred == pytest.approx(filt.h + r.lookahead * a @ (out - j) / DT, abs=1e-9)
        if np.abs(out - target).max() < 0.05 - 1e-9:
            assert r.h_pred == pytest.approx(0.02, abs=1e-9)   # unclipped: exactly onto the boundary


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), step=st.floats(0.0, 0.08))
def test_property_squat_states_active_branch(kin, filt, squat_state, seed, step):
    """Near the heel margin the gate is open, so this exercises the correcting branch."""
    rng = np.random.default_rng(seed)
    j, quat = squat_state
    j = j.copy()
    arms = [i for i, n in enumerate(kin.joint_names) if "shoulder" in n or "elbow" in n or "wrist" in n]
    j[arms] += rng.normal(0, 0.2, len(arms))
    target = j + rng.normal(0, step, 29)
    out, r = filt.apply(j, np.zeros(29), quat, np.zeros(3), target)
    assert r.gate == rt.CopGate.ACTIVE
    assert r.h_pred >= r.h_pred_raw - 1e-12
    assert r.corrected == (r.h_pred_raw < 0.02)
    if not r.corrected:
        assert np.array_equal(out, target)


def test_payload_moves_the_filter_com_to_the_scene_models(kin):
    """With the robot YAML's payload (on by default, as in the runtime), the filter's whole-body
    CoM equals the sim scene's (python/handoff_tools/sim/scene.py adds the same masses through
    Python's mjSpec): an independent model, compared at random poses."""
    import mujoco

    from handoff_tools.eval.episode import ensure_scene
    from conftest import REPO_ROOT

    robot = rt.RobotConfig.load(str(REPO_ROOT / "config" / "robots" / "g1_29dof.yaml"))
    assert robot.payload_enabled and sum(p.mass for p in robot.payload) > 1.0
    loaded = rt.CopFilter()
    loaded.configure(str(kin.mjcf), kin.joint_names, rt.CopFilterConfig(), payload=robot.payload)
    bare = make_filter(kin)
    model = mujoco.MjModel.from_xml_path(str(ensure_scene()))
    data = mujoco.MjData(model)
    root = model.body("pelvis").id
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in kin.joint_names]
    rng = np.random.default_rng(4)
    shifts = []
    for _ in range(5):
        j, quat = random_state(kin, rng)
        data.qpos[:] = model.qpos0
        data.qpos[model.jnt_qposadr[model.body_jntadr[root]]:][:7] = [0, 0, 0, *quat]
        data.qpos[qadr] = j
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        scene_com = data.subtree_com[root].copy()      # the pelvis subtree is the whole robot
        loaded.evaluate(j, quat)
        bare.evaluate(j, quat)
        np.testing.assert_allclose(loaded.com, scene_com, atol=1e-9)   # both with the base at the origin
        shifts.append(np.linalg.norm(np.asarray(loaded.com) - np.asarray(bare.com)))
    assert min(shifts) > 1e-3                      # the payload moves the CoM measurably
