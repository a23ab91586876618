"""The argument checks of the public constructors, each given one bad value: the error is the
documented kind and names the bad field (branch coverage found these checks never run)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspsim.orientation import hand_orientation
from graspsim.trial import TrialConfig
from graspsim.user_objects import ObjectError, ObjectOptions, parse_key


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("law_params", [("speed_gain", 1.0)], "law_params must be a dict"),
        ("curvature", "guessed", "curvature must be one of"),
        ("balance_high", 0.0, "need 0 <= balance_low < balance_high"),
        ("force_loop", "fast", "force_loop must be one of"),
        ("servo_lead", "ahead", "servo_lead must be one of"),
        ("admittance_weight", -1.0, "admittance_weight must be a finite number >= 0"),
        ("arm_normal_weight", math.inf, "arm_normal_weight must be a finite number >= 0"),
        ("max_ticks", 0, "max_ticks must be positive"),
        ("avoidance_distance", -0.01, "avoidance_distance < avoidance_detection"),
        ("avoidance_gain", 0.0, "avoidance_gain must be in (0, 1]"),
        ("avoidance_gain", 1.5, "avoidance_gain must be in (0, 1]"),
        ("object", 3, "object must be a name or a file path"),
        ("state_jitter", math.nan, "state_jitter must be a finite number"),
        ("state_jitter", "1e-12", "state_jitter must be a finite number"),
    ],
)
def test_trial_config_rejects_a_bad_value_naming_its_field(field, value, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        TrialConfig(**{field: value})


def test_trial_config_accepts_the_boundaries_its_checks_allow():
    """The inclusive ends of the same checks: gain 1, distance 0, weights 0, jitter negative."""
    TrialConfig(avoidance_gain=1.0, avoidance_distance=0.0, admittance_weight=0.0)
    TrialConfig(arm_normal_weight=0, state_jitter=-1e-12, max_ticks=1)


@pytest.mark.parametrize(
    "options, words",
    [
        ({"density": 0.0}, "object density must be a finite number > 0"),
        ({"friction": -0.5}, "object friction must be a finite number > 0"),
        ({"scale": math.inf}, "object scale must be a finite number > 0"),
        ({"mass": 0.0}, "object mass must be a finite number > 0"),
        ({"rest": "upside_down"}, "object rest must be one of"),
        ({"axis": "w"}, "object axis must be one of"),
    ],
)
def test_object_options_reject_a_bad_value_naming_it(options, words):
    with pytest.raises(ObjectError, match=words):
        ObjectOptions(**options)


@pytest.mark.parametrize(
    "key, words",
    [
        ("box.stl?colour=red", "unknown object option 'colour'"),
        ("box.stl?mass=heavy", "object mass must be a number"),
    ],
)
def test_an_object_key_with_a_bad_option_is_an_object_error(key, words):
    with pytest.raises(ObjectError, match=words):
        parse_key(key)


def test_hand_orientation_needs_two_or_three_contacts_and_distinct_points():
    """Four contacts are an error; two coincident contacts have no line: NaN, not a number."""
    with pytest.raises(ValueError, match="orientation needs 2 or 3 contacts, got 4"):
        hand_orientation(np.eye(4, 3), np.array([0.0, 0.0, 1.0]))
    same = np.array([[0.1, 0.2, 0.3], [0.1, 0.2, 0.3]])
    assert math.isnan(hand_orientation(same, np.array([0.0, 0.0, 1.0])))
