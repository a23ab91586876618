"""The force loop's response on a held contact (graspsim.force_plant): the sensed force after a
setpoint step, and the period-2 component of the force at a fixed setpoint."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from graspsim.force_plant.held_contact import (
    fixed_setpoint_config,
    held_robot,
    hold_tick,
    set_setpoint,
)
from graspsim.force_plant.loop_model import StepFit, fit_step, period2_amplitude
from graspsim.robot_index import FINGERS
from graspsim.trial.config import TrialConfig
from graspsim.trial.outcome import check_stop

#: Ticks held at the low setpoint before a step, and recorded after it.
PRE_STEP_TICKS, STEP_TICKS = 120, 100
#: Ticks let settle at the setpoint before the period-2 window, and the window.
SETTLE_TICKS, WINDOW_TICKS = 100, 150


@dataclass(frozen=True)
class StepResponse:
    """One contact's sensed force after a setpoint step ``low → setpoint``: ``forces[0]`` is the
    reading the first tick at the new setpoint acted on, ``forces[k]`` the reading after k
    such ticks; ``constrained`` the share of those ticks on which a QP bound or row held."""

    seed: int
    finger: str
    setpoint: float
    forces: np.ndarray
    constrained: float

    def fit(self, delays: Sequence[int] = (0, 1)) -> StepFit:
        """The exponential fitted to :attr:`forces` (:func:`fit_step`)."""
        return fit_step(self.forces, delays)


def step_response(
    seed: int,
    low: float = 0.5,
    high: float = 1.0,
    config: TrialConfig | None = None,
) -> list[StepResponse]:
    """The isolated loop's step response on trial ``seed``'s held contacts (law off): held at
    ``low`` for :data:`PRE_STEP_TICKS`, then at ``high`` for :data:`STEP_TICKS`; one
    :class:`StepResponse` per contact active throughout. ``config``: default a held towel roll
    without servo lead (``servo_lead="none"``), two contacts, TrialConfig's other defaults."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled", servo_lead="none")
    started = held_robot(fixed_setpoint_config(config, low), seed)
    if started is None:
        return []
    robot, sensed = started
    for _ in range(PRE_STEP_TICKS):
        sensed = hold_tick(robot, sensed)
    set_setpoint(robot, high)
    forces = [np.where(sensed.active, sensed.normal_force, 0.0)]
    active = sensed.active.copy()
    constrained = 0
    for _ in range(STEP_TICKS):
        sensed = hold_tick(robot, sensed)
        if check_stop(robot.scene) is not None:
            return []
        constrained += robot.qp_path != "unconstrained"
        active &= sensed.active
        forces.append(np.where(sensed.active, sensed.normal_force, 0.0))
    series = np.array(forces)
    share = constrained / STEP_TICKS
    return [
        StepResponse(seed, FINGERS[i], high, series[:, i], share) for i in np.flatnonzero(active)
    ]


@dataclass(frozen=True)
class Period2Run:
    """A held contact's force at a fixed setpoint over :data:`WINDOW_TICKS` after
    :data:`SETTLE_TICKS`: the largest :func:`period2_amplitude` and standard deviation (N) over
    the contacts active at the window's start, and the share of their (contact, tick) pairs
    without sensed contact; ``stopped`` if a stop check fired (then the figures are NaN)."""

    seed: int
    servo_lead: str
    gain: float
    amplitude: float
    jitter: float
    lost: float
    stopped: bool = False


def period2_run(
    seed: int,
    servo_lead: str,
    gain: float,
    setpoint: float = 1.0,
    config: TrialConfig | None = None,
) -> Period2Run | None:
    """Hold trial ``seed``'s contacts at ``setpoint`` with ``servo_lead`` and admittance gain
    ``gain`` (m/s/N), law off (:class:`Period2Run`); None when the trial did not start.
    ``config``: default a held towel roll, two contacts, TrialConfig's other defaults."""
    config = config or TrialConfig(hold_object=True, force_loop="scheduled")
    config = replace(
        fixed_setpoint_config(config, setpoint), servo_lead=servo_lead, admittance_gain=gain
    )
    started = held_robot(config, seed)
    if started is None:
        return None
    robot, sensed = started
    nan = float("nan")
    forces, present = [], []
    watched = None
    for tick in range(SETTLE_TICKS + WINDOW_TICKS):
        sensed = hold_tick(robot, sensed)
        if check_stop(robot.scene) is not None:
            return Period2Run(seed, servo_lead, gain, nan, nan, nan, stopped=True)
        if tick == SETTLE_TICKS - 1:
            watched = np.flatnonzero(sensed.active)
        elif watched is not None:
            forces.append(np.where(sensed.active, sensed.normal_force, 0.0)[watched])
            present.append(sensed.active[watched])
    if watched is None or len(watched) == 0:
        return Period2Run(seed, servo_lead, gain, nan, nan, 1.0)
    series = np.array(forces)
    amplitude = max(period2_amplitude(series[:, j]) for j in range(series.shape[1]))
    jitter = float(np.max(np.std(series, axis=0)))
    return Period2Run(seed, servo_lead, gain, amplitude, jitter, float(1.0 - np.mean(present)))
