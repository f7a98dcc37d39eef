"""The runner's place-correction rule (`RunnerConfig.place_hand_correction`): a hand that holds its
object from the side gets the measured-hand wrist correction while it places only when the other
hand holds an object too; a lone hand, or any hand with the setting off, keeps the level model.

The runner is driven through `step()` on a kinematic stand-in for the robot: the base moves
exactly as commanded, the joints stay at the stand pose (so the measured hand is never the
level one and any correction shows in the wrist targets), a gripper holds its object while it
is closed, and perception reports the place pad's true pose."""

from types import SimpleNamespace

import numpy as np
import pytest

from conftest import ROBOT_YAML
from handoff_tools.planner.projection import ObjectEstimate
from handoff_tools.planner.runner import Observation, PlanRunner, RunnerConfig
from handoff_tools.planner.scene import DEFAULT_BASE_SCENE
from handoff_tools.planner.tasks import Hand, Place, Plan
from handoff_tools.run_protocol import COMMAND_PERIOD_S

BOX = (0.06, 0.06, 0.12)
PAD_CENTRE = np.array([0.9, 0.0, 0.865])       # world, on a table top the standing robot reaches
PAD_HALF = np.array([0.06, 0.06, 0.005])
PELVIS_Z = 0.76
LABELS = {Hand.LEFT: "left_box", Hand.RIGHT: "right_box"}
MAX_STEPS = 2000                                 # 40 s of sim time


@pytest.fixture(scope="module")
def robot_model(robot, tmp_path_factory):
    import mujoco

    base = DEFAULT_BASE_SCENE
    if not base.is_file():
        from handoff_tools.sim.scene import build_scene
        base = build_scene(ROBOT_YAML, tmp_path_factory.mktemp("scene") / "g1_scene.xml")
    model = mujoco.MjModel.from_xml_path(str(base))
    stand = model.key("stand").qpos
    q = np.array([stand[model.jnt_qposadr[model.joint(name).id]] for name in robot.joint_names])
    return model, list(robot.joint_names), q


class PadPerception:
    """Sees the pad wherever the base is; never due for a periodic look."""

    detector = None

    def __init__(self, model, world):
        self.chain = SimpleNamespace(model=model)
        self.world = world

    def is_due(self, now_s):
        return False

    def look(self, data, joint_pos, query, now_s=None):
        x, y, z, yaw = self.world.base
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = PAD_CENTRE[0] - x, PAD_CENTRE[1] - y
        centre = np.array([c * dx + s * dy, -s * dx + c * dy, PAD_CENTRE[2] - z])
        return SimpleNamespace(estimate=ObjectEstimate(query, centre, centre, centre - PAD_HALF, centre + PAD_HALF,
                                                       100))


class KinematicWorld:
    def __init__(self, q, held):
        self.q, self.t = q, 0.0
        self.base = (0.0, 0.0, PELVIS_Z, 0.0)
        self.held = held

    def observe(self) -> Observation:
        return Observation(self.t, self.q, self.base, self.held, lambda: None)

    def advance(self, out) -> None:
        vx, vy, wz = out.command[:3]
        x, y, z, yaw = self.base
        c, s = np.cos(yaw), np.sin(yaw)
        self.base = (x + (c * vx - s * vy) * COMMAND_PERIOD_S, y + (s * vx + c * vy) * COMMAND_PERIOD_S, z,
                     yaw + wz * COMMAND_PERIOD_S)
        self.held = tuple(self.held[i] if grip else "" for i, grip in enumerate((out.grip_left, out.grip_right)))
        self.t += COMMAND_PERIOD_S


def place(robot_model, hand: Hand, other_holds: bool, correction: bool):
    """Place with `hand` (its object picked from the side); returns (phase names, left wrist
    targets, right wrist targets), one row per step."""
    model, names, q = robot_model
    loaded = [hand, hand.other()] if other_holds else [hand]
    world = KinematicWorld(q, tuple(LABELS[h] if h in loaded else "" for h in (Hand.LEFT, Hand.RIGHT)))
    runner = PlanRunner(Plan("place it on the pad", (Place(LABELS[hand], "pad", hand),), "grammar"),
                        PadPerception(model, world), names, RunnerConfig(place_hand_correction=correction))
    for h in loaded:
        runner.holding[h] = (LABELS[h], BOX, 0.0)
        runner.upper = runner.upper.with_hand(h, grip=True)
    runner.grips = [Hand.LEFT in loaded, Hand.RIGHT in loaded]
    phases, left, right = [], [], []
    for _ in range(MAX_STEPS):
        out = runner.step(world.observe())
        if runner.done:
            break
        phases.append(runner.phases[-1].name)
        left.append(out.command[4:7])
        right.append(out.command[7:10])
        world.advance(out)
    assert runner.done and runner.failure is None, runner.failure
    # Placed and let go; the other hand still holds its object.
    assert world.held == tuple(LABELS[h] if h in loaded and h is not hand else "" for h in (Hand.LEFT, Hand.RIGHT))
    return phases, np.array(left), np.array(right)


def _wrists(run, hand: Hand) -> np.ndarray:
    return run[1] if hand is Hand.LEFT else run[2]


@pytest.mark.parametrize("hand", [Hand.LEFT, Hand.RIGHT])
def test_a_placing_hand_is_corrected_while_the_other_hand_holds_an_object(robot_model, hand):
    level = place(robot_model, hand, other_holds=True, correction=False)
    corrected = place(robot_model, hand, other_holds=True, correction=True)
    assert corrected[0] == level[0]                      # the same phases, step for step
    differs = np.any(_wrists(corrected, hand) != _wrists(level, hand), axis=1)
    assert differs.any()
    # Only while it places: walking to the spot and looking at it keep the level model.
    skill_steps = np.array([not p.endswith((":walk", ":perceive")) for p in corrected[0]])
    assert not differs[~skill_steps].any()
    assert differs[skill_steps].any()
    # The other hand's targets are the level model's throughout.
    np.testing.assert_array_equal(_wrists(corrected, hand.other()), _wrists(level, hand.other()))


@pytest.mark.parametrize("hand", [Hand.LEFT, Hand.RIGHT])
def test_a_lone_placing_hand_keeps_the_level_model(robot_model, hand):
    level = place(robot_model, hand, other_holds=False, correction=False)
    lone = place(robot_model, hand, other_holds=False, correction=True)
    assert lone[0] == level[0]
    np.testing.assert_array_equal(lone[1], level[1])
    np.testing.assert_array_equal(lone[2], level[2])


@pytest.mark.parametrize("hand", [Hand.LEFT, Hand.RIGHT])
def test_with_the_setting_off_the_other_hand_s_object_changes_nothing(robot_model, hand):
    both = place(robot_model, hand, other_holds=True, correction=False)
    lone = place(robot_model, hand, other_holds=False, correction=False)
    assert both[0] == lone[0]
    np.testing.assert_array_equal(_wrists(both, hand), _wrists(lone, hand))
