"""One QP per tick from tasks and limits: the sum of the tasks' objectives, the limits stacked.

    minimise   Σ_tasks ½ xᵀ H_t x + c_tᵀ x
    subject to low <= x <= high        (the intersection of every box limit)
               G x <= h                (every inequality limit's rows, stacked)

Four paths, fastest first, each exact for the problem it accepts:

1. **unconstrained**: the minimiser of the cost (one n × n solve) when it satisfies every bound
   and row (a bound violated by less than ``BOUND_TOLERANCE`` is clipped);
2. **box**: a primal active set on the bounds (:func:`box_active_set`) when no inequality row
   exists or its solution also satisfies them;
3. **active_set**: quadprog's dense dual active-set method (Goldfarb-Idnani, the solver behind
   qpsolvers' "quadprog" backend) when an inequality row bites: exact, and at this size much
   cheaper than an OSQP update and solve (``benchmarks/bench_avoidance.py`` times it);
4. **osqp**: a persistent ``osqp.OSQP`` (the solver behind qpsolvers' "osqp" backend) when the
   others fail (quadprog refuses a problem it finds inconsistent or not positive definite, or
   the box active set does not settle), with the constraint matrix ``[I; G]`` padded to a fixed
   number of rows so that its sparsity pattern never changes and OSQP only updates values
   (``qpsolvers.solve_qp`` would set a new solver up every tick).

Locked variables (a :class:`~graspsim.qp.limits.locked_joints.LockedJoints` limit) are eliminated:
their Hessian rows and columns become identity rows, so they are exactly 0 on every path.
Tests check every path against a fresh ``qpsolvers.solve_qp`` of the same problem.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import osqp
import quadprog
import scipy.sparse as sp

from graspsim.qp.configuration import Configuration
from graspsim.qp.limits.base import Limit
from graspsim.qp.limits.locked_joints import LockedJoints
from graspsim.qp.tasks.base import Task

#: A bound violated by less than this (rad/s) is clipped, not worth a bounded solve.
BOUND_TOLERANCE = 1e-3
#: A row violated by less than this (its units, m/s for distances) counts as satisfied.
ROW_TOLERANCE = 1e-6
#: OSQP's tolerances.
OSQP_EPS = 1e-7


@dataclass(frozen=True)
class Solution:
    """The variables' velocities of one tick and how they were found.

    Attributes:
        x: ``(n,)`` velocities of the QP's variables (the actuated joints).
        path: "unconstrained", "box", "active_set" or "osqp" (anything but "unconstrained":
            a bound or a row shaped the solution).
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
    """Sum the tasks' objectives, intersect the box limits, stack the inequality rows; locked
    variables eliminated (identity Hessian rows, zero gradient, zero bounds)."""
    n = configuration.n
    hessian, linear = np.zeros((n, n)), np.zeros(n)
    for task in tasks:
        objective = task.objective(configuration)
        hessian += objective.hessian
        linear += objective.linear
    low, high = np.full(n, -np.inf), np.full(n, np.inf)
    matrices, bounds = [], []
    for limit in limits:
        box = limit.box(configuration)
        if box is not None:
            np.maximum(low, box.low, out=low)
            np.minimum(high, box.high, out=high)
        rows = limit.inequalities(configuration)
        if rows is not None and len(rows.bound):
            matrices.append(rows.matrix)
            bounds.append(rows.bound)
        if isinstance(limit, LockedJoints):
            index = limit.variables
            hessian[index, :] = 0.0
            hessian[:, index] = 0.0
            hessian[index, index] = 1.0
            linear[index] = 0.0
    matrix = np.vstack(matrices) if matrices else np.zeros((0, n))
    bound = np.concatenate(bounds) if bounds else np.zeros(0)
    return Problem(hessian, linear, low, high, matrix, bound)


class QPSolver:
    """Persistent solver of the hybrid layer's QP (see the module docstring)."""

    def __init__(self, n: int, max_rows: int, box_iterations: int | None = None) -> None:
        """``box_iterations`` caps the box active set (default 2n)."""
        self.n = n
        self.max_rows = max_rows
        self.box_iterations = box_iterations
        pattern = sp.csc_matrix(np.triu(np.ones((n, n))))
        self._p_rows, self._p_cols = _csc_order(pattern)
        constraint = sp.csc_matrix(np.vstack([np.eye(n), np.ones((max_rows, n))]))
        self._a_rows, self._a_cols = _csc_order(constraint)
        self._a_dense = np.zeros((n + max_rows, n))
        self._a_dense[:n] = np.eye(n)
        self._l = np.full(n + max_rows, -np.inf)
        self._u = np.full(n + max_rows, np.inf)
        self._osqp = osqp.OSQP()
        self._osqp.setup(
            P=pattern,
            q=np.zeros(n),
            A=constraint,
            l=-np.ones(n + max_rows),
            u=np.ones(n + max_rows),
            verbose=False,
            warm_starting=True,
            polishing=False,
            eps_abs=OSQP_EPS,
            eps_rel=OSQP_EPS,
        )

    def solve(
        self, configuration: Configuration, tasks: Sequence[Task], limits: Sequence[Limit]
    ) -> Solution:
        """Velocities of the QP's variables for this tick."""
        return self.solve_problem(assemble(configuration, tasks, limits))

    def solve_problem(self, problem: Problem) -> Solution:
        """Solve an assembled :class:`Problem` by the fastest path that is exact for it."""
        hessian, linear, low, high = problem.hessian, problem.linear, problem.low, problem.high
        matrix, bound = problem.matrix, problem.bound
        rows = len(bound)
        if rows > self.max_rows:
            raise ValueError(f"{rows} inequality rows, more than the solver's {self.max_rows}")
        try:
            x = np.linalg.solve(hessian, -linear)
        except np.linalg.LinAlgError:  # not positive definite: only OSQP takes it
            x = self._osqp_solve(problem)
            return Solution(x, "osqp", _active(matrix, bound, x))
        path = "unconstrained"
        if np.any(x < low - BOUND_TOLERANCE) or np.any(x > high + BOUND_TOLERANCE):
            settled = box_active_set(hessian, linear, low, high, x, self.box_iterations)
            path = "box"
            if settled is None:
                path = "osqp"
            else:
                x = settled
        else:
            np.clip(x, low, high, out=x)
        if path != "osqp" and rows and np.any(matrix @ x > bound + ROW_TOLERANCE):
            settled = dual_active_set(problem)
            path = "osqp" if settled is None else "active_set"
            x = x if settled is None else settled
        if path == "osqp":
            x = self._osqp_solve(problem)
        return Solution(x, path, _active(matrix, bound, x))

    def _osqp_solve(self, problem: Problem) -> np.ndarray:
        n, rows = self.n, len(problem.bound)
        self._a_dense[n:] = 0.0
        self._a_dense[n : n + rows] = problem.matrix
        self._l[:n], self._u[:n] = problem.low, problem.high
        self._u[n:] = np.inf
        self._u[n : n + rows] = problem.bound
        self._osqp.update(
            Px=problem.hessian[self._p_rows, self._p_cols],
            q=problem.linear,
            Ax=self._a_dense[self._a_rows, self._a_cols],
            l=self._l,
            u=self._u,
        )
        result = self._osqp.solve(raise_error=False)
        if result.x is None or not np.all(np.isfinite(result.x)):
            return np.zeros(n)  # x = 0 satisfies every limit of this layer
        return np.clip(result.x, problem.low, problem.high)


def _active(matrix: np.ndarray, bound: np.ndarray, x: np.ndarray) -> int:
    """Rows held at their bound."""
    return int(np.sum(matrix @ x >= bound - ROW_TOLERANCE)) if len(bound) else 0


def dual_active_set(problem: Problem) -> np.ndarray | None:
    """The QP by quadprog (``min ½xᵀGx − aᵀx, Cᵀx >= b``, the first ``meq`` equalities): locked
    variables (``low == high``) as equalities, finite bounds and every row as inequalities;
    None when quadprog refuses the problem (the caller then asks OSQP)."""
    n = len(problem.linear)
    fixed = problem.low == problem.high
    lower = np.isfinite(problem.low) & ~fixed
    upper = np.isfinite(problem.high) & ~fixed
    eye = np.eye(n)
    matrix = problem.matrix.copy()
    matrix[:, fixed] = 0.0  # fixed variables are their bound: their columns play no part
    constraints = np.hstack([eye[:, fixed], eye[:, lower], -eye[:, upper], -matrix.T])
    bounds = np.concatenate(
        [problem.low[fixed], problem.low[lower], -problem.high[upper], -problem.bound]
    )
    try:
        x = quadprog.solve_qp(problem.hessian, -problem.linear, constraints, bounds, fixed.sum())[0]
    except ValueError:
        return None
    return np.clip(x, problem.low, problem.high) if np.all(np.isfinite(x)) else None


def _csc_order(matrix: sp.csc_matrix) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of each stored entry of ``matrix`` in CSC order (OSQP's value order)."""
    rows, cols = matrix.nonzero()
    order = np.lexsort((rows, cols))
    return rows[order], cols[order]


def box_active_set(
    hessian: np.ndarray,
    linear: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    unconstrained: np.ndarray,
    iterations: int | None = None,
) -> np.ndarray | None:
    """min ½xᵀHx + cᵀx, low <= x <= high, by a primal active set started from the bounds the
    unconstrained minimiser violates; None if it has not settled in ``iterations`` (default 2n;
    the caller then asks OSQP). Written by hand because one or two active bounds are the usual
    case here and a couple of n × n solves cost a fraction of an OSQP update."""
    iterations = 2 * len(linear) if iterations is None else iterations
    at_low = unconstrained < low
    at_high = unconstrained > high
    x = np.clip(unconstrained, low, high)
    for _ in range(iterations):
        free = ~(at_low | at_high)
        x[at_low], x[at_high] = low[at_low], high[at_high]
        if free.any():
            rhs = -(linear[free] + hessian[np.ix_(free, ~free)] @ x[~free])
            x[free] = np.linalg.solve(hessian[np.ix_(free, free)], rhs)
        below, above = free & (x < low - 1e-12), free & (x > high + 1e-12)
        if below.any() or above.any():
            at_low |= below
            at_high |= above
            continue
        slope = hessian @ x + linear  # at an optimum: >= 0 on lower bounds, <= 0 on upper
        wrong = (at_low & (slope < -1e-12)) | (at_high & (slope > 1e-12))
        if not wrong.any():
            return x
        worst = int(np.argmax(np.where(wrong, np.abs(slope), -1.0)))
        at_low[worst] = at_high[worst] = False
    return None
