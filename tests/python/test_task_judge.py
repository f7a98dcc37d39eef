"""The success rule judges a goal object by its lowest point in the pose it lies in."""

from __future__ import annotations

import math

import numpy as np

from handoff_tools.tasks.catalog import ObjectState, get_task, judge


def _scene():
    spec = get_task("pick-place")
    return spec, spec.scene(np.random.default_rng(0))


def _on_pad(scene, centre_height, quat):
    pad = scene.box("green_pad")
    return ObjectState(np.array([pad.pos[0], pad.pos[1], pad.top + centre_height]), 0.0, False, quat)


def test_upright_box_on_the_pad_succeeds_and_a_floating_one_fails():
    spec, scene = _scene()
    half = scene.box("red_box").half_size
    ok = _on_pad(scene, half[2] + 0.001, (1.0, 0.0, 0.0, 0.0))
    assert judge(spec, scene, {"red_box": ok}) is None and ok.upright
    high = _on_pad(scene, half[2] + 0.08, (1.0, 0.0, 0.0, 0.0))
    assert "above 'green_pad'" in judge(spec, scene, {"red_box": high})


def test_a_box_tipped_onto_its_side_rests_on_the_pad():
    spec, scene = _scene()
    half = scene.box("red_box").half_size           # 3 x 3 x 6 cm: on its side the centre is 3 cm up
    side = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)   # 90 degrees about x
    tipped = _on_pad(scene, half[1] + 0.001, side)
    assert tipped.bottom(half) == tipped.pos[2] - half[1]
    assert judge(spec, scene, {"red_box": tipped}) is None and not tipped.upright
    sunk = _on_pad(scene, half[1] + 0.001, (1.0, 0.0, 0.0, 0.0))     # same height upright: inside the pad
    assert "above 'green_pad'" in judge(spec, scene, {"red_box": sunk})
