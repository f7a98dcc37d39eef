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


def test_closed_form_qp_equals_minks_assembly(ik_setup):
    """The default closed-form objective and limit box are mink's own reduced QP (H, g,
    G dq <= h restricted to the arm DoFs) at random arm poses, waist poses and targets."""
    from handoff_tools.eval.ik_adapter import IKConfig, _qp_objective

    model, names, q, DiffIKArms = ik_setup
    ik = DiffIKArms(model, names, IKConfig(objective="mink"))
    rng = np.random.default_rng(3)
    jid = [model.joint(names[i]).id for i in ik.arm_motor_indices]
    lo, hi = model.jnt_range[jid, 0], model.jnt_range[jid, 1]
    a = ik.arm_dofs
    for _ in range(10):
        q_motor = q + rng.uniform(-0.2, 0.2, q.shape)
        ik.reset(q_motor)
        qpos = ik.configuration.q.copy()
        qpos[ik.arm_qadr] = rng.uniform(lo, hi)
        ik.configuration.update(qpos)
        ik.set_targets(rng.uniform(-0.6, 0.6, 3), rng.uniform(-0.6, 0.6, 3))
        ik._retarget_orientation()
        H_ref, g_ref = _qp_objective(ik.configuration, [*ik.tasks, ik.posture], ik.cfg.solver_damping)
        H, g = ik._closed_form_objective(ik._world_errors())
        np.testing.assert_allclose(H, H_ref[np.ix_(a, a)], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(g, g_ref[a], rtol=1e-12, atol=1e-12)
        ineq = ik.limits[0].compute_qp_inequalities(ik.configuration, ik.dt)
        G, h = ineq.G[ik._limit_rows][:, a], ineq.h[ik._limit_rows]
        lb, ub = ik._closed_form_bounds()
        # Box form: the rows are +-unit vectors, so G dq <= h  <=>  lb <= dq <= ub.
        for row, bound in zip(G, h):
            (k,) = np.flatnonzero(row)
            assert abs(row[k]) == 1.0
            np.testing.assert_allclose(bound, ub[k] if row[k] > 0 else -lb[k], rtol=1e-12, atol=1e-12)


def test_closed_form_and_mink_assembly_give_the_same_arm_targets(ik_setup):
    from handoff_tools.eval.ik_adapter import IKConfig

    model, names, q, DiffIKArms = ik_setup
    heads = [DiffIKArms(model, names, IKConfig(objective=o)) for o in ("closed_form", "mink")]
    for head in heads:
        head.reset(q)
        head.set_targets((0.35, 0.2, 0.05), (0.1, -0.35, 0.3))
    for _ in range(20):
        out = [head.step(q) for head in heads]
        np.testing.assert_allclose(out[0], out[1], atol=1e-9)
    assert heads[0].stats["iterations"] == heads[1].stats["iterations"]


def _random_box_qp(rng, n):
    A = rng.normal(size=(n, n))
    H = A @ A.T + 0.1 * np.eye(n)
    g = rng.normal(scale=3.0, size=n)
    lb = -rng.uniform(0.0, 1.0, n)
    ub = rng.uniform(0.0, 1.0, n)
    return H, g, lb, ub


def test_box_qp_solver_matches_daqp_and_satisfies_kkt():
    """The compiled head's exact box-QP solver (runtime/ik/box_qp.cpp) against daqp on
    random strictly convex QPs with many active bounds, and against the KKT conditions."""
    rt = pytest.importorskip("handoff_tools._runtime")
    qpsolvers = pytest.importorskip("qpsolvers")
    rng = np.random.default_rng(11)
    active = 0
    for trial in range(200):
        n = int(rng.integers(1, 15))
        H, g, lb, ub = _random_box_qp(rng, n)
        if trial % 10 == 0:
            lb[0] = ub[0] = 0.3 * lb[0]          # a pinned variable
        x = rt.solve_box_qp(H, g, lb, ub)
        ref = qpsolvers.solve_problem(qpsolvers.Problem(H, g, lb=lb, ub=ub), solver="daqp").x
        np.testing.assert_allclose(x, ref, atol=1e-9)
        assert np.all(x >= lb) and np.all(x <= ub)
        grad = H @ x + g
        at_lo, at_hi = np.isclose(x, lb, atol=1e-12), np.isclose(x, ub, atol=1e-12)
        free = ~(at_lo | at_hi)
        assert np.all(np.abs(grad[free]) < 1e-9)
        assert np.all(grad[at_lo & ~at_hi] > -1e-9) and np.all(grad[at_hi & ~at_lo] < 1e-9)
        active += int(np.sum(~free))
    assert active > 300                          # the bounds were exercised
    assert rt.solve_box_qp(np.eye(2), np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0])) is None


def _compiled(model, names, **kw):
    from handoff_tools.eval.episode import ensure_scene
    from handoff_tools.eval.ik_adapter import CompiledIKArms, IKConfig
    return CompiledIKArms(model, names, ensure_scene(), IKConfig(**kw))


def test_compiled_head_equals_the_mink_head_on_reachable_targets(ik_setup):
    """Call by call, same arm targets and iteration counts as the mink head (default
    closed-form assembly, daqp) while the frozen joints move, for FK-sampled targets."""
    model, names, q, DiffIKArms = ik_setup
    ref, head = DiffIKArms(model, names), _compiled(model, names)
    jid = [model.joint(names[i]).id for i in ref.arm_motor_indices]
    lo, hi = model.jnt_range[jid, 0], model.jnt_range[jid, 1]
    mid, half = (lo + hi) / 2, (hi - lo) / 4
    rng = np.random.default_rng(5)
    for h in (ref, head):
        h.reset(q)
    for call in range(150):
        if call % 30 == 0:
            qpos = model.qpos0.copy()
            qpos[ref.motor_qadr] = q
            qpos[ref.arm_qadr] = rng.uniform(mid - half, mid + half)
            left, right = _wrists_in_pelvis(model, qpos)
            for h in (ref, head):
                h.set_targets(left, right)
        q_motor = q + rng.normal(0.0, 0.005, q.shape)
        np.testing.assert_allclose(head.step(q_motor), ref.step(q_motor), atol=1e-9)
    assert head.stats["iterations"] == ref.stats["iterations"]
    assert head.stats["calls"] == 150 and head.stats["infeasible"] == 0
    np.testing.assert_allclose(head.errors(), ref.errors(), atol=1e-9)


def test_compiled_head_on_unreachable_targets_stops_where_mink_does(ik_setup):
    """Out-of-reach targets: the IK slides along the reach boundary, where rounding-level QP
    differences grow (daqp vs quadprog on the same mink QP differ by ~1e-3 rad there), so the
    check is the wrist error the heads settle at, not the joint angles."""
    model, names, q, DiffIKArms = ik_setup
    rng = np.random.default_rng(0)
    ref, head = DiffIKArms(model, names), _compiled(model, names)
    for h in (ref, head):
        h.reset(q)
    for call in range(200):
        if call % 40 == 0:
            left, right = rng.uniform(-0.6, 0.6, 3), rng.uniform(-0.6, 0.6, 3)
            for h in (ref, head):
                h.set_targets(left, right)
        q_motor = q + rng.normal(0.0, 0.01, q.shape)
        head.step(q_motor), ref.step(q_motor)
        assert np.abs(head.errors() - ref.errors()).max() < 2e-3
    jid = [model.joint(names[i]).id for i in ref.arm_motor_indices]
    out = head.step(q)
    assert np.all(out >= model.jnt_range[jid, 0] - 1e-9) and np.all(out <= model.jnt_range[jid, 1] + 1e-9)


def test_compiled_head_refuses_what_it_does_not_solve(ik_setup):
    model, names, _, _ = ik_setup
    for bad in ({"reduced_qp": False}, {"solver": "quadprog"}, {"orientation_cost": 1.0}):
        with pytest.raises(ValueError, match="mink head"):
            _compiled(model, names, **bad)


def test_in_stepper_head_gives_the_mink_adapters_trial_verdicts():
    """The eval default (compiled head inside the C++ stepper) against the mink head called
    from Python each policy step, on the workspace trial: same verdicts, wrist errors within
    a few mm (the closed loop amplifies rounding-level differences over the trial)."""
    from handoff_tools.eval.episode import Episode, EpisodeConfig
    from handoff_tools.eval.ik_adapter import ik_adapter_factory
    from handoff_tools.eval.workspace import WorkspaceProtocol, workspace_trial
    proto = WorkspaceProtocol(warmup_s=0.2, settle_s=0.4, measure_s=0.4)
    eps = [Episode(EpisodeConfig(), ik_adapter_factory(backend=b)) for b in ("mink", "compiled")]
    assert eps[1].in_stepper_adapter and not eps[0].in_stepper_adapter
    for left, right in [((0.3, 0.2, 0.05), (0.3, -0.2, 0.05)), ((0.6, 0.6, -0.6), (0.6, -0.6, -0.6))]:
        want, got = (workspace_trial(ep, "t", "discovery", 0, left, right, proto) for ep in eps)
        assert got["feasible"] == want["feasible"] and got["fell"] == want["fell"]
        for k in ("max_err_l", "max_err_r", "mean_err_l", "mean_err_r", "drift"):
            if not np.isnan(want[k]):
                assert abs(got[k] - want[k]) < 5e-3, (k, got[k], want[k])
    assert eps[1].adapter.stats["calls"] > 0 and eps[1].adapter.stats["infeasible"] == 0
