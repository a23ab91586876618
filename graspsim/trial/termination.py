"""When synthesis ends: the outcome conditions of docs/design.md section 6, kept apart from the
tick that moves the robot (as dm_control's ``get_termination`` is apart from its ``step``).

:class:`Termination` counts, tick by tick, what each condition needs (ticks without a grasp,
converged ticks in a row, ticks at a joint limit, ticks the avoidance held the motion) and says
which outcome, if any, this tick ends with. Precedence within a tick: the stop check (instability,
a link on the object or the robot on the table), the object tipped (free only), converged,
joint-limit stall, blocked.

The stop check of a synthesis tick (:func:`check_stop`) answers the usual tick, nothing to stop
for, in one compiled kernel (:func:`_clear`; its numpy reference is in
tests/test_compiled_collision.py) and leaves every other tick to
:func:`graspsim.trial.outcome.check_stop`, which finds the outcome and names its culprits.
"""

from __future__ import annotations

import math

import numpy as np

from graspsim.compiled import kernel
from graspsim.ground_truth import ObjectMotion
from graspsim.scene import Scene
from graspsim.trial.config import TrialConfig
from graspsim.trial.outcome import Outcome, Stop, check_tipped
from graspsim.trial.outcome import check_stop as readable_check_stop
from graspsim.trial.robot import TrialRobot

#: The ``blocked`` outcome: the avoidance held the motion (a collision row at its bound) on every
#: one of BLOCKED_TICKS ticks while the sensed residual V = ε_f + ε_m fell by less than
#: BLOCKED_PROGRESS of its value at the window's start.
BLOCKED_TICKS = 150
BLOCKED_PROGRESS = 0.05


def check_stop(scene: Scene) -> Stop | None:
    """:func:`graspsim.trial.outcome.check_stop` (instability, a link on the object, the robot on
    the table), the same answer: ``None`` at once where :func:`_clear` finds nothing, else the
    readable check's outcome and reason."""
    data = scene.data
    if _clear(data.warning.number, data.qpos, data.qvel, data.contact.geom, scene.stop_pairs):
        return None
    return readable_check_stop(scene)


@kernel
def _clear(
    warnings: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    contact_geoms: np.ndarray,
    stop_pairs: np.ndarray,
) -> bool:
    """Whether nothing stops the trial: no MuJoCo warning counted (``warnings``:
    ``data.warning.number``), the state finite, and no contact (``contact_geoms``: the ``(ncon,
    2)`` geoms of ``data.contact``) between geoms that ``stop_pairs`` (the scene's table of
    stopping pairs) marks. Where it is not clear, the readable check says why."""
    for count in warnings:
        if count != 0:
            return False
    for value in qpos:
        if not math.isfinite(value):
            return False
    for value in qvel:
        if not math.isfinite(value):
            return False
    for i in range(contact_geoms.shape[0]):
        if stop_pairs[contact_geoms[i, 0], contact_geoms[i, 1]]:
            return False
    return True


class Termination:
    """The outcome conditions of one synthesis, their counters and their precedence."""

    def __init__(self, config: TrialConfig, motion: ObjectMotion) -> None:
        self.config = config
        self.motion = motion
        self.lost_for = 0
        self.lost_ticks = config.force_loop_settings().lost_ticks
        self.converged_for = 0
        self.at_limit_for = 0
        self.blocked_for = 0
        self.blocked_from = math.inf

    def contact_lost(self, grasping: bool) -> bool:
        """Before the law: True once no grasp was sensed on more than ``lost_ticks`` ticks in a
        row (the force loop's, :class:`graspsim.trial.config.ForceLoop`; the tick ends the
        trial ``contact_lost`` before the robot moves)."""
        self.lost_for = 0 if grasping else self.lost_for + 1
        return self.lost_for > self.lost_ticks

    def after_step(
        self,
        robot: TrialRobot,
        grasping: bool,
        eps_f: float,
        eps_m: float,
        ended: bool = False,
    ) -> Stop | None:
        """After the tick's physics: the outcome this tick ends with (``None``: go on). Every
        counter advances on every tick, whichever condition fires. A tick converges inside the
        residuals' tolerances (eqs. 1-2), or where the law's own end of the grasp holds
        (``ended``, :meth:`controllers.LawSpec.ended`: the friction-aware end)."""
        cfg = self.config
        self.motion.observe()  # exact for the tipped check, cheap while well inside its limits
        stop = check_stop(robot.scene)
        if stop is None and not cfg.hold_object:
            stop = check_tipped(self.motion)
        converged = grasping and (
            ended
            or (math.sqrt(2 * eps_f) < cfg.f_tolerance and math.sqrt(2 * eps_m) < cfg.m_tolerance)
        )
        self.converged_for = self.converged_for + 1 if converged else 0
        if stop is None and self.converged_for >= cfg.converge_ticks:
            stop = Stop(Outcome.CONVERGED)
        at_limit = robot.joint_limit.at_limit(robot.q_target)
        self.at_limit_for = self.at_limit_for + 1 if at_limit else 0
        if stop is None and self.at_limit_for >= cfg.limit_ticks:
            stop = Stop(Outcome.JOINT_LIMIT)
        blocked = self._blocked(robot, eps_f + eps_m if grasping else math.inf)
        return stop if stop is not None else blocked

    def _blocked(self, robot: TrialRobot, value: float) -> Stop | None:
        """``blocked``: a window of BLOCKED_TICKS ticks, each with avoidance rows at their bound,
        over which ``value`` (V, sensed) fell by less than BLOCKED_PROGRESS; the window restarts
        after each full window and whenever the avoidance lets go."""
        if not robot.avoidance_rows:
            self.blocked_for = 0
            return None
        self.blocked_for += 1
        if self.blocked_for == 1:
            self.blocked_from = value
        if self.blocked_for < BLOCKED_TICKS:
            return None
        self.blocked_for = 0
        if value > (1.0 - BLOCKED_PROGRESS) * self.blocked_from:
            return Stop(Outcome.BLOCKED, ", ".join(robot.avoidance_names()))
        return None
