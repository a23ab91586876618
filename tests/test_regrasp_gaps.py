"""The regrasp's gaps with the object standing free (issue 31, item 2): the free roll can ride
up on the open hand as it lifts after a failed attempt and fall off it on the way in to the new
start (seed 1100019 of the three-contact towel roll, seed base 11: planned with the roll 6 cm
above the table, the close felt nothing). At the new pre-grasp vision must see the object where
the plan saw it, or the hand does not close there and places again, the approach not counted as
failed."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from graspsim.trial import TrialConfig
from graspsim.trial.outcome import Outcome, Stop
from graspsim.trial.regrasp import (
    CLOSING_REPLACEMENTS,
    OBJECT_MOVED,
    OBJECT_TURNED,
    Planned,
    Planner,
    Transit,
)
from graspsim.trial.robot import TrialRobot

# The submodules, not the functions of the same name the package exports.
attempts_module = sys.modules["graspsim.trial.regrasp.attempts"]
transit_module = sys.modules["graspsim.trial.regrasp.transit"]


@pytest.fixture(scope="module")
def robot() -> TrialRobot:
    robot = TrialRobot(TrialConfig(contacts=3), np.random.default_rng(0))
    robot.scene.reset()
    return robot


@pytest.mark.parametrize(
    ("shift", "tilt", "moved"),
    [
        ((0.0, 0.0, 0.0), 0.0, False),
        ((0.0004, -0.0003, 0.0), 0.0, False),  # the held roll's creep over a transit
        ((0.0, 0.0, 0.06), 0.0, True),  # carried up 6 cm by the lift (seed 1100019)
        ((-0.0065, 0.0012, 0.0), 0.0, True),  # pushed 6.6 mm on the table
        ((0.0, 0.0, 0.0), 2 * OBJECT_TURNED, True),  # leaning
    ],
)
def test_vision_tells_an_object_moved_since_the_plan(robot, shift, tilt, moved):
    """The check at the new pre-grasp compares the object's pose as vision sees it now with the
    planner's when it planned, the centre against OBJECT_MOVED and the axis against
    OBJECT_TURNED, and the planner's model takes the pose now."""
    rows = robot.scene.object_qpos
    resting = robot.data.qpos[rows].copy()
    planner = Planner(robot)
    centre, axis = planner.centre.copy(), planner.axis.copy()
    try:
        pose = resting.copy()
        pose[:3] += shift
        if tilt:
            w, x, y, z = pose[3:]
            # The body's quaternion turned about the world x axis by ``tilt``.
            half = tilt / 2
            qw, qx = np.cos(half), np.sin(half)
            pose[3:] = [qw * w - qx * x, qw * x + qx * w, qw * y - qx * z, qw * z + qx * y]
        robot.data.qpos[rows] = pose
        assert transit_module._moved_since(planner, centre, axis) is moved
        turned = np.arccos(np.clip(planner.axis @ axis, -1.0, 1.0))
        assert turned == pytest.approx(tilt, abs=1e-6)
        if not tilt:
            np.testing.assert_allclose(planner.centre, centre + shift, atol=1e-9)
    finally:
        robot.data.qpos[rows] = resting
    assert OBJECT_MOVED < 0.01


class _Placements:
    """A stand-in transit whose first ``moved`` placements find the object moved, and a close
    that counts its calls and feels the object."""

    def __init__(self, moved: int) -> None:
        self.moved, self.transits, self.closes = moved, 0, 0

    def transit(self, robot, planner, rng, avoid, failed):
        self.transits += 1
        approach = np.array([0.0, 0.0, -1.0]) + 0.01 * self.transits
        planned = Planned(pregrasp=type("Pre", (), {"approach": approach})())
        return Transit(ticks=100, planned=planned, object_moved=self.transits <= self.moved)

    def close(self, robot) -> Stop | None:
        self.closes += 1
        return None


@pytest.mark.parametrize("moved", [0, 1, 2, CLOSING_REPLACEMENTS])
def test_a_placement_with_the_object_moved_is_not_closed_and_places_again(monkeypatch, moved):
    """No close where vision sees the object moved since the plan: the regrasp places again
    (every transit's ticks counted) and the approach stays available; the last placement
    closes regardless, as before."""
    fake = _Placements(moved)
    monkeypatch.setattr(attempts_module, "transit", fake.transit)
    monkeypatch.setattr(attempts_module, "close", fake.close)
    failed: list[np.ndarray] = []
    result, stop = attempts_module._place_again(None, None, None, set(), failed)
    placements = min(moved + 1, CLOSING_REPLACEMENTS)
    assert fake.transits == placements
    assert fake.closes == 1
    assert result.ticks == 100 * placements
    assert stop is None
    assert failed == []


def test_a_close_that_feels_nothing_still_places_again_and_avoids_its_approach(monkeypatch):
    """The close-on-nothing rule is unchanged: a close that felt nothing places again with its
    approach appended to the failed ones."""
    fake = _Placements(0)
    outcomes = iter([Stop(Outcome.CONTACT_LOST, ""), None])

    def close(robot):
        fake.closes += 1
        return next(outcomes)

    monkeypatch.setattr(attempts_module, "transit", fake.transit)
    monkeypatch.setattr(attempts_module, "close", close)
    failed: list[np.ndarray] = []
    _, stop = attempts_module._place_again(None, None, None, set(), failed)
    assert (fake.transits, fake.closes, stop) == (2, 2, None)
    assert len(failed) == 1
