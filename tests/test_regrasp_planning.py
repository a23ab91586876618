"""The regrasp's planner (issue 31, item 2; graspsim/trial/regrasp.py): it sees the object
where it is, its previewed close is the one the guarded close feels, and the way it plans to a
new start keeps the hand off the object. Each statistic is over several cases built
deterministically (fixed draws of the sampler, poses about the roll)."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

from graspsim.grasp_contacts import FINGER_GROUPS
from graspsim.posing import look_at_rotation
from graspsim.pregrasp import draw_line_angle, sample_pregrasp
from graspsim.scene import HOME_ARM_QPOS
from graspsim.trial import TrialConfig
from graspsim.trial.closing import close
from graspsim.trial.outcome import Outcome
from graspsim.trial.placement import TARE_SETTLE_S
from graspsim.trial.regrasp import (
    FIG_6A_TILT,
    PAD_DEPTH,
    STEEP_TILT,
    Planner,
    plan,
)
from graspsim.trial.robot import TrialRobot

#: Starts per case of the closing statistic.
STARTS = 10


def _robot(contacts: int) -> TrialRobot:
    robot = TrialRobot(TrialConfig(contacts=contacts), np.random.default_rng(0))
    robot.scene.reset()
    return robot


@pytest.mark.parametrize("offset", [(0.02, 0.0), (0.0, -0.025), (-0.015, 0.02), (0.029, 0.014)])
def test_the_planner_sees_the_object_where_it_is(offset):
    """A failed attempt may leave the held roll pushed off its resting pose (2.9 cm in seed 26
    of the two-contact towel roll): the planner's model, its rays and its hand models follow
    the object's pose now, and the simulation's model is left as it was."""
    robot = _robot(2)
    qpos0 = robot.model.qpos0.copy()
    resting = Planner(robot)
    moved = robot.data.qpos[robot.scene.object_qpos].copy()
    moved[:2] += offset
    robot.data.qpos[robot.scene.object_qpos] = moved
    planner = Planner(robot)
    shift = np.array([*offset, 0.0])
    np.testing.assert_allclose(planner.centre, resting.centre + shift, atol=1e-9)
    # A ray along +x at the centre's height, from 30 cm before the centre: the surface is the
    # roll's radius (5 cm, a vertex of its hull) before the centre, wherever the roll is.
    start = planner.centre - [0.3, 0.0, 0.0]
    assert planner.surface_distance(start, np.array([1.0, 0.0, 0.0])) == pytest.approx(
        0.25, abs=1e-4
    )
    # The open hand's models move with it: a palm facing the roll's side from 17 cm (its
    # fingertips some 4 cm off, the table further) has the same clearance and previewed close
    # from the moved roll as from the resting one.
    palm = pin.SE3(look_at_rotation(np.array([1.0, 0.0, 0.0])), resting.centre - [0.17, 0, 0])
    there = pin.SE3(palm.rotation, palm.translation + shift)
    assert planner.hand.clearance(there) == pytest.approx(resting.hand.clearance(palm), abs=1e-6)
    assert resting.hand.clearance(there) != pytest.approx(resting.hand.clearance(palm), abs=1e-3)
    np.testing.assert_allclose(
        planner.pads.closing_sweep(there, PAD_DEPTH)[1],
        resting.pads.closing_sweep(palm, PAD_DEPTH)[1],
        atol=1e-6,
    )
    np.testing.assert_array_equal(robot.model.qpos0, qpos0)


def _accepted_starts(robot: TrialRobot, planner: Planner, rule: str, count: int) -> list:
    """The first ``count`` arm poses and pre-grasps of fixed sampler draws that the ``rule``
    accepts: "planner" (:meth:`Planner.deepened`: a pad of every virtual finger swept
    :data:`PAD_DEPTH` into the model) or "within 2 mm only" (the former rule, a pad within
    2 mm of the model, that the planner's now rejects)."""
    contacts = robot.config.contacts
    rng = np.random.default_rng(5)
    tilt = STEEP_TILT if contacts == 3 else FIG_6A_TILT
    groups = [list(group) for group in FINGER_GROUPS[contacts]]
    starts = []
    for _ in range(4000):
        if len(starts) == count:
            break
        line = draw_line_angle(rng) if contacts == 2 else None
        pre = sample_pregrasp(
            rng,
            planner.obj,
            planner.centre,
            contacts,
            np.zeros(2),
            planner.surface_distance,
            planner.hand,
            line,
            tilt,
        )
        if pre is None:
            continue
        if rule == "planner":
            pre, _ = planner.deepened(pre)
            if pre is None:
                continue
        else:
            near = np.isfinite(planner.pads.closing_normals(pre.palm, 0.002)).all(axis=1)
            _, deepest = planner.pads.closing_sweep(pre.palm, PAD_DEPTH)
            into = deepest <= -PAD_DEPTH
            if not all(near[g].any() for g in groups) or all(into[g].any() for g in groups):
                continue
        arm = planner.arm_for(pre.palm, HOME_ARM_QPOS)
        if arm is not None and planner.clear_at(arm):
            starts.append((arm, pre))
    assert len(starts) == count
    return starts


def _felt(robot: TrialRobot, starts: list) -> tuple[int, int]:
    """Of the starts (placed as place() does, before control), how many guarded closes felt
    every virtual finger, and how many ended without a collision."""
    felt = clean = 0
    for arm, pre in starts:
        robot.scene.reset(arm)
        robot.hold(arm, pre.spread)
        robot.settle(TARE_SETTLE_S)
        robot.sensor.tare(robot.data)
        stop = close(robot)
        if stop is None or stop.outcome == Outcome.CONTACT_LOST:
            clean += 1
            felt += stop is None
    return felt, clean


@pytest.mark.parametrize("contacts", [2, 3])
def test_a_close_the_planner_previews_is_felt(contacts):
    """The planner keeps a start only if its previewed close sweeps a pad of every virtual
    finger :data:`PAD_DEPTH` into the object's model: the guarded close from such a start
    feels every virtual finger (27 of 30 three-contact starts, the other three a link's
    collision or the roll pushed off by the first pad). Of the starts that the former rule (a
    pad within 2 mm of the model) kept and this one does not, the three-contact closes closed
    on nothing in about two of three (19 of 30): pads that pass beside the roll."""
    robot = _robot(contacts)
    planner = Planner(robot)
    felt, clean = _felt(robot, _accepted_starts(robot, planner, "planner", STARTS))
    assert clean >= STARTS - 2 and felt >= clean - 1, (felt, clean)
    if contacts == 3:
        felt, clean = _felt(robot, _accepted_starts(robot, planner, "within 2 mm only", STARTS))
        assert felt <= clean // 2 + 1, (felt, clean)


def _first_starts(robot: TrialRobot, planner: Planner, count: int) -> list:
    """The arms and approaches of the first ``count`` reachable, clear Fig. 6a tripod starts
    of fixed draws, their pads moved in to the roll (:meth:`Planner.deepened`): where a first
    attempt that failed began, the open hand at the roll."""
    rng = np.random.default_rng(11)
    starts = []
    while len(starts) < count:
        pre = sample_pregrasp(
            rng, planner.obj, planner.centre, 3, np.zeros(2), planner.surface_distance, None
        )
        pre = None if pre is None else planner.deepened(pre)[0]
        arm = None if pre is None else planner.arm_for(pre.palm, HOME_ARM_QPOS)
        if arm is not None and planner.clear_at(arm):
            starts.append((arm, pre.approach))
    return starts


def test_the_way_to_a_new_start_keeps_the_hand_off_the_object():
    """From the open hand at the roll where six Fig. 6a tripods began, the regrasp after a
    contact on the top face (a start from nearer the axis) finds a start, and every leg of the
    way it plans (the arm now, the via poses, the retreat pose, the pre-grasp) is a
    joint-space line clear on the model; some go by way of a via pose (the straight line to
    the retreat pose was not clear)."""
    robot = _robot(3)
    planner = Planner(robot)
    found = via = 0
    for seed, approach in _first_starts(robot, planner, 6):
        planned = plan(robot, planner, np.random.default_rng(7), {"top"}, [approach], seed)
        if planned.pregrasp is None:
            continue
        found += 1
        via += len(planned.path) > 2
        assert len(planned.names) == len(planned.path)
        poses = [seed, *planned.path]
        for start, end in itertools.pairwise(poses):
            assert planner.clear_between(start, end)
    assert found >= 5 and via >= 1, (found, via)
