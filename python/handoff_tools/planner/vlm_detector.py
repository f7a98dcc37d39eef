"""The VLM detector: the head camera's RGB frame and a text query to an OpenAI-compatible vision
model (the same ChatClient as the reasoner's fallback), answering points and boxes as JSON.

The image travels as a base64 PNG data URL content part; the prompt states the image size
and the coordinate convention, and the answer must match DETECTION_SCHEMA. Coordinates are
pixels by default; `coordinates="normalized_1000"` reads models that answer on a 0-1000
grid (Qwen-VL style). Points or boxes outside the image are an LLMAnswerError, never
clamped: a detection the model placed off-image is not a detection to walk to.
"""

from __future__ import annotations

from handoff_tools.planner.detector import Detection2D
from handoff_tools.planner.errors import LLMAnswerError, PerceptionError, PlannerConfigError
from handoff_tools.planner.head_camera import CameraFrame
from handoff_tools.planner.llm_client import ChatClient
from handoff_tools.planner.png import png_data_url

MAX_DETECTIONS = 8
_PAIR = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
DETECTION_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["detections"],
    "properties": {"detections": {
        "type": "array", "maxItems": MAX_DETECTIONS,
        "items": {
            "type": "object",
            "additionalProperties": False,
            "required": ["label", "point", "box", "score"],
            "properties": {
                "label": {"type": "string", "maxLength": 60},
                "point": _PAIR,
                "box": {"type": ["array", "null"], "items": {"type": "number"}, "minItems": 4, "maxItems": 4},
                "score": {"type": "number", "minimum": 0, "maximum": 1},
            },
        },
    }},
}

PROMPT = """Find "{query}" in this {width}x{height} image from a humanoid robot's head camera.
For every instance answer its label, one point on the object ([x, y]) and its bounding box
([x0, y0, x1, y1]) in {units}, origin at the top-left corner, x to the right, y down, and a
confidence score in [0, 1]. Best match first; an empty list if it is not visible. Answer only JSON."""

COORDINATES = {"pixels": "pixels", "normalized_1000": "a 0-1000 grid over the image (0 = left/top, 1000 = right/bottom)"}


class VLMDetector:
    needs_rgb = True
    needs_segmentation = False

    def __init__(self, client: ChatClient, coordinates: str = "pixels", min_score: float = 0.3):
        if coordinates not in COORDINATES:
            raise PlannerConfigError(f"vlm detector: coordinates must be one of {list(COORDINATES)}, "
                                     f"got {coordinates!r}")
        self.client = client
        self.coordinates = coordinates
        self.min_score = min_score

    def detect(self, frame: CameraFrame, query: str) -> list[Detection2D]:
        if frame.rgb is None:
            raise PerceptionError("the VLM detector needs a frame captured with rgb=True")
        width, height = frame.intrinsics.width, frame.intrinsics.height
        prompt = PROMPT.format(query=query, width=width, height=height, units=COORDINATES[self.coordinates])
        messages = [{"role": "user", "content": [
            {"type": "text", "text": prompt},
            {"type": "image_url", "image_url": {"url": png_data_url(frame.rgb)}},
        ]}]
        answer = self.client.complete_json(messages, DETECTION_SCHEMA, "detections")
        sx, sy = (width / 1000.0, height / 1000.0) if self.coordinates == "normalized_1000" else (1.0, 1.0)
        out = []
        for i, item in enumerate(answer["detections"]):
            if item["score"] < self.min_score:
                continue
            u, v = item["point"][0] * sx, item["point"][1] * sy
            _inside(u, v, width, height, f"detections[{i}].point")
            box = None
            if item["box"] is not None:
                u0, v0, u1, v1 = (item["box"][0] * sx, item["box"][1] * sy, item["box"][2] * sx, item["box"][3] * sy)
                _inside(u0, v0, width, height, f"detections[{i}].box")
                _inside(u1, v1, width, height, f"detections[{i}].box", closed=True)
                if not (u0 < u1 and v0 < v1):
                    raise LLMAnswerError(f"VLM detections[{i}].box {item['box']}: needs x0 < x1 and y0 < y1")
                box = (u0, v0, u1, v1)
            out.append(Detection2D(item["label"], (u, v), box, float(item["score"])))
        return out


def _inside(u: float, v: float, width: int, height: int, where: str, closed: bool = False) -> None:
    ok = (0 <= u <= width and 0 <= v <= height) if closed else (0 <= u < width and 0 <= v < height)
    if not ok:
        raise LLMAnswerError(f"VLM {where} ({u:.1f}, {v:.1f}) is outside the {width}x{height} image")
