"""The pre-grasp sampler: two-contact starts placed for a drawn contact-line angle (Fig. 4a),
three-contact starts with the palm normal near 1 rad from the axis (Fig. 6a), deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspsim.model_files import object_spec
from graspsim.posing import OpenHandModel
from graspsim.pregrasp import PRESHAPE_SPREAD, draw_line_angle, sample_pregrasp
from graspsim.scene import SceneConfig, build_scene

OBJECT = object_spec("towel_roll")
CENTRE = np.array([0.55, 0.0, OBJECT.half_height])
ROBOT_XY = np.zeros(2)


@pytest.fixture(scope="module")
def open_hand():
    return OpenHandModel(build_scene(SceneConfig(object="towel_roll")), PRESHAPE_SPREAD[2])


def _draw(seed: int, contacts: int, angle: float | None, hand=None):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        pre = sample_pregrasp(rng, OBJECT, CENTRE, contacts, ROBOT_XY, None, hand, angle)
        if pre is not None:
            return pre
    return None


@pytest.mark.parametrize("angle", [0.3, 0.8, 1.4])
def test_two_contact_palm_is_placed_for_the_drawn_line_angle(angle, open_hand):
    pre = _draw(1, 2, angle, open_hand)
    assert pre is not None
    rotation = pre.palm.rotation
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(rotation[:, 1], pre.line)  # the contact line is the palm's y
    np.testing.assert_allclose(rotation[:, 2], pre.approach)  # the approach is its normal
    assert abs(pre.line @ pre.approach) < 1e-9
    assert math.acos(abs(pre.line[2])) == pytest.approx(angle, abs=1e-9)
    # from the robot's side, not from below the table
    assert pre.approach[:2] @ (CENTRE[:2] - ROBOT_XY) > 0 and pre.approach[2] <= 1e-12
    # the open hand clears the object (distance query on the model)
    assert open_hand.clearance(pre.palm) > 0.0
    assert pre.spread == PRESHAPE_SPREAD[2]


def test_line_angles_are_uniform_over_the_quarter_circle():
    rng = np.random.default_rng(0)
    angles = np.array([draw_line_angle(rng) for _ in range(4000)])
    assert angles.min() >= 0.0 and angles.max() <= math.pi / 2
    counts = np.histogram(angles, bins=4, range=(0.0, math.pi / 2))[0]
    assert np.all(np.abs(counts - 1000) < 120)  # 4 sigma of a binomial(4000, 1/4) is 110


def test_three_contact_palm_normal_near_one_radian_from_the_axis():
    tilts = []
    for seed in range(30):
        pre = _draw(seed, 3, None)
        assert pre is not None
        tilts.append(math.acos(-pre.approach[2]))  # the palm looks down at the object
        assert pre.spread == PRESHAPE_SPREAD[3]
    assert 0.7 <= min(tilts) and max(tilts) <= 1.3
    assert np.median(tilts) == pytest.approx(1.0, abs=0.1)


def test_same_generator_state_same_pregrasp(open_hand):
    first, second = _draw(4, 2, 0.6, open_hand), _draw(4, 2, 0.6, open_hand)
    np.testing.assert_array_equal(first.palm.homogeneous, second.palm.homogeneous)
