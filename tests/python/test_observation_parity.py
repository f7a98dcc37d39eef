"""C++ ObservationBuilder (through the bindings) == the numpy reference, on recorded physics.

The state sequences are not synthetic: the MuJoCo scene the sim bridge loads is built
into tmp_path and stepped in Python under a PD law towards moving joint targets, then
limp so the robot falls. Each 50 Hz sample reads the IMU quaternion and gyro from the
scene's sensors and q / dq in the robot YAML's motor order, exactly what
robot_state_t carries. Both builders then see the same states, commands and last
actions, step by step, and must agree to 1e-6 for the holosoma contract (term_major,
H = 1) and the student template (frame_major, H = 11, 10-D command, gait_phase).

The command script switches between zero and moving commands (the gait stand-still
rule, including commands between the two contracts' thresholds), runs more than 11
steps in a row (history wrap-around), clips actions beyond holosoma's +-100 and
resets both builders in the middle (gait and history restart).
"""

import math

import numpy as np
import pytest

from conftest import HOLOSOMA_CONTRACT, ROBOT_YAML, STUDENT_CONTRACT

_runtime = pytest.importorskip("handoff_tools._runtime", reason="C++ bindings not built (make build)")

from handoff_tools.policy.contract import load_contract  # noqa: E402
from handoff_tools.policy.observation import ReferenceObservation, RobotStateSample  # noqa: E402

POLICY_DT = 0.02          # one sample per policy step
NUM_STEPS = 90            # 1.8 s of sim time
LIMP_FROM = 45            # PD off from here: the robot falls
RESET_AT = 70             # both builders reset here
TOLERANCE = 1e-6


# ----------------------------------------------------------------------------- recording

@pytest.fixture(scope="module")
def recording(tmp_path_factory, robot):
    """[(quat_wxyz, gyro, q, dq)] at 50 Hz from the bridge's scene under PD, then limp."""
    mujoco = pytest.importorskip("mujoco")
    from handoff_tools.sim.scene import IMU_GYRO_SENSOR, IMU_QUAT_SENSOR, STAND_KEYFRAME, build_scene

    scene = build_scene(ROBOT_YAML, tmp_path_factory.mktemp("scene") / "g1_scene.xml")
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(STAND_KEYFRAME).id)
    mujoco.mj_forward(model, data)

    joints = robot.joints   # motor order
    qadr = np.array([model.jnt_qposadr[model.joint(j.name).id] for j in joints])
    vadr = np.array([model.jnt_dofadr[model.joint(j.name).id] for j in joints])
    kp = np.array([j.kp for j in joints])
    kd = np.array([j.kd for j in joints])
    effort = np.array([j.effort_limit for j in joints])
    default = np.array([j.default_pos for j in joints])
    # actuator i is motor i (build_scene checks it); ctrl is the motor torque
    assert [model.actuator(i).name for i in range(model.nu)] == [j.name for j in joints]

    substeps = int(round(POLICY_DT / model.opt.timestep))
    phases = np.linspace(0.0, 2 * math.pi, len(joints), endpoint=False)
    samples = []
    for step in range(NUM_STEPS):
        t = step * POLICY_DT
        target = default + 0.25 * np.sin(2 * math.pi * 1.5 * t + phases)   # varying targets
        gain = 0.0 if step >= LIMP_FROM else 1.0
        for _ in range(substeps):
            q, dq = data.qpos[qadr], data.qvel[vadr]
            data.ctrl[:] = np.clip(gain * kp * (target - q) - kd * dq, -effort, effort)
            mujoco.mj_step(model, data)
        samples.append((data.sensor(IMU_QUAT_SENSOR).data.copy(), data.sensor(IMU_GYRO_SENSOR).data.copy(),
                        data.qpos[qadr].copy(), data.qvel[vadr].copy()))

    # The recording must exercise the terms: the robot moved its joints and fell.
    quats = np.array([s[0] for s in samples])
    tilt = np.arccos(np.clip(1 - 2 * (quats[:, 1] ** 2 + quats[:, 2] ** 2), -1, 1))
    assert tilt.max() > 0.5, f"the recorded fall only reached {tilt.max():.2f} rad of tilt"
    assert max(np.abs(s[3]).max() for s in samples) > 1.0, "joints hardly moved"
    assert max(np.abs(s[1]).max() for s in samples) > 0.5, "the IMU gyro hardly moved"
    return samples


def command_script(hold):
    """10-D commands per step: zero <-> moving switches, runs longer than the history."""
    hold = np.asarray(hold, float)
    rng = np.random.default_rng(7)
    out = []
    for k in range(NUM_STEPS):
        c = hold.copy()
        if 4 <= k < 20:                       # 16 moving steps: wraps the 11-frame history
            c[0] = 0.5
            c[3] = hold[3] - 0.01 * (k - 4)   # height and wrists change too (student sees them)
            c[4:] += 0.01 * (k - 4)
        elif 20 <= k < 24:                    # zero: stand still
            pass
        elif 24 <= k < 38:
            c[1], c[2] = -0.2, 0.4
        elif 38 <= k < 44:                    # |v| 0.05: moving for holosoma, standing for the student
            c[0] = 0.05
        elif 44 <= k < 48:                    # 0.008 each: |v| 0.0113 > 0.01 only as a norm
            c[0] = c[1] = 0.008
        elif 48 <= k < 50:
            pass
        elif k >= 50 and k % 9 not in (0, 1):
            c[0:3] = rng.uniform(-0.8, 0.8, 3)
            c[4:] += rng.uniform(-0.05, 0.05, 6)
        out.append(c)
    return out


def action_script(num_actions):
    rng = np.random.default_rng(11)
    actions = [rng.normal(size=num_actions) * 0.8 for _ in range(NUM_STEPS)]
    actions[0][:] = 0.0                       # the controller's first policy step
    actions[30][3], actions[30][7] = 150.0, -250.0   # beyond holosoma's +-100 clip
    return actions


def term_at(contract, index):
    """'term[i] (frame f)' for an observation index, for failure messages."""
    spec = contract.observation
    offsets = spec.term_offsets()
    h = spec.history_length
    if spec.history_layout == "frame_major":
        frame, within = divmod(index, spec.frame_dim)
        for offset, term in zip(offsets, spec.terms):
            if offset <= within < offset + term.dim:
                return f"{term.name}[{within - offset}] (frame {frame} of {h})"
    else:
        start = 0
        for term in spec.terms:
            if index < start + term.dim * h:
                frame, i = divmod(index - start, term.dim)
                return f"{term.name}[{i}] (frame {frame} of {h})"
            start += term.dim * h
    return f"index {index}"


# ----------------------------------------------------------------------------- parity

@pytest.mark.parametrize("contract_path", [HOLOSOMA_CONTRACT, STUDENT_CONTRACT], ids=["holosoma", "student"])
def test_cpp_observation_equals_reference_on_recorded_states(recording, robot, contract_path):
    py_contract = load_contract(contract_path)
    reference = ReferenceObservation(robot, py_contract)

    cpp_robot = _runtime.RobotConfig.load(str(ROBOT_YAML))
    cpp_contract = _runtime.PolicyContract.load(str(contract_path))
    builder = _runtime.ObservationBuilder()
    builder.configure(cpp_robot, cpp_contract)
    assert builder.total_dim == py_contract.observation.total_dim
    assert builder.frame_dim == py_contract.observation.frame_dim

    commands = command_script(py_contract.command.hold)
    actions = action_script(py_contract.num_actions)
    clip = py_contract.action_clip
    clipped = (lambda a: np.clip(a, -clip, clip)) if clip > 0 else (lambda a: a)
    cpp_state = _runtime.RobotState(robot.num_joints)
    standing_steps = moving_steps = 0
    worst = 0.0
    for k, (quat, gyro, q, dq) in enumerate(recording):
        if k == RESET_AT:
            reference.reset()
            builder.reset()
        cpp_state.time_ns = int(k * POLICY_DT * 1e9)
        cpp_state.tick = k
        cpp_state.imu_quat_wxyz = quat
        cpp_state.imu_gyro = gyro
        cpp_state.q = q
        cpp_state.dq = dq
        # ObservationBuilder::build takes the previous action AFTER the contract's clip
        # (the controller passes ActionProcessor's clipped action); the reference takes
        # the raw one and clips it itself.
        ours = builder.build(cpp_state, commands[k], clipped(actions[k]))
        expected = reference.build(RobotStateSample(quat, gyro, q, dq), commands[k], actions[k])
        assert ours.dtype == np.float32 and ours.shape == expected.shape == (py_contract.observation.total_dim,)
        diff = np.abs(ours.astype(np.float64) - expected.astype(np.float64))
        if not diff.max() <= TOLERANCE:
            i = int(np.argmax(diff))
            pytest.fail(f"{py_contract.name} step {k}: C++ {ours[i]!r} != reference {expected[i]!r} at "
                        f"{term_at(py_contract, i)} (|diff| {diff[i]:.3g} > {TOLERANCE:g})")
        worst = max(worst, float(diff.max()))
        if reference.gait.standing:
            standing_steps += 1
        else:
            moving_steps += 1

    # the script really switched the gait both ways for this contract
    assert standing_steps >= 5 and moving_steps >= 20, (standing_steps, moving_steps)
    # and the inputs were not trivially zero: the last frame carries the fall
    assert np.abs(reference.last_frame).max() > 0.5
    assert worst <= TOLERANCE
