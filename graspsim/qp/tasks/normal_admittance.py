"""Normal admittance: each tracked contact presses with the small inward force of the paper."""

from __future__ import annotations

import numpy as np

from graspsim.compiled import kernel
from graspsim.qp.configuration import Configuration
from graspsim.qp.tasks.base import Residual, Task


def admittance_speed(force: np.ndarray, setpoint: float, gain: float, cap: float) -> np.ndarray:
    """Speed along the outward normal ``v_n = k_a (N − N*)``, clipped to ``±cap``: a contact
    pressing harder than the setpoint backs off, one pressing less (or lost, N = 0) moves in."""
    return np.clip(gain * (force - setpoint), -cap, cap)


def contact_setpoints(
    active: np.ndarray, age: np.ndarray, effective: float, nominal: float, delay: int
) -> np.ndarray:
    """The setpoint ``N*`` of each tracked contact: the schedule's ``effective`` one where the
    cells sense it; where they do not (``age`` ticks since they last did), 0 for the first
    ``delay`` ticks (with ``N = 0`` the admittance then holds the pad where it is, so a contact
    that flickers for a tick is not pushed in), then ``nominal`` (it goes back in at the nominal
    setpoint's speed, however light the schedule keeps the touching ones)."""
    lost = np.where(age <= delay, 0.0, nominal)
    return np.where(active, effective, lost)


class NormalAdmittanceTask(Task):
    """Force regulation along each contact normal by admittance.

    With the sensed pressing force ``N_i`` and the setpoint ``N*``, the pad centre's speed along
    the outward normal ``n_i`` should be ``v_n,i = k_a (N_i − N*)`` (:func:`admittance_speed`)
    plus ``n_iᵀ u`` of a common carrying velocity ``u``. Cost ``w Σ_i (n_iᵀ J_i x − v_n,i)²``.
    Together with :class:`ContactTrackingTask` of the same weight this is the point task
    ``w |J_i x − (v_i + v_n,i n_i)|²`` split along the tangent plane and the normal.
    """

    def __init__(
        self,
        frames: list[int],
        normals: np.ndarray,
        speeds: np.ndarray,
        weight: float = 1.0,
    ) -> None:
        self.frames = frames
        self.normals = normals
        self.speeds = speeds
        self.weight = weight

    def residual(self, configuration: Configuration) -> Residual:
        """Rows ``n_iᵀ J_i``, targets ``v_n,i`` (the rows compiled: :func:`normal_rows`)."""
        rows = normal_rows(
            configuration.frame_jacobians(self.frames),
            np.ascontiguousarray(self.normals, dtype=float),
        )
        return Residual(rows, np.asarray(self.speeds, dtype=float), self.weight)


@kernel
def normal_rows(jacobians: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(m, n)`` rows ``n_iᵀ J_i`` from the ``(m, 6, n)`` frame Jacobians' linear rows."""
    m, n = jacobians.shape[0], jacobians.shape[2]
    rows = np.empty((m, n))
    for i in range(m):
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        for col in range(n):
            along = n0 * jacobians[i, 0, col] + n1 * jacobians[i, 1, col]
            rows[i, col] = along + n2 * jacobians[i, 2, col]
    return rows
