"""The DAQP solver's paths that the robot's problems do not pin (docs/testing.md, the solver's
surviving mutants of 2026-12-22): a problem with no tasks, two box limits on the same variables,
a variable fixed by equal bounds, a row crossed by less than DAQP's default primal tolerance, and
the count of rows a solution holds.

Every case is three variables with tasks and limits written out (the public ``Task`` and
``Limit`` interfaces), solved through :func:`assemble` and :class:`QPSolver`; the expected
solutions are worked by hand in each docstring. ``assemble`` reads only the configuration's
``n`` and hands the configuration to the tasks and limits, which here ignore it, so the
configuration is a stand-in with ``n = 3`` (no scene needed).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from graspsim.qp import QPSolver, assemble
from graspsim.qp.limits import Box, Inequalities, Limit, LockedJoints
from graspsim.qp.solver import PRIMAL_TOLERANCE
from graspsim.qp.tasks import Residual, Task

N = 3
CONFIGURATION = SimpleNamespace(n=N)
#: Solutions are compared to 1e-10: DAQP's answers on these problems are exact to rounding
#: (1e-16 on values of order 1), every effect tested is 1e-7 (the primal tolerance) or larger.
EXACT = 1e-10


class _Rows(Task):
    """A task of fixed rows: cost ``weight · |J x − t|²``."""

    def __init__(self, jacobian, target, weight: float = 1.0) -> None:
        self.jacobian = np.asarray(jacobian, dtype=float)
        self.target = np.asarray(target, dtype=float)
        self.weight = weight

    def residual(self, configuration) -> Residual:
        return Residual(self.jacobian, self.target, self.weight)


class _Bounds(Limit):
    """A box limit ``low <= x <= high``."""

    def __init__(self, low, high) -> None:
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)

    def box(self, configuration) -> Box:
        return Box(self.low, self.high)


class _Inequalities(Limit):
    """Fixed rows ``G x <= h``."""

    def __init__(self, matrix, bound) -> None:
        self.matrix, self.bound = np.asarray(matrix, dtype=float), np.asarray(bound, dtype=float)
        self.max_rows = len(self.bound)

    def inequalities(self, configuration) -> Inequalities:
        return Inequalities(self.matrix, self.bound)


def _target(t) -> _Rows:
    """min |x − t|²: the identity rows, so the minimiser is ``t`` clipped to the limits."""
    return _Rows(np.eye(N), t)


def test_a_problem_without_tasks_has_a_zero_cost_but_for_the_locked_joints():
    """No task: H = 0 and c = 0 (every feasible x is a minimiser), except the locked variable 1,
    whose Hessian row becomes an identity row; the box limit's bounds still hold."""
    problem = assemble(
        CONFIGURATION, [], [_Bounds([-1.0, -2.0, -3.0], [1.0, 2.0, 3.0]), LockedJoints([1], N)]
    )
    np.testing.assert_array_equal(problem.hessian, np.diag([0.0, 1.0, 0.0]))
    np.testing.assert_array_equal(problem.linear, np.zeros(N))
    np.testing.assert_array_equal(problem.low, [-1.0, 0.0, -3.0])
    np.testing.assert_array_equal(problem.high, [1.0, 0.0, 3.0])
    assert problem.matrix.shape == (0, N) and problem.bound.shape == (0,)


def test_two_box_limits_on_the_same_variables_intersect():
    """Bounds [−1, 1] × [−2, 0.5] × [−0.5, 2] and [−0.5, 2] × [−1, 1] × [−3, 0.3] intersect in
    [−0.5, 1] × [−1, 0.5] × [−0.5, 0.3]; the target (3, −3, 1) lies outside on every axis, so
    x = clip(t) = (1, −1, 0.3), on the first box's upper bound of x_0, the second's lower bound
    of x_1 and its upper bound of x_2: a bound holds, no row."""
    limits = [
        _Bounds([-1.0, -2.0, -0.5], [1.0, 0.5, 2.0]),
        _Bounds([-0.5, -1.0, -3.0], [2.0, 1.0, 0.3]),
    ]
    problem = assemble(CONFIGURATION, [_target([3.0, -3.0, 1.0])], limits)
    np.testing.assert_array_equal(problem.low, [-0.5, -1.0, -0.5])
    np.testing.assert_array_equal(problem.high, [1.0, 0.5, 0.3])
    solution = QPSolver(N, max_rows=0).solve(CONFIGURATION, [_target([3.0, -3.0, 1.0])], limits)
    np.testing.assert_allclose(solution.x, [1.0, -1.0, 0.3], atol=EXACT)
    assert (solution.path, solution.active_rows) == ("box", 0)
    # The same boxes the other way round: the intersection does not depend on the order.
    np.testing.assert_array_equal(assemble(CONFIGURATION, [], limits[::-1]).high, [1.0, 0.5, 0.3])


@pytest.mark.parametrize(
    ("target", "expected", "path"),
    [
        # x_1, x_2 at their targets inside (−1, 1): only the fixed variable is at a bound.
        ((2.0, 0.4, -0.3), (0.25, 0.4, -0.3), "unconstrained"),
        # x_2's target beyond its bound 1 as well: a bound other than the fixed one holds.
        ((2.0, 0.4, 1.5), (0.25, 0.4, 1.0), "box"),
    ],
)
def test_a_variable_fixed_by_equal_bounds(target, expected, path):
    """Bounds 0.25 <= x_0 <= 0.25 (a box limit, not a lock: the Hessian keeps its row) and
    |x_j| <= 1: x_0 = 0.25 whatever its target (2), the others are their clipped targets. A
    fixed variable is not "a bound that holds": with the other two inside, the path is
    "unconstrained"."""
    limits = [_Bounds([0.25, -1.0, -1.0], [0.25, 1.0, 1.0])]
    solution = QPSolver(N, max_rows=0).solve(CONFIGURATION, [_target(target)], limits)
    np.testing.assert_allclose(solution.x, expected, atol=EXACT)
    assert (solution.path, solution.active_rows) == (path, 0)


def test_a_row_crossed_by_less_than_daqps_default_tolerance_is_held_exactly():
    """min |x − (0.5, 0.2, 0)|² with the row x_0 + x_1 <= 0.7 − 5e-7: the unconstrained
    minimiser crosses the row by 5e-7, below DAQP's default primal tolerance (1e-6), above the
    solver's (``PRIMAL_TOLERANCE`` = 1e-9). Held, the row moves both variables back by half
    the excess each (the projection onto the plane): x = (0.5 − 2.5e-7, 0.2 − 2.5e-7, 0). At the
    default tolerance DAQP would return the unconstrained minimiser, 5e-7 over the row; the
    check is 1e-12 (rounding 1e-16), far below that."""
    assert PRIMAL_TOLERANCE < 5e-7 / 10
    excess = 5e-7
    rows = _Inequalities([[1.0, 1.0, 0.0]], [0.7 - excess])
    solution = QPSolver(N, max_rows=1).solve(
        CONFIGURATION, [_target([0.5, 0.2, 0.0])], [_Bounds(-np.ones(N), np.ones(N)), rows]
    )
    assert solution.x[0] + solution.x[1] <= 0.7 - excess + 1e-12
    np.testing.assert_allclose(solution.x, [0.5 - excess / 2, 0.2 - excess / 2, 0.0], atol=1e-12)
    assert (solution.path, solution.active_rows) == ("active_set", 1)


def test_a_solution_counts_the_rows_it_holds():
    """min |x − (1, 1, 0)|² with rows x_0 <= 0.2, x_1 <= 0.3 and x_2 <= 0.5: the first two
    hold, the third does not (x_2 = 0), x = (0.2, 0.3, 0), two active rows. Without rows, or
    with none active, or failed, the count is 0."""
    solver = QPSolver(N, max_rows=3)
    box = _Bounds(-np.ones(N), np.ones(N))
    rows = _Inequalities(np.eye(N), [0.2, 0.3, 0.5])
    held = solver.solve(CONFIGURATION, [_target([1.0, 1.0, 0.0])], [box, rows])
    np.testing.assert_allclose(held.x, [0.2, 0.3, 0.0], atol=EXACT)
    assert (held.path, held.active_rows) == ("active_set", 2)
    inside = solver.solve(CONFIGURATION, [_target([0.1, 0.1, 0.1])], [box, rows])
    np.testing.assert_allclose(inside.x, [0.1, 0.1, 0.1], atol=EXACT)
    assert (inside.path, inside.active_rows) == ("unconstrained", 0)
    # Infeasible: x_0 <= −2 with |x_0| <= 1.
    failed = solver.solve(
        CONFIGURATION, [_target([0.1, 0.1, 0.1])], [box, _Inequalities([[1.0, 0, 0]], [-2.0])]
    )
    assert (failed.path, failed.active_rows) == ("failed", 0)
    np.testing.assert_array_equal(failed.x, np.zeros(N))


def test_more_rows_than_the_solver_holds_are_refused():
    """The bound buffers hold ``n + max_rows`` entries: two rows for a one-row solver raise
    instead of writing past them."""
    rows = _Inequalities(np.eye(N)[:2], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"^2 inequality rows, more than the solver's 1$"):
        QPSolver(N, max_rows=1).solve(CONFIGURATION, [_target([0.0, 0.0, 0.0])], [rows])
