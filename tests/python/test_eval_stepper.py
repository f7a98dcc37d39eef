"""The C++ episode stepper (`_runtime.EpisodeStepper`, default) against the Python tick loop."""
import numpy as np
import pytest

pytest.importorskip("mujoco")
rt = pytest.importorskip("handoff_tools._runtime")
if not hasattr(rt, "EpisodeStepper"):
    pytest.skip("bindings built without the sim bridge", allow_module_level=True)

FIELDS = ("t", "base_pos", "base_quat", "twist", "wrist_left", "wrist_right")


def _walk(cpp, adapter=True, **kw):
    from handoff_tools.eval.episode import Episode, EpisodeConfig
    from handoff_tools.eval.ik_adapter import ik_adapter_factory
    ep = Episode(EpisodeConfig(cpp_stepper=cpp, **kw), ik_adapter_factory() if adapter else None)
    ep.stand_up()
    ep.set_command([0.4, 0.0, 0.2])
    return ep, ep.run(0.6, command_at=lambda t: [0.4, 0.0, 0.2 if t < 0.3 else -0.2])


@pytest.mark.parametrize("adapter", [True, False])
def test_cpp_stepper_reproduces_python_trajectory(adapter):
    """Same physics, same controller, same adapter timing: equal up to float rounding
    (the band force is summed in a different order in numpy and C++)."""
    ep_py, a = _walk(False, adapter)
    ep_cpp, b = _walk(True, adapter)
    assert ep_py.policy_start_tick == ep_cpp.policy_start_tick
    for f in FIELDS:
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=0, atol=1e-9, err_msg=f)
    np.testing.assert_array_equal(a.mode, b.mode)
    assert not ep_cpp.band and not ep_cpp.stepper.band
    assert np.all(ep_cpp.xfrc_applied == 0.0)


def test_cpp_stepper_is_deterministic():
    _, a = _walk(True)
    _, b = _walk(True)
    for f in FIELDS + ("mode",):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_cpp_stepper_reproduces_trial_verdicts():
    import math
    from handoff_tools.eval.episode import Episode, EpisodeConfig
    from handoff_tools.eval.ik_adapter import ik_adapter_factory
    from handoff_tools.eval.workspace import WorkspaceProtocol, workspace_trial
    proto = WorkspaceProtocol(warmup_s=0.2, settle_s=0.4, measure_s=0.4)
    eps = [Episode(EpisodeConfig(cpp_stepper=c), ik_adapter_factory()) for c in (False, True)]
    for left, right in [((0.3, 0.2, 0.05), (0.3, -0.2, 0.05)), ((0.6, 0.6, -0.6), (0.6, -0.6, -0.6)),
                        ((0.25, 0.25, 0.1), (0.25, -0.25, 0.1))]:
        want, got = (workspace_trial(ep, "t", "discovery", 0, left, right, proto) for ep in eps)
        assert got.keys() == want.keys()
        for k, w in want.items():
            g = got[k]
            if isinstance(w, float):
                assert (math.isnan(w) and math.isnan(g)) or abs(g - w) < 1e-9, (k, g, w)
            else:
                assert g == w, (k, g, w)


def test_bridge_levelling_band_changes_the_stand_up():
    """With the bridge's levelling torque (MujocoSim defaults) the C++ path is the bridge's
    physics and no longer the Python loop's: documented, not the eval default."""
    _, a = _walk(True, adapter=False)
    _, b = _walk(True, adapter=False, band_level_stiffness=300.0, band_level_damping=30.0)
    assert np.abs(a.base_pos - b.base_pos).max() > 1e-4


def test_cpp_stepper_throughput_replays_in_bare_mujoco():
    from handoff_tools.eval.throughput import measure_throughput
    r = measure_throughput(seconds=1.0)
    assert r["stepper"] == "cpp" and r["same_trajectory"]


def test_throughput_in_concurrent_processes_replays_the_same_trajectory():
    """`handoff eval throughput --workers 2`: both processes time episode and raw replay
    together; the raw replay (mujoco.rollout, in C) follows each episode bit for bit."""
    from handoff_tools.eval.throughput import measure_throughput_parallel
    r = measure_throughput_parallel(seconds=0.5, adapter="ik", workers=2)
    assert r["workers"] == 2 and len(r["per_process"]) == 2 and r["same_trajectory"]
    assert r["ratio"] > 0 and r["raw_sim_s_per_wall_s"] > 0
