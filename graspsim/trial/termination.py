"""When synthesis ends: the outcome conditions of docs/design.md section 6, kept apart from the
tick that moves the robot (as dm_control's ``get_termination`` is apart from its ``step``).

:class:`Termination` counts, tick by tick, what each condition needs (ticks without a grasp,
converged ticks in a row, ticks at a joint limit, ticks the avoidance held the motion) and says
which outcome, if any, this tick ends with. Precedence within a tick: the stop check (instability,
a link on the object or the robot on the table), the object tipped (free only), converged,
joint-limit stall, blocked.
"""

from __future__ import annotations

import math

from graspsim.ground_truth import ObjectMotion
from graspsim.trial.config import TrialConfig
from graspsim.trial.outcome import Outcome, Stop, check_stop, check_tipped
from graspsim.trial.robot import TrialRobot

#: The ``blocked`` outcome: the avoidance held the motion (a collision row at its bound) on every
#: one of BLOCKED_TICKS ticks while the sensed residual V = ε_f + ε_m fell by less than
#: BLOCKED_PROGRESS of its value at the window's start.
BLOCKED_TICKS = 150
BLOCKED_PROGRESS = 0.05


class Termination:
    """The outcome conditions of one synthesis, their counters and their precedence."""

    def __init__(self, config: TrialConfig, motion: ObjectMotion) -> None:
        self.config = config
        self.motion = motion
        self.lost_for = 0
        self.converged_for = 0
        self.at_limit_for = 0
        self.blocked_for = 0
        self.blocked_from = math.inf

    def contact_lost(self, grasping: bool) -> bool:
        """Before the law: True once no grasp was sensed on more than ``lost_ticks`` ticks in a
        row (the tick ends the trial ``contact_lost`` before the robot moves)."""
        self.lost_for = 0 if grasping else self.lost_for + 1
        return self.lost_for > self.config.lost_ticks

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
