"""The chain of compliances between the servo setpoint and the contact force, measured
(graspsim.force_plant): each element's change of normal deflection between two fixed
setpoints, and ``K = ΔN / Δdeflection`` per element and in series."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspsim.contact_sensing import SensedContacts
from graspsim.force_plant.held_contact import (
    fixed_setpoint_config,
    held_robot,
    hold_tick,
    pad_contacts,
    set_setpoint,
)
from graspsim.robot_index import ARM_SLICE, FINGERS
from graspsim.trial.config import TrialConfig
from graspsim.trial.outcome import check_stop
from graspsim.trial.robot import TrialRobot

#: The elements of the chain, in the order of :attr:`ContactStiffness.deflections`.
ELEMENTS = ("hand servos", "finger coupling", "arm servos", "pad contact", "object weld")
#: Ticks at each setpoint of the stiffness measurement, and the last ones averaged.
HOLD_TICKS, AVERAGE_TICKS = 150, 50


@dataclass
class _Window:
    """Means over the last ticks of a hold (see :func:`_hold_window`)."""

    force: np.ndarray
    active: np.ndarray
    q: np.ndarray
    ctrl: np.ndarray
    normals: np.ndarray
    positions: np.ndarray
    dist: np.ndarray
    object_pos: np.ndarray
    object_rot: np.ndarray


def _hold_window(
    robot: TrialRobot, sensed: SensedContacts, ticks: int, average: int
) -> tuple[_Window | None, SensedContacts]:
    """Hold ``ticks`` ticks; the means of the last ``average`` of them (fingers active on
    every one of those ticks, and with a pad contact, count as active); None if a stop check
    fired."""
    rows: list[tuple] = []
    body = robot.scene.object_body
    for tick in range(ticks):
        sensed = hold_tick(robot, sensed)
        if check_stop(robot.scene) is not None:
            return None, sensed
        if tick >= ticks - average:
            normals, positions, dist = pad_contacts(robot)
            rows.append(
                (
                    np.where(sensed.active, sensed.normal_force, 0.0),
                    sensed.active & np.isfinite(dist),
                    robot.data.qpos[robot.robot.robot_qpos].copy(),
                    robot.data.ctrl.copy(),
                    normals,
                    positions,
                    dist,
                    robot.data.xpos[body].copy(),
                    robot.data.xmat[body].reshape(3, 3).copy(),
                )
            )
    columns = list(zip(*rows, strict=True))
    active = np.all(columns[1], axis=0)
    means = [np.mean(np.array(c), axis=0) for c in columns]
    means[1] = active
    return _Window(*means), sensed


def _deflections(robot: TrialRobot, window: _Window, finger: int, normal: np.ndarray) -> dict:
    """The normal deflection (m, outward from where the commanded joints would put the pad) of
    each servo element at ``window``, through the tip Jacobian at its mean encoder reading, and
    the pad's penetration ``−dist``."""
    index, kin = robot.robot, robot.kin
    kin.update(window.q)
    along = normal @ kin.jacobian(robot.tip_frames[finger])[:3]  # (15,) along the normal
    actuated = index.actuated_joints
    error = window.q[actuated] - window.ctrl  # encoder minus setpoint, per actuator
    coupled = along @ index.coupling  # per actuated variable
    arm = np.zeros(len(error), dtype=bool)
    arm[robot.arm_vars] = True
    follower = window.q - index.coupling @ window.q[actuated]  # equality deviations (15,)
    follower[ARM_SLICE] = 0.0
    return {
        "hand servos": float(coupled[~arm] @ error[~arm]),
        "finger coupling": float(along @ follower),
        "arm servos": float(coupled[arm] @ error[arm]),
        "pad contact": float(-window.dist[finger]),
    }


@dataclass(frozen=True)
class ContactStiffness:
    """One contact's chain between two setpoints: the sensed force's change ``force_change``
    (N) about ``force`` (N, the mean of the two), and each element's change of normal
    deflection (m, :data:`ELEMENTS`)."""

    seed: int
    finger: str
    force: float
    force_change: float
    deflections: dict[str, float]
    #: The commanded pad centre's motion into the object along the normal (m, exact forward
    #: kinematics of the servo setpoints): what the elements' deflections add up to.
    commanded: float = float("nan")

    @property
    def total(self) -> float:
        """The chain's change of deflection (m): the elements' sum."""
        return float(sum(self.deflections.values()))

    def stiffness(self, element: str | None = None) -> float:
        """``ΔN / Δdeflection`` (N/m) of ``element``, or of the chain in series (None)."""
        change = self.total if element is None else self.deflections[element]
        return self.force_change / change if change != 0 else float("inf")


def measure_stiffness(
    seed: int,
    setpoints: tuple[float, float] = (0.7, 1.3),
    config: TrialConfig | None = None,
) -> list[ContactStiffness]:
    """The chain of each contact of trial ``seed`` held at ``setpoints`` in turn
    (:data:`HOLD_TICKS` each, the last :data:`AVERAGE_TICKS` averaged): a
    :class:`ContactStiffness` per contact active on both; empty when the trial did not start
    or stopped. ``config``: default a held towel roll, two contacts, TrialConfig's defaults."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled")
    started = held_robot(fixed_setpoint_config(config, setpoints[0]), seed)
    if started is None:
        return []
    robot, sensed = started
    windows = []
    for setpoint in setpoints:
        set_setpoint(robot, setpoint)
        window, sensed = _hold_window(robot, sensed, HOLD_TICKS, AVERAGE_TICKS)
        if window is None:
            return []
        windows.append(window)
    low, high = windows
    results = []
    for i in np.flatnonzero(low.active & high.active):
        normal = low.normals[i] + high.normals[i]
        normal /= np.linalg.norm(normal)
        before, after = (_deflections(robot, w, i, normal) for w in windows)
        change = {name: after[name] - before[name] for name in before}
        # The object's give: the material point at the low setpoint's contact, moved to the
        # high setpoint's object pose, along −n (away from the pad: more room to press into).
        local = low.object_rot.T @ (low.positions[i] - low.object_pos)
        moved = high.object_rot @ local + high.object_pos - low.positions[i]
        change["object weld"] = float(-normal @ moved)
        commanded = [_commanded_tip(robot, w, i) for w in windows]
        results.append(
            ContactStiffness(
                seed,
                FINGERS[i],
                float(0.5 * (low.force[i] + high.force[i])),
                float(high.force[i] - low.force[i]),
                {name: change[name] for name in ELEMENTS},
                float(-normal @ (commanded[1] - commanded[0])),
            )
        )
    return results


def _commanded_tip(robot: TrialRobot, window: _Window, finger: int) -> np.ndarray:
    """Where the servo setpoints of ``window`` would put the pad centre of ``finger`` (world),
    the followers coupled to them as the MJCF's equalities say."""
    robot.kin.update(robot.robot.coupling @ window.ctrl)
    return robot.kin.placement(robot.tip_frames[finger]).translation.copy()
