"""The hybrid force-position layer: one QP per control tick over the arm and hand joint velocities.

Decision variable: the 11 independent joint velocities ``x = [q̇_arm (7), spread, inner_1..3]``;
the hand's coupling (f2_spread = f1_spread, outer = inner / 3, DESIGN.md) is built in through the
constant matrix ``C`` with ``q̇ = C x``, which is the equality-constrained QP with the equalities
eliminated. The cost is

    Σ_i w_c |J_i C x - (v_i + v_n,i n_i)|²       contact i tracks the law's tangential velocity v_i
                                                 and the normal admittance speed v_n,i (below)
  + Σ_i w_r |J_ω,i C x - ω_i|²                   fingertip i rolls its pad so that the contact
                                                 stays on the pad's front (away from the links)
  + w_p |x_arm - k_p (q_nom - q_arm)|²           posture regulariser of the redundant arm
  + Σ_j w_j |x_j - x_j*|²                        per-joint targets (closing a free finger, spread)
  + w_r |x|²

subject to joint velocity limits and a velocity damper on the joint position limits. ``J_i`` is the
Pinocchio Jacobian of the sensed contact point, rigidly attached to the fingertip.

Solver: when no bound is active the unconstrained minimiser (an 11 × 11 linear solve) is the
QP's solution; only when it violates a bound is a persistent ``osqp.OSQP`` solver (the solver
behind qpsolvers' "osqp" backend, kept warm, sparsity pattern fixed) updated and called.
``qpsolvers.solve_qp(..., solver="osqp")`` would build a new OSQP solver on every tick
(DESIGN.md); a test checks both paths of this class against it. The layer's per-tick cost is
printed by ``benchmarks/bench_trial.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from graspsim.robot_index import ARM_JOINTS, HAND_COUPLINGS, HAND_JOINTS

N_ARM = len(ARM_JOINTS)
INDEPENDENT_HAND = ("f1_spread", "f1_inner", "f2_inner", "f3_inner")
N_VARS = N_ARM + len(INDEPENDENT_HAND)
#: Velocity damper of the joint limits: distance kept from a limit (rad) and approach rate (1/s).
LIMIT_MARGIN = 0.03
LIMIT_GAIN = 5.0
BOUND_TOLERANCE = 1e-3


def coupling_matrix() -> np.ndarray:
    """``(15, 11)`` map from independent velocities to all robot joint velocities (q̇ = C x)."""
    robot_joints = (*ARM_JOINTS, *HAND_JOINTS)
    matrix = np.zeros((len(robot_joints), N_VARS))
    matrix[:N_ARM, :N_ARM] = np.eye(N_ARM)
    for col, name in enumerate(INDEPENDENT_HAND, start=N_ARM):
        matrix[robot_joints.index(name), col] = 1.0
    for follower, leader, ratio in HAND_COUPLINGS:
        matrix[robot_joints.index(follower)] = ratio * matrix[robot_joints.index(leader)]
    return matrix


@dataclass(frozen=True)
class QPWeights:
    """Weights and gains of the hybrid QP (see the module docstring)."""

    contact: float = 1.0
    pad_rolling: float = 2e-5
    posture: float = 1e-5
    posture_gain: float = 0.5
    joint_target: float = 1e-4
    regularisation: float = 1e-7


@dataclass(frozen=True)
class QPResult:
    """The joint velocities of one tick and whether the bounded (OSQP) path was needed."""

    qdot: np.ndarray
    reduced: np.ndarray
    bounded: bool


class HybridQP:
    """Persistent per-tick solver of the hybrid force-position QP."""

    def __init__(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        velocity_limit: np.ndarray,
        dt: float,
        posture: np.ndarray,
        weights: QPWeights | None = None,
    ) -> None:
        self.coupling = coupling_matrix()
        self._var_joint = [int(np.flatnonzero(self.coupling[:, c])[0]) for c in range(N_VARS)]
        self.lower = np.asarray(lower, dtype=float)[self._var_joint]
        self.upper = np.asarray(upper, dtype=float)[self._var_joint]
        self.velocity_limit = np.asarray(velocity_limit, dtype=float)
        self.dt = dt
        self.posture = np.asarray(posture, dtype=float)
        self.weights = weights or QPWeights()
        pattern = sp.csc_matrix(np.triu(np.ones((N_VARS, N_VARS))))
        self._p_rows, self._p_cols = pattern.nonzero()
        order = np.lexsort((self._p_rows, self._p_cols))
        self._p_rows, self._p_cols = self._p_rows[order], self._p_cols[order]
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=pattern,
            q=np.zeros(N_VARS),
            A=sp.identity(N_VARS, format="csc"),
            l=-np.ones(N_VARS),
            u=np.ones(N_VARS),
            verbose=False,
            warm_starting=True,
            polishing=False,
            eps_abs=1e-7,
            eps_rel=1e-7,
        )
        self.osqp_calls = 0

    def bounds(self, q_independent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity bounds: the velocity limits, and a velocity damper that lets a joint approach
        ``LIMIT_MARGIN`` from its position limit at most exponentially (rate ``LIMIT_GAIN``), so
        joints slow down before a limit instead of hitting it within one tick."""
        low = np.maximum(
            -self.velocity_limit, LIMIT_GAIN * (self.lower + LIMIT_MARGIN - q_independent)
        )
        high = np.minimum(
            self.velocity_limit, LIMIT_GAIN * (self.upper - LIMIT_MARGIN - q_independent)
        )
        return np.minimum(low, 0.0), np.maximum(high, 0.0)

    def solve(
        self,
        q_target: np.ndarray,
        contact_jacobians: np.ndarray,
        contact_velocities: np.ndarray,
        joint_targets: dict[int, float] | None = None,
        angular_jacobians: np.ndarray | None = None,
        angular_velocities: np.ndarray | None = None,
        locked: tuple[int, ...] = (),
    ) -> QPResult:
        """Joint velocities for one tick.

        Args:
            q_target: ``(15,)`` current joint targets (arm then hand), the integrator's state.
            contact_jacobians: ``(m, 3, 15)`` point Jacobians of the m tracked contacts.
            contact_velocities: ``(m, 3)`` desired world velocities of those contact points.
            joint_targets: {variable index: desired velocity} for directly commanded joints.
            angular_jacobians: ``(m, 3, 15)`` angular Jacobians of the fingertips (pad rolling).
            angular_velocities: ``(m, 3)`` their desired angular velocities.
            locked: variables held still this tick (e.g. the spread of a two-finger grasp).
        """
        w = self.weights
        rows = contact_jacobians.reshape(-1, contact_jacobians.shape[-1]) @ self.coupling
        hessian = w.contact * rows.T @ rows
        gradient = -w.contact * rows.T @ contact_velocities.reshape(-1)
        if angular_jacobians is not None and len(angular_jacobians):
            turn = angular_jacobians.reshape(-1, angular_jacobians.shape[-1]) @ self.coupling
            hessian += w.pad_rolling * turn.T @ turn
            gradient -= w.pad_rolling * turn.T @ angular_velocities.reshape(-1)
        q_independent = q_target[self._var_joint]
        arm_error = self.posture - q_independent[:N_ARM]
        hessian[:N_ARM, :N_ARM] += w.posture * np.eye(N_ARM)
        gradient[:N_ARM] -= w.posture * w.posture_gain * arm_error
        for var, speed in (joint_targets or {}).items():
            hessian[var, var] += w.joint_target
            gradient[var] -= w.joint_target * speed
        hessian[np.diag_indices(N_VARS)] += w.regularisation
        low, high = self.bounds(q_independent)
        if locked:
            index = list(locked)
            hessian[index, :] = 0.0
            hessian[:, index] = 0.0
            hessian[index, index] = 1.0
            gradient[index] = 0.0
            low[index] = high[index] = 0.0
        reduced = np.linalg.solve(hessian, -gradient)
        # A violation below BOUND_TOLERANCE (rad/s) is clipped, not worth a bounded solve.
        bounded = bool(
            np.any(reduced < low - BOUND_TOLERANCE) or np.any(reduced > high + BOUND_TOLERANCE)
        )
        if not bounded:
            np.clip(reduced, low, high, out=reduced)
        else:
            solution = _box_active_set(hessian, gradient, low, high, reduced)
            if solution is None:
                self.osqp_calls += 1
                self._solver.update(
                    Px=hessian[self._p_rows, self._p_cols], q=gradient, l=low, u=high
                )
                result = self._solver.solve(raise_error=False)
                solution = (
                    np.clip(result.x, low, high) if result.x is not None else np.zeros(N_VARS)
                )
            reduced = solution
        return QPResult(qdot=self.coupling @ reduced, reduced=reduced, bounded=bounded)


def _box_active_set(
    hessian: np.ndarray,
    gradient: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    unconstrained: np.ndarray,
    iterations: int = 2 * N_VARS,
) -> np.ndarray | None:
    """min ½xᵀHx + gᵀx, low <= x <= high, by a primal active set started from the bounds the
    unconstrained minimiser violates; None if it has not settled in ``iterations`` (the caller
    then asks OSQP). Written by hand because one or two active bounds are the usual case here and
    a couple of 11 × 11 solves cost a fraction of an OSQP update with re-factorisation."""
    at_low = unconstrained < low
    at_high = unconstrained > high
    x = np.clip(unconstrained, low, high)
    for _ in range(iterations):
        free = ~(at_low | at_high)
        x[at_low], x[at_high] = low[at_low], high[at_high]
        if free.any():
            rhs = -(gradient[free] + hessian[np.ix_(free, ~free)] @ x[~free])
            x[free] = np.linalg.solve(hessian[np.ix_(free, free)], rhs)
        below, above = free & (x < low - 1e-12), free & (x > high + 1e-12)
        if below.any() or above.any():
            at_low |= below
            at_high |= above
            continue
        slope = hessian @ x + gradient  # at an optimum: >= 0 on lower bounds, <= 0 on upper
        wrong = (at_low & (slope < -1e-12)) | (at_high & (slope > 1e-12))
        if not wrong.any():
            return x
        worst = int(np.argmax(np.where(wrong, np.abs(slope), -1.0)))
        at_low[worst] = at_high[worst] = False
    return None
