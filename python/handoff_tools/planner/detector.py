"""Detectors: a text query + a camera frame -> 2-D points and boxes.

`Detector` is the interface the planner calls (`detect(frame, query)`); two implementations:

* `SegmentationDetector` (the default) is a **stand-in for a VLM**: it reads the simulator's
  segmentation render and labels every object body by its name and its colour, so it only
  works in simulation and "understands" only words found in body names and a fixed colour
  table. It is exact where it works, which makes it the reference for tests.
* `VLMDetector` (vlm_detector.py) asks an OpenAI-compatible vision model, for sim and robot.

Labels and queries are compared as word sets: a query matches an object when every query
word (articles dropped, target synonyms applied, as the reasoner writes them) is among the
object's words; exact matches rank first, then larger masks.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from handoff_tools.planner import grammar
from handoff_tools.planner.errors import PerceptionError
from handoff_tools.planner.head_camera import CameraFrame

MIN_PIXELS = 4          # fewer visible pixels than this count as not seen

# Named colours for labels (sRGB 0..1); an object's colour is the nearest one.
COLOURS = {
    "red": (0.8, 0.1, 0.1), "green": (0.1, 0.7, 0.2), "blue": (0.1, 0.2, 0.8), "yellow": (0.9, 0.85, 0.1),
    "orange": (0.95, 0.5, 0.05), "purple": (0.5, 0.15, 0.6), "pink": (0.95, 0.5, 0.7), "cyan": (0.1, 0.8, 0.85),
    "white": (0.95, 0.95, 0.95), "black": (0.05, 0.05, 0.05), "grey": (0.5, 0.5, 0.5), "brown": (0.45, 0.3, 0.15),
}


@dataclass(frozen=True)
class Detection2D:
    label: str
    point: tuple[float, float]                              # (u, v) pixels: column, row from top-left
    box: tuple[float, float, float, float] | None = None    # (u0, v0, u1, v1), u1/v1 exclusive
    score: float = 1.0
    mask: np.ndarray | None = None                          # [H, W] bool, when the detector has one


class Detector(Protocol):
    needs_rgb: bool              # which renders the frame must carry
    needs_segmentation: bool

    def detect(self, frame: CameraFrame, query: str) -> list[Detection2D]:
        """Detections of `query`, best first; empty when nothing matches."""


def words(text: str) -> set[str]:
    """A label's or query's words: lower case, split at non-letters, target nouns canonical."""
    tokens = [w for w in re.split(r"[^a-z0-9]+", text.lower()) if w and w not in grammar.ARTICLES]
    return {grammar.target_phrase(w) if w in grammar.TARGET_SYNONYMS else w for w in tokens}


def colour_name(rgba) -> str:
    rgb = np.asarray(rgba[:3], float)
    return min(COLOURS, key=lambda name: float(np.sum((rgb - np.asarray(COLOURS[name])) ** 2)))


@dataclass(frozen=True)
class SceneObject:
    name: str
    words: frozenset[str]
    geom_ids: tuple[int, ...]


def scene_objects(model, robot_root: str = "pelvis") -> list[SceneObject]:
    """Every body outside the robot (and not the world) with geoms, labelled by name and colour."""
    import mujoco

    robot_tree = model.body_rootid[model.body(robot_root).id]
    out = []
    for body in range(1, model.nbody):
        if model.body_rootid[body] == robot_tree:
            continue
        geoms = tuple(g for g in range(model.ngeom) if model.geom_bodyid[g] == body)
        if not geoms:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
        label = words(name)
        if not label & set(COLOURS):
            label.add(colour_name(model.geom_rgba[geoms[0]]))
        out.append(SceneObject(name, frozenset(label), geoms))
    return out


class SegmentationDetector:
    """Stand-in for a VLM: the simulator's segmentation render, labelled from the scene."""

    needs_rgb = False
    needs_segmentation = True

    def __init__(self, model, robot_root: str = "pelvis"):
        self.objects = scene_objects(model, robot_root)

    def detect(self, frame: CameraFrame, query: str) -> list[Detection2D]:
        if frame.segmentation is None:
            raise PerceptionError("the segmentation detector needs a frame captured with segmentation=True")
        wanted = words(query)
        if not wanted:
            raise PerceptionError(f"empty detector query {query!r}")
        found = []
        for obj in self.objects:
            if not wanted <= obj.words:
                continue
            mask = np.isin(frame.segmentation, obj.geom_ids)
            count = int(mask.sum())
            if count < MIN_PIXELS:
                continue
            found.append((wanted == obj.words, count, _detection(obj.name, mask)))
        found.sort(key=lambda item: (not item[0], -item[1]))
        return [detection for _, _, detection in found]


def _detection(label: str, mask: np.ndarray) -> Detection2D:
    rows, cols = np.nonzero(mask)
    # The mask pixel nearest the centroid: on the object even when the mask is not convex.
    centre_v, centre_u = rows.mean(), cols.mean()
    nearest = int(np.argmin((rows - centre_v) ** 2 + (cols - centre_u) ** 2))
    box = (float(cols.min()), float(rows.min()), float(cols.max() + 1), float(rows.max() + 1))
    return Detection2D(label, (float(cols[nearest]), float(rows[nearest])), box, 1.0, mask)
