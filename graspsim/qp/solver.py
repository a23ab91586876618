"""One QP per tick from tasks and limits: the tasks' rows stacked into a least-squares cost, the
limits stacked into bounds and rows.

    minimise   ½ xᵀ AᵀA x − (Aᵀb)ᵀ x      (A, b: every task's √w J, √w t; see qp/tasks/base.py)
    subject to low <= x <= high           (the intersection of every box limit)
               G x <= h                   (every inequality limit's rows, stacked)

The solver is DAQP (Arnström, Bemporad, Axehill, "A dual active-set solver for embedded quadratic
programming using recursive LDLᵀ updates", IEEE TAC 2022), called directly: a dense dual
active-set method written for exactly this kind of problem (11 variables, their bounds and up to
a dozen rows), exact at its optimum, taking the simple bounds natively. One call costs about what
a single ``numpy.linalg.solve`` of the 11 × 11 system does (``benchmarks/bench_trial.py``), so
there is no separate unconstrained or box fast path: every tick makes the same call.

Locked variables (a :class:`~graspsim.qp.limits.locked_joints.LockedJoints` limit) are eliminated:
their Hessian rows and columns become identity rows and their bounds equalities at 0, so they are
exactly 0. Tests check the solver against a fresh ``qpsolvers.solve_qp`` of the same problem.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from ctypes import c_int
from dataclasses import dataclass

import daqp
import numpy as np

from graspsim.compiled import kernel
from graspsim.qp.configuration import Configuration
from graspsim.qp.limits.base import Limit
from graspsim.qp.limits.locked_joints import LockedJoints
from graspsim.qp.tasks.base import Task

#: A row or bound within this of its limit (its units: rad/s, m/s for distances) holds.
ROW_TOLERANCE = 1e-6
#: DAQP's primal feasibility tolerance.
PRIMAL_TOLERANCE = 1e-9
#: DAQP's stand-in for an infinite bound.
INFINITY = 1e30
#: DAQP's constraint kinds (its ``sense``): an inequality, an equality.
_INEQUALITY, _EQUALITY = 0, 5
#: DAQP's exit flag of a solved problem (1 optimal, 2 soft-optimal).
_SOLVED = (1, 2)


@dataclass(frozen=True)
class Solution:
    """The variables' velocities of one tick and what shaped them.

    Attributes:
        x: ``(n,)`` velocities of the QP's variables (the actuated joints).
        path: "unconstrained" (no bound or row holds), "box" (a bound holds, no row),
            "active_set" (a row holds) or "failed" (the solver gave up; ``x`` is 0, which every
            limit of this layer allows).
        active_rows: rows the solution holds at their bound (within ``ROW_TOLERANCE``).
    """

    x: np.ndarray
    path: str
    active_rows: int


@dataclass(frozen=True)
class Problem:
    """The assembled QP (cost ``½ xᵀ H x + cᵀ x``), for the solver and for tests."""

    hessian: np.ndarray
    linear: np.ndarray
    low: np.ndarray
    high: np.ndarray
    matrix: np.ndarray
    bound: np.ndarray


def assemble(
    configuration: Configuration, tasks: Sequence[Task], limits: Sequence[Limit]
) -> Problem:
    """Stack the tasks' weighted rows into ``H = AᵀA``, ``c = −Aᵀb``, intersect the box limits,
    stack the inequality rows; locked variables eliminated (identity Hessian rows, zero gradient,
    zero bounds)."""
    n = configuration.n
    jacobians, targets = [], []
    for task in tasks:
        residual = task.residual(configuration)
        root = math.sqrt(residual.weight)
        jacobians.append(root * residual.jacobian)
        targets.append(root * residual.target)
    if jacobians:
        rows = np.concatenate(jacobians)
        hessian = rows.T @ rows
        linear = -(rows.T @ np.concatenate(targets))
    else:
        hessian, linear = np.zeros((n, n)), np.zeros(n)
    low, high = np.full(n, -np.inf), np.full(n, np.inf)
    matrices, bounds = [], []
    for limit in limits:
        box = limit.box(configuration)
        if box is not None:
            np.maximum(low, box.low, out=low)
            np.minimum(high, box.high, out=high)
        inequalities = limit.inequalities(configuration)
        if inequalities is not None and len(inequalities.bound):
            matrices.append(inequalities.matrix)
            bounds.append(inequalities.bound)
        if isinstance(limit, LockedJoints):
            index = limit.variables
            hessian[index, :] = 0.0
            hessian[:, index] = 0.0
            hessian[index, index] = 1.0
            linear[index] = 0.0
    matrix = np.concatenate(matrices) if matrices else np.zeros((0, n))
    bound = np.concatenate(bounds) if bounds else np.zeros(0)
    return Problem(hessian, linear, low, high, matrix, bound)


class QPSolver:
    """The hybrid layer's QP solver (see the module docstring), with its bound buffers kept from
    tick to tick."""

    def __init__(self, n: int, max_rows: int) -> None:
        self.n = n
        self.max_rows = max_rows
        self._upper = np.empty(n + max_rows)
        self._lower = np.empty(n + max_rows)
        self._sense = np.zeros(n + max_rows, dtype=c_int)

    def solve(
        self, configuration: Configuration, tasks: Sequence[Task], limits: Sequence[Limit]
    ) -> Solution:
        """Velocities of the QP's variables for this tick."""
        return self.solve_problem(assemble(configuration, tasks, limits))

    def solve_problem(self, problem: Problem) -> Solution:
        """Solve an assembled :class:`Problem`."""
        n, rows = self.n, len(problem.bound)
        if rows > self.max_rows:
            raise ValueError(f"{rows} inequality rows, more than the solver's {self.max_rows}")
        size = n + rows
        upper, lower, sense = self._upper[:size], self._lower[:size], self._sense[:size]
        low, high = problem.low, problem.high
        # Small-array numpy calls cost microseconds each on this path: the bounds' buffers
        # filled and the solution clipped by compiled loops.
        fixed = _fill_bounds(low, high, problem.bound, upper, lower, sense)
        x, _, flag, _ = daqp.solve(
            problem.hessian,
            problem.linear,
            problem.matrix,
            upper,
            lower,
            sense,
            primal_tol=PRIMAL_TOLERANCE,
        )
        if flag not in _SOLVED:
            return Solution(np.zeros(n), "failed", 0)
        at_bound = _clip_to_box(x, low, high)  # DAQP meets the bounds to its tolerance
        active = _active(problem.matrix, problem.bound, x)
        if active:
            return Solution(x, "active_set", active)
        return Solution(x, "box" if at_bound > fixed else "unconstrained", 0)


@kernel
def _fill_bounds(
    low: np.ndarray,
    high: np.ndarray,
    bound: np.ndarray,
    upper: np.ndarray,
    lower: np.ndarray,
    sense: np.ndarray,
) -> int:
    """DAQP's bounds in place: the box (its infinities as ``±INFINITY``) then the rows' upper
    bounds (lower ``−INFINITY``); ``sense`` marks equalities where ``low == high``. Returns the
    number of those fixed variables."""
    n = len(low)
    fixed = 0
    for i in range(n):
        upper[i] = min(high[i], INFINITY)
        lower[i] = max(low[i], -INFINITY)
        if low[i] == high[i]:
            sense[i] = _EQUALITY
            fixed += 1
        else:
            sense[i] = _INEQUALITY
    for j in range(len(bound)):
        upper[n + j] = bound[j]
        lower[n + j] = -INFINITY
        sense[n + j] = _INEQUALITY
    return fixed


@kernel
def _clip_to_box(x: np.ndarray, low: np.ndarray, high: np.ndarray) -> int:
    """``x`` clipped into ``[low, high]`` in place (a NaN stays NaN, as numpy's minimum and
    maximum keep it); returns how many variables are within ``ROW_TOLERANCE`` of a bound."""
    at_bound = 0
    for i in range(len(x)):
        value = x[i]
        if value < low[i]:
            value = low[i]
        if value > high[i]:
            value = high[i]
        x[i] = value
        if value <= low[i] + ROW_TOLERANCE or value >= high[i] - ROW_TOLERANCE:
            at_bound += 1
    return at_bound


def _active(matrix: np.ndarray, bound: np.ndarray, x: np.ndarray) -> int:
    """Rows held at their bound."""
    return np.count_nonzero(matrix @ x >= bound - ROW_TOLERANCE) if len(bound) else 0
