"""In-process episodes: determinism and the stand-up/band sequence."""
import numpy as np
import pytest

pytest.importorskip("mujoco")
rt = pytest.importorskip("handoff_tools._runtime")

from handoff_tools.run_protocol import POLICY_MODE  # noqa: E402  (needs the bindings)


def _short_episode(adapter=None):
    from handoff_tools.eval.episode import Episode
    ep = Episode(adapter_factory=adapter)
    ep.stand_up()
    ep.set_command([0.4, 0.0, 0.2])
    return ep, ep.run(0.6)


def test_episode_is_deterministic_and_releases_the_band():
    from handoff_tools.eval.ik_adapter import ik_adapter_factory
    ep1, a = _short_episode(ik_adapter_factory())
    ep2, b = _short_episode(ik_adapter_factory())
    for field in ("t", "base_pos", "base_quat", "twist", "wrist_left", "wrist_right", "mode"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not ep1.band and ep1.policy_start_tick is not None
    assert np.all(ep1.xfrc_applied == 0.0)
    assert not a.fell and np.all(a.mode == POLICY_MODE)   # POLICY throughout
    # Pelvis-frame wrists near the contract's default wrist command at the start.
    np.testing.assert_allclose(a.wrist_left[0], ep1.hold[4:7], atol=0.08)


def test_episode_matches_raw_mujoco_replay():
    """The loop is MuJoCo + controller only: replaying its torques/band forces in bare
    MuJoCo gives the identical trajectory."""
    from handoff_tools.eval.throughput import measure_throughput
    r = measure_throughput(seconds=1.0)
    assert r["same_trajectory"]
    assert r["episode_steps_per_s"] > 0 and r["raw_steps_per_s"] > 0


def test_reused_controller_gives_bit_identical_trials():
    """One configured Controller per worker, re-initialised by activate(): a trial run
    after other trials (one far-target trial that ends early, one walking) is
    bit-identical to the same trial on a freshly configured controller."""
    import math
    from handoff_tools.eval.episode import Episode, EpisodeConfig
    from handoff_tools.eval.ik_adapter import ik_adapter_factory
    from handoff_tools.eval.workspace import WorkspaceProtocol, workspace_trial

    proto = WorkspaceProtocol(warmup_s=0.2, settle_s=0.4, measure_s=0.4)
    trial = ("t", "discovery", 0, (0.3, 0.2, 0.05), (0.3, -0.2, 0.05), proto)
    reused = Episode(adapter_factory=ik_adapter_factory())
    workspace_trial(reused, "far", "discovery", 1, (0.6, 0.6, -0.6), (0.6, -0.6, -0.6), proto)
    reused.stand_up()                          # a walking episode, left in POLICY
    reused.set_command([0.6, 0.0, 0.3])
    reused.run(0.3, record=False)
    controller = reused.ctl
    got = workspace_trial(reused, *trial)
    assert reused.ctl is controller            # really reused
    fresh = Episode(EpisodeConfig(reuse_controller=False), adapter_factory=ik_adapter_factory())
    want = workspace_trial(fresh, *trial)
    assert got.keys() == want.keys()
    for k in want:
        same = got[k] == want[k] or (isinstance(want[k], float) and math.isnan(want[k]) and math.isnan(got[k]))
        assert same, (k, got[k], want[k])
    # The full traces too, after another reset of each.
    traces = []
    for ep in (reused, fresh):
        ep.stand_up()
        ep.set_command([0.4, 0.0, 0.2])
        traces.append(ep.run(0.4))
    for field in ("base_pos", "base_quat", "twist", "wrist_left", "wrist_right", "mode"):
        np.testing.assert_array_equal(getattr(traces[0], field), getattr(traces[1], field))
