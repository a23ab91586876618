"""Reading the trial for the record never changes the trial: the record's queries draw nothing
from the load cells' noise generator (the noise the controller sees stays the same)."""

from __future__ import annotations

import math

import numpy as np

from graspsim.trial import TrialConfig
from graspsim.trial.robot import TrialRobot


def test_orientation_without_true_contacts_draws_no_noise():
    robot = TrialRobot(TrialConfig(), np.random.default_rng(7))
    robot.scene.reset()  # the hand open, away from the object: the truth lacks every finger
    noise = robot.sensor.noise
    before = noise.rng.bit_generator.state
    assert math.isnan(robot.orientation())  # the sensed fallback finds no grasp either
    assert noise.rng.bit_generator.state == before
    # A controller read does draw: the check above can fail.
    robot.sensor.read(robot.data)
    assert noise.rng.bit_generator.state != before


def test_the_record_read_is_the_controller_read_without_the_per_read_noise():
    robot = TrialRobot(TrialConfig(), np.random.default_rng(7))
    robot.scene.reset()
    record = robot.sensor.read_for_record(robot.data)
    robot.sensor.noise.sigma = np.zeros(6)  # the per-read noise off, the offset kept
    controller = robot.sensor.read(robot.data)
    np.testing.assert_allclose(record.force_world, controller.force_world, atol=1e-12)
