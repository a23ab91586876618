"""Closing: the guarded close of every (virtual) finger until it senses contact, re-placing the
hand (as the operator would) when it closed on nothing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspsim.grasp_contacts import FINGER_GROUPS, grasp_contacts
from graspsim.pregrasp import PreGrasp
from graspsim.robot_index import FINGERS
from graspsim.trial.outcome import Outcome, Stop, check_stop
from graspsim.trial.placement import place
from graspsim.trial.robot import TrialRobot

CLOSING_ATTEMPTS = 10


@dataclass(frozen=True)
class Preparation:
    """Placement and closing: ``start_failure`` says why no start was found (an unstable
    trial); ``stop`` is the outcome that ended the closing early, if one did; ``pregrasp`` the
    last placement's pre-grasp (for a regrasp, :mod:`graspsim.trial.regrasp`)."""

    start_failure: str = ""
    stop: Stop | None = None
    pregrasp: PreGrasp | None = None


def close(robot: TrialRobot) -> Stop | None:
    """Close every finger until each (virtual) finger senses contact; None when they do, else
    the stop (a collision, instability, or ``contact_lost`` when closing felt nothing)."""
    cfg = robot.config
    for _ in range(round(cfg.max_closing_s / robot.dt)):
        sensed = robot.sensor.read(robot.data)
        # A (virtual) finger stops closing as soon as one of its members senses contact.
        closing = np.ones(len(FINGERS), dtype=bool)
        for group in FINGER_GROUPS[cfg.contacts]:
            if sensed.active[list(group)].any():
                closing[list(group)] = False
        if not closing.any():
            return None
        if robot.avoidance is None:
            robot.close_by_joint(closing)
        else:
            robot.close_step(closing)
        robot.step()
        stop = check_stop(robot.scene)
        if stop is not None:
            return stop
    sensed = robot.sensor.read(robot.data)
    grasp = grasp_contacts(sensed.positions, sensed.normals, sensed.active, cfg.contacts, 1.0)
    return Stop(Outcome.CONTACT_LOST) if grasp is None else None


def prepare(robot: TrialRobot, rng: np.random.Generator) -> Preparation:
    """Place and close, re-placing the hand when closing felt nothing (up to
    ``CLOSING_ATTEMPTS`` times)."""
    stop = None
    for _ in range(CLOSING_ATTEMPTS):
        placement = place(robot, rng)
        if not placement.placed:
            return Preparation(start_failure=placement.reason)
        stop = close(robot)
        if stop is None or stop.outcome != Outcome.CONTACT_LOST:
            return Preparation(stop=stop, pregrasp=placement.pregrasp)
    return Preparation(stop=stop, pregrasp=placement.pregrasp)
