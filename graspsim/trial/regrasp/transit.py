"""The regrasp's transit (steps 2 and 4 of :mod:`graspsim.trial.regrasp`): open the hand, back
off along the palm normal, rise, go by the planned way to the new pre-grasp, hold, settle and
tare; every move through the hybrid layer (:func:`move`) with the trial's stop check."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from graspsim.kinematics import RobotKinematics
from graspsim.posing import PALM_SITE
from graspsim.trial.outcome import Stop, check_stop
from graspsim.trial.placement import TARE_SETTLE_S
from graspsim.trial.regrasp.new_start import Planned, plan
from graspsim.trial.regrasp.planner import Planner
from graspsim.trial.regrasp.ways import LIFT
from graspsim.trial.robot import TrialRobot

#: The palm backs off this far along its normal after opening (m).
BACK_OFF = 0.10
#: The back-off's arm pose keeps this far from the joint limits (rad; the failed attempt may
#: have ended at one, ``joint_limit``).
BACK_OFF_LIMIT_ROOM = 0.0
#: The back-off's distances along the palm normal, the first reachable taken (m).
BACK_OFFS = (BACK_OFF, BACK_OFF / 2, BACK_OFF / 4, BACK_OFF / 10)
#: Joint-space moves: gain (1/s), speed cap (rad/s), arrival tolerance (rad), time cap (s).
MOVE_GAIN = 4.0
MOVE_SPEED = 0.5
MOVE_TOLERANCE = 3e-3
MOVE_S = 12.0
#: At the new pre-grasp, settled, vision must see the object within this of where the plan saw
#: it (m, its centre; rad, its major axis), or the hand does not close there and places again.
#: The free-standing roll can ride up on the open hand as it lifts and fall off it on the way
#: in (seed 1100019 of the three-contact towel roll: planned 6 cm above the table, the close
#: felt nothing); the held roll creeps about 0.5 mm on its weld over a transit.
OBJECT_MOVED = 0.003
OBJECT_TURNED = 0.05


@dataclass
class Transit:
    """How a regrasp's transit went: the stop that ended it (a collision), or why it could
    not go on (``failure``), and the control ticks it took."""

    stop: Stop | None = None
    failure: str = ""
    ticks: int = 0
    planned: Planned | None = None
    #: The object was not where the plan saw it on arrival (:data:`OBJECT_MOVED`): the hand
    #: did not close there.
    object_moved: bool = False


def _goal_in_range(robot: TrialRobot, goal: np.ndarray) -> np.ndarray:
    limit = robot.joint_limit
    return np.clip(goal, limit.lower + limit.margin, limit.upper - limit.margin)


def move(robot: TrialRobot, goal: np.ndarray, seconds: float) -> tuple[Stop | None, int, bool]:
    """Drive the servo targets towards the joint targets ``goal`` (actuated order) through the
    QP with every limit of the trial (velocity, joint range, the locked spread, the collision
    avoidance), a proportional joint-velocity request capped at :data:`MOVE_SPEED`, then the
    physics of the tick and the trial's stop check. Returns (the stop if one came, the control
    ticks taken, whether the targets arrived within :data:`MOVE_TOLERANCE`)."""
    goal = _goal_in_range(robot, goal)
    locked = {robot.spread_var} if robot.config.contacts == 2 else set()
    ticks = 0
    for ticks in range(1, round(seconds / robot.dt) + 1):
        # One factor for every joint: the targets move along the straight joint-space line.
        wanted = MOVE_GAIN * (goal - robot.q_target)
        wanted[list(locked)] = 0.0
        wanted *= min(1.0, MOVE_SPEED / max(float(np.abs(wanted).max()), 1e-12))
        robot.drive({int(j): float(wanted[j]) for j in range(len(goal)) if j not in locked})
        robot.step()
        stop = check_stop(robot.scene)
        if stop is not None:
            return stop, ticks, False
        remaining = np.abs(goal - robot.q_target)
        if locked:
            remaining[list(locked)] = 0.0
        if remaining.max() < MOVE_TOLERANCE:
            robot.q_velocity = np.zeros_like(robot.q_velocity)
            return None, ticks, True
    return None, ticks, False


def _leg(robot: TrialRobot, goal: np.ndarray, result: Transit, what: str) -> bool | None:
    """One leg of the transit (:func:`move` for :data:`MOVE_S`), its ticks added to
    ``result``; None after a stop (recorded in ``result`` as "``what``: reason"), else whether
    the targets arrived."""
    stop, ticks, arrived = move(robot, goal, MOVE_S)
    result.ticks += ticks
    if stop is not None:
        result.stop = Stop(stop.outcome, f"{what}: {stop.reason}")
        return None
    return arrived


def _palm_backed_off(robot: TrialRobot, kin: RobotKinematics, distance: float) -> pin.SE3:
    """The palm's pose now (encoders through the robot's model) moved back along its normal."""
    q = robot.data.qpos[robot.robot.robot_qpos].copy()
    kin.update(q)
    palm = kin.placement(kin.frame_id(PALM_SITE))
    return pin.SE3(palm.rotation, palm.translation - distance * palm.rotation[:, 2])


def transit(
    robot: TrialRobot,
    planner: Planner,
    rng: np.random.Generator,
    avoid: set[str],
    failed_approaches: Sequence[np.ndarray],
) -> Transit:
    """Open the hand, back off along the palm normal, plan the new pre-grasp and go there (in
    along its approach), then settle and tare the load cells as place() does."""
    result = Transit()
    if not _back_off(robot, planner, result) or not _lift(robot, planner, result):
        return result
    # 3. Plan from what was sensed, on the object where vision sees it now (the hand is off
    # it), then the retreat pose and in along the approach.
    planner.observe()
    seen = planner.centre.copy(), planner.axis.copy()
    planned = plan(robot, planner, rng, avoid, failed_approaches, robot.q_target[robot.arm_vars])
    result.planned = planned
    if planned.pregrasp is None:
        result.failure = planned.reason
        return result
    arrived = _go_in(robot, planned, result)
    if arrived is None:
        return result
    # 4. As place(): hold there with the hand open, settle, tare; a fresh contact memory. The
    # move's approach is exponential and stops within MOVE_TOLERANCE of its goal, which left
    # the palm about 1 mm short of the pre-grasp along the approach: on arrival the targets
    # take the planned arm itself (the previewed close is from there). The collision
    # avoidance may have held the arm short of the pre-grasp (a link nearer the object than
    # its minimum distance there): the start is then where it stopped.
    start = planned.path[-1] if arrived else robot.q_target[robot.arm_vars]
    robot.hold(np.array(start, dtype=float), planned.pregrasp.spread)
    robot.settle(TARE_SETTLE_S)
    robot.sensor.tare(robot.data)
    robot.new_attempt()
    result.object_moved = _moved_since(planner, *seen)
    return result


def _moved_since(planner: Planner, centre: np.ndarray, axis: np.ndarray) -> bool:
    """Whether vision sees the object now more than :data:`OBJECT_MOVED` or
    :data:`OBJECT_TURNED` from its pose ``centre``, ``axis`` (the planner's, when it planned);
    the planner's model takes the pose now."""
    planner.observe()
    turned = np.arccos(np.clip(abs(float(planner.axis @ axis)), -1.0, 1.0))
    return bool(np.linalg.norm(planner.centre - centre) > OBJECT_MOVED or turned > OBJECT_TURNED)


def _back_off(robot: TrialRobot, planner: Planner, result: Transit) -> bool:
    """1. Open the hand, then back off along the palm's normal, the spread held: no finger
    still round the object drags it on its soft weld as the palm retreats. The back-off is the
    IK from the arm now, on its branch, its joint-space line straight (LINE_DEVIATION). False
    when the transit cannot go on (``result`` says why)."""
    seed = robot.q_target[robot.arm_vars].copy()
    for distance in BACK_OFFS:
        arm = planner.arm_for(
            _palm_backed_off(robot, planner.kin, distance),
            seed,
            room=BACK_OFF_LIMIT_ROOM,
            anywhere=False,
        )
        if arm is not None and planner.straight(seed, arm):
            break
    else:
        result.failure = "regrasp: no arm pose to back off to"
        return False
    goal = robot.q_target.copy()
    goal[robot.inner_vars] = robot.joint_limit.lower[robot.inner_vars]
    if _leg(robot, goal, result, "opening") is None:
        return False
    goal[robot.arm_vars] = arm
    return _leg(robot, goal, result, "backing off") is not None


def _lift(robot: TrialRobot, planner: Planner, result: Transit) -> bool:
    """2. Up, away from the table, before the hand turns to the new start, if that is clear of
    the object where vision sees it now (on a palm that faces the side of the roll, the fingers
    would drag it up by its top rim). False after a stop."""
    planner.observe()
    palm = _palm_backed_off(robot, planner.kin, 0.0)
    seed = robot.q_target[robot.arm_vars].copy()
    arm = planner.arm_for(
        pin.SE3(palm.rotation, palm.translation + LIFT * planner.up),
        seed,
        room=BACK_OFF_LIMIT_ROOM,
        anywhere=False,
    )
    if arm is not None and planner.straight(seed, arm) and planner.clear_between(seed, arm):
        goal = robot.q_target.copy()
        goal[robot.arm_vars] = arm
        return _leg(robot, goal, result, "lifting") is not None
    return True


def _go_in(robot: TrialRobot, planned: Planned, result: Transit) -> bool | None:
    """The arm through the planned poses, the spread to the preshape, the inner joints open.
    Whether the targets arrived at the pre-grasp; None when the transit cannot go on (a stop,
    or a via pose not reached; ``result`` says which)."""
    arrived = False
    for arm, what in zip(planned.path, planned.names, strict=True):
        goal = robot.q_target.copy()
        goal[robot.arm_vars] = arm
        goal[robot.spread_var] = planned.pregrasp.spread
        goal[robot.inner_vars] = robot.joint_limit.lower[robot.inner_vars]
        arrived = _leg(robot, goal, result, f"to the {what} pose")
        if arrived is None:
            return None
        if not arrived and what != "pre-grasp":
            result.failure = f"regrasp: the arm did not reach the {what} pose"
            return None
    return arrived
