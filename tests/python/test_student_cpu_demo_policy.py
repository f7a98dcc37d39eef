"""The committed CPU-demonstration student (config/policies/handoff_student_cpu_demo.onnx, the
holosoma walker distilled into the HANDOFF student on CPU: results/training/cpu_demo3/) is a
registered, contract-checked policy that walks in the simulator on its 10-D command: it stands
up, follows forward, backward and turning commands in the right direction and does not fall
(lockstep C++ episode, deterministic)."""
import numpy as np
import pytest

from conftest import ROBOT_YAML

pytest.importorskip("mujoco")
pytest.importorskip("handoff_tools._runtime")

NAME = "handoff-student-cpu-demo"


def test_registered_with_the_handoff_contract(robot):
    from handoff_tools.policy.contract import load_contract
    from handoff_tools.policy.registry import resolve_policy
    path = resolve_policy(NAME)
    assert path.suffix == ".onnx" and path.is_file()
    contract = load_contract(str(path))
    contract.validate_against(robot)
    assert contract.input_dim == 1177 and contract.output_dim == 29
    assert [t.name for t in contract.observation.terms][-2:] == ["handoff_command", "gait_phase"]


@pytest.mark.parametrize("command, axis, least", [((0.5, 0.0, 0.0), 0, 0.1), ((-0.5, 0.0, 0.0), 0, 0.1),
                                                  ((0.0, 0.0, 0.6), 2, 0.3)])
def test_walks_where_commanded_without_falling(command, axis, least):
    from handoff_tools.eval.episode import Episode, EpisodeConfig
    ep = Episode(EpisodeConfig(policy=NAME, robot_yaml=ROBOT_YAML))
    ep.stand_up()
    ep.set_command(command)
    trace = ep.run(5.0)
    assert not trace.fell
    realized = trace.twist[trace.window(2.5, 5.0)].mean(axis=0)
    assert np.sign(realized[axis]) == np.sign(command[axis]) and abs(realized[axis]) > least, realized
    # the other axes stay smaller than the commanded one
    others = [i for i in range(3) if i != axis]
    assert np.all(np.abs(realized[others]) < abs(realized[axis])), realized
