"""`handoff eval ... --adapter ik --mask-arm-observations`: the IK-adapted policy observing its
default arm pose, built as a composite contract over the policy with only the mask and the
IK head on; the C++ runtime's parser accepts it, and an episode runs with it."""

from __future__ import annotations

import pytest

from handoff_tools.eval.errors import EvalError
from handoff_tools.eval.masked import ARM_JOINTS, masked_contract
from handoff_tools.eval.parallel import EpisodeSpec
from handoff_tools.policy.contract import load_contract


def test_the_masked_contract_is_the_policy_with_arms_masked_and_nothing_else(tmp_path):
    path = masked_contract("holosoma-g1-walk", tmp_path)
    contract = load_contract(path)
    base = load_contract(contract.base_source_path)
    assert contract.is_composite and base.name == "holosoma-g1-walk"
    assert contract.command.ranges == base.command.ranges and contract.command.hold == base.command.hold
    import yaml
    raw = yaml.safe_load(path.read_text())
    assert raw["observation_mask"]["joints"] == list(ARM_JOINTS)
    assert raw["observation_mask"]["joint_pos"] == "default" and raw["observation_mask"]["joint_vel"] == "zero"
    assert raw["stance"] == {"enabled": False}
    arms = raw["arms"]
    assert arms["gravity_feedforward"] is False and arms["kp_scale"] == 1.0 and arms["kd_scale"] == 1.0
    assert arms["ik"]["wrist_cost"] == 10.0 and arms["ik"]["max_iters"] == 30
    assert masked_contract("holosoma-g1-walk", tmp_path) == path          # named by content: written once


def test_the_runtime_parser_accepts_it_and_an_episode_runs(tmp_path):
    pytest.importorskip("handoff_tools._runtime")
    from handoff_tools import _runtime

    path = masked_contract("holosoma-g1-walk", tmp_path)
    if hasattr(_runtime, "PolicyContract"):
        _runtime.PolicyContract.load(str(path))
    spec = EpisodeSpec(policy="holosoma-g1-walk", adapter="ik", mask_arm_observations=True)
    spec.validate()
    assert spec.describe()["mask_arm_observations"] and "masked" in spec.describe()["arms"]
    assert spec.cop_filter_enabled() is False           # an adapted-interface baseline
    episode = spec.build()
    episode.stand_up()
    episode.set_command([0.0, 0.0, 0.0, 0.76, 0.25, 0.2, 0.1, 0.25, -0.2, 0.1])
    trace = episode.run(2.0)
    assert not trace.fell


def test_mask_needs_the_ik_adapter():
    with pytest.raises(EvalError, match="use it with --adapter ik"):
        EpisodeSpec(policy="holosoma-g1-walk", adapter="none", mask_arm_observations=True).validate()
    with pytest.raises(EvalError, match="is a composite already"):
        masked_contract("holosoma-g1-wbc")
