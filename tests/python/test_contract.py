"""Policy contracts: both shipped contracts load and validate; mismatches name themselves."""

import copy
import dataclasses
import json

import numpy as np
import onnx
import pytest
import yaml
from onnx import TensorProto, helper

from conftest import HOLOSOMA_CONTRACT, STUDENT_CONTRACT
from handoff_tools.policy.contract import (ContractError, load_contract, parse_contract, resolve_onnx_reference)
from handoff_tools.policy.registry import resolve_policy


def _data(path=HOLOSOMA_CONTRACT):
    return yaml.safe_load(path.read_text())


def test_holosoma_contract_loads_and_validates(robot):
    c = load_contract(HOLOSOMA_CONTRACT)
    c.validate_against(robot)
    c.validate_onnx_graph()
    assert c.name == "holosoma-g1-walk"
    assert c.input_dim == 100 and c.output_dim == 29
    assert c.observation.total_dim == 100
    assert c.action_scale == (0.25,) * 29            # broadcast expanded
    assert c.action_offset == c.default_joint_pos    # offset: default
    assert c.action_clip == 100.0
    assert c.onnx_path.endswith("holosoma_inference/models/loco/g1_29dof/ppo_g1_29dof.onnx")


def test_student_template_loads_and_validates(robot):
    c = load_contract(STUDENT_CONTRACT)
    c.validate_against(robot)
    assert c.onnx_path == ""
    assert c.observation.frame_dim == 107 and c.observation.total_dim == 1177
    assert c.observation.history_layout == "frame_major"


def test_hold_wrists_are_default_pose_fk():
    for path in (HOLOSOMA_CONTRACT, STUDENT_CONTRACT):
        hold = load_contract(path).command.hold
        assert hold[:4] == (0.0, 0.0, 0.0, 0.76)
        assert hold[4:] == (0.097, 0.214, -0.024, 0.097, -0.214, -0.024)


def test_holosoma_contract_matches_onnx_metadata():
    # The walker's own metadata carries its joint order and gains: the sidecar must agree.
    c = load_contract(HOLOSOMA_CONTRACT)
    meta = {p.key: p.value for p in onnx.load(c.onnx_path, load_external_data=False).metadata_props}
    assert json.loads(meta["dof_names"]) == list(c.joint_names)
    np.testing.assert_allclose(json.loads(meta["kp"]), c.kp, rtol=1e-6)
    np.testing.assert_allclose(json.loads(meta["kd"]), c.kd, rtol=1e-6)


def test_registry_resolves_names_and_paths():
    assert resolve_policy("holosoma-g1-walk") == HOLOSOMA_CONTRACT
    assert resolve_policy(str(STUDENT_CONTRACT)) == STUDENT_CONTRACT
    with pytest.raises(ContractError, match="not a registered name"):
        resolve_policy("no-such-policy")


def test_pkg_reference_resolves_in_site_packages(monkeypatch, tmp_path):
    monkeypatch.setenv("HANDOFF_SITE_PACKAGES", str(tmp_path))
    assert resolve_onnx_reference("pkg:foo/models/x.onnx", tmp_path) == (tmp_path / "foo/models/x.onnx").resolve()
    with pytest.raises(ContractError, match="pkg:<package>/<path>"):
        resolve_onnx_reference("pkg:foo", tmp_path)


def _mutated(mutate, robot, path=HOLOSOMA_CONTRACT):
    data = copy.deepcopy(_data(path))
    mutate(data)
    return parse_contract(data, "mutated.yaml")


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.update(robot="h1"), r"robot is 'h1' but the robot config is 'g1_29dof'"),
    (lambda d: d["joint_names"].__setitem__(3, "left_knee"),
     r"missing from the contract: \['left_knee_joint'\].*unknown to the robot: \['left_knee'\]"),
    (lambda d: d["default_joint_pos"].__setitem__(3, 0.669 + 2e-6), r"default_joint_pos of left_knee_joint"),
    (lambda d: d["kp"].__setitem__(1, 99.098427777 * (1 + 2e-4)), r"kp of left_hip_roll_joint"),
    (lambda d: d["kd"].__setitem__(28, 1.2), r"kd of right_wrist_yaw_joint"),
    (lambda d: d["onnx"]["input"].__setitem__("shape", [1, 101]),
     r"= 100 but the ONNX input 'actor_obs' has dim 101"),
    (lambda d: d["onnx"]["output"].__setitem__("shape", [1, 23]), r"output 'action' has dim 23.*29 actions"),
    (lambda d: d["observation"]["terms"][0].__setitem__("name", "base_lin_vel"),
     r"unknown observation term 'base_lin_vel'"),
    (lambda d: d["observation"]["terms"][1].__setitem__("dim", 4), r"'base_ang_vel' has dim 4, expected 3"),
])
def test_mismatch_raises_naming_it(robot, mutate, message):
    contract = _mutated(mutate, robot)
    with pytest.raises(ContractError, match=message):
        contract.validate_against(robot)


def test_small_drift_within_tolerance_is_accepted(robot):
    def drift(d):
        d["default_joint_pos"][3] += 5e-7
        d["kp"][0] *= 1 + 5e-5
    _mutated(drift, robot).validate_against(robot)


def test_reordered_joints_are_accepted(robot):
    # The policy's joint order may differ from motor order; the contract maps by name.
    def swap(d):
        for key in ("joint_names", "default_joint_pos", "kp", "kd"):
            d[key][0], d[key][6] = d[key][6], d[key][0]
    _mutated(swap, robot).validate_against(robot)


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("kp"), r"missing field 'kp'"),
    (lambda d: d["kd"].pop(), r"kd: expected 29 entries, got 28"),
    (lambda d: d["action"].__setitem__("scale", [0.25, 0.25]), r"action.scale: expected 1 or 29 entries"),
    (lambda d: d["observation"].__setitem__("history_layout", "time_major"), r"history_layout must be one of"),
    (lambda d: d["observation"].__setitem__("history_length", 0), r"history_length must be an integer >= 1"),
    (lambda d: d["observation"]["terms"][0].__setitem__("scale", [1.0, 2.0]),
     r"terms\[0\] \(last_action\).scale: expected 1 or 29 entries"),
    (lambda d: d["observation"]["terms"][0].__setitem__("clip", -1), r"clip must be >= 0"),
    (lambda d: d["command"].__setitem__("hold", [0.0] * 9), r"command.hold: expected 10 entries"),
    (lambda d: d["command"]["ranges"].__setitem__("vx", [1.0, -1.0]), r"command.ranges.vx: lower bound"),
    (lambda d: d["default_joint_pos"].__setitem__(0, float("nan")), r"default_joint_pos\[0\]: expected a finite"),
    (lambda d: d.update(contract_version=2), r"contract_version 2 is not supported"),
    (lambda d: d["onnx"]["input"].__setitem__("shape", [1, -100]), r"onnx.input.shape"),
])
def test_malformed_contract_names_the_field(robot, mutate, message):
    with pytest.raises(ContractError, match=message):
        _mutated(mutate, robot)


def _tiny_onnx(path, metadata: dict | None):
    # obs[1,100] -> MatMul by a zero [100,29] weight -> action[1,29]
    weight = helper.make_tensor("W", TensorProto.FLOAT, [100, 29], np.zeros(100 * 29, np.float32))
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["actor_obs", "W"], ["action"])], "tiny",
        [helper.make_tensor_value_info("actor_obs", TensorProto.FLOAT, [1, 100])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 29])], [weight])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    if metadata:
        helper.set_model_props(model, metadata)
    onnx.save(model, str(path))
    return path


def test_contract_from_onnx_metadata(robot, tmp_path):
    onnx_path = _tiny_onnx(tmp_path / "tiny.onnx", {"handoff_contract": HOLOSOMA_CONTRACT.read_text()})
    c = load_contract(onnx_path)
    assert c.onnx_path == str(onnx_path.resolve())     # the metadata describes this very file
    assert "metadata 'handoff_contract'" in c.source_path
    c.validate_against(robot)
    c.validate_onnx_graph()
    import onnxruntime
    session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    (out,) = session.run(None, {"actor_obs": np.zeros((1, 100), np.float32)})
    assert out.shape == (1, 29)


def test_contract_from_sidecar_beside_onnx(robot, tmp_path):
    onnx_path = _tiny_onnx(tmp_path / "tiny.onnx", None)
    with pytest.raises(ContractError, match="no 'handoff_contract' metadata and no sidecar"):
        load_contract(onnx_path)
    (tmp_path / "tiny.onnx.contract.yaml").write_text(HOLOSOMA_CONTRACT.read_text())
    c = load_contract(onnx_path)
    assert c.onnx_path == str(onnx_path.resolve())
    c.validate_against(robot)


def test_onnx_graph_mismatch(robot, tmp_path):
    text = HOLOSOMA_CONTRACT.read_text().replace("name: actor_obs", "name: obs")
    onnx_path = _tiny_onnx(tmp_path / "tiny.onnx", {"handoff_contract": text})
    with pytest.raises(ContractError, match=r"ONNX has no input named 'obs'"):
        load_contract(onnx_path).validate_onnx_graph()
    missing = dataclasses.replace(load_contract(HOLOSOMA_CONTRACT), onnx_path=str(tmp_path / "gone.onnx"))
    with pytest.raises(ContractError, match="ONNX file not found"):
        missing.validate_onnx_graph()


def test_missing_contract_file(tmp_path):
    with pytest.raises(ContractError, match="not found"):
        load_contract(tmp_path / "nope.yaml")
