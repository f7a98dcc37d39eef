"""The VLM detector against a fake OpenAI-compatible server on loopback (no rendering needed)."""

import base64
import io

import numpy as np
import pytest

from handoff_tools.planner.camera import HeadCameraConfig, Intrinsics
from handoff_tools.planner.errors import LLMAnswerError, LLMError, PerceptionError, PlannerConfigError
from handoff_tools.planner.fake_endpoint import FakeChatEndpoint, FakeReply, chat_answer
from handoff_tools.planner.head_camera import CameraFrame
from handoff_tools.planner.llm_client import ChatClient
from handoff_tools.planner.llm_config import LLMConfig
from handoff_tools.planner.png import encode_png
from handoff_tools.planner.vlm_detector import DETECTION_SCHEMA, VLMDetector

INTR = Intrinsics.from_config(HeadCameraConfig())


def _frame(rgb=True):
    image = np.zeros((INTR.height, INTR.width, 3), np.uint8)
    image[60:90, 100:140] = (220, 20, 20)
    return CameraFrame(image if rgb else None, np.full((INTR.height, INTR.width), 1.0), None, INTR, np.eye(4))


def _detector(endpoint, **kwargs):
    return VLMDetector(ChatClient(LLMConfig(endpoint.base_url, "fake-vl", timeout_s=5.0)), **kwargs)


def test_request_carries_the_png_and_schema_and_answers_become_detections():
    answer = {"detections": [{"label": "red box", "point": [120, 75], "box": [100, 60, 140, 90], "score": 0.9},
                             {"label": "red box?", "point": [10, 10], "box": None, "score": 0.1}]}
    with FakeChatEndpoint(lambda request: chat_answer(answer)) as endpoint:
        detections = _detector(endpoint).detect(_frame(), "red box")
    assert len(detections) == 1                      # the low-score one is dropped
    d = detections[0]
    assert (d.label, d.point, d.box, d.score, d.mask) == ("red box", (120, 75), (100, 60, 140, 90), 0.9, None)
    (request,) = endpoint.requests
    assert request.body["response_format"]["json_schema"]["schema"] == DETECTION_SCHEMA
    text, image = request.body["messages"][0]["content"]
    assert '"red box"' in text["text"] and "320x185" in text["text"]
    url = image["image_url"]["url"]
    assert url.startswith("data:image/png;base64,")
    from PIL import Image
    decoded = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))))
    np.testing.assert_array_equal(decoded, _frame().rgb)


def test_normalized_coordinates():
    answer = {"detections": [{"label": "cube", "point": [500, 500], "box": [0, 0, 1000, 1000], "score": 1.0}]}
    with FakeChatEndpoint(lambda request: chat_answer(answer)) as endpoint:
        (d,) = _detector(endpoint, coordinates="normalized_1000").detect(_frame(), "cube")
    assert d.point == (160.0, 92.5) and d.box == (0.0, 0.0, 320.0, 185.0)


@pytest.mark.parametrize("reply, error, text", [
    (chat_answer({"detections": [{"label": "x", "point": [400, 10], "box": None, "score": 1}]}), LLMAnswerError,
     "outside the 320x185 image"),
    (chat_answer({"detections": [{"label": "x", "point": [10, 10], "box": [50, 50, 40, 60], "score": 1}]}),
     LLMAnswerError, "x0 < x1"),
    (chat_answer({"detections": [{"label": "x", "point": [10], "box": None, "score": 1}]}), LLMAnswerError,
     "fewer than 2 items"),
    (chat_answer({"objects": []}), LLMAnswerError, "missing 'detections'"),
    (chat_answer("I see a red box in the middle."), LLMAnswerError, "not JSON"),
    (FakeReply(503, b"overloaded"), LLMError, "HTTP 503"),
])
def test_bad_answers(reply, error, text):
    with FakeChatEndpoint(lambda request: reply) as endpoint:
        with pytest.raises(error, match=text):
            _detector(endpoint).detect(_frame(), "red box")


def test_needs_rgb_and_known_coordinates():
    with FakeChatEndpoint(lambda request: chat_answer({"detections": []})) as endpoint:
        detector = _detector(endpoint)
        assert detector.detect(_frame(), "ghost") == []
        with pytest.raises(PerceptionError, match="rgb=True"):
            detector.detect(_frame(rgb=False), "red box")
    with pytest.raises(PlannerConfigError):
        VLMDetector(None, coordinates="inches")


def test_png_encoder_round_trip():
    from PIL import Image
    image = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(encode_png(image)))), image)
