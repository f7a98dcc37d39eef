"""Head camera, segmentation detector and back-projection on a rendered test scene (OSMesa on CPU).

The scene: the G1 (moved and yawed off the world origin, waist turned and pitched, so the
camera -> torso -> pelvis chain matters) in front of a table with a red and a blue box.
"""

import math

import numpy as np
import pytest

from conftest import ROBOT_YAML
from handoff_tools.planner.camera import HEAD_CAMERA, HeadCameraConfig, Intrinsics
from handoff_tools.planner.detector import Detection2D, SegmentationDetector, colour_name, words
from handoff_tools.planner.errors import PerceptionError, PlannerConfigError
from handoff_tools.planner.head_camera import HeadCamera
from handoff_tools.planner.kinematics import CameraChain
from handoff_tools.planner.projection import locate, pixel_to_pelvis
from handoff_tools.planner.scene import DEFAULT_BASE_SCENE, add_box, compile_scene, load_base_spec, perception_spec

BASE_XY, BASE_YAW = np.array([0.3, -0.2]), 0.4
WAIST = {"waist_yaw_joint": 0.12, "waist_roll_joint": -0.05, "waist_pitch_joint": 0.15}
RED_HALF, BLUE_HALF = (0.025, 0.025, 0.025), (0.04, 0.03, 0.05)


def _world(offset_pelvis_xy):
    """A point given in the robot's heading frame -> world x, y."""
    c, s = math.cos(BASE_YAW), math.sin(BASE_YAW)
    x, y = offset_pelvis_xy
    return BASE_XY + np.array([c * x - s * y, s * x + c * y])


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    import mujoco

    base = DEFAULT_BASE_SCENE
    if not base.is_file():
        from handoff_tools.sim.scene import build_scene
        base = build_scene(ROBOT_YAML, tmp_path_factory.mktemp("scene") / "g1_scene.xml")
    spec = perception_spec(load_base_spec(base))
    table_xy = _world((0.62, 0.0))
    add_box(spec, "table", [*table_xy, 0.35], [0.25, 0.4, 0.35], [0.55, 0.4, 0.25, 1], yaw=BASE_YAW)
    add_box(spec, "red_box", [*_world((0.45, 0.06)), 0.725], RED_HALF, [0.85, 0.1, 0.1, 1], mass=0.3, yaw=BASE_YAW)
    add_box(spec, "box_b", [*_world((0.55, -0.15)), 0.75], BLUE_HALF, [0.1, 0.2, 0.85, 1], mass=0.5, yaw=BASE_YAW)
    add_box(spec, "yellow_box", [*_world((-1.0, 0.0)), 0.05], RED_HALF, [0.9, 0.85, 0.1, 1], mass=0.3)  # behind
    model = compile_scene(spec)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    data.qpos[0:2] = BASE_XY
    data.qpos[3:7] = [math.cos(BASE_YAW / 2), 0, 0, math.sin(BASE_YAW / 2)]
    for name, angle in WAIST.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = angle
    mujoco.mj_forward(model, data)
    chain = CameraChain(model, HEAD_CAMERA)
    joints = {model.joint(j).name: float(data.qpos[model.jnt_qposadr[j]]) for j in range(1, model.njnt)
              if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE}
    with HeadCamera(model) as camera:
        frame = camera.capture(data, chain.pelvis_from_camera(joints), segmentation=True)
    return model, data, frame, chain, joints


def _pelvis_frame(model, data, world_point):
    pelvis = model.body("pelvis").id
    return data.xmat[pelvis].reshape(3, 3).T @ (np.asarray(world_point) - data.xpos[pelvis])


def test_intrinsics_match_the_zed_m_field_of_view():
    intr = Intrinsics.from_config(HeadCameraConfig())
    assert (intr.width, intr.height) == (320, 185)
    assert intr.horizontal_fov_deg == pytest.approx(90.0, abs=0.2)
    assert intr.fx == pytest.approx(92.5 / math.tan(math.radians(30)))
    with pytest.raises(PlannerConfigError):
        HeadCameraConfig(min_depth_m=0.0)


def test_chain_equals_the_simulated_camera_pose(scene):
    model, data, frame, chain, _ = scene
    cam = model.camera(HEAD_CAMERA).id
    expected_pos = _pelvis_frame(model, data, data.cam_xpos[cam])
    pelvis_rot = data.xmat[model.body("pelvis").id].reshape(3, 3)
    expected_rot = pelvis_rot.T @ data.cam_xmat[cam].reshape(3, 3)
    np.testing.assert_allclose(frame.pelvis_from_camera[:3, 3], expected_pos, atol=1e-9)
    np.testing.assert_allclose(frame.pelvis_from_camera[:3, :3], expected_rot, atol=1e-9)
    assert chain.joints_needed == ["waist_pitch_joint", "waist_roll_joint", "waist_yaw_joint"]
    with pytest.raises(PerceptionError, match="waist"):
        chain.pelvis_from_camera({"left_knee_joint": 0.5})


def test_frame_shapes_and_depth_range(scene):
    _, _, frame, _, _ = scene
    assert frame.rgb.shape == (185, 320, 3) and frame.depth.shape == (185, 320)
    valid = frame.depth[np.isfinite(frame.depth)]
    assert valid.size > 0.5 * frame.depth.size and valid.min() >= 0.1 and valid.max() <= 15.0


def test_pixels_back_project_onto_ray_cast_surfaces(scene):
    """Every probed pixel's back-projected point equals MuJoCo's ray cast through that pixel."""
    import mujoco

    model, data, frame, _, _ = scene
    cam = model.camera(HEAD_CAMERA).id
    cam_rot = data.cam_xmat[cam].reshape(3, 3)
    checked = 0
    for v in range(5, 185, 30):
        for u in range(7, 320, 45):
            if not np.isfinite(frame.depth[v, u]):
                continue
            ray_world = cam_rot @ frame.intrinsics.rays(u, v)
            direction = ray_world / np.linalg.norm(ray_world)
            geom = np.array([-1], np.int32)
            distance = mujoco.mj_ray(model, data, data.cam_xpos[cam], direction,
                                     np.array([1, 1, 1, 0, 0, 0], np.uint8), 1, -1, geom)
            assert distance > 0
            truth = _pelvis_frame(model, data, data.cam_xpos[cam] + distance * direction)
            np.testing.assert_allclose(pixel_to_pelvis(frame, u, v), truth, atol=2e-3)
            # the geom seen is the geom rendered: segmentation and ray agree
            assert frame.segmentation[v, u] == geom[0]
            checked += 1
    assert checked >= 20


@pytest.mark.parametrize("query, body, half", [("red box", "red_box", RED_HALF), ("the blue box", "box_b", BLUE_HALF)])
def test_object_centre_in_pelvis_frame_within_2cm(scene, query, body, half):
    model, data, frame, _, _ = scene
    detections = SegmentationDetector(model).detect(frame, query)
    assert detections and detections[0].label == body
    estimate = locate(frame, detections[0])
    truth = _pelvis_frame(model, data, data.xpos[model.body(body).id])
    print(f"{body}: centre error {np.linalg.norm(estimate.centre - truth) * 1e3:.1f} mm")
    assert np.linalg.norm(estimate.centre - truth) < 0.02, (estimate.centre, truth)
    # the objects are turned with the robot, so the pelvis-frame extent is their size to a few pixels
    np.testing.assert_allclose(estimate.size, 2 * np.asarray(half), atol=0.02)
    assert estimate.num_points > 50


def test_box_only_detection_uses_the_depth_band(scene):
    """A VLM-style detection (a box, no mask) around the red box: same centre within 2 cm."""
    model, data, frame, _, _ = scene
    mask_detection = SegmentationDetector(model).detect(frame, "red box")[0]
    u0, v0, u1, v1 = mask_detection.box
    loose = Detection2D("red box", mask_detection.point, (u0 - 3, v0 - 3, u1 + 3, v1 + 3))
    estimate = locate(frame, loose, depth_band_m=0.04)
    truth = _pelvis_frame(model, data, data.xpos[model.body("red_box").id])
    assert np.linalg.norm(estimate.centre - truth) < 0.02


def test_labels_queries_and_misses(scene):
    model, _, frame, _, _ = scene
    detector = SegmentationDetector(model)
    labels = {obj.name: obj.words for obj in detector.objects}
    assert labels["box_b"] == {"box", "b", "blue"} and labels["red_box"] == {"red", "box"}
    assert labels["table"] == {"table", "brown"}
    assert [d.label for d in detector.detect(frame, "box")] == ["box_b", "red_box"]    # no exact match: larger first
    assert detector.detect(frame, "desk")[0].label == "table"          # target synonyms apply
    assert detector.detect(frame, "green ball") == []
    assert colour_name([0.9, 0.1, 0.1, 1]) == "red" and words("The Trash-Bin") == {"trash", "bin"}
    with pytest.raises(PerceptionError, match="pixel"):
        locate(frame, Detection2D("x", (400.0, 10.0)))


def test_perception_tick(scene):
    from handoff_tools.planner.perception import Perception, PerceptionConfig

    model, data, _, _, joints = scene
    with Perception(model, config=PerceptionConfig(rate_hz=0.5)) as perception:
        assert perception.is_due(0.0)
        sighting = perception.look(data, joints, "red box", now_s=0.0)
        assert not perception.is_due(1.9) and perception.is_due(2.0)
        truth = _pelvis_frame(model, data, data.xpos[model.body("red_box").id])
        assert np.linalg.norm(sighting.estimate.centre - truth) < 0.02
        assert sighting.frame.rgb is None and sighting.frame.segmentation is not None
        with pytest.raises(PerceptionError, match="'green ball' is not in view"):
            perception.look(data, joints, "green ball")      # not in the scene
        with pytest.raises(PerceptionError, match="'yellow box' is not in view"):
            perception.look(data, joints, "yellow box")      # in the scene, behind the robot


def test_a_scene_without_the_camera_is_refused(scene):
    model, _, _, _, _ = scene
    with pytest.raises(PerceptionError, match="no camera 'wrist_cam'"):
        HeadCamera(model, HeadCameraConfig(name="wrist_cam"))
    with pytest.raises(PerceptionError, match="no camera 'wrist_cam'"):
        CameraChain(model, "wrist_cam")
