"""In-process episodes: determinism and the stand-up/band sequence."""
import numpy as np
import pytest

pytest.importorskip("mujoco")
rt = pytest.importorskip("handoff_tools._runtime")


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
    assert np.all(ep1.data.xfrc_applied == 0.0)
    assert not a.fell and np.all(a.mode == 2)          # POLICY throughout
    # Pelvis-frame wrists near the contract's default wrist command at the start.
    np.testing.assert_allclose(a.wrist_left[0], ep1.hold[4:7], atol=0.08)


def test_episode_matches_raw_mujoco_replay():
    """The loop is MuJoCo + controller only: replaying its torques/band forces in bare
    MuJoCo gives the identical trajectory."""
    from handoff_tools.eval.episode import measure_throughput
    r = measure_throughput(seconds=1.0)
    assert r["same_trajectory"]
    assert r["episode_steps_per_s"] > 0 and r["raw_steps_per_s"] > 0
