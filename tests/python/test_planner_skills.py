"""Skill selector: keyframes, the wrist correction, squat height from the object, interpolation."""

import numpy as np
import pytest

from handoff_tools.planner.arm_reach import ArmModel
from handoff_tools.planner.errors import PlannerConfigError, SkillError
from handoff_tools.planner.skills import (HandOffSkill, ObjectTarget, Phase, PickSkill, PlaceSkill, PlaceTarget,
                                          SkillConfig, UpperBodyCommand, command_at, keyframes, min_jerk)
from handoff_tools.planner.tasks import Hand

CFG = SkillConfig()
ARM = CFG.arm
STAND = 0.76
CUBE = (0.05, 0.05, 0.05)


def _frames(skill, start=None, cfg=CFG):
    return {f.phase: f for f in keyframes(skill, start, cfg)}


def _palm(hand, wrist):
    """Where the level gripper's palm is for a wrist target: along the shoulder->wrist horizontal."""
    wrist = np.asarray(wrist)
    delta = (wrist - ARM.shoulder(hand))[:2]
    return wrist + ARM.gripper_offset_m * np.array([*delta / np.linalg.norm(delta), 0.0])


def test_wrist_correction_puts_the_level_palm_on_the_object():
    centre = np.array([0.30, -0.12, 0.02])
    frames = _frames(PickSkill(Hand.RIGHT, ObjectTarget(tuple(centre), CUBE, STAND)))
    approach = frames[Phase.APPROACH].command
    dz = STAND - approach.z
    wrist = approach.wrist(Hand.RIGHT)
    np.testing.assert_allclose(_palm(Hand.RIGHT, wrist), centre + [0, 0, dz], atol=1e-9)
    assert wrist[2] == pytest.approx(centre[2] + dz)                  # level: same height as the grasp point
    assert np.linalg.norm(wrist - (centre + [0, 0, dz])) == pytest.approx(ARM.gripper_offset_m)
    # the pre-grasp is pregrasp_m further back along the same horizontal line, still open
    reach = frames[Phase.REACH].command
    approach_dir = (centre + [0, 0, dz] - wrist) / ARM.gripper_offset_m
    np.testing.assert_allclose(_palm(Hand.RIGHT, reach.wrist(Hand.RIGHT)),
                               centre + [0, 0, dz] - CFG.pregrasp_m * approach_dir, atol=1e-9)
    assert not reach.grip_right and frames[Phase.GRASP].command.grip_right
    # the idle hand stays where the skill began
    assert approach.left == CFG.hold_left and not approach.grip_left


@pytest.mark.parametrize("height", [0.95, 0.80, 0.72, 0.65, 0.60])
def test_squat_height_follows_the_object_height(height):
    centre = (0.28, -0.14, height - STAND)           # perceived while standing at 0.76
    frames = _frames(PickSkill(Hand.RIGHT, ObjectTarget(centre, CUBE, STAND)))
    z = frames[Phase.APPROACH].command.z
    assert ARM.z_range[0] <= z <= STAND
    assert (Phase.SQUAT in frames) == (z < STAND - 1e-3)
    wrist = frames[Phase.APPROACH].command.wrist(Hand.RIGHT)
    # the pelvis-frame target moves up by the squat: the world height of the grasp is kept
    assert wrist[2] + z == pytest.approx(height)
    assert np.linalg.norm(wrist - ARM.shoulder(Hand.RIGHT)) <= ARM.reach_m + 1e-9


def test_lower_objects_squat_deeper_and_too_low_or_far_is_refused():
    zs = [_frames(PickSkill(Hand.LEFT, ObjectTarget((0.28, 0.14, h - STAND), CUBE, STAND)))[Phase.APPROACH].command.z
          for h in (0.75, 0.70, 0.65, 0.62)]
    assert zs == sorted(zs, reverse=True) and zs[0] > zs[-1] + 0.1
    with pytest.raises(SkillError, match="below the lowest the left wrist reaches"):
        keyframes(PickSkill(Hand.LEFT, ObjectTarget((0.28, 0.14, 0.45 - STAND), CUBE, STAND)))
    with pytest.raises(SkillError, match="walk closer"):
        keyframes(PickSkill(Hand.LEFT, ObjectTarget((0.60, 0.14, 0.0), CUBE, STAND)))
    # a controller that reports a deeper stance range reaches lower
    deep = SkillConfig(arm=ArmModel(z_range=(0.40, 0.78)))
    z = _frames(PickSkill(Hand.LEFT, ObjectTarget((0.28, 0.14, 0.45 - STAND), CUBE, STAND)), cfg=deep)[Phase.GRASP]
    assert 0.40 <= z.command.z < 0.55


def test_the_sighting_stance_is_taken_into_account():
    """The same world point seen from a squat (pelvis 0.65) gives the same stance and world wrist."""
    standing = _frames(PickSkill(Hand.RIGHT, ObjectTarget((0.28, -0.14, 0.70 - STAND), CUBE, STAND)))
    squatting = _frames(PickSkill(Hand.RIGHT, ObjectTarget((0.28, -0.14, 0.70 - 0.65), CUBE, 0.65)),
                        start=UpperBodyCommand(0.65, CFG.hold_left, CFG.hold_right))
    a, b = standing[Phase.GRASP].command, squatting[Phase.GRASP].command
    assert a.z == pytest.approx(b.z) and a.right == pytest.approx(b.right)


def test_lift_and_carry():
    frames = _frames(PickSkill(Hand.RIGHT, ObjectTarget((0.28, -0.14, -0.02), CUBE, STAND)))
    grasp, lift, carry = (frames[p].command for p in (Phase.GRASP, Phase.LIFT, Phase.CARRY))
    assert lift.right[2] - grasp.right[2] == pytest.approx(CFG.lift_m) and lift.z == grasp.z
    assert carry.z == STAND and carry.grip_right
    np.testing.assert_allclose(_palm(Hand.RIGHT, carry.right), CFG.carry_right, atol=1e-9)


def test_both_hands_grasp_the_side_faces():
    size = (0.2, 0.24, 0.2)
    frames = _frames(PickSkill(Hand.BOTH, ObjectTarget((0.30, 0.0, -0.04), size, STAND)))
    grasp = frames[Phase.GRASP].command
    dz = STAND - grasp.z
    half = size[1] / 2 - CFG.squeeze_m
    np.testing.assert_allclose(_palm(Hand.LEFT, grasp.left), (0.30, half, -0.04 + dz), atol=1e-9)
    np.testing.assert_allclose(_palm(Hand.RIGHT, grasp.right), (0.30, -half, -0.04 + dz), atol=1e-9)
    assert grasp.grip_left and grasp.grip_right
    reach = frames[Phase.REACH].command                   # pre-grasp: palms outside the faces
    assert _palm(Hand.LEFT, reach.left)[1] == pytest.approx(half + CFG.pregrasp_m)
    carry = frames[Phase.CARRY].command
    assert _palm(Hand.LEFT, carry.left)[1] - _palm(Hand.RIGHT, carry.right)[1] == pytest.approx(2 * half)


def test_place_lowers_onto_the_surface_and_lets_go():
    held = UpperBodyCommand(STAND, CFG.hold_left, (0.2, -0.154, 0.05), grip_right=True)
    spot = (0.30, -0.12, 0.72 - STAND)
    frames = _frames(PlaceSkill(Hand.RIGHT, PlaceTarget(spot, CUBE, STAND)), start=held)
    above, lower, release, rest = (frames[p].command for p in (Phase.ABOVE, Phase.LOWER, Phase.RELEASE, Phase.REST))
    dz = STAND - lower.z
    palm = _palm(Hand.RIGHT, lower.right)
    assert palm[2] - dz == pytest.approx(spot[2] + CUBE[2] / 2 + 0.01)    # object's bottom 1 cm over the surface
    assert above.right[2] - lower.right[2] == pytest.approx(CFG.clearance_m)
    assert above.grip_right and lower.grip_right and not release.grip_right
    assert rest.right == CFG.hold_right and rest.z == STAND and not rest.grip_right


def test_place_of_an_object_hanging_below_the_palm_keeps_the_palm_that_much_higher():
    spot = (0.30, -0.10, -0.12)
    held = UpperBodyCommand(STAND, CFG.hold_left, (0.2, -0.154, 0.05), grip_right=True)
    plain = _frames(PlaceSkill(Hand.RIGHT, PlaceTarget(spot, CUBE, STAND)), start=held)[Phase.LOWER].command
    above = _frames(PlaceSkill(Hand.RIGHT, PlaceTarget(spot, CUBE, STAND, held_above_palm_m=-0.07)),
                    start=held)[Phase.LOWER].command
    # In the sighting's frame (a squat lowers the pelvis by STAND - z, as in the test above).
    drop = (_palm(Hand.RIGHT, plain.right)[2] - (STAND - plain.z)) - (_palm(Hand.RIGHT, above.right)[2] - (STAND - above.z))
    assert drop == pytest.approx(-0.07, abs=1e-6)      # hanging 7 cm below: the palm 7 cm higher


def test_hand_off_sequence():
    start = UpperBodyCommand(STAND, CFG.hold_left, (0.2, -0.154, 0.05), grip_right=True)
    frames = keyframes(HandOffSkill(Hand.RIGHT, Hand.LEFT), start)
    assert [f.phase for f in frames] == [Phase.MEET, Phase.PRESENT, Phase.RECEIVE, Phase.GRASP, Phase.RELEASE,
                                         Phase.RETREAT, Phase.CARRY]
    by_phase = {f.phase: f.command for f in frames}
    # The receiver rises first (the giver keeps its carry pose), waiting above and outside.
    assert by_phase[Phase.MEET].right == start.right
    giver_palm = _palm(Hand.RIGHT, by_phase[Phase.RECEIVE].right)
    receiver_palm = _palm(Hand.LEFT, by_phase[Phase.RECEIVE].left)
    np.testing.assert_allclose(giver_palm, CFG.handoff_point, atol=1e-9)
    waiting = _palm(Hand.LEFT, by_phase[Phase.MEET].left)
    np.testing.assert_allclose(waiting - receiver_palm, [0.0, CFG.handoff_pre_out_m, CFG.handoff_pre_up_m], atol=1e-9)
    # From the top: straight above the giver's palm, clear of its collision capsule.
    np.testing.assert_allclose(receiver_palm - giver_palm, [0.0, 0.0, CFG.handoff_above_m], atol=1e-9)
    assert CFG.handoff_above_m >= 2 * 0.035
    grips = [(f.command.grip_left, f.command.grip_right) for f in frames]
    # never both open while the object is between them: receiver closes, then giver opens
    assert grips == [(False, True), (False, True), (False, True), (True, True), (True, False), (True, False),
                     (True, False)]
    assert by_phase[Phase.RETREAT].right == CFG.hold_right
    with pytest.raises(SkillError, match="two different single hands"):
        keyframes(HandOffSkill(Hand.LEFT, Hand.LEFT))


def test_hand_off_at_a_given_point():
    point = (0.26, -0.04, 0.04)
    frames = {f.phase: f.command for f in keyframes(HandOffSkill(Hand.RIGHT, Hand.LEFT, point))}
    np.testing.assert_allclose(_palm(Hand.RIGHT, frames[Phase.PRESENT].right), point, atol=1e-9)
    np.testing.assert_allclose(_palm(Hand.LEFT, frames[Phase.RECEIVE].left),
                               np.add(point, [0.0, 0.0, CFG.handoff_above_m]), atol=1e-9)


def test_command_at_interpolates_between_keyframes():
    skill = PickSkill(Hand.RIGHT, ObjectTarget((0.28, -0.14, -0.02), CUBE, STAND))
    frames = keyframes(skill)
    names = [f.phase for f in frames]
    for i, phase in enumerate(names):
        previous = frames[i - 1].command if i else CFG.rest_pose()
        begin, end = command_at(skill, phase, 0.0), command_at(skill, phase, 99.0)
        assert begin.right == pytest.approx(previous.right) and begin.z == pytest.approx(previous.z)
        assert end.right == pytest.approx(frames[i].command.right) and end.z == pytest.approx(frames[i].command.z)
    half = command_at(skill, Phase.APPROACH, frames[names.index(Phase.APPROACH)].duration_s / 2)
    mid = (np.array(frames[names.index(Phase.REACH)].command.right) + frames[names.index(Phase.APPROACH)].command.right) / 2
    np.testing.assert_allclose(half.right, mid, atol=1e-12)                 # min-jerk is symmetric
    assert command_at(skill, Phase.GRASP, 0.0).grip_right                  # closing starts with the phase
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(2.0) == 1.0
    assert command_at(skill, Phase.APPROACH, 0.3) == command_at(skill, Phase.APPROACH, 0.3)   # pure
    with pytest.raises(SkillError, match="no phase 'meet'"):
        command_at(skill, Phase.MEET, 0.0)
    full = command_at(skill, Phase.CARRY, 99.0).command(0.1, 0.0, 0.2)
    assert len(full) == 10 and full[:4] == [0.1, 0.0, 0.2, STAND]


def test_config_checks():
    with pytest.raises(PlannerConfigError):
        ArmModel(z_range=(0.6, 0.7), stand_z=0.76)
    with pytest.raises(PlannerConfigError, match="durations"):
        SkillConfig(durations={"reach": 1.0})
    with pytest.raises(SkillError, match="outside the command range"):
        keyframes(PickSkill(Hand.RIGHT, ObjectTarget((0.28, -0.14, -0.02), CUBE, STAND)),
                  cfg=SkillConfig(arm=ArmModel(wrist_box=((-0.6, 0.1), (-0.6, 0.6), (-0.6, 0.6)))))
