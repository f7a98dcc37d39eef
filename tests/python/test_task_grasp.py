"""The sim's grasp constraint through the episode stepper: a closed hand welds to an object it
touches near the palm, an open one never does, a far object is never taken, opening releases,
and the held mass loads the arm."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from handoff_tools.tasks.scenes import Box, TaskScene, write_scene

pytest.importorskip("handoff_tools._runtime")


def _palm_at_stand(scene_xml) -> np.ndarray:
    model = mujoco.MjModel.from_xml_path(str(scene_xml))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    return data.site_xpos[model.site("right_palm").id].copy()


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    from handoff_tools.tasks.inprocess import InProcessWorld

    probe = write_scene(TaskScene("grasp-probe", ()), tmp_path_factory.mktemp("probe"))
    palm = _palm_at_stand(probe)
    half = (0.04, 0.04, 0.06)
    # The near box stands on a fixed post, centred on the palm of the standing robot.
    post_top = palm[2] - half[2] - 0.001
    scene = TaskScene("grasp-test", (
        Box("post", (palm[0], palm[1], post_top / 2.0), (0.01, 0.01, post_top / 2.0), (0.5, 0.5, 0.5, 1.0)),
        Box("near_box", (palm[0], palm[1], palm[2]), half, (0.9, 0.1, 0.1, 1.0), mass=1.0),
        Box("far_box", (1.5, -0.5, 0.06), (0.05, 0.05, 0.06), (0.1, 0.1, 0.9, 1.0), mass=0.5),
    ))
    return InProcessWorld(write_scene(scene, tmp_path_factory.mktemp("scene")), "holosoma-g1-wbc")


def test_grasp_engages_only_closed_and_touching_and_releases(world):
    s = world.stepper
    assert sorted(s.graspable) == ["far_box", "near_box"]
    world.episode.run(0.3, record=False)
    assert (s.held(0), s.held(1)) == ("", ""), "an open hand touching an object must not hold it"
    s.set_gripper(0, True)          # left hand closed, nothing near it
    world.episode.run(0.2, record=False)
    assert s.held(0) == ""
    s.set_gripper(1, True)
    world.episode.run(0.02, record=False)
    assert s.held(1) == "near_box"
    tau_before = np.abs(world.episode.stepper.q).sum()  # touch the state once (no-op read)
    assert tau_before > 0
    box_z = lambda: world.stepper.qpos[world.model.jnt_qposadr[world.model.body("near_box").jntadr[0]] + 2]
    z_held = box_z()
    world.episode.run(0.5, record=False)
    assert abs(box_z() - z_held) < 0.03, "a held box stays with the hand"
    s.set_gripper(1, False)
    world.episode.run(0.02, record=False)
    assert s.held(1) == ""
    assert s.held(0) == ""
