"""The outcome conditions of synthesis (graspsim/trial/termination.py, docs/design.md section 6),
tick by tick through :class:`Termination`'s public calls: the counts at which each fires, the
tolerances' strict inequalities, the blocked window's progress test, and the precedence when
several hold on one tick.

The robot is a stand-in that carries what the conditions read (the real scene at rest, so the
stop check finds nothing; a joint-limit object; the avoidance's rows and pair names).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from graspsim.ground_truth import ObjectMotion
from graspsim.qp.limits import JointPositionLimit
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial import TrialConfig
from graspsim.trial.outcome import Outcome
from graspsim.trial.termination import BLOCKED_PROGRESS, BLOCKED_TICKS, Termination


class _Robot:
    """What :meth:`Termination.after_step` reads of a :class:`TrialRobot`."""

    def __init__(self, scene) -> None:
        self.scene = scene
        # Two joints, both "pushed" (checked by the stall test), range [0, 1].
        self.joint_limit = JointPositionLimit(np.zeros(2), np.ones(2), pushed=np.arange(2))
        self.q_target = np.array([0.5, 0.5])
        self.avoidance_rows = 0

    def avoidance_names(self) -> list[str]:
        return ["f3_tip_pad/table_top"]


@pytest.fixture(scope="module")
def scene():
    scene = build_scene(SceneConfig())
    mujoco.mj_forward(scene.model, scene.data)
    return scene


def _termination(scene, **fields) -> tuple[Termination, _Robot]:
    config = TrialConfig(**fields)
    return Termination(config, ObjectMotion(scene)), _Robot(scene)


def test_contact_lost_fires_on_the_tick_after_lost_ticks_without_a_grasp(scene):
    termination, _ = _termination(scene, lost_ticks=3)
    # 3 ticks without a grasp are tolerated, the 4th ends the trial; a grasp resets the count.
    assert [termination.contact_lost(False) for _ in range(3)] == [False] * 3
    assert termination.contact_lost(True) is False
    assert [termination.contact_lost(False) for _ in range(4)] == [False, False, False, True]


@pytest.mark.parametrize(
    ("fields", "tolerated"),
    [({}, 50), ({"hold_object": True}, 25), ({"force_loop": "paper"}, 25), ({"lost_ticks": 7}, 7)],
    ids=["free: the scheduled loop's", "held: the paper's", "the paper's loop free", "given"],
)
def test_the_ticks_without_a_grasp_are_the_force_loop_s(scene, fields, tolerated):
    # The scheduled loop's light pads get 50 ticks (1 s at 50 Hz) to find a lost contact again,
    # the paper's loop the 25 its figures were measured with; a given count wins over both.
    termination, _ = _termination(scene, **fields)
    ends = [termination.contact_lost(False) for _ in range(tolerated + 1)]
    assert ends == [False] * tolerated + [True]


def test_converged_needs_converge_ticks_in_a_row_strictly_inside_both_tolerances(scene):
    termination, robot = _termination(scene, converge_ticks=5, f_tolerance=0.05, m_tolerance=0.1)
    inside_f, inside_m = 0.5 * 0.049**2, 0.5 * 0.099**2  # |f| = 0.049, |m| = 0.099
    on_f = 0.5 * 0.05**2  # |f| exactly at its tolerance: not converged (strict <)
    assert math.sqrt(2 * on_f) == pytest.approx(0.05)
    for _ in range(4):
        assert termination.after_step(robot, True, inside_f, inside_m) is None
    # A tick on the boundary breaks the run of converged ticks ...
    assert termination.after_step(robot, True, on_f, inside_m) is None
    for _ in range(4):
        assert termination.after_step(robot, True, inside_f, inside_m) is None
    # ... so only the 5th converged tick in a row after it ends the trial.
    stop = termination.after_step(robot, True, inside_f, inside_m)
    assert stop is not None and stop.outcome == Outcome.CONVERGED and stop.reason == ""
    # Without a grasp, residuals that would pass do not count.
    termination, robot = _termination(scene, converge_ticks=1)
    assert termination.after_step(robot, False, 0.0, 0.0) is None


def test_joint_limit_fires_after_limit_ticks_at_a_limit(scene):
    termination, robot = _termination(scene, limit_ticks=3)
    robot.q_target = np.array([0.5, 0.03])  # joint 1 inside margin + slack (0.04) of 0
    assert termination.after_step(robot, True, 1.0, 1.0) is None
    assert termination.after_step(robot, True, 1.0, 1.0) is None
    stop = termination.after_step(robot, True, 1.0, 1.0)
    assert stop is not None and stop.outcome == Outcome.JOINT_LIMIT


def test_converged_takes_precedence_over_a_joint_limit_on_the_same_tick(scene):
    termination, robot = _termination(scene, limit_ticks=1, converge_ticks=1)
    robot.q_target = np.array([0.99, 0.5])
    stop = termination.after_step(robot, True, 0.0, 0.0)
    assert stop is not None and stop.outcome == Outcome.CONVERGED


def _blocked_run(scene, values: list[float]):
    """Feed ticks with avoidance rows held and the sensed V = ε_f + ε_m of ``values`` (as
    ε_f = V, ε_m = 0); the first non-None outcome and its tick (1-based), or (None, None)."""
    termination, robot = _termination(scene)
    robot.avoidance_rows = 2
    for tick, value in enumerate(values, 1):
        stop = termination.after_step(robot, True, value, 0.0)
        if stop is not None:
            return stop, tick
    return None, None


def test_blocked_fires_at_the_end_of_a_window_without_enough_progress(scene):
    # V falls by 4 % over the window (less than BLOCKED_PROGRESS = 5 %): blocked on its last tick.
    assert BLOCKED_PROGRESS == 0.05
    values = list(np.linspace(1.0, 0.96, BLOCKED_TICKS))
    stop, tick = _blocked_run(scene, values)
    assert stop is not None and stop.outcome == Outcome.BLOCKED
    assert tick == BLOCKED_TICKS and stop.reason == "f3_tip_pad/table_top"


def test_blocked_does_not_fire_while_the_residual_falls_fast_enough(scene):
    # 6 % a window, window after window: the window restarts each time and never fires.
    windows = [list(np.linspace(1.0, 0.94, BLOCKED_TICKS)) for _ in range(3)]
    values = [v * 0.94**k for k, window in enumerate(windows) for v in window]
    assert _blocked_run(scene, values) == (None, None)


def test_the_blocked_window_restarts_when_the_avoidance_lets_go(scene):
    termination, robot = _termination(scene)
    robot.avoidance_rows = 1
    for _ in range(BLOCKED_TICKS - 1):
        assert termination.after_step(robot, True, 1.0, 0.0) is None
    robot.avoidance_rows = 0  # one free tick
    assert termination.after_step(robot, True, 1.0, 0.0) is None
    robot.avoidance_rows = 1
    for _ in range(BLOCKED_TICKS - 1):
        assert termination.after_step(robot, True, 1.0, 0.0) is None
    stop = termination.after_step(robot, True, 1.0, 0.0)
    assert stop is not None and stop.outcome == Outcome.BLOCKED


def test_the_blocked_window_measures_progress_from_its_first_tick(scene):
    # V falls 10 % on the window's first tick, then stays: progress counts from that first value.
    values = [1.0] + [0.9] * (BLOCKED_TICKS - 1)
    assert _blocked_run(scene, values) == (None, None)
    values = [1.0] * 2 + [0.99] * (BLOCKED_TICKS - 2)
    stop, tick = _blocked_run(scene, values)
    assert stop is not None and (stop.outcome, tick) == (Outcome.BLOCKED, BLOCKED_TICKS)


def test_a_tipped_object_takes_precedence_over_convergence():
    # The object pushed 3 cm sideways (past the 2 cm limit) on a tick that also converges.
    scene = build_scene(SceneConfig())
    mujoco.mj_forward(scene.model, scene.data)
    free, robot = _termination(scene, hold_object=False, converge_ticks=1)
    held, _ = _termination(scene, hold_object=True, converge_ticks=1)
    address = scene.model.jnt_qposadr[scene.model.body_jntadr[scene.object_body]]
    scene.data.qpos[address] += 0.03
    mujoco.mj_kinematics(scene.model, scene.data)
    stop = free.after_step(robot, True, 0.0, 0.0)
    assert stop is not None and stop.outcome == Outcome.TIPPED and "moved 30 mm" in stop.reason
    # Held (the weld), the same displacement is not a stop: the tick converges.
    stop = held.after_step(robot, True, 0.0, 0.0)
    assert stop is not None and stop.outcome == Outcome.CONVERGED


def test_the_laws_own_end_counts_as_converged_only_with_a_grasp(scene):
    # A law's own end (the friction-aware end, LawSpec.ended) converges a tick whose residuals
    # are far outside the tolerances; without a grasp it does not.
    termination, robot = _termination(scene, converge_ticks=2)
    assert termination.after_step(robot, True, 1.0, 1.0, ended=True) is None
    assert termination.after_step(robot, False, 1.0, 1.0, ended=True) is None
    assert termination.after_step(robot, True, 1.0, 1.0, ended=True) is None
    stop = termination.after_step(robot, True, 1.0, 1.0, ended=True)
    assert stop is not None and stop.outcome == Outcome.CONVERGED
    termination, robot = _termination(scene, converge_ticks=1)
    assert termination.after_step(robot, True, 1.0, 1.0, ended=False) is None
