"""The reasoner's grammar: phrasings of every atomic task, compounds, pronouns, hands, failures."""

import pytest

from handoff_tools.planner.errors import PlannerError, TaskError, UnparsableInstruction
from handoff_tools.planner.grammar import parse_instruction
from handoff_tools.planner.reasoner import Reasoner
from handoff_tools.planner.tasks import GoTo, Hand, HandOff, Pick, Place, format_task, task_to_dict

R, L, B = Hand.RIGHT, Hand.LEFT, Hand.BOTH


@pytest.mark.parametrize("text, target", [
    ("walk to the shelf", "shelf"),
    ("Go to the table.", "table"),
    ("please walk over to the TABLE", "table"),
    ("navigate towards the red bin", "red bin"),
    ("head toward the basket", "bin"),
    ("Could you move to the desk please", "table"),
    ("approach the bookshelf", "shelf"),
    ("come back to the kitchen counter", "kitchen table"),
    ("robot, go to a trash can", "bin"),
])
def test_go_to(text, target):
    assert parse_instruction(text) == [GoTo(target)]


@pytest.mark.parametrize("text, obj, hand, squat, source", [
    ("pick up the red box", "red box", R, None, None),
    ("Pick the Red Box", "red box", R, None, None),
    ("grab a cube", "cube", R, None, None),
    ("take the blue ball with your left hand", "blue ball", L, None, None),
    ("grasp the bottle using the right gripper", "bottle", R, None, None),
    ("lift the big box with both hands", "big box", B, None, None),
    ("pick up the crate with two arms", "crate", B, None, None),
    ("bimanually lift the box", "box", B, None, None),
    ("pick the box up", "box", R, None, None),
    ("get the can from the shelf", "can", R, None, "shelf"),
    ("lift the box off the table", "box", R, None, "table"),
    ("pick up the ball from the floor", "ball", R, True, "floor"),
    ("grab the toy off the ground with your left hand", "toy", L, True, "floor"),
    ("squat down and pick up the green cube", "green cube", R, True, None),
    ("crouch and grab the ball", "ball", R, True, None),
    ("fetch the left-most box left-handed", "left-most box", L, None, None),
])
def test_pick(text, obj, hand, squat, source):
    assert parse_instruction(text) == [Pick(obj, hand, squat, source)]


@pytest.mark.parametrize("text, target", [
    ("put the box on the table", "table"),
    ("place the box onto the shelf", "shelf"),
    ("drop the box in the bin", "bin"),
    ("Put down the box on the desk", "table"),
    ("set the box down on top of the rack", "shelf"),
    ("place the box inside the basket", "bin"),
    ("leave the box next to the blue bucket", "blue bin"),
])
def test_place_inserts_the_pick(text, target):
    assert parse_instruction(text) == [Pick("box", R), Place("box", target, R)]


@pytest.mark.parametrize("text", [
    "pick the red box and put it on the table",
    "Pick up the red box, then place it on the table.",
    "grab the red box and then drop it onto the table",
    "First take the red box; afterwards put it on the counter",
])
def test_pick_place_compound(text):
    assert parse_instruction(text) == [Pick("red box", R), Place("red box", "table", R)]


@pytest.mark.parametrize("text", [
    "carry the box to the shelf",
    "take the box to the shelf",
    "bring the box over to the shelves",
    "pick up the box and carry it to the shelf",
])
def test_transport(text):
    assert parse_instruction(text) == [Pick("box", R), GoTo("shelf"), Place("box", "shelf", R)]


@pytest.mark.parametrize("text, expected", [
    ("hand the cube to your left hand", [Pick("cube", R), HandOff("cube", R, L)]),
    ("pass the cube from your left hand to your right hand", [Pick("cube", L), HandOff("cube", L, R)]),
    ("pick up the cube with your left hand and give it to the other hand", [Pick("cube", L), HandOff("cube", L, R)]),
    ("grab the cube and switch hands", [Pick("cube", R), HandOff("cube", R, L)]),
    ("grab the cube, hand it over to the left gripper", [Pick("cube", R), HandOff("cube", R, L)]),
    ("pick up the cube with your right hand, hand it to your left hand and put it in the bin",
     [Pick("cube", R), HandOff("cube", R, L), Place("cube", "bin", L)]),
])
def test_hand_off(text, expected):
    assert parse_instruction(text) == expected


def test_bilateral_pick_place_with_verb_reuse_and_them():
    tasks = parse_instruction("pick the red box with your left hand and the blue box with your right hand, "
                              "then put them on the table")
    assert tasks == [Pick("red box", L), Pick("blue box", R), Place("red box", "table", L),
                     Place("blue box", "table", R)]


def test_free_hand_is_used_for_a_second_object_and_both_hands_for_one():
    assert parse_instruction("grab the cube and grab the ball") == [Pick("cube", R), Pick("ball", L)]
    assert parse_instruction("pick up the box with both hands and put it on the shelf") == [
        Pick("box", B), Place("box", "shelf", B)]


def test_walk_then_pick():
    assert parse_instruction("walk to the table and pick up the mug") == [GoTo("table"), Pick("mug", R)]


@pytest.mark.parametrize("text, why", [
    ("", "empty"),
    ("dance a jig", "no accepted form"),
    ("put the box", "no accepted form"),             # no target
    ("drop it in the bin", "refers to nothing held"),
    ("pick the box, pick the box", "already held"),
    ("grab the cube and grab the ball and grab the mug", "both hands"),
    ("pick the cube with your left hand and hand it to your left hand", "to itself"),
    ("pick up the box with both hands and hand it to the left hand", "both hands"),
    ("pick the box to table on shelf", "not a plain object name"),
])
def test_unparsable_names_the_clause_and_lists_forms(text, why):
    with pytest.raises(UnparsableInstruction) as info:
        parse_instruction(text)
    message = str(info.value)
    assert why in message and "Accepted forms:" in message and "walk to the shelf" in message


def test_reasoner_without_llm_says_how_to_configure_one():
    with pytest.raises(UnparsableInstruction, match="HANDOFF_LLM_BASE_URL"):
        Reasoner().plan("tidy up the room")
    plan = Reasoner().plan("walk to the bin")
    assert plan.source == "grammar" and plan.tasks == (GoTo("bin"),)


def test_task_validation_and_forms():
    with pytest.raises(TaskError):
        HandOff("cube", L, L)
    with pytest.raises(TaskError):
        HandOff("cube", B, L)
    with pytest.raises(TaskError):
        Pick("", R)
    with pytest.raises(TaskError, match="hand must be one of"):
        Pick("box", "middle")
    assert issubclass(UnparsableInstruction, PlannerError)
    assert format_task(Pick("red box", R, True)) == 'pick(object="red box", hand=right, squat=True)'
    assert task_to_dict(Place("box", "bin", L)) == {"type": "place", "object": "box", "target": "bin", "hand": "left"}
