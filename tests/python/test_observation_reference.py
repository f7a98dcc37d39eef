"""The reference observation pipeline: term math, layouts, gait rules, and holosoma parity.

holosoma-inference's policy modules import hardware SDKs (netifaces, loguru, ...) that
the venv does not carry, so the parity tests lift holosoma's own functions out of its
source files with `ast` and run them unmodified on a stand-in `self`.
"""

import ast
import copy
import math
from collections import deque
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

import holosoma_inference
from conftest import HOLOSOMA_CONTRACT, STUDENT_CONTRACT
from handoff_tools.policy.contract import load_contract, parse_contract
from handoff_tools.policy.observation import (GaitClock, ReferenceObservation, RobotStateSample, projected_gravity,
                                              quat_to_matrix, wrap_phase)

HOLOSOMA_DIR = Path(holosoma_inference.__file__).parent
# holosoma term name -> our registry name (the sidecar contract's comments say the same)
HOLOSOMA_TERMS = {"actions": "last_action", "base_ang_vel": "base_ang_vel", "command_ang_vel": "command_ang_vel",
                  "command_lin_vel": "command_lin_vel", "cos_phase": "gait_phase_cos", "dof_pos": "joint_pos_rel",
                  "dof_vel": "joint_vel", "projected_gravity": "projected_gravity", "sin_phase": "gait_phase_sin"}


def _holosoma_function(relative_path: str, class_name: str, function_name: str, namespace: dict):
    tree = ast.parse((HOLOSOMA_DIR / relative_path).read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == class_name)
    fn = next(n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == function_name)
    module = ast.Module(body=[fn], type_ignores=[])
    exec(compile(module, str(HOLOSOMA_DIR / relative_path), "exec"), namespace)
    return namespace[function_name]


def _holosoma_obs_config() -> dict:
    """loco_g1_29dof = ObservationConfig(obs_dict=..., obs_dims=..., ...) as literal dicts."""
    tree = ast.parse((HOLOSOMA_DIR / "config/config_values/observation.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "loco_g1_29dof":
            return {kw.arg: ast.literal_eval(kw.value) for kw in node.value.keywords}
    raise AssertionError("loco_g1_29dof not found in holosoma's observation config")


NS = {"np": np, "deque": deque}
update_obs_history = _holosoma_function("policies/base.py", "BasePolicy", "_update_obs_history", NS)
parse_current_obs_dict = _holosoma_function("policies/base.py", "BasePolicy", "parse_current_obs_dict", NS)
update_phase_time = _holosoma_function("policies/locomotion.py", "LocomotionPolicy", "update_phase_time", NS)
from holosoma_inference.utils.math.quat import quat_rotate_inverse  # noqa: E402  (imports cleanly)


def _random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _random_state(rng, n=29):
    return RobotStateSample(_random_quat(rng), rng.normal(size=3), rng.normal(size=n) * 0.5, rng.normal(size=n) * 3)


@pytest.fixture
def holosoma(robot):
    c = load_contract(HOLOSOMA_CONTRACT)
    return ReferenceObservation(robot, c)


# ----------------------------------------------------------------------------- term math

def test_projected_gravity_matches_holosoma_and_rotation(robot):
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = _random_quat(rng)
        ours = projected_gravity(q)
        theirs = quat_rotate_inverse(q[None, :], np.array([[0.0, 0.0, -1.0]]))[0]
        np.testing.assert_allclose(ours, theirs, atol=1e-12)
        # independent: rotate world gravity into the body frame with the rotation matrix
        r = quat_to_matrix(q)
        np.testing.assert_allclose(r @ ours, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(projected_gravity([1, 0, 0, 0]), [0, 0, -1])
    # 90 deg pitch (nose down, about +y): gravity points along body +x
    s = math.sqrt(0.5)
    np.testing.assert_allclose(projected_gravity([s, 0, s, 0]), [1, 0, 0], atol=1e-12)


def test_terms_by_hand(robot):
    rng = np.random.default_rng(1)
    data = yaml.safe_load(STUDENT_CONTRACT.read_text())
    data["observation"]["history_length"] = 1
    data["observation"]["terms"] = [
        {"name": "joint_pos_rel", "dim": 29, "scale": 2.0},
        {"name": "joint_vel", "dim": 29, "scale": [float(i) for i in range(29)]},
        {"name": "base_ang_vel", "dim": 3, "scale": 0.25, "clip": 0.1},
        {"name": "last_action", "dim": 29},
        {"name": "velocity_command", "dim": 3},
        {"name": "handoff_command", "dim": 10},
    ]
    data["onnx"]["input"]["shape"] = [1, 103]
    data["action"]["clip"] = 0.5
    c = parse_contract(data, "by_hand.yaml")
    obs = ReferenceObservation(robot, c)
    state = _random_state(rng)
    command = rng.normal(size=10)
    action = rng.normal(size=29) * 2
    out = obs.build(state, command, action)
    assert out.dtype == np.float32 and out.shape == (103,)
    default = np.array(robot.default_pose)
    np.testing.assert_allclose(out[0:29], 2.0 * (state.q - default), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(out[29:58], np.arange(29) * state.dq, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(out[58:61], np.clip(0.25 * state.imu_gyro, -0.1, 0.1), atol=1e-7)
    np.testing.assert_allclose(out[61:90], np.clip(action, -0.5, 0.5), atol=1e-7)   # raw after clip
    np.testing.assert_allclose(out[90:93], command[:3], atol=1e-7)
    np.testing.assert_allclose(out[93:103], command, atol=1e-7)


def test_joint_terms_map_by_name_from_motor_order(robot):
    # A policy whose joint order is reversed must see q reversed.
    data = yaml.safe_load(HOLOSOMA_CONTRACT.read_text())
    for key in ("joint_names", "default_joint_pos", "kp", "kd"):
        data[key] = data[key][::-1]
    c = parse_contract(data, "reversed.yaml")
    obs = ReferenceObservation(robot, c)
    rng = np.random.default_rng(2)
    state = _random_state(rng)
    out = obs.build(state, np.zeros(10), np.zeros(29))
    offsets = dict(zip([t.name for t in c.observation.terms], c.observation.term_offsets()))
    expected = (state.q - np.array(robot.default_pose))[::-1]
    np.testing.assert_allclose(out[offsets["joint_pos_rel"]:offsets["joint_pos_rel"] + 29], expected, atol=1e-6)
    np.testing.assert_allclose(out[offsets["joint_vel"]:offsets["joint_vel"] + 29], 0.05 * state.dq[::-1], atol=1e-6)


# ----------------------------------------------------------------------------- dims and layouts

def test_dims(robot):
    assert ReferenceObservation(robot, load_contract(HOLOSOMA_CONTRACT)).build(
        _random_state(np.random.default_rng(3)), np.zeros(10), np.zeros(29)).shape == (100,)
    assert ReferenceObservation(robot, load_contract(STUDENT_CONTRACT)).build(
        _random_state(np.random.default_rng(3)), np.zeros(10), np.zeros(29)).shape == (1177,)


def _two_term_contract(layout: str, history: int):
    data = yaml.safe_load(STUDENT_CONTRACT.read_text())
    data["observation"] = {"history_length": history, "history_layout": layout, "terms": [
        {"name": "command_ang_vel", "dim": 1}, {"name": "command_lin_vel", "dim": 2}]}
    data["onnx"]["input"]["shape"] = [1, 3 * history]
    return parse_contract(data, f"{layout}.yaml")


@pytest.mark.parametrize("layout", ["term_major", "frame_major"])
def test_history_layout_zero_filled_oldest_first(robot, layout):
    obs = ReferenceObservation(robot, _two_term_contract(layout, 3))
    state = _random_state(np.random.default_rng(4))
    cmd = lambda k: np.array([10 * k + 1, 10 * k + 2, 10 * k + 3] + [0.0] * 7)   # vx, vy, wz
    out1 = obs.build(state, cmd(1), np.zeros(29))
    out2 = obs.build(state, cmd(2), np.zeros(29))
    out3 = obs.build(state, cmd(3), np.zeros(29))
    out4 = obs.build(state, cmd(4), np.zeros(29))
    # frame k = [wz, vx, vy]
    frame = lambda k: [10 * k + 3, 10 * k + 1, 10 * k + 2]
    if layout == "frame_major":
        expect = lambda ks: sum(([0, 0, 0] if k == 0 else frame(k) for k in ks), [])
    else:
        def expect(ks):
            frames = [[0, 0, 0] if k == 0 else frame(k) for k in ks]
            return [f[0] for f in frames] + sum((f[1:] for f in frames), [])
    np.testing.assert_array_equal(out1, expect([0, 0, 1]))   # holosoma zero-fills missing history
    np.testing.assert_array_equal(out2, expect([0, 1, 2]))
    np.testing.assert_array_equal(out3, expect([1, 2, 3]))
    np.testing.assert_array_equal(out4, expect([2, 3, 4]))
    obs.reset()
    np.testing.assert_array_equal(obs.build(state, cmd(5), np.zeros(29)), expect([0, 0, 5]))


def test_history_first_frame_fill(robot):
    import dataclasses

    contract = _two_term_contract("frame_major", 3)
    contract = dataclasses.replace(
        contract, observation=dataclasses.replace(contract.observation, history_fill="first_frame"))
    obs = ReferenceObservation(robot, contract)
    state = _random_state(np.random.default_rng(4))
    cmd = lambda k: np.array([10 * k + 1, 10 * k + 2, 10 * k + 3] + [0.0] * 7)
    frame = lambda k: [10 * k + 3, 10 * k + 1, 10 * k + 2]
    np.testing.assert_array_equal(obs.build(state, cmd(1), np.zeros(29)), frame(1) * 3)
    np.testing.assert_array_equal(obs.build(state, cmd(2), np.zeros(29)), frame(1) * 2 + frame(2))
    obs.reset()
    np.testing.assert_array_equal(obs.build(state, cmd(5), np.zeros(29)), frame(5) * 3)


def test_holosoma_history_helper_zero_fills_like_us():
    """Run holosoma's _update_obs_history with H=3: missing frames are zeros, oldest first."""
    fake = SimpleNamespace(history_length_dict={"actor_obs": 3}, obs_terms_sorted={"actor_obs": ["a", "b"]},
                           obs_history_buffers={"actor_obs": {"a": deque(maxlen=3), "b": deque(maxlen=3)}})
    out = update_obs_history(fake, {"actor_obs": {"a": np.array([[1.0]]), "b": np.array([[2.0, 3.0]])}})
    np.testing.assert_array_equal(out["actor_obs"], [[0, 0, 1, 0, 0, 0, 0, 2, 3]])   # term_major, zeros first


# ----------------------------------------------------------------------------- gait

def test_gait_rules():
    clock = GaitClock(period_s=1.0, control_period_s=0.02, offsets=(0.0, math.pi),
                      stand_still_lin=0.01, stand_still_ang=0.01)
    dt = 2 * math.pi * 0.02
    np.testing.assert_allclose(clock.phase, [0.0, math.pi])            # initial = offsets
    np.testing.assert_allclose(clock.advance(0.5, 0, 0), [dt, -math.pi + dt])   # advanced, wrapped
    clock.advance(0.5, 0, 0)
    np.testing.assert_allclose(clock.advance(0.005, 0.005, 0.005), [math.pi, math.pi])   # stand still
    assert clock.standing
    np.testing.assert_allclose(clock.advance(0, 0, 0), [math.pi, math.pi])
    np.testing.assert_allclose(clock.advance(0, 0, 0.2), [0.0, math.pi])   # first moving step -> offsets
    assert not clock.standing
    np.testing.assert_allclose(clock.advance(0, 0, 0.2), [dt, -math.pi + dt])
    # the threshold is on the norm of (vx, vy): 0.008 each is below 0.01 alone but 0.0113 together
    np.testing.assert_allclose(clock.advance(0.008, 0.008, 0.0), [2 * dt, -math.pi + 2 * dt])
    # long runs stay inside [-pi, pi]
    for _ in range(1000):
        phase = clock.advance(1.0, 0, 0)
        assert np.all(phase >= -math.pi) and np.all(phase <= math.pi)
    np.testing.assert_allclose(wrap_phase(np.array([math.pi + 0.1])), [-math.pi + 0.1])


def test_gait_matches_holosoma_update_phase_time():
    rng = np.random.default_rng(5)
    ours = GaitClock(1.0, 0.02, (0.0, math.pi), 0.01, 0.01)
    theirs = SimpleNamespace(phase=np.array([[0.0, np.pi]]), phase_dt=2 * np.pi / (50 * 1.0), is_standing=False,
                             lin_vel_command=np.zeros((1, 2)), ang_vel_command=np.zeros((1, 1)))
    for step in range(2000):
        if step % 37 == 0:   # switch between standing and moving commands now and then
            moving = rng.random() < 0.6
            cmd = rng.uniform(-1, 1, 3) if moving else rng.uniform(-0.005, 0.005, 3)
        theirs.lin_vel_command[0] = cmd[:2]
        theirs.ang_vel_command[0, 0] = cmd[2]
        update_phase_time(theirs)
        np.testing.assert_allclose(ours.advance(*cmd), theirs.phase[0], atol=1e-12)
        assert ours.standing == theirs.is_standing


# ----------------------------------------------------------------------------- full holosoma parity

def test_term_order_is_holosomas_sorted_order(robot):
    cfg = _holosoma_obs_config()
    c = load_contract(HOLOSOMA_CONTRACT)
    sorted_terms = sorted(cfg["obs_dict"]["actor_obs"])
    assert [HOLOSOMA_TERMS[t] for t in sorted_terms] == [t.name for t in c.observation.terms]
    assert sum(cfg["obs_dims"][t] for t in sorted_terms) == 100 == c.observation.total_dim
    for term, spec in zip(sorted_terms, c.observation.terms):
        assert spec.dim == cfg["obs_dims"][term]
        assert spec.scale == (cfg["obs_scales"][term],)
    assert cfg["history_length_dict"]["actor_obs"] == c.observation.history_length


def test_full_observation_matches_holosoma_code_path(robot, holosoma):
    """Same random states and commands through holosoma's functions and ours, 300 steps."""
    cfg = _holosoma_obs_config()
    c = holosoma.contract
    default = np.array(c.default_joint_pos)
    fake = SimpleNamespace(
        obs_scales=cfg["obs_scales"], history_length_dict=cfg["history_length_dict"],
        obs_terms_sorted={"actor_obs": sorted(cfg["obs_dict"]["actor_obs"])},
        obs_history_buffers={"actor_obs": {t: deque(maxlen=1) for t in cfg["obs_dict"]["actor_obs"]}},
        phase=np.array([[0.0, np.pi]]), phase_dt=2 * np.pi / (50 * 1.0), is_standing=False,
        lin_vel_command=np.zeros((1, 2)), ang_vel_command=np.zeros((1, 1)))
    rng = np.random.default_rng(6)
    last_action = np.zeros(29)
    for step in range(300):
        if step % 50 == 0:
            cmd10 = np.array(list(rng.uniform(-1, 1, 3) if step % 100 else [0.0, 0.0, 0.0]) + list(c.command.hold[3:]))
        state = _random_state(rng)
        # holosoma: phase first, then the observation of this state
        fake.lin_vel_command[0] = cmd10[:2]
        fake.ang_vel_command[0, 0] = cmd10[2]
        update_phase_time(fake)
        buffer = {
            "actions": last_action[None, :], "base_ang_vel": state.imu_gyro[None, :],
            "dof_pos": state.q[None, :] - default, "dof_vel": state.dq[None, :],
            "projected_gravity": quat_rotate_inverse(state.imu_quat_wxyz[None, :], np.array([[0, 0, -1]])),
            "command_lin_vel": fake.lin_vel_command, "command_ang_vel": fake.ang_vel_command,
            "sin_phase": np.array([np.sin(fake.phase[0, :])]), "cos_phase": np.array([np.cos(fake.phase[0, :])]),
        }
        theirs = update_obs_history(fake, parse_current_obs_dict(fake, buffer))["actor_obs"][0]
        ours = holosoma.build(state, cmd10, last_action)
        np.testing.assert_allclose(ours, theirs, atol=1e-6, err_msg=f"step {step}")
        last_action = np.clip(rng.normal(size=29) * 50, -100, 100)


def test_build_rejects_wrong_sizes(holosoma):
    state = _random_state(np.random.default_rng(7))
    with pytest.raises(ValueError, match="command10"):
        holosoma.build(state, np.zeros(3), np.zeros(29))
    with pytest.raises(ValueError, match="last_action"):
        holosoma.build(state, np.zeros(10), np.zeros(28))
