"""The lift test (beyond the paper): does a converged grasp hold the object when it is lifted?"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from graspsim.robot_index import FINGERS
from graspsim.trial.outcome import check_unstable
from graspsim.trial.robot import TrialRobot
from graspsim.validation import pose_in_palm, relative_motion

#: Squeeze force per fingertip (N) and its settling time, lift height and speed, hold time, and
#: the largest slip relative to the palm that still counts as held.
LIFT_SQUEEZE_FORCE = 6.0
LIFT_SQUEEZE_S = 1.5
LIFT_HEIGHT = 0.10
LIFT_SPEED = 0.05
LIFT_HOLD_S = 2.0
LIFT_MAX_SLIP_M = 0.01
LIFT_MAX_SLIP_RAD = np.radians(10.0)
#: The lift test adds MuJoCo's no-slip solver pass (``noslip_iterations``) to the scene's
#: physics: a held grasp should stick as Coulomb friction would, where the regularised friction
#: of the main solver lets a tangential load well inside the cone creep. With it, 49 of the 52
#: converged grasps of the 58-trial towel roll (``python -m experiments.towel_roll``) hold.
LIFT_NOSLIP_ITERATIONS = 10


@dataclass(frozen=True)
class LiftResult:
    """``held`` when the object moved less than ``LIFT_MAX_SLIP_M`` and ``LIFT_MAX_SLIP_RAD``
    relative to the palm; ``slip_m``, ``slip_rad`` that motion, ``lifted_m`` how far the object
    rose; ``reason`` when the test could not finish (slips are then None)."""

    held: bool
    slip_m: float | None
    slip_rad: float | None
    lifted_m: float | None = None
    reason: str = ""

    def to_json(self) -> dict:
        """The record's ``lift`` field."""
        value = asdict(self)
        if not self.reason:
            value.pop("reason")
        if self.lifted_m is None:
            value.pop("lifted_m")
        return value


@contextmanager
def lift_physics(model: mujoco.MjModel) -> Iterator[None]:
    """The lift test's solver options (``LIFT_NOSLIP_ITERATIONS``), restored afterwards (the
    compiled scene is shared by the trials of a process)."""
    saved = int(model.opt.noslip_iterations)
    model.opt.noslip_iterations = LIFT_NOSLIP_ITERATIONS
    try:
        yield
    finally:
        model.opt.noslip_iterations = saved


def lift_test(robot: TrialRobot) -> LiftResult:
    """Squeeze to ``LIFT_SQUEEZE_FORCE``, release the object, lift it ``LIFT_HEIGHT`` at
    ``LIFT_SPEED``, hold ``LIFT_HOLD_S``. Driven by the sensed contacts like the synthesis."""
    zero = np.zeros((len(FINGERS), 3))
    up = np.array([0.0, 0.0, LIFT_SPEED])
    phases = ((LIFT_SQUEEZE_S, None), (LIFT_HEIGHT / LIFT_SPEED, up), (LIFT_HOLD_S, None))
    scene, data = robot.scene, robot.data
    with lift_physics(robot.model):
        before = None
        start_height = data.xpos[scene.object_body][2]
        for index, (seconds, carry) in enumerate(phases):
            if index == 1:
                scene.hold_object(False)
                before = pose_in_palm(scene)
            for _ in range(round(seconds / robot.dt)):
                sensed = robot.sensor.read(data)
                robot.track(sensed, zero, setpoint=LIFT_SQUEEZE_FORCE, carry=carry)
                robot.step()
                stop = check_unstable(data)
                if stop is not None:
                    return LiftResult(False, None, None, reason=stop.reason)
    shift, angle = relative_motion(before, pose_in_palm(scene))
    lifted = float(data.xpos[scene.object_body][2] - start_height)
    held = shift < LIFT_MAX_SLIP_M and angle < LIFT_MAX_SLIP_RAD
    return LiftResult(bool(held), shift, angle, lifted)
