import numpy as np
import pytest

from handoff_tools.eval import metrics


def test_hull_volume_of_unit_cube_and_tetrahedron():
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    assert metrics.hull_volume(cube) == pytest.approx(1.0)
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    assert metrics.hull_volume(tet) == pytest.approx(1.0 / 6.0)


def test_hull_volume_of_sampled_ball_approaches_sphere():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(20000, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    assert metrics.hull_volume(0.5 * p) == pytest.approx(4 / 3 * np.pi * 0.125, rel=1e-2)


def test_hull_volume_degenerate_is_zero():
    assert metrics.hull_volume(np.zeros((3, 3))) == 0.0
    plane = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 0]], float)
    assert metrics.hull_volume(plane) == 0.0


def test_feasibility_rule():
    ok = np.full(200, 0.10)
    assert metrics.trial_feasible(ok, ok, fell=False, drift=0.1)
    one_spike = ok.copy()
    one_spike[57] = 0.151
    assert not metrics.trial_feasible(one_spike, ok, fell=False, drift=0.1)
    assert not metrics.trial_feasible(ok, one_spike, fell=False, drift=0.1)
    assert not metrics.trial_feasible(ok, ok, fell=True, drift=0.1)
    assert not metrics.trial_feasible(np.array([]), ok, fell=False, drift=0.0)


def test_drift_rule():
    xy = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.1], [0.05, 0.0]])
    assert metrics.horizontal_drift(xy, xy[0]) == pytest.approx(np.hypot(0.2, 0.1))
    ok = np.full(5, 0.05)
    assert metrics.trial_feasible(ok, ok, False, 0.249)
    assert not metrics.trial_feasible(ok, ok, False, 0.25)


def test_forward_half_restriction():
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    extra = np.array([[0, -1, -1], [0, -1, 1], [0, 1, -1], [0, 1, 1]], float)
    pts = np.vstack([cube, extra])
    feasible = np.ones(len(pts), bool)
    score = metrics.robust_workspace(pts, feasible)
    # Forward half of the [-1,1]^3 cube is a 1 x 2 x 2 box.
    assert score.hull_vol_m3 == pytest.approx(4.0)
    assert score.trials == 8
    assert score.feasible_frac == 1.0
    feasible[pts[:, 0] > 0] = False  # only the x = 0 face stays feasible: flat hull
    score = metrics.robust_workspace(pts, feasible)
    assert score.feasible_frac == pytest.approx(0.5)
    assert score.robust_ws_m3 == 0.0


def test_velocity_mae_and_yaw_frame():
    cmd = np.linspace(-1, 1, 20)
    assert metrics.velocity_mae(cmd, cmd + 0.1) == pytest.approx(0.1)
    assert metrics.velocity_mae(cmd, cmd * 0.5) == pytest.approx(np.mean(np.abs(cmd)) * 0.5)
    # Walking along world +y while facing +y (yaw 90 deg) is body +x.
    tw = metrics.yaw_frame_twist(np.array([[0.0, 0.5, 0.0]]), np.array([np.pi / 2]), np.array([0.2]))
    np.testing.assert_allclose(tw, [[0.5, 0.0, 0.2]], atol=1e-12)
    with pytest.raises(ValueError):
        metrics.velocity_mae(np.zeros(3), np.zeros(4))


def test_velocity_mae_on_synthetic_data():
    cmd = np.linspace(-1, 1, 20)
    assert metrics.velocity_mae(cmd, cmd) == 0.0
    assert metrics.velocity_mae(cmd, 0.9 * cmd) == pytest.approx(0.1 * np.mean(np.abs(cmd)))
    with pytest.raises(ValueError):
        metrics.velocity_mae(cmd, cmd[:-1])


def test_yaw_frame_twist_rotates_world_velocity():
    tw = metrics.yaw_frame_twist(np.array([[0.0, 1.0, 0.0]]), np.array([np.pi / 2]), np.array([0.3]))
    np.testing.assert_allclose(tw, [[1.0, 0.0, 0.3]], atol=1e-12)


def test_time_mean_velocity_error_by_hand():
    # cmd 0.5; v(t) = 0.3, 0.7, 0.5, 0.9: |dv| = 0.2, 0.2, 0.0, 0.4 -> E_t = 0.2,
    # while the window mean 0.6 is only 0.1 off the command.
    v = np.array([0.3, 0.7, 0.5, 0.9])
    assert metrics.time_mean_abs_error(0.5, v) == pytest.approx(0.2)
    assert metrics.velocity_mae([0.5], [v.mean()]) == pytest.approx(0.1)
    # A trace that never crosses the command: both forms agree.
    assert metrics.time_mean_abs_error(1.0, [0.2, 0.4, 0.6]) == pytest.approx(0.6)
    with pytest.raises(ValueError):
        metrics.time_mean_abs_error(0.0, [])


def test_hull_of_too_few_or_flat_points_is_zero_with_a_reason():
    for pts, words in ((np.zeros((0, 3)), "0 points"), (np.eye(3), "3 points"),
                       (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float), "plane")):
        h = metrics.convex_hull(pts)
        assert h.volume == 0.0 and h.hull is None and words in h.reason
        assert not h.contains(np.zeros((2, 3))).any()
        with pytest.raises(ValueError, match="no hull"):
            metrics.sample_in_hull(h, 3, np.random.default_rng(0))
    assert metrics.convex_hull(np.vstack([np.eye(3), np.zeros(3)])).reason is None


def test_samples_in_a_hull_are_inside_uniform_and_prefix_stable():
    tet = metrics.convex_hull(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float))
    pts = metrics.sample_in_hull(tet, 4000, np.random.default_rng(1))
    assert pts.shape == (4000, 3) and np.all(pts >= 0) and np.all(pts.sum(axis=1) <= 1 + 1e-12)
    np.testing.assert_allclose(pts.mean(axis=0), [0.25, 0.25, 0.25], atol=0.01)   # the centroid
    few = metrics.sample_in_hull(tet, 10, np.random.default_rng(1))
    np.testing.assert_array_equal(few, pts[:10])
    kept = metrics.sample_in_hull(tet, 50, np.random.default_rng(1), accept=lambda p: p[:, 0] < 0.1)
    assert np.all(kept[:, 0] < 0.1)
