"""Perception (paper Fig. 3, ~0.1 Hz): render the head camera, detect a query, back-project it.

`look(data, joint_pos, query)` is one perception tick: a frame with what the detector needs
(RGB for a VLM, segmentation for the stand-in), the camera's pelvis-frame pose from the
measured joints, the best detection, its pelvis-frame estimate. Between ticks the runner
carries the estimate along with the robot's odometry (waypoint_tracker.Pose2D); `is_due`
says when the next tick is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

from handoff_tools.planner.camera import HeadCameraConfig
from handoff_tools.planner.detector import Detection2D, Detector, SegmentationDetector
from handoff_tools.planner.errors import PerceptionError, PlannerConfigError
from handoff_tools.planner.head_camera import CameraFrame, HeadCamera
from handoff_tools.planner.kinematics import CameraChain
from handoff_tools.planner.projection import ObjectEstimate, locate


@dataclass(frozen=True)
class PerceptionConfig:
    rate_hz: float = 0.1                  # the paper's VLM rate; the stand-in can run faster
    depth_band_m: float = 0.15            # box-only detections: pixels this close in depth to the point
    camera: HeadCameraConfig = field(default_factory=HeadCameraConfig)

    def __post_init__(self) -> None:
        if not 0.0 < self.rate_hz <= 50.0:
            raise PlannerConfigError(f"perception.rate_hz: expected (0, 50], got {self.rate_hz}")


@dataclass(frozen=True)
class Sighting:
    """One perception tick's result, with the frame and detection kept for drawing and logs."""
    estimate: ObjectEstimate
    detection: Detection2D
    frame: CameraFrame


class Perception:
    def __init__(self, model, detector: Detector | None = None, config: PerceptionConfig = PerceptionConfig()):
        self.config = config
        self.detector = detector if detector is not None else SegmentationDetector(model)
        self.chain = CameraChain(model, config.camera.name)
        self.camera = HeadCamera(model, config.camera)
        self._last_s: float | None = None

    def is_due(self, now_s: float) -> bool:
        return self._last_s is None or now_s - self._last_s >= 1.0 / self.config.rate_hz

    def look(self, data, joint_pos: Mapping[str, float], query: str, now_s: float | None = None) -> Sighting:
        """Raises PerceptionError naming the query when it is not in view."""
        self._last_s = now_s if now_s is not None else self._last_s
        frame = self.camera.capture(data, self.chain.pelvis_from_camera(joint_pos),
                                    rgb=self.detector.needs_rgb, segmentation=self.detector.needs_segmentation)
        detections = self.detector.detect(frame, query)
        if not detections:
            raise PerceptionError(f"'{query}' is not in view of the head camera")
        return Sighting(locate(frame, detections[0], self.config.depth_band_m), detections[0], frame)

    def close(self) -> None:
        self.camera.close()

    def __enter__(self) -> "Perception":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
